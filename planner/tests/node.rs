//! The planner node driven directly: encoded messages into `on_message`, decoded outbox out.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use bus::node::{Node, Outbox};
use lcm_types::channels;
use lcm_types::shoal::{FormationState, Goal, ObstacleList, ObstacleReport, Path, Pose, Setpoint};
use lcm_types::Message;
use planner::config::PlannerConfig;
use planner::grid::GridConfig;
use planner::node::PlannerNode;

fn cfg() -> PlannerConfig {
    PlannerConfig::with_grid(GridConfig {
        x_min_m: 0.0,
        x_max_m: 20.0,
        y_min_m: 0.0,
        y_max_m: 10.0,
        resolution_m: 0.5,
        robot_radius_m: 0.2,
        safety_margin_m: 0.1,
    })
}

#[derive(Default, Debug)]
struct Out {
    paths: Vec<Path>,
    obstacles: Vec<ObstacleList>,
    setpoints: Vec<(String, Setpoint)>,
}

fn feed(node: &mut PlannerNode, channel: &str, bytes: Vec<u8>) -> Out {
    let mut ob = Outbox::new();
    node.on_message(channel, &bytes, &mut ob);
    let mut o = Out::default();
    for (ch, data) in ob.drain() {
        match ch.as_str() {
            c if channels::PATH.is(c) => o.paths.push(Path::decode(&data).unwrap()),
            c if channels::OBSTACLES.is(c) => {
                o.obstacles.push(ObstacleList::decode(&data).unwrap())
            }
            c if c.starts_with(channels::SETPOINT.prefix()) => o
                .setpoints
                .push((ch.clone(), Setpoint::decode(&data).unwrap())),
            other => panic!("unexpected channel {other}"),
        }
    }
    o
}

fn pose(id: i32, utime: i64, x: f64, y: f64) -> (String, Vec<u8>) {
    let p = Pose {
        utime,
        robot_id: id,
        position_in_world_m: [x, y, -1.0],
        ..Pose::default()
    };
    (channels::POSE.name(id), p.encode().unwrap())
}

fn goal(utime: i64, x: f64, y: f64) -> (String, Vec<u8>) {
    let g = Goal {
        utime,
        position_in_world_m: [x, y, -1.5],
        tolerance_m: 0.3,
    };
    (channels::GOAL.name().into(), g.encode().unwrap())
}

fn obstacle(reporter: i32, utime: i64, id: i32, x: f64, y: f64, r: f64) -> (String, Vec<u8>) {
    let o = ObstacleReport {
        utime,
        robot_id: reporter,
        obstacle_id: id,
        position_in_world_m: [x, y],
        radius_m: r,
    };
    (channels::OBSTACLE.name(reporter), o.encode().unwrap())
}

fn formation(utime: i64, leader: i32, ranks: &[i32], faults: &[i32]) -> (String, Vec<u8>) {
    let f = FormationState {
        utime,
        leader_id: leader,
        num_robots: ranks.len() as i32,
        ranks: ranks.to_vec(),
        targets_in_world_m: vec![[0.0, 0.0]; ranks.len()],
        error_m: vec![0.0; ranks.len()],
        fault_flags: faults.to_vec(),
        virtual_leader_in_world_m: [1.0, 1.0],
        ..FormationState::default()
    };
    (channels::FORMATION.name().into(), f.encode().unwrap())
}

fn send(node: &mut PlannerNode, m: (String, Vec<u8>)) -> Out {
    feed(node, &m.0, m.1)
}

/// Distance from a point to the polyline of a path.
fn dist_to_path(p: &Path, x: f64, y: f64) -> f64 {
    planner::polyline::closest(&p.waypoints_in_world_m, [x, y])
        .unwrap()
        .0
}

fn started() -> (PlannerNode, Path) {
    let mut n = PlannerNode::new(cfg()).unwrap();
    assert!(
        send(&mut n, pose(0, 1_000_000, 1.0, 5.0)).paths.is_empty(),
        "no path without a goal"
    );
    let o = send(&mut n, goal(1_000_100, 19.0, 5.0));
    assert_eq!(o.paths.len(), 1);
    (n, o.paths[0].clone())
}

