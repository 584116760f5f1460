//! The two failsafes of a serial robot: the robot's watchdog zeroes thrust when the host's
//! commands stop, and the host driver zeroes thrust (and says FAULT_LINK) while the link
//! is down.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod serial_support;

use driver::{DriverConfig, RobotDriver};
use firmware_emu::emulator::{EmulatorConfig, FaultAction, UnplugMode};
use hal::backend::LinkCounters;
use lcm_types::shoal::{RobotStatus, Setpoint};
use serial_backend::{MonotonicClock, SerialBackend, SerialConfig};
use serial_support::{robot, wait_for, Host};
use std::time::{Duration, Instant};

#[test]
fn robot_watchdog_zeroes_thrust_when_commands_stop() {
    let (emu, applied) = robot(EmulatorConfig::new(921_600));
    let mut host = Host::connect(emu.path(0).unwrap(), 921_600);
    let end = Instant::now() + Duration::from_millis(200);
    while Instant::now() < end {
        host.step();
        host.thrust([1.0, 1.0, -1.0, 0.5]);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(wait_for(Duration::from_secs(5), || applied
        .lock()
        .unwrap()
        .thrust
        .last()
        == Some(&[1.0, 1.0, -1.0, 0.5])));
    // The host goes quiet (a crashed process, a hung driver): nothing more is sent.
    assert!(wait_for(Duration::from_secs(10), || emu
        .status()
        .watchdog_tripped));
    let a = applied.lock().unwrap().clone();
    assert_eq!(a.thrust.last(), Some(&[0.0; 4]));
    let last_cmd = a.thrust.len() - 2;
    let waited_us = a.thrust_at_us[last_cmd + 1] - a.thrust_at_us[last_cmd];
    assert!(
        waited_us > 300_000,
        "watchdog fired after {waited_us} µs of robot time, before its 300 ms"
    );
    assert_eq!(emu.status().firmware[0].watchdog_trips, 1);
    // A fresh command clears it; the host learns of the trip from the heartbeat.
    host.step();
    assert!(host.thrust([0.25; 4]));
    assert!(wait_for(Duration::from_secs(5), || !emu
        .status()
        .watchdog_tripped));
    assert!(host.run_until(Duration::from_secs(5), |h| h
        .counter("serial_device_watchdog_trips")
        == 1));
    assert!(host.counter("serial_error_reports") >= 1);
}

fn setpoint(utime: i64, x: f64) -> Setpoint {
    Setpoint {
        utime,
        robot_id: 5,
        mode: Setpoint::POSITION,
        position_in_world_m: [x, 0.0, -1.5],
        heading_rad: 0.0,
        max_speed_m_s: 0.3,
        ..Default::default()
    }
}

/// The driver over serial, stepped by the test's monotonic clock, with a position setpoint
/// refreshed at 10 Hz.
struct Drive {
    driver: RobotDriver<SerialBackend>,
    clock: MonotonicClock,
    status: Option<RobotStatus>,
}

impl Drive {
    fn run(
        &mut self,
        d: Duration,
        mut done: impl FnMut(&RobotDriver<SerialBackend>, Option<&RobotStatus>) -> bool,
    ) -> bool {
        let end = Instant::now() + d;
        let mut next_sp = Instant::now();
        while Instant::now() < end {
            let t = bus::Clock::now_utime(&self.clock);
            if Instant::now() >= next_sp {
                let _ = self.driver.handle_setpoint(&setpoint(t, 5.0));
                next_sp += Duration::from_millis(100);
            }
            for m in self.driver.step(t) {
                if let driver::Outgoing::Status(s) = m {
                    self.status = Some(s);
                }
            }
            if done(&self.driver, self.status.as_ref()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }
}

fn pushing(d: &RobotDriver<SerialBackend>) -> bool {
    d.last_thrust_n().iter().any(|t| t.abs() > 0.05)
}

#[test]
fn host_failsafe_zeroes_thrust_and_flags_the_link_while_it_is_down() {
    let (emu, applied) = robot(EmulatorConfig::new(115_200));
    let clock = MonotonicClock::new();
    let cfg = SerialConfig::new(emu.path(0).unwrap(), 115_200);
    let backend = SerialBackend::open(&cfg, &clock).unwrap();
    let mut drive = Drive {
        driver: RobotDriver::new(backend, DriverConfig::new(5)).unwrap(),
        clock,
        status: None,
    };
    // Up and driving toward x = 5 m.
    assert!(drive.run(Duration::from_secs(10), |d, _| pushing(d)));
    emu.inject(FaultAction::Unplug {
        for_us: 2_000_000,
        mode: UnplugMode::Silent,
    });
    assert!(drive.run(Duration::from_secs(10), |d, _| !d.backend().link_up()));
    // Link lost: zero thrust, FAULT_LINK, and the timeout in the status counters.
    assert!(drive.run(Duration::from_secs(5), |d, s| {
        !d.backend().link_up()
            && d.last_thrust_n() == [0.0; 4]
            && s.is_some_and(|s| {
                s.fault_flags & RobotStatus::FAULT_LINK != 0 && s.backend == "serial"
            })
    }));
    let s = drive.status.clone().unwrap();
    let timeouts = s
        .counter_names
        .iter()
        .position(|n| n == "serial_timeouts")
        .and_then(|i| s.counter_values.get(i).copied());
    assert_eq!(timeouts, Some(1), "{:?}", s.counter_names);
    // While it stays down, no control tick pushes.
    assert!(
        !drive.run(Duration::from_millis(300), |d, _| !d.backend().link_up()
            && pushing(d))
    );
    // Back: control resumes and FAULT_LINK clears.
    assert!(drive.run(Duration::from_secs(15), |d, s| {
        d.backend().link_up()
            && pushing(d)
            && s.is_some_and(|s| s.fault_flags & RobotStatus::FAULT_LINK == 0)
    }));
    assert!(drive
        .driver
        .backend()
        .link_counters()
        .iter()
        .any(|(n, v)| n == "serial_reconnects" && *v == 1));
    let a = applied.lock().unwrap();
    assert!(a
        .thrust
        .iter()
        .all(|t| t.iter().all(|x| x.is_finite() && x.abs() <= 4.0)));
}
