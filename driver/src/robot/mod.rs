//! The robot driver node: one robot's devices on the bus.
//!
//! [`RobotDriver`] is stepped by the time it is given ([`RobotDriver::step`]) and never reads
//! a clock. Each step it
//! 1. lets the backend advance ([`Backend::advance_to`]),
//! 2. reads the newest due IMU sample (published on `SHOAL_IMU_<id>`, fed to the pose filter),
//! 3. polls the obstacle feed (valid reports published on `SHOAL_OBSTACLE_<id>`, at most
//!    once per `obstacle_min_interval_us` per obstacle),
//! 4. on the 50 Hz control grid runs validation-checked setpoint -> controller -> allocation
//!    -> actuators, publishing what it commanded on `SHOAL_THRUST_<id>` / `SHOAL_SERVO_<id>`,
//! 5. publishes `SHOAL_POSE_<id>` at 20 Hz and the `SHOAL_STATUS_<id>` heartbeat at 5 Hz.
//!
//! Setpoints arrive through [`RobotDriver::handle_setpoint`] (or the [`crate::node`] adapter for the
//! bus). **Failsafe**: once a setpoint has been accepted, if none is accepted for longer than
//! `setpoint_timeout_us`, the next control tick commands zero thrust, resets the controller
//! and the status reports `failsafe = true` with `FAULT_SETPOINT_TIMEOUT`; the first fresh
//! setpoint resumes control on the next tick. Thrust is also zero while the IMU is stale.
//!
//! **Safety layer** ([`crate::safety`]): the desired velocity of every control tick passes
//! the robot's own pillar and teammate barriers before the velocity loop. It knows the pillars
//! from its own feed and the planner's fused `SHOAL_OBSTACLES` ([`RobotDriver::handle_obstacles`]),
//! the teammates from their `SHOAL_POSE_<id>` ([`RobotDriver::handle_pose`]) and which of them
//! are faulty from `SHOAL_FORMATION`.
//!
//! **Dead thrusters**: with a backend that reports thruster feedback
//! ([`Backend::thruster_feedback`]), a thruster commanded a real thrust that reads neither
//! thrust nor current for half a second sets `FAULT_THRUSTER` ([`thruster_watch`]).

mod config;
mod counters;
mod status;

pub use config::DriverConfig;
pub use counters::Counters;

use crate::allocation::{Allocator, Wrench};
use crate::control::{Controller, PoseEstimate};
use crate::convert;
use crate::error::Result;
use crate::pose::{PoseFilter, SampleUse};
use crate::safety::SafetyLayer;
use crate::setpoint::{Rejection, SetpointValidator, ValidSetpoint};
use crate::{propulsion_watch, throttle, thruster_watch};
use hal::backend::Backend;
use hal::imu::Imu;
use hal::obstacles::ObstacleFeed;
use hal::servos::{Servos, NUM_SERVOS};
use hal::thrusters::{Thrusters, NUM_THRUSTERS};
use hal::DeviceError;
use lcm_types::shoal::{
    FormationState, ImuSample, ObstacleList, ObstacleReport, Pose, RobotStatus, ServoCommand,
    Setpoint, ThrusterCommand,
};
use lcm_types::{EncodeError, Message};
use nalgebra::{UnitQuaternion, Vector2};
use std::collections::HashMap;

/// Transient faults (bad setpoint, device errors) stay flagged this long after the last one.
pub const FAULT_HOLD_US: i64 = 1_000_000;
/// Longest control step fed to the controller, s (after a pause in the clock).
pub const MAX_CONTROL_DT_S: f64 = 0.25;
/// Most obstacle ids remembered for rate limiting before old ones are forgotten.
const MAX_TRACKED_OBSTACLES: usize = 4096;

