//! Rigid-body dynamics of one SUR: horizontal plane, depth and yaw.
//!
//! Roll and pitch are not modelled: the SUR's centre of gravity sits well below its centre of
//! buoyancy, so it stays level. The state is position and velocity in the world frame
//! (x east, y north, z up), heading (yaw about world z, 0 = east, counter-clockwise positive)
//! and yaw rate. Equations of motion, with `u = v - v_water` the water-relative velocity:
//!
//! ```text
//! m_eff dv/dt = R(psi) F_body - (k |u| + b) u + F_buoy z
//! I_eff dr/dt = tau_z - (k_r |r| + b_r) r
//! ```
//!
//! `m_eff` includes the sphere's added mass; `R(psi)` turns body forces into the world frame.
//! Inputs (thruster wrench, water velocity) are held constant over a step (zero-order hold)
//! and the state is integrated with classic RK4. The added-mass reaction to an accelerating
//! current (Froude-Krylov term) is neglected: currents here vary over seconds, the body over
//! tenths of a second.

use crate::params::SurParams;
use nalgebra::Vector3;

/// Kinematic state of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidState {
    /// Centre of the sphere in the world frame, m.
    pub position_in_world_m: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub velocity_in_world_m_s: Vector3<f64>,
    /// Heading, rad, wrapped to (-pi, pi].
    pub heading_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

impl Default for RigidState {
    fn default() -> Self {
        Self {
            position_in_world_m: Vector3::zeros(),
            velocity_in_world_m_s: Vector3::zeros(),
            heading_rad: 0.0,
            yaw_rate_rad_s: 0.0,
        }
    }
}

impl RigidState {
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position_in_world_m.iter().all(|v| v.is_finite())
            && self.velocity_in_world_m_s.iter().all(|v| v.is_finite())
            && self.heading_rad.is_finite()
            && self.yaw_rate_rad_s.is_finite()
    }
}

/// Force and yaw torque on the robot, body frame (x forward, y left, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force in the body frame, N.
    pub force_in_body_n: Vector3<f64>,
    /// Torque about the body (= world) z axis, N m.
    pub torque_z_n_m: f64,
}

/// The equations of motion with all constants derived from [`SurParams`] once.
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    inv_mass: f64,
    quad_drag: f64,
    lin_drag: f64,
    net_buoyancy_n: f64,
    inv_inertia: f64,
    yaw_quad_drag: f64,
    yaw_lin_drag: f64,
}

/// Time derivative of the state.
#[derive(Debug, Clone, Copy)]
struct Deriv {
    velocity: Vector3<f64>,
    accel: Vector3<f64>,
    yaw_rate: f64,
    yaw_accel: f64,
}

impl Dynamics {
    /// Precomputes the constants. `params` should have been validated.
    pub fn new(params: &SurParams) -> Self {
        Self {
            inv_mass: 1.0 / params.effective_mass_kg(),
            quad_drag: params.quadratic_drag_kg_m(),
            lin_drag: params.linear_drag_n_s_m,
            net_buoyancy_n: params.net_buoyancy_n(),
            inv_inertia: 1.0 / params.effective_yaw_inertia_kg_m2(),
            yaw_quad_drag: params.yaw_quadratic_drag_n_m_s2,
            yaw_lin_drag: params.yaw_linear_drag_n_m_s,
        }
    }

    /// Linear acceleration in the world frame, m/s^2, for velocity `v`, heading `psi`.
    #[inline]
    pub fn acceleration(
        &self,
        velocity_in_world_m_s: &Vector3<f64>,
        heading_rad: f64,
        wrench: &Wrench,
        water_velocity_in_world_m_s: &Vector3<f64>,
    ) -> Vector3<f64> {
        let (s, c) = heading_rad.sin_cos();
        self.acceleration_sc(
            velocity_in_world_m_s,
            s,
            c,
            wrench,
            water_velocity_in_world_m_s,
        )
    }

    /// [`Self::acceleration`] with the heading given as its sine and cosine.
    #[inline]
    fn acceleration_sc(
        &self,
        velocity_in_world_m_s: &Vector3<f64>,
        s: f64,
        c: f64,
        wrench: &Wrench,
        water_velocity_in_world_m_s: &Vector3<f64>,
    ) -> Vector3<f64> {
        let f = &wrench.force_in_body_n;
        let thrust = Vector3::new(c * f.x - s * f.y, s * f.x + c * f.y, f.z);
        let u = velocity_in_world_m_s - water_velocity_in_world_m_s;
        let drag = -(self.quad_drag * u.norm() + self.lin_drag) * u;
        (thrust + drag + Vector3::new(0.0, 0.0, self.net_buoyancy_n)) * self.inv_mass
    }

    /// Yaw acceleration, rad/s^2.
    #[inline]
    pub fn yaw_acceleration(&self, yaw_rate_rad_s: f64, torque_z_n_m: f64) -> f64 {
        let r = yaw_rate_rad_s;
        (torque_z_n_m - (self.yaw_quad_drag * r.abs() + self.yaw_lin_drag) * r) * self.inv_inertia
    }

