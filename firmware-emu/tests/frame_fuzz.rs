//! Fuzz-style properties of the frame decoder against an independent oracle (a naive
//! COBS decoder and a bitwise CRC): random bytes never panic it and never make it yield a
//! frame whose CRC is wrong; corrupted streams lose only the frames that were touched and
//! it recovers at the next valid frame. And the firmware never actuates a corrupted command.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use firmware_emu::firmware::{Firmware, FirmwareConfig, Onboard};
use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use proptest::prelude::*;
use serial_protocol::frame::{encode_frame, FrameDecoder, MAX_BODY_LEN, MIN_BODY_LEN};
use serial_protocol::protocol::{Message, Packet, VERSION_MAJOR};

/// Bit by bit, straight from the definition (poly 0x1021, init 0xFFFF).
fn crc_oracle(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data {
        for i in (0..8).rev() {
            let bit = (b >> i) & 1 == 1;
            let top = crc & 0x8000 != 0;
            crc <<= 1;
            if top != bit {
                crc ^= 0x1021;
            }
        }
    }
    crc
}

/// Naive COBS decode: read a code, copy code-1 bytes, add a zero unless code is 0xFF or
/// the block ends the segment.
fn cobs_oracle(seg: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::new();
    let mut rest = seg;
    while let Some((&code, tail)) = rest.split_first() {
        let n = usize::from(code).checked_sub(1)?;
        if tail.len() < n {
            return None;
        }
        let (block, after) = tail.split_at(n);
        if block.contains(&0) {
            return None;
        }
        out.extend_from_slice(block);
        if code != 0xFF && !after.is_empty() {
            out.push(0);
        }
        rest = after;
    }
    Some(out)
}

/// The frames a correct decoder yields for `stream`.
fn oracle_frames(stream: &[u8]) -> Vec<Vec<u8>> {
    let mut segs: Vec<&[u8]> = stream.split(|b| *b == 0).collect();
    segs.pop(); // the unfinished tail has no delimiter yet
    segs.into_iter()
        .filter(|s| !s.is_empty() && s.len() <= MAX_BODY_LEN + 4)
        .filter_map(cobs_oracle)
        .filter(|raw| (MIN_BODY_LEN + 2..=MAX_BODY_LEN + 2).contains(&raw.len()))
        .filter(|raw| {
            let (body, crc) = raw.split_at(raw.len() - 2);
            crc_oracle(body) == u16::from_le_bytes([crc[0], crc[1]])
        })
        .map(|raw| raw[..raw.len() - 2].to_vec())
        .collect()
}

fn decode_in_chunks(stream: &[u8], cuts: &[usize]) -> (Vec<Vec<u8>>, FrameDecoder) {
    let mut dec = FrameDecoder::new();
    let mut out = Vec::new();
    let mut at = 0;
    for &c in cuts {
        let c = c.min(stream.len()).max(at);
        dec.push(&stream[at..c], &mut out);
        at = c;
    }
    dec.push(&stream[at..], &mut out);
    (out, dec)
}

#[derive(Debug, Clone)]
enum Damage {
    Flip(usize, u8),
    Delete(usize),
    Insert(usize, u8),
}

fn damage(n: usize) -> impl Strategy<Value = Vec<Damage>> {
    proptest::collection::vec(
        prop_oneof![
            (0..n, 0u8..8).prop_map(|(i, b)| Damage::Flip(i, b)),
            (0..n).prop_map(Damage::Delete),
            (0..n, any::<u8>()).prop_map(|(i, b)| Damage::Insert(i, b)),
        ],
        0..8,
    )
}

