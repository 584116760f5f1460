//! The validated intake of a bus node: the checks every node makes on what it receives, and
//! the counters of what it accepted and rejected, shared by the planner, formation and driver
//! nodes and the simulator's link.
//! Every malformed or out-of-place message is counted by reason and ignored:
//!
//! - [`InputCounters::decode_on`] / [`InputCounters::decode_from`] /
//!   [`InputCounters::decode_robot`]: the bytes decode as the channel's type, and a per-robot
//!   message names the robot of its channel;
//! - [`InputCounters::accept_stamp`]: the clock rule ([`crate::stamp`]);
//! - [`InputCounters::accept_source`]: one writer per state channel ([`crate::source`]).
//!
//! Value checks (finiteness, ranges) and ordering per source are the node's: they depend on
//! what the message means.
//!
//! ```
//! use bus::rejects::InputCounters;
//! let mut c = InputCounters::default();
//! c.handled += 2;
//! c.stale_messages += 1;
//! let named = c.named();
//! assert_eq!(named[0], ("handled".to_string(), 2));
//! assert_eq!(named.len(), 9);
//! ```

use lcm_types::channels::{Channel, RobotChannel, RobotMessage};
use lcm_types::Message;

use crate::node::NamedCounters;

/// Messages a node handled, and those it ignored, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InputCounters {
    /// Messages handled (all channels).
    pub handled: u64,
    /// Messages that failed to decode.
    pub decode_errors: u64,
    /// Messages with non-finite or out-of-range values (NaN, negative or huge radii, bad
    /// tolerances).
    pub invalid_values: u64,
    /// Messages whose `robot_id` differs from the id in the channel name.
    pub id_mismatches: u64,
    /// Messages with a negative utime or one too far ahead of the clock
    /// ([`crate::stamp::MessageClock`]).
    pub bad_utimes: u64,
    /// Times the clock followed a persistent, consistent run of far-ahead stamps (the bus's
    /// time really moved on: an outage, a restarted simulator).
    pub clock_resyncs: u64,
    /// Out of order: older than the latest accepted message from the same source.
    pub stale_messages: u64,
    /// Messages on channels this node does not handle.
    pub unknown_channels: u64,
    /// State messages from a second source while the followed one is alive
    /// ([`crate::source::SourceLatch`]).
    pub foreign_sources: u64,
}

impl InputCounters {
    /// Every counter by name, in the order of the fields.
    pub fn named(&self) -> NamedCounters {
        [
            ("handled", self.handled),
            ("decode_errors", self.decode_errors),
            ("invalid_values", self.invalid_values),
            ("id_mismatches", self.id_mismatches),
            ("bad_utimes", self.bad_utimes),
            ("clock_resyncs", self.clock_resyncs),
            ("stale_messages", self.stale_messages),
            ("unknown_channels", self.unknown_channels),
            ("foreign_sources", self.foreign_sources),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

impl InputCounters {
    /// Decodes `data` received on `channel` (counted in `decode_errors` if it does not decode).
    pub fn decode_on<T: Message>(&mut self, channel: &Channel<T>, data: &[u8]) -> Option<T> {
        self.decoded(channel.decode(data), channel.name())
    }

    /// Decodes `data` received on robot `id`'s channel `channel` of `family`: counted in
    /// `decode_errors` if it does not decode, in `id_mismatches` if it names another robot.
    pub fn decode_from<T: RobotMessage>(
        &mut self,
        family: &RobotChannel<T>,
        id: i32,
        channel: &str,
        data: &[u8],
    ) -> Option<T> {
        let m = self.decoded(family.decode(data), channel)?;
        if m.robot_id() != id {
            self.id_mismatches += 1;
            return None;
        }
        Some(m)
    }

    /// Decodes `data` received on `channel`, one of `family`'s per-robot channels, for a node
    /// that takes every robot's channel (`SHOAL_POSE_.*`) without parsing the id itself:
    /// counted in `decode_errors` if it does not decode, in `id_mismatches` if the channel
    /// names no robot ([`RobotChannel::robot_id`]) or the message names another one.
    pub fn decode_robot<T: RobotMessage>(
        &mut self,
        family: &RobotChannel<T>,
        channel: &str,
        data: &[u8],
    ) -> Option<T> {
        let m = self.decoded(family.decode(data), channel)?;
        if family.robot_id(channel) != Some(m.robot_id()) {
            self.id_mismatches += 1;
            return None;
        }
        Some(m)
    }

    fn decoded<T>(
        &mut self,
        r: std::result::Result<T, lcm_types::DecodeError>,
        channel: &str,
    ) -> Option<T> {
        match r {
            Ok(m) => Some(m),
            Err(e) => {
                self.decode_errors += 1;
                tracing::debug!(channel, error = %e, "undecodable message");
                None
            }
        }
    }

    /// The clock rule of a node whose only time is its input ([`crate::stamp::MessageClock`]):
    /// whether to act on a message stamped `utime`. A refused stamp is counted in
    /// `bad_utimes`; a resync (the bus's time persistently moved on) in `clock_resyncs`, and
    /// logged as an error naming `node`.
    pub fn accept_stamp(
        &mut self,
        clock: &mut crate::stamp::MessageClock,
        utime: i64,
        node: &str,
    ) -> bool {
        match clock.observe(utime) {
            crate::stamp::Stamp::Accepted => true,
            crate::stamp::Stamp::Resynced => {
                self.clock_resyncs += 1;
                tracing::error!(
                    node,
                    utime,
                    "the bus's time moved on persistently: following it"
                );
                true
            }
            _ => {
                self.bad_utimes += 1;
                false
            }
        }
    }

    /// The one-writer rule of [`crate::source::SourceLatch`] for a state on `channel` from
    /// `source`, judged at the node's clock `now_utime` (`None` before any message): a
    /// second source is counted in `foreign_sources` and refused; a takeover is logged.
    pub fn accept_source(
        &mut self,
        latch: &mut crate::source::SourceLatch,
        source: i64,
        now_utime: Option<i64>,
        channel: &str,
    ) -> bool {
        match latch.check(source, now_utime.unwrap_or(i64::MIN)) {
            crate::source::SourceCheck::Foreign { followed } => {
                self.foreign_sources += 1;
                if self.foreign_sources.is_power_of_two() {
                    tracing::warn!(
                        channel,
                        source,
                        followed,
                        refused = self.foreign_sources,
                        "state from a second source refused"
                    );
                }
                false
            }
            crate::source::SourceCheck::TakenOver { previous } => {
                tracing::warn!(
                    channel,
                    source,
                    previous,
                    "the followed source fell silent: following a new one"
                );
                true
            }
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::channels;
    use lcm_types::shoal::Pose;

    fn pose(id: i32) -> Vec<u8> {
        Pose {
            robot_id: id,
            ..Pose::default()
        }
        .encode()
        .unwrap()
    }

    #[test]
    fn decode_robot_takes_the_id_from_the_channel_and_counts_what_does_not_match() {
        let mut c = InputCounters::default();
        let p3 = channels::POSE.name(3);
        assert_eq!(
            c.decode_robot(&channels::POSE, &p3, &pose(3))
                .map(|p| p.robot_id),
            Some(3)
        );
        assert!(c.decode_robot(&channels::POSE, &p3, &pose(4)).is_none());
        let no_id = format!("{}+3", channels::POSE.prefix());
        assert!(c.decode_robot(&channels::POSE, &no_id, &pose(3)).is_none());
        assert!(c.decode_robot(&channels::POSE, &p3, b"garbage").is_none());
        assert_eq!((c.id_mismatches, c.decode_errors), (2, 1));
    }
}
