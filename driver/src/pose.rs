//! Pose estimate from IMU samples: position from the IMU's own estimate, velocity by
//! low-pass-filtered differencing of that position, heading from the orientation, yaw rate
//! from the body rate rotated into the world.
//!
//! Kept deliberately simple; a lab with a better navigation filter replaces this module's
//! output before the controller (see docs/hal.md).
//!
//! ```
//! use hal::imu::ImuReading;
//! use driver::pose::PoseFilter;
//! use nalgebra::Vector3;
//! let mut f = PoseFilter::new(0.2);
//! for i in 0..200 {
//!     let t = i as f64 * 0.02;
//!     let s = ImuReading { utime: (t * 1e6) as i64, position_in_world_m: Vector3::new(0.1 * t, 0.0, 0.0), ..Default::default() };
//!     f.update(&s);
//! }
//! let pose = f.estimate().unwrap();
//! assert!((pose.velocity_in_world_m_s.x - 0.1).abs() < 1e-6);
//! ```

use crate::control::PoseEstimate;
use hal::imu::ImuReading;
use nalgebra::Vector3;

/// Samples further apart than this restart the velocity estimate, s.
const MAX_GAP_S: f64 = 1.0;

/// Turns IMU samples into a [`PoseEstimate`].
#[derive(Debug, Clone)]
pub struct PoseFilter {
    velocity_time_constant_s: f64,
    last: Option<PoseEstimate>,
    position_std_m: f64,
    ignored: u64,
}

/// What [`PoseFilter::update`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleUse {
    /// Taken: the estimate now comes from this sample.
    Used,
    /// Not newer than the previous sample.
    Stale,
    /// Holds NaN or infinity (or a quality outside 0..=1).
    NonFinite,
}

impl PoseFilter {
    /// `velocity_time_constant_s`: time constant of the first-order low-pass on the
    /// differenced velocity (default in the driver: 0.2 s). Non-positive values mean no
    /// filtering.
    pub fn new(velocity_time_constant_s: f64) -> Self {
        Self {
            velocity_time_constant_s: if velocity_time_constant_s.is_finite() {
                velocity_time_constant_s.max(0.0)
            } else {
                0.0
            },
            last: None,
            position_std_m: 0.0,
            ignored: 0,
        }
    }

    /// Feeds one sample.
    pub fn update(&mut self, s: &ImuReading) -> SampleUse {
        if !s.is_finite() {
            self.ignored += 1;
            return SampleUse::NonFinite;
        }
        let (_, _, heading_rad) = s.orientation_body_to_world.euler_angles();
        let rate_in_world = s.orientation_body_to_world * s.angular_rate_in_body_rad_s;
        let velocity = match &self.last {
            Some(prev) => {
                if s.utime <= prev.utime {
                    self.ignored += 1;
                    return SampleUse::Stale;
                }
                let dt = (s.utime - prev.utime) as f64 * 1e-6;
                let raw = (s.position_in_world_m - prev.position_in_world_m) / dt;
                if dt > MAX_GAP_S {
                    raw
                } else {
                    let alpha = dt / (self.velocity_time_constant_s + dt);
                    prev.velocity_in_world_m_s + (raw - prev.velocity_in_world_m_s) * alpha
                }
            }
            None => Vector3::zeros(),
        };
        let cov = &s.position_cov_m2;
        self.position_std_m = (0.5 * (cov[(0, 0)] + cov[(1, 1)])).max(0.0).sqrt();
        self.last = Some(PoseEstimate {
            utime: s.utime,
            position_in_world_m: s.position_in_world_m,
            velocity_in_world_m_s: velocity,
            heading_rad,
            yaw_rate_rad_s: rate_in_world.z,
        });
        SampleUse::Used
    }

    /// The latest estimate, `None` before the first usable sample.
    pub fn estimate(&self) -> Option<PoseEstimate> {
        self.last
    }

    /// Standard deviation of the horizontal position, m: `sqrt((σxx² + σyy²) / 2)`.
    pub fn position_std_m(&self) -> f64 {
        self.position_std_m
    }

    /// Samples ignored (stale or non-finite).
    pub fn ignored(&self) -> u64 {
        self.ignored
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn heading_and_yaw_rate_from_orientation() {
        let mut f = PoseFilter::new(0.2);
        let s = ImuReading {
            utime: 10,
            orientation_body_to_world: UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0),
            angular_rate_in_body_rad_s: Vector3::new(0.0, 0.0, 0.3),
            ..Default::default()
        };
        assert_eq!(f.update(&s), SampleUse::Used);
        let p = f.estimate().unwrap();
        assert!((p.heading_rad - 1.0).abs() < 1e-12);
        assert!((p.yaw_rate_rad_s - 0.3).abs() < 1e-12);
    }

    #[test]
    fn stale_and_bad_samples_are_ignored() {
        let mut f = PoseFilter::new(0.2);
        let good = ImuReading {
            utime: 100,
            ..Default::default()
        };
        f.update(&good);
        assert_eq!(f.update(&good), SampleUse::Stale);
        let mut bad = good.clone();
        bad.utime = 200;
        bad.position_in_world_m.x = f64::NAN;
        assert_eq!(f.update(&bad), SampleUse::NonFinite);
        assert_eq!(f.ignored(), 2);
        assert!(f.estimate().unwrap().is_finite());
    }
}
