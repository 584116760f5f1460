//! The whole chain (validation -> controller -> allocation -> actuators) closes the loop on a
//! double-integrator plant written here. (sim-backend tests against full dynamics.)
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{fake_backend, position_setpoint, FakeBackend, Plant};
use driver::{DriverConfig, RobotDriver};
use lcm_types::shoal::Setpoint;
use nalgebra::Vector3;

const STEP_US: i64 = 10_000;

/// Runs `seconds` of closed loop, sending `setpoint(t)` at 10 Hz; returns the max
/// horizontal speed seen.
fn run(
    driver: &mut RobotDriver<FakeBackend>,
    plant: &mut Plant,
    seconds: f64,
    setpoint: &dyn Fn(i64) -> Setpoint,
) -> f64 {
    let steps = (seconds * 1e6) as i64 / STEP_US;
    let mut max_speed: f64 = 0.0;
    let t0 = driver.now_utime().map_or(0, |t| t + STEP_US);
    for k in 0..steps {
        let t = t0 + k * STEP_US;
        driver.backend_mut().imu.queue.push_back(plant.imu(t));
        if t % 100_000 == 0 {
            driver.handle_setpoint(&setpoint(t)).unwrap();
        }
        driver.step(t);
        plant.step(
            &driver.last_thrust_n(),
            &driver.last_angle_rad(),
            STEP_US as f64 * 1e-6,
        );
        let v = plant.velocity_in_world_m_s;
        max_speed = max_speed.max(v.x.hypot(v.y));
    }
    max_speed
}

#[test]
fn reaches_a_waypoint_within_speed_limit() {
    let mut driver = RobotDriver::new(fake_backend(), DriverConfig::new(1)).unwrap();
    let mut plant = Plant::new(Vector3::new(0.0, 0.0, -1.0), 0.0);
    let goal = [5.0, 3.0, -2.0];
    let max_speed = run(&mut driver, &mut plant, 60.0, &|t| {
        position_setpoint(1, t, goal, 1.0, 0.3)
    });
    let err = (plant.position_in_world_m - Vector3::from(goal)).norm();
    assert!(
        err < 0.05,
        "final position error {err} m, at {}",
        plant.position_in_world_m
    );
    assert!(plant.velocity_in_world_m_s.norm() < 0.02);
    assert!(
        (plant.heading_rad - 1.0).abs() < 0.02,
        "heading {}",
        plant.heading_rad
    );
    // Capped at the setpoint's 0.3 m/s (small overshoot of the inner loop allowed).
    assert!(max_speed <= 0.3 * 1.1, "max speed {max_speed}");
    assert!(max_speed > 0.25, "never got up to speed: {max_speed}");
    assert_eq!(driver.counters().failsafe_entries, 0);
    assert!(common::commands_within_limits(driver.backend()));
}

#[test]
fn hold_rejects_a_constant_current() {
    let mut driver = RobotDriver::new(fake_backend(), DriverConfig::new(1)).unwrap();
    let mut plant = Plant::new(Vector3::new(2.0, -1.0, -3.0), 0.5);
    plant.disturbance_in_world_n = Vector3::new(1.5, -0.8, 0.3);
    plant.linear_drag_n_s_m = 5.0;
    let hold = |t| Setpoint {
        utime: t,
        robot_id: 1,
        mode: Setpoint::HOLD,
        ..Default::default()
    };
    run(&mut driver, &mut plant, 90.0, &hold);
    // The integral term removes the steady error the current would cause.
    let err = (plant.position_in_world_m - Vector3::new(2.0, -1.0, -3.0)).norm();
    assert!(err < 0.03, "hold error {err} m");
    assert!((plant.heading_rad - 0.5).abs() < 0.02);
}

#[test]
fn tracks_velocity_and_holds_depth() {
    let mut driver = RobotDriver::new(fake_backend(), DriverConfig::new(1)).unwrap();
    let mut plant = Plant::new(Vector3::new(0.0, 0.0, -2.0), 0.0);
    plant.disturbance_in_world_n = Vector3::new(0.0, 0.0, -0.5); // slightly heavy
    let vel = |t| Setpoint {
        utime: t,
        robot_id: 1,
        mode: Setpoint::VELOCITY,
        velocity_in_world_m_s: [0.1, -0.2, 0.0],
        heading_rad: -0.3,
        ..Default::default()
    };
    run(&mut driver, &mut plant, 40.0, &vel);
    let v = plant.velocity_in_world_m_s;
    assert!(
        (v.x - 0.1).abs() < 0.01 && (v.y + 0.2).abs() < 0.01,
        "velocity {v}"
    );
    assert!(
        (plant.position_in_world_m.z + 2.0).abs() < 0.05,
        "depth {}",
        plant.position_in_world_m.z
    );
}

#[test]
fn stop_mode_and_then_resume() {
    let mut driver = RobotDriver::new(fake_backend(), DriverConfig::new(1)).unwrap();
    let mut plant = Plant::new(Vector3::zeros(), 0.0);
    run(&mut driver, &mut plant, 5.0, &|t| {
        position_setpoint(1, t, [3.0, 0.0, 0.0], 0.0, 0.3)
    });
    assert!(plant.velocity_in_world_m_s.x > 0.1);
    let stop = |t| Setpoint {
        utime: t,
        robot_id: 1,
        mode: Setpoint::STOP,
        ..Default::default()
    };
    run(&mut driver, &mut plant, 1.0, &stop);
    assert_eq!(driver.last_thrust_n(), [0.0; 4]);
    assert!(!driver.failsafe(), "STOP is a command, not a failsafe");
}
