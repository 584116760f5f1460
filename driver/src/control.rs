//! The setpoint controller: a validated setpoint plus the pose estimate -> the force (world
//! frame) and yaw torque to ask of the thrust allocation.
//!
//! # Loops and gains (defaults in [`ControlConfig`], tuned for the 0.4 m SUR: 33.5 kg plus
//! 16.8 kg added mass, yaw inertia 0.536 kg m²)
//! - **Position** (POSITION, HOLD, and depth in VELOCITY): a P loop with velocity
//!   feed-forward turns the position error into a desired velocity, `v_d = v_ff + k_p e` with
//!   `k_p` = 2.5 1/s horizontally and 0.8 1/s vertically; `v_ff` is the POSITION setpoint's
//!   `velocity_in_world_m_s`, the target's own velocity (zero for a fixed target and in
//!   HOLD), so a moving target is tracked without the `v / k_p` lag. The horizontal `v_d` is
//!   capped at the setpoint's `max_speed_m_s` (its direction kept), the vertical one at
//!   `max_vertical_speed_m_s` (0.2 m/s).
//! - **Shaping**: [`Controller::update_with`] hands the desired velocity to a function before
//!   the velocity loop (the driver's safety layer limits it there).
//! - **Velocity**: PI on the velocity error, `F = m (k_v (v_d - v) + k_i ∫(v_d - v))`, with
//!   `k_v` = 4.0 1/s and `k_i` = 0.3 1/s². Anti-windup: the integral is clamped to
//!   ±`integral_limit_m_s` (0.2 m/s of velocity error per axis) and is frozen while the
//!   allocation reported saturation on the previous step ([`Controller::set_saturated`]).
//!   The integral removes steady drag, current and trim errors.
//! - **Heading**: PD, `τ = J (ω_h² e_ψ - 2 ζ ω_h r)` with `ω_h` = 1.2 rad/s and `ζ` = 1
//!   (critically damped), `e_ψ` the wrapped heading error and `r` the yaw rate.
//! - **Depth hold** in VELOCITY mode: while the commanded vertical velocity is zero the depth
//!   captured when it became zero is held by the vertical position loop.
//! - **HOLD** captures position and heading when it begins; **STOP** outputs zero and resets.
//!
//! Why these horizontal gains: a POSITION setpoint that moves without feed-forward (a sender
//! that leaves `velocity_in_world_m_s` at zero) is tracked `speed / k_p` behind, so
//! `k_p` = 2.5 1/s keeps a target at the formation's 0.12-0.2 m/s within 5-8 cm even then
//! (0.5 1/s left 24-40 cm, enough to put a follower on a pillar a leader passed at margin);
//! with feed-forward the gain only has to reject disturbances and errors. The velocity loop must be faster than the position loop: with
//! `k_v` = 4.0 1/s the pair is `s² + k_v s + k_v k_p` (natural frequency 3.2 rad/s, damping
//! 0.63) before the integral, well inside what 100 Hz control and the thrusters' 0.1 s lag
//! allow. Every shoal scenario ran these values as per-scenario overrides before they became
//! the defaults (three-robots 100/100 with them, RELIABILITY.md).
//!
//! The controller never reads a clock: every update is given `dt_s`.
//!
//! ```
//! use driver::control::{ControlConfig, Controller, PoseEstimate};
//! use driver::setpoint::{SetpointLimits, SetpointRequest, SetpointValidator};
//! let mut validator = SetpointValidator::new(0, SetpointLimits::default());
//! let sp = validator.validate(&SetpointRequest {
//!     mode: 0, position_in_world_m: [1.0, 0.0, 0.0], max_speed_m_s: 0.3, ..Default::default()
//! }).unwrap();
//! let mut ctl = Controller::new(ControlConfig::default()).unwrap();
//! let out = ctl.update(Some(&sp), &PoseEstimate::default(), 0.02).unwrap();
//! assert!(out.force_in_world_n.x > 0.0);
//! ```

use crate::error::{Error, Result};
use crate::setpoint::{wrap_angle, Mode, ValidSetpoint};
use nalgebra::Vector3;

