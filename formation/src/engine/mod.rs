//! The formation engine: geometry, modes, line following, separation and faults combined.
//!
//! The engine knows nothing about LCM. It is fed plain observations (`observe_*`) and stepped at
//! a tick time taken from message utimes ([`FormationEngine::step`]); each step returns the
//! formation state to publish and one command per robot the formation drives.
//!
//! ## Who commands whom
//! In FORMING and V mode (and DONE reached from V) the engine commands **every** robot. In LINE
//! mode (and DONE reached from LINE) it commands every robot **except the leader**
//! (`leader_id`), whose setpoints come from the planner. Faulty robots are told to HOLD.

use std::collections::BTreeMap;

use nalgebra::Vector2;

use crate::breadcrumbs::Trail;
use crate::config::FormationConfig;
use crate::error::Result;
use crate::faults::{HeartbeatMonitor, MotionMonitor};
use crate::geometry::{centroid, slot_target, HeadingEstimator, Slot};
use crate::metrics::RobotMetrics;
use crate::mode::{obstacle_near, Mode, ModeInputs, ModeMachine, Obstacle, Ranks, ReleaseSchedule};
use crate::polyline;

mod commands;
mod fault_handling;
pub mod feed_forward;
mod types;

pub use types::{Command, GoalInfo, PlanInfo, PlanStatus, Snapshot, StepOutput};

#[derive(Debug, Clone)]
struct RobotState {
    position_m: Vector2<f64>,
    heading_rad: f64,
    motion: MotionMonitor,
    heartbeat: HeartbeatMonitor,
    /// The driver's word from its latest status (see [`DriverReport`]).
    report: DriverReport,
    /// Taken out on its driver's propulsion fault.
    propulsion_out: bool,
    /// While taken out: since when its driver has vouched for it without a break.
    driving_since_utime: Option<i64>,
    trail: Trail,
}

/// What a robot's latest `SHOAL_STATUS_<id>` says about its ability to move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DriverReport {
    /// No status yet, or none that says anything of the driver (the heartbeat is lost, or
    /// the driver runs no propulsion watch).
    #[default]
    Unknown,
    /// Its driver runs a propulsion watch and drives: no failsafe, IMU, link or propulsion
    /// fault.
    Driving,
    /// It cannot drive now (failsafe, IMU or link fault): stops are its own report.
    CannotDrive,
    /// Its propulsion watch says the thrust has no effect.
    PropulsionFault,
}

/// The status counter by which a driver shows that it runs a propulsion watch (hal's
/// driver counts its alarms under this name).
pub const PROPULSION_WATCH_COUNTER: &str = "propulsion_alarms";

impl DriverReport {
    /// From a status: its fault flags, failsafe, and whether its counters show a
    /// propulsion watch ([`PROPULSION_WATCH_COUNTER`]).
    pub fn from_status(status: &lcm_types::shoal::RobotStatus) -> Self {
        use lcm_types::shoal::RobotStatus as S;
        let watched = status
            .counter_names
            .iter()
            .any(|n| n == PROPULSION_WATCH_COUNTER);
        if status.fault_flags & S::FAULT_PROPULSION != 0 {
            DriverReport::PropulsionFault
        } else if status.failsafe || status.fault_flags & (S::FAULT_IMU | S::FAULT_LINK) != 0 {
            DriverReport::CannotDrive
        } else if watched {
            DriverReport::Driving
        } else {
            DriverReport::Unknown
        }
    }
}

/// Which mode DONE was reached from (decides who commands the leader).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Driver {
    Virtual,
    Real,
}

