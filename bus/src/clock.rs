//! Where `recv_utime` comes from.
//!
//! `recv_utime` is metadata for tools (loggers, spies, latency plots). Module logic never uses it:
//! nodes take time from the `utime` fields of the messages themselves.

use std::sync::atomic::{AtomicI64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

/// A source of microsecond timestamps.
pub trait Clock: Send + Sync {
    /// Microseconds since the Unix epoch (or since any fixed origin the caller chooses).
    fn now_utime(&self) -> i64;
}

/// The system wall clock. The default for [`crate::Lcm`].
#[derive(Debug, Default, Clone, Copy)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now_utime(&self) -> i64 {
        match SystemTime::now().duration_since(UNIX_EPOCH) {
            Ok(d) => i64::try_from(d.as_micros()).unwrap_or(i64::MAX),
            // A clock before 1970 is reported as a negative time.
            Err(e) => i64::try_from(e.duration().as_micros()).map_or(i64::MIN, |us| -us),
        }
    }
}

/// A clock that only moves when told to. For deterministic tests and lockstep runs.
///
/// ```
/// use bus::{Clock, ManualClock};
/// let c = ManualClock::new(10);
/// c.advance(5);
/// assert_eq!(c.now_utime(), 15);
/// ```
#[derive(Debug, Default)]
pub struct ManualClock {
    utime: AtomicI64,
}

impl ManualClock {
    /// A clock reading `utime`.
    pub fn new(utime: i64) -> Self {
        Self {
            utime: AtomicI64::new(utime),
        }
    }
    /// Sets the reading.
    pub fn set(&self, utime: i64) {
        self.utime.store(utime, Ordering::SeqCst);
    }
    /// Moves the reading forward by `delta_us`.
    pub fn advance(&self, delta_us: i64) {
        self.utime.fetch_add(delta_us, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_utime(&self) -> i64 {
        self.utime.load(Ordering::SeqCst)
    }
}
