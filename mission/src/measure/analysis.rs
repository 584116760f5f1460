//! The run recorder: every logged message goes through [`Recorder::observe`]; at the end
//! [`Recorder::summary`] computes the numbers and [`Recorder::plot_data`] what the plot draws.
//!
//! It sees only messages (and the scenario), so running it over `run.lcmlog` afterwards gives
//! the same summary as during the run.

use std::collections::BTreeMap;

use formation::breadcrumbs::Trail;
use formation::geometry::{slot_target, Slot};
use lcm_types::shoal::{
    Collision, FormationState, Goal, ObstacleList, Path, Pose, RobotStatus, SimTruth,
};
use lcm_types::Message;
use nalgebra::Vector2;

use crate::measure::summary::{Accum, CollisionSummary, LeaderChange, ModeSwitch};
use crate::scenario::{FaultKindSpec, Scenario, WorldKind};

/// A line-mode follower counts once its spacing error first drops below this, m.
pub const LINE_SETTLE_M: f64 = 0.15;
/// Truth samples kept for the plot: one every this many seconds.
const PLOT_SAMPLE_S: f64 = 0.1;

/// Name of a formation mode code.
pub fn mode_name(code: i8) -> &'static str {
    match code {
        FormationState::MODE_FORMING => "FORMING",
        FormationState::MODE_V => "V",
        FormationState::MODE_LINE => "LINE",
        FormationState::MODE_DONE => "DONE",
        _ => "?",
    }
}

/// A plan as published.
#[derive(Debug, Clone)]
pub struct PlanRecord {
    /// Robot the plan was made for (the leader; -1 for the virtual leader).
    pub robot_id: i32,
    /// `path_t` status code (`Path::OK`, `Path::NO_PATH`, ...).
    pub status: i8,
    /// Path length, m (0 unless the status is `OK`).
    pub cost_m: f64,
    /// Waypoints (x, y), world frame, m, from the robot's cell to the goal.
    pub waypoints_m: Vec<[f64; 2]>,
}

/// The team at one instant, for the plot.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Sim time, s.
    pub t_s: f64,
    /// Formation mode code (`FormationState::MODE_*`, see [`mode_name`]).
    pub mode: i8,
    /// (robot id, x, y) in rank order.
    pub robots: Vec<(i32, f64, f64)>,
}

/// Something worth a marker on the plot.
#[derive(Debug, Clone)]
pub struct EventMark {
    /// Sim time of the event, s.
    pub t_s: f64,
    /// Where the marker goes (x, y), world frame, m.
    pub position_m: [f64; 2],
    /// Text drawn next to the marker.
    pub label: String,
}

