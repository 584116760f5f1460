//! Shared helpers for the black-box tests.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_backend::{ObstacleConfig, SimConfig, World};

/// A tank with three obstacles (one appearing later) and the default 3 robots.
pub fn busy_config(seed: u64) -> SimConfig {
    SimConfig {
        seed,
        obstacles: vec![
            ObstacleConfig {
                id: 1,
                position_in_world_m: [2.0, 0.0],
                radius_m: 0.5,
                appear_at_s: 0.0,
                vanish_at_s: None,
            },
            ObstacleConfig {
                id: 2,
                position_in_world_m: [0.0, 3.0],
                radius_m: 0.8,
                appear_at_s: 5.0,
                vanish_at_s: None,
            },
            ObstacleConfig {
                id: 3,
                position_in_world_m: [5.0, -2.0],
                radius_m: 0.3,
                appear_at_s: 0.0,
                vanish_at_s: Some(30.0),
            },
        ],
        ..SimConfig::default()
    }
}

/// Random commands: new thrusts and servo angles for every robot every `hold_steps`.
pub struct RandomDriver {
    rng: ChaCha8Rng,
    hold_steps: u64,
    max_thrust_n: f64,
}

impl RandomDriver {
    pub fn new(seed: u64, hold_steps: u64, max_thrust_n: f64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            hold_steps,
            max_thrust_n,
        }
    }

    /// Sets commands when due; call before each step.
    pub fn drive(&mut self, world: &mut World) {
        if world.step_count() % self.hold_steps != 0 {
            return;
        }
        for i in 0..world.num_robots() {
            let mut t = [0.0; 4];
            for x in &mut t {
                *x = self.rng.gen_range(-self.max_thrust_n..=self.max_thrust_n);
            }
            let mut a = [0.0; 8];
            for x in &mut a {
                *x = self.rng.gen_range(-1.6..=1.6);
            }
            world.set_thrust_command(i, t).unwrap();
            world.set_servo_command(i, a).unwrap();
        }
    }
}