/// The formation engine. See the module docs.
#[derive(Debug, Clone)]
pub struct FormationEngine {
    cfg: FormationConfig,
    robots: BTreeMap<i32, RobotState>,
    obstacles: BTreeMap<i32, Obstacle>,
    path: Option<PlanInfo>,
    goal: Option<GoalInfo>,
    // Set once the formation starts (goal and all poses known).
    ranks: Option<Ranks>,
    slots: Vec<Slot>,
    start_positions_m: Vec<Vector2<f64>>,
    machine: Option<ModeMachine>,
    driver: Driver,
    vl_m: Vector2<f64>,
    heading: HeadingEstimator,
    vl_paused: bool,
    release: ReleaseSchedule,
    leader_track: Trail,
    holds: BTreeMap<i32, Vector2<f64>>,
    last_commands: BTreeMap<i32, Command>,
    /// Formation targets of the last step (where each robot should be, before the
    /// separation filters shorten the setpoint).
    last_targets: BTreeMap<i32, Vector2<f64>>,
    /// Each robot's target over time, for the feed-forward ([`feed_forward`]).
    target_tracks: BTreeMap<i32, feed_forward::TargetTrack>,
    metrics: BTreeMap<i32, RobotMetrics>,
    last_step_utime: Option<i64>,
    last_key: Option<(i8, i32, Vec<i32>, Vec<i32>)>,
    reason: String,
    /// Stalls forgiven because the robot's driver vouched for it.
    no_progress: u64,
}

impl FormationEngine {
    /// A new engine; the configuration is validated.
    pub fn new(cfg: FormationConfig) -> Result<Self> {
        cfg.validate()?;
        let heading = HeadingEstimator::new(cfg.heading_min_displacement_m, 0.0);
        let leader_track = Trail::new(cfg.crumb_spacing_m, cfg.trail_length_m);
        Ok(FormationEngine {
            cfg,
            robots: BTreeMap::new(),
            obstacles: BTreeMap::new(),
            path: None,
            goal: None,
            ranks: None,
            slots: Vec::new(),
            start_positions_m: Vec::new(),
            machine: None,
            driver: Driver::Virtual,
            vl_m: Vector2::zeros(),
            heading,
            vl_paused: false,
            release: ReleaseSchedule::default(),
            leader_track,
            holds: BTreeMap::new(),
            last_commands: BTreeMap::new(),
            last_targets: BTreeMap::new(),
            target_tracks: BTreeMap::new(),
            metrics: BTreeMap::new(),
            last_step_utime: None,
            last_key: None,
            reason: "waiting for goal and poses".into(),
            no_progress: 0,
        })
    }

    /// How many stalls were forgiven because the robot's driver vouched for its propulsion.
    pub fn no_progress_count(&self) -> u64 {
        self.no_progress
    }

    /// The configuration.
    pub fn config(&self) -> &FormationConfig {
        &self.cfg
    }

    fn robot_mut(&mut self, id: i32) -> &mut RobotState {
        let cfg = &self.cfg;
        self.robots.entry(id).or_insert_with(|| RobotState {
            position_m: Vector2::zeros(),
            heading_rad: 0.0,
            motion: MotionMonitor::default(),
            heartbeat: HeartbeatMonitor::default(),
            report: DriverReport::Unknown,
            propulsion_out: false,
            driving_since_utime: None,
            trail: Trail::new(cfg.crumb_spacing_m, cfg.trail_length_m),
        })
    }

    fn in_team(&self, id: i32) -> bool {
        match &self.ranks {
            Some(r) => r.all().any(|x| x == id),
            None => self.cfg.robot_ids.is_empty() || self.cfg.robot_ids.contains(&id),
        }
    }

    /// A robot's pose (callers have checked that the values are finite).
    pub fn observe_pose(
        &mut self,
        robot_id: i32,
        utime: i64,
        position_m: Vector2<f64>,
        heading_rad: f64,
    ) {
        if !self.in_team(robot_id) {
            return;
        }
        let faults = self.cfg.faults;
        let is_leader = self.real_leader() == Some(robot_id);
        let r = self.robot_mut(robot_id);
        r.position_m = position_m;
        r.heading_rad = heading_rad;
        r.motion.observe(utime, position_m, &faults);
        r.heartbeat.watch_from(utime);
        r.trail.record(position_m);
        if is_leader {
            self.leader_track.record(position_m);
        }
    }

    /// A robot's heartbeat (`SHOAL_STATUS_<id>`) and what it says of its driver.
    pub fn observe_status(&mut self, robot_id: i32, utime: i64, report: DriverReport) {
        if !self.in_team(robot_id) {
            return;
        }
        let r = self.robot_mut(robot_id);
        r.heartbeat.observe(utime);
        r.report = report;
    }

