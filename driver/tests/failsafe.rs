//! Failsafe timing in message time, and setpoint validation before any actuator.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{commands_within_limits, fake_backend, position_setpoint, FakeBackend, Plant};
use driver::{DriverConfig, Outgoing, RobotDriver};
use lcm_types::shoal::{RobotStatus, Setpoint};
use nalgebra::Vector3;
use proptest::prelude::*;

fn driver(timeout_us: i64) -> RobotDriver<FakeBackend> {
    let mut c = DriverConfig::new(2);
    c.setpoint_timeout_us = timeout_us;
    RobotDriver::new(fake_backend(), c).unwrap()
}

fn far_setpoint(t: i64) -> Setpoint {
    position_setpoint(2, t, [50.0, 0.0, 0.0], 0.0, 0.3)
}

/// Steps from `from` to `to` (inclusive) every `step_us`, feeding a stationary IMU; returns
/// (time, failsafe, thrust) after every step that ran a control tick.
fn run(
    d: &mut RobotDriver<FakeBackend>,
    from: i64,
    to: i64,
    step_us: i64,
) -> Vec<(i64, bool, [f64; 4])> {
    let plant = Plant::new(Vector3::zeros(), 0.0);
    let mut ticks = Vec::new();
    let mut t = from;
    while t <= to {
        d.backend_mut().imu.queue.push_back(plant.imu(t));
        let out = d.step(t);
        if let Some(Outgoing::Thrust(cmd)) = out.iter().find(|m| matches!(m, Outgoing::Thrust(_))) {
            ticks.push((t, d.failsafe(), cmd.thrust_n));
        }
        t += step_us;
    }
    ticks
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Fires no earlier than the timeout after the last accepted setpoint, within one control
    /// period after it, and resumes on the first tick after a fresh setpoint.
    #[test]
    fn fires_on_time_and_resumes(
        timeout_ms in 50i64..1000,
        step_us in prop::sample::select(vec![1_000i64, 5_000, 10_000, 20_000]),
        offset_us in 0i64..20_000,
    ) {
        let timeout_us = timeout_ms * 1000;
        let mut d = driver(timeout_us);
        let start = 1_000_000 + offset_us;
        run(&mut d, start, start, step_us);
        let rx = d.now_utime().unwrap();
        d.handle_setpoint(&far_setpoint(rx)).unwrap();
        let ticks = run(&mut d, start + step_us, start + timeout_us + 200_000, step_us);
        let first = ticks.iter().find(|(_, fs, _)| *fs).expect("failsafe never fired");
        prop_assert!(first.0 - rx > timeout_us, "fired at {} after {}", first.0 - rx, timeout_us);
        prop_assert!(first.0 - rx <= timeout_us + 20_000 + step_us, "late: {}", first.0 - rx);
        for (t, fs, thrust) in &ticks {
            if *t - rx <= timeout_us {
                prop_assert!(!fs);
                prop_assert!(thrust.iter().any(|x| *x != 0.0));
            } else {
                prop_assert!(fs);
                prop_assert_eq!(*thrust, [0.0; 4]);
            }
        }
        // Resume: a fresh setpoint, and the next control tick drives again.
        let now = d.now_utime().unwrap();
        d.handle_setpoint(&far_setpoint(now)).unwrap();
        let after = run(&mut d, now + step_us, now + timeout_us, step_us);
        let (_, fs, thrust) = after.first().copied().unwrap();
        prop_assert!(!fs);
        prop_assert!(thrust.iter().any(|x| *x != 0.0));
        prop_assert_eq!(d.counters().failsafe_entries, 1);
    }
}

#[test]
fn status_reports_failsafe_and_clears() {
    let mut d = driver(300_000);
    run(&mut d, 0, 0, 10_000);
    d.handle_setpoint(&far_setpoint(0)).unwrap();
    run(&mut d, 10_000, 400_000, 10_000);
    let s = d.status(400_000);
    assert!(s.failsafe);
    assert_ne!(s.fault_flags & RobotStatus::FAULT_SETPOINT_TIMEOUT, 0);
    assert_eq!(s.health, RobotStatus::HEALTH_DEGRADED);
    assert_eq!(s.last_setpoint_utime, 0);
    assert_eq!(s.backend, "fake");
    let idx = s
        .counter_names
        .iter()
        .position(|n| n == "failsafe_entries")
        .unwrap();
    assert_eq!(s.counter_values[idx], 1);
    assert_eq!(s.num_counters as usize, s.counter_names.len());
    d.handle_setpoint(&far_setpoint(400_000)).unwrap();
    run(&mut d, 410_000, 430_000, 10_000);
    let s = d.status(430_000);
    assert!(!s.failsafe);
    assert_eq!(s.fault_flags & RobotStatus::FAULT_SETPOINT_TIMEOUT, 0);
}

