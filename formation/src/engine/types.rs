//! Plain data exchanged with the engine.

use std::collections::BTreeMap;

use nalgebra::Vector2;

use crate::mode::Mode;

/// The planner's verdict on the current path (codes of `path_t`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    /// A path exists.
    Ok,
    /// Any other status (NO_PATH, START_BLOCKED, GOAL_BLOCKED, AT_GOAL, NO_GOAL): the leader waits.
    Waiting(i8),
}

/// The latest planned path.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanInfo {
    /// Message utime.
    pub utime: i64,
    /// Robot it was planned for.
    pub robot_id: i32,
    /// Status.
    pub status: PlanStatus,
    /// Waypoints from the robot to the goal, world frame, m.
    pub waypoints_m: Vec<Vector2<f64>>,
}

/// The team's goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalInfo {
    /// Goal position, world frame, m.
    pub position_m: Vector2<f64>,
    /// Reached within this distance, m.
    pub tolerance_m: f64,
}

/// What one robot is told to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Go to `target_m` facing `heading_rad`, at most `max_speed_m_s`.
    Position {
        /// Setpoint (already through the separation filters), m.
        target_m: Vector2<f64>,
        /// Heading to face, rad.
        heading_rad: f64,
        /// Speed limit, m/s.
        max_speed_m_s: f64,
        /// The target's own velocity (feed-forward), m/s; zero for a fixed target.
        velocity_m_s: Vector2<f64>,
    },
    /// Hold position at `at_m`.
    Hold {
        /// Where the robot was when the hold began, m.
        at_m: Vector2<f64>,
    },
}

impl Command {
    /// The position the robot is being sent to.
    pub fn target_m(&self) -> Vector2<f64> {
        match *self {
            Command::Position { target_m, .. } => target_m,
            Command::Hold { at_m } => at_m,
        }
    }
}

/// The formation's state after a step (what `formation_state_t` carries).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Tick utime.
    pub utime: i64,
    /// `SHAPE_*` code.
    pub shape: i8,
    /// Mode.
    pub mode: Mode,
    /// Real leader in line mode, -1 for the virtual leader.
    pub leader_id: i32,
    /// Virtual leader (or real leader in line mode), m.
    pub virtual_leader_m: Vector2<f64>,
    /// Its heading, rad.
    pub virtual_leader_heading_rad: f64,
    /// Healthy robots in rank order, then faulty robots.
    pub ranks: Vec<i32>,
    /// Formation target of each robot (rank order), m.
    pub targets_m: Vec<Vector2<f64>>,
    /// Distance of each robot to its target (rank order), m.
    pub error_m: Vec<f64>,
    /// `FAULT_*` bits of each robot (rank order).
    pub fault_flags: Vec<i32>,
    /// Reason for the last mode or rank change.
    pub reason: String,
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutput {
    /// State to publish.
    pub snapshot: Snapshot,
    /// Mode, leader, ranks or fault flags changed in this step.
    pub changed: bool,
    /// Commands for the robots this engine drives, by robot id.
    pub commands: BTreeMap<i32, Command>,
}
