//! Message signing, modelled on MAVLink 2 message signing: with a shared key every packet
//! carries a trailer after its LCM payload, and receivers drop (and count) unsigned, badly
//! signed and replayed packets.
//!
//! The trailer ([`TRAILER_LEN`] bytes, after the payload):
//!
//! | bytes | field |
//! |---|---|
//! | 4 | magic `SHS1` |
//! | 4 | sender id (u32, big-endian): one per publishing [`crate::Lcm`] |
//! | 8 | timestamp (u64, big-endian, µs): strictly increasing per sender |
//! | 16 | HMAC-SHA256 over channel length (u8), channel, payload, magic, sender id and timestamp, truncated to 128 bits |
//!
//! LCM decoders (liblcm, lcm-java/lcm-spy, Python `lcm`, shoal's own) read a message from the
//! front of the buffer and ignore trailing bytes, so signed traffic still decodes everywhere.
//! The receiver keeps the last timestamp of each sender: a packet not newer than that is a
//! replay. As in MAVLink, the timestamp is the sender's wall clock, forced strictly increasing;
//! it is never used as time by any module.
//!
//! Keys come from files ([`AuthKey::from_file`]): at least 16 bytes, readable by the owner only.
//! A key never appears in `Debug` output or logs.
//!
//! ```
//! use bus::auth::{AuthKey, Signer, Verifier};
//! let key = AuthKey::from_bytes(b"0123456789abcdef0123456789abcdef").unwrap();
//! let mut signer = Signer::new(key.clone(), 7);
//! let mut verifier = Verifier::new(key);
//! let packet = signer.sign("SHOAL_GOAL", b"payload", 1_000);
//! assert_eq!(verifier.verify("SHOAL_GOAL", &packet), Ok(&b"payload"[..]));
//! // The same packet again is a replay; another channel is a bad signature.
//! assert!(verifier.verify("SHOAL_GOAL", &packet).is_err());
//! assert!(verifier.verify("SHOAL_PATH", &packet).is_err());
//! ```

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::error::{Error, Result};

/// Marks a signed packet.
pub const MAGIC: [u8; 4] = *b"SHS1";
/// Bytes of the truncated HMAC.
pub const TAG_LEN: usize = 16;
/// Bytes the trailer adds to every packet.
pub const TRAILER_LEN: usize = MAGIC.len() + 4 + 8 + TAG_LEN;
/// Shortest key accepted, bytes.
pub const MIN_KEY_LEN: usize = 16;
/// Senders a verifier remembers; beyond this the oldest-seen are forgotten (a forgotten
/// sender's next packet is accepted once more, then tracked again).
const MAX_SENDERS: usize = 4096;

type HmacSha256 = Hmac<Sha256>;

/// A shared secret. Cheap to clone; never printed.
#[derive(Clone)]
pub struct AuthKey(Arc<Vec<u8>>);

impl std::fmt::Debug for AuthKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "AuthKey({} bytes, redacted)", self.0.len())
    }
}

impl AuthKey {
    /// A key from raw bytes (at least [`MIN_KEY_LEN`]).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < MIN_KEY_LEN {
            return Err(Error::AuthKey {
                path: String::new(),
                reason: format!(
                    "a key needs at least {MIN_KEY_LEN} bytes, got {}",
                    bytes.len()
                ),
            });
        }
        Ok(Self(Arc::new(bytes.to_vec())))
    }

    /// Reads a key file: its bytes with one trailing newline removed. Refused if it is not a
    /// regular file or if group or others may read or write it (`chmod 600`).
    pub fn from_file(path: &Path) -> Result<Self> {
        use std::os::unix::fs::PermissionsExt;
        let shown = path.display().to_string();
        let err = |reason: String| Error::AuthKey {
            path: shown.clone(),
            reason,
        };
        let meta = std::fs::metadata(path).map_err(|e| err(e.to_string()))?;
        if !meta.is_file() {
            return Err(err("not a regular file".into()));
        }
        let mode = meta.permissions().mode();
        if mode & 0o077 != 0 {
            return Err(err(format!(
                "mode {:03o} lets group or others access the key: chmod 600 it",
                mode & 0o777
            )));
        }
        let mut bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        if bytes.last() == Some(&b'\n') {
            bytes.pop();
        }
        Self::from_bytes(&bytes).map_err(|e| match e {
            Error::AuthKey { reason, .. } => err(reason),
            other => other,
        })
    }

    fn tag(&self, channel: &str, payload: &[u8], meta: &[u8]) -> [u8; TAG_LEN] {
        let mut out = [0u8; TAG_LEN];
        // HMAC takes keys of any length: `new_from_slice` cannot fail for it.
        if let Ok(mut mac) = HmacSha256::new_from_slice(&self.0) {
            let channel = channel.as_bytes();
            mac.update(&[u8::try_from(channel.len()).unwrap_or(u8::MAX)]);
            mac.update(channel);
            mac.update(payload);
            mac.update(meta);
            let full = mac.finalize().into_bytes();
            out.copy_from_slice(&full[..TAG_LEN]);
        }
        out
    }
}

