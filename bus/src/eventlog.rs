//! liblcm's event log format (`.lcmlog`), read and written in Rust.
//!
//! Each event is, big-endian and unpadded:
//!
//! | field | type |
//! |---|---|
//! | magic `0xEDA1DA01` | u32 |
//! | event number | i64 |
//! | utime (µs) | i64 |
//! | channel length | u32 |
//! | data length | u32 |
//! | channel | bytes |
//! | data | bytes |
//!
//! [`LogReader`] is tolerant: garbage between events is skipped by searching for the next magic
//! (counted in [`LogStats::skipped_bytes`]), a cut-off last event is reported as
//! [`LogStats::truncated_tail_bytes`], and a length field is never trusted beyond the file size
//! or [`MAX_EVENT_DATA`]. An event is accepted when its header is plausible (channel 1..=999
//! bytes of UTF-8, like liblcm's reader) and it is followed by EOF or another magic; if it is
//! not, it is still accepted unless a magic occurs inside it, which means a corrupted length
//! is swallowing the events that follow (then the reader resyncs inside it).
//!
//! ```
//! use bus::eventlog::{LogReader, LogWriter};
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("x.lcmlog");
//! let mut w = LogWriter::create(&path).unwrap();
//! w.write_event(1_000, "SHOAL_GOAL", b"\x01\x02").unwrap();
//! w.finish().unwrap();
//! let events: Vec<_> = LogReader::open(&path).unwrap().collect::<Result<_, _>>().unwrap();
//! assert_eq!(events[0].channel, "SHOAL_GOAL");
//! assert_eq!(events[0].utime, 1_000);
//! ```

use std::fs::File;
use std::io::{BufWriter, ErrorKind, Read, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The magic word opening every event.
pub const LOG_MAGIC: u32 = 0xEDA1_DA01;
const MAGIC_BYTES: [u8; 4] = LOG_MAGIC.to_be_bytes();
/// Bytes before the channel: magic, eventnum, utime, channel length, data length.
pub const EVENT_HEADER_LEN: usize = 4 + 8 + 8 + 4 + 4;
/// Largest data length accepted (liblcm's `LCM_MAX_MESSAGE_SIZE`, 256 MiB).
pub const MAX_EVENT_DATA: usize = 1 << 28;
/// Longest channel accepted (liblcm's reader rejects 1000 and more).
pub const MAX_LOG_CHANNEL_LEN: usize = 999;

const READ_CHUNK: usize = 64 * 1024;

/// One logged message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// Event number as written (liblcm numbers from 0).
    pub eventnum: i64,
    /// Receive time in microseconds.
    pub utime: i64,
    /// Channel name.
    pub channel: String,
    /// Raw message bytes.
    pub data: Vec<u8>,
}

impl LogEvent {
    /// Size of this event in the file.
    pub fn encoded_len(&self) -> usize {
        EVENT_HEADER_LEN + self.channel.len() + self.data.len()
    }
}

/// Writes a log that liblcm, lcm-logplayer and lcm-spy can read.
#[derive(Debug)]
pub struct LogWriter {
    out: BufWriter<File>,
    path: PathBuf,
    next_eventnum: i64,
}

