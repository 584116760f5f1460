//! A point-robot kinematic simulation around the formation engine, for black-box tests.
//!
//! Robots are points that move straight toward their commanded position at no more than the
//! commanded speed limit. In line mode the leader is driven by a scripted "planner": it follows
//! a fixed path at the planner speed. Poses are fed at 20 Hz, the engine is stepped at 10 Hz.
#![allow(dead_code)]

pub mod msg_sim;

use std::collections::BTreeMap;

use formation::config::FormationConfig;
use formation::engine::{
    Command, DriverReport, FormationEngine, GoalInfo, PlanInfo, PlanStatus, StepOutput,
};
use formation::mode::Mode;
use formation::polyline;
use nalgebra::Vector2;

pub const POSE_PERIOD_US: i64 = 50_000;
pub const TICK_PERIOD_US: i64 = 100_000;

pub struct Sim {
    pub engine: FormationEngine,
    pub pos: BTreeMap<i32, Vector2<f64>>,
    /// Robots whose propulsion has failed (they stop where they are).
    pub dead: Vec<i32>,
    /// Robots that stop sending status messages.
    pub silent: Vec<i32>,
    /// What each robot's statuses say of its driver (default: nothing, as from a driver
    /// without a propulsion watch; the motion test is then the only detector).
    pub reports: BTreeMap<i32, DriverReport>,
    pub now_us: i64,
    /// The planner's path for the leader in line mode (from wherever the leader is).
    pub leader_path: Vec<Vector2<f64>>,
    pub planner_speed_m_s: f64,
    pub last: Option<StepOutput>,
    pub commands: BTreeMap<i32, Command>,
    /// Smallest distance between any two robots seen so far, and when.
    pub min_pair_m: f64,
    pub min_pair_at_us: i64,
    pub history: Vec<StepOutput>,
    /// Positions at every tick.
    pub tracks: BTreeMap<i32, Vec<Vector2<f64>>>,
    /// Status of the path the scripted planner publishes.
    pub plan_status: PlanStatus,
    /// Path published for the virtual leader while there is no real leader.
    pub vl_path: Vec<Vector2<f64>>,
    /// Speed limit of the simulated followers (below the commanded one, e.g. a weak robot).
    pub speed_cap_m_s: f64,
}

impl Sim {
    pub fn new(cfg: FormationConfig, start: &[(i32, (f64, f64))]) -> Self {
        Sim {
            engine: FormationEngine::new(cfg).expect("valid config"),
            pos: start
                .iter()
                .map(|&(id, (x, y))| (id, Vector2::new(x, y)))
                .collect(),
            dead: Vec::new(),
            silent: Vec::new(),
            reports: BTreeMap::new(),
            now_us: 1_000_000,
            leader_path: Vec::new(),
            planner_speed_m_s: 0.2,
            last: None,
            commands: BTreeMap::new(),
            min_pair_m: f64::INFINITY,
            min_pair_at_us: 0,
            history: Vec::new(),
            tracks: BTreeMap::new(),
            plan_status: PlanStatus::Ok,
            vl_path: Vec::new(),
            speed_cap_m_s: f64::INFINITY,
        }
    }

    pub fn goal(&mut self, x: f64, y: f64, tolerance_m: f64) {
        self.engine.observe_goal(GoalInfo {
            position_m: Vector2::new(x, y),
            tolerance_m,
        });
    }

    pub fn leader(&self) -> Option<i32> {
        self.engine.real_leader()
    }

    pub fn mode(&self) -> Mode {
        self.engine.mode()
    }

    fn publish_plan(&mut self) {
        let Some(leader) = self.leader() else {
            if self.vl_path.len() >= 2 {
                self.engine.observe_path(PlanInfo {
                    utime: self.now_us,
                    robot_id: -1,
                    status: PlanStatus::Ok,
                    waypoints_m: self.vl_path.clone(),
                });
            }
            return;
        };
        if self.leader_path.len() < 2 {
            return;
        }
        let Some(p) = self.pos.get(&leader) else {
            return;
        };
        // The planner plans from the leader's position: join it to the path's closest point.
        let cp = polyline::closest_point(&self.leader_path, p).expect("path");
        let rest = polyline::sub_polyline(
            &self.leader_path,
            cp.arc_m,
            polyline::length(&self.leader_path),
        );
        let mut wp = vec![*p];
        wp.extend(rest);
        self.engine.observe_path(PlanInfo {
            utime: self.now_us,
            robot_id: leader,
            status: self.plan_status,
            waypoints_m: wp,
        });
    }