/// One message the driver wants published.
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    /// An IMU sample the pose filter took, for `SHOAL_IMU_<id>`.
    Imu(ImuSample),
    /// The pose estimate, for `SHOAL_POSE_<id>` (20 Hz by default).
    Pose(Pose),
    /// An obstacle reading of the robot's own feed, valid and rate-limited, for
    /// `SHOAL_OBSTACLE_<id>`.
    Obstacle(ObstacleReport),
    /// The heartbeat (health, faults, counters), for `SHOAL_STATUS_<id>` (5 Hz by default).
    Status(RobotStatus),
    /// The thrusts commanded at a control tick, for `SHOAL_THRUST_<id>`.
    Thrust(ThrusterCommand),
    /// The servo angles commanded at a control tick, for `SHOAL_SERVO_<id>`.
    Servo(ServoCommand),
}

impl Outgoing {
    /// The channel for robot `robot_id`.
    pub fn channel(&self, robot_id: i32) -> String {
        use lcm_types::channels;
        match self {
            Outgoing::Imu(_) => channels::IMU.name(robot_id),
            Outgoing::Pose(_) => channels::POSE.name(robot_id),
            Outgoing::Obstacle(_) => channels::OBSTACLE.name(robot_id),
            Outgoing::Status(_) => channels::STATUS.name(robot_id),
            Outgoing::Thrust(_) => channels::THRUST.name(robot_id),
            Outgoing::Servo(_) => channels::SERVO.name(robot_id),
        }
    }

    /// The encoded message.
    pub fn encode(&self) -> std::result::Result<Vec<u8>, EncodeError> {
        match self {
            Outgoing::Imu(m) => m.encode(),
            Outgoing::Pose(m) => m.encode(),
            Outgoing::Obstacle(m) => m.encode(),
            Outgoing::Status(m) => m.encode(),
            Outgoing::Thrust(m) => m.encode(),
            Outgoing::Servo(m) => m.encode(),
        }
    }
}

/// Times of the last occurrence of each transient fault.
#[derive(Debug, Clone, Default)]
struct FaultTimes {
    bad_setpoint: Option<i64>,
    imu_error: Option<i64>,
    obstacle_error: Option<i64>,
    thruster_error: Option<i64>,
    backend_error: Option<i64>,
}

/// The robot driver node over any [`Backend`]. See the module docs.
pub struct RobotDriver<B: Backend> {
    backend: B,
    config: DriverConfig,
    validator: SetpointValidator,
    controller: Controller,
    safety: SafetyLayer,
    allocator: Allocator,
    pose: PoseFilter,
    orientation: UnitQuaternion<f64>,
    setpoint: Option<ValidSetpoint>,
    last_setpoint_rx_utime: Option<i64>,
    /// A setpoint arrived before the first step: its receive time is that step's time.
    setpoint_rx_pending: bool,
    last_imu_rx_utime: Option<i64>,
    faults: FaultTimes,
    warnings: throttle::DriverWarnings,
    failsafe: bool,
    now_utime: Option<i64>,
    last_control_utime: Option<i64>,
    next_control_utime: i64,
    next_pose_utime: i64,
    next_status_utime: i64,
    seq: i64,
    role: i8,
    last_obstacle_pub: HashMap<i32, i64>,
    /// utime of the latest fused obstacle list taken.
    obstacle_list_utime: Option<i64>,
    last_thrust_n: [f64; NUM_THRUSTERS],
    last_angle_rad: [f64; NUM_SERVOS],
    thruster_watch: thruster_watch::ThrusterWatch,
    propulsion_watch: propulsion_watch::PropulsionWatch,
    /// The acceleration of the newest IMU sample not yet given to the propulsion watch.
    unwatched_accel_in_body_m_s2: Option<nalgebra::Vector3<f64>>,
    pub(crate) counters: Counters,
    outbox: Vec<Outgoing>,
}

