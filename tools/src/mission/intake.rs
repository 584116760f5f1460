//! What the judge of a run ([`super::analysis::Recorder`]) believes: it reads the bus like any
//! module, so it applies the modules' rules (`bus::stamp`, `bus::source`) before a message can
//! change the verdict. A message stamped more than [`bus::stamp::DEFAULT_MAX_AHEAD_US`] past the
//! sim time it was heard at, and a formation state from a second formation node, are ignored
//! and counted (`ignored` in `summary.json`), so a forged packet on a multi-process bus cannot
//! put a leader change or a fault detection at t = 4.6e12 s.
//!
//! Without a bus key a forger can still send plausible `SHOAL_TRUTH` or `SHOAL_COLLISION`
//! messages and mislead the summary (never a robot: no module acts on them); with one, the
//! keyed `shoal sim` drops them (`docs/security.md`).

use std::collections::BTreeMap;

use bus::source::{SourceCheck, SourceLatch};

/// The judge's intake rules and what they ignored.
#[derive(Debug, Clone, Default)]
pub struct Intake {
    formation_source: SourceLatch,
    /// Reason -> messages ignored.
    pub ignored: BTreeMap<String, u64>,
}

impl Intake {
    /// Whether a message stamped `stamp_us`, heard at sim time `now_us`, may be believed.
    /// `formation_source`: the `source_id` of a formation state.
    ///
    /// ```
    /// use tools::mission::intake::Intake;
    /// let mut i = Intake::default();
    /// assert!(i.accept(5_000_000, None, 5_000_000)); // a path
    /// assert!(!i.accept(1 << 62, None, 5_000_000));
    /// assert!(i.accept(5_000_000, Some(1), 5_000_000)); // a formation state
    /// assert!(!i.accept(5_000_000, Some(2), 5_010_000));
    /// assert_eq!(i.ignored["ahead_of_clock"], 1);
    /// assert_eq!(i.ignored["foreign_formation_source"], 1);
    /// ```
    pub fn accept(&mut self, stamp_us: i64, formation_source: Option<i64>, now_us: i64) -> bool {
        if !bus::stamp::within_clock(stamp_us, Some(now_us), bus::stamp::DEFAULT_MAX_AHEAD_US) {
            self.count("ahead_of_clock");
            return false;
        }
        if let Some(source) = formation_source {
            if let SourceCheck::Foreign { .. } = self.formation_source.check(source, now_us) {
                self.count("foreign_formation_source");
                return false;
            }
        }
        true
    }

    fn count(&mut self, reason: &str) {
        *self.ignored.entry(reason.to_string()).or_default() += 1;
    }
}
