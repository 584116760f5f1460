//! Same seed -> same run, bit for bit; different seed -> different run.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{busy_config, RandomDriver};
use proptest::prelude::*;
use sim_backend::{shared, SimConfig, SimRobot, World};

/// Everything observable in a run, as raw bits.
fn trace(cfg: SimConfig, steps: u64) -> Vec<u64> {
    let mut w = World::new(cfg).unwrap();
    let mut driver = RandomDriver::new(5, 37, 4.0);
    let mut out = Vec::new();
    for _ in 0..steps {
        driver.drive(&mut w);
        w.step();
        let now = w.utime();
        for i in 0..w.num_robots() {
            let s = w.robot(i).unwrap().state;
            out.extend(s.position_in_world_m.iter().map(|v| v.to_bits()));
            out.extend(s.velocity_in_world_m_s.iter().map(|v| v.to_bits()));
            out.push(s.heading_rad.to_bits());
            out.push(s.yaw_rate_rad_s.to_bits());
            if let Some(r) = w.read_imu(i, now).unwrap() {
                out.push(r.utime as u64);
                out.extend(r.position_in_world_m.iter().map(|v| v.to_bits()));
                out.extend(r.linear_accel_in_body_m_s2.iter().map(|v| v.to_bits()));
                out.extend(r.angular_rate_in_body_rad_s.iter().map(|v| v.to_bits()));
                out.extend(
                    r.orientation_body_to_world
                        .coords
                        .iter()
                        .map(|v| v.to_bits()),
                );
            }
            for o in w.poll_obstacles(i, now).unwrap() {
                out.push(o.utime as u64);
                out.push(o.obstacle_id as u64);
                out.extend(o.position_in_world_m.iter().map(|v| v.to_bits()));
                out.push(o.radius_m.to_bits());
            }
            out.push(w.read_depth_m(i).unwrap().to_bits());
        }
        for c in w.drain_collisions() {
            out.push(c.utime as u64);
            out.push(c.robot as u64);
            out.push(c.other_id as u64);
            out.push(c.depth_m.to_bits());
        }
    }
    out
}

#[test]
fn same_seed_same_bits() {
    let a = trace(busy_config(42), 6000);
    let b = trace(busy_config(42), 6000);
    assert_eq!(a.len(), b.len());
    assert!(a == b, "runs with the same seed diverged");
}

#[test]
fn different_seed_different_run() {
    let a = trace(busy_config(42), 2000);
    let b = trace(busy_config(43), 2000);
    assert_ne!(a, b);
}

#[test]
fn reads_do_not_perturb_the_ground_truth() {
    // Sensor streams are separate from physics: reading or not never changes the trajectory.
    let cfg = busy_config(7);
    let mut quiet = World::new(cfg.clone()).unwrap();
    let mut noisy = World::new(cfg).unwrap();
    let mut d1 = RandomDriver::new(1, 20, 3.0);
    let mut d2 = RandomDriver::new(1, 20, 3.0);
    for _ in 0..3000 {
        d1.drive(&mut quiet);
        d2.drive(&mut noisy);
        quiet.step();
        noisy.step();
        for i in 0..noisy.num_robots() {
            let now = noisy.utime();
            let _ = noisy.read_imu(i, now).unwrap();
            let _ = noisy.poll_obstacles(i, now).unwrap();
            let _ = noisy.read_depth_m(i).unwrap();
        }
    }
    assert_eq!(quiet.truth(), noisy.truth());
}

#[test]
fn hal_handles_and_direct_calls_agree() {
    use hal::{Backend, Thrusters};
    let cfg = busy_config(3);
    let mut direct = World::new(cfg.clone()).unwrap();
    let world = shared(World::new(cfg).unwrap());
    let mut robot = SimRobot::new(world.clone(), 1)
        .unwrap()
        .self_advancing(true);
    direct.set_thrust_command(1, [1.0, 0.5, -0.2, 0.0]).unwrap();
    robot
        .devices()
        .thrusters
        .set_thrusts_n([1.0, 0.5, -0.2, 0.0])
        .unwrap();
    direct.run_until(2_000_000);
    robot.advance_to(2_000_000).unwrap();
    assert_eq!(direct.truth(), sim_backend::lock(&world).unwrap().truth());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    #[test]
    fn any_seed_is_reproducible(seed in any::<u64>()) {
        prop_assert_eq!(trace(busy_config(seed), 300), trace(busy_config(seed), 300));
    }
}
