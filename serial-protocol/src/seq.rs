//! Sequence numbers: per sender, per link, u16 wrapping; repeats dropped, gaps counted.

/// Sequence-number bookkeeping of one receive direction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqTracker {
    last: Option<u16>,
}

/// What [`SeqTracker::observe`] concluded about a sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqCheck {
    /// The next one, or the first: `lost` frames were skipped before it.
    New {
        /// Sequence numbers skipped since the last new one (frames lost in between).
        lost: u16,
    },
    /// Seen already (the same or an older number): drop the frame.
    Repeat,
}

impl SeqTracker {
    /// Classifies `seq` and, when new, remembers it. A jump of half the space or more
    /// counts as old.
    pub fn observe(&mut self, seq: u16) -> SeqCheck {
        let check = match self.last {
            None => SeqCheck::New { lost: 0 },
            Some(last) => {
                let diff = seq.wrapping_sub(last);
                if diff == 0 || diff >= 0x8000 {
                    SeqCheck::Repeat
                } else {
                    SeqCheck::New { lost: diff - 1 }
                }
            }
        };
        if matches!(check, SeqCheck::New { .. }) {
            self.last = Some(seq);
        }
        check
    }

    /// Forgets the history (a new session).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_numbers_wrap_and_repeat() {
        let mut t = SeqTracker::default();
        assert_eq!(t.observe(65534), SeqCheck::New { lost: 0 });
        assert_eq!(t.observe(65535), SeqCheck::New { lost: 0 });
        assert_eq!(t.observe(2), SeqCheck::New { lost: 2 });
        assert_eq!(t.observe(2), SeqCheck::Repeat);
        assert_eq!(t.observe(1), SeqCheck::Repeat);
        t.reset();
        assert_eq!(t.observe(1), SeqCheck::New { lost: 0 });
    }
}
