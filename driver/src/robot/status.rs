//! The `SHOAL_STATUS_<id>` heartbeat.

use super::{RobotDriver, FAULT_HOLD_US};
use hal::backend::Backend;
use lcm_types::shoal::RobotStatus;

impl<B: Backend> RobotDriver<B> {
    /// Current fault flags (`robot_status_t::FAULT_*` bits) at `now`.
    pub fn fault_flags(&self, now: i64) -> i32 {
        let recent = |t: Option<i64>| t.is_some_and(|t| now - t <= FAULT_HOLD_US);
        let mut flags = 0;
        if self.failsafe {
            flags |= RobotStatus::FAULT_SETPOINT_TIMEOUT;
        }
        if recent(self.faults.bad_setpoint) {
            flags |= RobotStatus::FAULT_BAD_SETPOINT;
        }
        if recent(self.faults.imu_error) || !self.imu_fresh(now) {
            flags |= RobotStatus::FAULT_IMU;
        }
        if recent(self.faults.obstacle_error) {
            flags |= RobotStatus::FAULT_OBSTACLE_FEED;
        }
        if recent(self.faults.thruster_error) {
            flags |= RobotStatus::FAULT_THRUSTER;
        }
        if self.propulsion_fault() {
            flags |= RobotStatus::FAULT_PROPULSION;
        }
        let link_down = self.backend.link().is_some_and(|l| !l.link_up());
        if recent(self.faults.backend_error) || link_down {
            flags |= RobotStatus::FAULT_LINK;
        }
        flags
    }

    /// The status message the driver would publish at `now`.
    pub fn status(&self, now: i64) -> RobotStatus {
        let flags = self.fault_flags(now);
        let failed =
            RobotStatus::FAULT_IMU | RobotStatus::FAULT_THRUSTER | RobotStatus::FAULT_PROPULSION;
        let health = if flags & failed != 0 {
            RobotStatus::HEALTH_FAILED
        } else if flags != 0 {
            RobotStatus::HEALTH_DEGRADED
        } else {
            RobotStatus::HEALTH_OK
        };
        let mut names = Vec::new();
        let mut values = Vec::new();
        for (name, value) in self
            .counters
            .named()
            .into_iter()
            .chain(self.validator.counters())
            .chain(self.safety.counters().named())
        {
            names.push(name.to_string());
            values.push(i64::try_from(value).unwrap_or(i64::MAX));
        }
        for (name, value) in self
            .backend
            .link()
            .map(|l| l.link_counters())
            .unwrap_or_default()
        {
            names.push(name);
            values.push(i64::try_from(value).unwrap_or(i64::MAX));
        }
        RobotStatus {
            utime: now,
            robot_id: self.config.robot_id,
            seq: self.seq,
            role: self.role,
            health,
            fault_flags: flags,
            failsafe: self.failsafe,
            last_setpoint_utime: self.setpoint.map_or(0, |s| s.utime()),
            backend: self.backend.scheme().to_string(),
            num_counters: i32::try_from(names.len()).unwrap_or(i32::MAX),
            counter_names: names,
            counter_values: values,
        }
    }
}