/// What the plot needs.
#[derive(Debug, Clone, Default)]
pub struct PlotData {
    /// Per robot id: (t, x, y).
    pub trajectories: BTreeMap<i32, Vec<(f64, f64, f64)>>,
    /// Every plan recorded, in publication order.
    pub plans: Vec<PlanRecord>,
    /// The team at each mode switch, and periodically from the first goal on (every
    /// `run.duration_s` / 12, clamped to 2..20 s).
    pub snapshots: Vec<Snapshot>,
    /// Formation mode switches, at the leader (or virtual leader).
    pub mode_marks: Vec<EventMark>,
    /// Faults injected and detected, and new leaders, at the robot concerned.
    pub fault_marks: Vec<EventMark>,
    /// Collisions, at the contact point.
    pub collision_marks: Vec<EventMark>,
    /// Obstacles as the planner knew them at the end: (id, x, y, r).
    pub known_obstacles: Vec<(i32, f64, f64, f64)>,
    /// Obstacles appearing during the run: (t, where the leading robot was, obstacle centre, id).
    pub appearances: Vec<(f64, [f64; 2], [f64; 2], i32)>,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct FaultTrack {
    pub(super) robot: i32,
    pub(super) kind: FaultKindSpec,
    pub(super) injected_us: i64,
    pub(super) detected_us: Option<i64>,
    pub(super) by: Option<&'static str>,
    pub(super) marked: bool,
}

/// See the module docs.
pub struct Recorder {
    pub(super) scenario: Scenario,
    pub(super) slots: Option<Vec<Slot>>,
    pub(super) line_spacing_m: f64,
    pub(super) target_tolerance_m: f64,
    pub(super) last_utime: i64,
    pub(super) counts: BTreeMap<String, u64>,
    pub(super) goal_first_us: Option<i64>,
    pub(super) complete_us: Option<i64>,
    // Latest state.
    pub(super) positions: BTreeMap<i32, [f64; 2]>,
    pub(super) failed: BTreeMap<i32, bool>,
    pub(super) plan: Option<PlanRecord>,
    pub(super) last_plan_seq: Option<i32>,
    pub(super) formation: Option<FormationState>,
    pub(super) known: Option<ObstacleList>,
    // Accumulators.
    pub(super) travelled: BTreeMap<i32, f64>,
    pub(super) min_goal_distance: BTreeMap<i32, f64>,
    pub(super) trails: BTreeMap<i32, Trail>,
    pub(super) settled: BTreeMap<i32, bool>,
    pub(super) executed_m: f64,
    pub(super) last_lead_point: Option<[f64; 2]>,
    pub(super) tracking: Accum,
    pub(super) v_error: Accum,
    pub(super) line_error: Accum,
    pub(super) min_clearance: Option<f64>,
    pub(super) min_separation: Option<f64>,
    pub(super) min_wall: Option<f64>,
    pub(super) safety: crate::measure::safety_measures::SafetyMeasures,
    pub(super) collisions: CollisionSummary,
    pub(super) mode_switches: Vec<ModeSwitch>,
    pub(super) leader_changes: Vec<LeaderChange>,
    pub(super) faults: Vec<FaultTrack>,
    pub(super) plans_without_path: u64,
    pub(super) next_plot_us: i64,
    pub(super) next_snapshot_us: i64,
    pub(super) snapshot_period_us: i64,
    pub(super) plot: PlotData,
    pub(super) seen_obstacles: std::collections::BTreeSet<i32>,
    /// What the judge believes of the bus ([`crate::measure::intake`]).
    pub(super) intake: crate::measure::intake::Intake,
}

pub(super) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

pub(super) fn polyline_length(p: &[[f64; 2]]) -> f64 {
    p.windows(2).map(|w| dist(w[0], w[1])).sum()
}

fn min_opt(a: Option<f64>, b: f64) -> Option<f64> {
    Some(a.map_or(b, |a| a.min(b)))
}

impl Recorder {
    /// A recorder for a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let slots = scenario
            .formation
            .as_ref()
            .and_then(|f| f.shape.slots().ok());
        let (line_spacing_m, target_tolerance_m) =
            scenario.formation.as_ref().map_or((1.0, 0.3), |f| {
                (f.line_spacing_m, f.faults.target_tolerance_m)
            });
        let snapshot_period_s = (scenario.run.duration_s / 12.0).clamp(2.0, 20.0);
        // The faults as drawn for the scenario's seed (the runner passes the scenario
        // resolved for the run's seed).
        let faults = scenario
            .for_seed(scenario.seed)
            .faults
            .iter()
            .map(|f| FaultTrack {
                robot: f.robot.id().unwrap_or(-1),
                kind: f.kind,
                injected_us: (f.at_s.min_s() * 1e6).round() as i64,
                detected_us: None,
                by: None,
                marked: false,
            })
            .collect();
        Self {
            scenario: scenario.clone(),
            slots,
            line_spacing_m,
            target_tolerance_m,
            last_utime: 0,
            counts: BTreeMap::new(),
            goal_first_us: None,
            complete_us: None,
            positions: BTreeMap::new(),
            failed: BTreeMap::new(),
            plan: None,
            last_plan_seq: None,
            formation: None,
            known: None,
            travelled: BTreeMap::new(),
            min_goal_distance: BTreeMap::new(),
            trails: BTreeMap::new(),
            settled: BTreeMap::new(),
            executed_m: 0.0,
            last_lead_point: None,
            tracking: Accum::default(),
            v_error: Accum::default(),
            line_error: Accum::default(),
            safety: Default::default(),
            min_clearance: None,
            min_separation: None,
            min_wall: None,
            collisions: CollisionSummary::default(),
            mode_switches: Vec::new(),
            leader_changes: Vec::new(),
            faults,
            plans_without_path: 0,
            next_plot_us: 0,
            next_snapshot_us: 0,
            snapshot_period_us: (snapshot_period_s * 1e6) as i64,
            plot: PlotData::default(),
            seen_obstacles: std::collections::BTreeSet::new(),
            intake: crate::measure::intake::Intake::with_external(
                scenario
                    .robots
                    .iter()
                    .filter(|r| !r.backend.starts_with("sim://"))
                    .map(|r| r.id),
            ),
        }
    }

