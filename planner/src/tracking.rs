//! The leader's POSITION setpoint on its path, with velocity feed-forward.
//!
//! The robot's controller (hal, POSITION mode) computes `v_d = v_ff + k_p (p_sp − p)`
//! (`k_p` = 2.5 1/s), capped at the setpoint's `max_speed_m_s`. [`follow`] gives it
//!
//! - `p_sp` = the point `lead_m` ahead of the leader's projection on the path (its closest
//!   point), clamped to the goal: a carrot, 1 m ahead by default (`lookahead_m`);
//! - `v_ff` = the cruise speed along the chord from the projection to the carrot (which turns
//!   into a corner before the projection reaches it), slowed by corners within
//!   [`CORNER_PREVIEW_M`] (times the cosine of the heading change, at least
//!   [`CORNER_MIN_SPEED_FRACTION`]) and linearly over the last `slow_down_m` of the path, zero
//!   at the goal;
//! - the heading: along the path at `p_sp`.
//!
//! Why a 1 m carrot and not a target at the projection: measured on 100 generated missions
//! (`shoal eval --generated 100`, 2026-12-19), a target 5 cm ahead with feed-forward along the
//! current segment made the leader overshoot every grid corner on the outside, into the
//! drivers' safety margins around the pillars it was passing (79 % of missions succeeded), and a
//! 0.3 m carrot with the chord feed-forward was no better; the 1 m carrot with the chord
//! feed-forward succeeds as often as the carrot alone (85-86 %). Cutting a corner by the carrot
//! is bounded by the planner's inflation, and the safety layer keeps the hull off the pillar.
//!
//! ```
//! use planner::tracking::follow;
//! let path = [[0.0, 0.0], [10.0, 0.0]];
//! let t = follow(&path, [2.0, 0.1], 0.3, 1.0, 1.0).unwrap();
//! assert_eq!(t.position_m, [3.0, 0.0]);
//! assert!((t.velocity_m_s[0] - 0.3).abs() < 1e-12 && t.velocity_m_s[1].abs() < 1e-12);
//! let end = follow(&path, [10.0, 0.0], 0.3, 1.0, 1.0).unwrap();
//! assert_eq!(end.velocity_m_s, [0.0, 0.0]);
//! ```

use crate::path_choice::length_m;
use crate::polyline::{self, P2};

/// Where the setpoint aims and how fast the path moves there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Position target, m.
    pub position_m: P2,
    /// Feed-forward velocity (the path's own velocity at the projection), m/s.
    pub velocity_m_s: P2,
    /// Heading along the path at the target, rad.
    pub heading_rad: f64,
}

/// Corners slow the feed-forward down to at least this fraction of the cruise speed.
pub const CORNER_MIN_SPEED_FRACTION: f64 = 0.3;
/// How far ahead of the projection a corner slows the feed-forward, m.
pub const CORNER_PREVIEW_M: f64 = 1.0;

/// The setpoint for a robot at `p` on the polyline `pts` (see the module docs). `None` for
/// an empty polyline.
pub fn follow(pts: &[P2], p: P2, cruise_m_s: f64, slow_down_m: f64, lead_m: f64) -> Option<Target> {
    let (_, s0) = polyline::closest(pts, p)?;
    let total = length_m(pts);
    let remaining = (total - s0).max(0.0);
    let (target, heading_rad) = polyline::point_at(pts, s0 + lead_m)?;
    // Direction: the chord from the projection to the target (it turns into a corner before
    // the projection reaches it, instead of overshooting along the current segment).
    let (proj, tangent_rad) = polyline::point_at(pts, s0)?;
    let chord = [target[0] - proj[0], target[1] - proj[1]];
    let chord_len = chord[0].hypot(chord[1]);
    let dir = if chord_len > 1e-9 {
        [chord[0] / chord_len, chord[1] / chord_len]
    } else {
        [tangent_rad.cos(), tangent_rad.sin()]
    };
    // Corners ahead slow it down: the heading change over the next metre, as its cosine.
    let (_, ahead_rad) = polyline::point_at(pts, s0 + CORNER_PREVIEW_M)?;
    let d = ahead_rad - tangent_rad;
    let turn = d.sin().atan2(d.cos()).abs();
    let corner = turn.cos().clamp(CORNER_MIN_SPEED_FRACTION, 1.0);
    let speed = if slow_down_m > 0.0 {
        cruise_m_s * (remaining / slow_down_m).min(1.0)
    } else {
        cruise_m_s
    };
    let speed = if remaining > 0.0 { speed * corner } else { 0.0 };
    Some(Target {
        position_m: target,
        velocity_m_s: [speed * dir[0], speed * dir[1]],
        heading_rad,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feed_forward_follows_the_chord_to_the_carrot_and_slows_for_corners() {
        // East 6 m, then north.
        let path = [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0]];
        // On a straight stretch far from the corner: east at cruise, carrot 1 m ahead.
        let t = follow(&path, [1.0, -0.2], 0.3, 1.0, 1.0).unwrap();
        assert!((t.velocity_m_s[0] - 0.3).abs() < 1e-12 && t.velocity_m_s[1].abs() < 1e-12);
        assert_eq!(t.position_m, [2.0, 0.0]);
        // 0.5 m before the corner: the carrot is round it, the chord points north-east, and
        // the right-angle turn within a metre slows it to the floor fraction.
        let t = follow(&path, [5.5, 0.0], 0.3, 1.0, 1.0).unwrap();
        let speed = t.velocity_m_s[0].hypot(t.velocity_m_s[1]);
        assert!(
            (speed - 0.3 * CORNER_MIN_SPEED_FRACTION).abs() < 1e-9,
            "{speed}"
        );
        assert!(
            t.velocity_m_s[0] > 0.0 && t.velocity_m_s[1] > 0.0,
            "{:?}",
            t.velocity_m_s
        );
        assert_eq!(t.position_m, [6.0, 0.5]);
        // Past the corner, on the northern leg: north at cruise again.
        let t = follow(&path, [6.2, 2.0], 0.3, 1.0, 1.0).unwrap();
        assert!(t.velocity_m_s[0].abs() < 1e-12 && (t.velocity_m_s[1] - 0.3).abs() < 1e-12);
    }

    #[test]
    fn slows_down_to_zero_at_the_goal() {
        let path = [[0.0, 0.0], [10.0, 0.0]];
        let speed = |x: f64| follow(&path, [x, 0.0], 0.3, 1.0, 1.0).unwrap().velocity_m_s[0];
        assert!((speed(5.0) - 0.3).abs() < 1e-12);
        assert!((speed(9.0) - 0.3).abs() < 1e-12);
        assert!((speed(9.5) - 0.15).abs() < 1e-12);
        assert!((speed(9.9) - 0.03).abs() < 1e-12);
        assert_eq!(speed(10.0), 0.0);
        assert_eq!(speed(12.0), 0.0);
        let t = follow(&path, [9.99, 0.0], 0.3, 1.0, 1.0).unwrap();
        assert_eq!(t.position_m, [10.0, 0.0], "target clamped to the goal");
        assert!(follow(&[], [0.0, 0.0], 0.3, 1.0, 1.0).is_none());
        // A one-point path: hold there.
        let t = follow(&[[1.0, 1.0]], [0.0, 0.0], 0.3, 1.0, 1.0).unwrap();
        assert_eq!((t.position_m, t.velocity_m_s), ([1.0, 1.0], [0.0, 0.0]));
    }
}
