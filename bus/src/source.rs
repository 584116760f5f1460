//! One writer per state channel: a receiver follows one source at a time.
//!
//! Some channels carry a state that exactly one module owns: `SHOAL_FORMATION` is the formation
//! node's. A second publisher (a forged stream, or a second formation node started by mistake)
//! would make every receiver flip between two views of the team. Such a message carries the id
//! of its source (`formation_state_t.source_id`); a receiver keeps a [`SourceLatch`]:
//!
//! - the first source it hears becomes the followed one;
//! - a message from another source is refused and counted while the followed source is alive;
//! - when the followed source has been silent for the takeover time (on the **receiver's**
//!   clock), the next source heard is followed instead: a restarted formation node takes over
//!   after [`DEFAULT_TAKEOVER_US`] and no operator action.
//!
//! Without a bus key a source id can be forged like anything else; it still stops the accident
//! (two formation nodes) and, with a key ([`crate::auth`]), only a key holder can publish at all.
//!
//! ```
//! use bus::source::{SourceLatch, SourceCheck};
//! let mut latch = SourceLatch::new(2_000_000);
//! assert_eq!(latch.check(7, 0), SourceCheck::First);
//! assert_eq!(latch.check(7, 100_000), SourceCheck::Followed);
//! assert_eq!(latch.check(9, 200_000), SourceCheck::Foreign { followed: 7 });
//! // Source 7 falls silent; 2 s later source 9 takes over.
//! assert_eq!(latch.check(9, 2_100_000), SourceCheck::TakenOver { previous: 7 });
//! assert_eq!(latch.followed(), Some(9));
//! ```

/// How long a followed source must be silent before another may take over: 2 s, twenty of
/// the formation node's 10 Hz periods. A healthy node never pauses that long; a restarted one
/// is followed again within seconds.
pub const DEFAULT_TAKEOVER_US: i64 = 2_000_000;

/// What [`SourceLatch::check`] decided about one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceCheck {
    /// The first source heard: followed from now on.
    First,
    /// From the followed source.
    Followed,
    /// From a new source after the followed one fell silent: followed from now on.
    TakenOver {
        /// The source followed until now.
        previous: i64,
    },
    /// From another source while the followed one is alive: refuse it.
    Foreign {
        /// The source followed.
        followed: i64,
    },
}

impl SourceCheck {
    /// Whether the message is to be used.
    pub fn is_accepted(self) -> bool {
        !matches!(self, SourceCheck::Foreign { .. })
    }
}

/// The source a receiver follows on one channel (see the module docs).
#[derive(Debug, Clone)]
pub struct SourceLatch {
    takeover_us: i64,
    followed: Option<(i64, i64)>,
}

impl SourceLatch {
    /// A latch that lets a new source take over after `takeover_us` of silence.
    pub fn new(takeover_us: i64) -> Self {
        SourceLatch {
            takeover_us: takeover_us.max(0),
            followed: None,
        }
    }

    /// The source followed, if any was heard.
    pub fn followed(&self) -> Option<i64> {
        self.followed.map(|(s, _)| s)
    }

    /// Decides about a message from `source` received at `receiver_now_us` (the receiver's
    /// clock, never the message's stamp). Accepted messages refresh the followed source.
    pub fn check(&mut self, source: i64, receiver_now_us: i64) -> SourceCheck {
        let verdict = match self.followed {
            None => SourceCheck::First,
            Some((s, _)) if s == source => SourceCheck::Followed,
            Some((s, last)) if receiver_now_us.saturating_sub(last) >= self.takeover_us => {
                SourceCheck::TakenOver { previous: s }
            }
            Some((s, _)) => return SourceCheck::Foreign { followed: s },
        };
        // A receiver clock that went back never makes the followed source look older.
        let last = self
            .followed
            .filter(|(s, _)| *s == source)
            .map_or(receiver_now_us, |(_, t)| t.max(receiver_now_us));
        self.followed = Some((source, last));
        verdict
    }
}

impl Default for SourceLatch {
    fn default() -> Self {
        SourceLatch::new(DEFAULT_TAKEOVER_US)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_foreign_stream_never_displaces_a_live_source() {
        let mut l = SourceLatch::new(1_000);
        assert_eq!(l.check(1, 0), SourceCheck::First);
        // Interleaved for a long time: the owner keeps talking, the other never gets in.
        for t in (100..100_000).step_by(100) {
            assert!(l.check(1, t).is_accepted());
            assert_eq!(l.check(2, t + 50), SourceCheck::Foreign { followed: 1 });
        }
        assert_eq!(l.followed(), Some(1));
    }

    #[test]
    fn takeover_needs_the_full_silence_on_the_receivers_clock() {
        let mut l = SourceLatch::new(1_000);
        l.check(1, 0);
        assert!(!l.check(2, 999).is_accepted());
        assert_eq!(l.check(2, 1_000), SourceCheck::TakenOver { previous: 1 });
        // The old source is now the foreign one.
        assert!(!l.check(1, 1_100).is_accepted());
    }

    #[test]
    fn a_receiver_clock_going_back_does_not_age_the_followed_source() {
        let mut l = SourceLatch::new(1_000);
        l.check(1, 5_000);
        l.check(1, 4_000);
        assert!(!l.check(2, 5_500).is_accepted());
        assert!(l.check(2, 6_000).is_accepted());
    }
}
