//! The inertial unit (and, as an optional ability, a depth sensor).

use crate::error::DeviceError;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// One IMU sample. Frames: world x east, y north, z up; body x forward, y left, z up.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuReading {
    /// Sample time, microseconds (sim, log or robot clock).
    pub utime: i64,
    /// Orientation body -> world.
    pub orientation_body_to_world: UnitQuaternion<f64>,
    /// Angular rate in the body frame, rad/s.
    pub angular_rate_in_body_rad_s: Vector3<f64>,
    /// Linear acceleration in the body frame with gravity removed, m/s^2.
    pub linear_accel_in_body_m_s2: Vector3<f64>,
    /// The IMU's own (drifting) position estimate in the world frame, m.
    pub position_in_world_m: Vector3<f64>,
    /// Covariance of `position_in_world_m`, m^2.
    pub position_cov_m2: Matrix3<f64>,
    /// Self-assessed quality, 0 (unusable) to 1 (nominal).
    pub quality: f32,
}

impl Default for ImuReading {
    fn default() -> Self {
        Self {
            utime: 0,
            orientation_body_to_world: UnitQuaternion::identity(),
            angular_rate_in_body_rad_s: Vector3::zeros(),
            linear_accel_in_body_m_s2: Vector3::zeros(),
            position_in_world_m: Vector3::zeros(),
            position_cov_m2: Matrix3::zeros(),
            quality: 1.0,
        }
    }
}

impl ImuReading {
    /// True when every number is finite and quality is within 0..=1.
    pub fn is_finite(&self) -> bool {
        let q = self.orientation_body_to_world.coords;
        q.iter().all(|v| v.is_finite())
            && self
                .angular_rate_in_body_rad_s
                .iter()
                .all(|v| v.is_finite())
            && self.linear_accel_in_body_m_s2.iter().all(|v| v.is_finite())
            && self.position_in_world_m.iter().all(|v| v.is_finite())
            && self.position_cov_m2.iter().all(|v| v.is_finite())
            && self.quality.is_finite()
            && (0.0..=1.0).contains(&self.quality)
    }
}

/// Reads IMU samples.
pub trait Imu {
    /// What can go wrong, classified by [`DeviceError::kind`].
    type Error: DeviceError;

    /// The newest sample taken at or before `now_utime` that has not been returned yet,
    /// or `None` if there is none. A live backend ignores `now_utime` beyond that; a replay
    /// backend uses it to pick which recorded samples are due.
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>, Self::Error>;
}

/// Optional ability: a pressure depth sensor.
pub trait DepthSensor {
    /// What can go wrong, classified by [`DeviceError::kind`].
    type Error: DeviceError;

    /// Depth below the surface, m (positive down; world z = -depth).
    fn read_depth_m(&mut self) -> Result<f64, Self::Error>;
}

impl<T: Imu + ?Sized> Imu for Box<T> {
    type Error = T::Error;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>, Self::Error> {
        (**self).read_sample(now_utime)
    }
}

impl<T: Imu + ?Sized> Imu for &mut T {
    type Error = T::Error;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>, Self::Error> {
        (**self).read_sample(now_utime)
    }
}
