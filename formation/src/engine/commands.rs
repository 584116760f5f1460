//! Targets, separation-filtered commands, metrics and the published snapshot.

use std::collections::BTreeMap;

use nalgebra::Vector2;

use super::{Command, FormationEngine, Snapshot};
use crate::faults::{FAULT_HEARTBEAT, FAULT_MOTION, FAULT_PROPULSION};
use crate::geometry::slot_target;
use crate::metrics::{line_error, v_error};
use crate::mode::Mode;
use crate::route::route_around;
use crate::separation::{limit_to_clearance, Disk};

impl FormationEngine {
    /// Formation targets (before separation filters) and commands (after).
    pub(super) fn compute_commands(
        &mut self,
    ) -> (BTreeMap<i32, Vector2<f64>>, BTreeMap<i32, Command>) {
        let mut targets = BTreeMap::new();
        let mut commands = BTreeMap::new();
        let Some(ranks) = self.ranks.clone() else {
            return (targets, commands);
        };
        let positions = self.positions();
        let leader = self.real_leader();
        let alpha = self.heading.heading_rad();
        let spacing = self.cfg.line_spacing_m;
        let line_like = leader.is_some();
        if line_like && self.mode() == Mode::Line {
            self.release
                .update(&ranks, &positions, self.cfg.mode.release_distance_m);
        }
        // Desired formation targets, and whether the robot must hold.
        let mut desired: BTreeMap<i32, (Option<Vector2<f64>>, f64)> = BTreeMap::new();
        for (k, &id) in ranks.healthy().iter().enumerate() {
            let Some(me) = positions.get(&id) else {
                continue;
            };
            if line_like {
                if Some(id) == leader {
                    targets.insert(id, *me);
                    continue;
                }
                let pred = ranks.predecessor_of(id);
                let pt = pred.and_then(|p| {
                    let pr = self.robots.get(&p)?;
                    let t = pr.trail.point_behind(&pr.position_m, spacing)?;
                    let d = pr.position_m - t;
                    let h = if d.norm() > 1e-6 {
                        d.y.atan2(d.x)
                    } else {
                        pr.heading_rad
                    };
                    Some((t, h))
                });
                let released = self.release.is_released(id);
                match pt {
                    Some((t, h)) => {
                        targets.insert(id, t);
                        desired.insert(id, (released.then_some(t), h));
                    }
                    None => {
                        targets.insert(id, *me);
                        desired.insert(
                            id,
                            (None, self.robots.get(&id).map_or(0.0, |r| r.heading_rad)),
                        );
                    }
                }
            } else if let Some(s) = self.slots.get(k) {
                let t = slot_target(&self.vl_m, s, alpha);
                targets.insert(id, t);
                desired.insert(id, (Some(t), alpha));
            } else {
                targets.insert(id, *me);
                desired.insert(id, (None, alpha));
            }
        }
        // Static disks: stopped robots and obstacles.
        let sep = self.cfg.min_separation_m;
        let mut disks: Vec<Disk> = ranks
            .faulty()
            .iter()
            .filter_map(|id| positions.get(id))
            .map(|p| Disk {
                center_m: *p,
                radius_m: sep,
            })
            .collect();
        disks.extend(self.obstacles.values().map(|o| Disk {
            center_m: o.center_m,
            radius_m: o.radius_m.max(0.0) + 0.5 * sep,
        }));
        let rank_of: BTreeMap<i32, usize> = ranks
            .healthy()
            .iter()
            .enumerate()
            .map(|(k, &id)| (id, k))
            .collect();
        for (&id, &(want, heading)) in &desired {
            let Some(me) = positions.get(&id).copied() else {
                continue;
            };
            let Some(want) = want else {
                let at = *self.holds.entry(id).or_insert(me);
                commands.insert(id, Command::Hold { at_m: at });
                continue;
            };
            // Priority by rank: a robot stops for the robots ahead of it in the ranks (and any
            // outside them) and steers round those behind it, as static disks at their
            // present positions; they stop for it in turn. Giving way to everyone, robots
            // started within the separation of each other held for good, each waiting on one
            // that waited on it (generated mission 76). The drivers' safety layers keep every
            // pair apart either way.
            let my_rank = rank_of.get(&id);
            let waits_on_me = |o: &i32| matches!((rank_of.get(o), my_rank), (Some(theirs), Some(mine)) if theirs > mine);
            let mut around = disks.clone();
            around.extend(
                positions
                    .iter()
                    .filter(|(o, _)| **o != id && waits_on_me(o))
                    .map(|(_, p)| Disk {
                        center_m: *p,
                        // Already closer than the separation: the disk through this robot,
                        // so the way round slides along it and never leads closer.
                        radius_m: sep.min((p - me).norm()),
                    }),
            );
            let via = route_around(&me, &want, &around);
            let others = positions
                .iter()
                .filter(|(o, _)| **o != id && !waits_on_me(o))
                .map(|(_, p)| *p);
            let sp = limit_to_clearance(&me, &via, others, sep);
            if (sp - me).norm() < 1e-9 && (want - me).norm() > self.cfg.faults.target_tolerance_m {
                // Blocked by a neighbour: hold until the way clears.
                let at = *self.holds.entry(id).or_insert(me);
                commands.insert(id, Command::Hold { at_m: at });
                continue;
            }
            self.holds.remove(&id);
            let travel = sp - me;
            let heading_rad = if travel.norm() > 0.5 {
                travel.y.atan2(travel.x)
            } else {
                heading
            };
            commands.insert(
                id,
                Command::Position {
                    target_m: sp,
                    heading_rad,
                    max_speed_m_s: self.cfg.follower_max_speed_m_s,
                    velocity_m_s: Vector2::zeros(),
                },
            );
        }
        for &id in ranks.faulty() {
            let me = positions.get(&id).copied().unwrap_or_else(Vector2::zeros);
            let at = *self.holds.entry(id).or_insert(me);
            targets.insert(id, at);
            commands.insert(id, Command::Hold { at_m: at });
        }
        (targets, commands)
    }

