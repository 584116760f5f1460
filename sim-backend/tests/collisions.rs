//! Collision detection: robot-obstacle, robot-robot, robot-wall, floor; onset events.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use sim_backend::current::CurrentConfig;
use sim_backend::{Bounds, CollisionKind, ObstacleConfig, RobotConfig, SimConfig, World};

fn robot_at(x: f64, y: f64, heading_rad: f64) -> RobotConfig {
    RobotConfig {
        position_in_world_m: [x, y, -1.0],
        heading_rad,
    }
}

fn world(robots: Vec<RobotConfig>, obstacles: Vec<ObstacleConfig>, bounds: Bounds) -> World {
    World::new(SimConfig {
        robots,
        obstacles,
        bounds,
        water_depth_m: Some(3.0),
        current: CurrentConfig::still(),
        ..SimConfig::default()
    })
    .unwrap()
}

fn pillar(id: i32, x: f64, y: f64, r: f64, appear_at_s: f64) -> ObstacleConfig {
    ObstacleConfig {
        id,
        position_in_world_m: [x, y],
        radius_m: r,
        appear_at_s,
        vanish_at_s: None,
    }
}

/// Steps `seconds`, returning all collision events.
fn run(w: &mut World, seconds: f64) -> Vec<sim_backend::CollisionEvent> {
    let end = w.utime() + (seconds * 1e6) as i64;
    let mut ev = Vec::new();
    while w.utime() < end {
        w.step();
        ev.extend(w.drain_collisions());
    }
    ev
}

#[test]
fn robot_hits_obstacle_once_and_stays_outside() {
    let mut w = world(
        vec![robot_at(0.0, 0.0, 0.0)],
        vec![pillar(4, 3.0, 0.0, 0.5, 0.0)],
        Bounds::OpenWater,
    );
    w.set_thrust_command(0, [2.0; 4]).unwrap();
    let ev = run(&mut w, 30.0);
    assert_eq!(ev.len(), 1, "{ev:?}");
    let e = ev[0];
    assert_eq!(
        (e.robot, e.kind, e.other_id),
        (0, CollisionKind::Obstacle, 4)
    );
    assert!(e.depth_m > 0.0 && e.depth_m < 0.02, "depth {}", e.depth_m);
    assert!((e.position_in_world_m.x - 2.5).abs() < 1e-3 && e.position_in_world_m.y.abs() < 1e-6);
    // Pressing against the pillar: stays out (to within one step of push) and stopped.
    let s = w.robot(0).unwrap().state;
    assert!((3.0 - s.position_in_world_m.x) >= 0.7 - 0.01);
    assert!(s.velocity_in_world_m_s.x.abs() < 0.02);
    assert_eq!(w.collision_count(), 1);
}

#[test]
fn leaving_and_returning_is_a_new_collision() {
    let mut w = world(
        vec![robot_at(0.0, 0.0, 0.0)],
        vec![pillar(4, 2.0, 0.0, 0.5, 0.0)],
        Bounds::OpenWater,
    );
    w.set_thrust_command(0, [2.0; 4]).unwrap();
    assert_eq!(run(&mut w, 15.0).len(), 1);
    w.set_thrust_command(0, [-2.0; 4]).unwrap();
    assert!(run(&mut w, 5.0).is_empty());
    w.set_thrust_command(0, [2.0; 4]).unwrap();
    assert_eq!(run(&mut w, 15.0).len(), 1);
}

