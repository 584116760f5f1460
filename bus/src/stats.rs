//! Counters kept by the dispatcher, per channel and per subscription.
//!
//! A packet is counted once for every subscription it is delivered to: with two subscriptions
//! matching `SHOAL_POSE_0`, each packet adds 2 to that channel's `received`.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use lcm_types::DecodeError;

/// A snapshot of one channel's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ChannelStats {
    /// Deliveries to subscriptions (one per matching subscription per packet).
    pub received: u64,
    /// Payload bytes of those deliveries.
    pub bytes: u64,
    /// Packets whose fingerprint is not the subscribed type's.
    pub wrong_fingerprint: u64,
    /// Packets with the right fingerprint but a broken body (truncated, bad lengths, ...).
    pub corrupt: u64,
    /// Messages dropped because a subscription queue was full.
    pub dropped: u64,
    /// With a signing key ([`crate::auth`]): packets without a trailer, dropped.
    pub unsigned: u64,
    /// ... with a trailer whose signature does not match, dropped.
    pub bad_signature: u64,
    /// ... correctly signed but not newer than their sender's last packet, dropped.
    pub replayed: u64,
}

impl ChannelStats {
    /// All packets dropped by signature checks.
    pub fn auth_rejected(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replayed
    }

    /// All decode errors.
    pub fn decode_errors(&self) -> u64 {
        self.wrong_fingerprint + self.corrupt
    }
}

/// A snapshot of one subscription's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriptionStats {
    /// Packets handed to this subscription by liblcm.
    pub received: u64,
    /// Messages put on the queue (or handed to the callback, for callback subscriptions).
    pub queued: u64,
    /// Messages dropped because the queue was full (newest dropped).
    pub dropped: u64,
    /// Packets with a foreign fingerprint.
    pub wrong_fingerprint: u64,
    /// Packets with a broken body.
    pub corrupt: u64,
    /// Packets dropped by signature checks (unsigned, badly signed or replayed).
    pub auth_rejected: u64,
}

impl SubscriptionStats {
    /// All decode errors.
    pub fn decode_errors(&self) -> u64 {
        self.wrong_fingerprint + self.corrupt
    }
}

/// A snapshot of a whole [`crate::Lcm`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Per-channel counters, by channel name.
    pub channels: BTreeMap<String, ChannelStats>,
    /// `lcm_handle_timeout` calls that returned an error.
    pub handle_errors: u64,
    /// Panics caught inside the message callback (should stay 0).
    pub callback_panics: u64,
}

impl BusStats {
    /// Counters of `channel` (zero if never seen).
    pub fn channel(&self, channel: &str) -> ChannelStats {
        self.channels.get(channel).copied().unwrap_or_default()
    }
    /// Sum over all channels.
    pub fn total(&self) -> ChannelStats {
        self.channels
            .values()
            .fold(ChannelStats::default(), |a, c| ChannelStats {
                received: a.received + c.received,
                bytes: a.bytes + c.bytes,
                wrong_fingerprint: a.wrong_fingerprint + c.wrong_fingerprint,
                corrupt: a.corrupt + c.corrupt,
                dropped: a.dropped + c.dropped,
                unsigned: a.unsigned + c.unsigned,
                bad_signature: a.bad_signature + c.bad_signature,
                replayed: a.replayed + c.replayed,
            })
    }
}

/// Counters written only by the dispatching thread (liblcm callbacks never run concurrently:
/// `Lcm` serialises every `lcm_handle` call), read by any thread. Writes are plain relaxed
/// load+store rather than read-modify-write, which keeps the hot path free of locked
/// instructions; should two writers ever race, a count could be lost but nothing unsound
/// happens.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    received: AtomicU64,
    bytes: AtomicU64,
    queued: AtomicU64,
    dropped: AtomicU64,
    wrong_fingerprint: AtomicU64,
    corrupt: AtomicU64,
    unsigned: AtomicU64,
    bad_signature: AtomicU64,
    replayed: AtomicU64,
}

