//! The planner node: poses, obstacles, goal and formation state in; `SHOAL_PATH`,
//! `SHOAL_OBSTACLES` and the leader's setpoints out.
//!
//! - Subscribes to `SHOAL_POSE_<id>`, `SHOAL_OBSTACLE_<id>`, `SHOAL_GOAL`, `SHOAL_FORMATION`.
//! - Plans for the leader: `formation_state_t.leader_id`, or the configured `leader_id`
//!   until a formation state arrives. With `leader_id == -1` (virtual leader, FORMING / V
//!   mode) it plans from the virtual leader's position and publishes no setpoints.
//! - Obstacle reports are fused per obstacle id ([`crate::fusion`]); the grid takes an
//!   estimate only when it moved or grew by more than `obstacle_update_cells`.
//! - Replans only when the grid changes cells, the leader leaves its path
//!   (farther than `off_path_tolerance_m`), the goal or the leader changes, the leader
//!   comes within the goal tolerance (status AT_GOAL), or (without an OK plan) the leader
//!   reaches another cell. A new leader is planned for with the
//!   obstacle map already known; the goal search is kept (D* Lite moves its start).
//! - Robots the formation flags faulty (`fault_flags != 0`, other than the leader) are
//!   circular obstacles of radius `faulty_robot_radius_m` at their latest pose.
//! - Publishes `SHOAL_PATH` on every replan and every `path_repeat_s`, `SHOAL_OBSTACLES`
//!   when the fused obstacle set changes, and `SHOAL_SETPOINT_<leader>` every
//!   `setpoint_period_s` (POSITION just ahead of the leader's projection on the path with
//!   the path's velocity as feed-forward, [`crate::tracking`]; HOLD without a path; nothing
//!   before the first goal).
//! - A replan publishes its path only if it replaces the current one ([`crate::path_choice`]).
//! - Time is the largest accepted message `utime` ([`bus::stamp::MessageClock`]: a stamp more
//!   than `max_clock_jump_s` ahead is refused); nothing reads the wall clock.
//! - Garbage (undecodable bytes, NaN or infinite values, negative or huge radii, goals off the
//!   grid, channel/id mismatches, utimes far ahead) is counted in [`NodeCounters`] and ignored; so is a message
//!   older than the latest accepted one from the same source (a robot's pose, a robot's report
//!   of one obstacle, the formation state, the goal): a delayed or replayed message never
//!   moves the leader back or brings back an old leader, goal or obstacle position.

use std::collections::{BTreeMap, BTreeSet};

use bus::node::{Node, Outbox};
use bus::rejects::InputCounters;
use lcm_types::shoal::{FormationState, Goal, ObstacleReport, Path, Pose, Setpoint};
use lcm_types::Message;

use crate::config::PlannerConfig;
use crate::fusion::FusionConfig;
use crate::grid::Grid;
use crate::grid_planner::{escape_cell, GridPlanner, PlanStatus};
use crate::inflation::Circle;
use crate::obstacle_map::{Observed, ObstacleMap};
use crate::path_choice::{self, Decision, HysteresisConfig, Route};
use crate::polyline::{self, P2};
use crate::tracking;
use crate::Result;

pub const PATH_CHANNEL: &str = "SHOAL_PATH";
pub const OBSTACLES_CHANNEL: &str = "SHOAL_OBSTACLES";

/// Circle ids: reported obstacles use their obstacle id, faulty robots this offset + id.
const FAULTY_ROBOT_KEY: u64 = 1 << 40;

/// What the node has done and ignored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCounters {
    /// Messages handled and ignored, by reason.
    pub input: InputCounters,
    pub replans: u64,
    /// Sum of D* Lite expansions over all replans.
    pub expansions: u64,
    /// Obstacle reports not fused (beyond the gate and unconfirmed).
    pub obstacle_outliers: u64,
    /// Circles (fused obstacles, faulty robots) put into the grid.
    pub map_updates: u64,
    /// Replans whose path was kept back (hysteresis) or published.
    pub paths_kept: u64,
    pub paths_replaced: u64,
    /// Published paths whose route differs substantially from the previous one
    /// ([`path_choice::is_flip`]).
    pub path_flips: u64,
}

