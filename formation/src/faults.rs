//! Fault detection from observed positions and heartbeats only.
//!
//! Two independent state machines run for every robot:
//!
//! ```text
//!  motion (per robot, evaluated every control tick)
//!
//!          moved > eps                    excuse holds (forming, at goal, planner waiting,
//!      +-------------+                    at target, target not moving away, done, new role)
//!      v             |                 +--------------------------+
//!   MOVING ----> STILL --------------->| EXCUSED (clock restarts) |
//!      ^   no motion  |  still for >= T   +--------------------------+
//!      |              v                         | excuse ends: STILL/MOVING,
//!      |           FAULTY (latched) ----------> | clock starts from now
//!      +--- moved > eps (clock restarts)
//!
//!  heartbeat (per robot, message time)
//!
//!   ALIVE --(no status for heartbeat_timeout)--> LOST --(status received)--> ALIVE
//! ```
//!
//! *Still* means: every pose since the *anchor* lies within `stall_distance_m` (epsilon) of it;
//! the anchor moves to the current pose whenever the robot leaves that ball. The still time is
//! measured in the robot's own pose times (`last pose utime - anchor utime`), so a robot whose
//! poses stop arriving is never called stopped on stale data (that is the heartbeat's business).
//! A motion fault is latched: a robot once declared stopped stays out of the formation.
//! A heartbeat loss is reported (`FAULT_HEARTBEAT`) but does not by itself change roles.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Fault flag bit: the robot stopped moving when it should have (same value as
/// `formation_state_t.FAULT_MOTION`).
pub const FAULT_MOTION: i32 = 1;
/// Fault flag bit: no `SHOAL_STATUS_<id>` for the heartbeat timeout (same value as
/// `formation_state_t.FAULT_HEARTBEAT`).
pub const FAULT_HEARTBEAT: i32 = 2;
/// Fault flag bit: taken out because the robot's own driver reports a propulsion fault
/// (same value as `formation_state_t.FAULT_PROPULSION`; always with [`FAULT_MOTION`]).
pub const FAULT_PROPULSION: i32 = 4;

/// Thresholds of fault detection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    /// Epsilon: a robot that stays within this distance counts as not moving, m. Default 0.4:
    /// a robot whose propulsion stopped still glides (little drag at low speed) and drifts
    /// with the current, a few cm/s, so a smaller ball never contains a dead robot for `T`
    /// (at 0.05 m no propulsion stop was detected on the team missions); 0.4 m in 5 s is
    /// 8 cm/s, above that drift and below the team's 0.12-0.2 m/s cruise.
    pub stall_distance_m: f64,
    /// T: a robot that does not move for this long (and has no excuse) is faulty, s.
    pub stall_time_s: f64,
    /// A follower within this distance of its commanded target is where it should be, m.
    pub target_tolerance_m: f64,
    /// No status message for this long is a heartbeat loss, s (message time).
    pub heartbeat_timeout_s: f64,
    /// A robot taken out rejoins, at the end of the ranks, once its own driver has vouched
    /// for it (status `Driving`: propulsion watch clear, no failsafe, IMU or link fault,
    /// heartbeat alive) for this long without a break, s; 0 never. Default 10: twice the
    /// propulsion watch's own 5 s of healthy evidence before it clears, so one good stretch
    /// of a flickering fault does not bring a robot back.
    pub rejoin_after_s: f64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            stall_distance_m: 0.4,
            stall_time_s: 5.0,
            target_tolerance_m: 0.3,
            heartbeat_timeout_s: 1.0,
            rejoin_after_s: 10.0,
        }
    }
}

/// Why a robot that is not moving is not at fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Excuse {
    /// The team is forming up before its first move.
    Forming,
    /// The formation has reached the goal.
    Done,
    /// The leader is within the goal tolerance.
    AtGoal,
    /// The planner reports that the leader has nowhere to go (NO_PATH, AT_GOAL, ...), or has
    /// not yet planned for this leader.
    PlannerWaiting,
    /// The robot just took a new role; it gets a full `T` from now.
    NewRole,
    /// A follower is at its commanded target.
    AtTarget,
    /// A follower's commanded target has not moved away since the robot stopped.
    TargetNotMoving,
}