#[test]
fn plans_to_the_goal_and_steers_the_leader() {
    let (mut n, p) = started();
    assert_eq!((p.status, p.robot_id, p.plan_seq), (Path::OK, 0, 1));
    assert_eq!(p.waypoints_in_world_m.first(), Some(&[1.25, 5.25]));
    assert_eq!(p.waypoints_in_world_m.last(), Some(&[19.0, 5.0]));
    assert_eq!(p.num_waypoints as usize, p.waypoints_in_world_m.len());
    assert!(p.cost_m >= 17.5 && p.cost_m < 18.5, "{}", p.cost_m);
    assert!(p.expansions > 0);
    let o = send(&mut n, pose(0, 1_200_000, 1.0, 5.0));
    assert!(o.paths.is_empty(), "no replan while on the path");
    let (ch, sp) = &o.setpoints[0];
    assert_eq!(ch, &channels::SETPOINT.name(0));
    assert_eq!(sp.mode, Setpoint::POSITION);
    // The target is the carrot 1 m along the path from the leader's projection (the path's
    // first point here), and the feed-forward points along the chord to it.
    let (tx, ty) = (
        sp.position_in_world_m[0] - 1.25,
        sp.position_in_world_m[1] - 5.25,
    );
    assert!((tx.hypot(ty) - 1.0).abs() < 0.01, "carrot {tx}, {ty}");
    let v = sp.velocity_in_world_m_s;
    assert!(v[0] > 0.0 && v[0].hypot(v[1]) <= 0.3 + 1e-12, "{v:?}");
    assert!(
        (v[1] * tx - v[0] * ty).abs() < 1e-9,
        "feed-forward along the chord: {v:?}"
    );
    assert_eq!(sp.position_in_world_m[2], -1.5);
    assert!(
        sp.heading_rad.abs() < 0.2,
        "heading along +x, got {}",
        sp.heading_rad
    );
    assert_eq!(sp.max_speed_m_s, 0.3);
    // The path is repeated after path_repeat_s of message time.
    let o = send(&mut n, pose(0, 2_200_000, 1.1, 5.0));
    assert_eq!(o.paths.len(), 1);
    assert_eq!(o.paths[0].plan_seq, 1);
}

#[test]
fn replans_only_when_obstacles_change_cells() {
    let (mut n, p0) = started();
    // An obstacle on the path.
    let o = send(&mut n, obstacle(1, 1_300_000, 7, 10.0, 5.2, 1.0));
    assert_eq!(o.obstacles.len(), 1);
    assert_eq!(o.obstacles[0].obstacles[0].obstacle_id, 7);
    let p1 = &o.paths[0];
    assert_eq!((p1.status, p1.plan_seq), (Path::OK, 2));
    assert!(p1.cost_m > p0.cost_m);
    for w in p1.waypoints_in_world_m.windows(2) {
        // Every waypoint stays out of the inflated obstacle (1.0 + 0.2 + 0.1).
        for q in [w[0], w[1]] {
            assert!(
                (q[0] - 10.0).hypot(q[1] - 5.2) > 1.3 - 0.36,
                "waypoint {q:?} inside the obstacle"
            );
        }
    }
    // The same report again (another robot, later): nothing changes, nothing republished.
    let o = send(&mut n, obstacle(2, 1_400_000, 7, 10.0, 5.2, 1.0));
    assert!(o.paths.is_empty() && o.obstacles.is_empty());
    // Moved by 1 cm: fused, far below a quarter cell, so neither the grid nor the
    // published map changes and nothing is replanned.
    let o = send(&mut n, obstacle(2, 1_500_000, 7, 10.0, 5.21, 1.0));
    assert!(
        o.obstacles.is_empty(),
        "a sub-threshold report republished the map"
    );
    assert!(o.paths.is_empty(), "replanned although no cell changed");
    // Far outside the grid: no cell changes.
    let o = send(&mut n, obstacle(2, 1_600_000, 8, 100.0, 100.0, 1.0));
    assert_eq!(o.obstacles[0].num_obstacles, 2);
    // The published map holds the fused estimate (mean of 5.2, 5.2, 5.21).
    let fused = &o.obstacles[0].obstacles[0];
    assert!((fused.position_in_world_m[1] - 15.61 / 3.0).abs() < 1e-9);
    assert!(o.paths.is_empty());
    assert_eq!(n.counters().engine.replans, 2);
}