#[test]
fn heartbeat_is_5_hz_and_pose_20_hz_in_message_time() {
    let mut d = driver(300_000);
    let plant = Plant::new(Vector3::zeros(), 0.0);
    let (mut status, mut pose, mut thrust, mut imu) = (vec![], 0, 0, 0);
    for k in 0..=100 {
        let t = 5_000_000 + k * 10_000; // 1 s at 100 Hz
        d.backend_mut().imu.queue.push_back(plant.imu(t));
        for m in d.step(t) {
            match m {
                Outgoing::Status(s) => status.push(s),
                Outgoing::Pose(_) => pose += 1,
                Outgoing::Thrust(_) => thrust += 1,
                Outgoing::Imu(_) => imu += 1,
                _ => {}
            }
        }
    }
    assert_eq!(status.len(), 6); // t = 0, 0.2, ..., 1.0 s
    assert_eq!(pose, 21);
    assert_eq!(thrust, 51);
    assert_eq!(imu, 101);
    let seqs: Vec<i64> = status.iter().map(|s| s.seq).collect();
    assert_eq!(seqs, vec![0, 1, 2, 3, 4, 5]);
    // Before any setpoint: idle, not failsafe, thrusters at zero.
    assert!(status
        .iter()
        .all(|s| !s.failsafe && s.health == RobotStatus::HEALTH_OK));
    assert!(d
        .backend()
        .thrusters
        .commands
        .iter()
        .all(|c| *c == [0.0; 4]));
}

fn wild_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e308),
        -1e6..1e6f64,
        -2.0..2.0f64,
    ]
}

prop_compose! {
    fn wild_setpoint()(mode in -1i8..5, robot in 1i32..4, p in [wild_f64(), wild_f64(), wild_f64()],
                       v in [wild_f64(), wild_f64(), wild_f64()], h in wild_f64(), s in wild_f64()) -> Setpoint {
        Setpoint { utime: 0, robot_id: robot, mode, position_in_world_m: p, velocity_in_world_m_s: v,
                   heading_rad: h, max_speed_m_s: s }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Wild setpoints between good ones: nothing out of range reaches an actuator, and every
    /// rejected one changes nothing — the commands equal those of a driver that never saw it.
    #[test]
    fn rejected_setpoints_never_reach_actuators(wild in prop::collection::vec(wild_setpoint(), 1..30)) {
        let mut a = driver(300_000);
        let mut b = driver(300_000);
        let mut plant = Plant::new(Vector3::zeros(), 0.0);
        let mut t = 0;
        let good = |t| position_setpoint(2, t, [3.0, -2.0, -1.0], 0.7, 0.3);
        for w in &wild {
            for d in [&mut a, &mut b] {
                d.backend_mut().imu.queue.push_back(plant.imu(t));
                d.handle_setpoint(&good(t)).unwrap();
            }
            let mut w = w.clone();
            w.utime = t;
            let accepted = a.handle_setpoint(&w).is_ok();
            if accepted {
                // Valid by the rules: give it to the reference too.
                b.handle_setpoint(&w).unwrap();
            }
            let (oa, ob) = (a.step(t), b.step(t));
            prop_assert_eq!(oa.iter().filter(|m| matches!(m, Outgoing::Thrust(_))).collect::<Vec<_>>(),
                            ob.iter().filter(|m| matches!(m, Outgoing::Thrust(_))).collect::<Vec<_>>());
            plant.step(&a.last_thrust_n(), &a.last_angle_rad(), 0.02);
            t += 20_000;
        }
        prop_assert!(commands_within_limits(a.backend()));
        prop_assert_eq!(&a.backend().thrusters.commands, &b.backend().thrusters.commands);
        prop_assert_eq!(&a.backend().servos.commands, &b.backend().servos.commands);
        let rejected = a.validator().rejected_total();
        prop_assert_eq!(a.validator().accepted() + rejected, (2 * wild.len()) as u64);
        if rejected > 0 {
            prop_assert_ne!(a.status(t).fault_flags & RobotStatus::FAULT_BAD_SETPOINT, 0);
        }
    }
}

#[test]
fn corrupt_setpoint_bytes_are_counted_and_skipped() {
    use lcm_types::Message;
    let mut d = driver(300_000);
    let mut bytes = far_setpoint(0).encode().unwrap();
    d.handle_setpoint_bytes(&bytes[..bytes.len() - 3]);
    bytes[0] ^= 0xff;
    d.handle_setpoint_bytes(&bytes);
    d.handle_setpoint_bytes(b"");
    assert_eq!(d.counters().setpoint_decode_errors, 3);
    assert!(d.setpoint().is_none());
}

#[test]
fn future_stamped_setpoint_cannot_hold_off_the_failsafe() {
    // A sender whose clock is far ahead (epoch vs sim time). Before the first step there is no
    // clock to judge it by: it is taken, but only as received then, so the failsafe still
    // trips a timeout after that step.
    let mut d = driver(300_000);
    d.handle_setpoint(&far_setpoint(1_700_000_000_000_000))
        .unwrap();
    let ticks = run(&mut d, 10_000, 600_000, 10_000);
    let first = ticks.iter().find(|(_, fs, _)| *fs).map(|t| t.0);
    assert!(
        first.is_some_and(|t| t - 10_000 > 300_000 && t - 10_000 <= 320_000),
        "{first:?}"
    );
    // ... and its stamp did not become the high-water mark: real setpoints are taken.
    d.handle_setpoint(&far_setpoint(600_000)).unwrap();
    // After the first step it is refused outright, and real setpoints still get through.
    let mut d = driver(300_000);
    run(&mut d, 0, 0, 10_000);
    assert_eq!(
        d.handle_setpoint(&far_setpoint(1_700_000_000_000_000)),
        Err(driver::setpoint::Rejection::AheadOfClock)
    );
    d.handle_setpoint(&far_setpoint(5_000)).unwrap();
}
