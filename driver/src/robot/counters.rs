//! The driver's named counters (published in `robot_status_t`).

use bus::rejects::InputCounters;

/// Everything the driver counts. Names in [`Counters::named`] are the status counter names.
/// What the driver receives from the bus is counted by the shared intake
/// ([`bus::rejects`]), one [`InputCounters`] per input; [`Counters::named`] keeps the status
/// names of each (`pose_stale`, `formation_bad_utimes`, ...).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    /// Setpoints that passed validation (rejections are counted by the validator, per
    /// reason).
    pub setpoints_accepted: u64,
    /// `SHOAL_SETPOINT_<id>` payloads that did not decode.
    pub setpoint_decode_errors: u64,
    /// Control ticks run (50 Hz by default), failsafe and idle ones included.
    pub control_ticks: u64,
    /// Control ticks whose allocation had to scale the wrench down to the thrust limit.
    pub saturated_ticks: u64,
    /// Times the setpoint timeout put the robot into failsafe (one per entry, not per tick).
    pub failsafe_entries: u64,
    /// IMU samples taken by the pose filter (and published on `SHOAL_IMU_<id>`).
    pub imu_samples: u64,
    /// IMU samples ignored as stale (not newer than the last) or non-finite.
    pub imu_bad_samples: u64,
    /// IMU samples stamped further ahead of the driver's clock than the tolerance, ignored.
    pub imu_ahead_of_clock: u64,
    /// Errors the backend's IMU returned when read.
    pub imu_errors: u64,
    /// Obstacle readings published on `SHOAL_OBSTACLE_<id>`.
    pub obstacle_reports: u64,
    /// Obstacle readings refused as invalid (non-finite position or radius, negative radius).
    pub obstacle_invalid: u64,
    /// Obstacle readings stamped further ahead of the driver's clock than the tolerance.
    pub obstacle_ahead_of_clock: u64,
    /// Obstacle readings not published because the same obstacle id was reported less than
    /// `obstacle_min_interval_us` before.
    pub obstacle_rate_limited: u64,
    /// Errors the backend's obstacle feed returned when polled.
    pub obstacle_errors: u64,
    /// Thrust commands the backend's thrusters refused or failed to send.
    pub thruster_errors: u64,
    /// Servo commands the backend's servos refused or failed to send.
    pub servo_errors: u64,
    /// Failures of the backend's `advance_to` at the start of a step.
    pub backend_errors: u64,
    /// Control ticks where the controller or the allocation refused its input (NaN,
    /// infinity, a bad step) or the final check found a non-finite or out-of-limit command;
    /// zero thrust was sent instead.
    pub actuator_guard_trips: u64,
    /// `SHOAL_CLOCK` ticks, through the bus intake: `decode_errors`, `stale_messages` (a tick
    /// behind the last one: `clock_backwards`), `bad_utimes` (more than
    /// [`crate::node::MAX_CLOCK_STEP_US`] past the last one, or negative: `clock_jumps`,
    /// ignored) and `clock_resyncs` (a persistent, self-consistent disagreement adopted,
    /// reported as a fault).
    pub clock_in: InputCounters,
    /// `SHOAL_FORMATION` states: `decode_errors`, `invalid_values` (a non-finite virtual
    /// leader, ranks and flags of different lengths), `bad_utimes` (stamped further ahead of
    /// this driver's clock than the tolerance), `foreign_sources` (from a second formation
    /// node while the followed one is alive, `bus::source`) and `stale_messages` (older than
    /// the latest one taken).
    pub formation_in: InputCounters,
    /// Teammates' `SHOAL_POSE_<id>`: `decode_errors`, `id_mismatches` (the id disagrees with
    /// the channel) and `invalid_values` (non-finite values; both are `pose_invalid` in the
    /// status), `stale_messages` (older than the last one from that teammate) and
    /// `bad_utimes` (stamped further ahead of this driver's clock than the safety layer's
    /// pose timeout).
    pub pose_in: InputCounters,
    /// The fused `SHOAL_OBSTACLES` list: `decode_errors`, `invalid_values` (invalid entries),
    /// `stale_messages` (older than the last one taken) and `bad_utimes` (stamped further
    /// ahead of this driver's clock than the tolerance).
    pub obstacle_list_in: InputCounters,
    /// Times the propulsion watch raised its alarm.
    pub propulsion_alarms: u64,
    /// Packets the bus dropped on the driver's subscription by signature checks (unsigned,
    /// badly signed, replayed; with a key only).
    pub bus_auth_rejected: u64,
    /// Messages dropped because the driver's bus queue was full.
    pub bus_queue_dropped: u64,
}

impl Counters {
    /// (name, value) pairs in a fixed order.
    pub fn named(&self) -> Vec<(&'static str, u64)> {
        vec![
            ("setpoints_accepted", self.setpoints_accepted),
            ("setpoint_decode_errors", self.setpoint_decode_errors),
            ("control_ticks", self.control_ticks),
            ("saturated_ticks", self.saturated_ticks),
            ("failsafe_entries", self.failsafe_entries),
            ("imu_samples", self.imu_samples),
            ("imu_bad_samples", self.imu_bad_samples),
            ("imu_ahead_of_clock", self.imu_ahead_of_clock),
            ("imu_errors", self.imu_errors),
            ("obstacle_reports", self.obstacle_reports),
            ("obstacle_invalid", self.obstacle_invalid),
            ("obstacle_ahead_of_clock", self.obstacle_ahead_of_clock),
            ("obstacle_rate_limited", self.obstacle_rate_limited),
            ("obstacle_errors", self.obstacle_errors),
            ("thruster_errors", self.thruster_errors),
            ("servo_errors", self.servo_errors),
            ("backend_errors", self.backend_errors),
            ("actuator_guard_trips", self.actuator_guard_trips),
            ("clock_decode_errors", self.clock_in.decode_errors),
            ("clock_backwards", self.clock_in.stale_messages),
            ("clock_jumps", self.clock_in.bad_utimes),
            ("clock_resyncs", self.clock_in.clock_resyncs),
            ("formation_decode_errors", self.formation_in.decode_errors),
            ("formation_invalid", self.formation_in.invalid_values),
            ("formation_stale", self.formation_in.stale_messages),
            ("formation_bad_utimes", self.formation_in.bad_utimes),
            (
                "formation_foreign_sources",
                self.formation_in.foreign_sources,
            ),
            ("pose_decode_errors", self.pose_in.decode_errors),
            (
                "pose_invalid",
                self.pose_in.invalid_values + self.pose_in.id_mismatches,
            ),
            ("pose_stale", self.pose_in.stale_messages),
            ("pose_bad_utimes", self.pose_in.bad_utimes),
            (
                "obstacle_list_invalid",
                self.obstacle_list_in.invalid_values,
            ),
            ("obstacle_list_stale", self.obstacle_list_in.stale_messages),
            ("obstacle_list_bad_utimes", self.obstacle_list_in.bad_utimes),
            (
                "obstacle_list_decode_errors",
                self.obstacle_list_in.decode_errors,
            ),
            ("propulsion_alarms", self.propulsion_alarms),
            ("bus_auth_rejected", self.bus_auth_rejected),
            ("bus_queue_dropped", self.bus_queue_dropped),
        ]
    }
}