impl NodeCounters {
    /// Every counter by name, for reports (`counters.json`, `shoal planner --stats-out`).
    pub fn named(&self) -> Vec<(String, u64)> {
        let mut v = self.input.named();
        v.push(("replans".to_string(), self.replans));
        v.push(("expansions".to_string(), self.expansions));
        v.push(("obstacle_outliers".to_string(), self.obstacle_outliers));
        v.push(("map_updates".to_string(), self.map_updates));
        v.push(("paths_kept".to_string(), self.paths_kept));
        v.push(("paths_replaced".to_string(), self.paths_replaced));
        v.push(("path_flips".to_string(), self.path_flips));
        v
    }
}

#[derive(Debug, Clone, Copy)]
struct RobotPose {
    utime: i64,
    position_m: [f64; 3],
    heading_rad: f64,
}

/// The planner node (see the module docs).
pub struct PlannerNode {
    cfg: PlannerConfig,
    planner: GridPlanner,
    poses: BTreeMap<i32, RobotPose>,
    /// Reported obstacles, fused.
    obstacles: ObstacleMap,
    formation_utime: Option<i64>,
    /// The formation node followed (`bus::source`).
    formation_source: bus::source::SourceLatch,
    faulty: BTreeSet<i32>,
    leader_id: i32,
    formation_seen: bool,
    virtual_leader_m: Option<P2>,
    goal: Option<Goal>,
    plan: Option<Route>,
    plan_seq: i32,
    clock: bus::stamp::MessageClock,
    next_path_utime: i64,
    next_setpoint_utime: i64,
    /// (leader, heading) of the last setpoint on a path: the heading the leader keeps at
    /// the goal.
    path_heading: Option<(i32, f64)>,
    counters: NodeCounters,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl PlannerNode {
    /// A node for a validated configuration.
    pub fn new(cfg: PlannerConfig) -> Result<Self> {
        cfg.validate()?;
        let grid = Grid::new(&cfg.grid)?;
        let fusion = FusionConfig {
            position_std_m: cfg.obstacle_position_std_m,
            radius_std_m: cfg.obstacle_radius_std_m,
            gate_sigma: cfg.obstacle_gate_sigma,
        };
        let clock = bus::stamp::MessageClock::new(
            (cfg.max_clock_jump_s * 1e6).round() as i64,
            bus::stamp::DEFAULT_RESYNC_AFTER,
        );
        Ok(Self {
            leader_id: cfg.leader_id,
            cfg,
            planner: GridPlanner::new(grid),
            poses: BTreeMap::new(),
            obstacles: ObstacleMap::new(fusion),
            formation_utime: None,
            formation_source: bus::source::SourceLatch::default(),
            faulty: BTreeSet::new(),
            formation_seen: false,
            virtual_leader_m: None,
            goal: None,
            plan: None,
            plan_seq: 0,
            clock,
            next_path_utime: 0,
            next_setpoint_utime: 0,
            path_heading: None,
            counters: NodeCounters::default(),
        })
    }

    pub fn counters(&self) -> NodeCounters {
        self.counters
    }

    /// The robot currently planned for (-1: the virtual leader).
    pub fn leader_id(&self) -> i32 {
        self.leader_id
    }

    /// The grid with every known obstacle.
    pub fn grid(&self) -> &Grid {
        self.planner.grid()
    }

    /// The clock rule of [`bus::stamp::MessageClock`]: a stamp more than `max_clock_jump_s`
    /// ahead of the clock is counted and refused (it never becomes the clock), unless a
    /// persistent, consistent stream of them shows the bus really moved on (a counted resync).
    fn accept_utime(&mut self, utime: i64) -> bool {
        self.counters
            .input
            .accept_stamp(&mut self.clock, utime, "planner")
    }

    fn channel_id(channel: &str, prefix: &str) -> Option<i32> {
        channel.strip_prefix(prefix).and_then(|s| s.parse().ok())
    }

    /// The start position of the current leader.
    fn leader_position(&self) -> Option<P2> {
        if self.leader_id < 0 {
            return self.virtual_leader_m;
        }
        self.poses
            .get(&self.leader_id)
            .map(|p| [p.position_m[0], p.position_m[1]])
    }

    fn commands_leader(&self) -> bool {
        self.leader_id >= 0 && (self.formation_seen || self.cfg.command_leader_before_formation)
    }

    /// Ingests one message; returns whether a replan is needed.
    fn ingest(&mut self, channel: &str, data: &[u8], out: &mut Outbox) -> bool {
        macro_rules! decode {
            ($t:ty) => {
                match <$t>::decode(data) {
                    Ok(m) => m,
                    Err(e) => {
                        self.counters.input.decode_errors += 1;
                        tracing::debug!(channel, error = %e, "undecodable message");
                        return false;
                    }
                }
            };
        }
        if let Some(id) = Self::channel_id(channel, "SHOAL_POSE_") {
            let m = decode!(Pose);
            if m.robot_id != id {
                self.counters.input.id_mismatches += 1;
                return false;
            }
            if !finite(&m.position_in_world_m) || !finite(&[m.heading_rad]) {
                self.counters.input.invalid_values += 1;
                return false;
            }
            // (An older utime never moves the clock, so the clock check may come first.)
            if !self.accept_utime(m.utime) {
                return false;
            }
            if self.poses.get(&id).is_some_and(|p| m.utime < p.utime) {
                self.counters.input.stale_messages += 1;
                return false;
            }
            self.poses.insert(
                id,
                RobotPose {
                    utime: m.utime,
                    position_m: m.position_in_world_m,
                    heading_rad: m.heading_rad,
                },
            );
            if self.faulty.contains(&id) {
                // A faulty robot is a moving obstacle: replan if it covers other cells now.
                self.update_faulty_circle(id);
                return self.planner.grid().pending_change_count() > 0;
            }
            return id == self.leader_id && self.leader_moved_off_plan();
        }
        if let Some(id) = Self::channel_id(channel, "SHOAL_OBSTACLE_") {
            let m = decode!(ObstacleReport);
            if m.robot_id != id {
                self.counters.input.id_mismatches += 1;
                return false;
            }
            return self.ingest_obstacle(m, out);
        }
        match channel {
            "SHOAL_GOAL" => {
                let m = decode!(Goal);
                if !(finite(&m.position_in_world_m)
                    && m.tolerance_m.is_finite()
                    && m.tolerance_m >= 0.0)
                {
                    self.counters.input.invalid_values += 1;
                    return false;
                }
                if !self.accept_utime(m.utime) {
                    return false;
                }
                if self.goal.as_ref().is_some_and(|g| m.utime < g.utime) {
                    self.counters.input.stale_messages += 1;
                    return false;
                }
                let Some(cell) = self
                    .planner
                    .grid()
                    .cell_at(m.position_in_world_m[0], m.position_in_world_m[1])
                else {
                    // A goal off the map cannot be planned for: it must not displace the
                    // valid one (a forged goal at (1e6, 1e6) would hold the team still).
                    self.counters.input.invalid_values += 1;
                    tracing::warn!(
                        x_m = m.position_in_world_m[0],
                        y_m = m.position_in_world_m[1],
                        "goal outside the planner's grid refused"
                    );
                    return false;
                };
                let changed = self.goal.as_ref().is_none_or(|g| {
                    g.position_in_world_m != m.position_in_world_m || g.tolerance_m != m.tolerance_m
                });
                self.goal = Some(m);
                self.planner.set_goal(Some(cell));
                changed
            }
            "SHOAL_FORMATION" => {
                let m = decode!(FormationState);
                if !finite(&m.virtual_leader_in_world_m) || m.ranks.len() != m.fault_flags.len() {
                    self.counters.input.invalid_values += 1;
                    return false;
                }
                let followed = self.formation_source.followed();
                if !self.counters.input.accept_source(
                    &mut self.formation_source,
                    m.source_id,
                    self.clock.now_utime(),
                    "SHOAL_FORMATION",
                ) {
                    return false;
                }
                if followed.is_some_and(|f| f != m.source_id) {
                    // A new formation node took over: its states are ordered afresh.
                    self.formation_utime = None;
                }
                if !self.accept_utime(m.utime) {
                    return false;
                }
                if self.formation_utime.is_some_and(|t| m.utime < t) {
                    self.counters.input.stale_messages += 1;
                    return false;
                }
                self.formation_utime = Some(m.utime);
                self.ingest_formation(&m)
            }
            _ => {
                self.counters.input.unknown_channels += 1;
                false
            }
        }
    }

    fn ingest_obstacle(&mut self, m: ObstacleReport, out: &mut Outbox) -> bool {
        let r = m.radius_m;
        if !(finite(&m.position_in_world_m)
            && r.is_finite()
            && r >= 0.0
            && r <= self.cfg.max_obstacle_radius_m)
        {
            self.counters.input.invalid_values += 1;
            return false;
        }
        if !self.accept_utime(m.utime) {
            return false;
        }
        let circle = match self.obstacles.observe(&m) {
            Observed::Stale => {
                self.counters.input.stale_messages += 1;
                return false;
            }
            Observed::Outlier => {
                self.counters.obstacle_outliers += 1;
                return false;
            }
            Observed::Estimate(c) => c,
        };
        if !self.apply_circle(u64::from(m.obstacle_id as u32), circle) {
            return false;
        }
        self.publish_obstacles(out);
        self.planner.grid().pending_change_count() > 0
    }

    /// Puts `c` in the grid under `key` unless the circle already there is close enough
    /// (see [`crate::fusion::needs_update`]); returns whether the grid took it.
    fn apply_circle(&mut self, key: u64, c: Circle) -> bool {
        let threshold_m = self.cfg.obstacle_update_cells * self.planner.grid().resolution_m();
        let old = self.planner.grid().circle(key).copied();
        if !crate::fusion::needs_update(old.as_ref(), &c, threshold_m) {
            return false;
        }
        if self.planner.grid_mut().upsert_circle(key, c).is_err() {
            self.counters.input.invalid_values += 1;
            return false;
        }
        self.counters.map_updates += 1;
        true
    }

    fn ingest_formation(&mut self, m: &FormationState) -> bool {
        let first = !self.formation_seen;
        self.formation_seen = true;
        let mut replan = false;
        let vl = [
            m.virtual_leader_in_world_m[0],
            m.virtual_leader_in_world_m[1],
        ];
        let leader_changed = m.leader_id != self.leader_id;
        if leader_changed {
            self.leader_id = m.leader_id;
            replan = true;
        }
        self.virtual_leader_m = Some(vl);
        let faulty: BTreeSet<i32> = m
            .ranks
            .iter()
            .zip(&m.fault_flags)
            .filter(|&(&id, &f)| f != 0 && id != m.leader_id)
            .map(|(&id, _)| id)
            .collect();
        for &gone in self.faulty.difference(&faulty) {
            self.planner
                .grid_mut()
                .remove_circle(FAULTY_ROBOT_KEY + u64::from(gone as u32));
        }
        self.faulty = faulty;
        for id in self.faulty.clone() {
            self.update_faulty_circle(id);
        }
        if self.planner.grid().pending_change_count() > 0 {
            replan = true;
        }
        if self.leader_id < 0 && !leader_changed && self.leader_moved_off_plan() {
            replan = true;
        }
        replan || (first && self.plan.is_none())
    }

    fn update_faulty_circle(&mut self, id: i32) {
        let Some(p) = self.poses.get(&id) else { return };
        let c = Circle {
            x_m: p.position_m[0],
            y_m: p.position_m[1],
            radius_m: self.cfg.faulty_robot_radius_m,
        };
        self.apply_circle(FAULTY_ROBOT_KEY + u64::from(id as u32), c);
    }

    /// Whether the leader left its plan: off the path, or (without an OK plan) in a new cell.
    fn leader_moved_off_plan(&self) -> bool {
        let Some(pos) = self.leader_position() else {
            return false;
        };
        let cell = self.planner.grid().cell_at(pos[0], pos[1]);
        let at_goal = self.goal.as_ref().is_some_and(|g| {
            (g.position_in_world_m[0] - pos[0]).hypot(g.position_in_world_m[1] - pos[1])
                <= g.tolerance_m
        });
        match &self.plan {
            None => self.goal.is_some(),
            Some(p) if p.status == PlanStatus::Ok && at_goal => true,
            Some(p) if p.status == PlanStatus::Ok && p.robot_id == self.leader_id => {
                polyline::closest(&p.waypoints_m, pos)
                    .is_none_or(|(d, _)| d > self.cfg.off_path_tolerance_m)
            }
            Some(_) => cell != self.planner.start(),
        }
    }

    fn replan(&mut self, now: i64, out: &mut Outbox) {
        let pos = self.leader_position();
        let start = pos.and_then(|p| self.planner.grid().cell_at(p[0], p[1]));
        // A robot pushed into the safety margin (sensing noise, a drifting neighbour) plans
        // from the nearest free cell (within the margin first, else at any distance) instead
        // of holding (START_BLOCKED).
        let reach_m = self.cfg.grid.safety_margin_m;
        let start = start.map(|s| escape_cell(self.planner.grid(), s, reach_m));
        self.planner.set_start(start);
        let plan = match self.planner.plan() {
            Ok(p) => p,
            Err(e) => {
                tracing::error!(error = %e, "planner failed");
                return;
            }
        };
        self.counters.replans += 1;
        self.counters.expansions += plan.expansions;
        let goal = self
            .goal
            .as_ref()
            .map(|g| (g.position_in_world_m, g.tolerance_m));
        let grid = self.planner.grid();
        let new = Route::from_plan(&plan, grid, goal, pos, self.leader_id);
        let hysteresis = HysteresisConfig {
            min_gain_fraction: self.cfg.replace_min_gain_fraction,
            min_gain_m: self.cfg.replace_min_gain_m,
            off_path_tolerance_m: self.cfg.off_path_tolerance_m,
        };
        let reason = match path_choice::decide(self.plan.as_ref(), &new, pos, grid, &hysteresis) {
            Decision::Keep => {
                self.counters.paths_kept += 1;
                return;
            }
            Decision::Replace(r) => r,
        };
        self.counters.paths_replaced += 1;
        if let Some(cur) = self.plan.as_ref().filter(|c| {
            c.status == PlanStatus::Ok
                && new.status == PlanStatus::Ok
                && (c.robot_id, c.goal) == (new.robot_id, new.goal)
        }) {
            let old = pos.map_or_else(
                || cur.waypoints_m.clone(),
                |p| path_choice::remaining_part(&cur.waypoints_m, p),
            );
            let step_m = grid.resolution_m() / 2.0;
            if path_choice::is_flip(
                &old,
                &new.waypoints_m,
                hysteresis.off_path_tolerance_m,
                step_m,
            ) {
                self.counters.path_flips += 1;
            }
        }
        self.plan_seq = self.plan_seq.wrapping_add(1);
        let (seq, status) = (self.plan_seq, new.status.name());
        tracing::debug!(seq, status, ?reason, "replanned");
        self.plan = Some(new);
        self.publish_path(now, out);
    }

    fn publish_path(&mut self, now: i64, out: &mut Outbox) {
        let (status, robot_id, wps, cost_m, expansions) = match &self.plan {
            Some(p) => (
                p.status,
                p.robot_id,
                p.waypoints_m.clone(),
                p.cost_m,
                p.expansions,
            ),
            None => (PlanStatus::NoGoal, self.leader_id, Vec::new(), 0.0, 0),
        };
        let msg = Path {
            utime: now,
            robot_id,
            status: status.code(),
            plan_seq: self.plan_seq,
            cost_m,
            expansions: i32::try_from(expansions).unwrap_or(i32::MAX),
            num_waypoints: wps.len() as i32,
            waypoints_in_world_m: wps,
        };
        out.publish(PATH_CHANNEL, &msg);
        self.next_path_utime = now.saturating_add((self.cfg.path_repeat_s * 1e6) as i64);
    }

    fn publish_obstacles(&mut self, out: &mut Outbox) {
        let msg = self.obstacles.list(self.clock.now_utime().unwrap_or(0));
        out.publish(OBSTACLES_CHANNEL, &msg);
    }

    fn publish_setpoint(&mut self, now: i64, out: &mut Outbox) {
        self.next_setpoint_utime = now.saturating_add((self.cfg.setpoint_period_s * 1e6) as i64);
        if !self.commands_leader() || self.goal.is_none() {
            // No mission yet: leave the leader to whoever commands it.
            return;
        }
        let Some(pose) = self.poses.get(&self.leader_id).copied() else {
            return;
        };
        let z = self
            .goal
            .as_ref()
            .map_or(pose.position_m[2], |g| g.position_in_world_m[2]);
        let pos = [pose.position_m[0], pose.position_m[1]];
        let mut sp = Setpoint {
            utime: now,
            robot_id: self.leader_id,
            max_speed_m_s: self.cfg.max_speed_m_s,
            ..Setpoint::default()
        };
        let cfg = &self.cfg;
        // At the goal the leader keeps the heading it arrived with (or, never having had a
        // path, its own): a heading toward the goal point turns the robot about whenever its
        // estimate crosses the goal, and the turn disturbs the hold.
        let arrival_heading_rad = match self.path_heading {
            Some((id, h)) if id == self.leader_id => h,
            _ => pose.heading_rad,
        };
        let target = self
            .plan
            .as_ref()
            .filter(|p| p.robot_id == self.leader_id)
            .and_then(|p| match p.status {
                PlanStatus::Ok => tracking::follow(
                    &p.waypoints_m,
                    pos,
                    cfg.max_speed_m_s,
                    cfg.goal_slow_down_m,
                    cfg.lookahead_m,
                ),
                PlanStatus::AtGoal => p.waypoints_m.last().map(|&g| tracking::Target {
                    position_m: g,
                    velocity_m_s: [0.0, 0.0],
                    heading_rad: arrival_heading_rad,
                }),
                _ => None,
            });
        let on_path = self
            .plan
            .as_ref()
            .is_some_and(|p| p.robot_id == self.leader_id && p.status == PlanStatus::Ok);
        match target {
            Some(t) => {
                if on_path {
                    self.path_heading = Some((self.leader_id, t.heading_rad));
                }
                sp.mode = Setpoint::POSITION;
                sp.position_in_world_m = [t.position_m[0], t.position_m[1], z];
                sp.velocity_in_world_m_s = [t.velocity_m_s[0], t.velocity_m_s[1], 0.0];
                sp.heading_rad = t.heading_rad;
            }
            None => {
                sp.mode = Setpoint::HOLD;
                sp.position_in_world_m = pose.position_m;
            }
        }
        out.publish(&format!("SHOAL_SETPOINT_{}", self.leader_id), &sp);
    }
}

impl Node for PlannerNode {
    fn name(&self) -> &str {
        "planner"
    }

    fn named_counters(&self) -> Vec<(String, u64)> {
        self.counters.named()
    }

    fn subscriptions(&self) -> Vec<String> {
        [
            "SHOAL_POSE_[0-9]+",
            "SHOAL_OBSTACLE_[0-9]+",
            "SHOAL_GOAL",
            "SHOAL_FORMATION",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn on_message(&mut self, channel: &str, data: &[u8], out: &mut Outbox) {
        self.counters.input.handled += 1;
        let replan = self.ingest(channel, data, out);
        let Some(now) = self.clock.now_utime() else {
            return;
        };
        if replan && self.goal.is_some() {
            self.replan(now, out);
        } else if self.plan.is_some() && now >= self.next_path_utime {
            self.publish_path(now, out);
        }
        if now >= self.next_setpoint_utime {
            self.publish_setpoint(now, out);
        }
    }
}
