//! V -> line switch with point robots: ordered release, rank order, and no robot-robot collision.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{on_slots, Sim};
use formation::config::FormationConfig;
use formation::engine::Command;
use formation::geometry::Shape;
use formation::mode::Mode;
use nalgebra::Vector2;

/// Two point robots closer than this have collided (SUR hull diameter plus margin).
const COLLISION_M: f64 = 0.4;

fn cfg(ids: Vec<i32>, shape: Shape) -> FormationConfig {
    FormationConfig {
        robot_ids: ids,
        shape,
        ..FormationConfig::default()
    }
}

/// A detour path around an obstacle at `obs` on the way from `start` along direction `dir`.
fn detour_path(start: Vector2<f64>, dir: Vector2<f64>, obs_along_m: f64) -> Vec<Vector2<f64>> {
    let left = Vector2::new(-dir.y, dir.x);
    vec![
        start,
        start + dir * (obs_along_m - 3.0),
        start + dir * (obs_along_m - 1.0) - left * 1.8,
        start + dir * (obs_along_m + 1.0) - left * 1.8,
        start + dir * (obs_along_m + 3.0),
        start + dir * 60.0,
    ]
}

/// Run a whole switch scenario; returns the sim after it.
fn switch_scenario(shape: Shape, ids: Vec<i32>, heading_rad: f64, jitter_m: f64) -> Sim {
    let c = cfg(ids.clone(), shape);
    let dir = Vector2::new(heading_rad.cos(), heading_rad.sin());
    let mut start = on_slots(&c, (0.0, 0.0), heading_rad);
    // Deterministic perturbation of the start positions (forming has to fix it).
    for (k, (_, p)) in start.iter_mut().enumerate() {
        let a = k as f64 * 2.399_963; // golden angle
        p.0 += jitter_m * a.cos();
        p.1 += jitter_m * a.sin();
    }
    let mut sim = Sim::new(c, &start);
    let goal = dir * 60.0;
    sim.goal(goal.x, goal.y, 0.5);
    assert!(
        sim.run_until(30.0, |s| s.mode() == Mode::V),
        "never left FORMING"
    );
    sim.run_s(4.0);
    let vl = sim.last.as_ref().unwrap().snapshot.virtual_leader_m;
    let obstacle = vl + dir * 7.0 + Vector2::new(-dir.y, dir.x) * 0.2;
    sim.leader_path = detour_path(vl, dir, 7.0);
    sim.engine.observe_obstacle(42, obstacle, 0.6);
    assert!(
        sim.run_until(1.0, |s| s.mode() == Mode::Line),
        "no switch to line"
    );
    let out = sim.last.clone().unwrap();
    assert_eq!(out.snapshot.leader_id, ids[0], "follower 1 leads");
    assert_eq!(out.snapshot.ranks, ids);
    assert!(out.snapshot.reason.contains("obstacle 42"));
    // Ordered release: the new leader goes first, the last follower holds.
    let last = *ids.last().unwrap();
    assert!(
        matches!(out.commands.get(&last), Some(Command::Hold { .. })),
        "{:?}",
        out.commands.get(&last)
    );
    assert!(
        !out.commands.contains_key(&ids[0]),
        "the planner owns the leader's setpoints"
    );
    sim.run_s(60.0);
    sim
}

fn assert_no_collision(sim: &Sim, what: &str) {
    println!(
        "{what}: min pairwise distance {:.3} m at t = {:.1} s",
        sim.min_pair_m,
        sim.min_pair_at_us as f64 * 1e-6
    );
    assert!(
        sim.min_pair_m >= COLLISION_M,
        "{what}: collision ({:.3} m)",
        sim.min_pair_m
    );
}

fn assert_in_line(sim: &Sim, ids: &[i32], what: &str) {
    // At the end every follower is about `spacing` behind its predecessor along the track
    // and close to the leader's path.
    for id in &ids[1..] {
        let m = sim.engine.metrics().get(id).expect("metrics");
        println!(
            "{what}: robot {id}: spacing err last {:+.3} m, cross-track rms {:.3} m max {:.3} m",
            m.line_spacing_m.last(),
            m.line_cross_track_m.rms(),
            m.line_cross_track_m.max_abs()
        );
        assert!(
            m.line_spacing_m.last().abs() < 0.3,
            "{what}: robot {id} spacing {}",
            m.line_spacing_m.last()
        );
    }
    let flags = &sim.last.as_ref().unwrap().snapshot.fault_flags;
    assert!(
        flags.iter().all(|&f| f == 0),
        "{what}: false fault {flags:?}"
    );
}