#[test]
fn replans_when_the_leader_leaves_its_path() {
    let (mut n, _) = started();
    let o = send(&mut n, pose(0, 1_200_000, 1.2, 5.3));
    assert!(o.paths.is_empty());
    let o = send(&mut n, pose(0, 1_300_000, 6.0, 8.5));
    let p = &o.paths[0];
    assert_eq!(p.plan_seq, 2);
    assert!(dist_to_path(p, 6.0, 8.5) < 0.5);
    assert_eq!(p.waypoints_in_world_m[0], [6.25, 8.75]);
}

#[test]
fn leader_change_replans_from_new_leader_with_known_obstacles() {
    let (mut n, _) = started();
    send(&mut n, obstacle(0, 1_200_000, 3, 10.0, 2.0, 1.5));
    let o = send(&mut n, pose(1, 1_300_000, 2.0, 2.0));
    assert!(o.paths.is_empty(), "a follower's pose does not replan");
    let o = send(&mut n, formation(1_400_000, 1, &[1, 0, 2], &[0, 0, 0]));
    let p = &o.paths[0];
    assert_eq!(p.robot_id, 1);
    assert_eq!(p.waypoints_in_world_m[0], [2.25, 2.25]);
    assert_eq!(n.leader_id(), 1);
    for q in &p.waypoints_in_world_m {
        assert!(
            (q[0] - 10.0).hypot(q[1] - 2.0) > 1.8 - 0.36,
            "{q:?}: path ignores the known obstacle"
        );
    }
    assert_eq!(o.setpoints[0].0, channels::SETPOINT.name(1));
}

#[test]
fn virtual_leader_gets_a_path_but_no_setpoints() {
    let (mut n, _) = started();
    let o = send(&mut n, formation(1_400_000, -1, &[0, 1, 2], &[0, 0, 0]));
    let p = &o.paths[0];
    assert_eq!(p.robot_id, -1);
    assert_eq!(p.waypoints_in_world_m[0], [1.25, 1.25]);
    assert!(o.setpoints.is_empty());
    let o = send(&mut n, pose(0, 1_600_000, 1.0, 5.0));
    assert!(
        o.setpoints.is_empty(),
        "the formation owns the setpoints in V mode"
    );
}

#[test]
fn faulty_robot_is_an_obstacle() {
    let (mut n, p0) = started();
    send(&mut n, pose(2, 1_150_000, 10.0, 5.25));
    let o = send(&mut n, formation(1_200_000, 0, &[0, 1, 2], &[0, 0, 1]));
    let p = &o.paths[0];
    assert_eq!(p.plan_seq, 2);
    assert!(p.cost_m > p0.cost_m);
    assert!(dist_to_path(p, 10.0, 5.25) > 0.15 + 0.3 - 0.36);
    // The faulty robot drifts away: the obstacle moves with it. The straight route is now
    // free but only marginally shorter than the detour, so the detour is kept (hysteresis).
    let kept = n.counters().engine.paths_kept;
    let o = send(&mut n, pose(2, 1_250_000, 10.0, 2.0));
    assert!(!n.grid().is_free(n.grid().cell_at(10.0, 2.0).unwrap()));
    assert!(n.grid().is_free(n.grid().cell_at(10.0, 5.25).unwrap()));
    assert!(
        o.paths.is_empty(),
        "a marginally shorter path replaced a valid one"
    );
    assert_eq!(n.counters().engine.paths_kept, kept + 1);
    // It drifts onto the detour: the detour is blocked and replaced at once.
    let wps = p.waypoints_in_world_m.clone();
    let (_, s) = planner::polyline::closest(&wps, [10.0, 5.25]).unwrap();
    let (q, _) = planner::polyline::point_at(&wps, s).unwrap();
    let o = send(&mut n, pose(2, 1_255_000, q[0], q[1]));
    assert_eq!(o.paths[0].plan_seq, 3);
    assert!(dist_to_path(&o.paths[0], q[0], q[1]) > 0.15 + 0.3 - 0.36);
    assert_eq!(n.counters().engine.paths_replaced, 3);
    // Back at (10, 2): the new route is kept again (not blocked, no shorter by the margin).
    let o = send(&mut n, pose(2, 1_258_000, 10.0, 2.0));
    assert!(o.paths.is_empty());
    // A few millimetres: same cells, no replan.
    let o = send(&mut n, pose(2, 1_260_000, 10.001, 2.0));
    assert!(o.paths.is_empty());
    // Fault cleared: the obstacle goes away.
    send(&mut n, formation(1_300_000, 0, &[0, 1, 2], &[0, 0, 0]));
    assert!(n.grid().is_free(n.grid().cell_at(10.0, 2.0).unwrap()));
}

