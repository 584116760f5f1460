//! Formation quality metrics: errors per sample and running RMS / max.
//!
//! - V / triangle mode: distance from each robot to its target, and the bearing error (the
//!   robot's bearing from the virtual leader minus the slot's bearing `theta + alpha`).
//! - Line mode: spacing error along the predecessor's track (arc length behind the predecessor
//!   minus the desired spacing) and cross-track error (distance to the leader's track).

use nalgebra::Vector2;

use crate::breadcrumbs::Trail;
use crate::geometry::{slot_target, wrap_angle, Slot};

/// Running RMS and maximum (of absolute values) of a stream of samples. NaNs are skipped.
///
/// ```
/// use formation::metrics::RunningStats;
/// let mut s = RunningStats::default();
/// for x in [3.0, -4.0, f64::NAN] { s.push(x); }
/// assert_eq!(s.count(), 2);
/// assert!((s.rms() - 12.5_f64.sqrt()).abs() < 1e-12);
/// assert_eq!(s.max_abs(), 4.0);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningStats {
    count: u64,
    sum_sq: f64,
    max_abs: f64,
    last: f64,
}

impl RunningStats {
    /// Add one sample (ignored when not finite).
    pub fn push(&mut self, x: f64) {
        if !x.is_finite() {
            return;
        }
        self.count += 1;
        self.sum_sq += x * x;
        self.max_abs = self.max_abs.max(x.abs());
        self.last = x;
    }
    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.count
    }
    /// Root mean square (0 with no samples).
    pub fn rms(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.sum_sq / self.count as f64).sqrt()
        }
    }
    /// Largest absolute sample (0 with no samples).
    pub fn max_abs(&self) -> f64 {
        self.max_abs
    }
    /// The most recent sample (0 with no samples).
    pub fn last(&self) -> f64 {
        self.last
    }
}

/// Error of one robot in V / triangle mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VError {
    /// Distance to the slot's target, m.
    pub distance_m: f64,
    /// Robot's bearing from the virtual leader minus the slot's bearing, rad (0 for a slot at the leader).
    pub bearing_rad: f64,
}

/// The V-mode error of a robot at `position_m` assigned `slot`, for a leader at `vl_m` heading `alpha_rad`.
///
/// ```
/// use formation::geometry::Slot;
/// use formation::metrics::v_error;
/// use nalgebra::Vector2;
/// let slot = Slot { distance_m: 1.0, angle_rad: 0.0 };
/// let e = v_error(&Vector2::zeros(), 0.0, &slot, &Vector2::new(0.0, 1.0));
/// assert!((e.distance_m - 2f64.sqrt()).abs() < 1e-12);
/// assert!((e.bearing_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
/// ```
pub fn v_error(
    vl_m: &Vector2<f64>,
    alpha_rad: f64,
    slot: &Slot,
    position_m: &Vector2<f64>,
) -> VError {
    let target = slot_target(vl_m, slot, alpha_rad);
    let rel = position_m - vl_m;
    let bearing_rad = if slot.distance_m > 0.0 && rel.norm() > 0.0 {
        wrap_angle(rel.y.atan2(rel.x) - (slot.angle_rad + alpha_rad))
    } else {
        0.0
    };
    VError {
        distance_m: (position_m - target).norm(),
        bearing_rad,
    }
}

/// Error of one follower in line mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineError {
    /// Arc length behind the predecessor along its trail, minus the desired spacing, m
    /// (positive = lagging).
    pub spacing_m: f64,
    /// Distance to the leader's track, m.
    pub cross_track_m: f64,
}

/// The line-mode error of a follower at `position_m` behind a predecessor at `predecessor_m`
/// (whose trail is `predecessor_trail`), with `leader_track_m` the leader's track or path.
pub fn line_error(
    position_m: &Vector2<f64>,
    predecessor_m: &Vector2<f64>,
    predecessor_trail: &Trail,
    spacing_m: f64,
    leader_track_m: &[Vector2<f64>],
) -> Option<LineError> {
    let pr = predecessor_trail.project(predecessor_m, position_m)?;
    let cross = crate::polyline::closest_point(leader_track_m, position_m)
        .map(|c| c.distance_m)
        .unwrap_or(pr.cross_track_m);
    Some(LineError {
        spacing_m: pr.arc_behind_head_m - spacing_m,
        cross_track_m: cross,
    })
}

/// Running statistics of the errors of one robot.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RobotMetrics {
    /// V-mode distance to target, m.
    pub v_distance_m: RunningStats,
    /// V-mode bearing error, rad.
    pub v_bearing_rad: RunningStats,
    /// Line-mode along-track spacing error, m.
    pub line_spacing_m: RunningStats,
    /// Line-mode cross-track error, m.
    pub line_cross_track_m: RunningStats,
}

impl RobotMetrics {
    /// Add a V-mode sample.
    pub fn push_v(&mut self, e: &VError) {
        self.v_distance_m.push(e.distance_m);
        self.v_bearing_rad.push(e.bearing_rad);
    }
    /// Add a line-mode sample.
    pub fn push_line(&mut self, e: &LineError) {
        self.line_spacing_m.push(e.spacing_m);
        self.line_cross_track_m.push(e.cross_track_m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_error_on_a_straight_trail() {
        let mut trail = Trail::new(0.1, 20.0);
        for k in 0..=50 {
            trail.record(Vector2::new(k as f64 * 0.1, 0.0));
        }
        let head = Vector2::new(5.0, 0.0);
        let leader_track = [Vector2::new(0.0, 0.0), Vector2::new(5.0, 0.0)];
        let e = line_error(&Vector2::new(3.5, 0.2), &head, &trail, 1.0, &leader_track).unwrap();
        assert!((e.spacing_m - 0.5).abs() < 1e-9);
        assert!((e.cross_track_m - 0.2).abs() < 1e-9);
        let empty = Trail::new(0.1, 20.0);
        assert!(line_error(&Vector2::zeros(), &head, &empty, 1.0, &leader_track).is_none());
    }
}
