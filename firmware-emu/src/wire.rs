//! What a real wire does and a pseudo-terminal does not: take time, damage bytes, and
//! turn into garbage at the wrong baud rate. Used by the firmware emulator.
//!
//! - [`WirePacer`]: a UART at `baud` sends 10 bits per byte (start, 8 data, stop), so a byte
//!   is done `10 / baud` s after the line is free. A pty moves bytes instantly, so the
//!   emulator delays each byte to its wire time in both directions.
//! - [`FaultInjector`]: seeded per-byte faults: a flipped bit, a dropped byte, a byte sent
//!   twice (ChaCha8, so a seed replays the same damage for the same byte stream).
//! - [`uart_resample`]: what a receiver sampling at one rate makes of bytes sent at another.
//!
//! ```
//! use firmware_emu::wire::{uart_resample, FaultInjector, WireFaults, WirePacer};
//! assert_eq!(WirePacer::new(115_200).byte_ns(), 86_805);
//! assert_eq!(uart_resample(b"hello", 9600, 9600), b"hello");
//! assert_ne!(uart_resample(b"hello", 115_200, 9600), b"hello");
//! let mut f = FaultInjector::new(WireFaults { drop_rate: 1.0, ..Default::default() }, 7);
//! let mut out = Vec::new();
//! f.apply(b"abc", &mut out);
//! assert!(out.is_empty());
//! assert_eq!(f.stats().bytes_dropped, 3);
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Bits on the wire per byte: start + 8 data + stop.
pub const BITS_PER_BYTE: u64 = 10;

/// Wire timing of one direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WirePacer {
    byte_ns: i64,
    free_at_ns: i64,
}

impl WirePacer {
    /// A line at `baud` (0: unpaced, bytes take no time).
    pub fn new(baud: u32) -> Self {
        let byte_ns = if baud == 0 {
            0
        } else {
            i64::try_from(BITS_PER_BYTE * 1_000_000_000 / u64::from(baud)).unwrap_or(0)
        };
        Self {
            byte_ns,
            free_at_ns: i64::MIN,
        }
    }

    /// Time one byte occupies the line, ns.
    pub fn byte_ns(&self) -> i64 {
        self.byte_ns
    }

    /// A byte handed to the line at `now_ns` is done at the returned time.
    pub fn push(&mut self, now_ns: i64) -> i64 {
        let start = self.free_at_ns.max(now_ns);
        self.free_at_ns = start + self.byte_ns;
        self.free_at_ns
    }

    /// When the line is free again.
    pub fn free_at_ns(&self) -> i64 {
        self.free_at_ns
    }
}

/// Per-byte fault probabilities of one direction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WireFaults {
    /// Probability that a byte has one (random) bit flipped.
    pub bit_flip_rate: f64,
    /// Probability that a byte is lost.
    pub drop_rate: f64,
    /// Probability that a byte arrives twice.
    pub dup_rate: f64,
}

impl WireFaults {
    /// True when no fault can happen.
    pub fn is_clean(&self) -> bool {
        self.bit_flip_rate <= 0.0 && self.drop_rate <= 0.0 && self.dup_rate <= 0.0
    }

    /// Checks every rate is a probability.
    pub fn validate(&self) -> Result<(), String> {
        for (name, r) in [
            ("bit_flip_rate", self.bit_flip_rate),
            ("drop_rate", self.drop_rate),
            ("dup_rate", self.dup_rate),
        ] {
            if !(0.0..=1.0).contains(&r) {
                return Err(format!("{name} = {r} is not a probability in 0..=1"));
            }
        }
        Ok(())
    }
}

/// Faults injected so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// Bytes handed in.
    pub bytes: u64,
    /// Bits flipped (at most one per byte).
    pub bits_flipped: u64,
    /// Bytes lost.
    pub bytes_dropped: u64,
    /// Bytes sent twice.
    pub bytes_duplicated: u64,
}

/// Applies [`WireFaults`] to a byte stream with a seeded generator.
#[derive(Debug, Clone)]
pub struct FaultInjector {
    faults: WireFaults,
    rng: ChaCha8Rng,
    stats: FaultStats,
}

impl FaultInjector {
    /// Applies `faults` with ChaCha8 seeded by `seed`: the same seed and stream give the same
    /// damage. Check `faults` with [`WireFaults::validate`] first: a rate outside 0..=1 may
    /// panic in [`Self::apply`].
    pub fn new(faults: WireFaults, seed: u64) -> Self {
        Self {
            faults,
            rng: ChaCha8Rng::seed_from_u64(seed),
            stats: FaultStats::default(),
        }
    }

