//! Test support for the serial tests: an in-test robot (a recording plant behind the
//! firmware emulator on a real pty) and a host loop. Test-only.
#![allow(dead_code)]

use firmware_emu::emulator::{Emulator, EmulatorConfig, PortSpec};
use firmware_emu::firmware::{FirmwareConfig, Onboard};
use hal::backend::LinkCounters;
use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use hal::thrusters::ThrusterMeasurement;
use hal::{Backend, Thrusters};
use nalgebra::{Vector2, Vector3};
use serial_backend::{MonotonicClock, SerialBackend, SerialConfig};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Everything the robot's actuators were told, and what they hold now.
#[derive(Debug, Default, Clone)]
pub struct Applied {
    pub thrust: Vec<[f64; 4]>,
    pub servos: Vec<[f64; 8]>,
    /// Robot-clock time of each thrust application, µs.
    pub thrust_at_us: Vec<i64>,
}

/// A robot on a line: thrust sum accelerates it along x (no drag), IMU at 50 Hz, one
/// obstacle reported every 100 ms, feedback = command, depth 1.5 m.
pub struct PlantOnboard {
    pub applied: Arc<Mutex<Applied>>,
    thrust_n: [f64; 4],
    x_m: f64,
    v_m_s: f64,
    last_us: Option<i64>,
    next_imu_us: i64,
    next_obstacle_us: i64,
    imu_due: Option<ImuReading>,
    now_us: i64,
}

impl PlantOnboard {
    pub fn new() -> (Self, Arc<Mutex<Applied>>) {
        let applied = Arc::new(Mutex::new(Applied::default()));
        (
            Self {
                applied: applied.clone(),
                thrust_n: [0.0; 4],
                x_m: 0.0,
                v_m_s: 0.0,
                last_us: None,
                next_imu_us: 0,
                next_obstacle_us: 0,
                imu_due: None,
                now_us: 0,
            },
            applied,
        )
    }
}

impl Onboard for PlantOnboard {
    fn apply_thrust(&mut self, thrust_n: [f64; 4]) {
        self.thrust_n = thrust_n;
        let mut a = self.applied.lock().unwrap();
        a.thrust.push(thrust_n);
        a.thrust_at_us.push(self.now_us);
    }
    fn apply_servos(&mut self, angle_rad: [f64; 8]) {
        self.applied.lock().unwrap().servos.push(angle_rad);
    }
    fn read_imu(&mut self, now_us: i64) -> Option<ImuReading> {
        let _ = now_us;
        self.imu_due.take()
    }
    fn poll_obstacles(&mut self, now_us: i64) -> Vec<ObstacleReading> {
        if now_us < self.next_obstacle_us {
            return Vec::new();
        }
        self.next_obstacle_us = now_us + 100_000;
        vec![ObstacleReading {
            utime: now_us,
            obstacle_id: 7,
            position_in_world_m: Vector2::new(3.0, -2.0),
            radius_m: 0.5,
        }]
    }
    fn read_depth_m(&mut self) -> Option<f64> {
        Some(1.5)
    }
    fn read_feedback(&mut self) -> Option<ThrusterMeasurement> {
        Some(ThrusterMeasurement {
            utime: self.now_us,
            thrust_n: self.thrust_n,
            current_a: self.thrust_n.map(|t| t.abs() * 0.5),
        })
    }
    fn advance_to(&mut self, now_us: i64) {
        self.now_us = now_us;
        if let Some(last) = self.last_us {
            let dt = (now_us - last) as f64 * 1e-6;
            let f: f64 = self.thrust_n.iter().sum();
            self.v_m_s += f / 50.0 * dt;
            self.x_m += self.v_m_s * dt;
        }
        self.last_us = Some(now_us);
        if now_us >= self.next_imu_us {
            self.next_imu_us = now_us + 20_000;
            self.imu_due = Some(ImuReading {
                utime: now_us,
                position_in_world_m: Vector3::new(self.x_m, 0.0, -1.5),
                ..Default::default()
            });
        }
    }
}

