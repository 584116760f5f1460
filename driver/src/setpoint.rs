//! Setpoint validation: nothing NaN, infinite or out of range gets past this point.
//!
//! The driver converts every `SHOAL_SETPOINT_<id>` message into a [`SetpointRequest`] and
//! hands it to [`SetpointValidator::validate`]. Only a [`ValidSetpoint`] (which cannot be
//! built any other way) reaches the controller; every rejection is counted by reason.

use nalgebra::Vector3;
use std::fmt;

/// Control mode of a setpoint (the `setpoint_t` constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Go to a position, facing a heading, no faster than a speed.
    Position,
    /// Track a velocity, facing a heading (depth held while vertical velocity is zero).
    Velocity,
    /// Hold the position and heading the robot had when the hold began.
    Hold,
    /// Thrusters off.
    Stop,
}

impl Mode {
    /// From the `setpoint_t.mode` wire value.
    pub fn from_wire(mode: i8) -> Option<Self> {
        match mode {
            0 => Some(Mode::Position),
            1 => Some(Mode::Velocity),
            2 => Some(Mode::Hold),
            3 => Some(Mode::Stop),
            _ => None,
        }
    }
}

/// A setpoint as received, not yet checked. Fields mirror `shoal.setpoint_t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SetpointRequest {
    /// When the sender issued it, µs; must not be older than the last accepted setpoint
    /// nor too far ahead of the driver's clock.
    pub utime: i64,
    /// The robot it is addressed to.
    pub robot_id: i32,
    /// The `setpoint_t` mode constant (0 POSITION, 1 VELOCITY, 2 HOLD, 3 STOP); anything
    /// else is rejected.
    pub mode: i8,
    /// Target position, world frame (x east, y north, z up), m (POSITION).
    pub position_in_world_m: [f64; 3],
    /// Target velocity, world frame, m/s (VELOCITY; the target's own velocity, feed-forward,
    /// for POSITION).
    pub velocity_in_world_m_s: [f64; 3],
    /// Target heading, yaw about world z (0 = east, counter-clockwise positive), rad, any
    /// range (POSITION, VELOCITY).
    pub heading_rad: f64,
    /// Speed limit, m/s (POSITION; must be in (0, the configured maximum]).
    pub max_speed_m_s: f64,
}

/// A setpoint that passed validation. Fields are read-only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidSetpoint {
    utime: i64,
    mode: Mode,
    position_in_world_m: Vector3<f64>,
    velocity_in_world_m_s: Vector3<f64>,
    heading_rad: f64,
    max_speed_m_s: f64,
}

impl ValidSetpoint {
    /// The sender's stamp, µs (orders setpoints; freshness is judged by receipt time).
    pub fn utime(&self) -> i64 {
        self.utime
    }
    /// What the controller is to do.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// Target position, world frame, m; inside the operating box in POSITION mode.
    pub fn position_in_world_m(&self) -> Vector3<f64> {
        self.position_in_world_m
    }
    /// Target velocity (VELOCITY) or feed-forward (POSITION), world frame, m/s, in those
    /// modes no faster than the configured maximum (HOLD and STOP do not use it).
    pub fn velocity_in_world_m_s(&self) -> Vector3<f64> {
        self.velocity_in_world_m_s
    }
    /// Heading wrapped to (-π, π].
    pub fn heading_rad(&self) -> f64 {
        self.heading_rad
    }
    /// Speed limit, m/s: the setpoint's own in POSITION mode, in (0, configured max]; the
    /// configured maximum in the other modes.
    pub fn max_speed_m_s(&self) -> f64 {
        self.max_speed_m_s
    }
}

