//! The formation node on scripted message sequences: encoded messages go into `on_message`,
//! the outbox is decoded. Robots are points driven by the decoded setpoints; in line mode the
//! leader is driven by a scripted planner (which also publishes `SHOAL_PATH` for the leader it
//! reads from `SHOAL_FORMATION`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::msg_sim::MsgSim;
use formation::config::FormationConfig;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, Goal, ObstacleReport, Path, Pose, RobotStatus, Setpoint};
use nalgebra::Vector2;

const FS: i32 = FormationState::FAULT_MOTION;
const FH: i32 = FormationState::FAULT_HEARTBEAT;
const S: i64 = 1_000_000;

fn triangle_cfg(ids: Vec<i32>) -> FormationConfig {
    FormationConfig {
        robot_ids: ids,
        ..FormationConfig::default()
    }
}

/// Three robots on the paper triangle around (0, 0) heading east, goal far east.
fn triangle_sim(ids: [i32; 3]) -> MsgSim {
    let start = [
        (ids[0], (0.5, 0.0)),
        (ids[1], (-1.0, 1.0)),
        (ids[2], (-1.0, -1.0)),
    ];
    let mut sim = MsgSim::new(triangle_cfg(ids.to_vec()), &start);
    sim.run_s(0.5);
    sim.goal(40.0, 0.0, 0.5);
    sim
}

/// Up to line mode: V for a few seconds, then an obstacle ahead.
fn to_line(ids: [i32; 3]) -> MsgSim {
    let mut sim = triangle_sim(ids);
    assert!(sim.run_until(5.0, |s| s.st().mode == FormationState::MODE_V));
    sim.run_s(3.0);
    let vl = sim.st().virtual_leader_in_world_m;
    sim.leader_path = vec![
        Vector2::new(vl[0], 0.0),
        Vector2::new(vl[0] + 4.0, 0.0),
        Vector2::new(vl[0] + 6.0, -1.8),
        Vector2::new(vl[0] + 8.0, -1.8),
        Vector2::new(vl[0] + 10.0, 0.0),
        Vector2::new(40.0, 0.0),
    ];
    sim.obstacle(ids[1], 9, vl[0] + 7.0, 0.3, 0.6);
    assert_eq!(
        sim.st().mode,
        FormationState::MODE_LINE,
        "switch on the obstacle message itself"
    );
    sim
}

