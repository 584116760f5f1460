//! V-mode tracking on a curved virtual-leader path, and the optional switch back to V.
//!
//! The paper's followers drift visibly; here the virtual leader slows down when the worst
//! formation error grows, so robots that cannot keep up (outer robot on a turn, capped speed)
//! stay close to their slots. Compared with the same run without the slowdown.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{on_slots, Sim};
use formation::config::FormationConfig;
use formation::mode::Mode;
use nalgebra::Vector2;

fn arc_path() -> Vec<Vector2<f64>> {
    // East 4 m, a left quarter turn of radius 3 m, then north.
    let mut p = vec![Vector2::new(-2.0, 0.0), Vector2::new(4.0, 0.0)];
    for k in 1..=40 {
        let a = -std::f64::consts::FRAC_PI_2 + k as f64 / 40.0 * std::f64::consts::FRAC_PI_2;
        p.push(Vector2::new(4.0 + 3.0 * a.cos(), 3.0 + 3.0 * a.sin()));
    }
    p.push(Vector2::new(7.0, 30.0));
    p
}

/// (rms, max) of the V distance error over all robots, over the run.
fn run(cfg: FormationConfig) -> (f64, f64) {
    let start = on_slots(&cfg, (0.0, 0.0), 0.0);
    let mut sim = Sim::new(cfg, &start);
    sim.vl_path = arc_path();
    sim.speed_cap_m_s = 0.24; // barely faster than the virtual leader's 0.2 m/s
    sim.goal(7.0, 30.0, 0.5);
    sim.run_s(70.0);
    assert_eq!(sim.mode(), Mode::V);
    let vl = sim.last.as_ref().unwrap().snapshot.virtual_leader_m;
    assert!(
        vl.y > 5.0,
        "the virtual leader did not get round the turn: {vl:?}"
    );
    let mut rms2 = 0.0;
    let mut max: f64 = 0.0;
    for m in sim.engine.metrics().values() {
        rms2 += m.v_distance_m.rms().powi(2);
        max = max.max(m.v_distance_m.max_abs());
    }
    ((rms2 / sim.engine.metrics().len() as f64).sqrt(), max)
}

#[test]
fn slowdown_keeps_stragglers_in_formation() {
    let base = FormationConfig {
        robot_ids: vec![0, 1, 2],
        ..FormationConfig::default()
    };
    let with = run(base.clone());
    let without = run(FormationConfig {
        vl_slowdown_error_m: 100.0,
        vl_crawl_error_m: 101.0,
        ..base
    });
    println!(
        "V error on a 3 m radius turn, robots capped at 0.24 m/s: with slowdown rms {:.3} m max {:.3} m; without rms {:.3} m max {:.3} m",
        with.0, with.1, without.0, without.1
    );
    assert!(with.1 < 0.6, "max error with slowdown {}", with.1);
    assert!(
        with.1 < 0.7 * without.1,
        "slowdown did not help: {with:?} vs {without:?}"
    );
    assert!(with.0 < without.0);
}

#[test]
fn switch_back_to_v_after_clear_time() {
    let cfg = FormationConfig {
        robot_ids: vec![0, 1, 2],
        mode: formation::mode::ModeConfig {
            switch_back: true,
            clear_time_s: 8.0,
            ..Default::default()
        },
        ..FormationConfig::default()
    };
    let start = on_slots(&cfg, (0.0, 0.0), 0.0);
    let mut sim = Sim::new(cfg, &start);
    sim.goal(60.0, 0.0, 0.5);
    assert!(sim.run_until(5.0, |s| s.mode() == Mode::V));
    sim.run_s(2.0);
    let vl = sim.last.as_ref().unwrap().snapshot.virtual_leader_m;
    sim.leader_path = vec![
        vl,
        vl + Vector2::new(4.0, 0.0),
        vl + Vector2::new(6.0, -1.8),
        vl + Vector2::new(8.0, -1.8),
        vl + Vector2::new(10.0, 0.0),
        Vector2::new(60.0, 0.0),
    ];
    sim.engine
        .observe_obstacle(1, vl + Vector2::new(7.0, 0.2), 0.6);
    assert!(sim.run_until(1.0, |s| s.mode() == Mode::Line));
    let switched = sim.now_us;
    // Past the obstacle (more than switch distance behind everyone) and clear for 8 s: back to V.
    assert!(
        sim.run_until(120.0, |s| s.mode() == Mode::V),
        "never switched back"
    );
    let back = sim.now_us;
    let leader_x = sim.pos[&0].x;
    let obstacle_x = vl.x + 7.0;
    println!("line at {switched}, back to V at {back}, leader x {leader_x:.1}, obstacle x {obstacle_x:.1}");
    assert!(back - switched >= 8_000_000);
    assert!(sim
        .pos
        .values()
        .all(|p| (p - (vl + Vector2::new(7.0, 0.2))).norm() > 3.0 + 0.6));
    // The team re-forms and moves on in V without collisions or faults.
    sim.run_s(30.0);
    assert_eq!(sim.mode(), Mode::V);
    let out = sim.last.clone().unwrap();
    assert_eq!(out.snapshot.leader_id, -1);
    assert!(
        out.snapshot.error_m.iter().all(|&e| e < 0.5),
        "{:?}",
        out.snapshot.error_m
    );
    assert!(out.snapshot.fault_flags.iter().all(|&f| f == 0));
    assert!(sim.min_pair_m > 0.4, "min pair {}", sim.min_pair_m);
}

#[test]
fn v_commands_carry_the_virtual_leaders_velocity_as_feed_forward() {
    use formation::engine::Command;
    let cfg = FormationConfig {
        robot_ids: vec![0, 1, 2],
        ..FormationConfig::default()
    };
    let cruise = cfg.vl_speed_m_s;
    let start = on_slots(&cfg, (0.0, 0.0), 0.0);
    let mut sim = Sim::new(cfg, &start);
    // A straight path east: once cruising, every slot moves like the virtual leader.
    sim.vl_path = vec![Vector2::new(-2.0, 0.0), Vector2::new(60.0, 0.0)];
    sim.goal(60.0, 0.0, 0.5);
    sim.run_s(30.0);
    assert_eq!(sim.mode(), Mode::V);
    let mut checked = 0;
    for (id, cmd) in &sim.commands {
        let Command::Position { velocity_m_s, .. } = cmd else {
            panic!("robot {id}: {cmd:?}");
        };
        assert!(
            (velocity_m_s - Vector2::new(cruise, 0.0)).norm() < 0.02,
            "robot {id}: feed-forward {velocity_m_s:?}, cruise {cruise}"
        );
        checked += 1;
    }
    assert_eq!(checked, 3);
}
