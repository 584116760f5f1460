//! The planner node: poses, obstacles, goal and formation state in; `SHOAL_PATH`,
//! `SHOAL_OBSTACLES` and the leader's setpoints out. The planning is the
//! [`PlannerEngine`]'s (see [`crate::engine`]); the node is its bus intake.
//!
//! - Subscribes to `SHOAL_POSE_<id>`, `SHOAL_OBSTACLE_<id>`, `SHOAL_GOAL`, `SHOAL_FORMATION`.
//! - Publishes what the engine produced, in order: `SHOAL_PATH` on every replan that replaces
//!   the path and every `path_repeat_s`, `SHOAL_OBSTACLES` when the fused obstacle set changes,
//!   and `SHOAL_SETPOINT_<leader>` every `setpoint_period_s`.
//! - Time is the largest accepted message `utime` ([`bus::stamp::MessageClock`]: a stamp more
//!   than `max_clock_jump_s` ahead is refused); nothing reads the wall clock.
//! - One formation node is followed at a time ([`bus::source::SourceLatch`]).
//! - Garbage (undecodable bytes, NaN or infinite values, negative or huge radii, goals off the
//!   grid, channel/id mismatches, utimes far ahead) is counted in [`NodeCounters`] and ignored;
//!   so is a message older than the latest accepted one from the same source (a robot's pose, a
//!   robot's report of one obstacle, the formation state, the goal): a delayed or replayed
//!   message never moves the leader back or brings back an old leader, goal or obstacle
//!   position.

use bus::node::{Node, Outbox};
use bus::rejects::InputCounters;
use lcm_types::channels;

use crate::config::PlannerConfig;
use crate::engine::{EngineCounters, Observation, Output, PlannerEngine};
use crate::grid::Grid;
use crate::Result;

/// What the node has done and ignored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCounters {
    /// Messages handled and ignored, by reason (a circle the grid refused counts as an
    /// invalid value).
    pub input: InputCounters,
    /// What the engine did with what it was given.
    pub engine: EngineCounters,
}

impl NodeCounters {
    /// Every counter by name, for reports (`counters.json`, `shoal planner --stats-out`).
    pub fn named(&self) -> Vec<(String, u64)> {
        let e = &self.engine;
        let mut v = self.input.named();
        v.push(("replans".to_string(), e.replans));
        v.push(("expansions".to_string(), e.expansions));
        v.push(("obstacle_outliers".to_string(), e.obstacle_outliers));
        v.push(("map_updates".to_string(), e.map_updates));
        v.push(("paths_kept".to_string(), e.paths_kept));
        v.push(("paths_replaced".to_string(), e.paths_replaced));
        v.push(("path_flips".to_string(), e.path_flips));
        v
    }
}

