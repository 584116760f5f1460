//! Framing: CRC-16/CCITT-FALSE over the frame, COBS stuffing, a 0x00 delimiter.
//!
//! On the wire a frame is `COBS(body ‖ crc16_le(body)) 0x00`. COBS removes every 0x00 from
//! the stuffed bytes, so 0x00 only ever appears as the delimiter: a receiver that loses
//! sync (a flipped bit, a dropped byte, a cable plugged in mid-stream) throws away what it
//! has and is back in sync at the next 0x00, losing at most the frame in flight. The CRC
//! catches what COBS cannot (every 1- and 2-bit error and every burst up to 16 bits in
//! frames of this size; other damage gets through with probability 2⁻¹⁶, and
//! [`crate::protocol`] still checks type, length and ranges after that).
//!
//! ```
//! use serial_protocol::frame::{crc16, encode_frame, FrameDecoder};
//! assert_eq!(crc16(b"123456789"), 0x29B1);
//! let mut wire = Vec::new();
//! encode_frame(&[0x82, 0x01, 0x00, 0x2A], &mut wire).unwrap();
//! let mut dec = FrameDecoder::new();
//! let mut frames = Vec::new();
//! dec.push(&[0x55, 0x13, 0x00], &mut frames); // line noise: discarded at the delimiter
//! dec.push(&wire, &mut frames);
//! assert_eq!(frames, vec![vec![0x82, 0x01, 0x00, 0x2A]]);
//! assert_eq!(dec.stats().resyncs, 1);
//! ```

use super::SerialError;

/// Longest frame body (type, sequence number, payload), bytes. The CRC comes on top.
pub const MAX_BODY_LEN: usize = 254;
/// Shortest body: type (1) + sequence number (2).
pub const MIN_BODY_LEN: usize = 3;
/// Longest stuffed frame without its delimiter: body + CRC + COBS overhead.
pub const MAX_ENCODED_LEN: usize = MAX_BODY_LEN + 2 + 2;
/// The frame delimiter.
pub const DELIMITER: u8 = 0x00;

const fn crc_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

static CRC_TABLE: [u16; 256] = crc_table();

/// CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final
/// XOR. Check value: `crc16(b"123456789") == 0x29B1`.
pub fn crc16(data: &[u8]) -> u16 {
    data.iter().fold(0xFFFF, |crc, &b| {
        let idx = usize::from((crc >> 8) as u8 ^ b);
        (crc << 8) ^ CRC_TABLE.get(idx).copied().unwrap_or(0)
    })
}

/// COBS-encodes `data` (no delimiter) onto `out`. Every output byte is non-zero.
pub fn cobs_encode(data: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0); // placeholder for the first code byte
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            if let Some(slot) = out.get_mut(code_at) {
                *slot = code;
            }
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                if let Some(slot) = out.get_mut(code_at) {
                    *slot = code;
                }
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    if let Some(slot) = out.get_mut(code_at) {
        *slot = code;
    }
}

/// Decodes one COBS block (the bytes between two delimiters). `None` if it is not valid
/// COBS (a zero byte inside, or a code byte pointing past the end).
pub fn cobs_decode(data: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(data.len());
    let mut i = 0;
    while i < data.len() {
        let code = *data.get(i)?;
        if code == 0 {
            return None;
        }
        let end = i + usize::from(code);
        if end > data.len() {
            return None;
        }
        let block = data.get(i + 1..end)?;
        if block.contains(&0) {
            return None;
        }
        out.extend_from_slice(block);
        i = end;
        if code != 0xFF && i < data.len() {
            out.push(0);
        }
    }
    Some(out)
}

/// Appends `body ‖ crc16_le(body)`, COBS-stuffed and delimited, to `out`.
pub fn encode_frame(body: &[u8], out: &mut Vec<u8>) -> Result<(), SerialError> {
    if body.len() < MIN_BODY_LEN || body.len() > MAX_BODY_LEN {
        return Err(SerialError::FrameTooLong { len: body.len() });
    }
    let mut raw = Vec::with_capacity(body.len() + 2);
    raw.extend_from_slice(body);
    raw.extend_from_slice(&crc16(body).to_le_bytes());
    cobs_encode(&raw, out);
    out.push(DELIMITER);
    Ok(())
}

/// What a [`FrameDecoder`] has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Bytes pushed in.
    pub bytes: u64,
    /// Frames that passed COBS, length and CRC checks.
    pub frames_ok: u64,
    /// Frames that decoded but whose CRC did not match.
    pub crc_errors: u64,
    /// Segments that were not valid COBS, too short or too long.
    pub framing_errors: u64,
    /// Times bytes were thrown away up to the next delimiter (`crc_errors + framing_errors`).
    pub resyncs: u64,
}

