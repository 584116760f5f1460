//! Rate limiting of repeated warnings: a device that fails at every step (an IMU read at
//! 100 Hz) is logged once per interval with the number of repeats suppressed, not 100 times a
//! second. The counters in `robot_status_t` still count every failure; only the log is thinned.
//!
//! Time comes from the driver's own step time (`now_utime`), never the wall clock.

/// Interval between two logged warnings of the same kind, µs.
pub const WARN_INTERVAL_US: i64 = 1_000_000;

/// One kind of warning's rate limit.
#[derive(Debug, Clone, Default)]
pub struct WarnThrottle {
    next_utime: Option<i64>,
    suppressed: u64,
}

impl WarnThrottle {
    /// Whether a warning at `now_utime` should be logged: `Some(n)` with the number of warnings
    /// suppressed since the last logged one, or `None` (counted as suppressed).
    ///
    /// ```
    /// use driver::throttle::WarnThrottle;
    /// let mut t = WarnThrottle::default();
    /// assert_eq!(t.allow(0), Some(0));
    /// assert_eq!(t.allow(10_000), None);
    /// assert_eq!(t.allow(1_000_000), Some(1));
    /// ```
    pub fn allow(&mut self, now_utime: i64) -> Option<u64> {
        match self.next_utime {
            // Time going backwards (a restarted clock) logs again rather than going quiet.
            Some(next) if now_utime < next && now_utime >= next - WARN_INTERVAL_US => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.next_utime = Some(now_utime.saturating_add(WARN_INTERVAL_US));
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }
}

/// The driver's warnings, one throttle per kind.
#[derive(Debug, Clone, Default)]
pub struct DriverWarnings {
    /// The backend's `advance_to` failed.
    pub backend: WarnThrottle,
    /// Reading the IMU failed.
    pub imu: WarnThrottle,
    /// Polling the obstacle feed failed.
    pub obstacles: WarnThrottle,
    /// The allocation refused a wrench.
    pub allocation: WarnThrottle,
    /// The controller refused its input (NaN, infinity, a bad step).
    pub controller: WarnThrottle,
    /// A servo command failed.
    pub servos: WarnThrottle,
    /// A thrust command failed, or the thruster watch found a dead thruster.
    pub thrusters: WarnThrottle,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_warning_per_interval_with_the_suppressed_count() {
        let mut t = WarnThrottle::default();
        let logged: Vec<(i64, u64)> = (0..300)
            .map(|k| k * 10_000) // 100 Hz for 3 s
            .filter_map(|now| t.allow(now).map(|n| (now, n)))
            .collect();
        assert_eq!(
            logged,
            vec![(0, 0), (1_000_000, 99), (2_000_000, 99)],
            "first at once, then once a second"
        );
    }

    #[test]
    fn a_clock_that_jumps_back_logs_again() {
        let mut t = WarnThrottle::default();
        assert_eq!(t.allow(5_000_000), Some(0));
        assert_eq!(t.allow(5_000_001), None);
        assert_eq!(t.allow(0), Some(1));
    }

    #[test]
    fn extreme_times_do_not_overflow() {
        let mut t = WarnThrottle::default();
        assert_eq!(t.allow(i64::MAX - 1), Some(0));
        assert_eq!(t.allow(i64::MAX - 1), None);
        assert_eq!(t.allow(i64::MIN), Some(1));
        assert_eq!(t.allow(i64::MIN), None);
    }
}
