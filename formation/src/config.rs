//! Configuration of the formation (TOML).
//!
//! ```
//! use formation::config::FormationConfig;
//! let cfg = FormationConfig::from_toml_str(r#"
//!     robot_ids = [0, 1, 2]
//!     line_spacing_m = 1.2
//!     [shape]
//!     kind = "paper_triangle"
//!     [faults]
//!     stall_time_s = 4.0
//! "#).unwrap();
//! assert_eq!(cfg.robot_ids, vec![0, 1, 2]);
//! assert_eq!(cfg.faults.stall_time_s, 4.0);
//! assert_eq!(cfg.faults.stall_distance_m, 0.4); // default
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::faults::FaultConfig;
use crate::geometry::Shape;
use crate::mode::ModeConfig;

/// Everything the formation node needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FormationConfig {
    /// Team in rank order (rank 0 is follower 1 of the paper, the first real leader).
    /// Empty: every robot with a pose when the first goal arrives, by increasing id.
    pub robot_ids: Vec<i32>,
    /// Open-water shape.
    pub shape: Shape,
    /// Control period in message time, s (10 Hz by default).
    pub control_period_s: f64,
    /// Cruise speed of the virtual leader, m/s.
    pub vl_speed_m_s: f64,
    /// The virtual leader slows down linearly once the worst formation error exceeds this, m ...
    pub vl_slowdown_error_m: f64,
    /// ... down to `vl_min_speed_fraction` of its cruise speed at this error, m.
    pub vl_crawl_error_m: f64,
    /// Slowest the virtual leader goes while moving, as a fraction of its cruise speed (never 0,
    /// so a stopped robot's target keeps moving away and the stop is detected).
    pub vl_min_speed_fraction: f64,
    /// Minimum virtual-leader displacement before its heading is updated, m. Default 0.5: the
    /// first lateral move of the virtual leader onto the path is a few cm, and a short
    /// baseline turns the whole shape toward it (and back); half a metre is a third of the
    /// paper triangle's size, so only real turns of the track rotate the formation.
    pub heading_min_displacement_m: f64,
    /// Speed limit sent with follower setpoints, m/s.
    pub follower_max_speed_m_s: f64,
    /// Spacing between consecutive robots in line mode (arc length along the track), m.
    pub line_spacing_m: f64,
    /// No target is handed out closer than this to another robot's current position, m.
    pub min_separation_m: f64,
    /// Breadcrumb spacing, m.
    pub crumb_spacing_m: f64,
    /// Length of track kept per robot, m.
    pub trail_length_m: f64,
    /// Goal tolerance used when a goal message carries none, m.
    pub default_goal_tolerance_m: f64,
    /// A path older than this (message time) no longer steers the virtual leader, s.
    pub path_timeout_s: f64,
    /// Messages whose utime is more than this ahead of the clock are rejected as garbage, s.
    /// Default 1 (see the planner's `max_clock_jump_s` and [`bus::stamp`]).
    pub max_clock_jump_s: f64,
    /// Mode switching.
    pub mode: ModeConfig,
    /// Fault detection.
    pub faults: FaultConfig,
}

impl Default for FormationConfig {
    fn default() -> Self {
        FormationConfig {
            robot_ids: Vec::new(),
            shape: Shape::PaperTriangle,
            control_period_s: 0.1,
            vl_speed_m_s: 0.2,
            vl_slowdown_error_m: 0.2,
            vl_crawl_error_m: 0.6,
            vl_min_speed_fraction: 0.25,
            heading_min_displacement_m: 0.5,
            follower_max_speed_m_s: 0.4,
            line_spacing_m: 1.0,
            min_separation_m: 0.6,
            crumb_spacing_m: 0.05,
            trail_length_m: 30.0,
            default_goal_tolerance_m: 0.5,
            path_timeout_s: 3.0,
            max_clock_jump_s: 1.0,
            mode: ModeConfig::default(),
            faults: FaultConfig::default(),
        }
    }
}

