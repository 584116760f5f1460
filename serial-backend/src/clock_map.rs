//! Robot clock → host clock, for stamping samples in the driver's time.
//!
//! The offset `host - device` is estimated as the smallest one seen (the least-delayed
//! frame is the best estimate of the true offset), allowed to grow by 200 ppm of elapsed
//! time so that a slightly slow robot clock is followed. Mapped times are therefore never
//! later than the host time at which the frame was read, and samples keep the robot's
//! exact spacing. A robot clock that goes backwards (a reboot) or lags by more than
//! [`ClockMap::MAX_LAG_US`] restarts the estimate.
//!
//! ```
//! use serial_backend::clock_map::ClockMap;
//! let mut m = ClockMap::default();
//! assert_eq!(m.map(1_000, 50_000), 50_000);   // first frame: offset 49 000
//! assert_eq!(m.map(21_000, 75_000), 70_005);  // read 5 ms late: robot spacing (+5 µs drift allowance)
//! assert_eq!(m.map(41_000, 88_000), 88_000);  // read earlier than expected: offset shrinks
//! ```

/// See the module docs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClockMap {
    offset_us: Option<i64>,
    last_host_us: i64,
    last_device_us: i64,
    restarts: u64,
}

impl ClockMap {
    /// A frame mapped to more than this before the host time it was read restarts the map, µs.
    pub const MAX_LAG_US: i64 = 1_000_000;
    /// Allowed growth of the offset per µs of host time (200 ppm).
    const DRIFT_DIVISOR: i64 = 5_000;

    /// The host time of a frame stamped `device_us` by the robot and read at `host_now_us`.
    pub fn map(&mut self, device_us: u64, host_now_us: i64) -> i64 {
        let device = i64::try_from(device_us).unwrap_or(i64::MAX);
        let candidate = host_now_us.saturating_sub(device);
        let offset = match self.offset_us {
            Some(o) if device >= self.last_device_us => {
                let grow = (host_now_us - self.last_host_us).max(0) / Self::DRIFT_DIVISOR;
                let o = o.saturating_add(grow).min(candidate);
                if candidate - o > Self::MAX_LAG_US {
                    self.restarts += 1;
                    candidate
                } else {
                    o
                }
            }
            Some(_) => {
                self.restarts += 1;
                candidate
            }
            None => candidate,
        };
        self.offset_us = Some(offset);
        self.last_host_us = host_now_us;
        self.last_device_us = device;
        device.saturating_add(offset)
    }

    /// Forgets the estimate (a new session).
    pub fn reset(&mut self) {
        self.offset_us = None;
    }

    /// Times the estimate restarted because the robot clock jumped.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn never_later_than_read_time_and_restarts_on_reboot() {
        let mut m = ClockMap::default();
        for k in 0..100i64 {
            let dev = (k * 20_000) as u64;
            let read = 1_000_000 + k * 20_000 + (k % 7) * 1_000;
            assert!(m.map(dev, read) <= read);
        }
        // Robot reboots: its clock restarts at 0.
        let t = m.map(0, 5_000_000);
        assert_eq!(t, 5_000_000);
        assert_eq!(m.restarts(), 1);
    }

    #[test]
    fn follows_a_slow_robot_clock() {
        let mut m = ClockMap::default();
        let mut worst = 0;
        // Robot clock 100 ppm slow; frames read 2 ms after they were stamped.
        for k in 0..10_000i64 {
            let host = k * 20_000;
            let dev = (host - host / 10_000) as u64;
            let mapped = m.map(dev, host + 2_000);
            worst = worst.max(host + 2_000 - mapped);
        }
        assert!(worst <= 2_000 + 100, "lag grew to {worst} µs");
        assert_eq!(m.restarts(), 0);
    }
}
