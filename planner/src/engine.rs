//! The planner engine: the leader's plan from what the team knows, behind the planner node.
//!
//! The engine knows nothing of the bus: no channels, no decoding, no clock or source checks
//! (the node, [`crate::node`], does those and feeds it messages it accepted). It is fed
//! observations (`observe_*`) and stepped at the node's clock ([`PlannerEngine::step`]); what it
//! publishes comes back as [`Output`]s in order.
//!
//! - Plans for the leader: `formation_state_t.leader_id`, or the configured `leader_id` until a
//!   formation state arrives. With `leader_id == -1` (virtual leader, FORMING / V mode) it
//!   plans from the virtual leader's position and commands no one.
//! - Obstacle reports are fused per obstacle id ([`crate::fusion`]); the grid takes an estimate
//!   only when it moved or grew by more than `obstacle_update_cells`.
//! - Replans only when the grid changes cells, the leader leaves its path (farther than
//!   `off_path_tolerance_m`), the goal or the leader changes, the leader comes within the goal
//!   tolerance (status AT_GOAL), or (without an OK plan) the leader reaches another cell. A new
//!   leader is planned for with the obstacle map already known; the goal search is kept (D* Lite
//!   moves its start).
//! - Robots the formation flags faulty (`fault_flags != 0`, other than the leader) are circular
//!   obstacles of radius `faulty_robot_radius_m` at their latest pose.
//! - A replan publishes its path only if it replaces the current one ([`crate::path_choice`]);
//!   the path is repeated every `path_repeat_s`, the leader's setpoint sent every
//!   `setpoint_period_s` (POSITION just ahead of the leader's projection on the path with the
//!   path's velocity as feed-forward, [`crate::tracking`]; HOLD without a path; nothing before
//!   the first goal).

use std::collections::{BTreeMap, BTreeSet};

use lcm_types::shoal::{FormationState, Goal, ObstacleList, ObstacleReport, Path, Setpoint};

use crate::circle::Circle;
use crate::config::PlannerConfig;
use crate::fusion::FusionConfig;
use crate::grid::Grid;
use crate::grid_planner::{escape_cell, GridPlanner, PlanStatus};
use crate::obstacle_map::{Observed, ObstacleMap};
use crate::path_choice::{self, Decision, HysteresisConfig, Route};
use crate::polyline::{self, P2};
use crate::tracking;
use crate::Result;

/// Circle ids: reported obstacles use their obstacle id, faulty robots this offset + id.
const FAULTY_ROBOT_KEY: u64 = 1 << 40;

/// What the engine publishes, in the order it was produced.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// The leader's path (`SHOAL_PATH`).
    Path(Path),
    /// The fused obstacle set, after it changed (`SHOAL_OBSTACLES`).
    Obstacles(ObstacleList),
    /// A setpoint for the leader (`SHOAL_SETPOINT_<robot_id>`).
    Setpoint(Setpoint),
}

/// What became of one observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observation {
    /// Older than the latest one from the same source: ignored.
    Stale,
    /// Not usable (a goal off the grid): ignored.
    Refused,
    /// Taken.
    Taken {
        /// Whether the plan must be recomputed.
        replan: bool,
    },
}

/// What the engine has done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EngineCounters {
    /// Plans computed (a D* Lite run that failed is logged, not counted).
    pub replans: u64,
    /// Sum of D* Lite expansions over all replans.
    pub expansions: u64,
    /// Obstacle reports not fused (beyond the gate and unconfirmed).
    pub obstacle_outliers: u64,
    /// Circles (fused obstacles, faulty robots) put into the grid.
    pub map_updates: u64,
    /// Circles the grid refused (out of range).
    pub invalid_circles: u64,
    /// Replans whose path was kept back: the current one stays ([`crate::path_choice`]).
    pub paths_kept: u64,
    /// Replans whose path replaced the current one and was published.
    pub paths_replaced: u64,
    /// Published paths whose route differs substantially from the previous one
    /// ([`path_choice::is_flip`]).
    pub path_flips: u64,
}

#[derive(Debug, Clone, Copy)]
struct RobotPose {
    utime: i64,
    position_m: [f64; 3],
    heading_rad: f64,
}

/// The planner engine (see the module docs).
pub struct PlannerEngine {
    cfg: PlannerConfig,
    planner: GridPlanner,
    poses: BTreeMap<i32, RobotPose>,
    /// Reported obstacles, fused.
    obstacles: ObstacleMap,
    faulty: BTreeSet<i32>,
    leader_id: i32,
    formation_seen: bool,
    virtual_leader_m: Option<P2>,
    goal: Option<Goal>,
    plan: Option<Route>,
    plan_seq: i32,
    next_path_utime: i64,
    next_setpoint_utime: i64,
    /// (leader, heading) of the last setpoint on a path: the heading the leader keeps at
    /// the goal.
    path_heading: Option<(i32, f64)>,
    counters: EngineCounters,
}

impl PlannerEngine {
    /// An engine for a validated configuration.
    pub fn new(cfg: PlannerConfig) -> Result<Self> {
        cfg.validate()?;
        let grid = Grid::new(&cfg.grid)?;
        let fusion = FusionConfig {
            position_std_m: cfg.obstacle_position_std_m,
            radius_std_m: cfg.obstacle_radius_std_m,
            gate_sigma: cfg.obstacle_gate_sigma,
        };
        Ok(Self {
            leader_id: cfg.leader_id,
            cfg,
            planner: GridPlanner::new(grid),
            poses: BTreeMap::new(),
            obstacles: ObstacleMap::new(fusion),
            faulty: BTreeSet::new(),
            formation_seen: false,
            virtual_leader_m: None,
            goal: None,
            plan: None,
            plan_seq: 0,
            next_path_utime: 0,
            next_setpoint_utime: 0,
            path_heading: None,
            counters: EngineCounters::default(),
        })
    }

