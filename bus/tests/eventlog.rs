//! Event log round trips, cross-checks against liblcm's C reader, and damage tolerance.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::ffi::CString;

use bus::eventlog::{LogEvent, LogReader, LogStats, LogWriter, LOG_MAGIC};
use lcm_types::channels;
use proptest::prelude::*;

const MAGIC: [u8; 4] = LOG_MAGIC.to_be_bytes();

fn write_log(
    events: &[(i64, String, Vec<u8>)],
) -> (tempfile::TempDir, std::path::PathBuf, Vec<u8>) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.lcmlog");
    let mut w = LogWriter::create(&path).unwrap();
    for (utime, ch, data) in events {
        w.write_event(*utime, ch, data).unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (dir, path, bytes)
}

fn read_bytes(bytes: &[u8]) -> (Vec<LogEvent>, LogStats) {
    let mut r = LogReader::from_reader(bytes, Some(bytes.len() as u64));
    let events = r.by_ref().map(|e| e.unwrap()).collect();
    (events, r.stats())
}

/// File offsets where each event ends.
fn event_ends(events: &[(i64, String, Vec<u8>)]) -> Vec<usize> {
    let mut end = 0;
    events
        .iter()
        .map(|(_, c, d)| {
            end += 28 + c.len() + d.len();
            end
        })
        .collect()
}

/// True if the magic occurs only where events start (random payloads almost never contain it).
fn magic_only_at_starts(bytes: &[u8], ends: &[usize]) -> bool {
    let starts: Vec<usize> = std::iter::once(0).chain(ends.iter().copied()).collect();
    bytes
        .windows(4)
        .enumerate()
        .filter(|(_, w)| *w == MAGIC)
        .all(|(i, _)| starts.contains(&i))
}

fn accounted(st: &LogStats) -> u64 {
    st.event_bytes + st.skipped_bytes + st.truncated_tail_bytes
}

fn arb_events() -> impl Strategy<Value = Vec<(i64, String, Vec<u8>)>> {
    prop::collection::vec(
        (
            any::<i64>(),
            "[A-Z_][A-Z0-9_]{0,20}",
            prop::collection::vec(any::<u8>(), 0..300),
        ),
        0..12,
    )
}

fn same(read: &LogEvent, i: usize, orig: &(i64, String, Vec<u8>)) -> bool {
    read.eventnum == i as i64
        && read.utime == orig.0
        && read.channel == orig.1
        && read.data == orig.2
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn round_trip(events in arb_events()) {
        let (_d, path, bytes) = write_log(&events);
        let (read, st) = LogReader::read_all(&path).unwrap();
        prop_assert_eq!(read.len(), events.len());
        for (i, (r, e)) in read.iter().zip(&events).enumerate() {
            prop_assert!(same(r, i, e));
        }
        prop_assert!(st.is_clean());
        prop_assert_eq!(st.event_bytes, bytes.len() as u64);
    }

    #[test]
    fn truncation_keeps_every_whole_event(events in arb_events(), cut in any::<prop::sample::Index>()) {
        let (_d, _p, bytes) = write_log(&events);
        let ends = event_ends(&events);
        prop_assume!(magic_only_at_starts(&bytes, &ends));
        let cut = cut.index(bytes.len() + 1);
        let (read, st) = read_bytes(&bytes[..cut]);
        let whole = ends.iter().take_while(|&&e| e <= cut).count();
        prop_assert_eq!(read.len(), whole);
        for (i, r) in read.iter().enumerate() {
            prop_assert!(same(r, i, &events[i]));
        }
        let last_end = if whole == 0 { 0 } else { ends[whole - 1] };
        prop_assert_eq!(st.truncated_tail_bytes, (cut - last_end) as u64);
        prop_assert_eq!(st.skipped_bytes, 0);
        prop_assert_eq!(st.resyncs, 0);
        prop_assert_eq!(accounted(&st), cut as u64);
    }

    #[test]
    fn corruption_keeps_every_event_before_it(
        events in arb_events(),
        at in any::<prop::sample::Index>(),
        noise in prop::collection::vec(any::<u8>(), 1..64),
    ) {
        let (_d, _p, mut bytes) = write_log(&events);
        prop_assume!(!bytes.is_empty());
        let ends = event_ends(&events);
        prop_assume!(magic_only_at_starts(&bytes, &ends));
        let at = at.index(bytes.len());
        for (k, b) in noise.iter().enumerate() {
            if let Some(x) = bytes.get_mut(at + k) {
                *x = *b;
            }
        }
        let (read, st) = read_bytes(&bytes);
        let intact = ends.iter().take_while(|&&e| e <= at).count();
        prop_assert!(read.len() >= intact);
        for (i, r) in read.iter().take(intact).enumerate() {
            prop_assert!(same(r, i, &events[i]));
        }
        prop_assert_eq!(accounted(&st), bytes.len() as u64);
    }

    #[test]
    fn garbage_between_events_loses_nothing(
        events in arb_events(),
        slot in any::<prop::sample::Index>(),
        garbage in prop::collection::vec(any::<u8>(), 1..200),
    ) {
        let (_d, _p, bytes) = write_log(&events);
        let ends = event_ends(&events);
        prop_assume!(magic_only_at_starts(&bytes, &ends));
        prop_assume!(!garbage.windows(4).any(|w| w == MAGIC));
        // Insert at an event boundary (or the very start).
        let boundaries: Vec<usize> = std::iter::once(0).chain(ends.iter().copied()).collect();
        let pos = boundaries[slot.index(boundaries.len())];
        let mut damaged = bytes[..pos].to_vec();
        damaged.extend_from_slice(&garbage);
        damaged.extend_from_slice(&bytes[pos..]);
        let (read, st) = read_bytes(&damaged);
        // A garbage tail after the last event could look like the start of a cut event only if
        // it began with the magic, which it does not; so it is all skipped.
        prop_assert_eq!(read.len(), events.len());
        for (i, r) in read.iter().enumerate() {
            prop_assert!(same(r, i, &events[i]));
        }
        prop_assert_eq!(st.skipped_bytes + st.truncated_tail_bytes, garbage.len() as u64);
        prop_assert_eq!(accounted(&st), damaged.len() as u64);
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000), seed_magic in any::<bool>()) {
        let mut bytes = bytes;
        if seed_magic && bytes.len() > 8 {
            // Plant magics so the header paths get exercised.
            let n = bytes.len();
            bytes[..4].copy_from_slice(&MAGIC);
            bytes[n / 2..n / 2 + 4].copy_from_slice(&MAGIC);
        }
        let (_read, st) = read_bytes(&bytes);
        prop_assert_eq!(accounted(&st), bytes.len() as u64);
    }
}

