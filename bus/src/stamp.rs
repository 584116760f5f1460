//! The one rule for message timestamps: **no input moves a receiver's time forward beyond what
//! its own time source allows.**
//!
//! Every shoal receiver that orders messages by their `utime` uses one of the three tools here,
//! so a single forged packet stamped in the future (utime 2^62, or just +5 min) can never become
//! a stream's high-water mark and make every later, real message look "out of order":
//!
//! - [`within_clock`]: a per-stream check for receivers that have a clock of their own (the
//!   driver's time source, the simulator's world time). A message stamped more than
//!   `max_ahead_us` past the receiver's clock is refused; the caller counts it and keeps its
//!   previous high-water mark.
//! - [`MessageClock`]: for nodes whose only time is the traffic itself (planner, formation).
//!   Their clock is the largest *accepted* stamp; a stamp further ahead than the tolerance is
//!   refused and counted. If the whole bus really did move on (an outage, a restarted
//!   simulator) the refused stamps agree with each other: after `resync_after` consecutive
//!   refused stamps that form one plausible timeline, the clock resynchronises to them and
//!   counts a resync (reported, never a silent freeze).
//! - [`TickGuard`]: for a clock channel (`SHOAL_CLOCK`): a tick is accepted only if it is a
//!   plausible next tick (not backwards, at most `max_step_us` ahead). A jump is counted and
//!   ignored; a persistent disagreement (`resync_after` consecutive self-consistent ticks) is
//!   counted as a resync and adopted, and the caller reports it.
//!
//! A single packet, however stamped, is one counted rejection; only a sustained, self-consistent
//! stream can move a receiver's time, and an authenticated bus (see `docs/security.md`) is what
//! keeps such a stream from being forged.
//!
//! ```
//! use bus::stamp::{MessageClock, Stamp};
//! let mut clock = MessageClock::new(1_000_000, 20);
//! assert_eq!(clock.observe(5_000_000), Stamp::Accepted);
//! // One forged packet 5 minutes ahead: refused, and the clock stays where it was.
//! assert_eq!(clock.observe(305_000_000), Stamp::AheadOfClock);
//! assert_eq!(clock.now_utime(), Some(5_000_000));
//! // Real traffic goes on being accepted.
//! assert_eq!(clock.observe(5_100_000), Stamp::Accepted);
//! ```

/// Default tolerance for a stamp ahead of the receiver's clock, µs: one second. Shoal's
/// streams run at 5 Hz or faster, so consecutive stamps of a live bus are never a second
/// apart; hosts running on wall clocks must be synchronised (NTP/PTP) to better than this.
pub const DEFAULT_MAX_AHEAD_US: i64 = 1_000_000;

/// Default number of consecutive, mutually consistent refused stamps after which the receiver
/// concludes that the time base itself moved and resynchronises. At 10 Hz per stream this is
/// about a second of one live stream, far more than a single forged packet (or a burst of a
/// few) can supply.
pub const DEFAULT_RESYNC_AFTER: u32 = 20;

/// What a receiver made of one stamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stamp {
    /// Within the tolerance of the receiver's clock (or the first stamp seen).
    Accepted,
    /// The stamp was refused but completed a persistent, self-consistent timeline: the
    /// receiver's clock now follows it. Treat as accepted, and report it.
    Resynced,
    /// Negative: no shoal clock reads before its origin.
    Negative,
    /// Further ahead of the receiver's clock than the tolerance (for a clock channel: a jump).
    AheadOfClock,
    /// Behind the receiver's clock (clock channels only: message streams order themselves).
    Backwards,
}

impl Stamp {
    /// Whether the caller should act on the message.
    pub fn is_accepted(self) -> bool {
        matches!(self, Stamp::Accepted | Stamp::Resynced)
    }
}

/// Whether a message stamped `utime` is acceptable to a receiver whose own clock reads
/// `receiver_now_utime` (`None`: the receiver has no time yet, so any non-negative stamp is).
///
/// ```
/// use bus::stamp::within_clock;
/// assert!(within_clock(10_500_000, Some(10_000_000), 1_000_000));
/// assert!(!within_clock(1 << 62, Some(10_000_000), 1_000_000));
/// assert!(!within_clock(-1, None, 1_000_000));
/// ```
pub fn within_clock(utime: i64, receiver_now_utime: Option<i64>, max_ahead_us: i64) -> bool {
    utime >= 0 && receiver_now_utime.is_none_or(|now| utime <= now.saturating_add(max_ahead_us))
}

