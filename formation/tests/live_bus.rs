//! The formation node on a real (in-process `memq://`) LCM bus via `bus::node::spawn_node`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::sync::Arc;
use std::time::Duration;

use bus::Lcm;
use formation::config::FormationConfig;
use formation::node::FormationNode;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, Goal, Pose, Setpoint};

#[test]
fn node_runs_on_a_memq_bus() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let states = lcm
        .subscribe::<FormationState>(channels::FORMATION.name(), 1024)
        .unwrap();
    let setpoints = lcm
        .subscribe::<Setpoint>(channels::SETPOINT.pattern(), 4096)
        .unwrap();
    let cfg = FormationConfig {
        robot_ids: vec![0, 1, 2],
        ..FormationConfig::default()
    };
    let handle =
        bus::node::spawn_node(Arc::clone(&lcm), Box::new(FormationNode::new(cfg).unwrap()))
            .unwrap();
    let start = [(0, 0.5, 0.0), (1, -1.0, 1.0), (2, -1.0, -1.0)];
    let goal = Goal {
        utime: 1_000_000,
        position_in_world_m: [20.0, 0.0, -1.0],
        tolerance_m: 0.5,
    };
    lcm.publish(channels::GOAL.name(), &goal).unwrap();
    // Two seconds of message time (the robots stand still on their slots).
    for k in 0..40i64 {
        let utime = 1_000_000 + k * 50_000;
        for (id, x, y) in start {
            let p = Pose {
                utime,
                robot_id: id,
                position_in_world_m: [x, y, -1.0],
                ..Pose::default()
            };
            lcm.publish(&channels::POSE.name(id), &p).unwrap();
        }
    }
    // Wait (bounded) for the node to work through the queue; nothing here measures time.
    let mut last = None;
    while let Ok(r) = states.recv_timeout(Duration::from_secs(5)) {
        let done = r.msg.utime >= 2_900_000;
        last = Some(r.msg);
        if done {
            break;
        }
    }
    let s = last.expect("no SHOAL_FORMATION on the bus");
    assert_eq!(s.ranks, vec![0, 1, 2]);
    assert_eq!(s.mode, FormationState::MODE_V);
    assert_eq!(s.leader_id, -1);
    let mut ids = std::collections::BTreeSet::new();
    while let Ok(r) = setpoints.try_recv() {
        assert_eq!(r.channel, channels::SETPOINT.name(r.msg.robot_id));
        assert!(r.msg.position_in_world_m.iter().all(|v| v.is_finite()));
        ids.insert(r.msg.robot_id);
    }
    assert_eq!(ids.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
    let stats = handle.stop().unwrap();
    assert!(stats.handled >= 100, "{stats:?}");
    assert_eq!(stats.publish_errors, 0);
}
