//! The driver's named counters (published in `robot_status_t`).

/// Everything the driver counts. Names in [`Counters::named`] are the status counter names.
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
    pub clock_decode_errors: u64,
    pub clock_backwards: u64,
    /// `SHOAL_CLOCK` ticks more than [`crate::node::MAX_CLOCK_STEP_US`] past the last one,
    /// ignored.
    pub clock_jumps: u64,
    /// Times a persistent, self-consistent disagreement with the clock was adopted (reported
    /// as a fault).
    pub clock_resyncs: u64,
    pub formation_decode_errors: u64,
    /// Formation states stamped further ahead of this driver's clock than the tolerance.
    pub formation_bad_utimes: u64,
    /// Formation states from a second source while the followed one is alive (`bus::source`).
    pub formation_foreign_sources: u64,
    /// Formation states with a non-finite virtual leader (the planner's rule), ignored.
    pub formation_invalid: u64,
    /// Formation states older than the latest one taken, ignored.
    pub formation_stale: u64,
    /// Teammates' poses that did not decode, or whose id disagrees with the channel.
    pub pose_decode_errors: u64,
    /// ... with non-finite values, or whose id disagrees with the channel.
    pub pose_invalid: u64,
    /// ... older than the last one from that teammate.
    pub pose_stale: u64,
    /// ... stamped further ahead of this driver's clock than the safety layer's pose timeout.
    pub pose_bad_utimes: u64,
    /// Fused obstacle lists that did not decode, held invalid entries, or were older than the
    /// last one taken.
    pub obstacle_list_decode_errors: u64,
    pub obstacle_list_invalid: u64,
    pub obstacle_list_stale: u64,
    /// Fused obstacle lists stamped further ahead of this driver's clock than the tolerance.
    pub obstacle_list_bad_utimes: u64,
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
            ("clock_decode_errors", self.clock_decode_errors),
            ("clock_backwards", self.clock_backwards),
            ("clock_jumps", self.clock_jumps),
            ("clock_resyncs", self.clock_resyncs),
            ("formation_decode_errors", self.formation_decode_errors),
            ("formation_invalid", self.formation_invalid),
            ("formation_stale", self.formation_stale),
            ("formation_bad_utimes", self.formation_bad_utimes),
            ("formation_foreign_sources", self.formation_foreign_sources),
            ("pose_decode_errors", self.pose_decode_errors),
            ("pose_invalid", self.pose_invalid),
            ("pose_stale", self.pose_stale),
            ("pose_bad_utimes", self.pose_bad_utimes),
            ("obstacle_list_invalid", self.obstacle_list_invalid),
            ("obstacle_list_stale", self.obstacle_list_stale),
            ("obstacle_list_bad_utimes", self.obstacle_list_bad_utimes),
            (
                "obstacle_list_decode_errors",
                self.obstacle_list_decode_errors,
            ),
            ("propulsion_alarms", self.propulsion_alarms),
            ("bus_auth_rejected", self.bus_auth_rejected),
            ("bus_queue_dropped", self.bus_queue_dropped),
        ]
    }
}