impl<B: Backend> RobotDriver<B> {
    /// A driver for `config.robot_id` over `backend`. Validates the whole configuration.
    pub fn new(backend: B, config: DriverConfig) -> Result<Self> {
        config.validate()?;
        let allocator = Allocator::new(config.geometry.clone())?;
        let controller = Controller::new(config.control.clone())?;
        let safety = SafetyLayer::new(config.robot_id, config.safety.clone());
        Ok(Self {
            safety,
            validator: SetpointValidator::new(config.robot_id, config.limits.clone()),
            pose: PoseFilter::new(config.velocity_time_constant_s),
            backend,
            controller,
            allocator,
            orientation: UnitQuaternion::identity(),
            setpoint: None,
            last_setpoint_rx_utime: None,
            setpoint_rx_pending: false,
            last_imu_rx_utime: None,
            faults: FaultTimes::default(),
            warnings: throttle::DriverWarnings::default(),
            failsafe: false,
            now_utime: None,
            last_control_utime: None,
            next_control_utime: i64::MIN,
            next_pose_utime: i64::MIN,
            next_status_utime: i64::MIN,
            seq: 0,
            role: RobotStatus::ROLE_IDLE,
            last_obstacle_pub: HashMap::new(),
            obstacle_list_utime: None,
            last_thrust_n: [0.0; NUM_THRUSTERS],
            last_angle_rad: [0.0; NUM_SERVOS],
            thruster_watch: thruster_watch::ThrusterWatch::default(),
            propulsion_watch: propulsion_watch::PropulsionWatch::new(config.propulsion.clone()),
            unwatched_accel_in_body_m_s2: None,
            counters: Counters::default(),
            outbox: Vec::new(),
            config,
        })
    }

    /// The (validated) configuration the driver runs with.
    pub fn config(&self) -> &DriverConfig {
        &self.config
    }
    /// The robot's id, `config().robot_id`.
    pub fn robot_id(&self) -> i32 {
        self.config.robot_id
    }
    /// The backend whose devices the driver commands and reads.
    pub fn backend(&self) -> &B {
        &self.backend
    }
    /// The backend, mutably (e.g. to inject a fault in a simulated world).
    pub fn backend_mut(&mut self) -> &mut B {
        &mut self.backend
    }
    /// Everything counted since the driver was made, as published in the status.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }
    /// The setpoint validator, with its per-reason rejection counts.
    pub fn validator(&self) -> &SetpointValidator {
        &self.validator
    }
    /// True while the failsafe holds the thrusters at zero.
    pub fn failsafe(&self) -> bool {
        self.failsafe
    }
    /// The latest time given to [`Self::step`].
    pub fn now_utime(&self) -> Option<i64> {
        self.now_utime
    }
    /// The setpoint in force (last accepted), if any.
    pub fn setpoint(&self) -> Option<&ValidSetpoint> {
        self.setpoint.as_ref()
    }
    /// The pose estimate, if any IMU sample has been used.
    pub fn pose(&self) -> Option<PoseEstimate> {
        self.pose.estimate()
    }
    /// The thrusts last sent to the thrusters, N.
    pub fn last_thrust_n(&self) -> [f64; NUM_THRUSTERS] {
        self.last_thrust_n
    }
    /// The angles last sent to the servos, rad.
    pub fn last_angle_rad(&self) -> [f64; NUM_SERVOS] {
        self.last_angle_rad
    }

    /// Whether a message stamped `utime` may be ordered against this driver's clock: not
    /// negative and at most `limits.max_stamp_ahead_us` ahead of it ([`bus::stamp`]).
    pub fn stamp_within_clock(&self, utime: i64) -> bool {
        bus::stamp::within_clock(utime, self.now_utime, self.config.limits.max_stamp_ahead_us)
    }