#[test]
fn forming_v_line_and_setpoint_ownership() {
    let mut sim = triangle_sim([5, 3, 8]);
    let s = sim.st().clone();
    assert_eq!(s.ranks, vec![5, 3, 8]);
    assert_eq!(s.leader_id, -1);
    assert_eq!(s.shape, FormationState::SHAPE_TRIANGLE);
    assert!(sim.run_until(5.0, |s| s.st().mode == FormationState::MODE_V));
    // In V mode the formation node drives every robot, at 10 Hz of message time.
    let from = sim.now_us;
    sim.run_s(2.0);
    for id in [5, 3, 8] {
        let n = sim
            .setpoint_log
            .iter()
            .filter(|(t, i, m)| *t > from && *i == id && *m == Setpoint::POSITION)
            .count();
        assert!((19..=21).contains(&n), "robot {id}: {n} setpoints in 2 s");
    }
    let n_states = sim.states.iter().filter(|s| s.utime > from).count();
    assert!(
        (19..=22).contains(&n_states),
        "{n_states} formation states in 2 s"
    );
    // The virtual leader moves toward the goal and the targets follow the paper's geometry.
    let s = sim.st().clone();
    assert!(s.virtual_leader_in_world_m[0] > 0.2);
    let vl = Vector2::new(
        s.virtual_leader_in_world_m[0],
        s.virtual_leader_in_world_m[1],
    );
    let t0 = Vector2::new(s.targets_in_world_m[0][0], s.targets_in_world_m[0][1]);
    let t1 = Vector2::new(s.targets_in_world_m[1][0], s.targets_in_world_m[1][1]);
    assert!(((t0 - vl).norm() - 0.5).abs() < 1e-6);
    assert!(((t1 - vl).norm() - 2f64.sqrt()).abs() < 1e-6);
    assert!(s.error_m.iter().all(|&e| e < 0.3), "{:?}", s.error_m);

    // Obstacle ahead: line mode, follower 1 (robot 5) leads, ranks keep their order.
    let vlx = s.virtual_leader_in_world_m[0];
    sim.leader_path = vec![Vector2::new(vlx, 0.0), Vector2::new(40.0, 0.0)];
    let switch_at = sim.now_us;
    sim.obstacle(3, 77, vlx + 6.0, 0.5, 0.5);
    let s = sim.st().clone();
    assert_eq!(s.mode, FormationState::MODE_LINE);
    assert_eq!(s.leader_id, 5);
    assert_eq!(s.ranks, vec![5, 3, 8]);
    assert!(s.reason.contains("obstacle 77"), "{}", s.reason);
    sim.run_s(5.0);
    // From the switch on, nobody but the planner publishes the leader's setpoints.
    assert!(!sim
        .setpoint_log
        .iter()
        .any(|(t, i, _)| *t >= switch_at && *i == 5));
    assert!(sim
        .setpoint_log
        .iter()
        .any(|(t, i, _)| *t > switch_at && *i == 3));
    assert!(sim
        .setpoint_log
        .iter()
        .any(|(t, i, _)| *t > switch_at && *i == 8));
    sim.run_s(40.0);
    assert!(sim.min_pair_m > 0.5, "min pair {}", sim.min_pair_m);
    assert_eq!(sim.st().fault_flags, vec![0, 0, 0]);
}

#[test]
fn leader_fault_detected_between_t_and_t_plus_one_period() {
    // A small epsilon (below the leader's motion per pose) makes the stop time exact: the
    // last pose that moved is the stop.
    let mut cfg = triangle_cfg(vec![0, 1, 2]);
    cfg.faults.stall_distance_m = 0.005;
    let start = [(0, (0.5, 0.0)), (1, (-1.0, 1.0)), (2, (-1.0, -1.0))];
    let mut sim = MsgSim::new(cfg, &start);
    sim.run_s(0.5);
    sim.goal(40.0, 0.0, 0.5);
    assert!(sim.run_until(5.0, |s| s.st().mode == FormationState::MODE_V));
    sim.run_s(2.0);
    let vl = sim.st().virtual_leader_in_world_m;
    sim.leader_path = vec![Vector2::new(vl[0], 0.0), Vector2::new(40.0, 0.0)];
    sim.obstacle(1, 1, vl[0] + 6.0, 0.5, 0.5);
    assert_eq!(sim.leader(), Some(0));
    sim.run_s(6.0);
    // The leader's propulsion fails now: its last moving pose is the previous tick's.
    sim.dead.push(0);
    let t_stop = sim.now_us;
    let t = 5 * S;
    assert!(sim.run_until(10.0, |s| s.flags_of(0) & FS != 0));
    let detected = sim.first_flag_utime(0, FS).unwrap();
    println!(
        "leader stopped at {t_stop}, fault at {detected} (+{} us after T)",
        detected - t_stop - t
    );
    assert!(detected >= t_stop + t, "early: {detected}");
    assert!(detected <= t_stop + t + S / 10, "late: {detected}");
    // Follower 1 leads; ranks shift; the stopped robot is flagged and put last.
    let s = sim.st().clone();
    assert_eq!(s.leader_id, 1);
    assert_eq!(s.ranks, vec![1, 2, 0]);
    assert_eq!(s.fault_flags, vec![0, 0, FS]);
    assert!(s.reason.contains("leader 0 stopped"), "{}", s.reason);
    // The planner treats the FAULT_MOTION robot as an obstacle and replans around it.
    let dead = sim.pos[&0];
    let p1 = sim.pos[&1];
    sim.leader_path = vec![
        p1,
        Vector2::new(dead.x - 0.5, dead.y - 1.5),
        Vector2::new(dead.x + 1.5, dead.y - 1.5),
        Vector2::new(dead.x + 3.0, 0.0),
        Vector2::new(40.0, 0.0),
    ];
    sim.publish_plan();
    // The node stops commanding the new leader and holds the old one.
    let after = sim.now_us;
    sim.run_s(3.0);
    assert!(!sim
        .setpoint_log
        .iter()
        .any(|(u, i, _)| *u > after && *i == 1));
    assert!(sim
        .setpoint_log
        .iter()
        .any(|(u, i, m)| *u > after && *i == 0 && *m == Setpoint::HOLD));
    // The new leader, driven by the replanned path, moves on; the chain follows it around the
    // stopped robot without collision and without further faults.
    sim.run_s(40.0);
    assert!(
        sim.pos[&1].x > sim.pos[&0].x + 5.0,
        "new leader did not move on"
    );
    assert!(
        sim.pos[&2].x > sim.pos[&0].x + 3.0,
        "follower did not get past the stopped robot"
    );
    assert!(sim.min_pair_m > 0.4, "min pair {}", sim.min_pair_m);
    assert_eq!(sim.st().fault_flags, vec![0, 0, FS]);
}

