//! The formation node driven by encoded messages, with point robots moved by the decoded
//! setpoints and a scripted planner for the line leader.
#![allow(dead_code)]

use std::collections::BTreeMap;

use bus::node::{Node, Outbox};
use formation::config::FormationConfig;
use formation::engine::PROPULSION_WATCH_COUNTER;
use formation::node::FormationNode;
use formation::polyline;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, Goal, ObstacleReport, Path, Pose, RobotStatus, Setpoint};
use lcm_types::Message;
use nalgebra::Vector2;

const S: i64 = 1_000_000;

pub struct MsgSim {
    pub node: FormationNode,
    pub out: Outbox,
    pub now_us: i64,
    pub pos: BTreeMap<i32, Vector2<f64>>,
    pub dead: Vec<i32>,
    pub silent: Vec<i32>,
    /// Statuses carry the driver's propulsion-watch counter (as hal's driver does); without
    /// it a status says nothing of the robot's propulsion.
    pub watched: bool,
    /// Fault flags each robot's statuses report (`robot_status_t.FAULT_*`).
    pub status_flags: BTreeMap<i32, i32>,
    pub state: Option<FormationState>,
    pub states: Vec<FormationState>,
    pub setpoints: BTreeMap<i32, Setpoint>,
    /// Setpoint channels published at each step (by robot id), with the step's utime.
    pub setpoint_log: Vec<(i64, i32, i8)>,
    pub leader_path: Vec<Vector2<f64>>,
    pub plan_status: i8,
    pub plan_seq: i32,
    pub planner_speed_m_s: f64,
    pub min_pair_m: f64,
    pub goal: Vector2<f64>,
    pub at_goal_at_path_end: bool,
}

impl MsgSim {
    pub fn new(cfg: FormationConfig, start: &[(i32, (f64, f64))]) -> Self {
        MsgSim {
            node: FormationNode::new(cfg).unwrap(),
            out: Outbox::new(),
            now_us: 10 * S,
            pos: start
                .iter()
                .map(|&(id, (x, y))| (id, Vector2::new(x, y)))
                .collect(),
            dead: vec![],
            silent: vec![],
            watched: false,
            status_flags: BTreeMap::new(),
            state: None,
            states: vec![],
            setpoints: BTreeMap::new(),
            setpoint_log: vec![],
            leader_path: vec![],
            plan_status: Path::OK,
            plan_seq: 0,
            planner_speed_m_s: 0.2,
            min_pair_m: f64::INFINITY,
            goal: Vector2::zeros(),
            at_goal_at_path_end: false,
        }
    }

    pub fn send<T: Message>(&mut self, channel: &str, msg: &T) {
        let bytes = msg.encode().unwrap();
        self.send_raw(channel, &bytes);
    }

    pub fn send_raw(&mut self, channel: &str, bytes: &[u8]) {
        self.node.on_message(channel, bytes, &mut self.out);
        for (ch, data) in self.out.drain() {
            if ch == channels::FORMATION.name() {
                let s = FormationState::decode(&data).unwrap();
                self.state = Some(s.clone());
                self.states.push(s);
            } else if let Some(id) = ch.strip_prefix(channels::SETPOINT.prefix()) {
                let id: i32 = id.parse().unwrap();
                let sp = Setpoint::decode(&data).unwrap();
                assert_eq!(sp.robot_id, id);
                self.setpoint_log.push((sp.utime, id, sp.mode));
                self.setpoints.insert(id, sp);
            } else {
                panic!("unexpected channel {ch}");
            }
        }
    }

    pub fn goal(&mut self, x: f64, y: f64, tol: f64) {
        self.goal = Vector2::new(x, y);
        let g = Goal {
            utime: self.now_us,
            position_in_world_m: [x, y, -1.0],
            tolerance_m: tol,
        };
        self.send(channels::GOAL.name(), &g);
    }

    pub fn obstacle(&mut self, reporter: i32, id: i32, x: f64, y: f64, r: f64) {
        let o = ObstacleReport {
            utime: self.now_us,
            robot_id: reporter,
            obstacle_id: id,
            position_in_world_m: [x, y],
            radius_m: r,
        };
        self.send(&channels::OBSTACLE.name(reporter), &o);
    }

    pub fn leader(&self) -> Option<i32> {
        self.state
            .as_ref()
            .filter(|s| s.mode == FormationState::MODE_LINE || s.mode == FormationState::MODE_DONE)
            .map(|s| s.leader_id)
            .filter(|&l| l >= 0)
    }

