//! Thruster geometry: a serde-able mirror of [`hal::geometry::Geometry`].
//!
//! The simulator uses hal's own geometry (mount positions, [`hal::geometry::thrust_axis`]
//! for the servo-angle convention) so that what the allocation commands is exactly what the
//! simulated thrusters produce. This struct only adds serde so the geometry can live in the
//! sim's TOML config; its defaults are hal's defaults.

use crate::error::{Error, Result};
use hal::geometry::Geometry;
use hal::NUM_THRUSTERS;
use serde::{Deserialize, Serialize};

/// The thruster geometry as configured (see [`hal::geometry::Geometry`] for each field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometryConfig {
    /// Mount azimuth of each thruster on the equator, rad from body +x, counter-clockwise.
    pub mount_azimuth_rad: [f64; NUM_THRUSTERS],
    /// Distance of each thruster from the hull centre, m.
    pub mount_radius_m: f64,
    /// Physical thrust limit of each thruster, N (commands beyond it saturate).
    pub max_thrust_n: f64,
    /// Azimuth servo mechanical range, ± rad.
    pub azimuth_limit_rad: f64,
    /// Elevation servo mechanical range, ± rad.
    pub elevation_limit_rad: f64,
    /// The rate hal's allocator assumes, rad/s (the sim's physical rate is
    /// [`crate::params::SurParams::servo_max_rate_rad_s`]).
    pub servo_rate_rad_s: f64,
}

impl Default for GeometryConfig {
    fn default() -> Self {
        Self::from_hal(&Geometry::default())
    }
}

impl GeometryConfig {
    /// Copies hal's geometry.
    pub fn from_hal(g: &Geometry) -> Self {
        Self {
            mount_azimuth_rad: g.mount_azimuth_rad,
            mount_radius_m: g.mount_radius_m,
            max_thrust_n: g.max_thrust_n,
            azimuth_limit_rad: g.azimuth_limit_rad,
            elevation_limit_rad: g.elevation_limit_rad,
            servo_rate_rad_s: g.servo_rate_rad_s,
        }
    }

    /// hal's geometry with these values.
    pub fn to_hal(&self) -> Geometry {
        Geometry {
            mount_azimuth_rad: self.mount_azimuth_rad,
            mount_radius_m: self.mount_radius_m,
            max_thrust_n: self.max_thrust_n,
            azimuth_limit_rad: self.azimuth_limit_rad,
            elevation_limit_rad: self.elevation_limit_rad,
            servo_rate_rad_s: self.servo_rate_rad_s,
        }
    }

    /// Validates with hal's own rules.
    pub fn validate(&self) -> Result<()> {
        self.to_hal()
            .validate()
            .map_err(|e| Error::Config(format!("geometry: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_hal_defaults() {
        let g = GeometryConfig::default();
        assert_eq!(g.to_hal(), Geometry::default());
        g.validate().unwrap();
    }

    #[test]
    fn invalid_geometry_is_an_error() {
        let g = GeometryConfig {
            max_thrust_n: -1.0,
            ..GeometryConfig::default()
        };
        assert!(g.validate().is_err());
    }
}
