//! The generated shoal types: naming contract, defaults, round trips and length checks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use lcm_types::shoal::{FormationState, ObstacleList, ObstacleReport, Path, Pose, RobotStatus};
use lcm_types::{DecodeError, EncodeError, Message};

#[test]
fn names_consts_and_defaults_follow_the_contract() {
    assert_eq!(Pose::TYPE_NAME, "shoal.pose_t");
    assert_eq!(Path::NO_PATH, 1);
    assert_eq!(RobotStatus::FAULT_BAD_SETPOINT, 32);
    let p = Pose::default();
    assert_eq!(p.position_in_world_m, [0.0; 3]);
    assert_eq!(p.encode().unwrap().len(), 8 + p.body_size());
    assert_eq!(p.body_size(), 8 + 4 + 24 + 24 + 8 + 8 + 8);
}

#[test]
fn round_trip_with_variable_arrays() {
    let msg = FormationState {
        utime: 42,
        shape: FormationState::SHAPE_V,
        num_robots: 2,
        ranks: vec![3, 1],
        targets_in_world_m: vec![[1.0, 2.0], [-3.5, 4.25]],
        error_m: vec![0.1, 0.2],
        fault_flags: vec![0, FormationState::FAULT_HEARTBEAT],
        reason: "leader lost heartbeat".into(),
        ..FormationState::default()
    };
    let bytes = msg.encode().unwrap();
    assert_eq!(&bytes[..8], &FormationState::FINGERPRINT.to_be_bytes());
    assert_eq!(FormationState::decode(&bytes).unwrap(), msg);

    let list = ObstacleList {
        utime: 1,
        num_obstacles: 2,
        obstacles: vec![
            ObstacleReport {
                obstacle_id: 7,
                radius_m: 0.5,
                ..Default::default()
            },
            ObstacleReport {
                obstacle_id: 8,
                position_in_world_m: [1.0, 2.0],
                ..Default::default()
            },
        ],
    };
    assert_eq!(ObstacleList::decode(&list.encode().unwrap()).unwrap(), list);
}

#[test]
fn encode_rejects_length_mismatch_and_decode_rejects_bad_input() {
    let bad = Path {
        num_waypoints: 3,
        waypoints_in_world_m: vec![[0.0; 2]],
        ..Path::default()
    };
    assert!(matches!(
        bad.encode(),
        Err(EncodeError::LengthMismatch {
            declared: 3,
            actual: 1,
            ..
        })
    ));
    let good = Path {
        num_waypoints: 1,
        waypoints_in_world_m: vec![[1.0; 2]],
        ..Path::default()
    };
    let bytes = good.encode().unwrap();
    assert!(matches!(
        Pose::decode(&bytes),
        Err(DecodeError::WrongFingerprint { .. })
    ));
    // Cut inside the array: the length member promises more than is left.
    assert!(matches!(
        Path::decode(&bytes[..bytes.len() - 1]),
        Err(DecodeError::ImpossibleLength {
            length: 1,
            available: 15,
            ..
        })
    ));
    // Cut inside the scalars.
    assert!(matches!(
        Path::decode(&bytes[..12]),
        Err(DecodeError::Truncated {
            offset: 8,
            needed: 8,
            available: 4
        })
    ));
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(matches!(
        Path::decode(&extra),
        Err(DecodeError::TrailingBytes { .. })
    ));
}

#[test]
fn encode_into_reuses_the_buffer_and_matches_encode() {
    let pose = Pose {
        robot_id: 9,
        heading_rad: -1.25,
        ..Pose::default()
    };
    let mut buf = Vec::with_capacity(256);
    buf.extend_from_slice(b"stale");
    let ptr = buf.as_ptr();
    pose.encode_into(&mut buf).unwrap();
    assert_eq!(buf, pose.encode().unwrap());
    assert_eq!(buf.as_ptr(), ptr, "no reallocation");
    let bad = Path {
        num_waypoints: 2,
        ..Path::default()
    };
    assert!(bad.encode_into(&mut buf).is_err());
    assert!(buf.is_empty(), "a failed encode leaves no partial message");
}