#[test]
fn leader_fault_with_default_epsilon_is_not_early() {
    // With epsilon larger than the motion per pose, "stopped" starts at the first pose inside
    // the epsilon ball around the rest position; the fault comes no earlier than T after it
    // and no later than T plus one period after the real stop.
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(6.0);
    sim.dead.push(0);
    let t_stop = sim.now_us;
    let rest = sim.pos[&0];
    // Replay of the leader's track: earliest pose within epsilon of the rest position.
    let speed = sim.planner_speed_m_s;
    let eps = formation::faults::FaultConfig::default().stall_distance_m;
    let poses_inside = (eps / (speed * 0.05)).floor() as i64; // poses before the stop within eps
    let t_enter = t_stop - poses_inside * S / 20;
    assert!(sim.run_until(10.0, |s| s.flags_of(0) & FS != 0));
    let detected = sim.first_flag_utime(0, FS).unwrap();
    println!("stop {t_stop}, enter eps ball {t_enter}, fault {detected} (rest at {rest:?})");
    assert!(detected >= t_enter + 5 * S);
    assert!(detected <= t_stop + 5 * S + S / 10);
}

#[test]
fn no_false_alarm_at_goal() {
    let mut sim = to_line([0, 1, 2]);
    // A short trip: goal 6 m ahead of the leader on its path.
    let lx = sim.pos[&0].x;
    sim.leader_path = vec![Vector2::new(lx, 0.0), Vector2::new(lx + 6.0, 0.0)];
    sim.goal(lx + 6.0, 0.0, 0.3);
    assert!(sim.run_until(60.0, |s| s.st().mode == FormationState::MODE_DONE));
    // The leader sits at the goal, the followers behind it: far longer than T, no fault.
    sim.plan_status = Path::AT_GOAL;
    sim.run_s(20.0);
    assert_eq!(sim.st().fault_flags, vec![0, 0, 0]);
    assert_eq!(sim.st().mode, FormationState::MODE_DONE);
    assert_eq!(sim.st().leader_id, 0);
}

#[test]
fn no_false_alarm_at_goal_without_done() {
    // Even when the goal tolerance of the goal message is smaller than the leader's final
    // offset (no DONE), the planner's AT_GOAL keeps the leader excused.
    let mut sim = to_line([0, 1, 2]);
    let lx = sim.pos[&0].x;
    sim.leader_path = vec![Vector2::new(lx, 0.0), Vector2::new(lx + 3.0, 0.0)];
    sim.goal(lx + 3.5, 0.0, 0.1);
    // The scripted planner reports AT_GOAL once its leader is at the end of the path.
    sim.at_goal_at_path_end = true;
    sim.run_s(40.0);
    assert_eq!(sim.plan_status, Path::AT_GOAL);
    assert_eq!(sim.st().mode, FormationState::MODE_LINE);
    assert_eq!(sim.st().fault_flags, vec![0, 0, 0]);
}