/// Why a setpoint was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// Addressed to another robot.
    WrongRobot,
    /// `mode` is not one of POSITION, VELOCITY, HOLD, STOP.
    UnknownMode,
    /// Some field is NaN or infinite.
    NonFinite,
    /// Position outside the configured operating box.
    PositionOutOfBounds,
    /// Velocity faster than the configured maximum.
    SpeedTooHigh,
    /// POSITION mode with `max_speed_m_s` <= 0 or above the configured maximum.
    BadMaxSpeed,
    /// Older than the last accepted setpoint.
    OutOfOrder,
    /// Stamped further ahead of the driver's own clock than
    /// [`SetpointLimits::max_stamp_ahead_us`] ([`bus::stamp::within_clock`]), or negative:
    /// such a stamp would become the high-water mark and make every real setpoint look old.
    AheadOfClock,
}

impl Rejection {
    /// Every reason, in the order the validator reports its counters.
    pub const ALL: [Rejection; 8] = [
        Rejection::WrongRobot,
        Rejection::UnknownMode,
        Rejection::NonFinite,
        Rejection::PositionOutOfBounds,
        Rejection::SpeedTooHigh,
        Rejection::BadMaxSpeed,
        Rejection::OutOfOrder,
        Rejection::AheadOfClock,
    ];

    /// Counter name, as published in `robot_status_t.counter_names`.
    pub fn counter_name(self) -> &'static str {
        match self {
            Rejection::WrongRobot => "setpoint_rejected_wrong_robot",
            Rejection::UnknownMode => "setpoint_rejected_unknown_mode",
            Rejection::NonFinite => "setpoint_rejected_non_finite",
            Rejection::PositionOutOfBounds => "setpoint_rejected_out_of_bounds",
            Rejection::SpeedTooHigh => "setpoint_rejected_speed",
            Rejection::BadMaxSpeed => "setpoint_rejected_max_speed",
            Rejection::OutOfOrder => "setpoint_rejected_out_of_order",
            Rejection::AheadOfClock => "setpoint_rejected_ahead_of_clock",
        }
    }

    fn index(self) -> usize {
        Rejection::ALL.iter().position(|r| *r == self).unwrap_or(0)
    }
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.counter_name())
    }
}

/// Limits a setpoint must respect.
#[derive(Debug, Clone, PartialEq)]
pub struct SetpointLimits {
    /// Lower corner of the operating box a POSITION target must lie in, world frame, m.
    /// Default (-500, -500, -100): ±500 m horizontally, down to 100 m deep.
    pub position_min_m: Vector3<f64>,
    /// Upper corner of the operating box, world frame, m. Default (500, 500, 1): up to 1 m
    /// above the surface datum.
    pub position_max_m: Vector3<f64>,
    /// Largest speed any setpoint may ask for, m/s (VELOCITY norm and POSITION max speed).
    /// Default 0.5.
    pub max_speed_m_s: f64,
    /// How far a setpoint's `utime` may be ahead of the driver's clock at receipt, µs.
    /// Default [`bus::stamp::DEFAULT_MAX_AHEAD_US`] (1 s).
    pub max_stamp_ahead_us: i64,
}

impl Default for SetpointLimits {
    fn default() -> Self {
        Self {
            position_min_m: Vector3::new(-500.0, -500.0, -100.0),
            position_max_m: Vector3::new(500.0, 500.0, 1.0),
            max_speed_m_s: 0.5,
            max_stamp_ahead_us: bus::stamp::DEFAULT_MAX_AHEAD_US,
        }
    }
}

/// Checks setpoints and counts rejections.
#[derive(Debug, Clone)]
pub struct SetpointValidator {
    robot_id: i32,
    limits: SetpointLimits,
    accepted: u64,
    rejected: [u64; Rejection::ALL.len()],
    last_utime: Option<i64>,
}

impl SetpointValidator {
    /// A validator for robot `robot_id`'s setpoints, with zero counts and no setpoint seen.
    /// `limits` are taken as is (the driver checks them in [`crate::DriverConfig::validate`]).
    pub fn new(robot_id: i32, limits: SetpointLimits) -> Self {
        Self {
            robot_id,
            limits,
            accepted: 0,
            rejected: [0; Rejection::ALL.len()],
            last_utime: None,
        }
    }

