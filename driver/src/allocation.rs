//! Thrust allocation: a desired body wrench (force x, y, z and yaw torque) to four thrusts
//! and eight servo angles.
//!
//! # Geometry (defaults, see [`Geometry`])
//! Thruster `k` sits on the equator of the 0.2 m-radius hull at mount azimuth
//! 45°, 135°, 225°, 315° (body frame, counter-clockwise from body +x), i.e. at
//! `p_k = r (cos φ_k, sin φ_k, 0)`. Its two servos point its axis:
//! servo `2k` is the azimuth `α` (about body z), servo `2k + 1` the elevation `β`; at
//! `α = β = 0` the axis is body +x. The unit axis is
//! `d(α, β) = (cos β cos α, cos β sin α, sin β)` and thrust `t` (N, negative = reverse)
//! produces the force `t d` at `p_k`.
//!
//! # Method
//! 1. Minimum-norm per-thruster force vectors `f_k` from the pseudo-inverse of the 6×12
//!    map `[f_1..f_4] -> (force, torque)`, asking for zero roll and pitch torque.
//! 2. Saturation that keeps the wrench's direction: if any `|f_k|` exceeds
//!    `max_thrust_n`, the whole wrench is scaled by `max_thrust_n / max_k |f_k|`
//!    (never clipped per axis), so the produced wrench stays parallel to the request.
//! 3. Each `f_k` becomes an axis and a signed thrust; of the two equivalent choices
//!    (`d, t` or `-d, -t`) the one within the servo limits and closest to the current angles
//!    wins, so the servos do not flip needlessly.
//! 4. Servo rate limit: every angle moves at most `servo_rate_rad_s * dt` per step; while a
//!    servo is still slewing, the thrust is the projection `f_k · d(actual angles)`, so a
//!    thruster never pushes against the request and `|t| <= |f_k|`.
//!
//! ```
//! use driver::allocation::{Allocator, Wrench};
//! use hal::geometry::Geometry;
//! use nalgebra::Vector3;
//! let mut alloc = Allocator::new(Geometry::default()).unwrap();
//! let want = Wrench::new(Vector3::new(2.0, -1.0, 0.5), 0.3);
//! let out = alloc.allocate_settled(&want).unwrap();
//! let (force, torque) = alloc.geometry().forward(&out.thrust_n, &out.angle_rad);
//! assert!((force - want.force_in_body_n).norm() < 1e-9);
//! assert!((torque.z - want.yaw_torque_nm).abs() < 1e-9);
//! ```

use crate::error::{Error, Result};
use hal::geometry::{thrust_axis, Geometry};
use hal::servos::NUM_SERVOS;
use hal::thrusters::NUM_THRUSTERS;
use nalgebra::{SMatrix, SVector, Vector3};

/// A desired wrench in the body frame: force and yaw torque (roll and pitch torque are
/// always asked to be zero; the bottom-heavy hull keeps itself level).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force, N, in the body frame (x forward, y left, z up).
    pub force_in_body_n: Vector3<f64>,
    /// Torque about body z, N m (counter-clockwise seen from above positive).
    pub yaw_torque_nm: f64,
}

impl Wrench {
    /// A wrench from its body-frame force (N) and yaw torque (N m).
    pub fn new(force_in_body_n: Vector3<f64>, yaw_torque_nm: f64) -> Self {
        Self {
            force_in_body_n,
            yaw_torque_nm,
        }
    }

    /// True when every force component and the yaw torque are finite (no NaN or infinity).
    pub fn is_finite(&self) -> bool {
        self.force_in_body_n.iter().all(|v| v.is_finite()) && self.yaw_torque_nm.is_finite()
    }

    /// The wrench with force and torque both multiplied by `s` (its direction kept for
    /// `s > 0`).
    pub fn scaled(&self, s: f64) -> Self {
        Self::new(self.force_in_body_n * s, self.yaw_torque_nm * s)
    }
}

/// What one allocation step commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Thrust of each thruster, N, within ±`max_thrust_n`.
    pub thrust_n: [f64; NUM_THRUSTERS],
    /// Servo angles, rad: `2k` azimuth and `2k + 1` elevation of thruster `k`.
    pub angle_rad: [f64; NUM_SERVOS],
    /// Factor (0..=1) the requested wrench was scaled by to respect the thrust limit.
    pub scale: f64,
    /// True while some servo has not reached its target angle (rate-limited).
    pub slewing: bool,
}

impl Allocation {
    /// True when the thrust limit forced the wrench to be scaled down.
    pub fn saturated(&self) -> bool {
        self.scale < 1.0
    }
}

/// Stateful allocator: remembers the servo angles it last commanded, for the rate limit.
#[derive(Debug, Clone)]
pub struct Allocator {
    geometry: Geometry,
    pinv: SMatrix<f64, 12, 6>,
    angle_rad: [f64; NUM_SERVOS],
}

