//! The run summary (`summary.json`) and its table.
//!
//! Everything except [`Summary::timing`] is computed from the logged messages plus the
//! scenario, so re-analysing `run.lcmlog` gives the same summary (`shoal eval` and the tests
//! rely on that).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

/// RMS and maximum of a stream of errors.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Root mean square of the samples, m (0 without samples).
    pub rms_m: f64,
    /// Largest magnitude of a sample, m (0 without samples).
    pub max_m: f64,
    /// Finite samples taken (non-finite ones are skipped).
    pub samples: u64,
}

/// Running accumulator behind [`ErrorStats`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Accum {
    n: u64,
    sum_sq: f64,
    max: f64,
}

impl Accum {
    /// Adds a sample (non-finite samples are skipped).
    pub fn push(&mut self, x: f64) {
        if x.is_finite() {
            self.n += 1;
            self.sum_sq += x * x;
            self.max = self.max.max(x.abs());
        }
    }
    /// The statistics of the samples pushed so far.
    pub fn stats(&self) -> ErrorStats {
        ErrorStats {
            rms_m: if self.n == 0 {
                0.0
            } else {
                (self.sum_sq / self.n as f64).sqrt()
            },
            max_m: self.max,
            samples: self.n,
        }
    }
}

/// One robot's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotSummary {
    /// The robot's id (`robots[].id` in the scenario).
    pub id: i32,
    /// Leader: within the goal tolerance of the goal; follower: at its formation place.
    pub goal_reached: bool,
    /// False for a robot taken out by a fault (not expected to arrive).
    pub expected: bool,
    /// Role in the last formation state believed: `leader`, `follower K` (rank K), `faulty` (taken
    /// out for a motion fault) or `idle` (not in the ranks); always `leader` without a formation.
    pub final_role: String,
    /// Last judged position (x, y), world frame, m; the start position if never observed.
    pub final_position_m: [f64; 2],
    /// Distance from [`Self::final_position_m`] to `goal.position_m`, m.
    pub final_distance_to_goal_m: f64,
    /// Smallest distance to `goal.position_m` over every `SHOAL_TRUTH` sample, m.
    pub min_distance_to_goal_m: f64,
    /// Length of the judged track, summed between consecutive `SHOAL_TRUTH` samples, m.
    pub distance_travelled_m: f64,
    /// Where the judge took this robot's positions from: the simulated truth (`sim://`), or
    /// the robot's own estimate (robots that move in another world: `serial://`,
    /// `replay://`; their collisions are not observed, only their clearances).
    #[serde(default = "sim_source")]
    pub position_source: String,
}

fn sim_source() -> String {
    crate::measure::intake::SOURCE_SIM.to_string()
}

/// Path lengths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathSummary {
    /// A* on the final known map from the first plan's start, m.
    pub optimal_m: Option<f64>,
    /// The plans as followed, stitched at each replan, m.
    pub planned_m: Option<f64>,
    /// The first plan's length, m.
    pub first_plan_m: Option<f64>,
    /// Distance travelled by whoever led (the virtual leader in V mode), m.
    pub executed_m: f64,
    /// planned / optimal.
    pub planned_over_optimal: Option<f64>,
    /// Plans recorded: `SHOAL_PATH` messages with a new `plan_seq`, once the formation has ranks
    /// (every plan without a formation), whatever their status.
    pub plans: u64,
    /// Of [`Self::plans`], those whose status is neither `OK` nor `AT_GOAL` (no path, start or goal
    /// blocked, no goal).
    pub plans_without_path: u64,
}

/// Collisions by kind.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CollisionSummary {
    /// Every collision reported by the sim (`SHOAL_COLLISION`: one per new contact) and
    /// believed by the judge.
    pub total: u64,
    /// Hull against a pillar.
    pub with_obstacle: u64,
    /// Hull against another robot's hull (one event per pair).
    pub with_robot: u64,
    /// Hull against a tank wall or the floor (every kind other than obstacle and robot).
    pub with_wall: u64,
    /// Of all collisions, those of a robot whose propulsion had failed (drifting, it cannot
    /// avoid anything) with an obstacle, a wall or another such robot.
    pub unpowered: u64,
    /// The first events: (time s, robot, kind, other id).
    pub first_events: Vec<(f64, i32, String, i32)>,
}

/// A formation mode change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeSwitch {
    /// Sim time of the first formation state in the new mode, s.
    pub t_s: f64,
    /// Previous mode: `FORMING`, `V`, `LINE` or `DONE`.
    pub from: String,
    /// New mode, named as [`Self::from`].
    pub to: String,
    /// The formation node's `reason` for the change (`formation_state_t.reason`).
    pub reason: String,
}

/// A change of the real leader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderChange {
    /// Sim time of the first formation state naming the new leader, s.
    pub t_s: f64,
    /// Robot id of the previous real leader.
    pub from: i32,
    /// Robot id of the new real leader.
    pub to: i32,
}

