//! Thrusters and servos as physical devices: first-order thrust lag, servo lag with a slew
//! rate limit and mechanical limits, thruster failures, and the body wrench they produce.
//!
//! Two thrust states are kept per thruster: what the pump **produces** (drives the
//! dynamics; zero once failed) and what its speed controller **believes** it produces (the
//! lagged command). Feedback reports the belief, except for a thruster marked failed, whose
//! controller reports zero thrust and zero current. So a whole-propulsion stop (the paper's
//! leader fault: jets blocked, commands accepted) is invisible to feedback, while a single
//! dead motor is visible.

use crate::dynamics::{lag_alpha, small_sin_cos, Wrench};
use crate::geometry::GeometryConfig;
use crate::params::SurParams;
use hal::{ThrusterMeasurement, NUM_SERVOS, NUM_THRUSTERS};
use nalgebra::Vector3;

/// Actuator state of one robot.
#[derive(Debug, Clone)]
pub struct Actuators {
    /// Last accepted thrust command, N (already saturated).
    pub thrust_command_n: [f64; NUM_THRUSTERS],
    /// Last accepted servo command, rad (already clamped to the mechanical limits).
    pub servo_command_rad: [f64; NUM_SERVOS],
    /// Thrust the pumps produce, N.
    pub thrust_n: [f64; NUM_THRUSTERS],
    /// Thrust the speed controllers believe they produce, N.
    pub believed_thrust_n: [f64; NUM_THRUSTERS],
    /// Servo angles reached, rad.
    pub servo_rad: [f64; NUM_SERVOS],
    axes: [Vector3<f64>; NUM_THRUSTERS],
    trig: [ServoTrig; NUM_SERVOS],
}

/// Sine and cosine of a servo angle, tracked incrementally.
///
/// A servo moves at most `servo_max_rate * dt` (0.06 rad) per step, so the new sine and
/// cosine follow from the old ones by angle addition with a short Taylor series
/// ([`small_sin_cos`]) instead of a `sin_cos` call. Every [`EXACT_EVERY`] updates (and for
/// any larger jump) they are recomputed exactly, so rounding cannot accumulate.
#[derive(Debug, Clone, Copy)]
struct ServoTrig {
    angle: f64,
    sin: f64,
    cos: f64,
    since_exact: u32,
}

const EXACT_EVERY: u32 = 64;

impl ServoTrig {
    fn exact(angle: f64) -> Self {
        let (sin, cos) = angle.sin_cos();
        Self {
            angle,
            sin,
            cos,
            since_exact: 0,
        }
    }

    /// Moves to `angle`; returns true if it changed.
    #[inline]
    fn update(&mut self, angle: f64) -> bool {
        if angle.to_bits() == self.angle.to_bits() {
            return false;
        }
        let delta = angle - self.angle;
        if self.since_exact >= EXACT_EVERY || delta.abs() > 0.1 {
            *self = Self::exact(angle);
        } else {
            let (sd, cd) = small_sin_cos(delta);
            let (s, c) = (self.sin, self.cos);
            self.sin = s * cd + c * sd;
            self.cos = c * cd - s * sd;
            self.angle = angle;
            self.since_exact += 1;
        }
        true
    }
}

/// Constants for stepping actuators, derived once from params, geometry and dt.
#[derive(Debug, Clone)]
pub struct ActuatorModel {
    thrust_alpha: f64,
    servo_alpha: f64,
    servo_max_step_rad: f64,
    max_thrust_n: f64,
    limits_rad: [f64; NUM_SERVOS],
    mount_position_m: [Vector3<f64>; NUM_THRUSTERS],
    params: SurParams,
}