#[test]
fn truncated_file_on_disk_is_reported() {
    let events: Vec<_> = (0..4)
        .map(|i| (i, "CH".to_string(), vec![i as u8; 100]))
        .collect();
    let (_d, path, bytes) = write_log(&events);
    std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
    let (read, st) = LogReader::read_all(&path).unwrap();
    assert_eq!(read.len(), 3);
    assert_eq!(st.truncated_tail_bytes, 130 - 10);
    assert_eq!(st.skipped_bytes, 0);
}

#[test]
fn liblcm_c_reader_reads_our_log() {
    let events: Vec<_> = (0..5)
        .map(|i| {
            (
                1_700_000_000_000_000 + i,
                channels::POSE.name(i as i32),
                vec![i as u8; 1 + 40 * i as usize],
            )
        })
        .collect();
    let (_d, path, _) = write_log(&events);
    let c_path = CString::new(path.to_str().unwrap()).unwrap();
    let mode = CString::new("r").unwrap();
    // SAFETY: valid C strings; the log handle is destroyed below and each event freed.
    unsafe {
        let log = bus::ffi::lcm_eventlog_create(c_path.as_ptr(), mode.as_ptr());
        assert!(!log.is_null());
        for (i, (utime, ch, data)) in events.iter().enumerate() {
            let ev = bus::ffi::lcm_eventlog_read_next_event(log);
            assert!(!ev.is_null(), "event {i}");
            let e = &*ev;
            assert_eq!(e.eventnum, i as i64);
            assert_eq!(e.timestamp, *utime);
            let c = std::slice::from_raw_parts(e.channel.cast::<u8>(), e.channellen as usize);
            assert_eq!(c, ch.as_bytes());
            let d = std::slice::from_raw_parts(e.data.cast::<u8>(), e.datalen as usize);
            assert_eq!(d, data.as_slice());
            bus::ffi::lcm_eventlog_free_event(ev);
        }
        assert!(bus::ffi::lcm_eventlog_read_next_event(log).is_null());
        bus::ffi::lcm_eventlog_destroy(log);
    }
}

#[test]
fn writer_rejects_unrepresentable_events() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = LogWriter::create(dir.path().join("x.lcmlog")).unwrap();
    assert!(w.write_event(0, "", b"").is_err());
    assert!(w.write_event(0, &"C".repeat(1000), b"").is_err());
    assert!(w.write_event(0, &"C".repeat(999), b"").is_ok());
    assert_eq!(w.events_written(), 1);
    assert!(LogWriter::create(dir.path().join("no/dir/x.lcmlog")).is_err());
    assert!(LogReader::open(dir.path().join("absent.lcmlog")).is_err());
}