/// Starts an in-test robot with one controller port.
pub fn robot(cfg: EmulatorConfig) -> (Emulator, Arc<Mutex<Applied>>) {
    robot_with(
        cfg,
        vec![PortSpec {
            firmware: FirmwareConfig::controller(5),
            symlink: None,
        }],
    )
}

pub fn robot_with(cfg: EmulatorConfig, ports: Vec<PortSpec>) -> (Emulator, Arc<Mutex<Applied>>) {
    let (onboard, applied) = PlantOnboard::new();
    let emu = Emulator::spawn(cfg, ports, Box::new(onboard)).expect("emulator starts");
    (emu, applied)
}

/// The host side: a backend stepped with a monotonic clock (the test's edge clock).
pub struct Host {
    pub backend: SerialBackend,
    pub clock: MonotonicClock,
    /// Every thrust command the host put on the wire (f32, as framed).
    pub sent_thrust: Vec<[f32; 4]>,
}

impl Host {
    pub fn connect(path: &std::path::Path, baud: u32) -> Self {
        Self::connect_with(SerialConfig::new(path, baud))
    }

    pub fn connect_with(cfg: SerialConfig) -> Self {
        let clock = MonotonicClock::new();
        let backend = SerialBackend::open(&cfg, &clock).expect("handshake");
        Self {
            backend,
            clock,
            sent_thrust: vec![[0.0; 4]],
        }
    }

    pub fn now(&self) -> i64 {
        bus::Clock::now_utime(&self.clock)
    }

    /// Services the link; returns whether it reported a transition error.
    pub fn step(&mut self) -> bool {
        let now = self.now();
        self.backend.advance_to(now).is_err()
    }

    /// Sends a thrust command (recording it when the link took it).
    pub fn thrust(&mut self, t: [f64; 4]) -> bool {
        let ok = self.backend.devices().thrusters.set_thrusts_n(t).is_ok();
        if ok {
            self.sent_thrust.push(t.map(|x| x as f32));
        }
        ok
    }

    /// Runs the host at ~200 Hz for `d` of wall time, commanding a changing thrust every 20 ms.
    pub fn run_commanding(&mut self, d: Duration) {
        self.run_commanding_until(d, |_| false);
    }

    /// Like [`Host::run_commanding`], but stops as soon as `cond` holds; false if `limit` of
    /// wall time passed first (a guard against a hang, not a measurement: how much gets
    /// through in a given wall time depends on the machine's load).
    pub fn run_commanding_until(
        &mut self,
        limit: Duration,
        mut cond: impl FnMut(&mut Self) -> bool,
    ) -> bool {
        let end = Instant::now() + limit;
        let mut k = 0u32;
        let mut next_cmd = Instant::now();
        while Instant::now() < end {
            self.step();
            if cond(self) {
                return true;
            }
            if Instant::now() >= next_cmd {
                k += 1;
                let t = f64::from(k % 17) * 0.2 - 1.6;
                self.thrust([t, -t, 0.5 * t, 1.0]);
                next_cmd += Duration::from_millis(20);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    /// Steps until `cond` holds or `limit` of wall time passes (a guard, not a measurement).
    pub fn run_until(&mut self, limit: Duration, mut cond: impl FnMut(&mut Self) -> bool) -> bool {
        let end = Instant::now() + limit;
        while Instant::now() < end {
            self.step();
            if cond(self) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    pub fn counter(&self, name: &str) -> u64 {
        self.backend
            .link_counters()
            .into_iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
            .unwrap_or_else(|| panic!("no counter {name}"))
    }
}

/// True when every thrust the robot applied is zero (HELLO / watchdog) or one the host sent.
pub fn applied_only_what_was_sent(applied: &Applied, sent: &[[f32; 4]]) -> bool {
    applied
        .thrust
        .iter()
        .all(|a| *a == [0.0; 4] || sent.iter().any(|s| s.map(f64::from) == *a))
}

/// Waits for `cond` on wall time without a host (a guard, not a measurement).
pub fn wait_for(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}