/// Signs the packets of one sender.
#[derive(Debug, Clone)]
pub struct Signer {
    key: AuthKey,
    sender_id: u32,
    last_timestamp: u64,
}

impl Signer {
    /// A signer with `key` that stamps its messages as sender `sender_id`.
    pub fn new(key: AuthKey, sender_id: u32) -> Self {
        Self {
            key,
            sender_id,
            last_timestamp: 0,
        }
    }

    /// This signer's sender id.
    pub fn sender_id(&self) -> u32 {
        self.sender_id
    }

    /// `payload` followed by its trailer. `now_us` is the sender's clock; the timestamp used is
    /// forced strictly above the previous one.
    pub fn sign(&mut self, channel: &str, payload: &[u8], now_us: u64) -> Vec<u8> {
        let timestamp = now_us.max(self.last_timestamp.saturating_add(1));
        self.last_timestamp = timestamp;
        let mut meta = [0u8; TRAILER_LEN - TAG_LEN];
        meta[..4].copy_from_slice(&MAGIC);
        meta[4..8].copy_from_slice(&self.sender_id.to_be_bytes());
        meta[8..16].copy_from_slice(&timestamp.to_be_bytes());
        let tag = self.key.tag(channel, payload, &meta);
        let mut out = Vec::with_capacity(payload.len() + TRAILER_LEN);
        out.extend_from_slice(payload);
        out.extend_from_slice(&meta);
        out.extend_from_slice(&tag);
        out
    }
}

/// The payload in front of a signature trailer, if `packet` ends in one (recognised by its
/// magic; **not verified**: use [`Verifier::verify`] to trust it). For tools that show or
/// replay signed traffic without the key.
///
/// ```
/// use bus::auth::{signed_payload, AuthKey, Signer};
/// let key = AuthKey::from_bytes(&[3; 32]).unwrap();
/// let packet = Signer::new(key, 1).sign("SHOAL_GOAL", b"payload", 5);
/// assert_eq!(signed_payload(&packet), Some(&b"payload"[..]));
/// assert_eq!(signed_payload(b"payload"), None);
/// ```
pub fn signed_payload(packet: &[u8]) -> Option<&[u8]> {
    let split = packet.len().checked_sub(TRAILER_LEN)?;
    let magic = packet.get(split..split + MAGIC.len())?;
    (magic == MAGIC).then(|| &packet[..split])
}

/// Why a packet was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuthReject {
    /// No trailer (too short, or no magic where the trailer would start).
    Unsigned,
    /// A trailer whose HMAC does not match (wrong key, altered channel, payload or trailer).
    BadSignature,
    /// Correctly signed, but not newer than the last packet of its sender.
    Replayed,
}

impl std::fmt::Display for AuthReject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AuthReject::Unsigned => "unsigned",
            AuthReject::BadSignature => "bad signature",
            AuthReject::Replayed => "replayed",
        })
    }
}

/// Checks the packets one receiver sees.
#[derive(Debug, Clone)]
pub struct Verifier {
    key: AuthKey,
    last_by_sender: HashMap<u32, u64>,
}

impl Verifier {
    /// A verifier for messages signed with `key`, from any sender.
    pub fn new(key: AuthKey) -> Self {
        Self {
            key,
            last_by_sender: HashMap::new(),
        }
    }

