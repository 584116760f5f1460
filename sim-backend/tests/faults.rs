//! Every fault injection has an observable effect.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use sim_backend::current::CurrentConfig;
use sim_backend::{shared, Bounds, FaultKind, FaultSpec, SimConfig, SimRobot, World};

fn calm(faults: Vec<FaultSpec>) -> SimConfig {
    SimConfig {
        bounds: Bounds::OpenWater,
        water_depth_m: None,
        current: CurrentConfig::still(),
        faults,
        ..SimConfig::default()
    }
    .with_grid_robots(2, 5.0)
}

fn spec(robot: usize, at_s: f64, until_s: Option<f64>, fault: FaultKind) -> FaultSpec {
    FaultSpec {
        robot,
        at_s,
        until_s,
        fault,
    }
}

fn forward_both(w: &mut World) {
    for i in 0..2 {
        w.set_thrust_command(i, [1.0; 4]).unwrap();
    }
}

#[test]
fn propulsion_stop_is_silent_but_stops_the_robot() {
    let mut w = World::new(calm(vec![spec(0, 10.0, None, FaultKind::PropulsionStop)])).unwrap();
    forward_both(&mut w);
    w.run_until(9_990_000);
    assert!(!w.truth().robots[0].propulsion_failed);
    w.step();
    assert!(
        w.truth().robots[0].propulsion_failed,
        "active from its start time on"
    );
    let before = w.robot(0).unwrap().state.velocity_in_world_m_s.x;
    w.run_until(40_000_000);
    // Commands are still accepted...
    w.set_thrust_command(0, [1.0; 4]).unwrap();
    w.run_until(60_000_000);
    let t = w.truth();
    assert!(t.robots[0].propulsion_failed);
    let (faulty, healthy) = (
        t.robots[0].state.velocity_in_world_m_s.x,
        t.robots[1].state.velocity_in_world_m_s.x,
    );
    assert!(before > 0.3, "was cruising: {before}");
    assert!(
        faulty < 0.05 && healthy > 0.34,
        "faulty {faulty} healthy {healthy}"
    );
    assert!(w
        .robot(0)
        .unwrap()
        .actuators
        .thrust_n
        .iter()
        .all(|t| t.abs() < 1e-9));
    // ...and the thruster feedback reports the commanded thrust, as if nothing happened.
    let fb0 = w.thruster_feedback(0).unwrap();
    let fb1 = w.thruster_feedback(1).unwrap();
    assert_eq!(fb0.thrust_n, fb1.thrust_n);
    assert_eq!(fb0.current_a, fb1.current_a);
}

#[test]
fn propulsion_returns_when_the_fault_ends() {
    let mut w = World::new(calm(vec![spec(
        0,
        1.0,
        Some(20.0),
        FaultKind::PropulsionStop,
    )]))
    .unwrap();
    forward_both(&mut w);
    w.run_until(20_000_000);
    let stopped = w.robot(0).unwrap().state.velocity_in_world_m_s.x;
    w.run_until(80_000_000);
    let t = w.truth();
    assert!(!t.robots[0].propulsion_failed);
    assert!(stopped < 0.1);
    let v = t.robots[0].state.velocity_in_world_m_s.x;
    assert!(
        (v - t.robots[1].state.velocity_in_world_m_s.x).abs() < 1e-3,
        "{v}"
    );
}

#[test]
fn one_thruster_failure_turns_the_robot_and_shows_in_feedback() {
    let mut w = World::new(calm(vec![spec(
        0,
        0.0,
        None,
        FaultKind::ThrusterFailure { thruster: 0 },
    )]))
    .unwrap();
    forward_both(&mut w);
    w.run_until(30_000_000);
    let t = w.truth();
    let (a, b) = (&t.robots[0].state, &t.robots[1].state);
    // Thruster 0 at +45 deg pushes forward from the left-front: without it the others yaw
    // the robot; three thrusters are also slower than four.
    assert!(
        a.yaw_rate_rad_s.abs() > 0.05,
        "yaw rate {}",
        a.yaw_rate_rad_s
    );
    assert!(b.yaw_rate_rad_s.abs() < 1e-9);
    assert!(a.velocity_in_world_m_s.norm() < b.velocity_in_world_m_s.norm());
    let fb = w.thruster_feedback(0).unwrap();
    assert_eq!((fb.thrust_n[0], fb.current_a[0]), (0.0, 0.0));
    assert!(fb.thrust_n[1] > 0.99 && fb.current_a[1] > 0.3);
}

