//! The short-range obstacle link (Bluetooth on hardware).

use crate::error::DeviceError;
use nalgebra::Vector2;

/// One obstacle report from the feed: a circle in the world's horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleReading {
    /// Time the obstacle was sensed, microseconds.
    pub utime: i64,
    /// Identity as given by the feed, stable across reports of the same obstacle.
    pub obstacle_id: i32,
    /// Centre in the world frame (x east, y north), m.
    pub position_in_world_m: Vector2<f64>,
    /// Radius, m.
    pub radius_m: f64,
}

impl ObstacleReading {
    /// True when position and radius are finite and the radius is non-negative.
    pub fn is_valid(&self) -> bool {
        self.position_in_world_m.iter().all(|v| v.is_finite())
            && self.radius_m.is_finite()
            && self.radius_m >= 0.0
    }
}

/// Polls obstacle reports.
pub trait ObstacleFeed {
    /// What can go wrong, classified by [`DeviceError::kind`].
    type Error: DeviceError;

    /// All reports sensed at or before `now_utime` not returned before (possibly none).
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>, Self::Error>;
}

impl<T: ObstacleFeed + ?Sized> ObstacleFeed for Box<T> {
    type Error = T::Error;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>, Self::Error> {
        (**self).poll_reports(now_utime)
    }
}

impl<T: ObstacleFeed + ?Sized> ObstacleFeed for &mut T {
    type Error = T::Error;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>, Self::Error> {
        (**self).poll_reports(now_utime)
    }
}