/// The motion state of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionState {
    /// No pose seen yet.
    Unknown,
    /// Moved beyond epsilon at the last pose.
    Moving,
    /// Within epsilon of the anchor since `since_utime`.
    Still {
        /// Utime of the anchor pose.
        since_utime: i64,
    },
    /// Not moving, but excused.
    Excused(Excuse),
    /// Declared stopped (latched).
    Faulty {
        /// Tick utime at which the fault was declared.
        since_utime: i64,
    },
}

/// What a robot is doing, as far as fault detection needs to know.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Duty {
    /// Leads: must move unless `excuse` is given.
    Leader {
        /// A reason to stand still, if any.
        excuse: Option<Excuse>,
    },
    /// Follows a commanded target.
    Follower {
        /// Where the robot was last told to go.
        commanded_target_m: Vector2<f64>,
        /// A reason to stand still regardless of the target, if any.
        excuse: Option<Excuse>,
    },
}

/// Motion-fault state machine of one robot.
#[derive(Debug, Clone)]
pub struct MotionMonitor {
    anchor_m: Option<Vector2<f64>>,
    anchor_utime: i64,
    last_pose_utime: i64,
    last_position_m: Vector2<f64>,
    /// Target when the clock last restarted; "moves away" is measured against it.
    target_ref_m: Option<Vector2<f64>>,
    state: MotionState,
}

impl Default for MotionMonitor {
    fn default() -> Self {
        MotionMonitor {
            anchor_m: None,
            anchor_utime: 0,
            last_pose_utime: 0,
            last_position_m: Vector2::zeros(),
            target_ref_m: None,
            state: MotionState::Unknown,
        }
    }
}

impl MotionMonitor {
    /// Record a pose. Poses older than the last one are ignored.
    pub fn observe(&mut self, utime: i64, position_m: Vector2<f64>, cfg: &FaultConfig) {
        if self.anchor_m.is_some() && utime < self.last_pose_utime {
            return;
        }
        self.last_pose_utime = utime;
        self.last_position_m = position_m;
        let moved = match self.anchor_m {
            None => true,
            Some(a) => (position_m - a).norm() > cfg.stall_distance_m,
        };
        if moved {
            self.restart(utime, position_m);
            if !matches!(self.state, MotionState::Faulty { .. }) {
                self.state = MotionState::Moving;
            }
        }
    }

    fn restart(&mut self, utime: i64, position_m: Vector2<f64>) {
        self.anchor_m = Some(position_m);
        self.anchor_utime = utime;
        self.target_ref_m = None;
    }

    /// Advance the state machine at tick time `now_utime`; returns `true` exactly once, when the
    /// robot is declared faulty.
    pub fn evaluate(&mut self, now_utime: i64, duty: &Duty, cfg: &FaultConfig) -> bool {
        if matches!(
            self.state,
            MotionState::Faulty { .. } | MotionState::Unknown
        ) {
            return false;
        }
        let excuse = match *duty {
            Duty::Leader { excuse } => excuse,
            Duty::Follower {
                commanded_target_m,
                excuse,
            } => excuse.or_else(|| self.follower_excuse(&commanded_target_m, cfg)),
        };
        if let Some(e) = excuse {
            // The clock restarts: the robot gets a full T once the excuse ends.
            self.anchor_m = Some(self.last_position_m);
            self.anchor_utime = self.last_pose_utime;
            if !matches!(e, Excuse::TargetNotMoving) {
                self.target_ref_m = None;
            }
            self.state = MotionState::Excused(e);
            return false;
        }
        if matches!(self.state, MotionState::Excused(_)) {
            // The excuse just ended: the clock starts now, not at the last excused pose.
            self.anchor_m = Some(self.last_position_m);
            self.anchor_utime = self.anchor_utime.max(now_utime);
        }
        let still_us = self.last_pose_utime.saturating_sub(self.anchor_utime);
        let stall_us = (cfg.stall_time_s * 1e6).round() as i64;
        if still_us >= stall_us {
            self.state = MotionState::Faulty {
                since_utime: now_utime,
            };
            return true;
        }
        self.state = if still_us > 0 {
            MotionState::Still {
                since_utime: self.anchor_utime,
            }
        } else {
            MotionState::Moving
        };
        false
    }