impl LogWriter {
    /// Creates (or truncates) `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| Error::Io {
            op: "creating log",
            path: path.clone(),
            source,
        })?;
        Ok(Self {
            out: BufWriter::with_capacity(READ_CHUNK, file),
            path,
            next_eventnum: 0,
        })
    }

    /// Writes into `file`, already open (e.g. created with `O_EXCL`); `path` names it in errors.
    pub fn from_file(file: File, path: impl Into<PathBuf>) -> Self {
        Self {
            out: BufWriter::with_capacity(READ_CHUNK, file),
            path: path.into(),
            next_eventnum: 0,
        }
    }

    /// Appends an event and returns its event number.
    pub fn write_event(&mut self, utime: i64, channel: &str, data: &[u8]) -> Result<i64> {
        let bad = |reason: String| Error::BadEvent {
            path: self.path.clone(),
            reason,
        };
        if channel.is_empty() || channel.len() > MAX_LOG_CHANNEL_LEN {
            return Err(bad(format!(
                "channel length {} is not 1..={MAX_LOG_CHANNEL_LEN}",
                channel.len()
            )));
        }
        if data.len() > MAX_EVENT_DATA {
            return Err(bad(format!(
                "data length {} exceeds {MAX_EVENT_DATA}",
                data.len()
            )));
        }
        let eventnum = self.next_eventnum;
        let mut head = [0u8; EVENT_HEADER_LEN];
        head[0..4].copy_from_slice(&MAGIC_BYTES);
        head[4..12].copy_from_slice(&eventnum.to_be_bytes());
        head[12..20].copy_from_slice(&utime.to_be_bytes());
        // Both lengths were bounded above, so the casts cannot truncate.
        head[20..24].copy_from_slice(&(channel.len() as u32).to_be_bytes());
        head[24..28].copy_from_slice(&(data.len() as u32).to_be_bytes());
        let io = |source| Error::Io {
            op: "writing log",
            path: self.path.clone(),
            source,
        };
        self.out.write_all(&head).map_err(io)?;
        self.out.write_all(channel.as_bytes()).map_err(io)?;
        self.out.write_all(data).map_err(io)?;
        self.next_eventnum += 1;
        Ok(eventnum)
    }

    /// Writes an event keeping its own event number (for copying or filtering logs).
    pub fn write(&mut self, event: &LogEvent) -> Result<i64> {
        self.write_event(event.utime, &event.channel, &event.data)
    }

    /// Events written so far.
    pub fn events_written(&self) -> i64 {
        self.next_eventnum
    }

    /// Flushes buffered events to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.out.flush().map_err(|source| Error::Io {
            op: "flushing log",
            path: self.path.clone(),
            source,
        })
    }

    /// Flushes and closes, reporting any error (dropping flushes too, but silently).
    pub fn finish(mut self) -> Result<()> {
        self.flush()
    }
}

/// What a [`LogReader`] had to step over.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogStats {
    /// Events returned.
    pub events: u64,
    /// Bytes of those events.
    pub event_bytes: u64,
    /// Garbage bytes skipped while searching for the next magic.
    pub skipped_bytes: u64,
    /// Times the reader lost sync and searched for a magic.
    pub resyncs: u64,
    /// Bytes of a cut-off event at the end of the file.
    pub truncated_tail_bytes: u64,
}

impl LogStats {
    /// True if the file held nothing but whole events.
    pub fn is_clean(&self) -> bool {
        self.skipped_bytes == 0 && self.truncated_tail_bytes == 0
    }
}

/// Iterates the events of a log, yielding `Err` only for I/O errors (then ending).
#[derive(Debug)]
pub struct LogReader<R: Read = File> {
    src: R,
    path: PathBuf,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
    done: bool,
    /// File offset of `buf[start]`.
    pos: u64,
    /// Total length, when known: lengths are checked against it before reading.
    len: Option<u64>,
    stats: LogStats,
    /// A rejected header whose event would run past EOF: if nothing valid follows, everything
    /// from here on is a truncated tail rather than garbage.
    pending_tail: Option<PendingTail>,
}

#[derive(Debug, Clone, Copy)]
struct PendingTail {
    skipped_before: u64,
    resyncs_before: u64,
}

/// `N` bytes of `head` from `at` (all call sites are in bounds of the fixed-size header).
fn array<const N: usize>(head: &[u8; EVENT_HEADER_LEN], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    if let Some(src) = head.get(at..at + N) {
        a.copy_from_slice(src);
    }
    a
}

impl LogReader<File> {
    /// Opens a log file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let io = |source| Error::Io {
            op: "opening log",
            path: path.clone(),
            source,
        };
        let file = File::open(&path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Ok(Self::with_source(file, path, Some(len)))
    }

    /// Reads a whole log: its events and what had to be skipped.
    pub fn read_all(path: impl AsRef<Path>) -> Result<(Vec<LogEvent>, LogStats)> {
        let mut r = Self::open(path)?;
        let events = r.by_ref().collect::<Result<Vec<_>>>()?;
        Ok((events, r.stats()))
    }
}