    pub fn publish_plan(&mut self) {
        let Some(l) = self.leader() else { return };
        let Some(p) = self.pos.get(&l).copied() else {
            return;
        };
        if self.at_goal_at_path_end
            && self
                .leader_path
                .last()
                .is_some_and(|e| (e - p).norm() < 0.05)
        {
            self.plan_status = Path::AT_GOAL;
        }
        let mut wp = vec![p];
        if self.plan_status == Path::OK && self.leader_path.len() >= 2 {
            let cp = polyline::closest_point(&self.leader_path, &p).unwrap();
            wp.extend(polyline::sub_polyline(
                &self.leader_path,
                cp.arc_m,
                polyline::length(&self.leader_path),
            ));
        }
        self.plan_seq += 1;
        let m = Path {
            utime: self.now_us,
            robot_id: l,
            status: self.plan_status,
            plan_seq: self.plan_seq,
            cost_m: 0.0,
            expansions: 0,
            num_waypoints: wp.len() as i32,
            waypoints_in_world_m: wp.iter().map(|w| [w.x, w.y]).collect(),
        };
        self.send(channels::PATH.name(), &m);
    }

    pub fn tick(&mut self) {
        self.now_us += S / 20;
        let dt = 0.05;
        let leader = self.leader();
        let ids: Vec<i32> = self.pos.keys().copied().collect();
        for id in ids {
            if self.dead.contains(&id) {
                continue;
            }
            let p = self.pos[&id];
            let next = if Some(id) == leader {
                if self.plan_status == Path::OK && self.leader_path.len() >= 2 {
                    polyline::advance_along(&self.leader_path, &p, self.planner_speed_m_s * dt)
                } else {
                    p
                }
            } else {
                match self.setpoints.get(&id) {
                    Some(sp) if sp.mode == Setpoint::POSITION => {
                        let t = Vector2::new(sp.position_in_world_m[0], sp.position_in_world_m[1]);
                        polyline::move_toward(&p, &t, sp.max_speed_m_s * dt)
                    }
                    _ => p,
                }
            };
            self.pos.insert(id, next);
        }
        let all: Vec<_> = self.pos.values().copied().collect();
        for i in 0..all.len() {
            for j in (i + 1)..all.len() {
                self.min_pair_m = self.min_pair_m.min((all[i] - all[j]).norm());
            }
        }
        let poses: Vec<(i32, Vector2<f64>)> = self.pos.iter().map(|(&i, &p)| (i, p)).collect();
        for (id, p) in poses {
            let m = Pose {
                utime: self.now_us,
                robot_id: id,
                position_in_world_m: [p.x, p.y, -1.0],
                ..Pose::default()
            };
            self.send(&channels::POSE.name(id), &m);
        }
        if self.now_us % (S / 5) == 0 {
            let ids: Vec<i32> = self
                .pos
                .keys()
                .copied()
                .filter(|i| !self.silent.contains(i))
                .collect();
            for id in ids {
                let (names, values) = if self.watched {
                    (vec![PROPULSION_WATCH_COUNTER.to_string()], vec![0])
                } else {
                    (vec![], vec![])
                };
                let m = RobotStatus {
                    utime: self.now_us,
                    robot_id: id,
                    fault_flags: self.status_flags.get(&id).copied().unwrap_or(0),
                    num_counters: names.len() as i32,
                    counter_names: names,
                    counter_values: values,
                    ..RobotStatus::default()
                };
                self.send(&channels::STATUS.name(id), &m);
            }
        }
        if self.now_us % S == 0 || self.leader() != leader {
            self.publish_plan();
        }
    }

    pub fn run_s(&mut self, s: f64) {
        for _ in 0..(s * 20.0).round() as i64 {
            self.tick();
        }
    }

    pub fn run_until(&mut self, s: f64, mut pred: impl FnMut(&MsgSim) -> bool) -> bool {
        for _ in 0..(s * 20.0).round() as i64 {
            self.tick();
            if pred(self) {
                return true;
            }
        }
        false
    }

    pub fn st(&self) -> &FormationState {
        self.state.as_ref().expect("no formation state yet")
    }

    pub fn flags_of(&self, id: i32) -> i32 {
        let s = self.st();
        s.ranks
            .iter()
            .position(|&r| r == id)
            .map_or(0, |k| s.fault_flags[k])
    }

    /// First state utime at which robot `id` has `flag`.
    pub fn first_flag_utime(&self, id: i32, flag: i32) -> Option<i64> {
        self.states.iter().find_map(|s| {
            let k = s.ranks.iter().position(|&r| r == id)?;
            (s.fault_flags[k] & flag != 0).then_some(s.utime)
        })
    }
}