/// What happened to one delivery.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
    Queued,
    Dropped,
    WrongFingerprint,
    Corrupt,
    Unsigned,
    BadSignature,
    Replayed,
}

impl Outcome {
    pub(crate) fn of_auth_reject(r: crate::auth::AuthReject) -> Self {
        match r {
            crate::auth::AuthReject::Unsigned => Outcome::Unsigned,
            crate::auth::AuthReject::BadSignature => Outcome::BadSignature,
            crate::auth::AuthReject::Replayed => Outcome::Replayed,
        }
    }

    pub(crate) fn of_decode_error(e: &DecodeError) -> Self {
        match e {
            DecodeError::WrongFingerprint { .. } => Outcome::WrongFingerprint,
            _ => Outcome::Corrupt,
        }
    }
}

#[inline]
fn bump(a: &AtomicU64, n: u64) {
    a.store(a.load(Ordering::Relaxed).wrapping_add(n), Ordering::Relaxed);
}

impl Counters {
    #[inline]
    pub(crate) fn record(&self, bytes: usize, outcome: Outcome) {
        bump(&self.received, 1);
        bump(&self.bytes, bytes as u64);
        let field = match outcome {
            Outcome::Queued => &self.queued,
            Outcome::Dropped => &self.dropped,
            Outcome::WrongFingerprint => &self.wrong_fingerprint,
            Outcome::Corrupt => &self.corrupt,
            Outcome::Unsigned => &self.unsigned,
            Outcome::BadSignature => &self.bad_signature,
            Outcome::Replayed => &self.replayed,
        };
        bump(field, 1);
    }

    fn load(a: &AtomicU64) -> u64 {
        a.load(Ordering::Relaxed)
    }

    pub(crate) fn channel_snapshot(&self) -> ChannelStats {
        ChannelStats {
            received: Self::load(&self.received),
            bytes: Self::load(&self.bytes),
            wrong_fingerprint: Self::load(&self.wrong_fingerprint),
            corrupt: Self::load(&self.corrupt),
            dropped: Self::load(&self.dropped),
            unsigned: Self::load(&self.unsigned),
            bad_signature: Self::load(&self.bad_signature),
            replayed: Self::load(&self.replayed),
        }
    }

    pub(crate) fn subscription_snapshot(&self) -> SubscriptionStats {
        SubscriptionStats {
            received: Self::load(&self.received),
            queued: Self::load(&self.queued),
            dropped: Self::load(&self.dropped),
            wrong_fingerprint: Self::load(&self.wrong_fingerprint),
            corrupt: Self::load(&self.corrupt),
            auth_rejected: Self::load(&self.unsigned)
                + Self::load(&self.bad_signature)
                + Self::load(&self.replayed),
        }
    }
}

/// Per-channel counters of one `Lcm`, plus instance-wide ones.
#[derive(Debug, Default)]
pub(crate) struct StatsRegistry {
    channels: Mutex<HashMap<String, Arc<Counters>>>,
    pub(crate) handle_errors: AtomicU64,
    pub(crate) callback_panics: AtomicU64,
}

impl StatsRegistry {
    /// The counters of `channel`, created on first use.
    pub(crate) fn channel(&self, channel: &str) -> Arc<Counters> {
        // A panic while holding this lock cannot leave the map inconsistent, so poisoning is
        // ignored.
        let mut map = self.channels.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(c) = map.get(channel) {
            return Arc::clone(c);
        }
        let c = Arc::new(Counters::default());
        map.insert(channel.to_owned(), Arc::clone(&c));
        c
    }

    pub(crate) fn snapshot(&self) -> BusStats {
        let map = self.channels.lock().unwrap_or_else(PoisonError::into_inner);
        BusStats {
            channels: map
                .iter()
                .map(|(k, v)| (k.clone(), v.channel_snapshot()))
                .collect(),
            handle_errors: self.handle_errors.load(Ordering::Relaxed),
            callback_panics: self.callback_panics.load(Ordering::Relaxed),
        }
    }
}