/// Formation quality.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationSummary {
    /// V / triangle mode: truth distance to the ideal slot.
    pub v_error: ErrorStats,
    /// Line mode: along-track spacing error behind the predecessor (settled followers).
    pub line_spacing_error: ErrorStats,
    /// Every mode change after the first formation state, in time order.
    pub mode_switches: Vec<ModeSwitch>,
    /// Every change from one real leader to another, in time order (a virtual leader, id -1, is
    /// never one end of a change).
    pub leader_changes: Vec<LeaderChange>,
    /// Mode of the last formation state: `FORMING`, `V`, `LINE` or `DONE`.
    pub final_mode: String,
    /// Leader of the last formation state (-1: the virtual leader).
    pub final_leader: i32,
}

/// One injected fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultSummary {
    /// Robot id the fault hit, as drawn for the run's seed.
    pub robot: i32,
    /// The scenario's fault kind: `propulsion_stop`, `thruster_failure`, `imu_dropout` or
    /// `obstacle_feed_silent`.
    pub kind: String,
    /// Sim time the fault starts (`faults[].at_s` as drawn for the seed), s.
    pub injected_s: f64,
    /// Sim time of the first detection signal for this kind and robot at or after the injection,
    /// s; `None` if nothing detected it.
    pub detected_s: Option<f64>,
    /// `detected_s - injected_s`, s.
    pub latency_s: Option<f64>,
    /// Which signal detected it first.
    pub detected_by: Option<String>,
}

/// Wall-clock figures (not reproducible, never asserted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall-clock duration of the step loop, s.
    pub wall_s: f64,
    /// Sim seconds per wall second (infinite when the wall time rounds to 0).
    pub sim_over_wall: f64,
}

/// What the planner counted about its paths.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerCounts {
    /// New paths that replaced the current one.
    pub paths_replaced: u64,
    /// Replans whose result was not taken (the current path was kept: hysteresis).
    pub paths_kept: u64,
    /// Replacements whose route strays far from the previous one (docs/planner.md).
    pub path_flips: u64,
}

/// The whole summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The scenario's `name`.
    pub scenario: String,
    /// The seed the run used (the scenario's, or `--seed`).
    pub seed: u64,
    /// Complete, every expected robot reached, no collisions (other than unpowered ones).
    pub success: bool,
    /// Formation DONE (team) or planner AT_GOAL (single robot) before the end.
    pub complete: bool,
    /// Why the run ended: `mission complete`, `duration reached` or `interrupted`.
    pub end_reason: String,
    /// Sim time of the last message observed, s.
    pub sim_time_s: f64,
    /// From the first goal message to completion, s.
    pub mission_time_s: Option<f64>,
    /// Every robot of the scenario, by id.
    pub robots: Vec<RobotSummary>,
    /// Path lengths: optimal, planned, executed.
    pub path: PathSummary,
    /// Leader (truth) to its current plan, while following a plan.
    pub tracking_error: ErrorStats,
    /// Smallest gap between a robot's hull and an obstacle, m.
    pub min_obstacle_clearance_m: Option<f64>,
    /// Smallest gap between two hulls, m.
    pub min_robot_separation_m: Option<f64>,
    /// Smallest gap between a hull and a tank wall, m.
    pub min_wall_clearance_m: Option<f64>,
    /// Collisions reported by the sim, by kind.
    pub collisions: CollisionSummary,
    /// Clearances of robots with propulsion and the drivers' safety-layer interventions.
    #[serde(default)]
    pub safety: crate::measure::safety_measures::SafetySummary,
    /// Plans published per simulated second.
    #[serde(default)]
    pub plans_per_s: Option<f64>,
    /// The planner's own account of its paths (from its counters at the end of the run; not
    /// in the log, so absent when a summary is re-made from a log).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planner: Option<PlannerCounts>,
    /// Formation quality; `None` when no formation state was observed (a single robot).
    pub formation: Option<FormationSummary>,
    /// Every `[[faults]]` entry as drawn for the seed, in scenario order.
    pub faults: Vec<FaultSummary>,
    /// Messages logged per channel, decodable or not.
    pub messages: BTreeMap<String, u64>,
    /// Messages the judge did not believe, by reason (`mission::intake`): stamped ahead of
    /// the sim clock, formation states from a second source. Absent when none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ignored: BTreeMap<String, u64>,
    /// Wall-clock figures of the live run; `None` in a summary re-made from a log.
    pub timing: Option<Timing>,
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.3}{unit}"))
}

