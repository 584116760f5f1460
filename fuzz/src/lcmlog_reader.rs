//! `lcmlog_reader`: `bus::eventlog::LogReader` over arbitrary bytes.
//!
//! Input: a log file's bytes. Oracles:
//! - the reader never fails on in-memory bytes and allocates at most a fixed multiple of the
//!   input plus one read chunk, whether or not it knows the length up front;
//! - the same events and stats come out with the length known, unknown, and when the bytes
//!   arrive in small reads with `Interrupted` errors in between;
//! - every event is well-formed (channel 1..=999 bytes of UTF-8, data within the cap) and
//!   its encoding occurs in the input, in order and without overlap;
//! - the stats account for every byte: `event_bytes + skipped_bytes + truncated_tail_bytes`
//!   equals the input length, `events` counts what was yielded, `event_bytes` sums them;
//! - a clean log (the input's events written back) reads back exactly, with clean stats.

use crate::alloc::{assert_bounded, peak_during};
use bus::eventlog::{
    LogEvent, LogReader, LogStats, LOG_MAGIC, MAX_EVENT_DATA, MAX_LOG_CHANNEL_LEN,
};
use std::io::{ErrorKind, Read};

/// Per input byte: the buffer, the event copies and the `Vec<LogEvent>` growth.
const PER_BYTE: usize = 8;
/// The reader asks for 64 KiB per read even for a short input.
const SLACK: usize = 192 << 10;

/// Hands out the bytes a few at a time, with an `Interrupted` error now and then.
struct Trickle<'a> {
    data: &'a [u8],
    pos: usize,
    calls: usize,
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.calls += 1;
        if self.calls.is_multiple_of(5) {
            return Err(std::io::Error::new(ErrorKind::Interrupted, "signal"));
        }
        let n = (self.calls % 13 + 1)
            .min(buf.len())
            .min(self.data.len() - self.pos);
        buf[..n].copy_from_slice(&self.data[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

fn read_all<R: Read>(src: R, len: Option<u64>) -> (Vec<LogEvent>, LogStats) {
    let mut r = LogReader::from_reader(src, len);
    let mut events = Vec::new();
    for e in r.by_ref() {
        events.push(e.unwrap_or_else(|e| panic!("in-memory read failed: {e}")));
    }
    (events, r.stats())
}

/// The on-disk encoding of an event, as `LogWriter` writes it (given its event number).
pub fn encode_event(e: &LogEvent) -> Vec<u8> {
    let mut out = Vec::with_capacity(e.encoded_len());
    out.extend_from_slice(&LOG_MAGIC.to_be_bytes());
    out.extend_from_slice(&e.eventnum.to_be_bytes());
    out.extend_from_slice(&e.utime.to_be_bytes());
    out.extend_from_slice(&(e.channel.len() as u32).to_be_bytes());
    out.extend_from_slice(&(e.data.len() as u32).to_be_bytes());
    out.extend_from_slice(e.channel.as_bytes());
    out.extend_from_slice(&e.data);
    out
}

pub fn run(data: &[u8]) {
    let len = data.len();
    let ((events, stats), peak) = peak_during(|| read_all(data, Some(len as u64)));
    assert_bounded("LogReader (length known)", peak, len, PER_BYTE, SLACK);
    let (unknown, peak) = peak_during(|| read_all(data, None));
    assert_bounded("LogReader (length unknown)", peak, len, PER_BYTE, SLACK);
    assert_eq!(
        unknown,
        (events.clone(), stats),
        "knowing the length changed the result"
    );
    let trickle = Trickle {
        data,
        pos: 0,
        calls: 0,
    };
    assert_eq!(
        read_all(trickle, Some(len as u64)),
        (events.clone(), stats),
        "short reads changed the result"
    );

    let mut at = 0usize;
    let mut sum = 0u64;
    for e in &events {
        assert!(
            (1..=MAX_LOG_CHANNEL_LEN).contains(&e.channel.len()),
            "channel length {}",
            e.channel.len()
        );
        assert!(e.data.len() <= MAX_EVENT_DATA);
        let bytes = encode_event(e);
        let found = data[at..]
            .windows(bytes.len())
            .position(|w| w == bytes.as_slice())
            .unwrap_or_else(|| {
                panic!("event {} is not in the input after offset {at}", e.eventnum)
            });
        at += found + bytes.len();
        sum += bytes.len() as u64;
    }
    assert_eq!(stats.events, events.len() as u64, "stats.events");
    assert_eq!(stats.event_bytes, sum, "stats.event_bytes");
    assert_eq!(
        stats.event_bytes + stats.skipped_bytes + stats.truncated_tail_bytes,
        len as u64,
        "stats do not account for the input: {stats:?}"
    );
    assert!(stats.resyncs <= stats.skipped_bytes + stats.truncated_tail_bytes);
    if stats.is_clean() {
        assert_eq!(stats.resyncs, 0, "a clean read needs no resync");
    }

    // The events written back as a clean log read back exactly.
    let clean: Vec<u8> = events.iter().flat_map(encode_event).collect();
    let (again, st) = read_all(clean.as_slice(), Some(clean.len() as u64));
    assert_eq!(again, events, "a clean log did not read back");
    assert!(
        st.is_clean() && st.resyncs == 0,
        "a clean log read with {st:?}"
    );
}