    /// Sim time the mission was complete, µs.
    pub fn complete_utime(&self) -> Option<i64> {
        self.complete_us
    }

    /// Feeds one logged message (undecodable ones are only counted).
    pub fn observe(&mut self, utime: i64, channel: &str, data: &[u8]) {
        self.last_utime = self.last_utime.max(utime);
        *self.counts.entry(channel.to_string()).or_default() += 1;
        let has_external = !self.intake.external().is_empty();
        let mut believe =
            |stamp: i64, source: Option<i64>| self.intake.accept(stamp, source, utime);
        use lcm_types::channels;
        const TRUTH: &str = channels::TRUTH.name();
        const PATH: &str = channels::PATH.name();
        const FORMATION: &str = channels::FORMATION.name();
        const COLLISION: &str = channels::COLLISION.name();
        const GOAL: &str = channels::GOAL.name();
        const OBSTACLES: &str = channels::OBSTACLES.name();
        match channel {
            TRUTH => {
                if let Some(m) = SimTruth::decode(data)
                    .ok()
                    .filter(|m| believe(m.utime, None))
                {
                    let judged = self.intake.judged_truth(&m);
                    self.on_truth(&judged);
                }
            }
            PATH => {
                if let Some(m) = Path::decode(data).ok().filter(|m| believe(m.utime, None)) {
                    self.on_path(&m);
                }
            }
            FORMATION => {
                if let Some(m) = FormationState::decode(data)
                    .ok()
                    .filter(|m| believe(m.utime, Some(m.source_id)))
                {
                    self.on_formation(m);
                }
            }
            COLLISION => {
                if let Some(m) = Collision::decode(data)
                    .ok()
                    .filter(|m| believe(m.utime, None))
                {
                    if self.intake.believe_collision(&m) {
                        self.on_collision(&m);
                    }
                }
            }
            GOAL => {
                let ok = Goal::decode(data)
                    .ok()
                    .filter(|m| believe(m.utime, None))
                    .is_some();
                if ok && self.goal_first_us.is_none() {
                    self.goal_first_us = Some(utime);
                }
            }
            OBSTACLES => {
                if let Some(m) = ObstacleList::decode(data)
                    .ok()
                    .filter(|m| believe(m.utime, None))
                {
                    self.known = Some(m);
                }
            }
            c if has_external && c.starts_with(channels::POSE.prefix()) => {
                if let Some(m) = Pose::decode(data).ok().filter(|m| believe(m.utime, None)) {
                    self.intake.on_pose(&m);
                }
            }
            c if c.starts_with(channels::STATUS.prefix()) => {
                if let Some(m) = RobotStatus::decode(data)
                    .ok()
                    .filter(|m| believe(m.utime, None))
                {
                    self.safety.on_status(&m);
                    self.on_status(utime, &m);
                }
            }
            _ => {}
        }
    }

    fn detect(&mut self, utime: i64, robot: i32, signal: &'static str, kinds: &[FaultKindSpec]) {
        for f in &mut self.faults {
            if f.robot == robot
                && f.detected_us.is_none()
                && utime >= f.injected_us
                && kinds.contains(&f.kind)
            {
                f.detected_us = Some(utime);
                f.by = Some(signal);
                if let Some(p) = self.positions.get(&robot) {
                    self.plot.fault_marks.push(EventMark {
                        t_s: utime as f64 * 1e-6,
                        position_m: *p,
                        label: format!("{} detected ({signal})", f.kind.name()),
                    });
                }
            }
        }
    }