impl Allocator {
    /// Validates the geometry and precomputes the pseudo-inverse. Servos start at zero.
    pub fn new(geometry: Geometry) -> Result<Self> {
        geometry.validate()?;
        let pinv = geometry
            .matrix()
            .pseudo_inverse(1e-12)
            .map_err(|e| Error::Config {
                field: "geometry",
                value: String::new(),
                reason: e.to_string(),
            })?;
        Ok(Self {
            geometry,
            pinv,
            angle_rad: [0.0; NUM_SERVOS],
        })
    }

    /// The (validated) thruster geometry and limits this allocator works with.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The servo angles last commanded.
    pub fn angles_rad(&self) -> [f64; NUM_SERVOS] {
        self.angle_rad
    }

    /// Sets the allocator's idea of where the servos are (e.g. after a restart).
    /// Non-finite angles become 0; all are clamped to the limits.
    pub fn reset_angles(&mut self, angle_rad: [f64; NUM_SERVOS]) {
        for (i, a) in angle_rad.iter().enumerate() {
            let lim = self.limit(i);
            let a = if a.is_finite() { *a } else { 0.0 };
            if let Some(slot) = self.angle_rad.get_mut(i) {
                *slot = a.clamp(-lim, lim);
            }
        }
    }

    fn limit(&self, servo: usize) -> f64 {
        if servo % 2 == 0 {
            self.geometry.azimuth_limit_rad
        } else {
            self.geometry.elevation_limit_rad
        }
    }

    /// Minimum-norm per-thruster force vectors for `wrench` and the scale applied to keep
    /// every `|f_k|` within the thrust limit.
    pub fn solve(&self, wrench: &Wrench) -> Result<([Vector3<f64>; NUM_THRUSTERS], f64)> {
        if !wrench.is_finite() {
            return Err(Error::NonFinite { what: "wrench" });
        }
        let w = SVector::<f64, 6>::from([
            wrench.force_in_body_n.x,
            wrench.force_in_body_n.y,
            wrench.force_in_body_n.z,
            0.0,
            0.0,
            wrench.yaw_torque_nm,
        ]);
        let f = self.pinv * w;
        let mut forces = [Vector3::zeros(); NUM_THRUSTERS];
        for (k, fk) in forces.iter_mut().enumerate() {
            *fk = Vector3::new(f[3 * k], f[3 * k + 1], f[3 * k + 2]);
        }
        let biggest = forces.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let scale = if biggest > self.geometry.max_thrust_n {
            self.geometry.max_thrust_n / biggest
        } else {
            1.0
        };
        for fk in forces.iter_mut() {
            *fk *= scale;
        }
        Ok((forces, scale))
    }

    /// One control step of `dt_s` seconds: servos move toward their targets at most
    /// `servo_rate_rad_s * dt_s`, thrusts are projected onto the axes actually reached.
    pub fn allocate(&mut self, wrench: &Wrench, dt_s: f64) -> Result<Allocation> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(Error::NonFinite {
                what: "allocation dt",
            });
        }
        self.step(wrench, self.geometry.servo_rate_rad_s * dt_s)
    }

    /// Allocation with the servos already at their targets (no rate limit): the ideal
    /// solution, used for planning, tests and as the steady state of [`Self::allocate`].
    pub fn allocate_settled(&mut self, wrench: &Wrench) -> Result<Allocation> {
        self.step(wrench, f64::INFINITY)
    }

    fn step(&mut self, wrench: &Wrench, max_move_rad: f64) -> Result<Allocation> {
        let (forces, scale) = self.solve(wrench)?;
        let mut thrust_n = [0.0; NUM_THRUSTERS];
        let mut angle_rad = self.angle_rad;
        let mut slewing = false;
        for (k, f) in forces.iter().enumerate() {
            let current = (
                self.angle_rad.get(2 * k).copied().unwrap_or(0.0),
                self.angle_rad.get(2 * k + 1).copied().unwrap_or(0.0),
            );
            let target = self.target_angles(f, current);
            let az = move_toward(current.0, target.0, max_move_rad);
            let el = move_toward(current.1, target.1, max_move_rad);
            slewing |= az != target.0 || el != target.1;
            let t = f.dot(&thrust_axis(az, el));
            let lim = self.geometry.max_thrust_n;
            if let Some(slot) = thrust_n.get_mut(k) {
                *slot = t.clamp(-lim, lim);
            }
            if let Some(slot) = angle_rad.get_mut(2 * k) {
                *slot = az;
            }
            if let Some(slot) = angle_rad.get_mut(2 * k + 1) {
                *slot = el;
            }
        }
        self.angle_rad = angle_rad;
        Ok(Allocation {
            thrust_n,
            angle_rad,
            scale,
            slewing,
        })
    }

    /// Servo angles (within limits) that best point a thruster along ±`f`, preferring the
    /// choice closest to `current`.
    fn target_angles(&self, f: &Vector3<f64>, current: (f64, f64)) -> (f64, f64) {
        let mag = f.norm();
        if mag < 1e-9 {
            return current;
        }
        let az_lim = self.geometry.azimuth_limit_rad;
        let el_lim = self.geometry.elevation_limit_rad;
        let mut best: Option<((f64, f64), f64, f64)> = None; // (angles, alignment, distance)
        for d in [*f / mag, -*f / mag] {
            let el = d.z.clamp(-1.0, 1.0).asin();
            let horizontal = d.x.hypot(d.y);
            // Straight up/down: azimuth is free, keep the current one.
            let az = if horizontal < 1e-9 {
                current.0
            } else {
                d.y.atan2(d.x)
            };
            let candidate = (az.clamp(-az_lim, az_lim), el.clamp(-el_lim, el_lim));
            let alignment = thrust_axis(candidate.0, candidate.1).dot(f).abs();
            let distance = (candidate.0 - current.0).abs() + (candidate.1 - current.1).abs();
            let better = match best {
                None => true,
                Some((_, a, dist)) => {
                    if (alignment - a).abs() <= 1e-9 * mag {
                        distance < dist
                    } else {
                        alignment > a
                    }
                }
            };
            if better {
                best = Some((candidate, alignment, distance));
            }
        }
        best.map(|(a, _, _)| a).unwrap_or(current)
    }
}