/// Controller gains and plant constants. See the module docs for the loop structure.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlConfig {
    /// Effective mass (dry + added), kg. Default 50.3.
    pub mass_kg: f64,
    /// Yaw inertia, kg m². Default 0.536.
    pub yaw_inertia_kg_m2: f64,
    /// Horizontal position gain, 1/s. Default 2.5 (module docs: why).
    pub position_gain_1_s: f64,
    /// Vertical position (depth) gain, 1/s. Default 0.8.
    pub depth_gain_1_s: f64,
    /// Velocity gain, 1/s. Default 4.0.
    pub velocity_gain_1_s: f64,
    /// Velocity integral gain, 1/s². Default 0.3.
    pub velocity_integral_gain_1_s2: f64,
    /// Clamp of the velocity-error integral per axis, m/s·s = m. Default 0.2.
    pub integral_limit_m_s: f64,
    /// Vertical speed cap, m/s. Default 0.2.
    pub max_vertical_speed_m_s: f64,
    /// Speed cap while holding, m/s. Default 0.2.
    pub hold_max_speed_m_s: f64,
    /// Heading loop natural frequency, rad/s. Default 1.2.
    pub heading_natural_freq_rad_s: f64,
    /// Heading loop damping ratio. Default 1.0.
    pub heading_damping: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            mass_kg: 50.3,
            yaw_inertia_kg_m2: 0.536,
            position_gain_1_s: 2.5,
            depth_gain_1_s: 0.8,
            velocity_gain_1_s: 4.0,
            velocity_integral_gain_1_s2: 0.3,
            integral_limit_m_s: 0.2,
            max_vertical_speed_m_s: 0.2,
            hold_max_speed_m_s: 0.2,
            heading_natural_freq_rad_s: 1.2,
            heading_damping: 1.0,
        }
    }
}

impl ControlConfig {
    /// Checks every value is finite, mass and yaw inertia > 0 and the gains and caps >= 0;
    /// the first bad one is an [`Error::Config`] naming its field (`control.<name>`).
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("control.mass_kg", self.mass_kg, false),
            ("control.yaw_inertia_kg_m2", self.yaw_inertia_kg_m2, false),
            ("control.position_gain_1_s", self.position_gain_1_s, true),
            ("control.depth_gain_1_s", self.depth_gain_1_s, true),
            ("control.velocity_gain_1_s", self.velocity_gain_1_s, true),
            (
                "control.velocity_integral_gain_1_s2",
                self.velocity_integral_gain_1_s2,
                true,
            ),
            ("control.integral_limit_m_s", self.integral_limit_m_s, true),
            (
                "control.max_vertical_speed_m_s",
                self.max_vertical_speed_m_s,
                true,
            ),
            ("control.hold_max_speed_m_s", self.hold_max_speed_m_s, true),
            (
                "control.heading_natural_freq_rad_s",
                self.heading_natural_freq_rad_s,
                true,
            ),
            ("control.heading_damping", self.heading_damping, true),
        ];
        check_fields(&fields)
    }
}

/// Checks configuration values: each `(field, value, zero_ok)` must be finite and positive
/// (or zero where `zero_ok`); the first bad one is the error, naming its field.
pub(crate) fn check_fields(fields: &[(&'static str, f64, bool)]) -> Result<()> {
    for &(field, v, zero_ok) in fields {
        let ok = v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0));
        if !ok {
            return Err(Error::Config {
                field,
                value: v.to_string(),
                reason: if zero_ok {
                    "must be finite and >= 0".into()
                } else {
                    "must be finite and > 0".into()
                },
            });
        }
    }
    Ok(())
}

/// The robot's state as the controller sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseEstimate {
    /// Time of the IMU sample the estimate comes from, µs in the driver's clock.
    pub utime: i64,
    /// Position in the world frame (x east, y north, z up), m.
    pub position_in_world_m: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub velocity_in_world_m_s: Vector3<f64>,
    /// Yaw about world z, 0 = east, counter-clockwise positive, rad.
    pub heading_rad: f64,
    /// Rate of turn about world z, rad/s, counter-clockwise positive.
    pub yaw_rate_rad_s: f64,
}

impl PoseEstimate {
    /// True when position, velocity, heading and yaw rate hold no NaN or infinity.
    pub fn is_finite(&self) -> bool {
        self.position_in_world_m.iter().all(|v| v.is_finite())
            && self.velocity_in_world_m_s.iter().all(|v| v.is_finite())
            && self.heading_rad.is_finite()
            && self.yaw_rate_rad_s.is_finite()
    }
}

/// What the controller asks for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Force in the world frame, N.
    pub force_in_world_n: Vector3<f64>,
    /// Torque about the vertical axis, N m.
    pub yaw_torque_nm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Hold {
    position_in_world_m: Vector3<f64>,
    heading_rad: f64,
}

/// The position/velocity/heading controller. See the module docs.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControlConfig,
    integral: Vector3<f64>,
    saturated: bool,
    last_mode: Option<Mode>,
    hold: Option<Hold>,
    depth_hold_m: Option<f64>,
}