#[test]
fn imu_dropout_errors_then_recovers() {
    use hal::{DeviceError, ErrorKind, Imu};
    let world = shared(
        World::new(calm(vec![spec(
            1,
            1.0,
            Some(2.0),
            FaultKind::ImuDropout { silent: false },
        )]))
        .unwrap(),
    );
    let mut robot = SimRobot::new(world.clone(), 1).unwrap();
    let mut outcomes = Vec::new();
    for step in 1..=300 {
        sim_backend::lock(&world).unwrap().step();
        let now = step * 10_000;
        if now % 20_000 == 0 {
            outcomes.push((now, robot.imu().read_sample(now)));
        }
    }
    for (now, r) in &outcomes {
        match r {
            Ok(Some(s)) => assert!(
                *now < 1_000_000 || *now >= 2_000_000,
                "sample during dropout at {now}: {s:?}"
            ),
            Ok(None) => panic!("no sample at {now}"),
            Err(e) => {
                assert_eq!(e.kind(), ErrorKind::Timeout);
                assert!(
                    (1_000_000..2_000_000).contains(now),
                    "error outside dropout at {now}"
                );
            }
        }
    }
    assert_eq!(outcomes.iter().filter(|(_, r)| r.is_err()).count(), 50);
    // Robot 0 was never affected.
    let mut other = SimRobot::new(world, 0).unwrap();
    assert!(other.imu().read_sample(3_000_000).unwrap().is_some());
}

#[test]
fn silent_imu_dropout_returns_no_samples() {
    let mut w = World::new(calm(vec![spec(
        0,
        0.5,
        None,
        FaultKind::ImuDropout { silent: true },
    )]))
    .unwrap();
    w.run_until(400_000);
    assert!(w.read_imu(0, w.utime()).unwrap().is_some());
    w.run_until(1_000_000);
    assert!(w.read_imu(0, w.utime()).unwrap().is_none());
    w.run_until(2_000_000);
    assert!(w.read_imu(0, w.utime()).unwrap().is_none());
}

#[test]
fn scheduled_feed_silence_hides_a_nearby_obstacle() {
    let mut cfg = calm(vec![spec(0, 3.0, None, FaultKind::ObstacleFeedSilent)]);
    cfg.obstacles.push(sim_backend::ObstacleConfig {
        id: 9,
        position_in_world_m: [1.0, 0.0],
        radius_m: 0.3,
        appear_at_s: 0.0,
        vanish_at_s: None,
    });
    let mut w = World::new(cfg).unwrap();
    let mut before = 0;
    let mut after = 0;
    while w.utime() < 10_000_000 {
        w.step();
        let n = w.poll_obstacles(0, w.utime()).unwrap().len();
        if w.utime() < 3_000_000 {
            before += n;
        } else {
            after += n;
        }
    }
    assert!(before > 10);
    assert_eq!(after, 0);
}

#[test]
fn bad_fault_specs_are_config_errors() {
    assert!(World::new(calm(vec![spec(7, 1.0, None, FaultKind::PropulsionStop)])).is_err());
    assert!(World::new(calm(vec![spec(
        0,
        1.0,
        None,
        FaultKind::ThrusterFailure { thruster: 4 }
    )]))
    .is_err());
    assert!(World::new(calm(vec![spec(
        0,
        5.0,
        Some(1.0),
        FaultKind::PropulsionStop
    )]))
    .is_err());
    let mut w = World::new(calm(vec![])).unwrap();
    assert!(w
        .set_fault(0, FaultKind::ThrusterFailure { thruster: 9 }, true)
        .is_err());
    assert!(w.set_fault(5, FaultKind::PropulsionStop, true).is_err());
}