/// Consecutive refused stamps that might be a new timeline, and when to follow it.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Resync {
    /// Last refused stamp and how many consistent ones led to it.
    candidate: Option<(i64, u32)>,
    after: u32,
    max_step_us: i64,
    count: u64,
}

impl Resync {
    fn new(after: u32, max_step_us: i64) -> Self {
        Self {
            candidate: None,
            after,
            max_step_us,
            count: 0,
        }
    }

    /// The current timeline is alive: whatever was refused was not the bus moving on.
    fn reset(&mut self) {
        self.candidate = None;
    }

    /// Notes a refused `utime`; true when it completes a persistent, self-consistent run
    /// (each stamp at most `max_step_us` after the previous) and should be followed.
    fn refused(&mut self, utime: i64) -> bool {
        let n = match self.candidate {
            Some((last, n)) if utime >= last && utime - last <= self.max_step_us => {
                n.saturating_add(1)
            }
            _ => 1,
        };
        if n >= self.after {
            self.candidate = None;
            self.count += 1;
            return true;
        }
        self.candidate = Some((utime, n));
        false
    }
}

/// The clock of a node that has no time source but its input: the largest accepted stamp.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageClock {
    now_utime: Option<i64>,
    max_ahead_us: i64,
    resync: Resync,
}

impl MessageClock {
    /// A clock that accepts stamps up to `max_ahead_us` ahead of itself and resynchronises
    /// after `resync_after` consecutive consistent refusals (0 or 1: never refuse twice).
    pub fn new(max_ahead_us: i64, resync_after: u32) -> Self {
        let max_ahead_us = max_ahead_us.max(0);
        Self {
            now_utime: None,
            max_ahead_us,
            resync: Resync::new(resync_after, max_ahead_us),
        }
    }

    /// The clock: the largest accepted stamp, `None` before the first.
    pub fn now_utime(&self) -> Option<i64> {
        self.now_utime
    }

    /// How many times the clock followed a persistent new timeline.
    pub fn resyncs(&self) -> u64 {
        self.resync.count
    }

    /// Judges one stamp and, if accepted, advances the clock to it (never backwards).
    pub fn observe(&mut self, utime: i64) -> Stamp {
        if utime < 0 {
            return Stamp::Negative;
        }
        if within_clock(utime, self.now_utime, self.max_ahead_us) {
            self.now_utime = Some(self.now_utime.map_or(utime, |c| c.max(utime)));
            self.resync.reset();
            return Stamp::Accepted;
        }
        if self.resync.refused(utime) {
            self.now_utime = Some(utime);
            return Stamp::Resynced;
        }
        Stamp::AheadOfClock
    }
}

/// Guards a clock channel: accepts only plausible next ticks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TickGuard {
    last_utime: Option<i64>,
    max_step_us: i64,
    resync: Resync,
}

impl TickGuard {
    /// Accepts ticks not behind the last one and at most `max_step_us` ahead of it.
    ///
    /// ```
    /// use bus::stamp::{Stamp, TickGuard};
    /// let mut g = TickGuard::new(1_000_000, 20);
    /// assert_eq!(g.observe(0), Stamp::Accepted);
    /// assert_eq!(g.observe(10_000), Stamp::Accepted);
    /// assert_eq!(g.observe(3_600_000_000), Stamp::AheadOfClock); // +1 h: a jump, ignored
    /// assert_eq!(g.observe(5_000), Stamp::Backwards);
    /// assert_eq!(g.observe(20_000), Stamp::Accepted);
    /// assert_eq!(g.last_utime(), Some(20_000));
    /// ```
    pub fn new(max_step_us: i64, resync_after: u32) -> Self {
        let max_step_us = max_step_us.max(0);
        Self {
            last_utime: None,
            max_step_us,
            resync: Resync::new(resync_after, max_step_us),
        }
    }

    /// The last accepted tick.
    pub fn last_utime(&self) -> Option<i64> {
        self.last_utime
    }

    /// How many times the guard adopted a persistent new timeline.
    pub fn resyncs(&self) -> u64 {
        self.resync.count
    }

