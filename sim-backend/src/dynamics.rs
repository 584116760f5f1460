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

    #[inline]
    fn deriv(&self, s: &RigidState, w: &Wrench, water: &Vector3<f64>) -> Deriv {
        Deriv {
            velocity: s.velocity_in_world_m_s,
            accel: self.acceleration(&s.velocity_in_world_m_s, s.heading_rad, w, water),
            yaw_rate: s.yaw_rate_rad_s,
            yaw_accel: self.yaw_acceleration(s.yaw_rate_rad_s, w.torque_z_n_m),
        }
    }

    #[inline]
    fn offset(s: &RigidState, d: &Deriv, h: f64) -> RigidState {
        RigidState {
            position_in_world_m: s.position_in_world_m + d.velocity * h,
            velocity_in_world_m_s: s.velocity_in_world_m_s + d.accel * h,
            heading_rad: s.heading_rad + d.yaw_rate * h,
            yaw_rate_rad_s: s.yaw_rate_rad_s + d.yaw_accel * h,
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
        let k1 = self.deriv(state, wrench, w);
        let k2 = self.deriv(&Self::offset(state, &k1, 0.5 * dt_s), wrench, w);
        let k3 = self.deriv(&Self::offset(state, &k2, 0.5 * dt_s), wrench, w);
        let k4 = self.deriv(&Self::offset(state, &k3, dt_s), wrench, w);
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
    fn lag_alpha_limits() {
        assert_eq!(lag_alpha(0.01, 0.0), 1.0);
        assert!((lag_alpha(0.01, 0.1) - (1.0 - (-0.1f64).exp())).abs() < 1e-15);
    }
}