#[test]
fn statuses_no_path_start_blocked_at_goal() {
    let (mut n, _) = started();
    // A wall of obstacles across the grid at x = 10.
    // (An unchanged NO_PATH is not republished at once: keep the last published path.)
    let mut last = Out::default();
    for (i, y) in (0..=10).enumerate() {
        let o = send(
            &mut n,
            obstacle(
                1,
                1_200_000 + i as i64,
                100 + i as i32,
                10.0,
                f64::from(y),
                0.6,
            ),
        );
        if !o.paths.is_empty() {
            last = o;
        }
    }
    assert_eq!(last.paths[0].status, Path::NO_PATH);
    assert!(last.paths[0].waypoints_in_world_m.is_empty());
    assert_eq!(last.setpoints.first().map(|s| s.1.mode), None);
    let o = send(&mut n, pose(0, 1_400_000, 1.0, 5.0));
    assert_eq!(o.setpoints[0].1.mode, Setpoint::HOLD);
    // Move three obstacles away: a gap opens and the path reappears. (A move is taken on
    // the second agreeing report: one far report alone is an outlier.)
    let o = send(&mut n, obstacle(1, 1_500_000, 106, 50.0, 50.0, 0.6));
    assert!(o.paths.is_empty(), "one far report moved obstacle 106");
    let mut published = Vec::new();
    for t in [1_550_000, 1_560_000] {
        for id in [104, 105, 106] {
            let o = send(&mut n, obstacle(2, t + i64::from(id), id, 50.0, 50.0, 0.6));
            published.extend(o.paths.iter().map(|p| p.status));
        }
    }
    // (Once OK, a path through the widening gap is kept: one OK, published at once.)
    assert_eq!(published, vec![Path::OK]);
    // An obstacle on the robot: no START_BLOCKED hold (that would excuse a leader that never
    // moves again) but an escape: the path starts at the nearest free cell, outside the
    // obstacle and its margin.
    let o = send(&mut n, obstacle(1, 1_600_000, 200, 1.0, 5.0, 0.5));
    assert_eq!(o.paths[0].status, Path::OK);
    let first = o.paths[0].waypoints_in_world_m[0];
    let from_obstacle = ((first[0] - 1.0).powi(2) + (first[1] - 5.0).powi(2)).sqrt();
    assert!(
        from_obstacle > 0.5,
        "escape starts {from_obstacle} m from the centre"
    );
    send(&mut n, obstacle(1, 1_700_000, 200, 50.0, 40.0, 0.5));
    send(&mut n, obstacle(1, 1_700_001, 200, 50.0, 40.0, 0.5));
    // Near the goal: AT_GOAL.
    let o = send(&mut n, pose(0, 1_800_000, 18.9, 5.1));
    assert_eq!(o.paths[0].status, Path::AT_GOAL);
    assert_eq!(o.setpoints[0].1.mode, Setpoint::POSITION);
    assert_eq!(o.setpoints[0].1.position_in_world_m, [19.0, 5.0, -1.5]);
}