#[test]
fn head_on_robots_collide_once_and_separate() {
    let pi = std::f64::consts::PI;
    let mut w = world(
        vec![robot_at(0.0, 0.0, 0.0), robot_at(3.0, 0.0, pi)],
        vec![],
        Bounds::OpenWater,
    );
    w.set_thrust_command(0, [1.0; 4]).unwrap();
    w.set_thrust_command(1, [1.0; 4]).unwrap();
    let ev = run(&mut w, 20.0);
    assert_eq!(ev.len(), 1, "{ev:?}");
    let e = ev[0];
    assert_eq!((e.robot, e.kind, e.other_id), (0, CollisionKind::Robot, 1));
    assert!((e.position_in_world_m.x - 1.5).abs() < 0.02);
    let t = w.truth();
    let gap =
        (t.robots[1].state.position_in_world_m - t.robots[0].state.position_in_world_m).norm();
    assert!(gap >= 0.4 - 0.01, "overlap {gap}");
}

#[test]
fn robots_at_different_depths_pass() {
    let mut w = world(
        vec![
            robot_at(0.0, 0.0, 0.0),
            RobotConfig {
                position_in_world_m: [3.0, 0.0, -2.0],
                heading_rad: std::f64::consts::PI,
            },
        ],
        vec![],
        Bounds::OpenWater,
    );
    w.set_thrust_command(0, [1.0; 4]).unwrap();
    w.set_thrust_command(1, [1.0; 4]).unwrap();
    assert!(run(&mut w, 20.0).is_empty());
}

#[test]
fn walls_and_floor_are_reported_and_hold() {
    let tank = Bounds::Tank {
        min_in_world_m: [-1.0, -1.0],
        max_in_world_m: [2.0, 1.0],
    };
    let mut w = world(vec![robot_at(0.0, 0.0, 0.0)], vec![], tank);
    w.set_thrust_command(0, [2.0; 4]).unwrap();
    let ev = run(&mut w, 10.0);
    assert_eq!(ev.len(), 1);
    assert_eq!((ev[0].kind, ev[0].other_id), (CollisionKind::Wall, -1));
    assert!((ev[0].position_in_world_m.x - 2.0).abs() < 1e-2);
    assert!(w.robot(0).unwrap().state.position_in_world_m.x <= 1.8 + 1e-12);
    // Straight down (elevation -90 deg) into the floor at z = -3.
    let down = [0.0, -1.5, 0.0, -1.5, 0.0, -1.5, 0.0, -1.5];
    w.set_servo_command(0, down).unwrap();
    w.set_thrust_command(0, [1.0; 4]).unwrap();
    let ev = run(&mut w, 20.0);
    assert!(ev.iter().any(|e| e.kind == CollisionKind::Wall), "{ev:?}");
    let z = w.robot(0).unwrap().state.position_in_world_m.z;
    assert!((-2.8 - 1e-12..-2.7).contains(&z), "z {z}");
}

#[test]
fn obstacle_appearing_on_a_robot_is_a_collision_at_that_time() {
    let mut w = world(
        vec![robot_at(0.0, 0.0, 0.0)],
        vec![pillar(8, 0.3, 0.0, 0.3, 2.0)],
        Bounds::OpenWater,
    );
    let ev = run(&mut w, 3.0);
    assert_eq!(ev.len(), 1);
    assert_eq!(ev[0].utime, 2_000_000);
    assert!((ev[0].depth_m - 0.2).abs() < 1e-9);
    // Pushed out.
    assert!(w.robot(0).unwrap().state.position_in_world_m.x <= -0.2 + 1e-9);
}

#[test]
fn without_response_robots_pass_through_but_events_are_reported() {
    let mut cfg = SimConfig {
        robots: vec![robot_at(0.0, 0.0, 0.0)],
        obstacles: vec![pillar(1, 2.0, 0.0, 0.3, 0.0)],
        bounds: Bounds::OpenWater,
        current: CurrentConfig::still(),
        ..SimConfig::default()
    };
    cfg.collision_response = false;
    let mut w = World::new(cfg).unwrap();
    w.set_thrust_command(0, [2.0; 4]).unwrap();
    let ev = run(&mut w, 20.0);
    assert_eq!(ev.len(), 1);
    assert!(w.robot(0).unwrap().state.position_in_world_m.x > 3.0);
}