/// The planner node (see the module docs): the bus intake in front of a [`PlannerEngine`].
pub struct PlannerNode {
    engine: PlannerEngine,
    formation_utime: Option<i64>,
    /// The formation node followed (`bus::source`).
    formation_source: bus::source::SourceLatch,
    clock: bus::stamp::MessageClock,
    /// Messages handled and ignored, by reason.
    input: InputCounters,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl PlannerNode {
    /// A node for a validated configuration.
    pub fn new(cfg: PlannerConfig) -> Result<Self> {
        let clock = bus::stamp::MessageClock::new(
            (cfg.max_clock_jump_s * 1e6).round() as i64,
            bus::stamp::DEFAULT_RESYNC_AFTER,
        );
        Ok(Self {
            engine: PlannerEngine::new(cfg)?,
            formation_utime: None,
            formation_source: bus::source::SourceLatch::default(),
            clock,
            input: InputCounters::default(),
        })
    }

    /// The node's and the engine's counters so far; circles the grid refused are counted
    /// as invalid values.
    pub fn counters(&self) -> NodeCounters {
        let engine = self.engine.counters();
        let mut input = self.input;
        input.invalid_values += engine.invalid_circles;
        NodeCounters { input, engine }
    }

    /// The robot currently planned for (-1: the virtual leader).
    pub fn leader_id(&self) -> i32 {
        self.engine.leader_id()
    }

    /// The grid with every known obstacle.
    pub fn grid(&self) -> &Grid {
        self.engine.grid()
    }

    /// The engine behind the node.
    pub fn engine(&self) -> &PlannerEngine {
        &self.engine
    }

    /// The clock rule of [`bus::stamp::MessageClock`]: a stamp more than `max_clock_jump_s`
    /// ahead of the clock is counted and refused (it never becomes the clock), unless a
    /// persistent, consistent stream of them shows the bus really moved on (a counted resync).
    fn accept_utime(&mut self, utime: i64) -> bool {
        self.input.accept_stamp(&mut self.clock, utime, "planner")
    }

    /// Counts what the engine made of an accepted message; returns whether to replan.
    fn taken(&mut self, o: Observation) -> bool {
        match o {
            Observation::Stale => {
                self.input.stale_messages += 1;
                false
            }
            Observation::Refused => {
                self.input.invalid_values += 1;
                false
            }
            Observation::Taken { replan } => replan,
        }
    }

    /// Checks one message and hands it to the engine; returns whether a replan is needed.
    fn ingest(&mut self, channel: &str, data: &[u8], out: &mut Vec<Output>) -> bool {
        if let Some(id) = channels::POSE.robot_id(channel) {
            let Some(m) = self.input.decode_from(&channels::POSE, id, channel, data) else {
                return false;
            };
            if !finite(&m.position_in_world_m) || !finite(&[m.heading_rad]) {
                self.input.invalid_values += 1;
                return false;
            }
            // (An older utime never moves the clock, so the clock check may come first.)
            if !self.accept_utime(m.utime) {
                return false;
            }
            let o = self
                .engine
                .observe_pose(id, m.utime, m.position_in_world_m, m.heading_rad);
            return self.taken(o);
        }
        if let Some(id) = channels::OBSTACLE.robot_id(channel) {
            let Some(m) = self
                .input
                .decode_from(&channels::OBSTACLE, id, channel, data)
            else {
                return false;
            };
            let r = m.radius_m;
            if !(finite(&m.position_in_world_m)
                && r.is_finite()
                && r >= 0.0
                && r <= self.engine.config().max_obstacle_radius_m)
            {
                self.input.invalid_values += 1;
                return false;
            }
            if !self.accept_utime(m.utime) {
                return false;
            }
            let now = self.clock.now_utime().unwrap_or(0);
            let o = self.engine.observe_obstacle(&m, now, out);
            return self.taken(o);
        }
        if channels::GOAL.is(channel) {
            let Some(m) = self.input.decode_on(&channels::GOAL, data) else {
                return false;
            };
            if !(finite(&m.position_in_world_m)
                && m.tolerance_m.is_finite()
                && m.tolerance_m >= 0.0)
            {
                self.input.invalid_values += 1;
                return false;
            }
            if !self.accept_utime(m.utime) {
                return false;
            }
            let o = self.engine.observe_goal(m);
            return self.taken(o);
        }
        if channels::FORMATION.is(channel) {
            let Some(m) = self.input.decode_on(&channels::FORMATION, data) else {
                return false;
            };
            if !finite(&m.virtual_leader_in_world_m) || m.ranks.len() != m.fault_flags.len() {
                self.input.invalid_values += 1;
                return false;
            }
            let followed = self.formation_source.followed();
            if !self.input.accept_source(
                &mut self.formation_source,
                m.source_id,
                self.clock.now_utime(),
                channels::FORMATION.name(),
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
                self.input.stale_messages += 1;
                return false;
            }
            self.formation_utime = Some(m.utime);
            return self.engine.observe_formation(&m);
        }
        self.input.unknown_channels += 1;
        false
    }
}

impl Node for PlannerNode {
    fn name(&self) -> &str {
        "planner"
    }

    fn named_counters(&self) -> Vec<(String, u64)> {
        self.counters().named()
    }

    fn subscriptions(&self) -> Vec<String> {
        [
            channels::POSE.pattern(),
            channels::OBSTACLE.pattern(),
            channels::GOAL.name(),
            channels::FORMATION.name(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn on_message(&mut self, channel: &str, data: &[u8], out: &mut Outbox) {
        self.input.handled += 1;
        let mut outputs = Vec::new();
        let replan = self.ingest(channel, data, &mut outputs);
        if let Some(now) = self.clock.now_utime() {
            self.engine.step(now, replan, &mut outputs);
        }
        for o in outputs {
            // (`publish` counts what it cannot send itself.)
            let _ = match o {
                Output::Path(m) => out.publish(channels::PATH.name(), &m),
                Output::Obstacles(m) => out.publish(channels::OBSTACLES.name(), &m),
                Output::Setpoint(m) => out.publish(&channels::SETPOINT.name(m.robot_id), &m),
            };
        }
    }
}