fn move_toward(from: f64, to: f64, max_step: f64) -> f64 {
    let delta = to - from;
    if delta.abs() <= max_step {
        to
    } else {
        from + max_step.copysign(delta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pure_forward_force_points_every_thruster_forward() {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        let out = a
            .allocate_settled(&Wrench::new(Vector3::new(4.0, 0.0, 0.0), 0.0))
            .unwrap();
        for k in 0..4 {
            assert!((out.thrust_n[k] - 1.0).abs() < 1e-12, "{out:?}");
            assert!(out.angle_rad[2 * k].abs() < 1e-12);
            assert!(out.angle_rad[2 * k + 1].abs() < 1e-12);
        }
    }

    #[test]
    fn pure_yaw_torque_is_tangential() {
        let g = Geometry::default();
        let mut a = Allocator::new(g.clone()).unwrap();
        let out = a
            .allocate_settled(&Wrench::new(Vector3::zeros(), 0.8))
            .unwrap();
        // 0.8 N m over 4 thrusters at 0.2 m = 1 N each.
        for t in out.thrust_n {
            assert!((t.abs() - 1.0).abs() < 1e-12, "{out:?}");
        }
        let (force, torque) = g.forward(&out.thrust_n, &out.angle_rad);
        assert!(force.norm() < 1e-12);
        assert!((torque - Vector3::new(0.0, 0.0, 0.8)).norm() < 1e-12);
    }

    #[test]
    fn straight_down_keeps_azimuth() {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        a.reset_angles([0.3, 0.0, -0.2, 0.0, 0.1, 0.0, 0.0, 0.0]);
        let out = a
            .allocate_settled(&Wrench::new(Vector3::new(0.0, 0.0, -2.0), 0.0))
            .unwrap();
        assert!((out.angle_rad[0] - 0.3).abs() < 1e-12);
        assert!((out.angle_rad[2] + 0.2).abs() < 1e-12);
        let (force, _) = a.geometry().forward(&out.thrust_n, &out.angle_rad);
        assert!((force - Vector3::new(0.0, 0.0, -2.0)).norm() < 1e-9);
    }

    #[test]
    fn non_finite_wrench_and_dt_are_errors() {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        let bad = Wrench::new(Vector3::new(f64::NAN, 0.0, 0.0), 0.0);
        assert!(a.allocate(&bad, 0.02).is_err());
        let good = Wrench::new(Vector3::new(1.0, 0.0, 0.0), 0.0);
        assert!(a.allocate(&good, f64::NAN).is_err());
        assert!(a.allocate(&good, 0.0).is_err());
        assert_eq!(a.angles_rad(), [0.0; 8]);
    }

    #[test]
    fn slewing_thrust_never_opposes_request() {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        // Ask for sideways force: servos must turn 90°, taking several steps.
        let want = Wrench::new(Vector3::new(0.0, 2.0, 0.0), 0.0);
        let out = a.allocate(&want, 0.02).unwrap();
        assert!(out.slewing);
        let (force, _) = a.geometry().forward(&out.thrust_n, &out.angle_rad);
        assert!(force.dot(&want.force_in_body_n) >= 0.0);
    }
}