    /// The limits setpoints are checked against.
    pub fn limits(&self) -> &SetpointLimits {
        &self.limits
    }

    /// Validates `req` with no receiver clock to compare its stamp with (the stamp is only
    /// ordered against earlier ones, for tools and tests that trust their input's clock);
    /// counts the outcome.
    pub fn validate(&mut self, req: &SetpointRequest) -> Result<ValidSetpoint, Rejection> {
        self.judge(req, None, true)
    }

    /// Validates `req` received when the driver's clock read `receiver_now_utime` (`None`:
    /// before its first step); counts the outcome. Without a receiver clock a stamp cannot be
    /// judged, so it is not kept as the high-water mark: a forged far-future setpoint before
    /// the first step cannot make the real ones look old.
    pub fn validate_at(
        &mut self,
        req: &SetpointRequest,
        receiver_now_utime: Option<i64>,
    ) -> Result<ValidSetpoint, Rejection> {
        self.judge(req, receiver_now_utime, receiver_now_utime.is_some())
    }

    fn judge(
        &mut self,
        req: &SetpointRequest,
        receiver_now_utime: Option<i64>,
        keep_mark: bool,
    ) -> Result<ValidSetpoint, Rejection> {
        let out = self.check(req, receiver_now_utime);
        match out {
            Ok(sp) => {
                self.accepted += 1;
                if keep_mark {
                    self.last_utime = Some(sp.utime);
                }
            }
            Err(r) => {
                if let Some(c) = self.rejected.get_mut(r.index()) {
                    *c += 1;
                }
            }
        }
        out
    }

    fn check(
        &self,
        req: &SetpointRequest,
        receiver_now_utime: Option<i64>,
    ) -> Result<ValidSetpoint, Rejection> {
        if req.robot_id != self.robot_id {
            return Err(Rejection::WrongRobot);
        }
        let mode = Mode::from_wire(req.mode).ok_or(Rejection::UnknownMode)?;
        let all_finite = req
            .position_in_world_m
            .iter()
            .chain(req.velocity_in_world_m_s.iter())
            .chain([req.heading_rad, req.max_speed_m_s].iter())
            .all(|v| v.is_finite());
        if !all_finite {
            return Err(Rejection::NonFinite);
        }
        if !bus::stamp::within_clock(
            req.utime,
            receiver_now_utime,
            self.limits.max_stamp_ahead_us,
        ) {
            return Err(Rejection::AheadOfClock);
        }
        if self.last_utime.is_some_and(|last| req.utime < last) {
            return Err(Rejection::OutOfOrder);
        }
        let position = Vector3::from(req.position_in_world_m);
        let velocity = Vector3::from(req.velocity_in_world_m_s);
        let max = self.limits.max_speed_m_s;
        match mode {
            Mode::Position => {
                let inside = (0..3).all(|i| {
                    position[i] >= self.limits.position_min_m[i]
                        && position[i] <= self.limits.position_max_m[i]
                });
                if !inside {
                    return Err(Rejection::PositionOutOfBounds);
                }
                if !(req.max_speed_m_s > 0.0 && req.max_speed_m_s <= max) {
                    return Err(Rejection::BadMaxSpeed);
                }
                // The feed-forward (the target's own velocity) is bounded like a VELOCITY.
                if velocity.norm() > max {
                    return Err(Rejection::SpeedTooHigh);
                }
            }
            Mode::Velocity => {
                if velocity.norm() > max {
                    return Err(Rejection::SpeedTooHigh);
                }
            }
            Mode::Hold | Mode::Stop => {}
        }
        Ok(ValidSetpoint {
            utime: req.utime,
            mode,
            position_in_world_m: position,
            velocity_in_world_m_s: velocity,
            heading_rad: wrap_angle(req.heading_rad),
            max_speed_m_s: if mode == Mode::Position {
                req.max_speed_m_s
            } else {
                max
            },
        })
    }