    /// The payload of a correctly signed, fresh packet.
    pub fn verify<'a>(
        &mut self,
        channel: &str,
        packet: &'a [u8],
    ) -> std::result::Result<&'a [u8], AuthReject> {
        let Some(split) = packet.len().checked_sub(TRAILER_LEN) else {
            return Err(AuthReject::Unsigned);
        };
        let (payload, trailer) = packet.split_at(split);
        let (meta, tag) = trailer.split_at(TRAILER_LEN - TAG_LEN);
        if meta[..4] != MAGIC {
            return Err(AuthReject::Unsigned);
        }
        let expected = self.key.tag(channel, payload, meta);
        if !constant_time_eq(&expected, tag) {
            return Err(AuthReject::BadSignature);
        }
        let mut id = [0u8; 4];
        id.copy_from_slice(&meta[4..8]);
        let mut ts = [0u8; 8];
        ts.copy_from_slice(&meta[8..16]);
        let (sender, timestamp) = (u32::from_be_bytes(id), u64::from_be_bytes(ts));
        if self
            .last_by_sender
            .get(&sender)
            .is_some_and(|last| timestamp <= *last)
        {
            return Err(AuthReject::Replayed);
        }
        if self.last_by_sender.len() >= MAX_SENDERS && !self.last_by_sender.contains_key(&sender) {
            self.last_by_sender.clear();
        }
        self.last_by_sender.insert(sender, timestamp);
        Ok(payload)
    }
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::channels;
    use proptest::prelude::*;

    fn key(b: u8) -> AuthKey {
        AuthKey::from_bytes(&[b; 32]).unwrap()
    }

    #[test]
    fn unsigned_bad_and_replayed_packets_are_told_apart() {
        let mut s = Signer::new(key(1), 3);
        let mut v = Verifier::new(key(1));
        let p = s.sign("C", b"hello world", 10);
        assert_eq!(v.verify("C", &p), Ok(&b"hello world"[..]));
        assert_eq!(v.verify("C", &p), Err(AuthReject::Replayed));
        assert_eq!(v.verify("C", b"hello world"), Err(AuthReject::Unsigned));
        assert_eq!(v.verify("C", b""), Err(AuthReject::Unsigned));
        let mut other = Signer::new(key(2), 3);
        let q = other.sign("C", b"hello world", 20);
        assert_eq!(v.verify("C", &q), Err(AuthReject::BadSignature));
        // A later packet of the same sender is fresh; an earlier one (reordered) is not.
        let late = s.sign("C", b"x", 5);
        let later = s.sign("C", b"y", 5);
        assert_eq!(v.verify("C", &later), Ok(&b"y"[..]));
        assert_eq!(v.verify("C", &late), Err(AuthReject::Replayed));
    }

    #[test]
    fn short_keys_and_open_key_files_are_refused() {
        assert!(AuthKey::from_bytes(b"short").is_err());
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("key");
        std::fs::write(&p, "0123456789abcdef0123\n").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = AuthKey::from_file(&p).unwrap_err().to_string();
        assert!(e.contains("chmod 600") && e.contains("644"), "{e}");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        let k = AuthKey::from_file(&p).unwrap();
        assert_eq!(format!("{k:?}"), "AuthKey(20 bytes, redacted)");
        assert!(AuthKey::from_file(dir.path()).is_err());
    }

    proptest! {
        /// Oracle: any change to the channel, the payload or the trailer breaks the signature
        /// (or the magic), and an untouched packet verifies to its payload.
        #[test]
        fn any_altered_byte_is_refused(
            payload in proptest::collection::vec(any::<u8>(), 0..200),
            flip in any::<prop::sample::Index>(),
            bit in 0u8..8,
        ) {
            let mut s = Signer::new(key(9), 1);
            let p = s.sign(&channels::SETPOINT.name(0), &payload, 1);
            let mut v = Verifier::new(key(9));
            let mut bad = p.clone();
            let i = flip.index(bad.len());
            bad[i] ^= 1 << bit;
            prop_assert!(v.verify(&channels::SETPOINT.name(0), &bad).is_err());
            prop_assert!(v.verify(&channels::SETPOINT.name(1), &p).is_err());
            prop_assert_eq!(v.verify(&channels::SETPOINT.name(0), &p), Ok(&payload[..]));
        }
    }
}