    fn on_status(&mut self, utime: i64, m: &RobotStatus) {
        use FaultKindSpec as K;
        if m.fault_flags & RobotStatus::FAULT_THRUSTER != 0 {
            self.detect(
                utime,
                m.robot_id,
                "driver: thruster",
                &[K::ThrusterFailure, K::PropulsionStop],
            );
        }
        if m.fault_flags & RobotStatus::FAULT_PROPULSION != 0 {
            self.detect(
                utime,
                m.robot_id,
                "driver: propulsion",
                &[K::PropulsionStop],
            );
        }
        if m.fault_flags & RobotStatus::FAULT_IMU != 0 {
            self.detect(utime, m.robot_id, "driver: imu", &[K::ImuDropout]);
        }
        if m.fault_flags & RobotStatus::FAULT_OBSTACLE_FEED != 0 {
            self.detect(
                utime,
                m.robot_id,
                "driver: obstacle feed",
                &[K::ObstacleFeedSilent],
            );
        }
    }

    fn on_formation(&mut self, m: FormationState) {
        use FaultKindSpec as K;
        let t_s = m.utime as f64 * 1e-6;
        for (k, &id) in m.ranks.iter().enumerate() {
            let flags = m.fault_flags.get(k).copied().unwrap_or(0);
            if flags & FormationState::FAULT_MOTION != 0 {
                self.detect(
                    m.utime,
                    id,
                    "formation: motion",
                    &[K::PropulsionStop, K::ThrusterFailure, K::ImuDropout],
                );
            }
            if flags & FormationState::FAULT_HEARTBEAT != 0 {
                self.detect(m.utime, id, "formation: heartbeat", &[K::ImuDropout]);
            }
        }
        let prev = self
            .formation
            .as_ref()
            .map(|p| (p.mode, p.leader_id, p.ranks.clone()));
        let (prev_mode, prev_leader) = prev
            .as_ref()
            .map_or((FormationState::MODE_FORMING, -1), |p| (p.0, p.1));
        if prev.is_none() || prev_mode != m.mode {
            if prev.is_some() {
                self.mode_switches.push(ModeSwitch {
                    t_s,
                    from: mode_name(prev_mode).into(),
                    to: mode_name(m.mode).into(),
                    reason: m.reason.clone(),
                });
                let at = if m.leader_id >= 0 {
                    self.positions.get(&m.leader_id).copied()
                } else {
                    Some(m.virtual_leader_in_world_m)
                };
                if let Some(p) = at {
                    self.plot.mode_marks.push(EventMark {
                        t_s,
                        position_m: p,
                        label: format!("{} -> {}", mode_name(prev_mode), mode_name(m.mode)),
                    });
                }
                self.snapshot(m.utime, m.mode, &m.ranks);
            }
            self.settled.clear();
        }
        if prev_leader >= 0 && m.leader_id >= 0 && prev_leader != m.leader_id {
            self.leader_changes.push(LeaderChange {
                t_s,
                from: prev_leader,
                to: m.leader_id,
            });
            self.settled.clear();
            if let Some(p) = self.positions.get(&m.leader_id) {
                self.plot.fault_marks.push(EventMark {
                    t_s,
                    position_m: *p,
                    label: format!("new leader {}", m.leader_id),
                });
            }
        }
        if prev.as_ref().is_some_and(|p| p.2 != m.ranks) {
            self.settled.clear();
        }
        if m.mode == FormationState::MODE_DONE && self.complete_us.is_none() {
            self.complete_us = Some(m.utime);
        }
        self.formation = Some(m);
    }

    fn on_path(&mut self, m: &Path) {
        if self.last_plan_seq == Some(m.plan_seq) {
            return;
        }
        // Before the formation has started, the planner plans from a placeholder virtual
        // leader: those plans are not part of the mission.
        if self.scenario.formation.is_some()
            && self.formation.as_ref().is_none_or(|f| f.ranks.is_empty())
        {
            return;
        }
        self.last_plan_seq = Some(m.plan_seq);
        let rec = PlanRecord {
            robot_id: m.robot_id,
            status: m.status,
            cost_m: m.cost_m,
            waypoints_m: m.waypoints_in_world_m.clone(),
        };
        if m.status != Path::OK && m.status != Path::AT_GOAL {
            self.plans_without_path += 1;
        }
        if m.status == Path::AT_GOAL
            && self.scenario.formation.is_none()
            && self.complete_us.is_none()
        {
            self.complete_us = Some(m.utime);
        }
        self.plot.plans.push(rec.clone());
        self.plan = Some(rec);
    }