    /// Checks and (if valid) adopts a setpoint, received at the driver's current time (the
    /// last time given to [`Self::step`]; before the first step, at that step's time). The
    /// message's own `utime` orders setpoints but never extends their freshness, so a
    /// sender with a skewed clock cannot hold off the failsafe.
    pub fn handle_setpoint(&mut self, msg: &Setpoint) -> std::result::Result<(), Rejection> {
        match self
            .validator
            .validate_at(&convert::setpoint_request(msg), self.now_utime)
        {
            Ok(sp) => {
                self.counters.setpoints_accepted += 1;
                self.setpoint = Some(sp);
                match self.now_utime {
                    Some(now) => self.last_setpoint_rx_utime = Some(now),
                    None => self.setpoint_rx_pending = true,
                }
                Ok(())
            }
            Err(r) => {
                tracing::debug!(robot = self.config.robot_id, reason = %r, "setpoint rejected");
                self.faults.bad_setpoint = Some(self.now_utime.unwrap_or(0));
                Err(r)
            }
        }
    }

    /// Decodes and handles a raw `setpoint_t`; undecodable bytes are counted and skipped.
    pub fn handle_setpoint_bytes(&mut self, data: &[u8]) {
        match Setpoint::decode(data) {
            Ok(m) => {
                let _ = self.handle_setpoint(&m);
            }
            Err(e) => {
                self.counters.setpoint_decode_errors += 1;
                tracing::debug!(robot = self.config.robot_id, error = %e, "bad setpoint bytes");
                self.faults.bad_setpoint = Some(self.now_utime.unwrap_or(0));
            }
        }
    }

    /// The safety layer (what it knows and counted).
    pub fn safety(&self) -> &SafetyLayer {
        &self.safety
    }

    /// A teammate's pose, for the safety layer (this robot's own is ignored). A pose stamped
    /// further ahead of this driver's clock than the layer's pose timeout is ignored (it
    /// would hold off the staleness rule), as is any pose before the first step.
    pub fn handle_pose(&mut self, p: &Pose) {
        if p.robot_id == self.config.robot_id {
            return;
        }
        let finite = p
            .position_in_world_m
            .iter()
            .chain(&p.velocity_in_world_m_s)
            .chain([&p.heading_rad, &p.yaw_rate_rad_s, &p.position_std_m])
            .all(|v| v.is_finite())
            && p.position_std_m >= 0.0;
        if !finite {
            self.counters.pose_in.invalid_values += 1;
            return;
        }
        let tolerance_us = (self.config.safety.pose_timeout_s * 1e6) as i64;
        let ahead = self
            .now_utime
            .is_none_or(|now| p.utime > now.saturating_add(tolerance_us));
        if ahead {
            self.counters.pose_in.bad_utimes += 1;
            return;
        }
        if self
            .safety
            .last_pose_utime(p.robot_id)
            .is_some_and(|t| p.utime < t)
        {
            self.counters.pose_in.stale_messages += 1;
            return;
        }
        self.safety.observe_teammate(
            p.robot_id,
            p.utime,
            Vector2::new(p.position_in_world_m[0], p.position_in_world_m[1]),
            Vector2::new(p.velocity_in_world_m_s[0], p.velocity_in_world_m_s[1]),
            p.position_std_m,
        );
    }

    /// The planner's fused obstacles, for the safety layer. A list older than the last one
    /// taken is counted stale and ignored; entries with non-finite values or a negative
    /// radius are skipped (the list counted invalid once).
    pub fn handle_obstacles(&mut self, list: &ObstacleList) {
        if !self.stamp_within_clock(list.utime) {
            self.counters.obstacle_list_in.bad_utimes += 1;
            return;
        }
        if self.obstacle_list_utime.is_some_and(|t| list.utime < t) {
            self.counters.obstacle_list_in.stale_messages += 1;
            return;
        }
        self.obstacle_list_utime = Some(list.utime);
        let valid = |o: &ObstacleReport| {
            o.position_in_world_m.iter().all(|v| v.is_finite())
                && o.radius_m.is_finite()
                && o.radius_m >= 0.0
        };
        if !list.obstacles.iter().all(valid) {
            self.counters.obstacle_list_in.invalid_values += 1;
        }
        for o in list.obstacles.iter().filter(|o| valid(o)) {
            self.safety.observe_obstacle(
                o.obstacle_id,
                Vector2::from(o.position_in_world_m),
                o.radius_m,
                o.utime,
            );
        }
    }