    /// An obstacle report (ids are the feed's stable obstacle ids); returns true when the
    /// obstacle is new.
    pub fn observe_obstacle(
        &mut self,
        obstacle_id: i32,
        center_m: Vector2<f64>,
        radius_m: f64,
    ) -> bool {
        self.obstacles
            .insert(obstacle_id, Obstacle { center_m, radius_m })
            .is_none()
    }

    /// A new path from the planner (replaces the previous one).
    pub fn observe_path(&mut self, plan: PlanInfo) {
        self.path = Some(plan);
    }

    /// A goal (replaces the previous one).
    pub fn observe_goal(&mut self, goal: GoalInfo) {
        let tolerance_m = if goal.tolerance_m.is_finite() && goal.tolerance_m > 0.0 {
            goal.tolerance_m
        } else {
            self.cfg.default_goal_tolerance_m
        };
        self.goal = Some(GoalInfo {
            tolerance_m,
            ..goal
        });
    }

    /// The current mode (FORMING before the formation has started).
    pub fn mode(&self) -> Mode {
        self.machine.as_ref().map_or(Mode::Forming, |m| m.mode())
    }

    /// Running error statistics per robot.
    pub fn metrics(&self) -> &BTreeMap<i32, RobotMetrics> {
        &self.metrics
    }

    /// The real leader, when there is one (line mode, or DONE reached from line mode).
    pub fn real_leader(&self) -> Option<i32> {
        let lines = matches!(self.mode(), Mode::Line)
            || (self.mode() == Mode::Done && self.driver == Driver::Real);
        if lines {
            self.ranks
                .as_ref()
                .and_then(|r| r.healthy().first().copied())
        } else {
            None
        }
    }

    fn positions(&self) -> BTreeMap<i32, Vector2<f64>> {
        self.robots
            .iter()
            .map(|(&id, r)| (id, r.position_m))
            .collect()
    }

    fn path_is_fresh(&self, now: i64) -> Option<&PlanInfo> {
        let timeout_us = (self.cfg.path_timeout_s * 1e6) as i64;
        self.path
            .as_ref()
            .filter(|p| p.status == PlanStatus::Ok && p.waypoints_m.len() >= 2)
            .filter(|p| now.saturating_sub(p.utime) <= timeout_us)
    }

    /// Try to start: needs a goal and a pose of every team robot.
    fn try_start(&mut self, now: i64) {
        if self.goal.is_none() {
            return;
        }
        let ids: Vec<i32> = if self.cfg.robot_ids.is_empty() {
            self.robots.keys().copied().collect()
        } else {
            self.cfg.robot_ids.clone()
        };
        if ids.is_empty() || !ids.iter().all(|id| self.robots.contains_key(id)) {
            return;
        }
        let pos: Vec<Vector2<f64>> = ids
            .iter()
            .filter_map(|id| self.robots.get(id))
            .map(|r| r.position_m)
            .collect();
        let Some(slot_count) = self.place_formation(now, &pos) else {
            return;
        };
        let n = slot_count.min(ids.len());
        if n < ids.len() {
            tracing::warn!(
                slots = slot_count,
                robots = ids.len(),
                "more robots than slots; extra robots left out"
            );
        }
        let team: Vec<i32> = ids.into_iter().take(n).collect();
        self.start_positions_m = pos;
        self.ranks = Some(Ranks::new(team));
        self.machine = Some(ModeMachine::new(self.cfg.mode, now));
        self.reason = "forming up".into();
    }

    /// Place the virtual leader and slots for a team at `pos`: heading toward the path ahead
    /// (else the goal), slots' centroid on the team's centroid. Returns the number of slots.
    fn place_formation(&mut self, now: i64, pos: &[Vector2<f64>]) -> Option<usize> {
        let goal = self.goal?;
        let c = centroid(pos)?;
        let aim = self
            .path_is_fresh(now)
            .and_then(|p| {
                let cp = polyline::closest_point(&p.waypoints_m, &c)?;
                polyline::point_at_arc(&p.waypoints_m, cp.arc_m + self.cfg.mode.lookahead_m)
            })
            .unwrap_or(goal.position_m);
        let d = aim - c;
        let alpha0 = if d.norm() > 1e-9 { d.y.atan2(d.x) } else { 0.0 };
        let slots = match self.cfg.shape.slots_for(pos, alpha0) {
            Ok(s) => s,
            Err(e) => {
                self.reason = format!("cannot start: {e}");
                return None;
            }
        };
        let offsets: Vec<Vector2<f64>> = slots.iter().map(|s| s.offset_in_leader_m()).collect();
        let oc = centroid(&offsets).unwrap_or_else(Vector2::zeros);
        let (s, co) = alpha0.sin_cos();
        self.vl_m = c - Vector2::new(co * oc.x - s * oc.y, s * oc.x + co * oc.y);
        self.heading.reset(self.vl_m, alpha0);
        let n = slots.len();
        self.slots = slots;
        Some(n)
    }

