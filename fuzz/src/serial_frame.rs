//! `serial_frame`: `serial_protocol::frame::FrameDecoder` (COBS + CRC-16) on arbitrary byte
//! streams, and `protocol::Packet::decode` on what it yields.
//!
//! Input: a split byte (how the stream is chunked), a length byte for a good frame's body,
//! then the stream. Oracles:
//! - the frames equal those of an independent reference (split at 0x00, a plain COBS decoder,
//!   a bit-by-bit CRC-16/CCITT-FALSE), whatever the chunking, and the stats add up;
//! - every frame's CRC is valid (checked by the reference) and its length in bounds;
//! - a valid frame appended after the garbage is recovered: always when the decoder sat
//!   between frames, and a second valid frame always (the garbage costs at most one frame);
//! - a packet that parses encodes back to the same body (the heartbeat's reserved byte
//!   aside, which is written as 0).

use serial_protocol::frame::{
    encode_frame, DecoderStats, FrameDecoder, DELIMITER, MAX_BODY_LEN, MAX_ENCODED_LEN,
    MIN_BODY_LEN,
};
use serial_protocol::protocol::{msg_type, Packet};

/// CRC-16/CCITT-FALSE, one bit at a time (no table).
pub fn crc16_bitwise(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// Plain COBS decoding of one segment (no zero inside it).
fn cobs_reference(seg: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::new();
    let mut rest = seg;
    while let Some((&code, tail)) = rest.split_first() {
        let n = usize::from(code).checked_sub(1)?;
        if tail.len() < n {
            return None;
        }
        let (block, after) = tail.split_at(n);
        out.extend_from_slice(block);
        rest = after;
        if code != 0xFF && !rest.is_empty() {
            out.push(0);
        }
    }
    Some(out)
}

/// What the reference makes of a stream: the good bodies and (ok, crc, framing) counts.
fn reference(stream: &[u8]) -> (Vec<Vec<u8>>, DecoderStats) {
    let mut stats = DecoderStats {
        bytes: stream.len() as u64,
        ..DecoderStats::default()
    };
    let mut frames = Vec::new();
    let mut segments: Vec<&[u8]> = stream.split(|&b| b == DELIMITER).collect();
    segments.pop(); // the unterminated tail is still in flight
    for seg in segments.into_iter().filter(|s| !s.is_empty()) {
        let raw = if seg.len() > MAX_ENCODED_LEN {
            None
        } else {
            cobs_reference(seg)
        };
        match raw.filter(|r| r.len() >= MIN_BODY_LEN + 2 && r.len() <= MAX_BODY_LEN + 2) {
            None => stats.framing_errors += 1,
            Some(r) => {
                let (body, crc) = r.split_at(r.len() - 2);
                if crc16_bitwise(body).to_le_bytes() == crc {
                    stats.frames_ok += 1;
                    frames.push(body.to_vec());
                } else {
                    stats.crc_errors += 1;
                }
            }
        }
    }
    stats.resyncs = stats.crc_errors + stats.framing_errors;
    (frames, stats)
}

pub fn run(data: &[u8]) {
    let [split, body_len, stream @ ..] = data else {
        return;
    };
    // Whole, then in chunks of 1..=16 bytes.
    let mut whole = FrameDecoder::new();
    let mut frames = Vec::new();
    whole.push(stream, &mut frames);
    let mut chunked = FrameDecoder::new();
    let mut frames2 = Vec::new();
    for c in stream.chunks(usize::from(split % 16) + 1) {
        chunked.push(c, &mut frames2);
    }
    assert_eq!(frames, frames2, "chunking changed the frames");
    assert_eq!(whole.stats(), chunked.stats(), "chunking changed the stats");
    let (want, want_stats) = reference(stream);
    assert_eq!(frames, want, "frames differ from the reference decoder");
    assert_eq!(
        whole.stats(),
        want_stats,
        "stats differ from the reference decoder"
    );
    for f in &frames {
        assert!((MIN_BODY_LEN..=MAX_BODY_LEN).contains(&f.len()));
        check_packet(f);
    }

    // Recovery: two valid frames after the garbage.
    let n = MIN_BODY_LEN + usize::from(*body_len) % (MAX_BODY_LEN - MIN_BODY_LEN + 1);
    let body_a: Vec<u8> = stream.iter().copied().cycle().take(n).collect();
    let body_a = if body_a.len() == n {
        body_a
    } else {
        vec![0x5A; n]
    };
    let body_b = vec![msg_type::HOST_HEARTBEAT, 1, 0, 0];
    let mut good = Vec::new();
    encode_frame(&body_a, &mut good).expect("a body of valid length frames");
    encode_frame(&body_b, &mut good).expect("a body of valid length frames");
    let between = !whole.in_frame();
    let mut after = Vec::new();
    whole.push(&good, &mut after);
    if between {
        assert_eq!(
            after,
            vec![body_a, body_b],
            "frames after idle garbage were lost"
        );
    } else {
        assert_eq!(
            after.last(),
            Some(&body_b),
            "the second frame after garbage was lost"
        );
        assert!(after.len() <= 2);
    }
    assert!(!whole.in_frame(), "a delimiter ends every frame");
}

fn check_packet(body: &[u8]) {
    let Ok(p) = Packet::decode(body) else {
        return;
    };
    let mut again = p.encode();
    if body.first() == Some(&msg_type::DEVICE_HEARTBEAT) {
        // Offset 3 + 9: the reserved byte after `flags`.
        if let (Some(a), Some(b)) = (again.get_mut(12), body.get(12)) {
            assert_eq!(*a, 0, "reserved byte is written as 0");
            *a = *b;
        }
    }
    assert_eq!(again, body, "packet {p:?} does not encode back to its body");
}
