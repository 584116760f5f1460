//! The driver as a bus node: SHOAL_CLOCK steps it, setpoints and formation arrive as bytes,
//! publications land in the outbox on the robot's channels. Also: a boxed backend.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use bus::node::{Node, Outbox};
use common::{fake_backend, position_setpoint, Plant};
use driver::node::{DriverNode, TimeSource};
use driver::{DriverConfig, RobotDriver};
use hal::backend::boxed;
use lcm_types::channels;
use lcm_types::shoal::{
    FormationState, ImuSample, Pose, RobotStatus, ServoCommand, SimClock, ThrusterCommand,
};
use lcm_types::Message;
use nalgebra::Vector3;

fn clock(utime: i64) -> Vec<u8> {
    SimClock {
        utime,
        step: utime / 10_000,
        dt_us: 10_000,
        seed: 1,
    }
    .encode()
    .unwrap()
}

/// A two-robot formation state (robots 3 and 4) led by `leader_id`.
fn formation_state(utime: i64, leader_id: i32) -> FormationState {
    FormationState {
        utime,
        leader_id,
        num_robots: 2,
        ranks: vec![3, 4],
        targets_in_world_m: vec![[0.0; 2]; 2],
        error_m: vec![0.0; 2],
        fault_flags: vec![0, 0],
        ..Default::default()
    }
}

#[test]
fn clock_driven_node_publishes_on_robot_channels() {
    let driver = RobotDriver::new(boxed(fake_backend()), DriverConfig::new(3)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::BusClock);
    assert_eq!(
        node.subscriptions(),
        vec![
            channels::SETPOINT.name(3),
            channels::FORMATION.name().to_string(),
            channels::OBSTACLES.name().to_string(),
            format!("{}([0-9]{{2,}}|[0-24-9])", channels::POSE.prefix()),
            channels::CLOCK.name().to_string()
        ]
    );
    let mut out = Outbox::new();
    let formation = formation_state(0, 3);
    node.on_message(
        channels::FORMATION.name(),
        &formation.encode().unwrap(),
        &mut out,
    );
    node.on_message(channels::FORMATION.name(), b"junk", &mut out);
    let sp = position_setpoint(3, 0, [5.0, 2.0, -1.0], 0.3, 0.3);
    node.on_message(&channels::SETPOINT.name(3), &sp.encode().unwrap(), &mut out);
    for k in 0..10 {
        node.on_message(channels::CLOCK.name(), &clock(k * 10_000), &mut out);
    }
    node.on_message(channels::CLOCK.name(), b"bad", &mut out);
    let msgs = out.drain();
    let on = |ch: &str| msgs.iter().filter(|(c, _)| c == ch).count();
    let (thrust_3, servo_3) = (channels::THRUST.name(3), channels::SERVO.name(3));
    let status_3 = channels::STATUS.name(3);
    assert_eq!(on(&thrust_3), 5);
    assert_eq!(on(&servo_3), 5);
    assert_eq!(on(&status_3), 1);
    assert_eq!(on(&channels::IMU.name(3)), 0); // no IMU samples from this fake
    for (c, data) in &msgs {
        match c.as_str() {
            c if c == thrust_3 => assert_eq!(ThrusterCommand::decode(data).unwrap().robot_id, 3),
            c if c == servo_3 => assert_eq!(ServoCommand::decode(data).unwrap().robot_id, 3),
            c if c == status_3 => {
                let s = RobotStatus::decode(data).unwrap();
                assert_eq!(s.role, RobotStatus::ROLE_LEADER);
                assert_eq!(s.backend, "fake");
                // No IMU at all: IMU fault, failed health, thrusters held at zero.
                assert_ne!(s.fault_flags & RobotStatus::FAULT_IMU, 0);
                assert_eq!(s.health, RobotStatus::HEALTH_FAILED);
            }
            other => panic!("unexpected channel {other}"),
        }
    }
    let c = node.driver().counters();
    assert_eq!(
        (c.clock_in.decode_errors, c.formation_in.decode_errors),
        (1, 1)
    );
    assert_eq!(c.setpoints_accepted, 1);
    assert_eq!(node.driver().last_thrust_n(), [0.0; 4]);
}

