//! A backend that hands the driver a sensor reading stamped far in the future (a forged packet
//! on a bus link, a corrupt frame) must not carry off the driver's pose or obstacle reports:
//! the reading is counted (`imu_ahead_of_clock`, `obstacle_ahead_of_clock`) and ignored, and
//! the real samples after it are used. Found by `tests/tests/attacks_udpm.rs`: a forged
//! `SHOAL_SIM_IMU_<id>` stamped 2^62 became the pose's time and every real sample after it
//! was "stale".
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{fake_backend, Plant};
use driver::{DriverConfig, Outgoing, RobotDriver};
use hal::ObstacleReading;
use nalgebra::{Vector2, Vector3};

#[test]
fn a_far_future_sensor_reading_is_counted_and_the_real_ones_go_on() {
    let mut d = RobotDriver::new(fake_backend(), DriverConfig::new(0)).unwrap();
    let plant = Plant::new(Vector3::zeros(), 0.0);
    let mut forged = plant.imu(0);
    forged.utime = 1 << 62;
    let forged_obstacle = ObstacleReading {
        utime: 1 << 62,
        obstacle_id: 9,
        position_in_world_m: Vector2::new(1.0, 1.0),
        radius_m: 0.3,
    };
    let mut poses = Vec::new();
    for k in 1..=50 {
        let t = k * 10_000;
        let b = d.backend_mut();
        if k == 10 {
            // The backend delivers it now, whatever its stamp says (as the link did).
            b.imu.now = Some(forged.clone());
            b.obstacles.now.push(forged_obstacle);
        } else {
            b.imu.queue.push_back(plant.imu(t));
        }
        for m in d.step(t) {
            match m {
                Outgoing::Pose(p) => poses.push(p.utime),
                Outgoing::Obstacle(o) => panic!("forged obstacle published: {o:?}"),
                _ => {}
            }
        }
    }
    let c = d.counters();
    assert_eq!((c.imu_ahead_of_clock, c.obstacle_ahead_of_clock), (1, 1));
    assert_eq!(c.imu_bad_samples, 0, "no real sample was judged stale");
    assert!(poses.iter().all(|&t| t <= 500_000), "{poses:?}");
    assert_eq!(d.pose().unwrap().utime, 500_000);
}