    fn on_collision(&mut self, m: &Collision) {
        let failed = |id: i32| self.failed.get(&id).copied().unwrap_or(false);
        let unpowered =
            failed(m.robot_id) && (m.kind != Collision::WITH_ROBOT || failed(m.other_id));
        let c = &mut self.collisions;
        c.total += 1;
        let kind = match m.kind {
            Collision::WITH_OBSTACLE => {
                c.with_obstacle += 1;
                "obstacle"
            }
            Collision::WITH_ROBOT => {
                c.with_robot += 1;
                "robot"
            }
            _ => {
                c.with_wall += 1;
                "wall"
            }
        };
        if unpowered {
            c.unpowered += 1;
        }
        if c.first_events.len() < 20 {
            c.first_events
                .push((m.utime as f64 * 1e-6, m.robot_id, kind.into(), m.other_id));
        }
        self.plot.collision_marks.push(EventMark {
            t_s: m.utime as f64 * 1e-6,
            position_m: m.position_in_world_m,
            label: format!("collision {kind}"),
        });
    }

    fn snapshot(&mut self, utime: i64, mode: i8, ranks: &[i32]) {
        let robots = if ranks.is_empty() {
            self.positions
                .iter()
                .map(|(&id, p)| (id, p[0], p[1]))
                .collect()
        } else {
            ranks
                .iter()
                .filter_map(|id| self.positions.get(id).map(|p| (*id, p[0], p[1])))
                .collect()
        };
        self.plot.snapshots.push(Snapshot {
            t_s: utime as f64 * 1e-6,
            mode,
            robots,
        });
    }

    fn on_truth(&mut self, m: &SimTruth) {
        let utime = m.utime;
        let radius = self.scenario.robot.radius_m;
        self.safety.on_truth(m, radius);
        let goal = self.scenario.goal.position_m;
        let done = self.complete_us.is_some();
        for r in &m.robots {
            let p = [r.position_in_world_m[0], r.position_in_world_m[1]];
            if let Some(prev) = self.positions.get(&r.robot_id) {
                *self.travelled.entry(r.robot_id).or_default() += dist(*prev, p);
            }
            self.positions.insert(r.robot_id, p);
            self.failed.insert(r.robot_id, r.propulsion_failed);
            let g = self
                .min_goal_distance
                .entry(r.robot_id)
                .or_insert(f64::INFINITY);
            *g = g.min(dist(p, goal));
            self.trails
                .entry(r.robot_id)
                .or_insert_with(|| Trail::new(0.05, 40.0))
                .record(Vector2::new(p[0], p[1]));
            for o in &m.obstacles {
                let gap = dist(p, o.position_in_world_m) - o.radius_m - radius;
                self.min_clearance = min_opt(self.min_clearance, gap);
            }
            if self.scenario.world.kind == WorldKind::Tank {
                let w = &self.scenario.world;
                let gap = (p[0] - w.min_m[0])
                    .min(w.max_m[0] - p[0])
                    .min(p[1] - w.min_m[1])
                    .min(w.max_m[1] - p[1])
                    - radius;
                self.min_wall = min_opt(self.min_wall, gap);
            }
        }
        let lead = self
            .formation
            .as_ref()
            .map_or(self.scenario.first_leader(), |f| {
                if f.leader_id >= 0 {
                    f.leader_id
                } else {
                    f.ranks.first().copied().unwrap_or(0)
                }
            });
        for o in &m.obstacles {
            if self.seen_obstacles.insert(o.obstacle_id) && utime > 0 {
                if let Some(p) = self.positions.get(&lead) {
                    self.plot.appearances.push((
                        utime as f64 * 1e-6,
                        *p,
                        o.position_in_world_m,
                        o.obstacle_id,
                    ));
                }
            }
        }
        for (i, a) in m.robots.iter().enumerate() {
            for b in &m.robots[i + 1..] {
                let d = dist(
                    [a.position_in_world_m[0], a.position_in_world_m[1]],
                    [b.position_in_world_m[0], b.position_in_world_m[1]],
                ) - 2.0 * radius;
                self.min_separation = min_opt(self.min_separation, d);
            }
        }
        for f in &mut self.faults {
            if !f.marked && utime >= f.injected_us {
                f.marked = true;
                if let Some(p) = self.positions.get(&f.robot) {
                    self.plot.fault_marks.push(EventMark {
                        t_s: utime as f64 * 1e-6,
                        position_m: *p,
                        label: format!("{} injected (robot {})", f.kind.name(), f.robot),
                    });
                }
            }
        }
        if utime >= self.next_plot_us {
            for (id, p) in &self.positions {
                self.plot.trajectories.entry(*id).or_default().push((
                    utime as f64 * 1e-6,
                    p[0],
                    p[1],
                ));
            }
            self.next_plot_us = utime + (PLOT_SAMPLE_S * 1e6) as i64;
        }
        if self.goal_first_us.is_some() && utime >= self.next_snapshot_us {
            if let Some(f) = &self.formation {
                let (mode, ranks) = (f.mode, f.ranks.clone());
                self.snapshot(utime, mode, &ranks);
            }
            self.next_snapshot_us = utime + self.snapshot_period_us;
        }
        if !done {
            self.tracking_and_formation();
        }
    }