    /// One control step at tick time `now_utime` (message time).
    pub fn step(&mut self, now_utime: i64) -> StepOutput {
        let dt_s = self
            .last_step_utime
            .map_or(0.0, |t| (now_utime.saturating_sub(t)) as f64 * 1e-6)
            .clamp(0.0, 0.5);
        self.last_step_utime = Some(now_utime);
        if self.machine.is_none() {
            self.try_start(now_utime);
        }
        if self.mode() == Mode::Forming && self.machine.is_some() {
            // While forming, keep aiming at the current path or goal (the plan may arrive
            // after the goal): the virtual leader has not moved yet.
            let start = self.start_positions_m.clone();
            self.place_formation(now_utime, &start);
        }
        if self.machine.is_some() {
            self.evaluate_faults(now_utime);
            self.update_mode(now_utime);
            self.advance_virtual_leader(now_utime, dt_s);
        }
        let (targets, mut commands) = if self.machine.is_some() {
            self.compute_commands()
        } else {
            (BTreeMap::new(), BTreeMap::new())
        };
        self.feed_forward(dt_s, &targets, &mut commands);
        self.record_metrics(&targets);
        self.last_commands = commands.clone();
        let snapshot = self.snapshot(now_utime, &targets);
        self.last_targets = targets;
        let key = (
            snapshot.mode.code(),
            snapshot.leader_id,
            snapshot.ranks.clone(),
            snapshot.fault_flags.clone(),
        );
        let changed = self.last_key.as_ref() != Some(&key);
        self.last_key = Some(key);
        StepOutput {
            snapshot,
            changed,
            commands,
        }
    }