impl<R: Read> LogReader<R> {
    /// Reads from any byte source; `len` (if known) bounds the lengths accepted.
    pub fn from_reader(src: R, len: Option<u64>) -> Self {
        Self::with_source(src, PathBuf::from("<reader>"), len)
    }

    fn with_source(src: R, path: PathBuf, len: Option<u64>) -> Self {
        Self {
            src,
            path,
            buf: Vec::new(),
            start: 0,
            eof: false,
            done: false,
            pos: 0,
            len,
            stats: LogStats::default(),
            pending_tail: None,
        }
    }

    /// Counters so far (final once the iterator has ended).
    pub fn stats(&self) -> LogStats {
        self.stats
    }

    fn window(&self) -> &[u8] {
        self.buf.get(self.start..).unwrap_or(&[])
    }

    /// Ensures `n` bytes are buffered, or as many as the source has left.
    fn fill(&mut self, n: usize) -> std::io::Result<usize> {
        while self.window().len() < n && !self.eof {
            if self.start > 0 {
                self.buf.drain(..self.start);
                self.start = 0;
            }
            // Grow by one chunk per read, never by what a length field claims: with the
            // length unknown, a header may claim far more than the source holds.
            let have = self.buf.len();
            self.buf.resize(have + READ_CHUNK, 0);
            let got = loop {
                match self.src.read(&mut self.buf[have..]) {
                    Ok(k) => break k,
                    Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                    Err(e) => {
                        self.buf.truncate(have);
                        return Err(e);
                    }
                }
            };
            self.buf.truncate(have + got);
            if got == 0 {
                self.eof = true;
            }
        }
        Ok(self.window().len())
    }

    fn consume(&mut self, n: usize) {
        let n = n.min(self.window().len());
        self.start += n;
        self.pos += n as u64;
    }

    fn skip(&mut self, n: usize) {
        let n = n.min(self.window().len());
        self.consume(n);
        self.stats.skipped_bytes += n as u64;
    }

    /// Steps past the current (invalid) position to the next magic or to EOF.
    fn resync(&mut self) -> std::io::Result<()> {
        self.stats.resyncs += 1;
        self.skip(1);
        loop {
            self.fill(READ_CHUNK)?;
            let w = self.window();
            if let Some(k) = w.windows(4).position(|m| m == MAGIC_BYTES) {
                self.skip(k);
                return Ok(());
            }
            if self.eof {
                let all = w.len();
                self.skip(all);
                return Ok(());
            }
            // Keep the last 3 bytes: they may start a magic.
            let k = w.len().saturating_sub(3);
            self.skip(k);
        }
    }

    /// Remembers where a possibly cut-off event starts (if no earlier one is pending).
    fn mark_pending_tail(&mut self) {
        if self.pending_tail.is_none() {
            self.pending_tail = Some(PendingTail {
                skipped_before: self.stats.skipped_bytes,
                resyncs_before: self.stats.resyncs,
            });
        }
    }

    /// Ends the iteration, classifying a rejected cut-off event as a truncated tail.
    fn finish(&mut self) {
        self.done = true;
        if let Some(p) = self.pending_tail.take() {
            let tail = self.stats.skipped_bytes - p.skipped_before;
            self.stats.skipped_bytes = p.skipped_before;
            self.stats.truncated_tail_bytes += tail;
            self.stats.resyncs = p.resyncs_before;
        }
    }