    /// Setpoints accepted so far.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Setpoints rejected for `reason` so far.
    pub fn rejected(&self, reason: Rejection) -> u64 {
        self.rejected.get(reason.index()).copied().unwrap_or(0)
    }

    /// All rejections.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// (counter name, value) for every rejection reason.
    pub fn counters(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        Rejection::ALL
            .iter()
            .map(move |r| (r.counter_name(), self.rejected(*r)))
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pos(x: f64, speed: f64) -> SetpointRequest {
        SetpointRequest {
            utime: 1,
            robot_id: 3,
            mode: 0,
            position_in_world_m: [x, 0.0, -1.0],
            max_speed_m_s: speed,
            ..Default::default()
        }
    }

    #[test]
    fn accepts_good_and_counts_each_rejection() {
        let mut v = SetpointValidator::new(3, SetpointLimits::default());
        assert!(v.validate(&pos(10.0, 0.3)).is_ok());
        assert_eq!(v.validate(&pos(f64::NAN, 0.3)), Err(Rejection::NonFinite));
        assert_eq!(
            v.validate(&pos(f64::INFINITY, 0.3)),
            Err(Rejection::NonFinite)
        );
        assert_eq!(
            v.validate(&pos(501.0, 0.3)),
            Err(Rejection::PositionOutOfBounds)
        );
        assert_eq!(v.validate(&pos(1.0, 0.0)), Err(Rejection::BadMaxSpeed));
        assert_eq!(v.validate(&pos(1.0, 0.6)), Err(Rejection::BadMaxSpeed));
        let mut other = pos(1.0, 0.3);
        other.robot_id = 4;
        assert_eq!(v.validate(&other), Err(Rejection::WrongRobot));
        let mut mode = pos(1.0, 0.3);
        mode.mode = 9;
        assert_eq!(v.validate(&mode), Err(Rejection::UnknownMode));
        let mut fast = pos(1.0, 0.3);
        fast.mode = 1;
        fast.velocity_in_world_m_s = [0.4, 0.4, 0.0];
        assert_eq!(v.validate(&fast), Err(Rejection::SpeedTooHigh));
        let mut old = pos(1.0, 0.3);
        old.utime = 0;
        assert_eq!(v.validate(&old), Err(Rejection::OutOfOrder));
        assert_eq!(v.accepted(), 1);
        assert_eq!(v.rejected_total(), 9);
        assert_eq!(v.rejected(Rejection::NonFinite), 2);
        assert_eq!(v.rejected(Rejection::BadMaxSpeed), 2);
    }

    #[test]
    fn heading_is_wrapped() {
        let mut v = SetpointValidator::new(3, SetpointLimits::default());
        let mut r = pos(0.0, 0.1);
        r.heading_rad = 3.0 * std::f64::consts::PI;
        let sp = v.validate(&r).unwrap();
        assert!((sp.heading_rad() - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn a_future_stamp_is_refused_and_never_becomes_the_high_water_mark() {
        let mut v = SetpointValidator::new(3, SetpointLimits::default());
        let at = |utime| SetpointRequest {
            utime,
            ..pos(1.0, 0.3)
        };
        let now = Some(10_000_000);
        assert!(v.validate_at(&at(9_990_000), now).is_ok());
        for forged in [1i64 << 62, 10_000_000 + 300_000_000, 11_000_001, -1] {
            assert_eq!(
                v.validate_at(&at(forged), now),
                Err(Rejection::AheadOfClock)
            );
        }
        // Real setpoints go on being accepted, up to the tolerance ahead of the clock.
        assert!(v.validate_at(&at(10_000_000), now).is_ok());
        assert!(v.validate_at(&at(11_000_000), now).is_ok());
        assert_eq!(v.rejected(Rejection::AheadOfClock), 4);
        assert_eq!(v.rejected(Rejection::OutOfOrder), 0);
    }
}