impl Controller {
    /// A controller with zero integral and no captured hold; fails with [`Error::Config`]
    /// when `config` does not pass [`ControlConfig::validate`].
    pub fn new(config: ControlConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            integral: Vector3::zeros(),
            saturated: false,
            last_mode: None,
            hold: None,
            depth_hold_m: None,
        })
    }

    /// The gains and plant constants in use.
    pub fn config(&self) -> &ControlConfig {
        &self.config
    }

    /// Tells the controller whether the allocation had to scale its last output down; the
    /// integral does not grow while that is so (anti-windup).
    pub fn set_saturated(&mut self, saturated: bool) {
        self.saturated = saturated;
    }

    /// Forgets integral and captured holds (used on STOP, failsafe and mode changes).
    pub fn reset(&mut self) {
        self.integral = Vector3::zeros();
        self.last_mode = None;
        self.hold = None;
        self.depth_hold_m = None;
    }

    /// The current velocity-error integral, m (for inspection and tests).
    pub fn integral(&self) -> Vector3<f64> {
        self.integral
    }

    /// One control step. `None` (no setpoint, failsafe) and STOP give zero output.
    pub fn update(
        &mut self,
        setpoint: Option<&ValidSetpoint>,
        pose: &PoseEstimate,
        dt_s: f64,
    ) -> Result<ControlOutput> {
        self.update_with(setpoint, pose, dt_s, |v| v)
    }

    /// One control step whose desired velocity (world frame, m/s) passes through `shape`
    /// before the velocity loop: the hook of the driver's safety layer. `shape` is not called
    /// when the output is zero (no setpoint, STOP).
    ///
    /// ```
    /// use driver::control::{ControlConfig, Controller, PoseEstimate};
    /// use driver::setpoint::{SetpointLimits, SetpointRequest, SetpointValidator};
    /// let sp = SetpointValidator::new(0, SetpointLimits::default()).validate(&SetpointRequest {
    ///     mode: 0, position_in_world_m: [1.0, 0.0, 0.0], max_speed_m_s: 0.3, ..Default::default()
    /// }).unwrap();
    /// let mut ctl = Controller::new(ControlConfig::default()).unwrap();
    /// // A shaping function that forbids moving east: the force points west (braking), not east.
    /// let out = ctl.update_with(Some(&sp), &PoseEstimate::default(), 0.02, |v| {
    ///     nalgebra::Vector3::new(v.x.min(0.0), v.y, v.z)
    /// }).unwrap();
    /// assert!(out.force_in_world_n.x <= 0.0);
    /// ```
    pub fn update_with(
        &mut self,
        setpoint: Option<&ValidSetpoint>,
        pose: &PoseEstimate,
        dt_s: f64,
        shape: impl FnOnce(Vector3<f64>) -> Vector3<f64>,
    ) -> Result<ControlOutput> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(Error::NonFinite { what: "control dt" });
        }
        if !pose.is_finite() {
            self.reset();
            return Err(Error::NonFinite {
                what: "pose estimate",
            });
        }
        let Some(sp) = setpoint else {
            self.reset();
            return Ok(ControlOutput::default());
        };
        if self.last_mode != Some(sp.mode()) {
            self.integral = Vector3::zeros();
            self.hold = None;
            self.depth_hold_m = None;
            self.last_mode = Some(sp.mode());
        }
        let c = &self.config;
        let p = pose.position_in_world_m;
        let (v_desired, heading) = match sp.mode() {
            Mode::Stop => {
                self.reset();
                self.last_mode = Some(Mode::Stop);
                return Ok(ControlOutput::default());
            }
            Mode::Position => (
                self.position_loop(
                    sp.position_in_world_m() - p,
                    sp.velocity_in_world_m_s(),
                    sp.max_speed_m_s(),
                ),
                sp.heading_rad(),
            ),
            Mode::Hold => {
                let hold = *self.hold.get_or_insert(Hold {
                    position_in_world_m: p,
                    heading_rad: pose.heading_rad,
                });
                (
                    self.position_loop(
                        hold.position_in_world_m - p,
                        Vector3::zeros(),
                        c.hold_max_speed_m_s,
                    ),
                    hold.heading_rad,
                )
            }
            Mode::Velocity => {
                let v = sp.velocity_in_world_m_s();
                let vz = if v.z.abs() > 1e-6 {
                    self.depth_hold_m = None;
                    v.z.clamp(-c.max_vertical_speed_m_s, c.max_vertical_speed_m_s)
                } else {
                    let z = *self.depth_hold_m.get_or_insert(p.z);
                    (c.depth_gain_1_s * (z - p.z))
                        .clamp(-c.max_vertical_speed_m_s, c.max_vertical_speed_m_s)
                };
                (Vector3::new(v.x, v.y, vz), sp.heading_rad())
            }
        };
        let v_desired = shape(v_desired);
        let c = &self.config;
        let v_error = v_desired - pose.velocity_in_world_m_s;
        if !self.saturated {
            let lim = c.integral_limit_m_s;
            self.integral = (self.integral + v_error * dt_s).map(|x| x.clamp(-lim, lim));
        }
        let accel = v_error * c.velocity_gain_1_s + self.integral * c.velocity_integral_gain_1_s2;
        let heading_error = wrap_angle(heading - pose.heading_rad);
        let wn = c.heading_natural_freq_rad_s;
        let yaw_accel =
            wn * wn * heading_error - 2.0 * c.heading_damping * wn * pose.yaw_rate_rad_s;
        Ok(ControlOutput {
            force_in_world_n: accel * c.mass_kg,
            yaw_torque_nm: yaw_accel * c.yaw_inertia_kg_m2,
        })
    }

    /// Desired velocity from a position error and the target's own velocity (feed-forward):
    /// horizontal capped at `max_speed` keeping its direction, vertical capped separately.
    fn position_loop(
        &self,
        error_m: Vector3<f64>,
        feed_forward_m_s: Vector3<f64>,
        max_speed_m_s: f64,
    ) -> Vector3<f64> {
        let c = &self.config;
        let mut horizontal = Vector3::new(feed_forward_m_s.x, feed_forward_m_s.y, 0.0)
            + Vector3::new(error_m.x, error_m.y, 0.0) * c.position_gain_1_s;
        let speed = horizontal.norm();
        if speed > max_speed_m_s {
            horizontal *= max_speed_m_s / speed;
        }
        let vz = (feed_forward_m_s.z + error_m.z * c.depth_gain_1_s)
            .clamp(-c.max_vertical_speed_m_s, c.max_vertical_speed_m_s);
        Vector3::new(horizontal.x, horizontal.y, vz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setpoint::{SetpointLimits, SetpointRequest, SetpointValidator};

    fn sp(mode: i8, pos: [f64; 3], vel: [f64; 3]) -> ValidSetpoint {
        SetpointValidator::new(0, SetpointLimits::default())
            .validate(&SetpointRequest {
                mode,
                position_in_world_m: pos,
                velocity_in_world_m_s: vel,
                max_speed_m_s: 0.3,
                ..Default::default()
            })
            .unwrap()
    }

    #[test]
    fn stop_and_none_give_zero() {
        let mut c = Controller::new(ControlConfig::default()).unwrap();
        let pose = PoseEstimate::default();
        assert_eq!(
            c.update(None, &pose, 0.02).unwrap(),
            ControlOutput::default()
        );
        let stop = sp(3, [5.0, 0.0, 0.0], [0.0; 3]);
        assert_eq!(
            c.update(Some(&stop), &pose, 0.02).unwrap(),
            ControlOutput::default()
        );
    }

    #[test]
    fn integral_is_clamped_and_frozen_when_saturated() {
        let mut c = Controller::new(ControlConfig::default()).unwrap();
        let pose = PoseEstimate::default();
        let far = sp(0, [100.0, 0.0, 0.0], [0.0; 3]);
        for _ in 0..1000 {
            c.update(Some(&far), &pose, 0.02).unwrap();
        }
        assert!((c.integral().x - 0.2).abs() < 1e-12);
        c.reset();
        c.set_saturated(true);
        for _ in 0..10 {
            c.update(Some(&far), &pose, 0.02).unwrap();
        }
        assert_eq!(c.integral(), Vector3::zeros());
    }

    #[test]
    fn bad_dt_and_pose_are_errors() {
        let mut c = Controller::new(ControlConfig::default()).unwrap();
        let s = sp(0, [1.0, 0.0, 0.0], [0.0; 3]);
        assert!(c.update(Some(&s), &PoseEstimate::default(), 0.0).is_err());
        let bad = PoseEstimate {
            heading_rad: f64::NAN,
            ..Default::default()
        };
        assert!(c.update(Some(&s), &bad, 0.02).is_err());
    }

    #[test]
    fn velocity_mode_holds_depth() {
        let mut c = Controller::new(ControlConfig::default()).unwrap();
        let v = sp(1, [0.0; 3], [0.2, 0.0, 0.0]);
        let start = PoseEstimate {
            position_in_world_m: Vector3::new(0.0, 0.0, -2.0),
            ..Default::default()
        };
        c.update(Some(&v), &start, 0.02).unwrap();
        // Robot sank 0.1 m: the depth loop pushes up.
        let sunk = PoseEstimate {
            position_in_world_m: Vector3::new(0.0, 0.0, -2.1),
            ..Default::default()
        };
        let out = c.update(Some(&v), &sunk, 0.02).unwrap();
        assert!(out.force_in_world_n.z > 0.0);
        assert!(out.force_in_world_n.x > 0.0);
    }

    /// A point mass under the controller, following a target that moves east at `v`, with
    /// or without the target's velocity as feed-forward; returns the steady lag, m.
    fn steady_lag_m(v: f64, feed_forward: bool) -> f64 {
        let cfg = ControlConfig::default();
        let mut c = Controller::new(cfg.clone()).unwrap();
        let (mut x, mut vx) = (0.0_f64, v);
        let dt = 0.02;
        let mut lag = 0.0;
        for k in 0..3000 {
            let target = v * f64::from(k) * dt;
            let ff = if feed_forward { v } else { 0.0 };
            let s = sp(0, [target, 0.0, 0.0], [ff, 0.0, 0.0]);
            let pose = PoseEstimate {
                position_in_world_m: Vector3::new(x, 0.0, 0.0),
                velocity_in_world_m_s: Vector3::new(vx, 0.0, 0.0),
                ..Default::default()
            };
            let out = c.update(Some(&s), &pose, dt).unwrap();
            vx += out.force_in_world_n.x / cfg.mass_kg * dt;
            x += vx * dt;
            lag = target - x;
        }
        lag
    }

    #[test]
    fn feed_forward_removes_the_lag_behind_a_moving_target() {
        let v = 0.15;
        let without = steady_lag_m(v, false);
        let with = steady_lag_m(v, true);
        // Without feed-forward the lag is v / k_p (the integral only removes velocity error).
        let k_p = ControlConfig::default().position_gain_1_s;
        assert!(
            (without - v / k_p).abs() < 0.01,
            "lag {without} m, v/k_p {}",
            v / k_p
        );
        assert!(with.abs() < 0.005, "lag with feed-forward {with} m");
    }

    #[test]
    fn feed_forward_is_capped_with_the_error_at_the_setpoint_speed() {
        let mut c = Controller::new(ControlConfig::default()).unwrap();
        // Robot at rest, target 1 m north moving east at 0.3 m/s, speed limit 0.3 m/s: the
        // desired velocity is capped at 0.3 m/s and points north-east, both terms kept.
        let s = sp(0, [0.0, 1.0, 0.0], [0.3, 0.0, 0.0]);
        let mut seen = Vector3::zeros();
        c.update_with(Some(&s), &PoseEstimate::default(), 0.02, |v| {
            seen = v;
            v
        })
        .unwrap();
        assert!((seen.norm() - 0.3).abs() < 1e-12, "{seen}");
        assert!(seen.x > 0.0 && seen.y > seen.x, "{seen}");
        // A feed-forward faster than the robot's limit is refused by validation.
        let fast =
            SetpointValidator::new(0, SetpointLimits::default()).validate(&SetpointRequest {
                mode: 0,
                velocity_in_world_m_s: [5.0, 0.0, 0.0],
                max_speed_m_s: 0.3,
                ..Default::default()
            });
        assert!(fast.is_err());
    }

    #[test]
    fn the_shaping_hook_is_what_the_velocity_loop_tracks() {
        let mut a = Controller::new(ControlConfig::default()).unwrap();
        let mut b = Controller::new(ControlConfig::default()).unwrap();
        let s = sp(0, [2.0, 0.0, 0.0], [0.0; 3]);
        let pose = PoseEstimate::default();
        let plain = a.update(Some(&s), &pose, 0.02).unwrap();
        let stopped = b
            .update_with(Some(&s), &pose, 0.02, |_| Vector3::zeros())
            .unwrap();
        assert!(plain.force_in_world_n.x > 0.0);
        assert_eq!(stopped.force_in_world_n, Vector3::zeros());
    }

    #[test]
    fn heading_turns_the_short_way() {
        let mut c = Controller::new(ControlConfig::default()).unwrap();
        let s = SetpointValidator::new(0, SetpointLimits::default())
            .validate(&SetpointRequest {
                mode: 0,
                heading_rad: -3.0,
                max_speed_m_s: 0.1,
                ..Default::default()
            })
            .unwrap();
        let pose = PoseEstimate {
            heading_rad: 3.0,
            ..Default::default()
        };
        // From +3.0 to -3.0 the short way is counter-clockwise (+0.28 rad).
        let out = c.update(Some(&s), &pose, 0.02).unwrap();
        assert!(out.yaw_torque_nm > 0.0);
    }
}
