//! Real-time factor of the lockstep sim (no modules, sensing on) with 3 and 50 robots,
//! against a baseline measured in the same process: bare RK4 dynamics of one robot.
//!
//! One criterion iteration = one simulated second (100 steps of 10 ms), reported with
//! `Throughput::Elements(1)`, so criterion's "elem/s" is directly the real-time factor
//! (simulated seconds per wall-clock second). After criterion, a summary prints the factors
//! and their ratios to the baseline.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use criterion::{black_box, BenchmarkId, Criterion, Throughput};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_backend::dynamics::{Dynamics, RigidState, Wrench};
use sim_backend::{Bounds, ObstacleConfig, SimConfig, SurParams, World};
use std::time::{Duration, Instant};

const STEPS_PER_SIM_SECOND: u64 = 100;

/// A world like a mission's: default physics, current, turbulence, IMU and sensing, a tank
/// big enough for `n` robots on a 1.5 m grid, and 12 obstacles among them.
fn world(n: usize) -> World {
    let mut cfg = SimConfig {
        seed: 7,
        bounds: Bounds::Tank {
            min_in_world_m: [-5.0, -5.0],
            max_in_world_m: [20.0, 20.0],
        },
        ..SimConfig::default()
    }
    .with_grid_robots(n, 1.5);
    cfg.obstacles = (0..12)
        .map(|i| ObstacleConfig {
            id: i,
            position_in_world_m: [0.75 + 1.5 * (i % 4) as f64, 0.75 + 3.0 * (i / 4) as f64],
            radius_m: 0.25,
            appear_at_s: 0.0,
            vanish_at_s: None,
        })
        .collect();
    World::new(cfg).expect("bench config is valid")
}

/// Commands like a 50 Hz controller: new random thrusts and angles every 2 steps.
struct Driver(ChaCha8Rng);

impl Driver {
    fn drive(&mut self, w: &mut World) {
        if w.step_count() % 2 != 0 {
            return;
        }
        for i in 0..w.num_robots() {
            let t: [f64; 4] = std::array::from_fn(|_| self.0.gen_range(-1.0..1.0));
            let a: [f64; 8] = std::array::from_fn(|_| self.0.gen_range(-0.3..0.3));
            let _ = w.set_thrust_command(i, t);
            let _ = w.set_servo_command(i, a);
        }
    }
}

fn sim_second(w: &mut World, d: &mut Driver) {
    for _ in 0..STEPS_PER_SIM_SECOND {
        d.drive(w);
        w.step();
        // Drain like a runner would (publishes SHOAL_COLLISION).
        black_box(w.drain_collisions());
    }
}

fn bare_second(d: &Dynamics, s: &mut RigidState) {
    let w = Wrench {
        force_in_body_n: Vector3::new(1.0, 0.2, 0.0),
        torque_z_n_m: 0.01,
    };
    let water = Vector3::new(0.01, 0.0, 0.0);
    for _ in 0..STEPS_PER_SIM_SECOND {
        *s = d.step_rk4(black_box(s), &w, &water, 0.01);
    }
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_seconds");
    g.throughput(Throughput::Elements(1));
    let dynamics = Dynamics::new(&SurParams::default());
    g.bench_function("baseline_bare_dynamics_1_robot", |b| {
        let mut s = RigidState::default();
        b.iter(|| bare_second(&dynamics, &mut s))
    });
    for n in [3usize, 50] {
        g.bench_with_input(
            BenchmarkId::new("world_lockstep_sensing_on", n),
            &n,
            |b, &n| {
                let mut w = world(n);
                let mut d = Driver(ChaCha8Rng::seed_from_u64(1));
                b.iter(|| sim_second(&mut w, &mut d))
            },
        );
    }
    g.finish();
}

/// Sim seconds per wall second over at least `min_wall`.
fn rtf(mut f: impl FnMut(), min_wall: Duration) -> f64 {
    f(); // warm up
    let start = Instant::now();
    let mut sim_s = 0u64;
    while start.elapsed() < min_wall {
        f();
        sim_s += 1;
    }
    sim_s as f64 / start.elapsed().as_secs_f64()
}

/// Best-of-rounds real-time factors: the machine is shared, so each configuration is measured
/// in several short rounds, interleaved with the others, and the best round counts (the one
/// least disturbed by other processes).
fn summary(quick: bool) {
    let (rounds, wall) = if quick {
        (1, Duration::from_millis(50))
    } else {
        (8, Duration::from_millis(500))
    };
    let dynamics = Dynamics::new(&SurParams::default());
    let mut s = RigidState::default();
    let mut worlds: Vec<(usize, World, Driver)> = [3usize, 50]
        .iter()
        .map(|&n| (n, world(n), Driver(ChaCha8Rng::seed_from_u64(1))))
        .collect();
    let mut base: f64 = 0.0;
    let mut best = vec![0.0f64; worlds.len()];
    for _ in 0..rounds {
        base = base.max(rtf(|| bare_second(&dynamics, &mut s), wall));
        for (slot, (_, w, d)) in best.iter_mut().zip(worlds.iter_mut()) {
            *slot = slot.max(rtf(|| sim_second(w, d), wall));
        }
    }
    println!(
        "\nsim-backend real-time factor (sim time / wall time, one core, best of {rounds} rounds):"
    );
    if cfg!(debug_assertions) || quick {
        println!("  (smoke run: debug build or test mode, not a measurement; use `cargo bench`)");
    }
    println!("  baseline bare RK4 dynamics, 1 robot: {base:>12.0} x");
    for ((n, _, _), f) in worlds.iter().zip(best) {
        println!(
            "  world, {n:>2} robots, sensing on:        {f:>12.0} x   ({:.3} of baseline/{n}, {:.4} of baseline)",
            f / (base / *n as f64),
            f / base
        );
    }
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` does not (criterion's test mode):
    // then the summary only smoke-tests for a moment.
    let quick = !std::env::args().any(|a| a == "--bench");
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    c.final_summary();
    summary(quick);
}