impl FormationConfig {
    /// Parse and validate TOML.
    pub fn from_toml_str(s: &str) -> Result<Self> {
        let cfg: FormationConfig = toml::from_str(s)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read, parse and validate a TOML file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let s = std::fs::read_to_string(path).map_err(|source| Error::ConfigRead {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&s)
    }

    /// Check every value; the first bad one is the error.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("control_period_s", self.control_period_s),
            ("vl_speed_m_s", self.vl_speed_m_s),
            ("follower_max_speed_m_s", self.follower_max_speed_m_s),
            ("line_spacing_m", self.line_spacing_m),
            ("min_separation_m", self.min_separation_m),
            ("crumb_spacing_m", self.crumb_spacing_m),
            ("trail_length_m", self.trail_length_m),
            ("default_goal_tolerance_m", self.default_goal_tolerance_m),
            ("path_timeout_s", self.path_timeout_s),
            ("max_clock_jump_s", self.max_clock_jump_s),
            (
                "heading_min_displacement_m",
                self.heading_min_displacement_m,
            ),
            ("mode.switch_distance_m", self.mode.switch_distance_m),
            ("mode.clear_time_s", self.mode.clear_time_s),
            ("mode.forming_tolerance_m", self.mode.forming_tolerance_m),
            ("mode.forming_timeout_s", self.mode.forming_timeout_s),
            ("faults.stall_distance_m", self.faults.stall_distance_m),
            ("faults.stall_time_s", self.faults.stall_time_s),
            ("faults.target_tolerance_m", self.faults.target_tolerance_m),
            ("faults.rejoin_after_s", self.faults.rejoin_after_s),
            (
                "faults.heartbeat_timeout_s",
                self.faults.heartbeat_timeout_s,
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidConfig(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        let non_negative = [
            ("vl_slowdown_error_m", self.vl_slowdown_error_m),
            ("mode.lookahead_m", self.mode.lookahead_m),
            ("mode.release_distance_m", self.mode.release_distance_m),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidConfig(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        if !(self.vl_crawl_error_m.is_finite() && self.vl_crawl_error_m > self.vl_slowdown_error_m)
        {
            return Err(Error::InvalidConfig(format!(
                "vl_crawl_error_m ({}) must exceed vl_slowdown_error_m ({})",
                self.vl_crawl_error_m, self.vl_slowdown_error_m
            )));
        }
        if !(self.vl_min_speed_fraction > 0.0 && self.vl_min_speed_fraction <= 1.0) {
            return Err(Error::InvalidConfig(format!(
                "vl_min_speed_fraction must be in (0, 1], got {}",
                self.vl_min_speed_fraction
            )));
        }
        if self.line_spacing_m < self.min_separation_m {
            return Err(Error::InvalidConfig(format!(
                "line_spacing_m ({}) must be at least min_separation_m ({})",
                self.line_spacing_m, self.min_separation_m
            )));
        }
        let mut ids = self.robot_ids.clone();
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) || ids.iter().any(|&i| i < 0) {
            return Err(Error::InvalidConfig(
                "robot_ids must be distinct and non-negative".into(),
            ));
        }
        if !matches!(self.shape, Shape::InitialPositions) {
            let n = self.shape.slots()?.len();
            if !self.robot_ids.is_empty() && n < self.robot_ids.len() {
                return Err(Error::InvalidConfig(format!(
                    "shape: the {} shape has {n} slots but robot_ids lists {} robots; give it a \
                     slot per robot (e.g. kind = \"v\" with count = {})",
                    shape_name(&self.shape),
                    self.robot_ids.len(),
                    self.robot_ids.len()
                )));
            }
        }
        Ok(())
    }
}

/// The shape's `kind` as the configuration writes it.
fn shape_name(s: &Shape) -> &'static str {
    match s {
        Shape::PaperTriangle => "paper_triangle",
        Shape::Triangle { .. } => "triangle",
        Shape::V { .. } => "v",
        Shape::Line { .. } => "line",
        Shape::InitialPositions => "initial_positions",
        Shape::Custom { .. } => "custom",
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn too_few_slots_names_the_shape_and_the_fix() {
        let cfg = FormationConfig {
            robot_ids: vec![0, 1, 2, 3],
            ..FormationConfig::default()
        };
        let err = cfg.validate().unwrap_err().to_string();
        assert!(
            err.contains("the paper_triangle shape has 3 slots but robot_ids lists 4 robots"),
            "{err}"
        );
        assert!(err.contains("kind = \"v\" with count = 4"), "{err}");
    }
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let cfg = FormationConfig::default();
        cfg.validate().unwrap();
        let s = toml::to_string(&cfg).unwrap();
        assert_eq!(FormationConfig::from_toml_str(&s).unwrap(), cfg);
    }

    #[test]
    fn shapes_parse() {
        let c = FormationConfig::from_toml_str(
            "[shape]\nkind = \"v\"\ncount = 5\narm_angle_rad = 0.6\nspacing_m = 1.2\n",
        )
        .unwrap();
        assert_eq!(c.shape.code(), 1);
        let c = FormationConfig::from_toml_str("[shape]\nkind = \"initial_positions\"\n").unwrap();
        assert_eq!(c.shape, Shape::InitialPositions);
        assert_eq!(c.shape.code(), 3);
    }

    #[test]
    fn bad_values_are_rejected() {
        for bad in [
            "control_period_s = 0.0",
            "vl_speed_m_s = nan",
            "robot_ids = [1, 1]",
            "robot_ids = [0, 1, 2, 3]", // paper triangle has 3 slots
            "line_spacing_m = 0.1",
            "vl_crawl_error_m = 0.1",
            "[faults]\nstall_time_s = -1.0",
            "no_such_key = 1",
            "[shape]\nkind = \"v\"\ncount = 3\narm_angle_rad = 3.0\nspacing_m = 1.0",
        ] {
            assert!(
                FormationConfig::from_toml_str(bad).is_err(),
                "accepted {bad}"
            );
        }
    }
}
