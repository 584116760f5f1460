//! `generated_decode`: every generated `lcm_types::shoal` type's `decode` on arbitrary bytes.
//!
//! Input: a selector byte, then the bytes. The selector's low 7 bits pick the type; with the
//! high bit clear the type's fingerprint is put in front of the bytes (so the fuzzer works
//! on bodies), with it set the bytes are decoded as they are.
//!
//! Oracles: decoding allocates at most a fixed multiple of its input; a successful decode
//! re-encodes to exactly the input bytes, except that a `boolean` byte other than 0 or 1
//! (read as true, like liblcm) is written back as 1 — so for types without booleans the
//! bytes must be identical; `body_size` matches the encoding; the re-encoding is a fixed
//! point of decode-then-encode.

use crate::alloc::{assert_bounded, peak_during};
use lcm_types::codegen::{TypeRef, TypeSet};
use lcm_types::shoal;
use lcm_types::{DecodeError, Message};
use std::collections::HashSet;
use std::sync::OnceLock;

/// Decoded values take at most a few times their wire size (a 5-byte empty string becomes a
/// 24-byte `String`); a length field trusted before it is checked blows far past this.
pub const PER_BYTE: usize = 8;
pub const SLACK: usize = 4096;

/// One generated type, with monomorphised entry points.
pub struct Entry {
    pub name: &'static str,
    pub fingerprint: u64,
    /// Decodes a top-level message and re-encodes it.
    pub round_trip: fn(&[u8]) -> Result<Vec<u8>, DecodeError>,
    check: fn(&[u8]),
}

fn round_trip<T: Message>(bytes: &[u8]) -> Result<Vec<u8>, DecodeError> {
    let t = T::decode(bytes)?;
    Ok(t.encode().expect("a decoded message encodes again"))
}

macro_rules! entries {
    ($($t:ident),* $(,)?) => {
        /// Every generated shoal type.
        pub const TYPES: &[Entry] = &[$(Entry {
            name: <shoal::$t as Message>::TYPE_NAME,
            fingerprint: <shoal::$t as Message>::FINGERPRINT,
            round_trip: round_trip::<shoal::$t>,
            check: check::<shoal::$t>,
        }),*];
    };
}

entries!(
    Collision,
    FormationState,
    Goal,
    ImuSample,
    ObstacleList,
    ObstacleReport,
    Path,
    Pose,
    RobotStatus,
    ServoCommand,
    Setpoint,
    SimClock,
    SimTruth,
    RobotTruth,
    ThrusterCommand,
    RunInfo,
);

/// The entry for a fingerprint.
pub fn by_fingerprint(fp: u64) -> Option<&'static Entry> {
    TYPES.iter().find(|e| e.fingerprint == fp)
}

/// Types that contain a `boolean` somewhere (directly or in a nested struct).
fn with_booleans() -> &'static HashSet<String> {
    static SET: OnceLock<HashSet<String>> = OnceLock::new();
    SET.get_or_init(|| {
        let ts = TypeSet::from_sources(lcm_types::SHOAL_SCHEMAS).expect("shoal's schemas resolve");
        fn has_bool(ts: &TypeSet, name: &str, depth: u32) -> bool {
            let Some(s) = ts.get(name) else { return false };
            depth < 16
                && s.members.iter().any(|m| match &m.ty {
                    TypeRef::Primitive(p) => *p == lcm_types::codegen::Primitive::Boolean,
                    TypeRef::Struct(t) => has_bool(ts, t, depth + 1),
                })
        }
        ts.structs()
            .iter()
            .map(|s| s.full_name())
            .filter(|n| has_bool(&ts, n, 0))
            .collect()
    })
}

pub fn run(data: &[u8]) {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let entry = &TYPES[usize::from(sel & 0x7f) % TYPES.len()];
    if sel & 0x80 != 0 {
        (entry.check)(rest);
    } else {
        let mut bytes = entry.fingerprint.to_be_bytes().to_vec();
        bytes.extend_from_slice(rest);
        (entry.check)(&bytes);
    }
}

fn check<T: Message>(x: &[u8]) {
    let name = T::TYPE_NAME;
    let (res, peak) = peak_during(|| T::decode(x));
    assert_bounded(name, peak, x.len(), PER_BYTE, SLACK);
    let t = match res {
        Ok(t) => t,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    let _ = format!("{t:?}");
    let y = t
        .encode()
        .unwrap_or_else(|e| panic!("{name}: a decoded message does not encode: {e}"));
    assert_eq!(y.len(), x.len(), "{name}: re-encoded length differs");
    assert_eq!(8 + t.body_size(), y.len(), "{name}: body_size is wrong");
    if with_booleans().contains(name) {
        for (i, (&a, &b)) in x.iter().zip(&y).enumerate() {
            assert!(
                a == b || (a > 1 && b == 1),
                "{name}: byte {i} changed from {a:#04x} to {b:#04x} through decode/encode"
            );
        }
    } else {
        assert_eq!(y, x, "{name}: decode then encode changed the bytes");
    }
    let t2 = T::decode(&y).unwrap_or_else(|e| panic!("{name}: re-encoded bytes fail: {e}"));
    let z = t2.encode().expect("encodes");
    assert_eq!(z, y, "{name}: decode/encode is not a fixed point");
}
