//! Obstacle-feed statistics: range, latency, dropouts and noise match the configuration.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use sim_backend::current::CurrentConfig;
use sim_backend::sensing::SensingConfig;
use sim_backend::{Bounds, FaultKind, ObstacleConfig, SimConfig, World};

fn obstacle(id: i32, x: f64, radius_m: f64, appear_at_s: f64) -> ObstacleConfig {
    ObstacleConfig {
        id,
        position_in_world_m: [x, 0.0],
        radius_m,
        appear_at_s,
        vanish_at_s: None,
    }
}

fn still_world(sensing: SensingConfig, obstacles: Vec<ObstacleConfig>, seed: u64) -> World {
    let cfg = SimConfig {
        seed,
        bounds: Bounds::OpenWater,
        water_depth_m: None,
        current: CurrentConfig::still(),
        sensing,
        obstacles,
        ..SimConfig::default()
    }
    .with_grid_robots(1, 1.0);
    World::new(cfg).unwrap()
}

struct Seen {
    latency_s: Vec<f64>,
    dx: Vec<f64>,
    dr: Vec<f64>,
    ids: Vec<i32>,
    sense_utimes: Vec<i64>,
}

/// Runs `seconds`, polling every step, and collects what robot 0 received.
fn collect(w: &mut World, seconds: f64, true_x: f64, true_r: f64) -> Seen {
    let mut s = Seen {
        latency_s: vec![],
        dx: vec![],
        dr: vec![],
        ids: vec![],
        sense_utimes: vec![],
    };
    let end = (seconds * 1e6) as i64;
    while w.utime() < end {
        w.step();
        let now = w.utime();
        for r in w.poll_obstacles(0, now).unwrap() {
            assert!(r.utime <= now);
            s.latency_s.push((now - r.utime) as f64 * 1e-6);
            s.ids.push(r.obstacle_id);
            s.sense_utimes.push(r.utime);
            if r.obstacle_id == 1 {
                s.dx.push(r.position_in_world_m.x - true_x);
                s.dr.push(r.radius_m - true_r);
            }
        }
    }
    s
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

#[test]
fn range_latency_dropout_and_noise_match_the_config() {
    let cfg = SensingConfig {
        range_m: 2.0,
        scan_rate_hz: 10.0,
        latency_s: 0.15,
        latency_jitter_s: 0.05,
        dropout_probability: 0.2,
        position_noise_std_m: 0.03,
        radius_noise_std_m: 0.01,
        ..SensingConfig::default()
    };
    // Robot at the origin. Obstacle 1: edge at 1.9 m (in range). Obstacle 2: edge at 2.1 m.
    let obstacles = vec![obstacle(1, 2.4, 0.5, 0.0), obstacle(2, -2.6, 0.5, 0.0)];
    let mut w = still_world(cfg, obstacles, 17);
    let seen = collect(&mut w, 1000.0, 2.4, 0.5);
    let stats = w.sensing_stats(0).unwrap();

    // Range: only obstacle 1 is ever reported.
    assert!(seen.ids.iter().all(|id| *id == 1));
    // 10 Hz for 1000 s, plus the scan at t = 0.
    assert_eq!(stats.scans, 10_001);
    assert_eq!(stats.in_range, stats.scans);

    // Dropout: binomial, n = 10001, p = 0.2 -> sd 0.004; allow 4 sd.
    let drop_rate = stats.dropped as f64 / stats.in_range as f64;
    assert!((drop_rate - 0.2).abs() < 0.016, "drop rate {drop_rate}");
    // Everything not dropped and delivered in time was received.
    let delivered = seen.ids.len() as u64;
    assert!(delivered + 3 >= stats.queued && delivered <= stats.queued);

    // Latency: uniform in [0.10, 0.20] s, observed on a 10 ms polling grid (rounded up).
    let lo = seen.latency_s.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = seen.latency_s.iter().cloned().fold(0.0, f64::max);
    assert!(
        lo >= 0.1 - 1e-9 && hi <= 0.21 + 1e-9,
        "latency range {lo}..{hi}"
    );
    let m = mean(&seen.latency_s);
    assert!((m - 0.155).abs() < 0.004, "mean latency {m}");
    // Uniform of width 0.1 has sd 0.0289 (+ grid rounding).
    let sd = std(&seen.latency_s);
    assert!((sd - 0.0289).abs() < 0.004, "latency sd {sd}");

    // Noise: unbiased, with the configured std (n ~ 8000: 5 % tolerance is > 4 sd).
    assert!(mean(&seen.dx).abs() < 0.002);
    assert!(
        (std(&seen.dx) - 0.03).abs() < 0.0015,
        "position sd {}",
        std(&seen.dx)
    );
    assert!(mean(&seen.dr).abs() < 0.001);
    assert!(
        (std(&seen.dr) - 0.01).abs() < 0.0005,
        "radius sd {}",
        std(&seen.dr)
    );

    // Reports are stamped with their scan time: multiples of 100 ms.
    assert!(seen.sense_utimes.iter().all(|u| u % 100_000 == 0));
}

#[test]
fn obstacles_appear_on_schedule() {
    let cfg = SensingConfig {
        latency_jitter_s: 0.0,
        dropout_probability: 0.0,
        ..SensingConfig::default()
    };
    let mut w = still_world(cfg, vec![obstacle(5, 1.0, 0.3, 2.0)], 1);
    let seen = collect(&mut w, 4.0, 1.0, 0.3);
    let first = *seen.sense_utimes.iter().min().unwrap();
    assert_eq!(first, 2_000_000, "first sensed exactly when it appears");
    assert_eq!(w.truth().obstacles.len(), 1);
}

#[test]
fn dropout_one_silences_and_zero_never_drops() {
    let obstacles = vec![obstacle(1, 1.5, 0.5, 0.0)];
    let all_lost = SensingConfig {
        dropout_probability: 1.0,
        ..SensingConfig::default()
    };
    let mut w = still_world(all_lost, obstacles.clone(), 2);
    assert!(collect(&mut w, 20.0, 1.5, 0.5).ids.is_empty());
    let none_lost = SensingConfig {
        dropout_probability: 0.0,
        ..SensingConfig::default()
    };
    let mut w = still_world(none_lost, obstacles, 2);
    let n = collect(&mut w, 20.0, 1.5, 0.5).ids.len();
    // 201 scans, the last ~2 still in flight.
    assert!((199..=201).contains(&n), "{n}");
}

#[test]
fn silent_feed_fault_stops_reports_and_recovers() {
    let obstacles = vec![obstacle(1, 1.5, 0.5, 0.0)];
    let cfg = SensingConfig {
        dropout_probability: 0.0,
        ..SensingConfig::default()
    };
    let mut w = still_world(cfg, obstacles, 2);
    assert!(!collect(&mut w, 2.0, 1.5, 0.5).ids.is_empty());
    w.set_fault(0, FaultKind::ObstacleFeedSilent, true).unwrap();
    assert!(collect(&mut w, 12.0, 1.5, 0.5).ids.is_empty());
    w.set_fault(0, FaultKind::ObstacleFeedSilent, false)
        .unwrap();
    assert!(!collect(&mut w, 14.0, 1.5, 0.5).ids.is_empty());
}