    pub(super) fn record_metrics(&mut self, targets: &BTreeMap<i32, Vector2<f64>>) {
        let Some(ranks) = self.ranks.clone() else {
            return;
        };
        let mode = self.mode();
        let alpha = self.heading.heading_rad();
        let leader_track = self
            .real_leader()
            .and_then(|l| self.robots.get(&l))
            .map(|r| self.leader_track.polyline_from(&r.position_m))
            .unwrap_or_default();
        for (k, &id) in ranks.healthy().iter().enumerate() {
            let Some(me) = self.robots.get(&id).map(|r| r.position_m) else {
                continue;
            };
            let m = self.metrics.entry(id).or_default();
            match mode {
                Mode::V if !self.vl_paused => {
                    if let Some(s) = self.slots.get(k) {
                        m.push_v(&v_error(&self.vl_m, alpha, s, &me));
                    }
                }
                Mode::Line if self.release.is_released(id) && targets.contains_key(&id) => {
                    if let Some(pred) = ranks.predecessor_of(id).and_then(|p| self.robots.get(&p)) {
                        if let Some(e) = line_error(
                            &me,
                            &pred.position_m,
                            &pred.trail,
                            self.cfg.line_spacing_m,
                            &leader_track,
                        ) {
                            m.push_line(&e);
                        }
                    }
                }
                _ => {}
            }
        }
    }

    pub(super) fn snapshot(&self, now: i64, targets: &BTreeMap<i32, Vector2<f64>>) -> Snapshot {
        let ranks: Vec<i32> = self
            .ranks
            .as_ref()
            .map(|r| r.all().collect())
            .unwrap_or_default();
        let leader = self.real_leader();
        let (vl, vh) = match leader.and_then(|l| self.robots.get(&l)) {
            Some(r) => (r.position_m, r.heading_rad),
            None => (self.vl_m, self.heading.heading_rad()),
        };
        let mut t = Vec::with_capacity(ranks.len());
        let mut e = Vec::with_capacity(ranks.len());
        let mut f = Vec::with_capacity(ranks.len());
        for id in &ranks {
            let pos = self
                .robots
                .get(id)
                .map_or_else(Vector2::zeros, |r| r.position_m);
            let tgt = targets.get(id).copied().unwrap_or(pos);
            t.push(tgt);
            e.push((tgt - pos).norm());
            let mut flags = 0;
            if let Some(r) = self.robots.get(id) {
                if r.motion.is_faulty() {
                    flags |= FAULT_MOTION;
                }
                if r.heartbeat.is_lost() {
                    flags |= FAULT_HEARTBEAT;
                }
                if r.propulsion_out {
                    flags |= FAULT_PROPULSION;
                }
            }
            f.push(flags);
        }
        Snapshot {
            utime: now,
            shape: self.cfg.shape.code(),
            mode: self.mode(),
            leader_id: leader.unwrap_or(-1),
            virtual_leader_m: vl,
            virtual_leader_heading_rad: vh,
            ranks,
            targets_m: t,
            error_m: e,
            fault_flags: f,
            reason: self.reason.clone(),
        }
    }
}
