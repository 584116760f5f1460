//! Generated code and the dynamic codec agree on every shoal and corpus type: on random valid
//! values (both directions) and on corrupted bytes (same value or the same `DecodeError`).
//! Neither ever panics.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{entries, random_value, registry, rng};
use lcm_types::dynamic::{Error, TypeRegistry};
use lcm_types::DecodeError;
use proptest::prelude::*;
use rand::Rng;

#[test]
fn the_table_covers_every_type() {
    let reg = registry();
    let mut from_schemas: Vec<&str> = reg.type_names();
    let mut from_table: Vec<&str> = entries().iter().map(|e| e.name).collect();
    from_schemas.sort_unstable();
    from_table.sort_unstable();
    assert_eq!(from_schemas, from_table);
    for e in entries() {
        assert_eq!(
            reg.types().fingerprint(e.name),
            Some(e.fingerprint),
            "{}",
            e.name
        );
    }
}

#[test]
fn defaults_agree() {
    let reg = registry();
    for e in entries() {
        let bytes = (e.default_bytes)();
        let (name, v) = reg.decode(&bytes).unwrap();
        assert_eq!(name, e.name);
        assert_eq!(reg.encode(e.name, &v).unwrap(), bytes, "{}", e.name);
    }
}

/// Both decoders on the same bytes: the same value (compared as JSON, which does not keep NaN
/// payloads), or the same error.
fn assert_same_verdict(reg: &TypeRegistry, e: &common::Entry, bytes: &[u8]) {
    let generated = (e.decode_encode)(bytes);
    let dynamic = reg.decode_as(e.name, bytes);
    match (generated, dynamic) {
        (Ok(g), Ok(d)) => assert_eq!(reg.decode_as(e.name, &g).unwrap(), d, "{}", e.name),
        (Err(g), Err(Error::Decode(d))) => assert_eq!(g, d, "{}", e.name),
        (g, d) => panic!("{}: generated {g:?} vs dynamic {d:?}", e.name),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn random_values_round_trip_through_both(seed in any::<u64>()) {
        let reg = registry();
        let mut rng = rng(seed);
        for e in entries() {
            let v = random_value(reg.types(), e.name, &mut rng, 0);
            let bytes = reg.encode(e.name, &v).unwrap();
            // Generated decode of dynamic-encoded bytes, re-encoded: identical bytes.
            let again = (e.decode_encode)(&bytes).unwrap();
            prop_assert_eq!(&again, &bytes, "{}", e.name);
            // Dynamic decode of generated-encoded bytes: the original JSON.
            prop_assert_eq!(reg.decode_as(e.name, &again).unwrap(), v, "{}", e.name);
        }
    }

    #[test]
    fn corrupted_encodings_get_the_same_verdict(seed in any::<u64>()) {
        let reg = registry();
        let mut rng = rng(seed);
        for e in entries() {
            let v = random_value(reg.types(), e.name, &mut rng, 0);
            let bytes = reg.encode(e.name, &v).unwrap();
            // Truncations: the first bytes, then random cut points.
            let cuts: Vec<usize> = (0..bytes.len().min(12))
                .chain((0..12).map(|_| rng.gen_range(0..bytes.len())))
                .collect();
            for cut in cuts {
                let g = (e.decode_encode)(&bytes[..cut]);
                prop_assert!(g.is_err(), "{} accepted a truncation at {cut}", e.name);
                assert_same_verdict(reg, &e, &bytes[..cut]);
            }
            // Random byte mutations, keeping the fingerprint so the body gets parsed.
            for _ in 0..8 {
                let mut m = bytes.clone();
                if m.len() > 8 {
                    for _ in 0..rng.gen_range(1..4) {
                        let i = rng.gen_range(8..m.len());
                        m[i] = match rng.gen_range(0..3) {
                            0 => rng.gen(),
                            1 => 0xff,
                            _ => m[i] ^ 0x80,
                        };
                    }
                }
                if rng.gen_bool(0.3) {
                    m.push(rng.gen());
                }
                assert_same_verdict(reg, &e, &m);
            }
        }
    }

    #[test]
    fn random_bodies_never_panic(body in proptest::collection::vec(any::<u8>(), 0..96), which in any::<usize>()) {
        let reg = registry();
        let all = entries();
        let e = &all[which % all.len()];
        let mut bytes = e.fingerprint.to_be_bytes().to_vec();
        bytes.extend_from_slice(&body);
        assert_same_verdict(reg, e, &bytes);
        // Without a valid fingerprint: both reject.
        prop_assert!((e.decode_encode)(&body).is_err() || body.get(..8) == Some(&e.fingerprint.to_be_bytes()[..]));
        let _ = reg.decode(&body);
    }
}

#[test]
fn errors_are_distinct_variants() {
    use lcm_types::corpus::lcmtest::Primitives;
    use lcm_types::Message;
    let ok = Primitives {
        num_ranges: 1,
        ranges: vec![5],
        name: "ab".into(),
        ..Default::default()
    };
    let bytes = ok.encode().unwrap();
    // Layout: fp(8) i8(1) i16(2) num_ranges(4) i64(8) ranges(2) position(12) orientation(32) name(4+3) enabled(1).
    let name_at = 8 + 1 + 2 + 4 + 8 + 2 + 12 + 32;
    let with = |at: usize, patch: &[u8]| {
        let mut b = bytes.clone();
        b[at..at + patch.len()].copy_from_slice(patch);
        Primitives::decode(&b).unwrap_err()
    };
    assert!(matches!(
        with(0, &[0]),
        DecodeError::WrongFingerprint { .. }
    ));
    assert!(matches!(
        Primitives::decode(&bytes[..20]),
        Err(DecodeError::Truncated { .. })
    ));
    assert!(matches!(
        with(11, &(-1i32).to_be_bytes()),
        DecodeError::NegativeLength { length: -1, .. }
    ));
    assert!(matches!(
        with(11, &i32::MAX.to_be_bytes()),
        DecodeError::ImpossibleLength {
            field: "primitives_t.ranges",
            ..
        }
    ));
    assert!(matches!(
        with(name_at + 6, b"x"),
        DecodeError::StringMissingNul {
            field: "primitives_t.name",
            ..
        }
    ));
    assert!(matches!(
        with(name_at + 4, &[0xff]),
        DecodeError::InvalidUtf8 {
            field: "primitives_t.name",
            ..
        }
    ));
    assert!(matches!(
        with(name_at + 4, &[0]),
        DecodeError::StringInteriorNul {
            field: "primitives_t.name",
            ..
        }
    ));
    let mut long = bytes.clone();
    long.push(0);
    assert!(matches!(
        Primitives::decode(&long),
        Err(DecodeError::TrailingBytes { extra: 1, .. })
    ));
}