#[test]
fn no_false_alarm_while_forming() {
    // Robots 1 and 2 start far from their slots and take longer than T to get there; robot 0
    // is already on its slot and waits (and no robot moves before the goal arrives).
    let start = [(0, (0.5, 0.0)), (1, (-1.0, 6.0)), (2, (-1.0, -6.0))];
    let mut sim = MsgSim::new(triangle_cfg(vec![0, 1, 2]), &start);
    sim.run_s(8.0); // no goal yet: nothing starts, nothing is flagged
    assert!(sim
        .state
        .as_ref()
        .is_none_or(|s| s.fault_flags.iter().all(|&f| f == 0)));
    sim.goal(40.0, 0.0, 0.5);
    assert_eq!(sim.st().mode, FormationState::MODE_FORMING);
    assert!(sim.run_until(60.0, |s| s.st().mode == FormationState::MODE_V));
    let formed_at = sim.now_us;
    assert!(
        formed_at - 10 * S > 6 * S,
        "forming took only {} us",
        formed_at - 10 * S
    );
    sim.run_s(10.0);
    assert!(sim
        .states
        .iter()
        .all(|s| s.fault_flags.iter().all(|&f| f == 0)));
}

#[test]
fn no_false_alarm_while_planner_reports_no_path() {
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(3.0);
    // The planner has no path: the leader waits for 3 T.
    sim.plan_status = Path::NO_PATH;
    sim.publish_plan();
    sim.run_s(15.0);
    assert_eq!(sim.st().fault_flags, vec![0, 0, 0]);
    // A path again, but the leader does not move: a fault, T after the path came back.
    sim.plan_status = Path::OK;
    sim.dead.push(0);
    let back = sim.now_us;
    sim.publish_plan();
    assert!(sim.run_until(10.0, |s| s.flags_of(0) & FS != 0));
    let d = sim.first_flag_utime(0, FS).unwrap();
    assert!(
        d >= back + 5 * S && d <= back + 5 * S + S / 10 + S / 20,
        "{d} vs {back}"
    );
}

#[test]
fn follower_fault_relinks_the_chain() {
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(10.0);
    sim.dead.push(1);
    let t_stop = sim.now_us;
    assert!(sim.run_until(12.0, |s| s.flags_of(1) & FS != 0));
    let d = sim.first_flag_utime(1, FS).unwrap();
    assert!(d >= t_stop + 5 * S, "early {d}");
    let s = sim.st().clone();
    assert_eq!(
        s.leader_id, 0,
        "a follower fault does not change the leader"
    );
    assert_eq!(s.ranks, vec![0, 2, 1]);
    assert_eq!(s.fault_flags, vec![0, 0, FS]);
    assert!(s.reason.contains("robot 1 stopped"), "{}", s.reason);
    // Robot 2 now follows robot 0 and gets past the stopped robot.
    sim.run_s(40.0);
    let gap = (sim.pos[&0] - sim.pos[&2]).norm();
    assert!(gap < 1.6, "robot 2 is {gap} m from its new predecessor");
    assert!(sim.pos[&2].x > sim.pos[&1].x + 2.0);
    assert!(sim.min_pair_m > 0.4, "min pair {}", sim.min_pair_m);
    assert_eq!(sim.setpoints[&1].mode, Setpoint::HOLD);
    assert_eq!(sim.st().fault_flags, vec![0, 0, FS]);
}

#[test]
fn v_mode_follower_fault_is_detected() {
    let mut sim = triangle_sim([0, 1, 2]);
    assert!(sim.run_until(5.0, |s| s.st().mode == FormationState::MODE_V));
    sim.run_s(2.0);
    sim.dead.push(2);
    let t_stop = sim.now_us;
    assert!(sim.run_until(20.0, |s| s.flags_of(2) & FS != 0));
    let d = sim.first_flag_utime(2, FS).unwrap();
    assert!(d >= t_stop + 5 * S);
    assert_eq!(sim.st().ranks, vec![0, 1, 2]);
    assert_eq!(sim.st().mode, FormationState::MODE_V);
}

