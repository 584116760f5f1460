//! The driver's named counters (published in `robot_status_t`).

use bus::rejects::InputCounters;

/// Everything the driver counts. Names in [`Counters::named`] are the status counter names.
/// What the driver receives from the bus is counted by the shared intake
/// ([`bus::rejects`]), one [`InputCounters`] per input; [`Counters::named`] keeps the status
/// names of each (`pose_stale`, `formation_bad_utimes`, ...).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    pub setpoints_accepted: u64,
    pub setpoint_decode_errors: u64,
    pub control_ticks: u64,
    pub saturated_ticks: u64,
    pub failsafe_entries: u64,
    pub imu_samples: u64,
    pub imu_bad_samples: u64,
    /// IMU samples stamped further ahead of the driver's clock than the tolerance, ignored.
    pub imu_ahead_of_clock: u64,
    pub imu_errors: u64,
    pub obstacle_reports: u64,
    pub obstacle_invalid: u64,
    /// Obstacle readings stamped further ahead of the driver's clock than the tolerance.
    pub obstacle_ahead_of_clock: u64,
    pub obstacle_rate_limited: u64,
    pub obstacle_errors: u64,
    pub thruster_errors: u64,
    pub servo_errors: u64,
    pub backend_errors: u64,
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
