//! Long runs with random commands stay finite and inside the tank.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{busy_config, RandomDriver};
use sim_backend::{Bounds, World};

#[test]
fn one_hour_of_random_commands_stays_finite_and_in_the_tank() {
    let cfg = busy_config(11);
    let (min, max) = match &cfg.bounds {
        Bounds::Tank {
            min_in_world_m,
            max_in_world_m,
        } => (*min_in_world_m, *max_in_world_m),
        Bounds::OpenWater => unreachable!("busy_config is a tank"),
    };
    let floor = -cfg.water_depth_m.unwrap();
    let r = cfg.params.radius_m;
    let mut w = World::new(cfg).unwrap();
    let mut driver = RandomDriver::new(99, 50, 4.0);
    let mut imu_samples = 0u64;
    let mut reports = 0u64;
    let mut collisions = 0usize;
    let hour_us = 3_600_000_000;
    while w.utime() < hour_us {
        driver.drive(&mut w);
        w.step();
        for i in 0..w.num_robots() {
            let s = &w.robot(i).unwrap().state;
            assert!(s.is_finite(), "robot {i} at {} us: {s:?}", w.utime());
            let p = s.position_in_world_m;
            // Contacts are resolved within the step that detects them.
            assert!(
                p.x >= min[0] + r - 1e-9 && p.x <= max[0] - r + 1e-9,
                "x {p:?}"
            );
            assert!(
                p.y >= min[1] + r - 1e-9 && p.y <= max[1] - r + 1e-9,
                "y {p:?}"
            );
            assert!(p.z >= floor + r - 1e-9 && p.z <= 0.0, "z {p:?}");
            assert!(s.velocity_in_world_m_s.norm() < 3.0, "speed {s:?}");
        }
        if w.step_count() % 2 == 0 {
            for i in 0..w.num_robots() {
                if let Some(s) = w.read_imu(i, w.utime()).unwrap() {
                    assert!(s.is_finite());
                    imu_samples += 1;
                }
                for o in w.poll_obstacles(i, w.utime()).unwrap() {
                    assert!(o.is_valid());
                    reports += 1;
                }
            }
        }
        collisions += w.drain_collisions().len();
    }
    // 1 h at 50 Hz for 3 robots.
    assert_eq!(imu_samples, 3 * 180_000);
    assert!(reports > 0, "the robots wander into sensing range");
    assert!(collisions > 0, "random driving in a tank hits walls");
    assert_eq!(w.dropped_collision_events(), 0);
}