#[test]
fn heartbeat_loss_is_reported_separately_from_motion() {
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(2.0);
    // Robot 2 stops sending status but keeps moving: heartbeat flag only, ranks unchanged.
    sim.silent.push(2);
    let silent_from = sim.now_us;
    assert!(sim.run_until(3.0, |s| s.flags_of(2) & FH != 0));
    let d = sim.first_flag_utime(2, FH).unwrap();
    assert!(
        d > silent_from + S - S / 5 && d <= silent_from + S + S / 5 + S / 10,
        "{d}"
    );
    sim.run_s(8.0);
    assert_eq!(
        sim.flags_of(2),
        FH,
        "moving robot must not get a motion fault"
    );
    assert_eq!(sim.st().ranks, vec![0, 1, 2]);
    assert!(sim.st().reason.contains("heartbeat"), "{}", sim.st().reason);
    // Status back: flag cleared.
    sim.silent.clear();
    sim.run_s(1.0);
    assert_eq!(sim.flags_of(2), 0);
    // A robot that stops but keeps its heartbeat: motion flag only.
    sim.dead.push(1);
    assert!(sim.run_until(15.0, |s| s.flags_of(1) & FS != 0));
    assert_eq!(sim.flags_of(1), FS);
}

#[test]
fn garbage_between_good_messages_is_ignored() {
    let mut sim = triangle_sim([0, 1, 2]);
    assert!(sim.run_until(5.0, |s| s.st().mode == FormationState::MODE_V));
    let before = sim.st().clone();
    sim.send_raw(&channels::POSE.name(1), &[1, 2, 3]);
    let nan = Pose {
        utime: sim.now_us,
        robot_id: 1,
        position_in_world_m: [f64::NAN, 1.0, 0.0],
        ..Pose::default()
    };
    sim.send(&channels::POSE.name(1), &nan);
    let far_future = Pose {
        utime: sim.now_us + 3600 * S,
        robot_id: 1,
        ..Pose::default()
    };
    sim.send(&channels::POSE.name(1), &far_future);
    let bad_goal = Goal {
        utime: sim.now_us,
        position_in_world_m: [f64::INFINITY, 0.0, 0.0],
        tolerance_m: 1.0,
    };
    sim.send(channels::GOAL.name(), &bad_goal);
    let bad_obstacle = ObstacleReport {
        utime: sim.now_us,
        robot_id: 2,
        obstacle_id: 3,
        position_in_world_m: [1.0, 0.0],
        radius_m: f64::NAN,
    };
    sim.send(&channels::OBSTACLE.name(2), &bad_obstacle);
    let c = sim.node.counters();
    assert_eq!(c.input.decode_errors, 1);
    assert_eq!(c.input.invalid_values, 3);
    assert_eq!(c.input.bad_utimes, 1);
    // The clock did not jump and the formation carries on.
    assert!(sim.node.clock_utime().unwrap() < before.utime + S);
    sim.run_s(2.0);
    assert_eq!(sim.st().mode, FormationState::MODE_V);
    assert!(sim.st().utime > before.utime);
    assert!(sim.pos[&1].x.is_finite());
}

#[test]
fn a_stall_is_no_progress_while_the_robots_driver_vouches_for_its_propulsion() {
    // Statuses from a driver with a propulsion watch and no fault: the displacement test
    // alone never takes the robot out (a healthy robot working around an obstacle moves
    // little); it is counted as no progress.
    let mut sim = to_line([0, 1, 2]);
    sim.watched = true;
    sim.run_s(2.0);
    sim.dead.push(1);
    sim.run_s(30.0);
    assert_eq!(sim.flags_of(1), 0, "taken out on displacement alone");
    assert_eq!(sim.st().ranks, vec![0, 1, 2]);
    assert!(sim.node.engine().no_progress_count() > 0);
    // The same robot without a watch in its statuses: the displacement test decides.
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(2.0);
    sim.dead.push(1);
    assert!(sim.run_until(20.0, |s| s.flags_of(1) & FS != 0));
}