/// Streaming frame decoder: push bytes in any chunks, get CRC-checked bodies out.
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    overflow: bool,
    stats: DecoderStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// An empty decoder, its counts at zero.
    pub fn new() -> Self {
        Self {
            buf: Vec::with_capacity(MAX_ENCODED_LEN),
            overflow: false,
            stats: DecoderStats::default(),
        }
    }

    /// Feeds bytes; every complete, CRC-valid frame body (CRC removed) is appended to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Vec<u8>>) {
        self.stats.bytes += bytes.len() as u64;
        for &b in bytes {
            if b != DELIMITER {
                if self.buf.len() < MAX_ENCODED_LEN {
                    self.buf.push(b);
                } else {
                    self.overflow = true;
                }
                continue;
            }
            if let Some(body) = self.finish_segment() {
                out.push(body);
            }
        }
    }

    /// Drops a partial frame (after a reconnect, the old stream's tail means nothing).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.overflow = false;
    }

    /// What the decoder has seen since it was made ([`FrameDecoder::reset`] keeps the counts).
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// True while bytes of an unfinished frame are buffered.
    pub fn in_frame(&self) -> bool {
        !self.buf.is_empty() || self.overflow
    }

    fn finish_segment(&mut self) -> Option<Vec<u8>> {
        let overflow = std::mem::take(&mut self.overflow);
        if self.buf.is_empty() && !overflow {
            return None; // back-to-back delimiters are idle fill
        }
        let decoded = if overflow {
            None
        } else {
            cobs_decode(&self.buf)
        };
        self.buf.clear();
        let Some(mut raw) =
            decoded.filter(|r| (MIN_BODY_LEN + 2..=MAX_BODY_LEN + 2).contains(&r.len()))
        else {
            self.stats.framing_errors += 1;
            self.stats.resyncs += 1;
            return None;
        };
        let split = raw.len() - 2;
        let got = u16::from_le_bytes([raw[split], raw[split + 1]]);
        raw.truncate(split);
        if crc16(&raw) != got {
            self.stats.crc_errors += 1;
            self.stats.resyncs += 1;
            return None;
        }
        self.stats.frames_ok += 1;
        Some(raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
        assert_eq!(crc16(b""), 0xFFFF);
    }

    #[test]
    fn cobs_known_vectors() {
        // From the COBS paper / Wikipedia examples.
        let cases: &[(&[u8], &[u8])] = &[
            (&[0x00], &[0x01, 0x01]),
            (&[0x00, 0x00], &[0x01, 0x01, 0x01]),
            (&[0x11, 0x22, 0x00, 0x33], &[0x03, 0x11, 0x22, 0x02, 0x33]),
            (&[0x11, 0x22, 0x33, 0x44], &[0x05, 0x11, 0x22, 0x33, 0x44]),
            (&[0x11, 0x00, 0x00, 0x00], &[0x02, 0x11, 0x01, 0x01, 0x01]),
        ];
        for (plain, stuffed) in cases {
            let mut out = Vec::new();
            cobs_encode(plain, &mut out);
            assert_eq!(&out, stuffed, "encode {plain:02x?}");
            assert_eq!(cobs_decode(stuffed).as_deref(), Some(*plain));
        }
        let long: Vec<u8> = (1..=254).collect();
        let mut out = Vec::new();
        cobs_encode(&long, &mut out);
        assert_eq!(out.len(), 256);
        assert_eq!(out[0], 0xFF);
        assert_eq!(cobs_decode(&out), Some(long));
    }

    #[test]
    fn cobs_rejects_bad_blocks() {
        assert_eq!(cobs_decode(&[0x05, 0x11]), None);
        assert_eq!(cobs_decode(&[0x03, 0x00, 0x11]), None);
        assert_eq!(cobs_decode(&[0x00]), None);
    }

    #[test]
    fn decoder_handles_split_chunks_and_idle_fill() {
        let mut wire = vec![0, 0];
        encode_frame(&[1, 2, 3, 0, 5], &mut wire).unwrap();
        encode_frame(&[9, 0, 0], &mut wire).unwrap();
        let mut dec = FrameDecoder::new();
        let mut out = Vec::new();
        for b in &wire {
            dec.push(std::slice::from_ref(b), &mut out);
        }
        assert_eq!(out, vec![vec![1, 2, 3, 0, 5], vec![9, 0, 0]]);
        assert_eq!(dec.stats().resyncs, 0);
        assert_eq!(dec.stats().frames_ok, 2);
    }

    #[test]
    fn decoder_counts_crc_and_overflow() {
        let mut wire = Vec::new();
        encode_frame(&[1, 2, 3, 4], &mut wire).unwrap();
        wire[2] ^= 0x40;
        let mut dec = FrameDecoder::new();
        let mut out = Vec::new();
        dec.push(&wire, &mut out);
        assert!(out.is_empty());
        assert_eq!(dec.stats().crc_errors, 1);
        dec.push(&[0x42; 1000], &mut out);
        dec.push(&[0], &mut out);
        assert_eq!(dec.stats().framing_errors, 1);
        assert_eq!(dec.stats().resyncs, 2);
        let mut good = Vec::new();
        encode_frame(&[7, 7, 7], &mut good).unwrap();
        dec.push(&good, &mut out);
        assert_eq!(out, vec![vec![7, 7, 7]]);
    }

    #[test]
    fn encode_refuses_bad_lengths() {
        let mut out = Vec::new();
        assert!(encode_frame(&[1, 2], &mut out).is_err());
        assert!(encode_frame(&[1; MAX_BODY_LEN + 1], &mut out).is_err());
        assert!(encode_frame(&[1; MAX_BODY_LEN], &mut out).is_ok());
        assert!(out.len() <= MAX_ENCODED_LEN + 1);
    }
}