    /// Takes this robot's role from the formation state, and the faulty robots for the
    /// safety layer.
    pub fn handle_formation(&mut self, f: &FormationState) {
        self.safety.set_faulty(
            f.ranks
                .iter()
                .zip(&f.fault_flags)
                .filter(|(_, flags)| **flags != 0)
                .map(|(r, _)| *r),
        );
        let id = self.config.robot_id;
        self.role = match f.ranks.iter().position(|r| *r == id) {
            None => RobotStatus::ROLE_IDLE,
            Some(i) if f.fault_flags.get(i).is_some_and(|flags| *flags != 0) => {
                RobotStatus::ROLE_FAULTY
            }
            Some(_) if f.leader_id == id => RobotStatus::ROLE_LEADER,
            Some(_) => RobotStatus::ROLE_FOLLOWER,
        };
    }

    /// Runs everything due at `now_utime` and returns what to publish, in order.
    /// Time going backwards is counted and the step ignored.
    pub fn step(&mut self, now_utime: i64) -> Vec<Outgoing> {
        if self.now_utime.is_some_and(|prev| now_utime < prev) {
            self.counters.clock_in.stale_messages += 1;
            return Vec::new();
        }
        self.now_utime = Some(now_utime);
        if std::mem::take(&mut self.setpoint_rx_pending) {
            self.last_setpoint_rx_utime = Some(now_utime);
        }
        if let Err(e) = self.backend.advance_to(now_utime) {
            self.counters.backend_errors += 1;
            self.faults.backend_error = Some(now_utime);
            if let Some(suppressed) = self.warnings.backend.allow(now_utime) {
                tracing::warn!(robot = self.config.robot_id, error = %e, suppressed, "backend advance failed");
            }
        }
        self.read_imu(now_utime);
        self.read_obstacles(now_utime);
        if now_utime >= self.next_control_utime {
            let period_s = self.config.control_period_us as f64 * 1e-6;
            let dt_s = match self.last_control_utime {
                Some(last) => ((now_utime - last) as f64 * 1e-6).clamp(1e-6, MAX_CONTROL_DT_S),
                None => period_s,
            };
            self.control_tick(now_utime, dt_s);
            self.last_control_utime = Some(now_utime);
            self.next_control_utime = next_slot(
                self.next_control_utime,
                self.config.control_period_us,
                now_utime,
            );
        }
        if now_utime >= self.next_pose_utime {
            if let Some(p) = self.pose.estimate() {
                let msg =
                    convert::pose_to_msg(self.config.robot_id, &p, self.pose.position_std_m());
                self.outbox.push(Outgoing::Pose(msg));
            }
            self.next_pose_utime =
                next_slot(self.next_pose_utime, self.config.pose_period_us, now_utime);
        }
        if now_utime >= self.next_status_utime {
            let status = self.status(now_utime);
            self.seq += 1;
            self.outbox.push(Outgoing::Status(status));
            self.next_status_utime = next_slot(
                self.next_status_utime,
                self.config.status_period_us,
                now_utime,
            );
        }
        std::mem::take(&mut self.outbox)
    }

    fn read_imu(&mut self, now: i64) {
        let result = self.backend.devices().imu.read_sample(now);
        match result {
            // A sample from the future (a forged or corrupt stamp) would become the pose's
            // time and make every real sample after it stale.
            Ok(Some(reading)) if !self.stamp_within_clock(reading.utime) => {
                self.counters.imu_ahead_of_clock += 1;
            }
            Ok(Some(reading)) => match self.pose.update(&reading) {
                SampleUse::Used => {
                    self.counters.imu_samples += 1;
                    self.last_imu_rx_utime = Some(now);
                    self.orientation = reading.orientation_body_to_world;
                    self.unwatched_accel_in_body_m_s2 = Some(reading.linear_accel_in_body_m_s2);
                    let msg = hal_lcm::imu_to_msg(self.config.robot_id, &reading);
                    self.outbox.push(Outgoing::Imu(msg));
                }
                SampleUse::Stale | SampleUse::NonFinite => {
                    self.counters.imu_bad_samples += 1;
                }
            },
            Ok(None) => {}
            Err(e) => {
                self.counters.imu_errors += 1;
                self.faults.imu_error = Some(now);
                if let Some(suppressed) = self.warnings.imu.allow(now) {
                    tracing::warn!(robot = self.config.robot_id, error = %e, kind = %e.kind(), suppressed, "imu read failed");
                }
            }
        }
    }

