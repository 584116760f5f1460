//! The eight thruster-pointing servos.

use crate::error::DeviceError;

/// Number of servos: two per thruster. Servo `2k` is thruster `k`'s azimuth,
/// servo `2k + 1` its elevation (see `servo_command_t.lcm` and [`crate::geometry`]).
pub const NUM_SERVOS: usize = 8;

/// Sets all eight servo angles at once.
///
/// Angles in radians, relative to each servo's zero as defined in [`crate::geometry`].
/// Callers only pass finite angles within the servo limits; an implementation must still
/// refuse ([`crate::ErrorKind::OutOfRange`]) or clamp anything else.
pub trait Servos {
    /// What can go wrong, classified by [`DeviceError::kind`].
    type Error: DeviceError;

    /// Commands all eight angles atomically, rad.
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<(), Self::Error>;
}

impl<T: Servos + ?Sized> Servos for Box<T> {
    type Error = T::Error;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<(), Self::Error> {
        (**self).set_angles_rad(angle_rad)
    }
}

impl<T: Servos + ?Sized> Servos for &mut T {
    type Error = T::Error;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<(), Self::Error> {
        (**self).set_angles_rad(angle_rad)
    }
}