    /// Advance one pose period (and one engine step every other period).
    pub fn tick(&mut self) {
        self.now_us += POSE_PERIOD_US;
        let dt = POSE_PERIOD_US as f64 * 1e-6;
        let leader = self.leader();
        let ids: Vec<i32> = self.pos.keys().copied().collect();
        for id in ids {
            if self.dead.contains(&id) {
                continue;
            }
            let p = self.pos[&id];
            let next = if Some(id) == leader {
                if self.plan_status == PlanStatus::Ok && self.leader_path.len() >= 2 {
                    polyline::advance_along(&self.leader_path, &p, self.planner_speed_m_s * dt)
                } else {
                    p
                }
            } else {
                match self.commands.get(&id) {
                    Some(Command::Position {
                        target_m,
                        max_speed_m_s,
                        ..
                    }) => polyline::move_toward(
                        &p,
                        target_m,
                        max_speed_m_s.min(self.speed_cap_m_s) * dt,
                    ),
                    Some(Command::Hold { at_m }) => polyline::move_toward(&p, at_m, 0.4 * dt),
                    None => p,
                }
            };
            self.pos.insert(id, next);
        }
        // Collision bookkeeping.
        let all: Vec<_> = self.pos.values().copied().collect();
        for i in 0..all.len() {
            for j in (i + 1)..all.len() {
                let d = (all[i] - all[j]).norm();
                if d < self.min_pair_m {
                    self.min_pair_m = d;
                    self.min_pair_at_us = self.now_us;
                }
            }
        }
        for (&id, p) in &self.pos {
            self.engine.observe_pose(id, self.now_us, *p, 0.0);
        }
        if self.now_us % 200_000 == 0 {
            for &id in self.pos.keys() {
                if !self.silent.contains(&id) {
                    let report = self.reports.get(&id).copied().unwrap_or_default();
                    self.engine.observe_status(id, self.now_us, report);
                }
            }
        }
        if self.now_us % 1_000_000 == 0 {
            self.publish_plan();
        }
        if self.now_us % TICK_PERIOD_US == 0 {
            let was_line = self.leader().is_some();
            let out = self.engine.step(self.now_us);
            if !was_line && self.leader().is_some() {
                self.publish_plan(); // the planner reacts to the new leader at once
            }
            self.commands = out.commands.clone();
            for (&id, p) in &self.pos {
                self.tracks.entry(id).or_default().push(*p);
            }
            self.last = Some(out.clone());
            self.history.push(out);
        }
    }

    pub fn run_s(&mut self, seconds: f64) {
        let n = (seconds * 1e6 / POSE_PERIOD_US as f64).round() as i64;
        for _ in 0..n {
            self.tick();
        }
    }

    /// Run until `pred` holds (checked after every tick) or `seconds` elapse; returns whether it held.
    pub fn run_until(&mut self, seconds: f64, mut pred: impl FnMut(&Sim) -> bool) -> bool {
        let n = (seconds * 1e6 / POSE_PERIOD_US as f64).round() as i64;
        for _ in 0..n {
            self.tick();
            if pred(self) {
                return true;
            }
        }
        false
    }
}

/// Robots placed exactly on the slots of `cfg.shape` around `vl` heading `alpha`.
pub fn on_slots(cfg: &FormationConfig, vl: (f64, f64), alpha: f64) -> Vec<(i32, (f64, f64))> {
    let slots = cfg.shape.slots().expect("shape");
    let t = formation::geometry::formation_targets(&Vector2::new(vl.0, vl.1), &slots, alpha);
    cfg.robot_ids
        .iter()
        .zip(t)
        .map(|(&id, p)| (id, (p.x, p.y)))
        .collect()
}
