//! Configuration of the planner node (TOML), see `docs/planner.md`.
//!
//! ```
//! use planner::config::PlannerConfig;
//! let cfg = PlannerConfig::from_toml_str("c.toml", r#"
//!     leader_id = 2
//!     [grid]
//!     x_min_m = -20.0
//!     x_max_m = 20.0
//!     y_min_m = -20.0
//!     y_max_m = 20.0
//!     resolution_m = 0.25
//!     robot_radius_m = 0.15
//!     safety_margin_m = 0.1
//! "#).unwrap();
//! assert_eq!(cfg.leader_id, 2);
//! assert_eq!(cfg.lookahead_m, 1.0); // default
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::grid::GridConfig;
use crate::{Error, Result};

fn d_leader() -> i32 {
    0
}
fn d_lookahead() -> f64 {
    1.0
}
fn d_tol() -> f64 {
    0.5
}
fn d_speed() -> f64 {
    0.3
}
fn d_max_radius() -> f64 {
    10.0
}
fn d_faulty_radius() -> f64 {
    0.15
}
fn d_repeat() -> f64 {
    1.0
}
fn d_setpoint() -> f64 {
    0.1
}
fn d_jump() -> f64 {
    1.0
}
fn d_true() -> bool {
    true
}
fn d_obstacle_pos_std() -> f64 {
    0.03
}
fn d_obstacle_radius_std() -> f64 {
    0.01
}
fn d_gate() -> f64 {
    5.0
}
fn d_update_cells() -> f64 {
    0.25
}
fn d_gain_fraction() -> f64 {
    0.05
}
fn d_gain_m() -> f64 {
    0.3
}
fn d_lead() -> f64 {
    1.0
}

/// Everything the planner node needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Leader until a `SHOAL_FORMATION` message says otherwise.
    #[serde(default = "d_leader")]
    pub leader_id: i32,
    /// Publish the leader's setpoints before any formation state has arrived (a planner
    /// running without a formation node).
    #[serde(default = "d_true")]
    pub command_leader_before_formation: bool,
    /// Grid bounds, resolution and inflation.
    pub grid: GridConfig,
    /// The leader's POSITION target (a carrot) sits this far ahead of its projection on the
    /// path, m; default 1.0 (see [`crate::tracking`] for why). A small tank wants a shorter one.
    #[serde(default = "d_lookahead")]
    pub lookahead_m: f64,
    /// The leader's velocity feed-forward slows down linearly over this last stretch of the
    /// path (to zero at the goal), m; default 1.0 (0.3 m/s ramps down at 0.3 1/s, gentler
    /// than the position loop).
    #[serde(default = "d_lead")]
    pub goal_slow_down_m: f64,
    /// Replan when the leader is farther than this from its path, m.
    #[serde(default = "d_tol")]
    pub off_path_tolerance_m: f64,
    /// Speed limit sent with the leader's setpoints, m/s.
    #[serde(default = "d_speed")]
    pub max_speed_m_s: f64,
    /// Obstacle reports with a larger radius are rejected as garbage, m.
    #[serde(default = "d_max_radius")]
    pub max_obstacle_radius_m: f64,
    /// Radius of a faulty robot treated as an obstacle (before inflation), m.
    #[serde(default = "d_faulty_radius")]
    pub faulty_robot_radius_m: f64,
    /// `SHOAL_PATH` is repeated at this period (message time), s.
    #[serde(default = "d_repeat")]
    pub path_repeat_s: f64,
    /// Period of the leader's setpoints (message time), s.
    #[serde(default = "d_setpoint")]
    pub setpoint_period_s: f64,
    /// Messages whose utime is more than this ahead of the clock are rejected, s. Default 1:
    /// every stream the planner takes runs at 5 Hz or faster, so a live bus never moves a
    /// second between two messages, while one forged far-future stamp must not become the
    /// clock ([`bus::stamp`]).
    #[serde(default = "d_jump")]
    pub max_clock_jump_s: f64,
    /// Assumed noise of a reported obstacle centre, per axis (fusion), m.
    #[serde(default = "d_obstacle_pos_std")]
    pub obstacle_position_std_m: f64,
    /// Assumed noise of a reported obstacle radius (fusion), m.
    #[serde(default = "d_obstacle_radius_std")]
    pub obstacle_radius_std_m: f64,
    /// A report farther than this many standard deviations from the fused estimate is an
    /// outlier; two agreeing outliers are a move.
    #[serde(default = "d_gate")]
    pub obstacle_gate_sigma: f64,
    /// The grid takes a fused obstacle (or a faulty robot) again only when it sticks out of
    /// the circle in the grid by more than this fraction of a cell (twice that to shrink).
    #[serde(default = "d_update_cells")]
    pub obstacle_update_cells: f64,
    /// A new path replaces a valid, unblocked current one only if it is shorter than the
    /// current path's remaining length by this fraction of it...
    #[serde(default = "d_gain_fraction")]
    pub replace_min_gain_fraction: f64,
    /// ...plus this, m.
    #[serde(default = "d_gain_m")]
    pub replace_min_gain_m: f64,
}