    fn read_obstacles(&mut self, now: i64) {
        let result = self.backend.devices().obstacles.poll_reports(now);
        let readings = match result {
            Ok(r) => r,
            Err(e) => {
                self.counters.obstacle_errors += 1;
                self.faults.obstacle_error = Some(now);
                if let Some(suppressed) = self.warnings.obstacles.allow(now) {
                    tracing::warn!(robot = self.config.robot_id, error = %e, kind = %e.kind(), suppressed, "obstacle poll failed");
                }
                return;
            }
        };
        for r in readings {
            if !r.is_valid() {
                self.counters.obstacle_invalid += 1;
                continue;
            }
            if !self.stamp_within_clock(r.utime) {
                self.counters.obstacle_ahead_of_clock += 1;
                continue;
            }
            let due = self
                .last_obstacle_pub
                .get(&r.obstacle_id)
                .is_none_or(|last| now - last >= self.config.obstacle_min_interval_us);
            if !due {
                self.counters.obstacle_rate_limited += 1;
                continue;
            }
            if self.last_obstacle_pub.len() >= MAX_TRACKED_OBSTACLES {
                let keep_after = now - self.config.obstacle_min_interval_us;
                self.last_obstacle_pub.retain(|_, t| *t >= keep_after);
            }
            self.last_obstacle_pub.insert(r.obstacle_id, now);
            self.counters.obstacle_reports += 1;
            // The safety layer acts on what the driver publishes, so a replay of its log
            // gives its safety layer the same pillars.
            self.safety
                .observe_obstacle(r.obstacle_id, r.position_in_world_m, r.radius_m, r.utime);
            self.outbox
                .push(Outgoing::Obstacle(hal_lcm::obstacle_to_msg(
                    self.config.robot_id,
                    &r,
                )));
        }
    }

    fn control_tick(&mut self, now: i64, dt_s: f64) {
        self.counters.control_ticks += 1;
        let fresh = self
            .last_setpoint_rx_utime
            .is_some_and(|rx| now - rx <= self.config.setpoint_timeout_us);
        if self.setpoint.is_some() && !fresh {
            if !self.failsafe {
                self.failsafe = true;
                self.counters.failsafe_entries += 1;
                tracing::warn!(
                    robot = self.config.robot_id,
                    now,
                    "setpoint timeout: failsafe, thrusters to zero"
                );
            }
        } else if self.failsafe {
            self.failsafe = false;
            tracing::info!(
                robot = self.config.robot_id,
                now,
                "setpoints back: failsafe cleared"
            );
        }
        let imu_fresh = self.imu_fresh(now);
        // A backend whose link to the robot is down gets zero thrust (host failsafe).
        let link_down = self.backend.link().is_some_and(|l| !l.link_up());
        let active = if self.failsafe || !imu_fresh || link_down {
            None
        } else {
            self.setpoint
        };
        let pose = self.pose.estimate();
        let mut thrust_n = [0.0; NUM_THRUSTERS];
        let mut angle_rad = self.allocator.angles_rad();
        match (active, pose) {
            (Some(sp), Some(pose)) => match self.controlled(now, &sp, &pose, dt_s) {
                Ok(out) => {
                    let force_in_body_n = self.orientation.inverse() * out.force_in_world_n;
                    let wrench = Wrench::new(force_in_body_n, out.yaw_torque_nm);
                    match self.allocator.allocate(&wrench, dt_s) {
                        Ok(a) => {
                            if a.saturated() {
                                self.counters.saturated_ticks += 1;
                            }
                            self.controller.set_saturated(a.saturated());
                            thrust_n = a.thrust_n;
                            angle_rad = a.angle_rad;
                        }
                        Err(e) => {
                            self.counters.actuator_guard_trips += 1;
                            if let Some(suppressed) = self.warnings.allocation.allow(now) {
                                tracing::warn!(robot = self.config.robot_id, error = %e, suppressed, "allocation refused");
                            }
                        }
                    }
                }
                Err(e) => {
                    self.counters.actuator_guard_trips += 1;
                    if let Some(suppressed) = self.warnings.controller.allow(now) {
                        tracing::warn!(robot = self.config.robot_id, error = %e, suppressed, "controller refused");
                    }
                }
            },
            _ => self.controller.reset(),
        }
        if !self.within_limits(&thrust_n, &angle_rad) {
            // Cannot happen by construction; the guard makes sure nothing bad reaches a device.
            self.counters.actuator_guard_trips += 1;
            thrust_n = [0.0; NUM_THRUSTERS];
            angle_rad = self.last_angle_rad;
        }
        self.watch_thrusters(now);
        self.watch_propulsion(now);
        self.command(now, thrust_n, angle_rad);
    }