    /// Derivative at the step's start state offset by `d * h` (`d` = None: no offset).
    /// `(s0, c0)` are the sine and cosine of the start heading; the offset heading's are
    /// found by angle addition, so a step needs one `sin_cos` instead of four.
    #[inline]
    fn deriv(
        &self,
        start: &RigidState,
        s0: f64,
        c0: f64,
        offset: Option<(&Deriv, f64)>,
        w: &Wrench,
        water: &Vector3<f64>,
    ) -> Deriv {
        let (velocity, yaw_rate, s, c) = match offset {
            None => (start.velocity_in_world_m_s, start.yaw_rate_rad_s, s0, c0),
            Some((d, h)) => {
                let (sd, cd) = small_sin_cos(d.yaw_rate * h);
                (
                    start.velocity_in_world_m_s + d.accel * h,
                    start.yaw_rate_rad_s + d.yaw_accel * h,
                    s0 * cd + c0 * sd,
                    c0 * cd - s0 * sd,
                )
            }
        };
        Deriv {
            velocity,
            accel: self.acceleration_sc(&velocity, s, c, w, water),
            yaw_rate,
            yaw_accel: self.yaw_acceleration(yaw_rate, w.torque_z_n_m),
        }
    }

    /// Advances `state` by `dt_s` with classic RK4; inputs held constant over the step.
    ///
    /// ```
    /// use sim_backend::dynamics::{Dynamics, RigidState, Wrench};
    /// use sim_backend::params::SurParams;
    /// use nalgebra::Vector3;
    /// let dynamics = Dynamics::new(&SurParams::default());
    /// let push = Wrench { force_in_body_n: Vector3::new(1.0, 0.0, 0.0), torque_z_n_m: 0.0 };
    /// let mut s = RigidState::default();
    /// for _ in 0..100 {
    ///     s = dynamics.step_rk4(&s, &push, &Vector3::zeros(), 0.01);
    /// }
    /// assert!(s.velocity_in_world_m_s.x > 0.0 && s.position_in_world_m.x > 0.0);
    /// ```
    pub fn step_rk4(
        &self,
        state: &RigidState,
        wrench: &Wrench,
        water_velocity_in_world_m_s: &Vector3<f64>,
        dt_s: f64,
    ) -> RigidState {
        let w = water_velocity_in_world_m_s;
        let (s0, c0) = state.heading_rad.sin_cos();
        let k1 = self.deriv(state, s0, c0, None, wrench, w);
        let k2 = self.deriv(state, s0, c0, Some((&k1, 0.5 * dt_s)), wrench, w);
        let k3 = self.deriv(state, s0, c0, Some((&k2, 0.5 * dt_s)), wrench, w);
        let k4 = self.deriv(state, s0, c0, Some((&k3, dt_s)), wrench, w);
        let h6 = dt_s / 6.0;
        let heading = state.heading_rad
            + h6 * (k1.yaw_rate + 2.0 * k2.yaw_rate + 2.0 * k3.yaw_rate + k4.yaw_rate);
        RigidState {
            position_in_world_m: state.position_in_world_m
                + (k1.velocity + 2.0 * k2.velocity + 2.0 * k3.velocity + k4.velocity) * h6,
            velocity_in_world_m_s: state.velocity_in_world_m_s
                + (k1.accel + 2.0 * k2.accel + 2.0 * k3.accel + k4.accel) * h6,
            heading_rad: wrap_angle_rad(heading),
            yaw_rate_rad_s: state.yaw_rate_rad_s
                + h6 * (k1.yaw_accel + 2.0 * k2.yaw_accel + 2.0 * k3.yaw_accel + k4.yaw_accel),
        }
    }
}

/// `(sin x, cos x)`: Taylor series (to x^9 / x^8, error below 3e-17) for |x| <= 0.1, the
/// usual `sin_cos` beyond. Per-step heading changes are almost always that small.
#[inline]
pub fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > 0.1 {
        return x.sin_cos();
    }
    let x2 = x * x;
    let s = x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0))));
    let c = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0)));
    (s, c)
}