#[test]
fn external_time_node_ignores_clock_and_publishes_imu_and_pose() {
    let mut fake = fake_backend();
    let plant = Plant::new(Vector3::new(1.0, 2.0, -1.0), 0.3);
    for k in 0..10 {
        fake.imu.queue.push_back(plant.imu(k * 10_000));
    }
    let driver = RobotDriver::new(fake, DriverConfig::new(0)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::External);
    assert_eq!(
        node.subscriptions(),
        vec![
            channels::SETPOINT.name(0),
            channels::FORMATION.name().to_string(),
            channels::OBSTACLES.name().to_string(),
            format!("{}([0-9]{{2,}}|[1-9])", channels::POSE.prefix())
        ]
    );
    let mut out = Outbox::new();
    node.on_message(channels::CLOCK.name(), &clock(0), &mut out);
    assert!(out.is_empty());
    for k in 0..10 {
        node.step(k * 10_000, &mut out);
    }
    let msgs = out.drain();
    let imu: Vec<ImuSample> = msgs
        .iter()
        .filter(|(c, _)| *c == channels::IMU.name(0))
        .map(|(_, d)| ImuSample::decode(d).unwrap())
        .collect();
    assert_eq!(imu.len(), 10);
    let pose: Vec<Pose> = msgs
        .iter()
        .filter(|(c, _)| *c == channels::POSE.name(0))
        .map(|(_, d)| Pose::decode(d).unwrap())
        .collect();
    assert_eq!(pose.len(), 2); // 0 and 50 ms
    assert!((pose[1].heading_rad - 0.3).abs() < 1e-12);
    assert_eq!(pose[1].position_in_world_m, [1.0, 2.0, -1.0]);
}

#[test]
fn invalid_and_out_of_order_formation_states_keep_the_role() {
    let driver = RobotDriver::new(boxed(fake_backend()), DriverConfig::new(3)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::External);
    let mut out = Outbox::new();
    let state = formation_state;
    let role = |node: &DriverNode<_>| node.driver().status(0).role;
    node.on_message(
        channels::FORMATION.name(),
        &state(2_000, 3).encode().unwrap(),
        &mut out,
    );
    assert_eq!(role(&node), RobotStatus::ROLE_LEADER);
    // An older state (robot 4 leading) and one with a NaN virtual leader: neither changes
    // the role.
    node.on_message(
        channels::FORMATION.name(),
        &state(1_000, 4).encode().unwrap(),
        &mut out,
    );
    let mut nan = state(3_000, 4);
    nan.virtual_leader_in_world_m = [f64::NAN, 0.0];
    node.on_message(channels::FORMATION.name(), &nan.encode().unwrap(), &mut out);
    assert_eq!(role(&node), RobotStatus::ROLE_LEADER);
    let c = node.driver().counters();
    assert_eq!(
        (c.formation_in.stale_messages, c.formation_in.invalid_values),
        (1, 1)
    );
    // A newer valid state is taken.
    node.on_message(
        channels::FORMATION.name(),
        &state(3_000, 4).encode().unwrap(),
        &mut out,
    );
    assert_eq!(role(&node), RobotStatus::ROLE_FOLLOWER);
    assert!(out.is_empty());
}

#[test]
fn teammate_poses_and_fused_obstacles_reach_the_safety_layer_and_bad_ones_are_counted() {
    use lcm_types::shoal::{ObstacleList, ObstacleReport, Pose};
    let driver = RobotDriver::new(boxed(fake_backend()), DriverConfig::new(3)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::BusClock);
    let mut out = Outbox::new();
    node.on_message(channels::CLOCK.name(), &clock(1_000_000), &mut out);
    let pose = |id: i32| Pose {
        utime: 1_000_000,
        robot_id: id,
        position_in_world_m: [0.5, 0.0, -1.0],
        ..Pose::default()
    };
    node.on_message(
        &channels::POSE.name(4),
        &pose(4).encode().unwrap(),
        &mut out,
    );
    // A pose whose id disagrees with its channel, and garbage.
    node.on_message(
        &channels::POSE.name(5),
        &pose(4).encode().unwrap(),
        &mut out,
    );
    node.on_message(&channels::POSE.name(6), b"garbage", &mut out);
    let list = ObstacleList {
        utime: 1_000_000,
        num_obstacles: 1,
        obstacles: vec![ObstacleReport {
            utime: 1_000_000,
            robot_id: 4,
            obstacle_id: 9,
            position_in_world_m: [0.0, 0.9],
            radius_m: 0.5,
        }],
    };
    node.on_message(
        channels::OBSTACLES.name(),
        &list.encode().unwrap(),
        &mut out,
    );
    node.on_message(channels::OBSTACLES.name(), b"\x00\x01", &mut out);
    let c = node.driver().counters();
    assert_eq!((c.pose_in.id_mismatches, c.pose_in.decode_errors), (1, 1));
    assert_eq!(c.obstacle_list_in.decode_errors, 1);
    // The layer now knows teammate 4 (0.5 m east: 0.1 m of water) and pillar 9 (0.2 m of
    // water to the north): a wish to go north-east is cut on both sides.
    let mut safety = node.driver().safety().clone();
    let v = safety.filter(
        1_000_000,
        &driver::safety::OwnState::default(),
        nalgebra::Vector3::new(0.2, 0.2, 0.0),
    );
    assert!(v.x < 0.05 && v.y < 0.2, "{v}");
    assert!(safety.counters().obstacle_limited + safety.counters().teammate_limited > 0);
}