    fn follower_excuse(&mut self, target_m: &Vector2<f64>, cfg: &FaultConfig) -> Option<Excuse> {
        if (self.last_position_m - target_m).norm() <= cfg.target_tolerance_m {
            return Some(Excuse::AtTarget);
        }
        let reference = *self.target_ref_m.get_or_insert(*target_m);
        if (target_m - reference).norm() <= cfg.stall_distance_m {
            return Some(Excuse::TargetNotMoving);
        }
        None
    }

    /// Give the robot a fresh `T` (e.g. when its role changes).
    pub fn grant_grace(&mut self) {
        if !matches!(
            self.state,
            MotionState::Faulty { .. } | MotionState::Unknown
        ) {
            self.anchor_m = Some(self.last_position_m);
            self.anchor_utime = self.last_pose_utime;
            self.target_ref_m = None;
            self.state = MotionState::Excused(Excuse::NewRole);
        }
    }

    /// Declares the robot faulty now, whatever its motion (its driver says it cannot move).
    pub fn declare_faulty(&mut self, now_utime: i64) {
        self.state = MotionState::Faulty {
            since_utime: now_utime,
        };
    }

    /// Takes back a stall verdict: the clock restarts from the last pose (the robot made no
    /// progress, but it is not taken out for that alone).
    pub fn forgive(&mut self) {
        self.anchor_m = Some(self.last_position_m);
        self.anchor_utime = self.last_pose_utime;
        self.target_ref_m = None;
        self.state = MotionState::Moving;
    }

    /// Current state.
    pub fn state(&self) -> MotionState {
        self.state
    }

    /// True once declared faulty.
    pub fn is_faulty(&self) -> bool {
        matches!(self.state, MotionState::Faulty { .. })
    }
}

/// A change of heartbeat state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeartbeatEvent {
    /// No status for the timeout.
    Lost,
    /// Status messages are back.
    Restored,
}

/// Heartbeat state machine of one robot (message time).
#[derive(Debug, Clone, Default)]
pub struct HeartbeatMonitor {
    /// Last status utime, or the utime the robot was first watched.
    last_utime: Option<i64>,
    lost: bool,
}

impl HeartbeatMonitor {
    /// Start the clock at `utime` if it has not started (first sighting of the robot).
    pub fn watch_from(&mut self, utime: i64) {
        if self.last_utime.is_none() {
            self.last_utime = Some(utime);
        }
    }

    /// Record a status message.
    pub fn observe(&mut self, utime: i64) {
        self.last_utime = Some(self.last_utime.map_or(utime, |u| u.max(utime)));
    }

    /// Advance at `now_utime`; returns the state change, if any.
    pub fn evaluate(&mut self, now_utime: i64, cfg: &FaultConfig) -> Option<HeartbeatEvent> {
        let last = self.last_utime?;
        let timeout_us = (cfg.heartbeat_timeout_s * 1e6).round() as i64;
        let lost = now_utime.saturating_sub(last) > timeout_us;
        if lost != self.lost {
            self.lost = lost;
            Some(if lost {
                HeartbeatEvent::Lost
            } else {
                HeartbeatEvent::Restored
            })
        } else {
            None
        }
    }