    fn healthy_positions(&self) -> Vec<Vector2<f64>> {
        self.ranks
            .as_ref()
            .map(|r| {
                r.healthy()
                    .iter()
                    .filter_map(|id| self.robots.get(id))
                    .map(|s| s.position_m)
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The path ahead of the virtual leader (or the real leader) up to the lookahead distance.
    fn path_ahead(&self, now: i64, from_m: &Vector2<f64>) -> Vec<Vector2<f64>> {
        let look = self.cfg.mode.lookahead_m;
        if let Some(p) = self.path_is_fresh(now) {
            if let Some(cp) = polyline::closest_point(&p.waypoints_m, from_m) {
                return polyline::sub_polyline(&p.waypoints_m, cp.arc_m, cp.arc_m + look);
            }
        }
        match self.goal {
            Some(g) => {
                let d = g.position_m - from_m;
                let n = d.norm();
                let end = if n > look {
                    from_m + d * (look / n)
                } else {
                    g.position_m
                };
                vec![*from_m, end]
            }
            None => vec![*from_m],
        }
    }

    fn formed(&self) -> bool {
        let Some(ranks) = &self.ranks else {
            return false;
        };
        let alpha = self.heading.heading_rad();
        ranks.healthy().iter().enumerate().all(|(k, id)| {
            match (self.slots.get(k), self.robots.get(id)) {
                (Some(s), Some(r)) => {
                    (slot_target(&self.vl_m, s, alpha) - r.position_m).norm()
                        <= self.cfg.mode.forming_tolerance_m
                }
                _ => true,
            }
        })
    }

    fn update_mode(&mut self, now: i64) {
        let mut points = self.healthy_positions();
        let anchor = match self.real_leader().and_then(|l| self.robots.get(&l)) {
            Some(r) => r.position_m,
            None => self.vl_m,
        };
        points.push(anchor);
        let ahead = self.path_ahead(now, &anchor);
        let near = obstacle_near(
            self.obstacles.iter().map(|(id, o)| (*id, o)),
            &points,
            &ahead,
            self.cfg.mode.switch_distance_m,
        );
        let at_goal = self
            .goal
            .is_some_and(|g| (anchor - g.position_m).norm() <= g.tolerance_m);
        let formed = self.formed();
        if self.vl_paused && formed {
            self.vl_paused = false;
        }
        let inputs = ModeInputs {
            formed,
            obstacle_near: near,
            at_goal,
        };
        let Some(t) = self.machine.as_mut().and_then(|m| m.update(now, &inputs)) else {
            return;
        };
        tracing::info!(from = ?t.from, to = ?t.to, reason = %t.reason, "mode change");
        self.reason = t.reason.clone();
        match t.to {
            Mode::Line => self.enter_line(),
            Mode::V => {
                self.driver = Driver::Virtual;
                if t.from == Mode::Line {
                    self.enter_v_from_line();
                }
            }
            Mode::Done | Mode::Forming => {}
        }
    }

    fn enter_line(&mut self) {
        self.driver = Driver::Real;
        let Some(ranks) = self.ranks.clone() else {
            return;
        };
        let positions = self.positions();
        let healthy = ranks.healthy();
        let Some(&leader) = healthy.first() else {
            return;
        };
        // Seed each predecessor's trail with the segment from its follower to it: a follower
        // first closes up straight behind its predecessor, then follows its track.
        for w in healthy.windows(2) {
            let (pred, me) = (w[0], w[1]);
            if let (Some(pp), Some(pm)) = (positions.get(&pred), positions.get(&me)) {
                let (pp, pm) = (*pp, *pm);
                if let Some(r) = self.robots.get_mut(&pred) {
                    r.trail.seed([pm, pp]);
                }
            }
        }
        if let Some(p) = positions.get(&leader) {
            self.leader_track.seed([*p]);
        }
        self.release.begin(leader, &positions);
        self.holds.clear();
        if let Some(r) = self.robots.get_mut(&leader) {
            r.motion.grant_grace();
        }
    }

    fn enter_v_from_line(&mut self) {
        let pos = self.healthy_positions();
        let Some(c) = centroid(&pos) else { return };
        let alpha = self
            .ranks
            .as_ref()
            .and_then(|r| r.healthy().first())
            .and_then(|l| self.robots.get(l))
            .map_or(self.heading.heading_rad(), |r| r.heading_rad);
        let offsets: Vec<Vector2<f64>> =
            self.slots.iter().map(|s| s.offset_in_leader_m()).collect();
        let oc = centroid(&offsets).unwrap_or_else(Vector2::zeros);
        let (s, co) = alpha.sin_cos();
        self.vl_m = c - Vector2::new(co * oc.x - s * oc.y, s * oc.x + co * oc.y);
        self.heading.reset(self.vl_m, alpha);
        self.vl_paused = true;
        self.holds.clear();
    }

    fn worst_v_error(&self) -> f64 {
        let Some(ranks) = &self.ranks else { return 0.0 };
        let alpha = self.heading.heading_rad();
        ranks
            .healthy()
            .iter()
            .enumerate()
            .filter_map(|(k, id)| {
                let s = self.slots.get(k)?;
                let r = self.robots.get(id)?;
                Some((slot_target(&self.vl_m, s, alpha) - r.position_m).norm())
            })
            .fold(0.0, f64::max)
    }

    fn advance_virtual_leader(&mut self, now: i64, dt_s: f64) {
        if self.mode() != Mode::V || self.vl_paused || dt_s <= 0.0 {
            return;
        }
        let Some(goal) = self.goal else { return };
        let e = self.worst_v_error();
        let c = &self.cfg;
        let frac = if e <= c.vl_slowdown_error_m {
            1.0
        } else {
            let x = ((e - c.vl_slowdown_error_m) / (c.vl_crawl_error_m - c.vl_slowdown_error_m))
                .clamp(0.0, 1.0);
            1.0 - x * (1.0 - c.vl_min_speed_fraction)
        };
        let step = c.vl_speed_m_s * frac * dt_s;
        let next = match self.path_is_fresh(now) {
            Some(p) => polyline::advance_along(&p.waypoints_m, &self.vl_m, step),
            None => polyline::move_toward(&self.vl_m, &goal.position_m, step),
        };
        self.vl_m = next;
        self.heading.update(next);
    }
}
