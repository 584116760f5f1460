//! The scenario file (`shoal run SCENARIO.toml`): schema, loading and validation.
//!
//! Every table rejects unknown keys; every error names the file and the key path
//! (`robots[1].start_m`, `goal.position_m`, ...). See `docs/mission.md` for the schema.
//!
//! [`validate`] holds the checks, [`draw`] the seeded fault draws, [`setup`] the sim, driver,
//! planner and formation configurations a scenario sets up, and [`generate`] missions drawn
//! from a seed (`shoal gen`, `shoal eval --generated`).

pub mod draw;
pub mod generate;
pub mod setup;
pub mod validate;

use std::path::Path;

use crate::Context;
use formation::config::FormationConfig;
use serde::{Deserialize, Serialize};
use sim_backend::current::CurrentConfig;
use sim_backend::imu_model::ImuConfig;
use sim_backend::sensing::SensingConfig;

pub use crate::scenario::draw::{RobotTarget, TimeSpec};

/// Largest planner grid accepted, cells.
pub const MAX_GRID_CELLS: f64 = 16.0e6;

fn d_seed() -> u64 {
    1
}
fn d_step() -> f64 {
    0.01
}
fn d_truth_rate() -> f64 {
    20.0
}
fn d_end_after() -> f64 {
    3.0
}
fn d_arrival_timeout() -> f64 {
    30.0
}
fn d_depth() -> f64 {
    3.0
}
fn d_radius() -> f64 {
    0.2
}
fn d_backend() -> String {
    "sim://".into()
}
fn d_goal_at() -> f64 {
    1.0
}
fn d_goal_depth() -> f64 {
    1.0
}
fn d_goal_tol() -> f64 {
    0.3
}
fn d_margin() -> f64 {
    0.1
}
fn d_setpoint_timeout() -> f64 {
    0.3
}

/// A whole mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name used for the run directory (default: the file name without `.toml`).
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Seed of every random stream of the run (`--seed` overrides it).
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Durations and rates.
    pub run: RunSection,
    /// Bounds and map.
    pub world: WorldSection,
    /// The robot model shared by the team.
    #[serde(default)]
    pub robot: RobotModel,
    /// The team, one entry per robot.
    pub robots: Vec<RobotSpec>,
    /// Where the team goes.
    pub goal: GoalSpec,
    /// Planner parameters.
    #[serde(default)]
    pub planner: PlannerSection,
    /// Formation node configuration (the `formation` crate's schema). Required with more than
    /// one robot; without it a single robot follows the planner directly.
    #[serde(default)]
    pub formation: Option<FormationConfig>,
    /// Obstacles (vertical pillars), possibly appearing during the run.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Faults to inject.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// The obstacle feed (the sim's schema).
    #[serde(default)]
    pub sensing: SensingConfig,
    /// Water current (the sim's schema).
    #[serde(default)]
    pub current: CurrentConfig,
    /// IMU error model (the sim's schema).
    #[serde(default)]
    pub imu: ImuConfig,
    /// Bus authentication.
    #[serde(default, skip_serializing_if = "SecuritySection::is_unset")]
    pub security: SecuritySection,
}

/// `[security]`: the team key (docs/security.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecuritySection {
    /// Key file of the team (at least 16 bytes, mode 600), relative to the scenario file.
    /// Every command given this scenario signs and verifies its bus traffic with it unless
    /// `--auth-key` names another: `shoal run` (its `--inject` traffic), `shoal sim`,
    /// `shoal planner|formation|robot --scenario`. The key itself never enters a log: the
    /// run's `SHOAL_RUN` record holds this path only.
    #[serde(default)]
    pub auth_key_file: Option<std::path::PathBuf>,
}

impl SecuritySection {
    fn is_unset(&self) -> bool {
        self.auth_key_file.is_none()
    }
}