#[test]
fn goal_change_replans() {
    let (mut n, _) = started();
    let o = send(&mut n, goal(1_200_000, 19.0, 5.0));
    assert!(o.paths.is_empty(), "a repeated goal does not replan");
    let o = send(&mut n, goal(1_300_000, 3.0, 9.0));
    assert_eq!(o.paths[0].waypoints_in_world_m.last(), Some(&[3.0, 9.0]));
    // A goal outside the grid is refused and counted; the valid goal stays.
    let before = n.counters().input.invalid_values;
    let o = send(&mut n, goal(1_400_000, 30.0, 9.0));
    assert!(
        o.paths.is_empty(),
        "a goal outside the grid is not planned for"
    );
    assert_eq!(n.counters().input.invalid_values, before + 1);
    let o = send(&mut n, goal(1_500_000, 1e6, 1e6));
    assert!(o.paths.is_empty());
    assert_eq!(n.counters().input.invalid_values, before + 2);
    let o = send(&mut n, pose(0, 1_600_000, 10.0, 1.0));
    assert_eq!(o.paths[0].waypoints_in_world_m.last(), Some(&[3.0, 9.0]));
}

#[test]
fn garbage_is_counted_and_ignored() {
    let (mut n, _) = started();
    let before = n.counters();
    assert!(send(&mut n, (channels::POSE.name(0), vec![1, 2, 3]))
        .paths
        .is_empty());
    send(&mut n, pose(0, 1_300_000, f64::NAN, 5.0));
    // Robot 3's pose on robot 4's channel.
    send(
        &mut n,
        (channels::POSE.name(4), pose(3, 1_300_000, 1.0, 5.0).1),
    );
    send(&mut n, obstacle(1, 1_300_000, 9, f64::NAN, 5.0, 1.0));
    send(&mut n, obstacle(1, 1_300_000, 9, 10.0, 5.0, -1.0));
    send(&mut n, obstacle(1, 1_300_000, 9, 10.0, 5.0, 1e9));
    send(&mut n, obstacle(1, 1_300_000, 9, 10.0, 5.0, f64::INFINITY));
    send(&mut n, goal(1_300_000, f64::NAN, 1.0));
    send(&mut n, pose(0, -5, 1.0, 5.0));
    send(&mut n, pose(0, i64::MAX, 1.0, 5.0));
    send(
        &mut n,
        (channels::FORMATION.name().into(), b"garbage".to_vec()),
    );
    let c = n.counters();
    assert_eq!(c.input.decode_errors - before.input.decode_errors, 2);
    assert_eq!(c.input.invalid_values - before.input.invalid_values, 6);
    assert_eq!(c.input.id_mismatches - before.input.id_mismatches, 1);
    assert_eq!(c.input.bad_utimes - before.input.bad_utimes, 2);
    assert_eq!(
        c.engine.replans, before.engine.replans,
        "garbage caused a replan"
    );
    assert_eq!(n.grid().num_blocked(), 0);
}

#[test]
fn deterministic_given_the_same_messages() {
    let run = || {
        let mut n = PlannerNode::new(cfg()).unwrap();
        let mut all = Vec::new();
        let msgs = vec![
            pose(0, 1_000_000, 1.0, 5.0),
            goal(1_000_100, 19.0, 5.0),
            obstacle(1, 1_100_000, 7, 10.0, 5.2, 1.0),
            pose(0, 1_200_000, 2.0, 5.5),
            formation(1_300_000, 0, &[0, 1], &[0, 0]),
            pose(0, 2_500_000, 3.0, 6.0),
        ];
        for (ch, b) in msgs {
            let mut ob = Outbox::new();
            n.on_message(&ch, &b, &mut ob);
            all.extend(ob.drain());
        }
        all
    };
    let a = run();
    assert!(a.len() >= 6);
    assert_eq!(a, run());
}

#[test]
fn subscriptions_cover_the_inputs() {
    let n = PlannerNode::new(cfg()).unwrap();
    assert_eq!(
        n.subscriptions(),
        vec![
            channels::POSE.pattern(),
            channels::OBSTACLE.pattern(),
            channels::GOAL.name(),
            channels::FORMATION.name()
        ]
    );
    let mut bad = cfg();
    bad.lookahead_m = f64::NAN;
    assert!(PlannerNode::new(bad).is_err());
}

#[test]
fn example_config_file_loads() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/planner.toml");
    let cfg = PlannerConfig::from_file(&path).unwrap();
    assert_eq!(cfg.grid.resolution_m, 0.25);
    assert_eq!(cfg.path_repeat_s, 1.0);
    let n = PlannerNode::new(cfg).unwrap();
    assert_eq!((n.grid().width(), n.grid().height()), (160, 160));
    let e = PlannerConfig::from_toml_str("x.toml", "leader_id = 1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.toml") && e.contains("grid"), "{e}");
}

