//! Fault evaluation at each step: excuses, motion and heartbeat monitors, rank shifts.

use nalgebra::Vector2;

use super::{Command, DriverReport, FormationEngine, PlanStatus};
use crate::faults::{Duty, Excuse, HeartbeatEvent};
use crate::mode::Mode;

impl FormationEngine {
    pub(super) fn leader_excuse(&self, now: i64, leader: i32) -> Option<Excuse> {
        let pos = self.robots.get(&leader)?.position_m;
        if let Some(g) = self.goal {
            if (pos - g.position_m).norm() <= g.tolerance_m {
                return Some(Excuse::AtGoal);
            }
        }
        match &self.path {
            Some(p) if p.robot_id == leader && p.status == PlanStatus::Ok => {
                let timeout_us = (self.cfg.path_timeout_s * 1e6) as i64;
                if now.saturating_sub(p.utime) > timeout_us {
                    Some(Excuse::PlannerWaiting)
                } else {
                    None
                }
            }
            _ => Some(Excuse::PlannerWaiting),
        }
    }

    pub(super) fn evaluate_faults(&mut self, now: i64) {
        let mode = self.mode();
        let leader = self.real_leader();
        let leader_excuse = leader.and_then(|l| self.leader_excuse(now, l));
        let mode_excuse = match mode {
            Mode::Forming => Some(Excuse::Forming),
            Mode::Done => Some(Excuse::Done),
            _ => None,
        };
        let healthy: Vec<i32> = self
            .ranks
            .as_ref()
            .map(|r| r.healthy().to_vec())
            .unwrap_or_default();
        let all: Vec<i32> = self
            .ranks
            .as_ref()
            .map(|r| r.all().collect())
            .unwrap_or_default();
        let faults = self.cfg.faults;
        let mut newly_faulty = Vec::new();
        let mut recovered = Vec::new();
        let rejoin_us = (faults.rejoin_after_s * 1e6) as i64;
        // Never take out the last healthy robot: it is all the team has left.
        let mut remaining = healthy.len();
        for &id in &all {
            // A follower sent somewhere is judged against its formation target, not the
            // setpoint: the separation filters can pin the setpoint beside a stuck robot
            // (a detour point around a pillar) while the slot it should reach moves on.
            let commanded = match self.last_commands.get(&id) {
                Some(Command::Position { .. }) => self.last_targets.get(&id).copied(),
                Some(c) => Some(c.target_m()),
                None => None,
            };
            let Some(r) = self.robots.get_mut(&id) else {
                continue;
            };
            match r.heartbeat.evaluate(now, &faults) {
                Some(HeartbeatEvent::Lost) => {
                    self.reason = format!("robot {id}: heartbeat lost");
                    tracing::warn!(robot = id, "heartbeat lost");
                }
                Some(HeartbeatEvent::Restored) => {
                    self.reason = format!("robot {id}: heartbeat restored");
                }
                None => {}
            }
            let report = if r.heartbeat.is_lost() {
                DriverReport::Unknown
            } else {
                r.report
            };
            if !healthy.contains(&id) {
                // Taken out: back once its own driver has vouched for it long enough.
                r.driving_since_utime = match report {
                    DriverReport::Driving => r.driving_since_utime.or(Some(now)),
                    _ => None,
                };
                if rejoin_us > 0
                    && r.driving_since_utime
                        .is_some_and(|t| now.saturating_sub(t) >= rejoin_us)
                {
                    recovered.push(id);
                }
                continue;
            }
            if report == DriverReport::PropulsionFault && remaining > 1 {
                r.motion.declare_faulty(now);
                r.propulsion_out = true;
                newly_faulty.push(id);
                remaining -= 1;
                continue;
            }
            let duty = if Some(id) == leader {
                Duty::Leader {
                    excuse: mode_excuse.or(leader_excuse),
                }
            } else {
                Duty::Follower {
                    commanded_target_m: commanded.unwrap_or(r.position_m),
                    excuse: mode_excuse,
                }
            };
            if r.motion.evaluate(now, &duty, &faults) {
                // A stall alone is "no progress", not a fault, while the robot's own driver
                // vouches for its propulsion (the model-based propulsion watch sees a dead
                // robot in about a second); it takes a robot out only when that word is
                // missing (no status, heartbeat lost) or says the robot cannot drive.
                if report == DriverReport::Driving || remaining <= 1 {
                    r.motion.forgive();
                    self.no_progress += 1;
                    self.reason = format!("robot {id}: no progress");
                    tracing::info!(robot = id, "no progress (its driver vouches for it)");
                } else {
                    newly_faulty.push(id);
                    remaining -= 1;
                }
            }
        }
        for id in recovered {
            let Some(ranks) = self.ranks.as_mut() else {
                break;
            };
            if !ranks.rejoin(id) {
                continue;
            }
            let rank = ranks.rank_of(id).unwrap_or(0);
            self.holds.remove(&id);
            if let Some(r) = self.robots.get_mut(&id) {
                r.propulsion_out = false;
                r.driving_since_utime = None;
                r.motion = crate::faults::MotionMonitor::default();
                r.motion.grant_grace();
            }
            self.reason = format!("robot {id} recovered: rejoins as follower {rank}");
            tracing::info!(
                robot = id,
                rank,
                "recovered: rejoins at the end of the ranks"
            );
        }
        for id in newly_faulty {
            let was_leader = Some(id) == leader;
            let Some(ranks) = self.ranks.as_mut() else {
                break;
            };
            ranks.mark_faulty(id);
            let pos = self
                .robots
                .get(&id)
                .map_or_else(Vector2::zeros, |r| r.position_m);
            self.holds.insert(id, pos);
            let propulsion = self.robots.get(&id).is_some_and(|r| r.propulsion_out);
            let new_leader = ranks.healthy().first().copied();
            if was_leader {
                let what = if propulsion {
                    "propulsion fault"
                } else {
                    "stopped"
                };
                self.reason = match new_leader {
                    Some(n) => format!("leader {id} {what}: {n} leads"),
                    None => format!("leader {id} {what}: no robot left"),
                };
                if let Some(n) = new_leader {
                    self.leader_track.seed([pos]);
                    if let Some(r) = self.robots.get_mut(&n) {
                        r.motion.grant_grace();
                    }
                    self.holds.remove(&n);
                }
            } else {
                let what = if propulsion {
                    "propulsion fault"
                } else {
                    "stopped"
                };
                self.reason = format!("robot {id} {what}: chain re-linked");
            }
            // Whoever is behind the stopped robot now follows the robot ahead of it, already
            // moving: no new ordered release is needed.
            self.release.release_all();
            tracing::warn!(robot = id, was_leader, "motion fault");
        }
    }
}