    /// True while the heartbeat is lost.
    pub fn is_lost(&self) -> bool {
        self.lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000;

    #[test]
    fn leader_that_stops_is_faulty_after_t() {
        // The timing below is worked out for a 5 cm ball (the default is 0.4 m).
        let cfg = FaultConfig {
            stall_distance_m: 0.05,
            ..FaultConfig::default()
        };
        let mut m = MotionMonitor::default();
        let duty = Duty::Leader { excuse: None };
        // Moves 0.1 m per 0.05 s pose (faster than epsilon per pose) until t = 2 s, then stops.
        let mut declared = None;
        for k in 0..400 {
            let t = k * S / 20;
            let x = (k.min(40)) as f64 * 0.1;
            m.observe(t, Vector2::new(x, 0.0), &cfg);
            if k % 2 == 0 && m.evaluate(t, &duty, &cfg) {
                declared = Some(t);
            }
        }
        let d = declared.expect("never declared");
        assert!((7 * S..=7 * S + S / 10).contains(&d), "{d}");
        assert!(m.is_faulty());
    }

    #[test]
    fn excused_leader_gets_full_t_after_excuse() {
        let cfg = FaultConfig::default();
        let mut m = MotionMonitor::default();
        m.observe(0, Vector2::zeros(), &cfg);
        for k in 0..100 {
            let t = k * S / 10;
            m.observe(t, Vector2::zeros(), &cfg);
            let excuse = if t < 8 * S {
                Some(Excuse::PlannerWaiting)
            } else {
                None
            };
            let f = m.evaluate(t, &Duty::Leader { excuse }, &cfg);
            // Excused until 8 s, so no fault before 8 + 5 = 13 s (the loop ends at 9.9 s).
            assert!(!f, "false alarm at {t}");
        }
        assert!(matches!(m.state(), MotionState::Still { .. }));
    }

    #[test]
    fn follower_with_static_target_is_not_faulty() {
        let cfg = FaultConfig::default();
        let mut m = MotionMonitor::default();
        let duty = Duty::Follower {
            commanded_target_m: Vector2::new(3.0, 0.0),
            excuse: None,
        };
        for k in 0..200 {
            let t = k * S / 10;
            m.observe(t, Vector2::zeros(), &cfg);
            assert!(!m.evaluate(t, &duty, &cfg));
        }
        assert_eq!(m.state(), MotionState::Excused(Excuse::TargetNotMoving));
    }

    #[test]
    fn follower_whose_target_moves_away_is_faulty() {
        // The timing below is worked out for a 5 cm ball (the default is 0.4 m).
        let cfg = FaultConfig {
            stall_distance_m: 0.05,
            ..FaultConfig::default()
        };
        let mut m = MotionMonitor::default();
        let mut declared = None;
        for k in 0..200 {
            let t = k * S / 10;
            m.observe(t, Vector2::zeros(), &cfg);
            // The target starts moving away at 3 s, 0.3 m/s.
            let tx = 1.0 + 0.03 * (k as f64 - 30.0).max(0.0);
            let duty = Duty::Follower {
                commanded_target_m: Vector2::new(tx, 0.0),
                excuse: None,
            };
            if m.evaluate(t, &duty, &cfg) {
                declared = Some(t);
            }
        }
        let d = declared.expect("never declared");
        // The target leaves the epsilon ball at 3.2 s; fault within [T, T + one tick] after that.
        assert!((8 * S..=8 * S + 3 * S / 10).contains(&d), "{d}");
    }

    #[test]
    fn heartbeat_lost_and_restored() {
        let cfg = FaultConfig::default();
        let mut h = HeartbeatMonitor::default();
        assert_eq!(h.evaluate(10 * S, &cfg), None); // never watched: nothing to say
        h.watch_from(0);
        h.observe(S / 5);
        assert_eq!(h.evaluate(S, &cfg), None);
        assert_eq!(h.evaluate(S + S / 5 + 1, &cfg), Some(HeartbeatEvent::Lost));
        assert!(h.is_lost());
        assert_eq!(h.evaluate(2 * S, &cfg), None);
        h.observe(2 * S);
        assert_eq!(h.evaluate(2 * S, &cfg), Some(HeartbeatEvent::Restored));
    }
}