#[test]
fn older_messages_from_the_same_source_are_counted_and_ignored() {
    let (mut n, _) = started();
    send(&mut n, pose(0, 2_000_000, 3.0, 5.0));
    send(&mut n, formation(2_000_000, 1, &[1, 0], &[0, 0]));
    assert_eq!(n.leader_id(), 1);
    send(&mut n, obstacle(1, 2_000_000, 7, 10.0, 5.0, 0.5));
    let blocked = n.grid().num_blocked();
    assert!(blocked > 0);
    let before = n.counters();
    // A delayed pose of robot 0, an old formation state naming robot 0 as leader, and an old
    // report of obstacle 7 by robot 1 somewhere else.
    let o = send(&mut n, pose(0, 1_500_000, 1.0, 5.0));
    assert!(o.paths.is_empty(), "a stale pose replanned");
    send(&mut n, formation(1_900_000, 0, &[0, 1], &[0, 0]));
    let o = send(&mut n, obstacle(1, 1_900_000, 7, 14.0, 5.0, 0.5));
    assert!(o.obstacles.is_empty(), "a stale report changed the map");
    let c = n.counters();
    assert_eq!(c.input.stale_messages - before.input.stale_messages, 3);
    assert_eq!(c.input.bad_utimes, before.input.bad_utimes);
    assert_eq!(c.engine.replans, before.engine.replans);
    assert_eq!(
        n.leader_id(),
        1,
        "an old formation state brought back the old leader"
    );
    assert_eq!(n.grid().num_blocked(), blocked);
    // The same obstacle from another robot, and newer reports, are still taken (not stale):
    // 0.5 m away, the first is an outlier of the fusion, the second confirms the move.
    let o = send(&mut n, obstacle(0, 1_900_000, 7, 10.0, 5.5, 0.5));
    assert!(o.obstacles.is_empty());
    assert_eq!(
        n.counters().engine.obstacle_outliers,
        c.engine.obstacle_outliers + 1
    );
    let o = send(&mut n, obstacle(0, 1_950_000, 7, 10.0, 5.5, 0.5));
    assert_eq!(o.obstacles.len(), 1);
    assert_eq!(n.counters().input.stale_messages, c.input.stale_messages);
}