impl PlannerConfig {
    /// A configuration with default values around a grid.
    pub fn with_grid(grid: GridConfig) -> Self {
        Self {
            leader_id: d_leader(),
            command_leader_before_formation: true,
            grid,
            lookahead_m: d_lookahead(),
            goal_slow_down_m: d_lead(),
            off_path_tolerance_m: d_tol(),
            max_speed_m_s: d_speed(),
            max_obstacle_radius_m: d_max_radius(),
            faulty_robot_radius_m: d_faulty_radius(),
            path_repeat_s: d_repeat(),
            setpoint_period_s: d_setpoint(),
            max_clock_jump_s: d_jump(),
            obstacle_position_std_m: d_obstacle_pos_std(),
            obstacle_radius_std_m: d_obstacle_radius_std(),
            obstacle_gate_sigma: d_gate(),
            obstacle_update_cells: d_update_cells(),
            replace_min_gain_fraction: d_gain_fraction(),
            replace_min_gain_m: d_gain_m(),
        }
    }

    /// Parses and validates TOML text; `file` names the source in errors.
    pub fn from_toml_str(file: &str, text: &str) -> Result<Self> {
        let cfg: Self =
            toml::from_str(text).map_err(|e| Error::InvalidConfig(format!("{file}: {e}")))?;
        cfg.validate()
            .map_err(|e| Error::InvalidConfig(format!("{file}: {e}")))?;
        Ok(cfg)
    }

    /// Loads and validates a TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            file: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&path.display().to_string(), &text)
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<()> {
        self.grid.validate()?;
        let positive = [
            ("lookahead_m", self.lookahead_m),
            ("off_path_tolerance_m", self.off_path_tolerance_m),
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_obstacle_radius_m", self.max_obstacle_radius_m),
            ("path_repeat_s", self.path_repeat_s),
            ("setpoint_period_s", self.setpoint_period_s),
            ("max_clock_jump_s", self.max_clock_jump_s),
            ("obstacle_gate_sigma", self.obstacle_gate_sigma),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidConfig(format!(
                    "{name} must be a positive number, got {v}"
                )));
            }
        }
        let non_negative = [
            ("faulty_robot_radius_m", self.faulty_robot_radius_m),
            ("obstacle_position_std_m", self.obstacle_position_std_m),
            ("obstacle_radius_std_m", self.obstacle_radius_std_m),
            ("obstacle_update_cells", self.obstacle_update_cells),
            ("replace_min_gain_m", self.replace_min_gain_m),
            ("goal_slow_down_m", self.goal_slow_down_m),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidConfig(format!(
                    "{name} must be >= 0, got {v}"
                )));
            }
        }
        let f = self.replace_min_gain_fraction;
        if !(f.is_finite() && (0.0..1.0).contains(&f)) {
            return Err(Error::InvalidConfig(format!(
                "replace_min_gain_fraction must be in [0, 1), got {f}"
            )));
        }
        Ok(())
    }
}
