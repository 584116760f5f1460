//! The planner node on a live (in-process `memq://`) bus through `bus::node::spawn_node`,
//! as `shoal planner` runs it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::sync::Arc;
use std::time::Duration;

use bus::node::spawn_node;
use bus::Lcm;
use lcm_types::channels;
use lcm_types::shoal::{Goal, Path, Pose, Setpoint};
use planner::config::PlannerConfig;
use planner::grid::GridConfig;
use planner::node::PlannerNode;

const WAIT: Duration = Duration::from_secs(10);

#[test]
fn node_answers_on_a_live_bus() {
    let cfg = PlannerConfig::with_grid(GridConfig {
        x_min_m: 0.0,
        x_max_m: 10.0,
        y_min_m: 0.0,
        y_max_m: 10.0,
        resolution_m: 0.5,
        robot_radius_m: 0.2,
        safety_margin_m: 0.1,
    });
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let paths = lcm.subscribe::<Path>(channels::PATH.name(), 16).unwrap();
    let setpoints = lcm
        .subscribe::<Setpoint>(&channels::SETPOINT.name(0), 16)
        .unwrap();
    let handle = spawn_node(Arc::clone(&lcm), Box::new(PlannerNode::new(cfg).unwrap())).unwrap();
    let pose = Pose {
        utime: 1_000_000,
        robot_id: 0,
        position_in_world_m: [1.0, 1.0, -1.0],
        ..Pose::default()
    };
    lcm.publish(&channels::POSE.name(0), &pose).unwrap();
    let goal = Goal {
        utime: 1_000_001,
        position_in_world_m: [9.0, 9.0, -1.0],
        tolerance_m: 0.2,
    };
    lcm.publish(channels::GOAL.name(), &goal).unwrap();
    let p = paths.recv_timeout(WAIT).unwrap().msg;
    assert_eq!((p.status, p.robot_id, p.plan_seq), (Path::OK, 0, 1));
    assert_eq!(p.waypoints_in_world_m.last(), Some(&[9.0, 9.0]));
    lcm.publish(
        &channels::POSE.name(0),
        &Pose {
            utime: 1_200_000,
            ..pose
        },
    )
    .unwrap();
    let sp = setpoints.recv_timeout(WAIT).unwrap().msg;
    assert_eq!(sp.mode, Setpoint::POSITION);
    assert!(
        (sp.heading_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-9,
        "{}",
        sp.heading_rad
    );
    let stats = handle.stop().unwrap();
    assert!(stats.handled >= 3 && stats.published >= 2, "{stats:?}");
}