    /// Who follows the current plan: a robot id, or `None` for the virtual leader.
    fn plan_follower(&self) -> Option<Option<i32>> {
        let plan = self.plan.as_ref().filter(|p| p.status == Path::OK)?;
        match &self.formation {
            None if self.scenario.formation.is_none() => Some(Some(plan.robot_id)),
            None => None,
            Some(f) if f.mode == FormationState::MODE_LINE && f.leader_id == plan.robot_id => {
                Some(Some(plan.robot_id))
            }
            Some(f) if f.mode == FormationState::MODE_V && plan.robot_id < 0 => Some(None),
            Some(_) => None,
        }
    }

    fn tracking_and_formation(&mut self) {
        match self.plan_follower() {
            Some(Some(id)) => {
                if let (Some(p), Some(plan)) = (self.positions.get(&id).copied(), &self.plan) {
                    if !self.failed.get(&id).copied().unwrap_or(false) {
                        if let Some((d, _)) = planner::polyline::closest(&plan.waypoints_m, p) {
                            self.tracking.push(d);
                        }
                    }
                    if let Some(last) = self.last_lead_point {
                        self.executed_m += dist(last, p);
                    }
                    self.last_lead_point = Some(p);
                }
            }
            Some(None) => {
                if let Some(f) = &self.formation {
                    let p = f.virtual_leader_in_world_m;
                    if let Some(last) = self.last_lead_point {
                        self.executed_m += dist(last, p);
                    }
                    self.last_lead_point = Some(p);
                }
            }
            None => self.last_lead_point = None,
        }
        let Some(f) = self.formation.clone() else {
            return;
        };
        if f.mode == FormationState::MODE_V {
            let vl = Vector2::new(
                f.virtual_leader_in_world_m[0],
                f.virtual_leader_in_world_m[1],
            );
            for (k, id) in f.ranks.iter().enumerate() {
                if f.fault_flags.get(k).copied().unwrap_or(0) != 0 {
                    continue;
                }
                let target = match self.slots.as_ref().and_then(|s| s.get(k)) {
                    Some(slot) => slot_target(&vl, slot, f.virtual_leader_heading_rad),
                    None => match f.targets_in_world_m.get(k) {
                        Some(t) => Vector2::new(t[0], t[1]),
                        None => continue,
                    },
                };
                if let Some(p) = self.positions.get(id) {
                    self.v_error
                        .push((Vector2::new(p[0], p[1]) - target).norm());
                }
            }
        } else if f.mode == FormationState::MODE_LINE {
            let mut pred: Option<i32> = None;
            for (k, &id) in f.ranks.iter().enumerate() {
                if f.fault_flags.get(k).copied().unwrap_or(0) & FormationState::FAULT_MOTION != 0 {
                    continue;
                }
                if let Some(pid) = pred {
                    if let (Some(p), Some(pp), Some(trail)) = (
                        self.positions.get(&id),
                        self.positions.get(&pid),
                        self.trails.get(&pid),
                    ) {
                        let head = Vector2::new(pp[0], pp[1]);
                        if let Some(pr) = trail.project(&head, &Vector2::new(p[0], p[1])) {
                            let e = pr.arc_behind_head_m - self.line_spacing_m;
                            let settled = self.settled.entry(id).or_insert(false);
                            if !*settled && e.abs() < LINE_SETTLE_M {
                                *settled = true;
                            }
                            if *settled {
                                self.line_error.push(e);
                            }
                        }
                    }
                }
                pred = Some(id);
            }
        }
    }
}