    /// The controller's output for `sp`, its desired velocity made safe by the safety layer.
    fn controlled(
        &mut self,
        now: i64,
        sp: &ValidSetpoint,
        pose: &PoseEstimate,
        dt_s: f64,
    ) -> Result<crate::control::ControlOutput> {
        let safety = &mut self.safety;
        let own = crate::safety::OwnState {
            position_m: Vector2::new(pose.position_in_world_m.x, pose.position_in_world_m.y),
            velocity_m_s: Vector2::new(pose.velocity_in_world_m_s.x, pose.velocity_in_world_m_s.y),
            position_std_m: self.pose.position_std_m(),
        };
        self.controller
            .update_with(Some(sp), pose, dt_s, |v| safety.filter(now, &own, v))
    }

    /// Compares the thrust commanded last tick with the feedback (see [`thruster_watch`]).
    fn watch_thrusters(&mut self, now: i64) {
        match self.backend.thruster_feedback() {
            Some(Ok(m)) => {
                let max = self.config.geometry.max_thrust_n;
                if let Some(k) = self.thruster_watch.update(
                    now,
                    &self.last_thrust_n,
                    &m.thrust_n,
                    &m.current_a,
                    max,
                ) {
                    self.faults.thruster_error = Some(now);
                    if let Some(suppressed) = self.warnings.thrusters.allow(now) {
                        tracing::warn!(
                            robot = self.config.robot_id,
                            thruster = k,
                            suppressed,
                            "thruster commanded but its feedback reads no thrust"
                        );
                    }
                }
            }
            Some(Err(_)) | None => self.thruster_watch.reset(),
        }
    }

    /// Compares the response to the thrust commanded last tick with the model
    /// (see [`propulsion_watch`]).
    fn watch_propulsion(&mut self, now: i64) {
        let accel = self.unwatched_accel_in_body_m_s2.take();
        let Some(pose) = self.pose.estimate() else {
            return;
        };
        if !self.imu_fresh(now) {
            self.propulsion_watch.reset();
            return;
        }
        let at = Vector2::new(pose.position_in_world_m.x, pose.position_in_world_m.y);
        let normals = self
            .safety
            .contact_normals(now, at, self.config.propulsion.contact_gap_m);
        // A pump the thruster watch knows is dead produces nothing: the model knows it too.
        let mut thrust_n = self.last_thrust_n;
        for (t, dead) in thrust_n.iter_mut().zip(self.thruster_watch.dead()) {
            if dead {
                *t = 0.0;
            }
        }
        let sample = propulsion_watch::PropulsionSample {
            now_us: now,
            thrust_n,
            angle_rad: self.last_angle_rad,
            orientation: self.orientation,
            accel_in_body_m_s2: accel,
            position_in_world_m: at,
            velocity_in_world_m_s: Vector2::new(
                pose.velocity_in_world_m_s.x,
                pose.velocity_in_world_m_s.y,
            ),
            contact_normals: &normals,
        };
        if self.propulsion_watch.update(&self.config.geometry, &sample) {
            self.counters.propulsion_alarms += 1;
            tracing::warn!(
                robot = self.config.robot_id,
                now,
                "propulsion fault: the robot does not respond to its thrust"
            );
        }
    }

