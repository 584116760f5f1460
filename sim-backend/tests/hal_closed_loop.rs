//! hal's robot driver closing the loop over the simulated robot: checks that frames, servo
//! conventions and thruster geometry agree between hal and the sim.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use driver::{DriverConfig, RobotDriver};
use lcm_types::shoal::Setpoint;
use sim_backend::{lock, shared, SimConfig, SimRobot, World};

fn setpoint(utime: i64, x: f64, y: f64, z: f64, heading_rad: f64) -> Setpoint {
    Setpoint {
        utime,
        robot_id: 0,
        mode: Setpoint::POSITION,
        position_in_world_m: [x, y, z],
        velocity_in_world_m_s: [0.0; 3],
        heading_rad,
        max_speed_m_s: 0.3,
    }
}

#[test]
fn driver_brings_the_sim_robot_to_a_position_setpoint() {
    let world = shared(World::new(SimConfig::default()).unwrap());
    let backend = SimRobot::new(world.clone(), 0)
        .unwrap()
        .self_advancing(true);
    let mut driver = RobotDriver::new(backend, DriverConfig::new(0)).unwrap();
    let target = (3.0, 1.5, -1.5, 0.8);
    let mut now = 0;
    while now <= 90_000_000 {
        driver.step(now);
        if now % 100_000 == 0 {
            driver
                .handle_setpoint(&setpoint(now, target.0, target.1, target.2, target.3))
                .unwrap();
        }
        now += 10_000;
    }
    let w = lock(&world).unwrap();
    let s = w.robot(0).unwrap().state;
    let p = s.position_in_world_m;
    let err = ((p.x - target.0).powi(2) + (p.y - target.1).powi(2)).sqrt();
    assert!(err < 0.3, "horizontal error {err} at {p:?}");
    assert!((p.z - target.2).abs() < 0.3, "depth {}", p.z);
    let dh = sim_backend::dynamics::wrap_angle_rad(s.heading_rad - target.3);
    assert!(dh.abs() < 0.2, "heading error {dh}");
    assert!(!driver.failsafe());
    assert_eq!(w.robot(0).unwrap().commands.rejected, 0);
}

/// Campaign finding (RELIABILITY.md): a failed thruster read 0 N in its feedback but the driver
/// never looked, so `FAULT_THRUSTER` was never raised. It must be raised within about the
/// dead time, and never for a healthy robot.
#[test]
fn a_dead_thruster_raises_fault_thruster_and_a_healthy_one_never_does() {
    use driver::thruster_watch::DEAD_TIME_US;
    use lcm_types::shoal::RobotStatus;
    use sim_backend::FaultKind;

    let world = shared(World::new(SimConfig::default()).unwrap());
    let backend = SimRobot::new(world.clone(), 0)
        .unwrap()
        .self_advancing(true);
    let mut driver = RobotDriver::new(backend, DriverConfig::new(0)).unwrap();
    let fail_at = 20_000_000;
    let mut flagged_at = None;
    let mut now = 0;
    while now <= 30_000_000 {
        if now == fail_at {
            lock(&world)
                .unwrap()
                .set_fault(0, FaultKind::ThrusterFailure { thruster: 2 }, true)
                .unwrap();
        }
        driver.step(now);
        if now % 100_000 == 0 {
            // A target that keeps moving keeps every thruster working.
            let x = 0.02 * now as f64 * 1e-6;
            driver
                .handle_setpoint(&setpoint(now, x, 0.5, -1.5, 0.0))
                .unwrap();
        }
        let thruster = driver.fault_flags(now) & RobotStatus::FAULT_THRUSTER != 0;
        if now < fail_at {
            assert!(!thruster, "FAULT_THRUSTER at {now} us on a healthy robot");
        } else if thruster && flagged_at.is_none() {
            flagged_at = Some(now);
        }
        now += 10_000;
    }
    let at = flagged_at.expect("the dead thruster was never flagged");
    assert!(
        at - fail_at <= DEAD_TIME_US + 200_000,
        "flagged {} us after the failure",
        at - fail_at
    );
    assert!(driver.status(now).health == RobotStatus::HEALTH_FAILED);
}
