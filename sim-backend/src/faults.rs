//! Fault injection: scheduled (from the config) or immediate (from a test or the CLI).
//!
//! | fault | effect | visible to the robot? |
//! |---|---|---|
//! | `propulsion_stop` | all four pumps stop producing thrust; commands are still accepted | no: feedback keeps reporting the commanded thrust (the paper's leader fault) |
//! | `thruster_failure` | one pump stops | yes: its feedback reads 0 N, 0 A |
//! | `imu_dropout` | no IMU samples; `read_sample` returns an error (or `Ok(None)` with `silent`) | yes |
//! | `obstacle_feed_silent` | no obstacle reports (pending ones are lost) | only by their absence |
//!
//! Every fault may end (`until_s`), except that a propulsion stop or thruster failure that
//! ends simply lets the pump produce again.

use crate::error::{check_range, Error, Result};
use hal::NUM_THRUSTERS;
use serde::{Deserialize, Serialize};

/// What fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultKind {
    /// All propulsion stops silently.
    PropulsionStop,
    /// One thruster (0..4) stops.
    ThrusterFailure {
        /// Index of the thruster that stops, 0..4 (hal's numbering).
        thruster: usize,
    },
    /// The IMU stops delivering. `silent`: reads return `Ok(None)` instead of an error.
    ImuDropout {
        /// Reads return `Ok(None)` (no sample yet) rather than an error. Default false.
        #[serde(default)]
        silent: bool,
    },
    /// The obstacle feed stops reporting.
    ObstacleFeedSilent,
}

/// A fault in the schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultSpec {
    /// Robot index.
    pub robot: usize,
    /// Sim time it starts, s.
    pub at_s: f64,
    /// Sim time it ends, s (none = permanent).
    #[serde(default)]
    pub until_s: Option<f64>,
    /// What fails.
    #[serde(flatten)]
    pub fault: FaultKind,
}

impl FaultSpec {
    /// Checks ranges against a world of `num_robots`.
    pub fn validate(&self, num_robots: usize) -> Result<()> {
        if self.robot >= num_robots {
            return Err(Error::Config(format!(
                "fault for robot {} but the world has {num_robots} robots",
                self.robot
            )));
        }
        check_range("faults.at_s", self.at_s, 0.0, 1e9)?;
        if let Some(u) = self.until_s {
            check_range("faults.until_s", u, self.at_s, 1e9)?;
        }
        if let FaultKind::ThrusterFailure { thruster } = self.fault {
            if thruster >= NUM_THRUSTERS {
                return Err(Error::Config(format!(
                    "fault thruster {thruster} >= {NUM_THRUSTERS}"
                )));
            }
        }
        Ok(())
    }
}

/// The faults active on one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultState {
    /// No pump produces thrust, while feedback still reports the command.
    pub propulsion_stopped: bool,
    /// Per thruster: the pump produces nothing and its feedback reads 0 N, 0 A.
    pub thruster_failed: [bool; NUM_THRUSTERS],
    /// The IMU delivers no samples.
    pub imu_dropout: bool,
    /// During an IMU dropout, reads return `Ok(None)` instead of an error.
    pub imu_dropout_silent: bool,
    /// The obstacle feed reports nothing.
    pub obstacle_feed_silent: bool,
}

impl FaultState {
    /// Turns a fault on or off.
    pub fn set(&mut self, fault: FaultKind, active: bool) {
        match fault {
            FaultKind::PropulsionStop => self.propulsion_stopped = active,
            FaultKind::ThrusterFailure { thruster } => {
                if let Some(f) = self.thruster_failed.get_mut(thruster) {
                    *f = active;
                }
            }
            FaultKind::ImuDropout { silent } => {
                self.imu_dropout = active;
                self.imu_dropout_silent = silent && active;
            }
            FaultKind::ObstacleFeedSilent => self.obstacle_feed_silent = active,
        }
    }

    /// Which pumps produce thrust.
    pub fn producing(&self) -> [bool; NUM_THRUSTERS] {
        let mut p = [!self.propulsion_stopped; NUM_THRUSTERS];
        for (k, f) in self.thruster_failed.iter().enumerate() {
            if *f {
                p[k] = false;
            }
        }
        p
    }