fn apply(stream: &[u8], damage: &[Damage]) -> Vec<u8> {
    let mut flips = vec![0u8; stream.len()];
    let mut deleted = vec![false; stream.len()];
    let mut inserts: Vec<Vec<u8>> = vec![Vec::new(); stream.len()];
    for d in damage {
        match *d {
            Damage::Flip(i, b) => flips[i] ^= 1 << b,
            Damage::Delete(i) => deleted[i] = true,
            Damage::Insert(i, b) => inserts[i].push(b),
        }
    }
    let mut out = Vec::new();
    for (i, &b) in stream.iter().enumerate() {
        out.extend_from_slice(&inserts[i]);
        if !deleted[i] {
            out.push(b ^ flips[i]);
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_yield_exactly_the_crc_valid_frames(
        stream in proptest::collection::vec(prop_oneof![3 => any::<u8>(), 1 => Just(0u8)], 0..3000),
        cuts in proptest::collection::vec(0usize..3000, 0..20),
    ) {
        let mut cuts = cuts;
        cuts.sort_unstable();
        let (got, dec) = decode_in_chunks(&stream, &cuts);
        let want = oracle_frames(&stream);
        prop_assert_eq!(&got, &want);
        let s = dec.stats();
        prop_assert_eq!(s.frames_ok as usize, got.len());
        prop_assert_eq!(s.resyncs, s.crc_errors + s.framing_errors);
        prop_assert_eq!(s.bytes as usize, stream.len());
    }

    #[test]
    fn damaged_streams_lose_only_touched_frames_and_recover(
        bodies in proptest::collection::vec(proptest::collection::vec(any::<u8>(), MIN_BODY_LEN..=MAX_BODY_LEN), 1..12),
        last in proptest::collection::vec(any::<u8>(), MIN_BODY_LEN..=60),
        seed_damage in damage(4000),
    ) {
        let mut stream = Vec::new();
        let mut spans = Vec::new(); // (first byte, delimiter index) of each frame
        for b in &bodies {
            let start = stream.len();
            encode_frame(b, &mut stream).unwrap();
            spans.push((start, stream.len() - 1));
        }
        let damage: Vec<Damage> = seed_damage
            .into_iter()
            .filter(|d| match d {
                Damage::Flip(i, _) | Damage::Delete(i) | Damage::Insert(i, _) => *i < stream.len(),
            })
            .collect();
        let mut damaged = apply(&stream, &damage);
        // Recovery: a delimiter, then one clean frame.
        damaged.push(0);
        encode_frame(&last, &mut damaged).unwrap();
        let (got, _) = decode_in_chunks(&damaged, &[damaged.len() / 3]);
        // Nothing but CRC-valid frames, exactly as the oracle says.
        prop_assert_eq!(&got, &oracle_frames(&damaged));
        prop_assert_eq!(got.last(), Some(&last));
        // Every frame no damage touched (nor the delimiter before it) still comes out.
        let touched = |lo: usize, hi: usize| damage.iter().any(|d| match *d {
            Damage::Flip(i, _) | Damage::Delete(i) | Damage::Insert(i, _) => (lo..=hi).contains(&i),
        });
        for (k, &(start, end)) in spans.iter().enumerate() {
            let lo = if k == 0 { 0 } else { start - 1 };
            if !touched(lo, end + 1) {
                prop_assert!(got.contains(&bodies[k]), "untouched frame {} lost", k);
            }
        }
    }

    #[test]
    fn firmware_never_actuates_a_corrupted_command(
        cmds in proptest::collection::vec(proptest::array::uniform4(-4.0f32..=4.0), 1..30),
        flips in proptest::collection::vec((0usize..30, 0usize..22, 0u8..8), 0..40),
    ) {
        #[derive(Default)]
        struct Rec(Vec<[f64; 4]>);
        impl Onboard for Rec {
            fn apply_thrust(&mut self, t: [f64; 4]) { self.0.push(t); }
            fn apply_servos(&mut self, _: [f64; 8]) {}
            fn read_imu(&mut self, _: i64) -> Option<ImuReading> { None }
            fn poll_obstacles(&mut self, _: i64) -> Vec<ObstacleReading> { Vec::new() }
        }
        let mut fw = Firmware::new(FirmwareConfig::controller(0));
        let mut rec = Rec::default();
        let mut hello = Vec::new();
        encode_frame(&Packet { seq: 0, msg: Message::Hello { version_major: VERSION_MAJOR, version_minor: 0, watchdog_ms: 0, session_id: 1 } }.encode(), &mut hello).unwrap();
        fw.on_bytes(&hello, 0, &mut rec);
        let mut touched = vec![0u32; cmds.len()];
        for (k, c) in cmds.iter().enumerate() {
            let mut f = Vec::new();
            encode_frame(&Packet { seq: k as u16 + 1, msg: Message::ThrustCmd { thrust_n: *c } }.encode(), &mut f).unwrap();
            // At most three flipped bits per frame: CRC-16/CCITT detects every such error.
            let clean = f.clone();
            for &(_, byte, bit) in flips.iter().filter(|(fk, _, _)| *fk == k).take(3) {
                let byte = byte % (f.len() - 1); // leave the delimiter
                f[byte] ^= 1 << bit;
            }
            touched[k] = u32::from(f != clean); // two flips of one bit cancel out

            fw.on_bytes(&f, k as i64, &mut rec);
        }
        let sent: Vec<[f64; 4]> = cmds.iter().map(|c| c.map(f64::from)).collect();
        prop_assert_eq!(rec.0.first(), Some(&[0.0; 4])); // the HELLO's zeroing
        let applied = &rec.0[1..];
        let clean: Vec<[f64; 4]> = sent.iter().zip(&touched).filter(|(_, t)| **t == 0).map(|(c, _)| *c).collect();
        // Exactly the untouched commands, in order: none lost, none invented.
        prop_assert_eq!(applied, clean.as_slice());
    }
}