    /// Judges one tick; an accepted tick becomes the last one.
    pub fn observe(&mut self, utime: i64) -> Stamp {
        if utime < 0 {
            return Stamp::Negative;
        }
        let verdict = match self.last_utime {
            None => Stamp::Accepted,
            Some(last) if utime < last => Stamp::Backwards,
            Some(last) if utime - last > self.max_step_us => Stamp::AheadOfClock,
            Some(_) => Stamp::Accepted,
        };
        if verdict == Stamp::Accepted {
            self.last_utime = Some(utime);
            self.resync.reset();
            return verdict;
        }
        if self.resync.refused(utime) {
            self.last_utime = Some(utime);
            return Stamp::Resynced;
        }
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_future_packet_never_becomes_the_high_water_mark() {
        for forged in [1i64 << 62, i64::MAX, 305_000_000, 6_000_001] {
            let mut c = MessageClock::new(1_000_000, 20);
            assert_eq!(c.observe(5_000_000), Stamp::Accepted);
            assert_eq!(c.observe(forged), Stamp::AheadOfClock);
            assert_eq!(c.now_utime(), Some(5_000_000));
            assert_eq!(c.observe(5_050_000), Stamp::Accepted);
            assert_eq!(c.resyncs(), 0);
        }
    }

    #[test]
    fn a_bus_that_really_moved_on_is_followed_after_a_counted_resync() {
        let mut c = MessageClock::new(1_000_000, 20);
        c.observe(1_000_000);
        // 30 s outage, then a live 10 Hz stream.
        let mut verdicts = Vec::new();
        for k in 0..25 {
            verdicts.push(c.observe(31_000_000 + k * 100_000));
        }
        assert!(verdicts[..19].iter().all(|v| *v == Stamp::AheadOfClock));
        assert_eq!(verdicts[19], Stamp::Resynced);
        assert!(verdicts[20..].iter().all(|v| *v == Stamp::Accepted));
        assert_eq!(c.resyncs(), 1);
    }

    #[test]
    fn forged_packets_interleaved_with_live_traffic_never_resync() {
        let mut c = MessageClock::new(1_000_000, 20);
        for k in 0..1000 {
            assert_eq!(c.observe(k * 100_000), Stamp::Accepted);
            assert_eq!(c.observe((1 << 40) + k * 100_000), Stamp::AheadOfClock);
        }
        assert_eq!(c.resyncs(), 0);
    }

    #[test]
    fn a_restarted_clock_channel_is_adopted_after_a_counted_resync() {
        let mut g = TickGuard::new(1_000_000, 20);
        for k in 0..100 {
            assert_eq!(g.observe(50_000_000 + k * 10_000), Stamp::Accepted);
        }
        let verdicts: Vec<_> = (0..20).map(|k| g.observe(k * 10_000)).collect();
        assert!(verdicts[..19].iter().all(|v| *v == Stamp::Backwards));
        assert_eq!(verdicts[19], Stamp::Resynced);
        assert_eq!(g.resyncs(), 1);
        assert_eq!(g.observe(200_000), Stamp::Accepted);
    }

    #[test]
    fn negative_stamps_are_refused_and_never_resync() {
        let mut c = MessageClock::new(1_000_000, 2);
        let mut g = TickGuard::new(1_000_000, 2);
        for _ in 0..10 {
            assert_eq!(c.observe(-5), Stamp::Negative);
            assert_eq!(g.observe(-5), Stamp::Negative);
        }
        assert_eq!((c.now_utime(), g.last_utime()), (None, None));
    }

    proptest! {
        /// Oracle: whatever single forged stamps are mixed into a live stream, the clock equals
        /// the largest live stamp.
        #[test]
        fn isolated_forgeries_never_move_the_clock(
            steps in proptest::collection::vec(0i64..200_000, 1..200),
            forged in proptest::collection::vec((0usize..200, 1_000_001i64..i64::MAX / 2), 0..20),
        ) {
            let mut c = MessageClock::new(1_000_000, 20);
            let mut g = TickGuard::new(1_000_000, 20);
            let mut live = 0i64;
            for (i, step) in steps.iter().enumerate() {
                live += step;
                prop_assert!(c.observe(live).is_accepted());
                prop_assert!(g.observe(live).is_accepted());
                for (at, ahead) in &forged {
                    if *at == i {
                        prop_assert!(!c.observe(live.saturating_add(*ahead)).is_accepted());
                        prop_assert!(!g.observe(live.saturating_add(*ahead)).is_accepted());
                    }
                }
            }
            prop_assert_eq!(c.now_utime(), Some(live));
            prop_assert_eq!(g.last_utime(), Some(live));
        }
    }
}