#[test]
fn a_clock_jump_or_a_future_formation_state_cannot_freeze_the_driver() {
    let driver = RobotDriver::new(boxed(fake_backend()), DriverConfig::new(3)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::BusClock);
    let mut out = Outbox::new();
    let formation = formation_state;
    for k in 0..10 {
        node.on_message(channels::CLOCK.name(), &clock(k * 10_000), &mut out);
    }
    // One tick an hour ahead, one from before: both counted and ignored.
    node.on_message(channels::CLOCK.name(), &clock(3_600_000_000), &mut out);
    node.on_message(channels::CLOCK.name(), &clock(5_000), &mut out);
    // A formation state stamped 2^62 would have become the high-water mark.
    let forged = formation(1 << 62, 4).encode().unwrap();
    node.on_message(channels::FORMATION.name(), &forged, &mut out);
    // The real clock goes on stepping the driver; real formation states are taken.
    for k in 10..20 {
        node.on_message(channels::CLOCK.name(), &clock(k * 10_000), &mut out);
    }
    let real = formation(150_000, 3).encode().unwrap();
    node.on_message(channels::FORMATION.name(), &real, &mut out);
    let d = node.driver();
    assert_eq!(d.now_utime(), Some(190_000));
    assert_eq!(d.status(190_000).role, RobotStatus::ROLE_LEADER);
    let c = d.counters();
    assert_eq!(
        (
            c.clock_in.bad_utimes,
            c.clock_in.stale_messages,
            c.formation_in.bad_utimes
        ),
        (1, 1, 1)
    );
    assert_eq!(
        (c.clock_in.clock_resyncs, c.formation_in.stale_messages),
        (0, 0)
    );
}

#[test]
fn a_clock_that_persistently_moved_on_is_followed_and_reported() {
    let driver = RobotDriver::new(boxed(fake_backend()), DriverConfig::new(3)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::BusClock);
    let mut out = Outbox::new();
    for k in 0..10 {
        node.on_message(channels::CLOCK.name(), &clock(k * 10_000), &mut out);
    }
    // The simulator skipped a minute and ticks on from there.
    for k in 0..30 {
        node.on_message(
            channels::CLOCK.name(),
            &clock(60_000_000 + k * 10_000),
            &mut out,
        );
    }
    let c = node.driver().counters();
    let resync_after = i64::from(bus::stamp::DEFAULT_RESYNC_AFTER);
    assert_eq!(
        (c.clock_in.clock_resyncs, c.clock_in.bad_utimes),
        (1, resync_after as u64 - 1)
    );
    assert_eq!(node.driver().now_utime(), Some(60_290_000));
}

#[test]
fn a_second_formation_source_is_refused_until_the_followed_one_falls_silent() {
    let driver = RobotDriver::new(boxed(fake_backend()), DriverConfig::new(3)).unwrap();
    let mut node = DriverNode::new(driver, TimeSource::External);
    let mut out = Outbox::new();
    let role = |node: &DriverNode<_>| node.driver().status(0).role;
    let from = |source_id: i64, utime: i64, leader: i32| {
        FormationState {
            source_id,
            ..formation_state(utime, leader)
        }
        .encode()
        .unwrap()
    };
    node.step(0, &mut out);
    node.on_message(channels::FORMATION.name(), &from(1, 0, 3), &mut out);
    assert_eq!(role(&node), RobotStatus::ROLE_LEADER);
    // Source 2 says robot 4 leads, newer stamps, interleaved with source 1 for 1.9 s: never
    // taken.
    for k in 1..20 {
        let t = k * 100_000;
        node.step(t, &mut out);
        node.on_message(
            channels::FORMATION.name(),
            &from(2, t + 50_000, 4),
            &mut out,
        );
        node.on_message(channels::FORMATION.name(), &from(1, t, 3), &mut out);
        assert_eq!(role(&node), RobotStatus::ROLE_LEADER, "at {t} µs");
    }
    assert_eq!(node.driver().counters().formation_in.foreign_sources, 19);
    // Source 1 falls silent (a formation node restarted under a new id): 2 s later on the
    // driver's clock the new source is followed, although its stamps are older than source 1's.
    node.step(3_900_000, &mut out);
    node.on_message(channels::FORMATION.name(), &from(2, 1_000_000, 4), &mut out);
    assert_eq!(role(&node), RobotStatus::ROLE_FOLLOWER);
    assert_eq!(node.driver().counters().formation_in.foreign_sources, 19);
    // The old source is now the foreign one.
    node.on_message(channels::FORMATION.name(), &from(1, 3_900_000, 3), &mut out);
    assert_eq!(role(&node), RobotStatus::ROLE_FOLLOWER);
    assert_eq!(node.driver().counters().formation_in.foreign_sources, 20);
}