    fn next_event(&mut self) -> std::io::Result<Option<LogEvent>> {
        loop {
            let avail = self.fill(EVENT_HEADER_LEN)?;
            if avail == 0 {
                self.finish();
                return Ok(None);
            }
            let w = self.window();
            let magic_ok = w.get(..4) == Some(&MAGIC_BYTES[..]);
            if !magic_ok {
                if avail < 4 && MAGIC_BYTES.starts_with(w) && self.pending_tail.is_none() {
                    // A cut-off magic at the very end.
                    self.stats.truncated_tail_bytes += avail as u64;
                    self.consume(avail);
                    self.finish();
                    return Ok(None);
                }
                self.resync()?;
                continue;
            }
            if avail < EVENT_HEADER_LEN {
                // A magic with a cut-off header.
                self.mark_pending_tail();
                self.skip(avail);
                continue;
            }
            // Safe: `avail >= EVENT_HEADER_LEN` was checked above.
            let mut head = [0u8; EVENT_HEADER_LEN];
            head.copy_from_slice(w.get(..EVENT_HEADER_LEN).unwrap_or(&[0; EVENT_HEADER_LEN]));
            let eventnum = i64::from_be_bytes(array(&head, 4));
            let utime = i64::from_be_bytes(array(&head, 12));
            let chan_len = u32::from_be_bytes(array(&head, 20)) as usize;
            let data_len = u32::from_be_bytes(array(&head, 24)) as usize;
            if chan_len == 0 || chan_len > MAX_LOG_CHANNEL_LEN || data_len > MAX_EVENT_DATA {
                self.resync()?;
                continue;
            }
            let total = EVENT_HEADER_LEN + chan_len + data_len;
            let fits_file = self.len.is_none_or(|len| self.pos + total as u64 <= len);
            let avail = if fits_file { self.fill(total + 4)? } else { 0 };
            let w = self.window();
            let Some(event_bytes) = w.get(..total).filter(|_| avail >= total) else {
                // The event runs past EOF: a truncated tail, unless something valid follows.
                self.mark_pending_tail();
                self.resync()?;
                continue;
            };
            // Followed by a magic, by EOF, or by a cut-off magic at EOF (fill asked for 4 more
            // bytes, so fewer means the file ends there).
            let after = w.get(total..).unwrap_or(&[]);
            let followed_ok = match after.get(..4) {
                Some(m) => m == MAGIC_BYTES,
                None => MAGIC_BYTES.starts_with(after),
            };
            let magic_inside = event_bytes
                .get(4..)
                .is_some_and(|rest| rest.windows(4).any(|m| m == MAGIC_BYTES));
            if !followed_ok && magic_inside {
                // A magic inside and none after: the length swallows later events.
                self.resync()?;
                continue;
            }
            let (channel, data) = event_bytes
                .get(EVENT_HEADER_LEN..)
                .unwrap_or(&[])
                .split_at(chan_len.min(total - EVENT_HEADER_LEN));
            let Ok(channel) = std::str::from_utf8(channel) else {
                self.resync()?;
                continue;
            };
            let event = LogEvent {
                eventnum,
                utime,
                channel: channel.to_owned(),
                data: data.to_vec(),
            };
            self.consume(total);
            self.pending_tail = None;
            self.stats.events += 1;
            self.stats.event_bytes += total as u64;
            return Ok(Some(event));
        }
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<LogEvent>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_event() {
            Ok(Some(e)) => Some(Ok(e)),
            Ok(None) => None,
            Err(source) => {
                self.done = true;
                Some(Err(Error::Io {
                    op: "reading log",
                    path: self.path.clone(),
                    source,
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(events: &[(i64, &str, &[u8])]) -> Vec<u8> {
        let mut out = Vec::new();
        for (i, (utime, ch, data)) in events.iter().enumerate() {
            out.extend_from_slice(&MAGIC_BYTES);
            out.extend_from_slice(&(i as i64).to_be_bytes());
            out.extend_from_slice(&utime.to_be_bytes());
            out.extend_from_slice(&(ch.len() as u32).to_be_bytes());
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            out.extend_from_slice(ch.as_bytes());
            out.extend_from_slice(data);
        }
        out
    }

    fn read(bytes: &[u8]) -> (Vec<LogEvent>, LogStats) {
        let mut r = LogReader::from_reader(bytes, Some(bytes.len() as u64));
        let ev = r.by_ref().map(|e| e.unwrap()).collect();
        (ev, r.stats())
    }

    #[test]
    fn clean_log() {
        let b = encode(&[(1, "A", b"xy"), (2, "BB", b"")]);
        let (ev, st) = read(&b);
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[1].channel, "BB");
        assert_eq!(ev[1].eventnum, 1);
        assert!(st.is_clean());
        assert_eq!(st.event_bytes, b.len() as u64);
    }

    #[test]
    fn huge_length_is_not_allocated() {
        let mut b = encode(&[(1, "A", b"xy")]);
        // Claim 256 MiB of data in a 40-byte file.
        b[24..28].copy_from_slice(&(MAX_EVENT_DATA as u32).to_be_bytes());
        let (ev, st) = read(&b);
        assert!(ev.is_empty());
        assert_eq!(st.truncated_tail_bytes, b.len() as u64);
        // Over the cap: garbage, not truncation.
        b[24..28].copy_from_slice(&u32::MAX.to_be_bytes());
        let (ev, st) = read(&b);
        assert!(ev.is_empty());
        assert_eq!(st.skipped_bytes, b.len() as u64);
    }

    #[test]
    fn garbage_between_events_is_skipped() {
        let a = encode(&[(1, "A", b"one")]);
        let c = encode(&[(3, "C", b"three")]);
        let mut b = a.clone();
        b.extend_from_slice(b"garbage!");
        b.extend_from_slice(&c);
        let (ev, st) = read(&b);
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[1].data, b"three");
        assert_eq!(st.skipped_bytes, 8);
        assert_eq!(st.resyncs, 1);
    }

    #[test]
    fn inflated_length_does_not_swallow_later_events() {
        let mut b = encode(&[(1, "A", b"one"), (2, "B", b"two"), (3, "C", b"three")]);
        // Event 0 now claims to run up to 2 bytes before the end of the file.
        let claimed = (b.len() - 2 - EVENT_HEADER_LEN - 1) as u32;
        b[24..28].copy_from_slice(&claimed.to_be_bytes());
        let (ev, st) = read(&b);
        let chans: Vec<&str> = ev.iter().map(|e| e.channel.as_str()).collect();
        assert_eq!(chans, ["B", "C"]);
        assert_eq!(st.skipped_bytes, (EVENT_HEADER_LEN + 1 + 3) as u64);
        assert_eq!(st.resyncs, 1);
    }

    /// Fuzz finding `lcmlog_reader` #1: with the length unknown, a header claiming 256 MiB
    /// of data made `fill` reserve all of it for a 40-byte input.
    #[test]
    fn unknown_length_claimed_data_is_not_allocated() {
        let mut b = encode(&[(1, "A", b"xy")]);
        b[24..28].copy_from_slice(&(MAX_EVENT_DATA as u32).to_be_bytes());
        let mut r = LogReader::from_reader(b.as_slice(), None);
        assert!(r.by_ref().next().is_none());
        assert!(
            r.buf.capacity() <= 2 * READ_CHUNK,
            "buffer grew to {} bytes for a {}-byte input",
            r.buf.capacity(),
            b.len()
        );
        assert_eq!(r.stats().truncated_tail_bytes, b.len() as u64);
        // A real event larger than one chunk still reads whole from an unsized source.
        let big = vec![7u8; 3 * READ_CHUNK + 5];
        let b = encode(&[(1, "A", &big), (2, "B", b"z")]);
        let events: Vec<_> = LogReader::from_reader(b.as_slice(), None)
            .map(|e| e.unwrap())
            .collect();
        assert_eq!(events.len(), 2);
        assert_eq!(events[0].data, big);
    }

    #[test]
    fn cut_magic_at_end_is_a_truncated_tail() {
        let mut b = encode(&[(1, "A", b"one")]);
        b.extend_from_slice(&MAGIC_BYTES[..2]);
        let (ev, st) = read(&b);
        assert_eq!(ev.len(), 1);
        assert_eq!(st.truncated_tail_bytes, 2);
        assert_eq!(st.skipped_bytes, 0);
    }
}
