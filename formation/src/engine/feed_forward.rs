//! Velocity feed-forward of the follower commands: each robot's formation target moves (a V
//! slot with the virtual leader and its turns, a trail point with the predecessor), and the
//! controller tracks a moving target without lag only when it is told the target's velocity
//! (`setpoint_t.velocity_in_world_m_s` in POSITION mode, `v_d = v_ff + k_p e`).
//!
//! The velocity is the target's own displacement per step, low-pass filtered over
//! [`TIME_CONSTANT_S`] (a trail point advances crumb by crumb), capped at the follower speed
//! limit. It restarts from zero where the target jumps (a mode switch, a rank shift: faster
//! than twice the speed limit is a jump, not motion), and it is sent only while the setpoint
//! is the formation target itself: a detour point or a clearance-limited setpoint gets none.

use std::collections::BTreeMap;

use nalgebra::Vector2;

use super::{Command, FormationEngine};
use crate::mode::Mode;

/// Low-pass time constant of the target velocity, s.
pub const TIME_CONSTANT_S: f64 = 0.2;

/// One robot's formation target over time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TargetTrack {
    position_m: Vector2<f64>,
    velocity_m_s: Vector2<f64>,
    mode: Mode,
}

impl FormationEngine {
    /// Tracks the targets of this step and fills the feed-forward of the Position commands.
    pub(super) fn feed_forward(
        &mut self,
        dt_s: f64,
        targets: &BTreeMap<i32, Vector2<f64>>,
        commands: &mut BTreeMap<i32, Command>,
    ) {
        let mode = self.mode();
        let max = self.cfg.follower_max_speed_m_s;
        let mut tracks = BTreeMap::new();
        for (&id, &t) in targets {
            let v = match self.target_tracks.get(&id) {
                Some(p) if dt_s > 0.0 && p.mode == mode => {
                    let raw = (t - p.position_m) / dt_s;
                    if raw.norm() > 2.0 * max {
                        Vector2::zeros()
                    } else {
                        let a = dt_s / (TIME_CONSTANT_S + dt_s);
                        p.velocity_m_s + (raw - p.velocity_m_s) * a
                    }
                }
                _ => Vector2::zeros(),
            };
            tracks.insert(
                id,
                TargetTrack {
                    position_m: t,
                    velocity_m_s: v,
                    mode,
                },
            );
        }
        self.target_tracks = tracks;
        for (id, cmd) in commands.iter_mut() {
            if let Command::Position {
                target_m,
                velocity_m_s,
                ..
            } = cmd
            {
                *velocity_m_s = match self.target_tracks.get(id) {
                    Some(t) if (*target_m - t.position_m).norm() < 1e-9 => {
                        let v = t.velocity_m_s;
                        if v.norm() > max {
                            v * (max / v.norm())
                        } else {
                            v
                        }
                    }
                    _ => Vector2::zeros(),
                };
            }
        }
    }
}
