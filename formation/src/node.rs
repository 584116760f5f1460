//! The formation node: LCM messages in, `SHOAL_FORMATION` and follower setpoints out.
//!
//! Subscribes to `SHOAL_POSE_<id>`, `SHOAL_OBSTACLE_<id>`, `SHOAL_OBSTACLES`, `SHOAL_PATH`,
//! `SHOAL_GOAL` and `SHOAL_STATUS_<id>`. Its clock is the largest accepted `utime`
//! (`bus::stamp::MessageClock`); it steps the [`FormationEngine`] every control period of that
//! clock (10 Hz by default) and also right away when a new obstacle, goal or plan arrives,
//! publishing `SHOAL_FORMATION` at every step (10 Hz, and on change) under its `source_id`
//! ([`FormationNode::with_source_id`]; receivers follow one source at a time, `bus::source`).
//!
//! ## Setpoint ownership (exactly one publisher per `SHOAL_SETPOINT_<id>` at a time)
//! - mode FORMING or V (and DONE reached from V): this node publishes the setpoints of **every**
//!   team robot; `leader_id` is -1 and the planner publishes none.
//! - mode LINE (and DONE reached from LINE): the planner publishes `SHOAL_SETPOINT_<leader_id>`;
//!   this node publishes every other team robot's setpoints and never the leader's.
//! - a robot flagged `FAULT_MOTION` is never the leader and gets HOLD from this node.
//!
//! Bad input never panics: undecodable messages, non-finite numbers, channel/robot id
//! mismatches and utimes that are negative or jump more than `max_clock_jump_s` ahead of the
//! clock are counted ([`NodeCounters`]) and ignored; so is a message older than the latest
//! accepted one from the same source (a robot's pose or status, a robot's report of one
//! obstacle, the fused obstacle list, the path, the goal), so a delayed or replayed message
//! never moves a robot back, revives an old plan or confuses the stall detector.

use std::collections::BTreeMap;

use bus::node::{Node, Outbox};
use bus::rejects::InputCounters;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, ObstacleReport, Path, Setpoint};
use nalgebra::Vector2;

use crate::config::FormationConfig;
use crate::engine::{
    Command, DriverReport, FormationEngine, GoalInfo, PlanInfo, PlanStatus, StepOutput,
};
use crate::error::Result;

/// `formation_state_t.source_id` of a node unless told otherwise ([`FormationNode::with_source_id`]):
/// a fixed value keeps a scenario's log the same from run to run. Processes that may share a
/// bus with another formation node (`shoal formation`) draw their own.
pub const DEFAULT_SOURCE_ID: i64 = 1;

/// What the node has done and ignored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCounters {
    /// Messages handled and ignored, by reason.
    pub input: InputCounters,
    /// Steps run.
    pub steps: u64,
}

impl NodeCounters {
    /// Every counter by name, for reports (`counters.json`, `shoal formation --stats-out`).
    pub fn named(&self) -> Vec<(String, u64)> {
        let mut v = self.input.named();
        v.push(("steps".to_string(), self.steps));
        v
    }
}

/// The formation node (see the module docs).
pub struct FormationNode {
    engine: FormationEngine,
    clock: bus::stamp::MessageClock,
    next_tick_utime: i64,
    period_us: i64,
    goal_z_m: f64,
    last_plan_key: Option<(i32, i8, i32)>,
    counters: NodeCounters,
    last_output: Option<StepOutput>,
    /// Latest accepted utime per message source.
    latest: BTreeMap<Source, i64>,
    /// This node's `formation_state_t.source_id`.
    source_id: i64,
}

