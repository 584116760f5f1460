//! Driver configuration.

use crate::control::ControlConfig;
use crate::error::{Error, Result};
use crate::propulsion_watch::PropulsionWatchConfig;
use crate::safety::SafetyConfig;
use crate::setpoint::SetpointLimits;
use hal::geometry::Geometry;

/// Rates, timeouts and the parts' configurations. Times in microseconds of message time.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// The robot's id (>= 0): the `<id>` of its channels; setpoints for another id are
    /// rejected.
    pub robot_id: i32,
    /// Controller period. Default 20 000 µs (50 Hz).
    pub control_period_us: i64,
    /// `SHOAL_POSE_<id>` period. Default 50 000 µs (20 Hz).
    pub pose_period_us: i64,
    /// `SHOAL_STATUS_<id>` heartbeat period. Default 200 000 µs (5 Hz).
    pub status_period_us: i64,
    /// Failsafe: thrusters to zero when no setpoint was accepted for longer than this.
    /// Default 300 000 µs.
    pub setpoint_timeout_us: i64,
    /// IMU fault (and thrusters to zero) when no usable IMU sample for longer than this.
    /// Default 500 000 µs.
    pub imu_timeout_us: i64,
    /// Least time between two reports of the same obstacle. Default 100 000 µs (10 Hz).
    pub obstacle_min_interval_us: i64,
    /// Time constant of the velocity low-pass in the pose filter, s. Default 0.2.
    pub velocity_time_constant_s: f64,
    /// Thruster placement, thrust and servo limits the allocation works with.
    pub geometry: Geometry,
    /// Controller gains and plant constants ([`crate::control`]).
    pub control: ControlConfig,
    /// What a setpoint may ask for ([`crate::setpoint`]): operating box, speed, stamp
    /// tolerance.
    pub limits: SetpointLimits,
    /// The safety layer ([`crate::safety`]): pillars and teammates.
    pub safety: SafetyConfig,
    /// The propulsion watch ([`crate::propulsion_watch`]): thrust against response.
    pub propulsion: PropulsionWatchConfig,
}

impl DriverConfig {
    /// Defaults for robot `robot_id`.
    pub fn new(robot_id: i32) -> Self {
        Self {
            robot_id,
            control_period_us: 20_000,
            pose_period_us: 50_000,
            status_period_us: 200_000,
            setpoint_timeout_us: 300_000,
            imu_timeout_us: 500_000,
            obstacle_min_interval_us: 100_000,
            velocity_time_constant_s: 0.2,
            geometry: Geometry::default(),
            control: ControlConfig::default(),
            limits: SetpointLimits::default(),
            safety: SafetyConfig::default(),
            propulsion: PropulsionWatchConfig::default(),
        }
    }

    /// Checks `robot_id >= 0`, periods and timeouts in 1..=60 000 000 µs, a non-negative
    /// obstacle interval and velocity time constant, a finite operating box with min < max,
    /// a positive speed limit and a stamp tolerance in 0..=60 s, then the geometry
    /// ([`Error::Hal`]), safety, propulsion and control configurations. The first bad value
    /// is the error, naming its field.
    pub fn validate(&self) -> Result<()> {
        if self.robot_id < 0 {
            return Err(Error::Config {
                field: "driver.robot_id",
                value: self.robot_id.to_string(),
                reason: "must be >= 0".into(),
            });
        }
        for (field, v) in [
            ("driver.control_period_us", self.control_period_us),
            ("driver.pose_period_us", self.pose_period_us),
            ("driver.status_period_us", self.status_period_us),
            ("driver.setpoint_timeout_us", self.setpoint_timeout_us),
            ("driver.imu_timeout_us", self.imu_timeout_us),
        ] {
            if v <= 0 || v > 60_000_000 {
                return Err(Error::Config {
                    field,
                    value: v.to_string(),
                    reason: "must be in 1..=60000000 µs".into(),
                });
            }
        }
        if self.obstacle_min_interval_us < 0 {
            return Err(Error::Config {
                field: "driver.obstacle_min_interval_us",
                value: self.obstacle_min_interval_us.to_string(),
                reason: "must be >= 0".into(),
            });
        }
        if !(self.velocity_time_constant_s.is_finite() && self.velocity_time_constant_s >= 0.0) {
            return Err(Error::Config {
                field: "driver.velocity_time_constant_s",
                value: self.velocity_time_constant_s.to_string(),
                reason: "must be finite and >= 0".into(),
            });
        }
        let l = &self.limits;
        let box_ok = (0..3).all(|i| {
            l.position_min_m[i].is_finite()
                && l.position_max_m[i].is_finite()
                && l.position_min_m[i] < l.position_max_m[i]
        });
        if !box_ok {
            return Err(Error::Config {
                field: "driver.limits.position_min_m/position_max_m",
                value: format!("{:?} .. {:?}", l.position_min_m, l.position_max_m),
                reason: "must be finite with min < max on every axis".into(),
            });
        }
        if !(l.max_speed_m_s.is_finite() && l.max_speed_m_s > 0.0) {
            return Err(Error::Config {
                field: "driver.limits.max_speed_m_s",
                value: l.max_speed_m_s.to_string(),
                reason: "must be finite and > 0".into(),
            });
        }
        if !(0..=60_000_000).contains(&l.max_stamp_ahead_us) {
            return Err(Error::Config {
                field: "driver.limits.max_stamp_ahead_us",
                value: l.max_stamp_ahead_us.to_string(),
                reason: "must be in 0..=60000000 µs".into(),
            });
        }
        self.geometry.validate()?;
        self.safety.validate()?;
        self.propulsion.validate()?;
        self.control.validate()
    }
}
