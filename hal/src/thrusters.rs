//! The four vectored thrusters.

use crate::error::DeviceError;

/// Number of thrusters on a SUR.
pub const NUM_THRUSTERS: usize = 4;

/// Sets the thrust of all four thrusters at once.
///
/// Thrust is along each thruster's own axis (as pointed by its two servos), in newtons,
/// negative = reverse. Callers (the robot driver, `driver::RobotDriver`) only ever pass finite values
/// inside [`crate::geometry::Geometry::max_thrust_n`]; an implementation must still refuse
/// (error kind [`crate::ErrorKind::OutOfRange`]) or clamp anything else, never forward it.
pub trait Thrusters {
    /// What can go wrong, classified by [`DeviceError::kind`].
    type Error: DeviceError;

    /// Commands all four thrusts atomically, N.
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<(), Self::Error>;
}

/// Optional ability: thrusters that report what they actually produce.
pub trait ThrusterFeedback {
    /// What can go wrong, classified by [`DeviceError::kind`].
    type Error: DeviceError;

    /// The latest measurement.
    fn read_feedback(&mut self) -> Result<ThrusterMeasurement, Self::Error>;
}

/// Measured thrust and motor current of each thruster.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ThrusterMeasurement {
    /// Measurement time, microseconds.
    pub utime: i64,
    /// Measured thrust along each thruster's axis, N.
    pub thrust_n: [f64; NUM_THRUSTERS],
    /// Motor current, A.
    pub current_a: [f64; NUM_THRUSTERS],
}

impl<T: Thrusters + ?Sized> Thrusters for Box<T> {
    type Error = T::Error;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<(), Self::Error> {
        (**self).set_thrusts_n(thrust_n)
    }
}

impl<T: Thrusters + ?Sized> Thrusters for &mut T {
    type Error = T::Error;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<(), Self::Error> {
        (**self).set_thrusts_n(thrust_n)
    }
}