/// Where a message came from, for ordering (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Source {
    Pose(i32),
    Status(i32),
    /// (reporting robot, obstacle id).
    Report(i32, i32),
    ObstacleList,
    Path,
    Goal,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl FormationNode {
    /// A node with a validated configuration.
    pub fn new(cfg: FormationConfig) -> Result<Self> {
        let period_us = ((cfg.control_period_s * 1e6).round() as i64).max(1);
        let clock = bus::stamp::MessageClock::new(
            (cfg.max_clock_jump_s * 1e6).round() as i64,
            bus::stamp::DEFAULT_RESYNC_AFTER,
        );
        Ok(FormationNode {
            engine: FormationEngine::new(cfg)?,
            clock,
            next_tick_utime: 0,
            period_us,
            goal_z_m: 0.0,
            last_plan_key: None,
            counters: NodeCounters::default(),
            last_output: None,
            latest: BTreeMap::new(),
            source_id: DEFAULT_SOURCE_ID,
        })
    }

    /// Publishes its formation states as `source_id` (receivers follow one source at a time,
    /// see `bus::source`).
    #[must_use]
    pub fn with_source_id(mut self, source_id: i64) -> Self {
        self.source_id = source_id;
        self
    }

    /// Counters of ignored input.
    pub fn counters(&self) -> NodeCounters {
        self.counters
    }

    /// The engine (read-only: metrics, mode).
    pub fn engine(&self) -> &FormationEngine {
        &self.engine
    }

    /// The result of the last step.
    pub fn last_output(&self) -> Option<&StepOutput> {
        self.last_output.as_ref()
    }

    /// The node's clock: the largest accepted utime.
    pub fn clock_utime(&self) -> Option<i64> {
        self.clock.now_utime()
    }

    /// The clock rule of [`bus::stamp::MessageClock`]: a stamp more than `max_clock_jump_s`
    /// ahead of the clock is counted and refused (it never becomes the clock), unless a
    /// persistent, consistent stream of them shows the bus really moved on (a counted resync).
    fn accept_utime(&mut self, utime: i64) -> bool {
        self.counters
            .input
            .accept_stamp(&mut self.clock, utime, "formation")
    }

    /// [`Self::accept_utime`], then: not older than the latest message of `source`.
    fn accept_from(&mut self, source: Source, utime: i64) -> bool {
        if !self.accept_utime(utime) {
            return false;
        }
        // An older utime never moves the clock, so checking the clock first is harmless.
        if self.latest.get(&source).is_some_and(|&t| utime < t) {
            self.counters.input.stale_messages += 1;
            return false;
        }
        self.latest.insert(source, utime);
        true
    }

    /// Handle one message; returns true if it may change the mode (step right away).
    fn ingest(&mut self, channel: &str, data: &[u8]) -> bool {
        if let Some(id) = channels::POSE.robot_id(channel) {
            let Some(m) = self
                .counters
                .input
                .decode_from(&channels::POSE, id, channel, data)
            else {
                return false;
            };
            if !finite(&m.position_in_world_m) || !m.heading_rad.is_finite() {
                self.counters.input.invalid_values += 1;
                return false;
            }
            if self.accept_from(Source::Pose(id), m.utime) {
                let p = Vector2::new(m.position_in_world_m[0], m.position_in_world_m[1]);
                self.engine.observe_pose(id, m.utime, p, m.heading_rad);
            }
            false
        } else if let Some(id) = channels::STATUS.robot_id(channel) {
            let Some(m) = self
                .counters
                .input
                .decode_from(&channels::STATUS, id, channel, data)
            else {
                return false;
            };
            if self.accept_from(Source::Status(id), m.utime) {
                let report = DriverReport::from_status(&m);
                self.engine.observe_status(id, m.utime, report);
            }
            false
        } else if let Some(id) = channels::OBSTACLE.robot_id(channel) {
            let Some(m) = self
                .counters
                .input
                .decode_from(&channels::OBSTACLE, id, channel, data)
            else {
                return false;
            };
            if !self.obstacle_ok(&m)
                || !self.accept_from(Source::Report(id, m.obstacle_id), m.utime)
            {
                return false;
            }
            let c = Vector2::new(m.position_in_world_m[0], m.position_in_world_m[1]);
            self.engine.observe_obstacle(m.obstacle_id, c, m.radius_m)
        } else if channels::OBSTACLES.is(channel) {
            let Some(m) = self.counters.input.decode_on(&channels::OBSTACLES, data) else {
                return false;
            };
            if !self.accept_from(Source::ObstacleList, m.utime) {
                return false;
            }
            let mut any = false;
            for o in &m.obstacles {
                any |= self.ingest_obstacle(o);
            }
            any
        } else if channels::PATH.is(channel) {
            let Some(m) = self.counters.input.decode_on(&channels::PATH, data) else {
                return false;
            };
            let wp_ok = m.waypoints_in_world_m.iter().all(|w| finite(w));
            if !wp_ok || !(0..=5).contains(&m.status) || !finite(&[m.cost_m]) {
                self.counters.input.invalid_values += 1;
                return false;
            }
            if !self.accept_from(Source::Path, m.utime) {
                return false;
            }
            let status = if m.status == Path::OK {
                PlanStatus::Ok
            } else {
                PlanStatus::Waiting(m.status)
            };
            self.engine.observe_path(PlanInfo {
                utime: m.utime,
                robot_id: m.robot_id,
                status,
                waypoints_m: m
                    .waypoints_in_world_m
                    .iter()
                    .map(|w| Vector2::new(w[0], w[1]))
                    .collect(),
            });
            let key = (m.robot_id, m.status, m.plan_seq);
            let changed = self
                .last_plan_key
                .is_none_or(|(r, s, _)| (r, s) != (key.0, key.1));
            self.last_plan_key = Some(key);
            changed
        } else if channels::GOAL.is(channel) {
            let Some(m) = self.counters.input.decode_on(&channels::GOAL, data) else {
                return false;
            };
            // Same rule as the planner's: a finite, non-negative tolerance (0: the default).
            if !(finite(&m.position_in_world_m)
                && m.tolerance_m.is_finite()
                && m.tolerance_m >= 0.0)
            {
                self.counters.input.invalid_values += 1;
                return false;
            }
            if !self.accept_from(Source::Goal, m.utime) {
                return false;
            }
            self.goal_z_m = m.position_in_world_m[2];
            self.engine.observe_goal(GoalInfo {
                position_m: Vector2::new(m.position_in_world_m[0], m.position_in_world_m[1]),
                tolerance_m: m.tolerance_m,
            });
            true
        } else {
            self.counters.input.unknown_channels += 1;
            false
        }
    }

    /// Finite position, radius in 0..=1000 m (else counted as invalid).
    fn obstacle_ok(&mut self, m: &ObstacleReport) -> bool {
        let radius_ok = m.radius_m.is_finite() && (0.0..=1000.0).contains(&m.radius_m);
        let ok = finite(&m.position_in_world_m) && radius_ok;
        if !ok {
            self.counters.input.invalid_values += 1;
        }
        ok
    }

    /// One obstacle of the fused list (the list itself was checked for order already).
    fn ingest_obstacle(&mut self, m: &ObstacleReport) -> bool {
        if !self.obstacle_ok(m) || !self.accept_utime(m.utime) {
            return false;
        }
        let c = Vector2::new(m.position_in_world_m[0], m.position_in_world_m[1]);
        self.engine.observe_obstacle(m.obstacle_id, c, m.radius_m)
    }

    fn step_and_publish(&mut self, now: i64, out: &mut Outbox) {
        let o = self.engine.step(now);
        self.counters.steps += 1;
        let s = &o.snapshot;
        let n = s.ranks.len();
        let state = FormationState {
            utime: s.utime,
            source_id: self.source_id,
            shape: s.shape,
            mode: s.mode.code(),
            leader_id: s.leader_id,
            virtual_leader_in_world_m: [s.virtual_leader_m.x, s.virtual_leader_m.y],
            virtual_leader_heading_rad: s.virtual_leader_heading_rad,
            num_robots: i32::try_from(n).unwrap_or(i32::MAX),
            ranks: s.ranks.clone(),
            targets_in_world_m: s.targets_m.iter().map(|t| [t.x, t.y]).collect(),
            error_m: s.error_m.clone(),
            fault_flags: s.fault_flags.clone(),
            reason: s.reason.replace('\0', " "),
        };
        out.publish(channels::FORMATION.name(), &state);
        // Ownership: the engine never emits a command for the line leader (the planner's).
        for (&id, cmd) in &o.commands {
            if Some(id) == self.engine.real_leader() {
                continue;
            }
            let sp = match *cmd {
                Command::Position {
                    target_m,
                    heading_rad,
                    max_speed_m_s,
                    velocity_m_s,
                } => Setpoint {
                    utime: now,
                    robot_id: id,
                    mode: Setpoint::POSITION,
                    position_in_world_m: [target_m.x, target_m.y, self.goal_z_m],
                    velocity_in_world_m_s: [velocity_m_s.x, velocity_m_s.y, 0.0],
                    heading_rad,
                    max_speed_m_s,
                },
                Command::Hold { at_m } => Setpoint {
                    utime: now,
                    robot_id: id,
                    mode: Setpoint::HOLD,
                    position_in_world_m: [at_m.x, at_m.y, self.goal_z_m],
                    velocity_in_world_m_s: [0.0; 3],
                    heading_rad: 0.0,
                    max_speed_m_s: 0.0,
                },
            };
            let values = [
                sp.position_in_world_m[0],
                sp.position_in_world_m[1],
                sp.position_in_world_m[2],
                sp.heading_rad,
                sp.max_speed_m_s,
            ];
            if !finite(&values) || sp.max_speed_m_s < 0.0 {
                // Cannot happen with finite inputs; never let it reach an actuator anyway.
                tracing::error!(robot = id, "non-finite setpoint suppressed");
                continue;
            }
            out.publish(&channels::SETPOINT.name(id), &sp);
        }
        self.last_output = Some(o);
    }
}