#[test]
fn a_reported_propulsion_fault_takes_the_leader_out_at_once() {
    let mut sim = to_line([0, 1, 2]);
    sim.watched = true;
    sim.run_s(2.0);
    sim.dead.push(0);
    sim.status_flags.insert(0, RobotStatus::FAULT_PROPULSION);
    let t_report = sim.now_us;
    assert!(sim.run_until(1.0, |s| s.flags_of(0) & FS != 0));
    let d = sim.first_flag_utime(0, FS).unwrap();
    assert!(d <= t_report + S / 5 + S / 10, "{d} vs {t_report}");
    let s = sim.st().clone();
    assert_eq!(s.leader_id, 1);
    assert_eq!(s.ranks, vec![1, 2, 0]);
    assert_eq!(
        s.fault_flags,
        vec![0, 0, FS | FormationState::FAULT_PROPULSION]
    );
    assert!(
        s.reason.contains("leader 0 propulsion fault"),
        "{}",
        s.reason
    );
}

#[test]
fn the_last_healthy_robot_is_never_taken_out() {
    let mut sim = to_line([0, 1, 2]);
    sim.watched = true;
    sim.run_s(2.0);
    for id in [0, 1, 2] {
        sim.dead.push(id);
        sim.status_flags.insert(id, RobotStatus::FAULT_PROPULSION);
    }
    sim.run_s(10.0);
    let s = sim.st().clone();
    assert_eq!(s.fault_flags.iter().filter(|f| **f & FS != 0).count(), 2);
    assert_eq!(s.fault_flags[0], 0, "{:?}", s);
    // Without a watch the displacement test also stops at the last one.
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(2.0);
    sim.dead.extend([0, 1, 2]);
    sim.run_s(40.0);
    let s = sim.st().clone();
    assert_eq!(s.fault_flags.iter().filter(|f| **f & FS != 0).count(), 2);
}

#[test]
fn a_robot_whose_driver_vouches_for_it_again_rejoins_at_the_end_of_the_ranks() {
    let mut sim = to_line([0, 1, 2]);
    sim.watched = true;
    sim.run_s(2.0);
    // Robot 1's pumps stop: its driver says so, and it is taken out.
    sim.dead.push(1);
    sim.status_flags.insert(1, RobotStatus::FAULT_PROPULSION);
    assert!(sim.run_until(1.0, |s| s.flags_of(1) & FS != 0));
    assert_eq!(sim.st().ranks, vec![0, 2, 1]);
    // They come back and the driver's watch clears: not yet 10 s of its word, still out
    // (and a flicker of the fault starts the count again).
    sim.dead.retain(|&id| id != 1);
    sim.status_flags.remove(&1);
    sim.run_s(6.0);
    sim.status_flags.insert(1, RobotStatus::FAULT_PROPULSION);
    sim.run_s(0.5);
    sim.status_flags.remove(&1);
    sim.run_s(9.0);
    assert_ne!(sim.flags_of(1), 0, "back before 10 s of its driver's word");
    assert!(sim.run_until(2.0, |s| s.flags_of(1) == 0));
    let s = sim.st().clone();
    assert_eq!(s.ranks, vec![0, 2, 1], "rejoined at the end");
    assert_eq!(s.fault_flags, vec![0, 0, 0]);
    assert!(s.reason.contains("robot 1 recovered"), "{}", s.reason);
    // Without a driver's word (no watch in its statuses) a robot taken out stays out.
    let mut sim = to_line([0, 1, 2]);
    sim.run_s(2.0);
    sim.dead.push(1);
    assert!(sim.run_until(20.0, |s| s.flags_of(1) & FS != 0));
    sim.dead.clear();
    sim.run_s(15.0);
    assert_ne!(sim.flags_of(1), 0);
}
