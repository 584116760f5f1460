//! Real-time pacing, kept at the edge: the only place in the crate that reads the wall
//! clock ([`SystemClock`]). Simulation logic never calls it; a runner calls
//! [`Pacer::pace`] after each step.

use crate::error::{check_range, Result};
use std::time::{Duration, Instant};

/// A source of wall time that can also wait; injected so pacing is testable.
pub trait WallClock {
    /// Time since an arbitrary fixed origin.
    fn now(&mut self) -> Duration;
    /// Blocks for `d`.
    fn sleep(&mut self, d: Duration);
}

/// The real clock.
#[derive(Debug, Clone)]
pub struct SystemClock {
    origin: Instant,
}

impl Default for SystemClock {
    fn default() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl WallClock for SystemClock {
    fn now(&mut self) -> Duration {
        self.origin.elapsed()
    }
    fn sleep(&mut self, d: Duration) {
        std::thread::sleep(d);
    }
}

/// Sleeps so that sim time advances at `speed` x wall time.
#[derive(Debug, Clone)]
pub struct Pacer<C: WallClock = SystemClock> {
    speed: f64,
    clock: C,
    origin: Option<(Duration, i64)>,
}

impl Pacer<SystemClock> {
    /// `speed` 1.0 is real time, 2.0 twice as fast; `f64::INFINITY` never sleeps.
    pub fn new(speed: f64) -> Result<Self> {
        Self::with_clock(speed, SystemClock::default())
    }
}

impl<C: WallClock> Pacer<C> {
    /// A pacer over any clock.
    pub fn with_clock(speed: f64, clock: C) -> Result<Self> {
        if speed != f64::INFINITY {
            check_range("pacer speed", speed, 1e-6, 1e9)?;
        }
        Ok(Self {
            speed,
            clock,
            origin: None,
        })
    }

    /// Waits until the wall clock catches up with `sim_utime`; the first call sets the origin.
    /// Returns how long it slept. A sim that is behind does not sleep (and does not run
    /// faster to catch up).
    pub fn pace(&mut self, sim_utime: i64) -> Duration {
        if self.speed == f64::INFINITY {
            return Duration::ZERO;
        }
        let now = self.clock.now();
        let (wall0, sim0) = *self.origin.get_or_insert((now, sim_utime));
        let sim_elapsed_s = (sim_utime - sim0) as f64 * 1e-6 / self.speed;
        let target = wall0 + Duration::from_secs_f64(sim_elapsed_s.max(0.0));
        match target.checked_sub(now) {
            Some(d) if !d.is_zero() => {
                self.clock.sleep(d);
                d
            }
            _ => Duration::ZERO,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake clock: time moves only when slept or advanced by hand.
    #[derive(Debug, Default)]
    struct Fake {
        t: Duration,
    }

    impl WallClock for Fake {
        fn now(&mut self) -> Duration {
            self.t
        }
        fn sleep(&mut self, d: Duration) {
            self.t += d;
        }
    }

    #[test]
    fn bad_speed_is_rejected() {
        assert!(Pacer::new(0.0).is_err());
        assert!(Pacer::new(f64::NAN).is_err());
        assert!(Pacer::new(f64::INFINITY).is_ok());
    }

    #[test]
    fn unlimited_never_sleeps() {
        let mut p = Pacer::new(f64::INFINITY).unwrap();
        assert_eq!(p.pace(0), Duration::ZERO);
        assert_eq!(p.pace(10_000_000_000), Duration::ZERO);
    }

    #[test]
    fn paces_at_speed() {
        let mut p = Pacer::with_clock(2.0, Fake::default()).unwrap();
        assert_eq!(p.pace(1_000_000), Duration::ZERO);
        // 1 s of sim at 2x is 0.5 s of wall time.
        assert_eq!(p.pace(2_000_000), Duration::from_millis(500));
        assert_eq!(p.clock.t, Duration::from_millis(500));
        // The sim fell behind by 2 s of wall time: no sleep.
        p.clock.t += Duration::from_secs(2);
        assert_eq!(p.pace(3_000_000), Duration::ZERO);
    }
}