    /// The configuration it runs with.
    pub fn config(&self) -> &PlannerConfig {
        &self.cfg
    }

    /// What the engine has done so far.
    pub fn counters(&self) -> EngineCounters {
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

    /// Robot `id`'s pose (finite, stamped `utime`).
    pub fn observe_pose(
        &mut self,
        id: i32,
        utime: i64,
        position_m: [f64; 3],
        heading_rad: f64,
    ) -> Observation {
        if self.poses.get(&id).is_some_and(|p| utime < p.utime) {
            return Observation::Stale;
        }
        self.poses.insert(
            id,
            RobotPose {
                utime,
                position_m,
                heading_rad,
            },
        );
        if self.faulty.contains(&id) {
            // A faulty robot is a moving obstacle: replan if it covers other cells now.
            self.update_faulty_circle(id);
            return Observation::Taken {
                replan: self.planner.grid().pending_change_count() > 0,
            };
        }
        Observation::Taken {
            replan: id == self.leader_id && self.leader_moved_off_plan(),
        }
    }

    /// One robot's report of one obstacle (finite, radius in range), fused; a changed obstacle
    /// set is published as [`Output::Obstacles`] stamped `now_utime`.
    pub fn observe_obstacle(
        &mut self,
        m: &ObstacleReport,
        now_utime: i64,
        out: &mut Vec<Output>,
    ) -> Observation {
        let circle = match self.obstacles.observe(m) {
            Observed::Stale => return Observation::Stale,
            Observed::Outlier => {
                self.counters.obstacle_outliers += 1;
                return Observation::Taken { replan: false };
            }
            Observed::Estimate(c) => c,
        };
        if !self.apply_circle(u64::from(m.obstacle_id as u32), circle) {
            return Observation::Taken { replan: false };
        }
        out.push(Output::Obstacles(self.obstacles.list(now_utime)));
        Observation::Taken {
            replan: self.planner.grid().pending_change_count() > 0,
        }
    }

    /// The mission goal (finite, tolerance >= 0). A goal off the grid is refused: it cannot be
    /// planned for and must not displace the valid one (a forged goal at (1e6, 1e6) would hold
    /// the team still).
    pub fn observe_goal(&mut self, m: Goal) -> Observation {
        if self.goal.as_ref().is_some_and(|g| m.utime < g.utime) {
            return Observation::Stale;
        }
        let Some(cell) = self
            .planner
            .grid()
            .cell_at(m.position_in_world_m[0], m.position_in_world_m[1])
        else {
            tracing::warn!(
                x_m = m.position_in_world_m[0],
                y_m = m.position_in_world_m[1],
                "goal outside the planner's grid refused"
            );
            return Observation::Refused;
        };
        let changed = self.goal.as_ref().is_none_or(|g| {
            g.position_in_world_m != m.position_in_world_m || g.tolerance_m != m.tolerance_m
        });
        self.goal = Some(m);
        self.planner.set_goal(Some(cell));
        Observation::Taken { replan: changed }
    }

    /// One step at the node's clock `now_utime` after an observation: replans when asked (and
    /// a goal is known), repeats the path when due, and sends the leader's setpoint when due.
    pub fn step(&mut self, now_utime: i64, replan: bool, out: &mut Vec<Output>) {
        if replan && self.goal.is_some() {
            self.replan(now_utime, out);
        } else if self.plan.is_some() && now_utime >= self.next_path_utime {
            self.publish_path(now_utime, out);
        }
        if now_utime >= self.next_setpoint_utime {
            self.publish_setpoint(now_utime, out);
        }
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

    /// Puts `c` in the grid under `key` unless the circle already there is close enough
    /// (see [`crate::fusion::needs_update`]); returns whether the grid took it.
    fn apply_circle(&mut self, key: u64, c: Circle) -> bool {
        let threshold_m = self.cfg.obstacle_update_cells * self.planner.grid().resolution_m();
        let old = self.planner.grid().circle(key).copied();
        if !crate::fusion::needs_update(old.as_ref(), &c, threshold_m) {
            return false;
        }
        if self.planner.grid_mut().upsert_circle(key, c).is_err() {
            self.counters.invalid_circles += 1;
            return false;
        }
        self.counters.map_updates += 1;
        true
    }

    /// A formation state the node accepted (its source followed, in order): the leader, the
    /// virtual leader and which robots are faulty (obstacles for the plan). Returns whether a
    /// replan is needed.
    pub fn observe_formation(&mut self, m: &FormationState) -> bool {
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

    fn replan(&mut self, now: i64, out: &mut Vec<Output>) {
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

    fn publish_path(&mut self, now: i64, out: &mut Vec<Output>) {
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
        out.push(Output::Path(msg));
        self.next_path_utime = now.saturating_add((self.cfg.path_repeat_s * 1e6) as i64);
    }

    fn publish_setpoint(&mut self, now: i64, out: &mut Vec<Output>) {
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
        out.push(Output::Setpoint(sp));
    }
}
