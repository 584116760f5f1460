//! shoal's channels, each with the one message type it carries (`docs/channels.md`).
//!
//! A [`Channel`] has one name (`SHOAL_GOAL`); a [`RobotChannel`] is a family with one channel
//! per robot (`SHOAL_POSE_<id>`). Both know their message type, so a publisher or subscriber
//! that names the channel also names what is on it:
//!
//! ```
//! use lcm_types::channels::{GOAL, POSE};
//! use lcm_types::shoal::Pose;
//!
//! assert_eq!(GOAL.name(), "SHOAL_GOAL");
//! assert_eq!(POSE.name(3), "SHOAL_POSE_3");
//! assert_eq!(POSE.robot_id("SHOAL_POSE_12"), Some(12));
//! assert_eq!(POSE.robot_id("SHOAL_POSE_+5"), None); // digits only
//! assert_eq!(POSE.pattern(), "SHOAL_POSE_[0-9]+");  // for a subscription regex
//! fn decode_pose(bytes: &[u8]) -> Option<Pose> {
//!     POSE.decode(bytes).ok()
//! }
//! # let _ = decode_pose;
//! ```

use std::fmt;
use std::marker::PhantomData;

use crate::runtime::{DecodeError, Message};
use crate::shoal;

/// A channel with one name that carries messages of type `T`.
pub struct Channel<T> {
    name: &'static str,
    message: PhantomData<fn() -> T>,
}

impl<T> Channel<T> {
    const fn new(name: &'static str) -> Self {
        Self {
            name,
            message: PhantomData,
        }
    }

    /// The channel's name.
    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// Whether `channel` is this channel.
    pub fn is(&self, channel: &str) -> bool {
        channel == self.name
    }
}

impl<T: Message> Channel<T> {
    /// Decodes a message received on this channel.
    pub fn decode(&self, bytes: &[u8]) -> Result<T, DecodeError> {
        T::decode(bytes)
    }
}

/// A family of per-robot channels, `<prefix><id>` with a decimal robot id, that carry
/// messages of type `T`.
pub struct RobotChannel<T> {
    prefix: &'static str,
    pattern: &'static str,
    message: PhantomData<fn() -> T>,
}

impl<T> RobotChannel<T> {
    const fn new(prefix: &'static str, pattern: &'static str) -> Self {
        Self {
            prefix,
            pattern,
            message: PhantomData,
        }
    }

    /// Robot `robot_id`'s channel.
    pub fn name(&self, robot_id: i32) -> String {
        format!("{}{robot_id}", self.prefix)
    }

    /// The common prefix (`SHOAL_POSE_`).
    pub const fn prefix(&self) -> &'static str {
        self.prefix
    }

    /// The regex that matches every robot's channel (`SHOAL_POSE_[0-9]+`), for subscriptions.
    pub const fn pattern(&self) -> &'static str {
        self.pattern
    }

    /// The robot id of `channel` if it is one of this family: the prefix followed by ASCII
    /// digits only (no sign, no spaces) that fit an `i32`.
    pub fn robot_id(&self, channel: &str) -> Option<i32> {
        let digits = channel.strip_prefix(self.prefix)?;
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        digits.parse().ok()
    }
}

impl<T: Message> RobotChannel<T> {
    /// Decodes a message received on one of this family's channels.
    pub fn decode(&self, bytes: &[u8]) -> Result<T, DecodeError> {
        T::decode(bytes)
    }
}

/// A message on a per-robot channel that names its robot (`robot_id`): a receiver checks it
/// against the id in the channel name.
pub trait RobotMessage: Message {
    /// The robot the message is from (or, for a setpoint, for).
    fn robot_id(&self) -> i32;
}

macro_rules! robot_message {
    ($($t:ty),*) => {
        $(impl RobotMessage for $t {
            fn robot_id(&self) -> i32 {
                self.robot_id
            }
        })*
    };
}
robot_message!(
    shoal::ImuSample,
    shoal::Pose,
    shoal::ObstacleReport,
    shoal::RobotStatus,
    shoal::ThrusterCommand,
    shoal::ServoCommand,
    shoal::Setpoint
);

impl<T> fmt::Debug for Channel<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

impl<T> fmt::Debug for RobotChannel<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}<id>", self.prefix)
    }
}

/// The scenario and seed of a run: the first message of a run log.
pub const RUN: Channel<shoal::RunInfo> = Channel::new("SHOAL_RUN");
/// Simulated time, every sim step.
pub const CLOCK: Channel<shoal::SimClock> = Channel::new("SHOAL_CLOCK");
/// The simulator's ground truth.
pub const TRUTH: Channel<shoal::SimTruth> = Channel::new("SHOAL_TRUTH");
/// A contact the simulator saw.
pub const COLLISION: Channel<shoal::Collision> = Channel::new("SHOAL_COLLISION");
/// The mission goal.
pub const GOAL: Channel<shoal::Goal> = Channel::new("SHOAL_GOAL");
/// The planner's path for the leader.
pub const PATH: Channel<shoal::Path> = Channel::new("SHOAL_PATH");
/// The planner's fused obstacle map.
pub const OBSTACLES: Channel<shoal::ObstacleList> = Channel::new("SHOAL_OBSTACLES");
/// The formation's state: mode, leader, ranks, faults.
pub const FORMATION: Channel<shoal::FormationState> = Channel::new("SHOAL_FORMATION");