impl ActuatorModel {
    /// Builds the model for a step of `dt_s`.
    pub fn new(params: &SurParams, geometry: &GeometryConfig, dt_s: f64) -> Self {
        let g = geometry.to_hal();
        let mut limits_rad = [0.0; NUM_SERVOS];
        for (i, l) in limits_rad.iter_mut().enumerate() {
            *l = if i % 2 == 0 {
                g.azimuth_limit_rad
            } else {
                g.elevation_limit_rad
            };
        }
        let mut mount_position_m = [Vector3::zeros(); NUM_THRUSTERS];
        for (k, p) in mount_position_m.iter_mut().enumerate() {
            *p = g.mount_position_m(k);
        }
        Self {
            thrust_alpha: lag_alpha(dt_s, params.thruster_time_constant_s),
            servo_alpha: lag_alpha(dt_s, params.servo_time_constant_s),
            servo_max_step_rad: params.servo_max_rate_rad_s * dt_s,
            max_thrust_n: g.max_thrust_n,
            limits_rad,
            mount_position_m,
            params: params.clone(),
        }
    }

    /// Physical thrust limit, N.
    pub fn max_thrust_n(&self) -> f64 {
        self.max_thrust_n
    }

    /// Saturates a (finite) thrust command to the physical limit.
    pub fn saturate_thrust(&self, t: f64) -> f64 {
        t.clamp(-self.max_thrust_n, self.max_thrust_n)
    }

    /// Clamps a (finite) servo command to servo `i`'s mechanical limit.
    pub fn clamp_servo(&self, i: usize, a: f64) -> f64 {
        let l = self.limits_rad.get(i).copied().unwrap_or(0.0);
        a.clamp(-l, l)
    }

    /// A measurement of what the controllers report.
    pub fn measurement(
        &self,
        a: &Actuators,
        failed: &[bool; NUM_THRUSTERS],
        utime: i64,
    ) -> ThrusterMeasurement {
        let mut m = ThrusterMeasurement {
            utime,
            ..ThrusterMeasurement::default()
        };
        for (k, dead) in failed.iter().enumerate() {
            let t = if *dead { 0.0 } else { a.believed_thrust_n[k] };
            m.thrust_n[k] = t;
            m.current_a[k] = if *dead {
                0.0
            } else {
                self.params.motor_current_a(t, self.max_thrust_n)
            };
        }
        m
    }
}

impl Default for Actuators {
    fn default() -> Self {
        Self {
            thrust_command_n: [0.0; NUM_THRUSTERS],
            servo_command_rad: [0.0; NUM_SERVOS],
            thrust_n: [0.0; NUM_THRUSTERS],
            believed_thrust_n: [0.0; NUM_THRUSTERS],
            servo_rad: [0.0; NUM_SERVOS],
            axes: [Vector3::x(); NUM_THRUSTERS],
            trig: [ServoTrig::exact(0.0); NUM_SERVOS],
        }
    }
}

impl Actuators {
    /// Advances lags one step. `producing[k]` false makes thruster `k`'s pump produce nothing
    /// (its thrust decays with the pump's time constant).
    pub fn step(&mut self, m: &ActuatorModel, producing: &[bool; NUM_THRUSTERS]) {
        for (k, on) in producing.iter().enumerate() {
            let cmd = self.thrust_command_n[k];
            self.believed_thrust_n[k] += (cmd - self.believed_thrust_n[k]) * m.thrust_alpha;
            let target = if *on { cmd } else { 0.0 };
            self.thrust_n[k] += (target - self.thrust_n[k]) * m.thrust_alpha;
        }
        for i in 0..NUM_SERVOS {
            let want = (self.servo_command_rad[i] - self.servo_rad[i]) * m.servo_alpha;
            let step = want.clamp(-m.servo_max_step_rad, m.servo_max_step_rad);
            self.servo_rad[i] += step;
        }
    }