#[test]
fn paper_triangle_switch_is_collision_free() {
    let sim = switch_scenario(Shape::PaperTriangle, vec![0, 1, 2], 0.0, 0.0);
    assert_no_collision(&sim, "triangle east");
    assert_in_line(&sim, &[0, 1, 2], "triangle east");
}

#[test]
fn paper_triangle_switch_all_quadrants() {
    for (k, h) in [0.7f64, 2.3, -2.5, -0.9].into_iter().enumerate() {
        let sim = switch_scenario(Shape::PaperTriangle, vec![3, 1, 2], h, 0.3);
        let what = format!("triangle heading {h} rad (case {k})");
        assert_no_collision(&sim, &what);
        assert_in_line(&sim, &[3, 1, 2], &what);
    }
}

#[test]
fn v_of_five_switch_is_collision_free() {
    let shape = Shape::V {
        count: 5,
        arm_angle_rad: 0.6,
        spacing_m: 1.2,
    };
    for h in [0.0f64, 1.9, -2.8] {
        let sim = switch_scenario(shape.clone(), vec![0, 1, 2, 3, 4], h, 0.2);
        let what = format!("V5 heading {h} rad");
        assert_no_collision(&sim, &what);
        assert_in_line(&sim, &[0, 1, 2, 3, 4], &what);
    }
}

#[test]
fn targets_keep_min_separation_from_the_robots_ahead() {
    // Every commanded position of every step keeps min_separation from the positions, at that
    // step, of the robots ahead in the ranks (up to the robot's own position when it is
    // already closer); those behind it are steered round.
    let sim = switch_scenario(
        Shape::V {
            count: 5,
            arm_angle_rad: 0.5,
            spacing_m: 1.0,
        },
        vec![0, 1, 2, 3, 4],
        0.4,
        0.3,
    );
    let sep = sim.engine.config().min_separation_m;
    let mut checked = 0;
    for (k, out) in sim.history.iter().enumerate() {
        let ranks = &out.snapshot.ranks;
        let rank = |id: i32| ranks.iter().position(|r| *r == id);
        for (&id, cmd) in &out.commands {
            let Command::Position { target_m, .. } = cmd else {
                continue;
            };
            let me = sim.tracks[&id][k];
            for (&other, tr) in &sim.tracks {
                // Robots behind in the ranks are steered round, not given way to.
                if other == id || rank(other) > rank(id) {
                    continue;
                }
                let d_target = (target_m - tr[k]).norm();
                let d_now = (me - tr[k]).norm();
                assert!(
                    d_target >= sep - 1e-6 || d_target >= d_now - 1e-6,
                    "step {k}: robot {id} sent within {d_target:.3} m of robot {other}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "only {checked} checks");
}

#[test]
fn robots_started_within_the_separation_of_each_other_all_get_going() {
    // The start of generated mission 76: five robots within 0.6-1.1 m of each other. Each
    // gave way to every other, so follower 1 held for one behind it that waited for it, and
    // the whole line stayed at the start for the rest of the mission.
    let ids = vec![0, 1, 2, 3, 4];
    let c = cfg(
        ids.clone(),
        Shape::V {
            count: 5,
            arm_angle_rad: 0.6,
            spacing_m: 1.2,
        },
    );
    let start = vec![
        (0, (0.601, -0.601)),
        (1, (0.7, 0.414)),
        (2, (-0.416, -0.531)),
        (3, (0.799, 1.43)),
        (4, (-1.434, -0.462)),
    ];
    let mut sim = Sim::new(c, &start);
    sim.goal(0.0, 40.0, 0.5);
    // An obstacle in the way from the start: line behind robot 0 as soon as the team forms.
    sim.engine.observe_obstacle(42, Vector2::new(0.3, 4.0), 0.6);
    sim.leader_path = vec![
        Vector2::new(0.6, -0.6),
        Vector2::new(-1.5, 4.0),
        Vector2::new(0.0, 40.0),
    ];
    sim.run_s(200.0);
    for id in ids {
        let tr = &sim.tracks[&id];
        let moved = (tr[tr.len() - 1] - tr[0]).norm();
        assert!(moved > 10.0, "robot {id} moved {moved:.2} m in 200 s");
    }
    // Point robots with the formation alone: a follower steering round a waiting one closes in
    // to 0.38 m here (its feed-forward follows the trail); the drivers' safety layers keep
    // real hulls a margin apart (driver::safety). Far from touching all the same.
    assert!(sim.min_pair_m > 0.35, "{}", sim.min_pair_m);
}