impl Node for FormationNode {
    fn name(&self) -> &str {
        "formation"
    }

    fn named_counters(&self) -> Vec<(String, u64)> {
        self.counters.named()
    }

    fn subscriptions(&self) -> Vec<String> {
        [
            channels::POSE.pattern(),
            channels::OBSTACLE.pattern(),
            channels::OBSTACLES.name(),
            channels::PATH.name(),
            channels::GOAL.name(),
            channels::STATUS.pattern(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn on_message(&mut self, channel: &str, data: &[u8], out: &mut Outbox) {
        self.counters.input.handled += 1;
        let urgent = self.ingest(channel, data);
        let Some(now) = self.clock.now_utime() else {
            return;
        };
        let due = now >= self.next_tick_utime;
        if due || urgent {
            self.step_and_publish(now, out);
        }
        if due {
            self.next_tick_utime = (now / self.period_us + 1) * self.period_us;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::shoal::{Goal, ObstacleList, Pose, RobotStatus};
    use lcm_types::Message;

    #[test]
    fn garbage_is_counted_not_fatal() {
        let mut n = FormationNode::new(FormationConfig::default()).unwrap();
        let mut out = Outbox::new();
        n.on_message(&channels::POSE.name(1), b"\x00\x01garbage", &mut out);
        let bad = Pose {
            robot_id: 1,
            position_in_world_m: [f64::NAN, 0.0, 0.0],
            ..Pose::default()
        };
        n.on_message(&channels::POSE.name(1), &bad.encode().unwrap(), &mut out);
        let wrong_id = Pose {
            robot_id: 2,
            ..Pose::default()
        };
        n.on_message(
            &channels::POSE.name(1),
            &wrong_id.encode().unwrap(),
            &mut out,
        );
        n.on_message("SOMETHING_ELSE", b"", &mut out);
        let c = n.counters();
        assert_eq!(
            (
                c.input.decode_errors,
                c.input.invalid_values,
                c.input.id_mismatches,
                c.input.unknown_channels
            ),
            (1, 1, 1, 1)
        );
        assert!(out.is_empty());
        assert_eq!(n.clock_utime(), None);
    }

    #[test]
    fn older_messages_from_the_same_source_are_counted_and_ignored() {
        let mut n = FormationNode::new(FormationConfig::default()).unwrap();
        let mut out = Outbox::new();
        let pose = |utime, x| Pose {
            utime,
            robot_id: 0,
            position_in_world_m: [x, 0.0, -1.0],
            ..Pose::default()
        };
        let path = |utime, seq| Path {
            utime,
            robot_id: 0,
            status: Path::NO_PATH,
            plan_seq: seq,
            ..Path::default()
        };
        let report = |utime, robot_id| ObstacleReport {
            utime,
            robot_id,
            obstacle_id: 3,
            position_in_world_m: [5.0, 0.0],
            radius_m: 0.5,
        };
        let list = |utime| ObstacleList {
            utime,
            ..ObstacleList::default()
        };
        let goal = |utime| Goal {
            utime,
            tolerance_m: 0.3,
            ..Goal::default()
        };
        let status = |utime| RobotStatus {
            utime,
            robot_id: 0,
            ..RobotStatus::default()
        };
        let mut feed = |channel: &str, bytes: Vec<u8>| n.on_message(channel, &bytes, &mut out);
        for t in [2_000_000, 1_000_000] {
            feed(&channels::POSE.name(0), pose(t, 1.0).encode().unwrap());
            feed(&channels::STATUS.name(0), status(t).encode().unwrap());
            feed(&channels::OBSTACLE.name(0), report(t, 0).encode().unwrap());
            feed(channels::OBSTACLES.name(), list(t).encode().unwrap());
            feed(channels::PATH.name(), path(t, 1).encode().unwrap());
            feed(channels::GOAL.name(), goal(t).encode().unwrap());
        }
        // Another robot's older report of the same obstacle is a different source.
        feed(
            &channels::OBSTACLE.name(1),
            report(1_000_000, 1).encode().unwrap(),
        );
        // Equal utimes (duplicates) are taken.
        feed(
            &channels::POSE.name(0),
            pose(2_000_000, 1.0).encode().unwrap(),
        );
        let c = n.counters();
        assert_eq!(c.input.stale_messages, 6);
        assert_eq!(
            (
                c.input.bad_utimes,
                c.input.invalid_values,
                c.input.decode_errors
            ),
            (0, 0, 0)
        );
        assert_eq!(n.clock_utime(), Some(2_000_000));
    }
}