/// `[run]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Longest sim time the mission may take, s.
    pub duration_s: f64,
    /// Sim step, s.
    #[serde(default = "d_step")]
    pub step_s: f64,
    /// `SHOAL_TRUTH` rate, Hz (rounded to whole steps).
    #[serde(default = "d_truth_rate")]
    pub truth_rate_hz: f64,
    /// The run goes on at least this long after the mission is complete, s.
    #[serde(default = "d_end_after")]
    pub end_after_goal_s: f64,
    /// After completion the run also waits, at most this long, for every robot expected at
    /// the goal to reach its place (docs/mission.md, "When a run ends"), s.
    #[serde(default = "d_arrival_timeout")]
    pub arrival_timeout_s: f64,
}

/// Kind of bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldKind {
    /// A rectangular tank: walls at `min_m` / `max_m`.
    Tank,
    /// No walls; `min_m` / `max_m` bound the planner's map.
    OpenWater,
}

/// `[world]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSection {
    /// Tank (walls) or open water.
    pub kind: WorldKind,
    /// Lower-left corner (x, y), m.
    pub min_m: [f64; 2],
    /// Upper-right corner (x, y), m.
    pub max_m: [f64; 2],
    /// Planner cell size, m.
    pub cell_size_m: f64,
    /// Water depth, m (floor at z = -depth).
    #[serde(default = "d_depth")]
    pub water_depth_m: f64,
    /// In a tank, the planner's map is the tank shrunk by the robot radius plus this, m.
    #[serde(default)]
    pub wall_clearance_m: f64,
}

/// `[robot]`: the robot model of the whole team.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    /// Hull radius, m; mass, inertia, thruster mount radius and controller mass follow from it
    /// (neutrally buoyant sphere).
    #[serde(default = "d_radius")]
    pub radius_m: f64,
    /// Driver failsafe: thrusters off after this long without a setpoint, s.
    #[serde(default = "d_setpoint_timeout")]
    pub setpoint_timeout_s: f64,
    /// Overrides hal's horizontal position gain (1/s); with POSITION setpoints that move, the
    /// steady lag behind the target is speed / gain.
    #[serde(default)]
    pub position_gain_1_s: Option<f64>,
    /// Overrides hal's velocity gain (1/s).
    #[serde(default)]
    pub velocity_gain_1_s: Option<f64>,
}

impl Default for RobotModel {
    fn default() -> Self {
        Self {
            radius_m: d_radius(),
            setpoint_timeout_s: d_setpoint_timeout(),
            position_gain_1_s: None,
            velocity_gain_1_s: None,
        }
    }
}

/// One `[[robots]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Robot id: channels `SHOAL_*_<id>`; ids are 0..N-1.
    pub id: i32,
    /// Start position (x, y), m; the start depth is the goal's.
    pub start_m: [f64; 2],
    /// Start heading, rad.
    #[serde(default)]
    pub heading_rad: f64,
    /// Backend URL; `sim://` (default) is this robot in the mission's simulated world.
    #[serde(default = "d_backend")]
    pub backend: String,
}

/// `[goal]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Goal (x, y), m.
    pub position_m: [f64; 2],
    /// Depth of the mission (goal and start), m below the surface.
    #[serde(default = "d_goal_depth")]
    pub depth_m: f64,
    /// Reached within this horizontal distance, m.
    #[serde(default = "d_goal_tol")]
    pub tolerance_m: f64,
    /// Sim time the goal is published, s (then repeated at 1 Hz).
    #[serde(default = "d_goal_at")]
    pub at_s: f64,
}

/// `[planner]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// Radius added to every obstacle (default: `robot.radius_m`), m.
    #[serde(default)]
    pub robot_radius_m: Option<f64>,
    /// Extra clearance added to every obstacle, m.
    #[serde(default = "d_margin")]
    pub safety_margin_m: f64,
    /// Overrides how far ahead of its projection on the path the leader's target sits, m
    /// (`PlannerConfig::lookahead_m`).
    #[serde(default)]
    pub lookahead_m: Option<f64>,
    /// Overrides the distance from its path at which the leader gets a new plan, m.
    #[serde(default)]
    pub off_path_tolerance_m: Option<f64>,
    /// Overrides the speed limit sent with the leader's setpoints, m/s.
    #[serde(default)]
    pub max_speed_m_s: Option<f64>,
    /// Overrides the radius of a faulty robot treated as an obstacle, before inflation, m
    /// (default here: `robot.radius_m`).
    #[serde(default)]
    pub faulty_robot_radius_m: Option<f64>,
    /// Overrides the period at which `SHOAL_PATH` is repeated (message time), s.
    #[serde(default)]
    pub path_repeat_s: Option<f64>,
    /// Overrides the period of the leader's setpoints (message time), s.
    #[serde(default)]
    pub setpoint_period_s: Option<f64>,
}

