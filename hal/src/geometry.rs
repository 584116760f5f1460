//! The geometry of a SUR's propulsion: where the four thrusters sit on the hull, what they and
//! their servos can do, and the force and torque a set of thrusts and servo angles produces.
//!
//! This is a description of the hardware, shared by every backend that simulates it and by
//! the driver that allocates thrust over it (`driver::allocation`).
//!
//! Thruster `k` sits on the equator of the hull at mount azimuth `φ_k` (body frame,
//! counter-clockwise from body +x), i.e. at `p_k = r (cos φ_k, sin φ_k, 0)`. Its two servos
//! point its axis: servo `2k` is the azimuth `α` (about body z), servo `2k + 1` the elevation
//! `β`; at `α = β = 0` the axis is body +x. See [`thrust_axis`].
//!
//! ```
//! use hal::geometry::{thrust_axis, Geometry};
//! let g = Geometry::default();
//! g.validate().unwrap();
//! // all four thrusters pushing 1 N along body +x: 4 N forward, no yaw torque
//! let (force_n, torque_nm) = g.forward(&[1.0; 4], &[0.0; 8]);
//! assert!((force_n.x - 4.0).abs() < 1e-12 && torque_nm.z.abs() < 1e-12);
//! assert!((thrust_axis(0.0, 0.0).x - 1.0).abs() < 1e-12);
//! ```

use crate::error::{Error, Result};
use crate::servos::NUM_SERVOS;
use crate::thrusters::NUM_THRUSTERS;
use nalgebra::{SMatrix, Vector3};
use std::f64::consts::FRAC_PI_2;

/// Where the thrusters are and what they and their servos can do.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Mount azimuth of each thruster around the equator, rad, from body +x
    /// counter-clockwise. Default 45°, 135°, 225°, 315°.
    pub mount_azimuth_rad: [f64; NUM_THRUSTERS],
    /// Distance of each thruster from the hull centre, m. Default 0.2 (the hull radius).
    pub mount_radius_m: f64,
    /// Thrust limit of each thruster, N, both directions. Default 4.0.
    pub max_thrust_n: f64,
    /// Azimuth servo range, ± rad. Default π/2: with reversible thrust that reaches every
    /// horizontal direction.
    pub azimuth_limit_rad: f64,
    /// Elevation servo range, ± rad. Default π/2 (straight up or down).
    pub elevation_limit_rad: f64,
    /// Servo slew-rate limit, rad/s. Default 4.0, below the 6 rad/s a water-loaded micro
    /// servo manages, so the commanded motion is always physically followable.
    pub servo_rate_rad_s: f64,
}

impl Default for Geometry {
    fn default() -> Self {
        let q = std::f64::consts::FRAC_PI_4;
        Self {
            mount_azimuth_rad: [q, 3.0 * q, 5.0 * q, 7.0 * q],
            mount_radius_m: 0.2,
            max_thrust_n: 4.0,
            azimuth_limit_rad: FRAC_PI_2,
            elevation_limit_rad: FRAC_PI_2,
            servo_rate_rad_s: 4.0,
        }
    }
}

/// Unit thrust axis for servo angles `(azimuth, elevation)`, body frame.
pub fn thrust_axis(azimuth_rad: f64, elevation_rad: f64) -> Vector3<f64> {
    let (sa, ca) = azimuth_rad.sin_cos();
    let (se, ce) = elevation_rad.sin_cos();
    Vector3::new(ce * ca, ce * sa, se)
}

impl Geometry {
    /// Position of thruster `k` in the body frame, m.
    pub fn mount_position_m(&self, k: usize) -> Vector3<f64> {
        let phi = self.mount_azimuth_rad.get(k).copied().unwrap_or(0.0);
        Vector3::new(phi.cos(), phi.sin(), 0.0) * self.mount_radius_m
    }

    /// Checks ranges and that the thrusters can produce every wrench.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Config {
                    field,
                    value: v.to_string(),
                    reason: "must be finite and > 0".into(),
                })
            }
        };
        positive("geometry.mount_radius_m", self.mount_radius_m)?;
        positive("geometry.max_thrust_n", self.max_thrust_n)?;
        positive("geometry.servo_rate_rad_s", self.servo_rate_rad_s)?;
        for (field, v) in [
            ("geometry.azimuth_limit_rad", self.azimuth_limit_rad),
            ("geometry.elevation_limit_rad", self.elevation_limit_rad),
        ] {
            positive(field, v)?;
            if v > std::f64::consts::PI {
                return Err(Error::Config {
                    field,
                    value: v.to_string(),
                    reason: "must be at most π".into(),
                });
            }
        }
        if self.mount_azimuth_rad.iter().any(|a| !a.is_finite()) {
            return Err(Error::Config {
                field: "geometry.mount_azimuth_rad",
                value: format!("{:?}", self.mount_azimuth_rad),
                reason: "must be finite".into(),
            });
        }
        let svd = self.matrix().svd(false, false);
        let smallest = svd.singular_values.min();
        if smallest < 1e-6 {
            return Err(Error::Config {
                field: "geometry.mount_azimuth_rad",
                value: format!("{:?}", self.mount_azimuth_rad),
                reason: "thrusters cannot produce every force and torque (collinear mounts)".into(),
            });
        }
        Ok(())
    }

    /// The 6×12 map from stacked per-thruster force vectors to (force, torque).
    pub fn matrix(&self) -> SMatrix<f64, 6, 12> {
        let mut m = SMatrix::<f64, 6, 12>::zeros();
        for k in 0..NUM_THRUSTERS {
            let p = self.mount_position_m(k);
            let c = 3 * k;
            for i in 0..3 {
                m[(i, c + i)] = 1.0;
            }
            // torque = p × f = skew(p) f
            m[(3, c + 1)] = -p.z;
            m[(3, c + 2)] = p.y;
            m[(4, c)] = p.z;
            m[(4, c + 2)] = -p.x;
            m[(5, c)] = -p.y;
            m[(5, c + 1)] = p.x;
        }
        m
    }

    /// Forward map: the force (N) and torque (N m) in the body frame that the given thrusts
    /// and servo angles produce.
    pub fn forward(
        &self,
        thrust_n: &[f64; NUM_THRUSTERS],
        angle_rad: &[f64; NUM_SERVOS],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        for (k, t) in thrust_n.iter().enumerate() {
            let az = angle_rad.get(2 * k).copied().unwrap_or(0.0);
            let el = angle_rad.get(2 * k + 1).copied().unwrap_or(0.0);
            let f = thrust_axis(az, el) * *t;
            force += f;
            torque += self.mount_position_m(k).cross(&f);
        }
        (force, torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_geometry_is_valid_and_symmetric() {
        let g = Geometry::default();
        g.validate().unwrap();
        let sum: Vector3<f64> = (0..4).map(|k| g.mount_position_m(k)).sum();
        assert!(sum.norm() < 1e-12);
    }

    #[test]
    fn collinear_mounts_are_rejected() {
        let g = Geometry {
            mount_azimuth_rad: [0.0, 0.0, std::f64::consts::PI, std::f64::consts::PI],
            ..Geometry::default()
        };
        assert!(matches!(g.validate(), Err(Error::Config { .. })));
    }
}