    /// Appends `bytes`, damaged, to `out`.
    pub fn apply(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        self.stats.bytes += bytes.len() as u64;
        if self.faults.is_clean() {
            out.extend_from_slice(bytes);
            return;
        }
        for &b in bytes {
            if self.rng.gen_bool(self.faults.drop_rate) {
                self.stats.bytes_dropped += 1;
                continue;
            }
            let mut b = b;
            if self.rng.gen_bool(self.faults.bit_flip_rate) {
                b ^= 1 << self.rng.gen_range(0..8);
                self.stats.bits_flipped += 1;
            }
            out.push(b);
            if self.rng.gen_bool(self.faults.dup_rate) {
                out.push(b);
                self.stats.bytes_duplicated += 1;
            }
        }
    }

    /// Faults injected so far.
    pub fn stats(&self) -> FaultStats {
        self.stats
    }
}

/// The bytes a UART receiving at `rx_baud` reads from `bytes` sent back to back at
/// `tx_baud` (8N1). A stop bit sampled low is a framing error, delivered as `0x00` (what
/// Linux does in raw mode without `IGNPAR`). Equal rates give the input back.
pub fn uart_resample(bytes: &[u8], tx_baud: u32, rx_baud: u32) -> Vec<u8> {
    if tx_baud == rx_baud || tx_baud == 0 || rx_baud == 0 {
        return bytes.to_vec();
    }
    let total_bits = bytes.len() * BITS_PER_BYTE as usize;
    let bit_at = |i: usize| -> bool {
        if i >= total_bits {
            return true; // idle line is high
        }
        match i % 10 {
            0 => false,
            9 => true,
            k => bytes.get(i / 10).is_some_and(|b| (b >> (k - 1)) & 1 == 1),
        }
    };
    let tx_bit_s = 1.0 / f64::from(tx_baud);
    let rx_bit_s = 1.0 / f64::from(rx_baud);
    let level = |t: f64| -> bool {
        if t < 0.0 {
            true
        } else {
            bit_at((t / tx_bit_s) as usize)
        }
    };
    let end_s = total_bits as f64 * tx_bit_s;
    let mut out = Vec::new();
    let mut t = 0.0;
    while t < end_s {
        // Wait for the line to go low (a start bit).
        let mut idx = (t / tx_bit_s) as usize;
        let start = if !bit_at(idx) {
            t
        } else {
            loop {
                idx += 1;
                if idx >= total_bits {
                    return out;
                }
                if !bit_at(idx) {
                    break idx as f64 * tx_bit_s;
                }
            }
        };
        if level(start + 0.5 * rx_bit_s) {
            t = start + 0.5 * rx_bit_s; // a glitch, not a start bit
            continue;
        }
        let mut byte = 0u8;
        for k in 0..8 {
            if level(start + (1.5 + f64::from(k)) * rx_bit_s) {
                byte |= 1 << k;
            }
        }
        let stop = start + 9.5 * rx_bit_s;
        out.push(if level(stop) { byte } else { 0x00 });
        t = stop;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacer_queues_bytes_back_to_back() {
        let mut p = WirePacer::new(921_600);
        assert_eq!(p.byte_ns(), 10_850);
        let a = p.push(1_000);
        let b = p.push(1_000);
        assert_eq!(a, 11_850);
        assert_eq!(b, 22_700);
        assert_eq!(p.push(100_000), 110_850); // idle line: starts now
        assert_eq!(WirePacer::new(0).push(5), 5);
    }

    #[test]
    fn faults_are_seeded_and_counted() {
        let faults = WireFaults {
            bit_flip_rate: 0.1,
            drop_rate: 0.05,
            dup_rate: 0.05,
        };
        let data: Vec<u8> = (0..=255).cycle().take(10_000).collect();
        let run = |seed| {
            let mut f = FaultInjector::new(faults, seed);
            let mut out = Vec::new();
            f.apply(&data, &mut out);
            (out, f.stats())
        };
        let (a, sa) = run(1);
        let (b, _) = run(1);
        let (c, _) = run(2);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!((800..1200).contains(&sa.bits_flipped), "{sa:?}");
        assert!((350..650).contains(&sa.bytes_dropped), "{sa:?}");
        assert!((350..650).contains(&sa.bytes_duplicated), "{sa:?}");
        assert_eq!(
            a.len() as u64,
            10_000 - sa.bytes_dropped + sa.bytes_duplicated
        );
        assert!(faults.validate().is_ok());
        assert!(WireFaults {
            drop_rate: 1.5,
            ..Default::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn wrong_baud_is_garbage_right_baud_is_clean() {
        let msg: Vec<u8> = (0..200u32).map(|i| (i * 37 % 251) as u8).collect();
        assert_eq!(uart_resample(&msg, 115_200, 115_200), msg);
        let slow = uart_resample(&msg, 921_600, 115_200);
        let fast = uart_resample(&msg, 115_200, 921_600);
        assert_ne!(slow, msg);
        assert_ne!(fast, msg);
        // A receiver 8x slower sees about one byte per 8 sent.
        assert!(slow.len() < msg.len() / 4, "{}", slow.len());
        // Close rates (2 %) still decode: UARTs tolerate a few percent.
        assert_eq!(uart_resample(&msg, 115_200, 117_500), msg);
    }
}