impl Default for PlannerSection {
    fn default() -> Self {
        Self {
            robot_radius_m: None,
            safety_margin_m: d_margin(),
            lookahead_m: None,
            off_path_tolerance_m: None,
            max_speed_m_s: None,
            faulty_robot_radius_m: None,
            path_repeat_s: None,
            setpoint_period_s: None,
        }
    }
}

/// One `[[obstacles]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Identity, unique.
    pub id: i32,
    /// Centre (x, y), m.
    pub position_m: [f64; 2],
    /// Radius, m.
    pub radius_m: f64,
    /// Sim time it appears, s (0: there from the start).
    #[serde(default)]
    pub appear_at_s: f64,
    /// Sim time it vanishes, s.
    #[serde(default)]
    pub vanish_at_s: Option<f64>,
}

/// Kind of injected fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKindSpec {
    /// All propulsion stops; the robot does not notice (the paper's leader fault).
    PropulsionStop,
    /// One thruster stops (`thruster` = 0..3).
    ThrusterFailure,
    /// The IMU stops delivering (`silent`: reads return nothing instead of an error).
    ImuDropout,
    /// The obstacle feed goes silent.
    ObstacleFeedSilent,
}

impl FaultKindSpec {
    /// The name used in the schema.
    pub fn name(self) -> &'static str {
        match self {
            FaultKindSpec::PropulsionStop => "propulsion_stop",
            FaultKindSpec::ThrusterFailure => "thruster_failure",
            FaultKindSpec::ImuDropout => "imu_dropout",
            FaultKindSpec::ObstacleFeedSilent => "obstacle_feed_silent",
        }
    }
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Robot id, or `"random_follower"` / `"random_robot"` drawn per seed (see [`crate::scenario::draw`]).
    pub robot: RobotTarget,
    /// What fails.
    pub kind: FaultKindSpec,
    /// Sim time it starts, s, or `{ min, max }` drawn per seed.
    pub at_s: TimeSpec,
    /// Sim time it ends, s (none: permanent).
    #[serde(default)]
    pub until_s: Option<f64>,
    /// How long it lasts, s, or `{ min, max }` drawn per seed (instead of `until_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub for_s: Option<TimeSpec>,
    /// `thruster_failure` only: which thruster (0..3).
    #[serde(default)]
    pub thruster: Option<usize>,
    /// `imu_dropout` only.
    #[serde(default)]
    pub silent: Option<bool>,
}

impl FaultSpec {
    /// The simulator's fault kind.
    pub fn sim_kind(&self) -> sim_backend::FaultKind {
        match self.kind {
            FaultKindSpec::PropulsionStop => sim_backend::FaultKind::PropulsionStop,
            FaultKindSpec::ThrusterFailure => sim_backend::FaultKind::ThrusterFailure {
                thruster: self.thruster.unwrap_or(0),
            },
            FaultKindSpec::ImuDropout => sim_backend::FaultKind::ImuDropout {
                silent: self.silent.unwrap_or(false),
            },
            FaultKindSpec::ObstacleFeedSilent => sim_backend::FaultKind::ObstacleFeedSilent,
        }
    }
}

/// A scenario name names its run directory (`runs/<name>-seed<N>`), so it must be one plain
/// file name: letters, digits, `-`, `_` and `.`, not starting with `.`, at most 128 bytes.
pub fn check_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{name:?} is not a safe run directory name (letters, digits, '-', '_' and '.', \
             not starting with '.', at most 128 characters)"
        ))
    }
}