impl Summary {
    /// Number of messages logged.
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }

    /// The human-readable table.
    pub fn table(&self) -> String {
        let mut t = String::new();
        let mut row = |k: &str, v: String| {
            let _ = writeln!(t, "  {k:<34} {v}");
        };
        row(
            "scenario / seed",
            format!("{} / {}", self.scenario, self.seed),
        );
        row(
            "result",
            format!(
                "{} ({})",
                if self.success { "SUCCESS" } else { "FAILED" },
                self.end_reason
            ),
        );
        row("sim time", format!("{:.2} s", self.sim_time_s));
        row("mission time", opt(self.mission_time_s, " s"));
        for r in &self.robots {
            row(
                &format!("robot {} ({})", r.id, r.final_role),
                format!(
                    "goal reached: {}{}, final distance {:.3} m, travelled {:.2} m{}",
                    if r.goal_reached { "yes" } else { "no" },
                    if r.expected {
                        ""
                    } else {
                        " (faulty, not expected)"
                    },
                    r.final_distance_to_goal_m,
                    r.distance_travelled_m,
                    if r.position_source == crate::measure::intake::SOURCE_SIM {
                        String::new()
                    } else {
                        format!(" (positions: {})", r.position_source)
                    }
                ),
            );
        }
        let p = &self.path;
        row(
            "path planned / optimal",
            format!(
                "{} / {} (ratio {})",
                opt(p.planned_m, " m"),
                opt(p.optimal_m, " m"),
                opt(p.planned_over_optimal, "")
            ),
        );
        row(
            "first plan / executed",
            format!("{} / {:.3} m", opt(p.first_plan_m, " m"), p.executed_m),
        );
        row(
            "plans (without path)",
            format!(
                "{} ({}), {} per s{}",
                p.plans,
                p.plans_without_path,
                self.plans_per_s
                    .map_or_else(|| "-".to_string(), |x| format!("{x:.3}")),
                self.planner.map_or_else(String::new, |c| format!(
                    "; paths replaced {}, kept {}, flips {}",
                    c.paths_replaced, c.paths_kept, c.path_flips
                ))
            ),
        );
        row(
            "tracking error RMS / max",
            format!(
                "{:.3} / {:.3} m ({} samples)",
                self.tracking_error.rms_m, self.tracking_error.max_m, self.tracking_error.samples
            ),
        );
        row(
            "min clearance obstacle",
            opt(self.min_obstacle_clearance_m, " m"),
        );
        row(
            "min clearance wall / robots",
            format!(
                "{} / {}",
                opt(self.min_wall_clearance_m, " m"),
                opt(self.min_robot_separation_m, " m")
            ),
        );
        let s = &self.safety;
        row(
            "powered clearance pillar / robot",
            format!(
                "{} / {}",
                opt(s.min_powered_obstacle_clearance_m, " m"),
                opt(s.min_powered_robot_separation_m, " m")
            ),
        );
        row(
            "safety layer (control ticks)",
            format!(
                "pillar {}, teammate {}, boxed in {}, monitor stops {}",
                s.obstacle_limited_ticks,
                s.teammate_limited_ticks,
                s.boxed_in_ticks,
                s.monitor_stop_ticks
            ),
        );
        let c = &self.collisions;
        row(
            "collisions",
            format!(
                "{} (obstacle {}, robot {}, wall {}; unpowered {})",
                c.total, c.with_obstacle, c.with_robot, c.with_wall, c.unpowered
            ),
        );
        if let Some(f) = &self.formation {
            row(
                "formation error V RMS / max",
                format!(
                    "{:.3} / {:.3} m ({} samples)",
                    f.v_error.rms_m, f.v_error.max_m, f.v_error.samples
                ),
            );
            row(
                "line spacing error RMS / max",
                format!(
                    "{:.3} / {:.3} m ({} samples)",
                    f.line_spacing_error.rms_m,
                    f.line_spacing_error.max_m,
                    f.line_spacing_error.samples
                ),
            );
            for m in &f.mode_switches {
                row(
                    "mode switch",
                    format!("{:.2} s {} -> {} ({})", m.t_s, m.from, m.to, m.reason),
                );
            }
            for l in &f.leader_changes {
                row(
                    "leader change",
                    format!("{:.2} s robot {} -> robot {}", l.t_s, l.from, l.to),
                );
            }
            row(
                "final mode / leader",
                format!("{} / {}", f.final_mode, f.final_leader),
            );
        }
        for f in &self.faults {
            row(
                &format!("fault {} robot {}", f.kind, f.robot),
                format!(
                    "injected {:.2} s, detected {} (latency {}){}",
                    f.injected_s,
                    opt(f.detected_s, " s"),
                    opt(f.latency_s, " s"),
                    f.detected_by
                        .as_ref()
                        .map(|b| format!(" by {b}"))
                        .unwrap_or_default()
                ),
            );
        }
        row("messages logged", self.total_messages().to_string());
        if let Some(tm) = &self.timing {
            row(
                "wall time / sim:wall",
                format!("{:.2} s / {:.1}x", tm.wall_s, tm.sim_over_wall),
            );
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accum_rms_and_max() {
        let mut a = Accum::default();
        for x in [3.0, -4.0, f64::NAN] {
            a.push(x);
        }
        let s = a.stats();
        assert_eq!(s.samples, 2);
        assert!((s.rms_m - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.max_m, 4.0);
        assert_eq!(Accum::default().stats().rms_m, 0.0);
    }
}