/// A robot driver's IMU samples.
pub const IMU: RobotChannel<shoal::ImuSample> = RobotChannel::new("SHOAL_IMU_", "SHOAL_IMU_[0-9]+");
/// A robot driver's pose estimate.
pub const POSE: RobotChannel<shoal::Pose> = RobotChannel::new("SHOAL_POSE_", "SHOAL_POSE_[0-9]+");
/// A robot driver's obstacle reports (from its own feed).
pub const OBSTACLE: RobotChannel<shoal::ObstacleReport> =
    RobotChannel::new("SHOAL_OBSTACLE_", "SHOAL_OBSTACLE_[0-9]+");
/// A robot driver's status heartbeat.
pub const STATUS: RobotChannel<shoal::RobotStatus> =
    RobotChannel::new("SHOAL_STATUS_", "SHOAL_STATUS_[0-9]+");
/// What a robot driver commanded its thrusters.
pub const THRUST: RobotChannel<shoal::ThrusterCommand> =
    RobotChannel::new("SHOAL_THRUST_", "SHOAL_THRUST_[0-9]+");
/// What a robot driver commanded its servos.
pub const SERVO: RobotChannel<shoal::ServoCommand> =
    RobotChannel::new("SHOAL_SERVO_", "SHOAL_SERVO_[0-9]+");
/// Setpoints for a robot (from the planner for the leader, the formation for followers).
pub const SETPOINT: RobotChannel<shoal::Setpoint> =
    RobotChannel::new("SHOAL_SETPOINT_", "SHOAL_SETPOINT_[0-9]+");
/// A `sim://link` backend's thrust commands to `shoal sim`.
pub const SIM_THRUST: RobotChannel<shoal::ThrusterCommand> =
    RobotChannel::new("SHOAL_SIM_THRUST_", "SHOAL_SIM_THRUST_[0-9]+");
/// A `sim://link` backend's servo commands to `shoal sim`.
pub const SIM_SERVO: RobotChannel<shoal::ServoCommand> =
    RobotChannel::new("SHOAL_SIM_SERVO_", "SHOAL_SIM_SERVO_[0-9]+");
/// `shoal sim`'s IMU samples for a `sim://link` backend.
pub const SIM_IMU: RobotChannel<shoal::ImuSample> =
    RobotChannel::new("SHOAL_SIM_IMU_", "SHOAL_SIM_IMU_[0-9]+");
/// `shoal sim`'s obstacle reports for a `sim://link` backend.
pub const SIM_OBSTACLE: RobotChannel<shoal::ObstacleReport> =
    RobotChannel::new("SHOAL_SIM_OBSTACLE_", "SHOAL_SIM_OBSTACLE_[0-9]+");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_ids_are_digits_that_fit_an_i32() {
        assert_eq!(POSE.robot_id("SHOAL_POSE_0"), Some(0));
        assert_eq!(POSE.robot_id("SHOAL_POSE_2147483647"), Some(i32::MAX));
        for bad in [
            "SHOAL_POSE_",
            "SHOAL_POSE_+5",
            "SHOAL_POSE_-1",
            "SHOAL_POSE_ 1",
            "SHOAL_POSE_1a",
            "SHOAL_POSE_99999999999",
            "SHOAL_GOAL",
            "SHOAL_POSE",
        ] {
            assert_eq!(POSE.robot_id(bad), None, "{bad}");
        }
        // a family never claims another's channels
        assert_eq!(IMU.robot_id("SHOAL_SIM_IMU_1"), None);
        assert_eq!(SIM_IMU.robot_id("SHOAL_SIM_IMU_1"), Some(1));
    }

    #[test]
    fn names_and_patterns_agree() {
        for (family, id) in [(POSE.name(7), 7), (SETPOINT.name(0), 0)] {
            assert!(family.ends_with(&id.to_string()));
        }
        for (prefix, pattern) in [
            (IMU.prefix(), IMU.pattern()),
            (POSE.prefix(), POSE.pattern()),
            (OBSTACLE.prefix(), OBSTACLE.pattern()),
            (STATUS.prefix(), STATUS.pattern()),
            (THRUST.prefix(), THRUST.pattern()),
            (SERVO.prefix(), SERVO.pattern()),
            (SETPOINT.prefix(), SETPOINT.pattern()),
            (SIM_THRUST.prefix(), SIM_THRUST.pattern()),
            (SIM_SERVO.prefix(), SIM_SERVO.pattern()),
            (SIM_IMU.prefix(), SIM_IMU.pattern()),
            (SIM_OBSTACLE.prefix(), SIM_OBSTACLE.pattern()),
        ] {
            assert_eq!(pattern, format!("{prefix}[0-9]+"));
        }
    }

    #[test]
    fn a_channel_decodes_its_own_type() {
        let goal = shoal::Goal {
            utime: 5,
            ..Default::default()
        };
        let bytes = goal.encode().unwrap();
        assert_eq!(GOAL.decode(&bytes).unwrap(), goal);
        assert!(PATH.decode(&bytes).is_err()); // another type's fingerprint
    }
}