/// Deterministic noise in [-1, 1] (a small LCG), so the test needs no RNG crate.
fn jitter(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

#[test]
fn noisy_reports_are_fused_and_leave_the_grid_alone() {
    let (mut n, _) = started();
    send(&mut n, obstacle(1, 1_100_000, 7, 10.0, 5.2, 1.0));
    let replans = n.counters().engine.replans;
    let mut st = 7;
    let mut published = 0;
    // 300 reports from three robots with +-3 cm of noise on the centre and +-1 cm on the radius.
    for i in 0..300 {
        let (x, y) = (10.0 + 0.03 * jitter(&mut st), 5.2 + 0.03 * jitter(&mut st));
        let r = 1.0 + 0.01 * jitter(&mut st);
        let o = send(
            &mut n,
            obstacle(i % 3, 1_200_000 + i64::from(i) * 1000, 7, x, y, r),
        );
        assert!(o.paths.is_empty(), "report {i} replanned");
        published += o.obstacles.len();
    }
    assert_eq!(n.counters().engine.replans, replans);
    assert_eq!(published, 0, "sub-threshold jitter republished the map");
    assert_eq!(n.counters().engine.obstacle_outliers, 0);
    // The fused estimate is close to the truth.
    let o = send(&mut n, obstacle(1, 1_600_000, 8, 100.0, 100.0, 1.0));
    let e = &o.obstacles[0].obstacles[0];
    assert!((e.position_in_world_m[0] - 10.0).abs() < 0.01, "{e:?}");
    assert!((e.position_in_world_m[1] - 5.2).abs() < 0.01, "{e:?}");
    assert!((e.radius_m - 1.0).abs() < 0.005, "{e:?}");
}

#[test]
fn a_real_move_updates_the_grid() {
    let (mut n, _) = started();
    send(&mut n, obstacle(1, 1_100_000, 7, 10.0, 5.2, 1.0));
    for i in 0..20 {
        send(&mut n, obstacle(1, 1_110_000 + i * 1000, 7, 10.0, 5.2, 1.0));
    }
    assert!(!n.grid().is_free(n.grid().cell_at(10.0, 5.2).unwrap()));
    // The pillar is really 2 m further south: two agreeing reports move it.
    let o = send(&mut n, obstacle(2, 1_200_000, 7, 10.0, 3.2, 1.0));
    assert!(o.obstacles.is_empty() && o.paths.is_empty());
    let o = send(&mut n, obstacle(1, 1_200_001, 7, 10.0, 3.21, 1.0));
    assert_eq!(o.obstacles.len(), 1);
    assert!(n.grid().is_free(n.grid().cell_at(10.0, 5.75).unwrap()));
    assert!(!n.grid().is_free(n.grid().cell_at(10.0, 3.2).unwrap()));
    // Growth by more than a quarter cell (0.125 m here) is taken at once.
    let before = n.counters().engine.map_updates;
    for i in 0..5 {
        send(&mut n, obstacle(1, 1_300_000 + i, 7, 10.0, 3.2, 1.0));
    }
    assert_eq!(n.counters().engine.map_updates, before);
    send(&mut n, obstacle(1, 1_400_000, 7, 10.0, 3.2, 1.5));
    send(&mut n, obstacle(2, 1_400_001, 7, 10.0, 3.2, 1.5));
    assert_eq!(n.counters().engine.map_updates, before + 1);
    assert!(!n.grid().is_free(n.grid().cell_at(10.0, 4.9).unwrap()));
}

#[test]
fn setpoint_feed_forward_follows_the_chord_and_stops_at_the_goal() {
    let (mut n, _) = started();
    // A pillar on the straight route: the path bends round it.
    let o = send(&mut n, obstacle(1, 1_100_000, 7, 10.0, 5.2, 1.0));
    let p = o.paths[0].clone();
    let wps = &p.waypoints_in_world_m;
    for (i, w) in wps.windows(2).enumerate().skip(1).take(3) {
        // Midway along segment i, 0.1 m to its side.
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let (tx, ty) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
        let m = [
            (a[0] + b[0]) / 2.0 - 0.1 * ty,
            (a[1] + b[1]) / 2.0 + 0.1 * tx,
        ];
        let o = send(&mut n, pose(0, 1_200_000 + 200_000 * i as i64, m[0], m[1]));
        let sp = &o.setpoints[0].1;
        let v = sp.velocity_in_world_m_s;
        // The feed-forward goes forward along the path (never back, never faster than cruise).
        assert!(v[0] * tx + v[1] * ty > 0.0, "{i}: {v:?} against the path");
        assert!(v[0].hypot(v[1]) <= 0.3 + 1e-9, "{i}: {v:?}");
        // The target is on the path, about the carrot's 1 m from the leader.
        assert!(dist_to_path(&p, sp.position_in_world_m[0], sp.position_in_world_m[1]) < 1e-9);
        let d = (sp.position_in_world_m[0] - m[0]).hypot(sp.position_in_world_m[1] - m[1]);
        assert!(d < 1.1, "{i}: target {d} m away");
    }
    // Slower near the goal (lookahead_m = 1 m of slow-down), zero at AT_GOAL.
    let o = send(&mut n, pose(0, 2_500_000, 18.5, 5.0));
    let v = o.setpoints[0].1.velocity_in_world_m_s;
    assert!(v[0].hypot(v[1]) < 0.3 * 0.6, "{v:?}");
    let o = send(&mut n, pose(0, 2_700_000, 18.9, 5.0));
    assert_eq!(o.paths[0].status, Path::AT_GOAL);
    assert_eq!(o.setpoints[0].1.velocity_in_world_m_s, [0.0, 0.0, 0.0]);
}

#[test]
fn at_the_goal_the_leader_keeps_the_heading_it_arrived_with() {
    let (mut n, _) = started();
    // Arriving from the west along the path: the last path setpoint heads along its last
    // segment into the goal (east or a diagonal of the grid).
    let mut arrived = None;
    for k in 0..8 {
        let o = send(
            &mut n,
            pose(0, 1_200_000 + 200_000 * k, 17.1 + 0.2 * k as f64, 5.0),
        );
        if let Some((_, sp)) = o.setpoints.last() {
            arrived = Some(sp.heading_rad);
        }
    }
    let arrived = arrived.unwrap();
    assert!(arrived.cos() > 0.5, "{arrived}");
    // Overshooting the goal by a little, then drifting to its side: a heading toward the
    // goal point would swing round by up to 180°; the setpoint keeps the arrival heading.
    let mut at_goal = false;
    let mut headings = Vec::new();
    for (k, (x, y)) in [(18.9, 5.0), (19.1, 5.0), (19.05, 5.1), (18.95, 4.9)]
        .into_iter()
        .enumerate()
    {
        let o = send(&mut n, pose(0, 2_900_000 + 200_000 * k as i64, x, y));
        at_goal |= o.paths.iter().any(|p| p.status == Path::AT_GOAL);
        headings.extend(o.setpoints.iter().map(|(_, sp)| sp.heading_rad));
    }
    assert!(at_goal);
    assert!(headings.len() >= 3, "{headings:?}");
    assert!(
        headings.iter().all(|h| *h == arrived),
        "{headings:?} vs {arrived}"
    );
}

#[test]
fn a_leader_that_starts_at_the_goal_keeps_its_own_heading() {
    let mut n = PlannerNode::new(cfg()).unwrap();
    let at = |utime: i64| {
        let p = Pose {
            utime,
            robot_id: 0,
            position_in_world_m: [19.0, 5.1, -1.0],
            heading_rad: 2.0,
            ..Pose::default()
        };
        (channels::POSE.name(0), p.encode().unwrap())
    };
    send(&mut n, at(1_000_000));
    let mut outs = vec![send(&mut n, goal(1_000_100, 19.0, 5.0))];
    for k in 1..5 {
        outs.push(send(&mut n, at(1_000_000 + 200_000 * k)));
    }
    assert!(outs
        .iter()
        .flat_map(|o| &o.paths)
        .any(|p| p.status == Path::AT_GOAL));
    let headings: Vec<f64> = outs
        .iter()
        .flat_map(|o| o.setpoints.iter().map(|(_, sp)| sp.heading_rad))
        .collect();
    assert!(
        !headings.is_empty() && headings.iter().all(|h| *h == 2.0),
        "{headings:?}"
    );
}

#[test]
fn a_formation_state_from_a_second_source_does_not_change_the_leader() {
    let (mut n, _) = started();
    send(&mut n, pose(1, 1_300_000, 2.0, 2.0));
    let from = |source_id: i64, utime: i64, leader: i32| {
        let (ch, bytes) = formation(utime, leader, &[0, 1], &[0, 0]);
        let mut f = FormationState::decode(&bytes).unwrap();
        f.source_id = source_id;
        (ch, f.encode().unwrap())
    };
    send(&mut n, from(5, 1_400_000, 0));
    assert_eq!(n.leader_id(), 0);
    // A second source names robot 1 leader, newer and within the clock tolerance: refused
    // while source 5 keeps publishing.
    for k in 0..10 {
        let t = 1_500_000 + k * 100_000;
        let o = send(&mut n, from(6, t + 50_000, 1));
        assert!(o.paths.is_empty(), "a refused state never replans");
        send(&mut n, from(5, t, 0));
        assert_eq!(n.leader_id(), 0);
    }
    assert_eq!(n.counters().input.foreign_sources, 10);
    // Source 5 falls silent for 2 s of the planner's clock (its traffic): source 6 takes over.
    // (source 5's last state: 2.4 s.)
    send(&mut n, pose(0, 3_300_000, 1.0, 5.0));
    send(&mut n, pose(0, 4_200_000, 1.0, 5.0));
    assert!(send(&mut n, from(6, 4_300_000, 1)).paths.is_empty());
    assert_eq!(n.leader_id(), 0, "1.8 s of silence is not enough");
    send(&mut n, pose(0, 4_400_000, 1.0, 5.0));
    let o = send(&mut n, from(6, 4_500_000, 1));
    assert_eq!(n.leader_id(), 1);
    assert_eq!(o.paths[0].robot_id, 1);
    assert_eq!(n.counters().input.foreign_sources, 11);
}
