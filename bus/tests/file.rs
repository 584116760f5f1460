//! The `file://` provider, checked against our own event log reader and writer.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use std::time::Duration;

use bus::eventlog::{LogReader, LogWriter};
use bus::{Error, HandleStatus, Lcm};
use common::{ping, Ping};
use crossbeam_channel::TryRecvError;
use lcm_types::Message;

#[test]
fn liblcm_writes_logs_our_reader_reads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.lcmlog");
    let url = format!("file://{}?mode=w", path.display());
    {
        let lcm = Lcm::new_manual(&url).unwrap();
        for i in 0..3 {
            lcm.publish(&format!("CH_{i}"), &ping(i)).unwrap();
        }
    }
    let (events, stats) = LogReader::read_all(&path).unwrap();
    assert!(stats.is_clean(), "{stats:?}");
    assert_eq!(events.len(), 3);
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e.eventnum, i as i64);
        assert_eq!(e.channel, format!("CH_{i}"));
        assert_eq!(Ping::decode(&e.data).unwrap(), ping(i as i64));
    }
    assert!(events.windows(2).all(|w| w[0].utime <= w[1].utime));
}

#[test]
fn our_writer_plays_back_through_liblcm() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.lcmlog");
    let mut w = LogWriter::create(&path).unwrap();
    for i in 0..5 {
        let ch = if i % 2 == 0 { "EVEN" } else { "ODD" };
        w.write_event(1_000 + i, ch, &ping(i).encode().unwrap())
            .unwrap();
    }
    w.write_event(2_000, "EVEN", b"garbage").unwrap();
    assert_eq!(w.events_written(), 6);
    w.finish().unwrap();

    let lcm = Lcm::new_manual(&format!("file://{}?speed=0", path.display())).unwrap();
    let even = lcm.subscribe::<Ping>("EVEN", 16).unwrap();
    let all = lcm.subscribe_raw(".*", 16).unwrap();
    let mut handled = 0;
    loop {
        match lcm.handle_timeout(Duration::from_secs(10)).unwrap() {
            HandleStatus::Handled => handled += 1,
            HandleStatus::Finished => break,
            HandleStatus::TimedOut => panic!("playback stalled"),
        }
    }
    assert_eq!(handled, 6);
    assert!(lcm.is_closed());
    let seqs: Vec<i64> = even.try_iter().map(|r| r.msg.seq).collect();
    assert_eq!(seqs, [0, 2, 4]);
    assert_eq!(even.stats().corrupt, 1);
    assert_eq!(all.try_iter().count(), 6);
    // The log is over: subscriptions are closed and new ones refused.
    assert_eq!(all.try_recv(), Err(TryRecvError::Disconnected));
    assert!(matches!(lcm.subscribe_raw("X", 1), Err(Error::Closed)));
    assert_eq!(
        lcm.handle_timeout(Duration::ZERO).unwrap(),
        HandleStatus::Finished
    );
}

#[test]
fn playback_with_dispatch_thread_ends_the_stream() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.lcmlog");
    let mut w = LogWriter::create(&path).unwrap();
    for i in 0..50 {
        w.write_event(i, "T", &[i as u8]).unwrap();
    }
    w.finish().unwrap();
    let lcm = Lcm::new(&format!("file://{}?speed=0", path.display())).unwrap();
    let sub = lcm.subscribe_raw("T", 100).unwrap();
    // Iterating ends when the log does.
    let got: Vec<u8> = sub.receiver().iter().map(|r| r.msg[0]).collect();
    assert_eq!(got, (0..50).collect::<Vec<u8>>());
}

#[test]
fn create_failures_name_url_and_cause() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.lcmlog");
    let err = Lcm::new(&format!("file://{}", missing.display())).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, Error::Create { .. }));
    assert!(
        text.contains("missing.lcmlog") && text.contains("does not exist"),
        "{text}"
    );

    let empty = dir.path().join("empty.lcmlog");
    std::fs::write(&empty, b"").unwrap();
    let text = Lcm::new(&format!("file://{}", empty.display()))
        .unwrap_err()
        .to_string();
    assert!(text.contains("empty"), "{text}");

    let junk = dir.path().join("junk.lcmlog");
    std::fs::write(&junk, b"this is not a log").unwrap();
    let text = Lcm::new(&format!("file://{}", junk.display()))
        .unwrap_err()
        .to_string();
    assert!(text.contains("not an LCM log"), "{text}");

    let nodir = dir.path().join("no/such/dir/x.lcmlog");
    let text = Lcm::new(&format!("file://{}?mode=w", nodir.display()))
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("directory") && text.contains("does not exist"),
        "{text}"
    );
}