    /// True when any fault is active.
    pub fn any(&self) -> bool {
        self.propulsion_stopped
            || self.thruster_failed.iter().any(|f| *f)
            || self.imu_dropout
            || self.obstacle_feed_silent
    }
}

/// A start or end of a fault, in time order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEvent {
    /// Sim time it takes effect, µs.
    pub utime: i64,
    /// Robot index.
    pub robot: usize,
    /// The fault that starts or ends.
    pub fault: FaultKind,
    /// True for the start, false for the end.
    pub active: bool,
}

/// The schedule as a time-ordered list of events, consumed as sim time passes.
#[derive(Debug, Clone, Default)]
pub struct FaultSchedule {
    events: Vec<FaultEvent>,
    next: usize,
}

impl FaultSchedule {
    /// Orders the specs' starts and ends by time (ties keep config order; an end before a
    /// start at the same time).
    pub fn new(specs: &[FaultSpec]) -> Self {
        let mut events = Vec::with_capacity(specs.len() * 2);
        for s in specs {
            events.push(FaultEvent {
                utime: (s.at_s * 1e6).round() as i64,
                robot: s.robot,
                fault: s.fault,
                active: true,
            });
            if let Some(u) = s.until_s {
                events.push(FaultEvent {
                    utime: (u * 1e6).round() as i64,
                    robot: s.robot,
                    fault: s.fault,
                    active: false,
                });
            }
        }
        // Stable sort: deterministic for equal keys.
        events.sort_by_key(|e| (e.utime, e.active));
        Self { events, next: 0 }
    }

    /// Events due at or before `utime` not yet returned.
    pub fn due(&mut self, utime: i64) -> &[FaultEvent] {
        let start = self.next;
        while self.next < self.events.len() && self.events[self.next].utime <= utime {
            self.next += 1;
        }
        &self.events[start..self.next]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_from_toml() {
        #[derive(Deserialize)]
        struct W {
            faults: Vec<FaultSpec>,
        }
        let w: W = toml::from_str(
            r#"
            [[faults]]
            robot = 0
            at_s = 30.0
            kind = "propulsion_stop"

            [[faults]]
            robot = 1
            at_s = 5.0
            until_s = 8.0
            kind = "thruster_failure"
            thruster = 2

            [[faults]]
            robot = 2
            at_s = 1.0
            kind = "imu_dropout"
            "#,
        )
        .unwrap();
        assert_eq!(w.faults[0].fault, FaultKind::PropulsionStop);
        assert_eq!(
            w.faults[1].fault,
            FaultKind::ThrusterFailure { thruster: 2 }
        );
        assert_eq!(w.faults[2].fault, FaultKind::ImuDropout { silent: false });
        assert!(w.faults[1].validate(3).is_ok());
        assert!(w.faults[1].validate(1).is_err());
        let typo = toml::from_str::<W>(
            "[[faults]]\nrobot = 0\nat_s = 1.0\nkind = \"imu_dropout\"\nsilnt = true",
        );
        assert!(typo.is_err(), "unknown keys are rejected");
    }

    #[test]
    fn schedule_orders_and_consumes() {
        let specs = [
            FaultSpec {
                robot: 0,
                at_s: 2.0,
                until_s: Some(3.0),
                fault: FaultKind::ObstacleFeedSilent,
            },
            FaultSpec {
                robot: 1,
                at_s: 1.0,
                until_s: None,
                fault: FaultKind::PropulsionStop,
            },
        ];
        let mut s = FaultSchedule::new(&specs);
        assert!(s.due(999_999).is_empty());
        assert_eq!(s.due(2_000_000).len(), 2);
        let end = s.due(5_000_000);
        assert_eq!(end.len(), 1);
        assert!(!end[0].active);
        assert!(s.due(i64::MAX).is_empty());
    }

    #[test]
    fn producing_mask() {
        let mut f = FaultState::default();
        assert_eq!(f.producing(), [true; 4]);
        f.set(FaultKind::ThrusterFailure { thruster: 3 }, true);
        assert_eq!(f.producing(), [true, true, true, false]);
        f.set(FaultKind::PropulsionStop, true);
        assert_eq!(f.producing(), [false; 4]);
        assert!(f.any());
    }
}