/// Wraps an angle to (-pi, pi].
///
/// ```
/// use sim_backend::dynamics::wrap_angle_rad;
/// use std::f64::consts::PI;
/// assert!((wrap_angle_rad(3.0 * PI) - PI).abs() < 1e-12);
/// assert!((wrap_angle_rad(-0.5) + 0.5).abs() < 1e-12);
/// ```
pub fn wrap_angle_rad(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let w = a - TAU * ((a + PI) / TAU).floor();
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

/// First-order lag factor for one step: `x += (target - x) * alpha`, exact for a constant target.
pub fn lag_alpha(dt_s: f64, time_constant_s: f64) -> f64 {
    if time_constant_s <= 0.0 {
        1.0
    } else {
        1.0 - (-dt_s / time_constant_s).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_input_at_rest_stays_at_rest() {
        let d = Dynamics::new(&SurParams::default());
        let s = RigidState::default();
        let n = d.step_rk4(&s, &Wrench::default(), &Vector3::zeros(), 0.01);
        assert_eq!(n, s);
    }

    #[test]
    fn body_force_is_rotated_by_heading() {
        let d = Dynamics::new(&SurParams::default());
        let w = Wrench {
            force_in_body_n: Vector3::new(1.0, 0.0, 0.0),
            torque_z_n_m: 0.0,
        };
        let a = d.acceleration(
            &Vector3::zeros(),
            std::f64::consts::FRAC_PI_2,
            &w,
            &Vector3::zeros(),
        );
        assert!(a.x.abs() < 1e-12 && a.y > 0.0);
    }

    #[test]
    fn robot_drifts_with_the_current() {
        let d = Dynamics::new(&SurParams::default());
        let water = Vector3::new(0.1, 0.0, 0.0);
        let mut s = RigidState::default();
        // Near the current's speed drag is mostly linear: time constant m_eff / b ~ 50 s.
        for _ in 0..50_000 {
            s = d.step_rk4(&s, &Wrench::default(), &water, 0.01);
        }
        assert!((s.velocity_in_world_m_s.x - 0.1).abs() < 1e-4);
    }

    #[test]
    fn wrap_is_idempotent_and_in_range() {
        for i in -100..100 {
            let a = i as f64 * 0.37;
            let w = wrap_angle_rad(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert!(
                ((a - w) / std::f64::consts::TAU - ((a - w) / std::f64::consts::TAU).round()).abs()
                    < 1e-9
            );
        }
    }

    #[test]
    fn small_sin_cos_matches_libm() {
        for i in -2000..=2000 {
            let x = i as f64 * 1e-4 * 1.37;
            let (s, c) = small_sin_cos(x);
            assert!((s - x.sin()).abs() < 1e-16, "{x}");
            assert!((c - x.cos()).abs() < 2e-16, "{x}");
        }
        assert_eq!(small_sin_cos(0.5), 0.5f64.sin_cos());
    }

    #[test]
    fn rk4_matches_a_reference_with_exact_rotation() {
        // Turning while pushed: the angle-addition stages agree with per-stage sin_cos.
        let d = Dynamics::new(&SurParams::default());
        let w = Wrench {
            force_in_body_n: Vector3::new(3.0, 1.0, -0.5),
            torque_z_n_m: 0.6,
        };
        let water = Vector3::new(0.02, -0.01, 0.0);
        let f = |s: &RigidState| {
            (
                s.velocity_in_world_m_s,
                d.acceleration(&s.velocity_in_world_m_s, s.heading_rad, &w, &water),
                s.yaw_rate_rad_s,
                d.yaw_acceleration(s.yaw_rate_rad_s, w.torque_z_n_m),
            )
        };
        let add = |s: &RigidState, k: &(Vector3<f64>, Vector3<f64>, f64, f64), h: f64| RigidState {
            position_in_world_m: s.position_in_world_m + k.0 * h,
            velocity_in_world_m_s: s.velocity_in_world_m_s + k.1 * h,
            heading_rad: s.heading_rad + k.2 * h,
            yaw_rate_rad_s: s.yaw_rate_rad_s + k.3 * h,
        };
        let mut a = RigidState::default();
        let mut b = RigidState::default();
        let h = 0.01;
        for _ in 0..3000 {
            a = d.step_rk4(&a, &w, &water, h);
            let k1 = f(&b);
            let k2 = f(&add(&b, &k1, h / 2.0));
            let k3 = f(&add(&b, &k2, h / 2.0));
            let k4 = f(&add(&b, &k3, h));
            b = RigidState {
                position_in_world_m: b.position_in_world_m
                    + (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0) * (h / 6.0),
                velocity_in_world_m_s: b.velocity_in_world_m_s
                    + (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1) * (h / 6.0),
                heading_rad: wrap_angle_rad(
                    b.heading_rad + (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2) * (h / 6.0),
                ),
                yaw_rate_rad_s: b.yaw_rate_rad_s
                    + (k1.3 + 2.0 * k2.3 + 2.0 * k3.3 + k4.3) * (h / 6.0),
            };
        }
        assert!(a.yaw_rate_rad_s > 3.0, "it spins: {}", a.yaw_rate_rad_s);
        assert!((a.position_in_world_m - b.position_in_world_m).norm() < 1e-9);
        assert!((a.velocity_in_world_m_s - b.velocity_in_world_m_s).norm() < 1e-12);
    }

    #[test]
    fn lag_alpha_limits() {
        assert_eq!(lag_alpha(0.01, 0.0), 1.0);
        assert!((lag_alpha(0.01, 0.1) - (1.0 - (-0.1f64).exp())).abs() < 1e-15);
    }
}
