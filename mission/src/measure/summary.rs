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
    pub rms_m: f64,
    pub max_m: f64,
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
    pub id: i32,
    /// Leader: within the goal tolerance of the goal; follower: at its formation place.
    pub goal_reached: bool,
    /// False for a robot taken out by a fault (not expected to arrive).
    pub expected: bool,
    pub final_role: String,
    pub final_position_m: [f64; 2],
    pub final_distance_to_goal_m: f64,
    pub min_distance_to_goal_m: f64,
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
    pub plans: u64,
    pub plans_without_path: u64,
}

/// Collisions by kind.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CollisionSummary {
    pub total: u64,
    pub with_obstacle: u64,
    pub with_robot: u64,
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
    pub t_s: f64,
    pub from: String,
    pub to: String,
    pub reason: String,
}

/// A change of the real leader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderChange {
    pub t_s: f64,
    pub from: i32,
    pub to: i32,
}

/// Formation quality.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationSummary {
    /// V / triangle mode: truth distance to the ideal slot.
    pub v_error: ErrorStats,
    /// Line mode: along-track spacing error behind the predecessor (settled followers).
    pub line_spacing_error: ErrorStats,
    pub mode_switches: Vec<ModeSwitch>,
    pub leader_changes: Vec<LeaderChange>,
    pub final_mode: String,
    pub final_leader: i32,
}

/// One injected fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultSummary {
    pub robot: i32,
    pub kind: String,
    pub injected_s: f64,
    pub detected_s: Option<f64>,
    pub latency_s: Option<f64>,
    /// Which signal detected it first.
    pub detected_by: Option<String>,
}

/// Wall-clock figures (not reproducible, never asserted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub wall_s: f64,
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
    pub scenario: String,
    pub seed: u64,
    /// Complete, every expected robot reached, no collisions (other than unpowered ones).
    pub success: bool,
    /// Formation DONE (team) or planner AT_GOAL (single robot) before the end.
    pub complete: bool,
    pub end_reason: String,
    pub sim_time_s: f64,
    /// From the first goal message to completion, s.
    pub mission_time_s: Option<f64>,
    pub robots: Vec<RobotSummary>,
    pub path: PathSummary,
    /// Leader (truth) to its current plan, while following a plan.
    pub tracking_error: ErrorStats,
    /// Smallest gap between a robot's hull and an obstacle, m.
    pub min_obstacle_clearance_m: Option<f64>,
    /// Smallest gap between two hulls, m.
    pub min_robot_separation_m: Option<f64>,
    /// Smallest gap between a hull and a tank wall, m.
    pub min_wall_clearance_m: Option<f64>,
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
    pub formation: Option<FormationSummary>,
    pub faults: Vec<FaultSummary>,
    pub messages: BTreeMap<String, u64>,
    /// Messages the judge did not believe, by reason (`mission::intake`): stamped ahead of
    /// the sim clock, formation states from a second source. Absent when none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ignored: BTreeMap<String, u64>,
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
