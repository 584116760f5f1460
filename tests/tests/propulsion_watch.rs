//! The driver's propulsion watch on the real simulator (`sim://`, physics, IMU noise and
//! position fixes, currents): a robot driven back and forth between two goals is never flagged
//! while healthy; after a silent propulsion stop its status reports `FAULT_PROPULSION`
//! within seconds, and the formation reads that status as a propulsion fault. A failed
//! thruster (the other three compensate) is `FAULT_THRUSTER`, never `FAULT_PROPULSION`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use driver::{DriverConfig, RobotDriver};
use formation::engine::DriverReport;
use lcm_types::shoal::{RobotStatus, Setpoint};
use sim_backend::{shared, FaultKind, SimConfig, SimRobot, World};

const ID: i32 = 0;
const STEP_US: i64 = 10_000;

fn setpoint(utime: i64, x_m: f64, y_m: f64) -> Setpoint {
    Setpoint {
        utime,
        robot_id: ID,
        mode: Setpoint::POSITION,
        position_in_world_m: [x_m, y_m, -1.0],
        velocity_in_world_m_s: [0.0; 3],
        heading_rad: 0.0,
        max_speed_m_s: 0.3,
    }
}

/// Drives robot 0 for `end_s` between (4, 0) and (0, 2), switching every 15 s, with `fault`
/// switched on at `fault_at_s` and 0.05 m/s of current. Returns the first time (µs) the
/// status reported `FAULT_PROPULSION`, the last status, and how close the robot came to
/// each goal (m).
fn drive(fault: Option<(FaultKind, f64)>, end_s: f64) -> (Option<i64>, RobotStatus, [f64; 2]) {
    let mut cfg = SimConfig::default();
    cfg.current.uniform_in_world_m_s = [0.05, 0.0];
    let world = shared(World::new(cfg).unwrap());
    let sim = SimRobot::new(world.clone(), 0)
        .unwrap()
        .self_advancing(true);
    let mut driver = RobotDriver::new(sim, DriverConfig::new(ID)).unwrap();
    let mut first = None;
    let mut now = 0;
    let mut status = driver.status(0);
    let mut closest_m = [f64::INFINITY; 2];
    while now <= (end_s * 1e6) as i64 {
        if let Some((kind, at_s)) = fault {
            if now == (at_s * 1e6) as i64 {
                world.lock().unwrap().set_fault(0, kind, true).unwrap();
            }
        }
        if now % 100_000 == 0 {
            let leg = (now / 15_000_000) % 2 == 0;
            let (x, y) = if leg { (4.0, 0.0) } else { (0.0, 2.0) };
            driver.handle_setpoint(&setpoint(now, x, y)).unwrap();
        }
        driver.step(now);
        if let Some(p) = driver.pose() {
            let at = p.position_in_world_m;
            for (k, (x, y)) in [(4.0, 0.0), (0.0, 2.0)].into_iter().enumerate() {
                let d = ((at.x - x).powi(2) + (at.y - y).powi(2)).sqrt();
                closest_m[k] = closest_m[k].min(d);
            }
        }
        if now % 200_000 == 0 {
            status = driver.status(now);
            if status.fault_flags & RobotStatus::FAULT_PROPULSION != 0 && first.is_none() {
                first = Some(now);
            }
        }
        now += STEP_US;
    }
    (first, status, closest_m)
}

#[test]
fn a_healthy_robot_turning_and_braking_in_a_current_is_never_flagged() {
    let (first, status, closest_m) = drive(None, 90.0);
    assert_eq!(first, None, "false propulsion alarm");
    assert!(
        closest_m.iter().all(|d| *d < 0.3),
        "it drove: {closest_m:?}"
    );
    let i = status
        .counter_names
        .iter()
        .position(|n| n == formation::engine::PROPULSION_WATCH_COUNTER)
        .expect("the driver shows its watch under the formation's counter name");
    assert_eq!(status.counter_values[i], 0);
    assert_eq!(DriverReport::from_status(&status), DriverReport::Driving);
}

#[test]
fn a_silent_propulsion_stop_is_reported_within_seconds() {
    for at_s in [7.0, 16.0, 33.0] {
        let (first, status, _) = drive(Some((FaultKind::PropulsionStop, at_s)), at_s + 10.0);
        let first = first.unwrap_or_else(|| panic!("stop at {at_s} s not reported"));
        let latency_s = (first as f64) * 1e-6 - at_s;
        assert!(
            latency_s > 0.0 && latency_s < 3.0,
            "stop at {at_s} s reported {latency_s} s later"
        );
        assert_eq!(status.health, RobotStatus::HEALTH_FAILED);
        assert_eq!(
            DriverReport::from_status(&status),
            DriverReport::PropulsionFault
        );
    }
}

#[test]
fn a_failed_thruster_is_not_a_propulsion_fault() {
    let (first, status, closest_m) = drive(
        Some((FaultKind::ThrusterFailure { thruster: 1 }, 10.0)),
        60.0,
    );
    assert_eq!(first, None, "one dead pump read as a dead robot");
    assert_ne!(status.fault_flags & RobotStatus::FAULT_THRUSTER, 0);
    // Three pumps still drive it (more slowly: the allocation does not know the dead one).
    assert!(
        closest_m[0] < 0.3 && closest_m[1] < 1.0,
        "three pumps drove: {closest_m:?}"
    );
}