/// A deserializer's message with Rust type names in user terms ("expected u64" ->
/// "expected a whole number >= 0").
fn in_user_terms(msg: &str) -> String {
    const TERMS: [(&str, &str); 8] = [
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected usize", "expected a whole number >= 0"),
        ("expected u8", "expected a whole number 0..=255"),
        ("expected i64", "expected a whole number"),
        ("expected i32", "expected a whole number"),
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
    ];
    TERMS
        .iter()
        .fold(msg.to_string(), |m, (rust, user)| m.replace(rust, user))
}

impl Scenario {
    /// Parses TOML text; `file` names the source in errors and gives the default name.
    pub fn from_toml_str(file: &str, text: &str) -> crate::Result<Self> {
        let de = toml::Deserializer::new(text);
        let mut s: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let msg = in_user_terms(inner.message());
            let at = inner
                .span()
                .map(|span| {
                    let line = text
                        .get(..span.start)
                        .map_or(0, |t| t.matches('\n').count())
                        + 1;
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            if path.is_empty() || path == "." {
                crate::Error::Scenario(format!("{file}: {msg}{at}"))
            } else {
                crate::Error::Scenario(format!("{file}: {path}: {msg}{at}"))
            }
        })?;
        if !s.name.is_empty() {
            check_name(&s.name)
                .map_err(|e| crate::Error::Scenario(format!("{file}: name: {e}")))?;
        }
        if s.name.is_empty() {
            s.name = Path::new(file)
                .file_stem()
                .and_then(|n| n.to_str())
                .unwrap_or("scenario")
                .to_string();
        }
        s.validate().with_context(|| file.to_string())?;
        Ok(s)
    }

    /// Reads and validates a scenario file. A relative `[security] auth_key_file` is taken
    /// relative to the file's directory.
    pub fn from_file(path: &Path) -> crate::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading scenario {}", path.display()))?;
        let mut s = Self::from_toml_str(&path.display().to_string(), &text)?;
        if let Some(key) = s.security.auth_key_file.as_mut() {
            if key.is_relative() {
                let joined = path.parent().unwrap_or(Path::new(".")).join(&*key);
                // Absolute, so a replay from another directory finds it again (SHOAL_RUN).
                *key = std::path::absolute(&joined).unwrap_or(joined);
            }
        }
        Ok(s)
    }

    /// The key file to sign and verify with: `flag` (`--auth-key`, `SHOAL_AUTH_KEY_FILE`) if
    /// given, else the scenario's `[security] auth_key_file`.
    pub fn auth_key_file<'a>(&'a self, flag: Option<&'a Path>) -> Option<&'a Path> {
        flag.or(self.security.auth_key_file.as_deref())
    }

    /// Inflation radius of the planner: robot radius plus safety margin, m.
    pub fn inflation_m(&self) -> f64 {
        self.planner.robot_radius_m.unwrap_or(self.robot.radius_m) + self.planner.safety_margin_m
    }

    /// The planner's map bounds (min, max): the world, in a tank shrunk by the robot radius
    /// and the wall clearance.
    pub fn map_bounds(&self) -> ([f64; 2], [f64; 2]) {
        let w = &self.world;
        match w.kind {
            WorldKind::OpenWater => (w.min_m, w.max_m),
            WorldKind::Tank => {
                let inset = self.robot.radius_m + w.wall_clearance_m;
                (
                    [w.min_m[0] + inset, w.min_m[1] + inset],
                    [w.max_m[0] - inset, w.max_m[1] - inset],
                )
            }
        }
    }

    /// Index of robot `id` (ids are 0..N-1 after validation).
    pub fn robot_index(&self, id: i32) -> Option<usize> {
        self.robots.iter().position(|r| r.id == id)
    }

    /// The robot the planner leads with before the formation says otherwise.
    pub fn first_leader(&self) -> i32 {
        self.formation
            .as_ref()
            .and_then(|f| f.robot_ids.first().copied())
            .or_else(|| self.robots.first().map(|r| r.id))
            .unwrap_or(0)
    }

    /// Robots sorted by id.
    pub fn robots_by_id(&self) -> Vec<&RobotSpec> {
        let mut v: Vec<&RobotSpec> = self.robots.iter().collect();
        v.sort_by_key(|r| r.id);
        v
    }
}