    /// The body wrench of the produced thrusts at the reached servo angles. Roll and pitch
    /// torques are dropped: the bottom-heavy hull stays level.
    pub fn wrench(&mut self, m: &ActuatorModel) -> Wrench {
        let mut force = Vector3::zeros();
        let mut torque_z = 0.0;
        for k in 0..NUM_THRUSTERS {
            // Recompute the axis only when the servos moved (bitwise compare, deterministic);
            // same convention as `hal::geometry::thrust_axis`.
            let moved_az = self.trig[2 * k].update(self.servo_rad[2 * k]);
            let moved_el = self.trig[2 * k + 1].update(self.servo_rad[2 * k + 1]);
            if moved_az || moved_el {
                let (a, e) = (self.trig[2 * k], self.trig[2 * k + 1]);
                self.axes[k] = Vector3::new(e.cos * a.cos, e.cos * a.sin, e.sin);
            }
            let f = self.axes[k] * self.thrust_n[k];
            let p = &m.mount_position_m[k];
            force += f;
            torque_z += p.x * f.y - p.y * f.x;
        }
        Wrench {
            force_in_body_n: force,
            torque_z_n_m: torque_z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use driver::allocation::Allocator;
    use hal::geometry::Geometry;

    fn model(dt: f64) -> ActuatorModel {
        ActuatorModel::new(&SurParams::default(), &GeometryConfig::default(), dt)
    }

    #[test]
    fn settled_wrench_matches_hal_forward_map() {
        let m = model(0.01);
        let mut alloc = Allocator::new(Geometry::default()).unwrap();
        let want = driver::allocation::Wrench::new(Vector3::new(1.5, -0.7, 0.4), 0.25);
        let out = alloc.allocate_settled(&want).unwrap();
        let mut a = Actuators {
            thrust_n: out.thrust_n,
            servo_rad: out.angle_rad,
            ..Actuators::default()
        };
        let w = a.wrench(&m);
        assert!((w.force_in_body_n - want.force_in_body_n).norm() < 1e-9);
        assert!((w.torque_z_n_m - 0.25).abs() < 1e-9);
        let (_, torque) = Geometry::default().forward(&out.thrust_n, &out.angle_rad);
        assert!((torque.z - w.torque_z_n_m).abs() < 1e-12);
    }

    #[test]
    fn incremental_axes_track_hal_thrust_axis() {
        let m = model(0.01);
        let mut a = Actuators::default();
        let mut rng_state = 12345u64;
        let mut next = || {
            rng_state = rng_state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng_state >> 11) as f64 / (1u64 << 53) as f64 * 3.0 - 1.5
        };
        a.thrust_n = [1.0; 4];
        for step in 0..20_000 {
            if step % 37 == 0 {
                a.servo_command_rad = std::array::from_fn(|_| next());
            }
            a.step(&m, &[true; 4]);
            a.wrench(&m);
            for k in 0..4 {
                let exact = hal::geometry::thrust_axis(a.servo_rad[2 * k], a.servo_rad[2 * k + 1]);
                assert!(
                    (a.axes[k] - exact).norm() < 1e-14,
                    "step {step} thruster {k}"
                );
            }
        }
    }

    #[test]
    fn thrust_lag_is_first_order() {
        let m = model(0.01);
        let mut a = Actuators {
            thrust_command_n: [1.0; 4],
            ..Actuators::default()
        };
        for _ in 0..10 {
            a.step(&m, &[true; 4]);
        }
        // After one time constant (0.1 s) a first-order lag reaches 1 - 1/e.
        assert!((a.thrust_n[0] - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
    }

    #[test]
    fn servo_rate_limit_holds() {
        let m = model(0.01);
        let mut a = Actuators {
            servo_command_rad: [1.5; 8],
            ..Actuators::default()
        };
        a.step(&m, &[true; 4]);
        // lag alone would move 1.5*(1-e^-0.2) = 0.27 rad; the 6 rad/s limit allows 0.06.
        assert!((a.servo_rad[0] - 0.06).abs() < 1e-12);
    }

    #[test]
    fn failed_thruster_decays_but_belief_does_not() {
        let m = model(0.01);
        let mut a = Actuators {
            thrust_command_n: [2.0; 4],
            ..Actuators::default()
        };
        for _ in 0..200 {
            a.step(&m, &[true, false, true, true]);
        }
        assert!(a.thrust_n[1].abs() < 1e-6);
        assert!((a.believed_thrust_n[1] - 2.0).abs() < 1e-6);
        let meas = m.measurement(&a, &[false, true, false, false], 5);
        assert_eq!(meas.thrust_n[1], 0.0);
        assert_eq!(meas.current_a[1], 0.0);
        assert!((meas.thrust_n[0] - 2.0).abs() < 1e-6);
        assert!(meas.current_a[0] > 0.1);
    }
}