    /// True while the propulsion watch's alarm stands.
    pub fn propulsion_fault(&self) -> bool {
        self.propulsion_watch.faulty()
    }

    fn within_limits(
        &self,
        thrust_n: &[f64; NUM_THRUSTERS],
        angle_rad: &[f64; NUM_SERVOS],
    ) -> bool {
        let g = &self.config.geometry;
        thrust_n
            .iter()
            .all(|t| t.is_finite() && t.abs() <= g.max_thrust_n)
            && angle_rad.iter().enumerate().all(|(i, a)| {
                let lim = if i % 2 == 0 {
                    g.azimuth_limit_rad
                } else {
                    g.elevation_limit_rad
                };
                a.is_finite() && a.abs() <= lim
            })
    }

    fn command(&mut self, now: i64, thrust_n: [f64; NUM_THRUSTERS], angle_rad: [f64; NUM_SERVOS]) {
        let devices = self.backend.devices();
        let servo_result = devices.servos.set_angles_rad(angle_rad);
        let thrust_result = devices.thrusters.set_thrusts_n(thrust_n);
        if let Err(e) = servo_result {
            self.counters.servo_errors += 1;
            self.faults.thruster_error = Some(now);
            if let Some(suppressed) = self.warnings.servos.allow(now) {
                tracing::warn!(robot = self.config.robot_id, error = %e, kind = %e.kind(), suppressed, "servo command failed");
            }
        }
        if let Err(e) = thrust_result {
            self.counters.thruster_errors += 1;
            self.faults.thruster_error = Some(now);
            if let Some(suppressed) = self.warnings.thrusters.allow(now) {
                tracing::warn!(robot = self.config.robot_id, error = %e, kind = %e.kind(), suppressed, "thruster command failed");
            }
        }
        self.last_thrust_n = thrust_n;
        self.last_angle_rad = angle_rad;
        let robot_id = self.config.robot_id;
        self.outbox.push(Outgoing::Thrust(ThrusterCommand {
            utime: now,
            robot_id,
            thrust_n,
        }));
        self.outbox.push(Outgoing::Servo(ServoCommand {
            utime: now,
            robot_id,
            angle_rad,
        }));
    }

    fn imu_fresh(&self, now: i64) -> bool {
        self.last_imu_rx_utime
            .is_some_and(|t| now - t <= self.config.imu_timeout_us)
    }
}

/// The first slot of the grid `start + k * period` strictly after `now`
/// (or `now + period` when there is no grid yet).
fn next_slot(start: i64, period: i64, now: i64) -> i64 {
    if start == i64::MIN || now < start {
        return now.saturating_add(period);
    }
    let k = (now - start) / period + 1;
    start.saturating_add(k.saturating_mul(period))
}

#[cfg(test)]
mod tests {
    use super::next_slot;

    #[test]
    fn schedule_keeps_its_grid() {
        assert_eq!(next_slot(i64::MIN, 20, 5), 25);
        assert_eq!(next_slot(0, 20, 0), 20);
        assert_eq!(next_slot(0, 20, 20), 40);
        assert_eq!(next_slot(0, 20, 39), 40);
        assert_eq!(next_slot(0, 20, 101), 120);
    }
}
