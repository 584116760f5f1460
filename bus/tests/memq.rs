//! Publish/subscribe over `memq://`, in both dispatch modes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use std::sync::Arc;
use std::time::Duration;

use bus::{Error, HandleStatus, Lcm, ManualClock};
use common::{ping, Blob, Ping};
use crossbeam_channel::{RecvTimeoutError, TryRecvError};
use lcm_types::channels;
use lcm_types::Message;

const WAIT: Duration = Duration::from_secs(10);

#[test]
fn typed_pubsub_with_dispatch_thread() {
    let lcm = Lcm::new("memq://").unwrap();
    assert!(!lcm.is_manual());
    let sub = lcm.subscribe::<Ping>("PING", 16).unwrap();
    for i in 0..5 {
        lcm.publish("PING", &ping(i)).unwrap();
    }
    for i in 0..5 {
        let r = sub.recv_timeout(WAIT).unwrap();
        assert_eq!(r.channel, "PING");
        assert_eq!(r.msg, ping(i));
    }
    let st = sub.stats();
    assert_eq!(
        (st.received, st.queued, st.dropped, st.decode_errors()),
        (5, 5, 0, 0)
    );
    assert_eq!(lcm.stats().channel("PING").received, 5);
    assert_eq!(lcm.stats().callback_panics, 0);
}

#[test]
fn raw_pubsub_manual_and_injected_clock() {
    let clock = Arc::new(ManualClock::new(1_000));
    let lcm = Lcm::builder("memq://")
        .manual()
        .clock(clock.clone())
        .build()
        .unwrap();
    assert!(lcm.is_manual());
    let sub = lcm.subscribe_raw("RAW", 4).unwrap();
    lcm.publish_raw("RAW", b"abc").unwrap();
    // Nothing is delivered until the caller dispatches.
    assert_eq!(sub.try_recv(), Err(TryRecvError::Empty));
    assert_eq!(lcm.handle_timeout(WAIT).unwrap(), HandleStatus::Handled);
    let r = sub.try_recv().unwrap();
    assert_eq!((r.recv_utime, r.msg.as_slice()), (1_000, &b"abc"[..]));
    clock.advance(500);
    lcm.publish_raw("RAW", b"").unwrap();
    assert_eq!(lcm.drain().unwrap(), 1);
    let r = sub.try_recv().unwrap();
    assert_eq!((r.recv_utime, r.msg.len()), (1_500, 0));
    assert_eq!(
        lcm.handle_timeout(Duration::ZERO).unwrap(),
        HandleStatus::TimedOut
    );
    assert_eq!(lcm.stats().channel("RAW").bytes, 3);
}

#[test]
fn manual_calls_refused_with_dispatch_thread() {
    let lcm = Lcm::new("memq://").unwrap();
    assert!(matches!(
        lcm.handle_timeout(Duration::ZERO),
        Err(Error::NotManual)
    ));
    assert!(matches!(lcm.drain(), Err(Error::NotManual)));
}

#[test]
fn regex_subscription_matches_whole_names() {
    let lcm = Lcm::new_manual("memq://").unwrap();
    let poses = lcm.subscribe_raw(channels::POSE.pattern(), 16).unwrap();
    let all = lcm.subscribe_raw(".*", 16).unwrap();
    let not_an_id = format!("{}X", channels::POSE.prefix());
    for ch in [
        channels::POSE.name(0),
        channels::POSE.name(12),
        not_an_id.clone(),
        format!("X{}", channels::POSE.name(1)),
        format!("{}_EXTRA", channels::POSE.name(1)),
    ] {
        lcm.publish_raw(&ch, ch.as_bytes()).unwrap();
    }
    lcm.drain().unwrap();
    let got: Vec<String> = poses.try_iter().map(|r| r.channel).collect();
    assert_eq!(got, [channels::POSE.name(0), channels::POSE.name(12)]);
    assert_eq!(all.try_iter().count(), 5);
    // Per-channel counters count one delivery per matching subscription.
    let st = lcm.stats();
    assert_eq!(st.channel(&channels::POSE.name(0)).received, 2);
    assert_eq!(st.channel(&not_an_id).received, 1);
}

#[test]
fn unsubscribe_stops_delivery_and_disconnects() {
    let lcm = Lcm::new_manual("memq://").unwrap();
    let keep = lcm.subscribe_raw("C", 16).unwrap();
    let gone = lcm.subscribe_raw("C", 16).unwrap();
    lcm.publish_raw("C", b"1").unwrap();
    lcm.drain().unwrap();
    gone.unsubscribe();
    gone.unsubscribe(); // idempotent
    lcm.publish_raw("C", b"2").unwrap();
    lcm.drain().unwrap();
    // The message queued before unsubscribing is still readable, then the queue ends.
    assert_eq!(gone.try_recv().unwrap().msg, b"1");
    assert_eq!(gone.try_recv(), Err(TryRecvError::Disconnected));
    assert_eq!(
        keep.try_iter().map(|r| r.msg).collect::<Vec<_>>(),
        [b"1".to_vec(), b"2".to_vec()]
    );
    // Dropping the last subscription: memq then drops publishes (no handlers).
    drop(keep);
    lcm.publish_raw("C", b"3").unwrap();
    assert_eq!(lcm.drain().unwrap(), 0);
}

#[test]
fn unsubscribe_from_another_thread_while_dispatching() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let anchor = lcm.subscribe_raw("BUSY", 100_000).unwrap();
    let publisher = {
        let lcm = Arc::clone(&lcm);
        std::thread::spawn(move || {
            for i in 0..20_000u32 {
                lcm.publish_raw("BUSY", &i.to_be_bytes()).unwrap();
            }
        })
    };
    // Subscribe and unsubscribe repeatedly while the dispatcher is delivering.
    for _ in 0..200 {
        let s = lcm.subscribe_raw("BUSY", 8).unwrap();
        drop(s);
    }
    publisher.join().unwrap();
    // Everything arrives at the anchor, in order.
    let mut last = None;
    let mut n = 0;
    while let Ok(r) = anchor.recv_timeout(Duration::from_millis(500)) {
        let v = u32::from_be_bytes(r.msg.as_slice().try_into().unwrap());
        assert!(last.is_none_or(|l| v == l + 1), "{last:?} then {v}");
        last = Some(v);
        n += 1;
    }
    assert_eq!(n, 20_000);
    assert_eq!(anchor.stats().dropped, 0);
    assert_eq!(lcm.stats().callback_panics, 0);
}

#[test]
fn full_queue_drops_newest_and_counts() {
    let lcm = Lcm::new_manual("memq://").unwrap();
    let tiny = lcm.subscribe::<Ping>("PING", 2).unwrap();
    let roomy = lcm.subscribe::<Ping>("PING", 100).unwrap();
    for i in 0..10 {
        lcm.publish("PING", &ping(i)).unwrap();
    }
    assert_eq!(lcm.drain().unwrap(), 10);
    // Drop-newest: the first two stay.
    let kept: Vec<i64> = tiny.try_iter().map(|r| r.msg.seq).collect();
    assert_eq!(kept, [0, 1]);
    assert_eq!(roomy.try_iter().count(), 10);
    let st = tiny.stats();
    assert_eq!((st.received, st.queued, st.dropped), (10, 2, 8));
    assert_eq!(roomy.stats().dropped, 0);
    let ch = lcm.stats().channel("PING");
    assert_eq!((ch.received, ch.dropped), (20, 8));
    // Room again: new messages are accepted.
    lcm.publish("PING", &ping(10)).unwrap();
    lcm.drain().unwrap();
    assert_eq!(tiny.try_recv().unwrap().msg.seq, 10);
}

#[test]
fn decode_errors_are_counted_by_kind_and_dispatch_continues() {
    let lcm = Lcm::new("memq://").unwrap();
    let sub = lcm.subscribe::<Ping>("MIXED", 64).unwrap();
    let good = ping(7).encode().unwrap();
    let wrong_type = Blob {
        data: vec![1, 2, 3],
    }
    .encode()
    .unwrap();
    let mut truncated = good.clone();
    truncated.truncate(good.len() - 3);
    let mut trailing = good.clone();
    trailing.push(0);
    let mut bad_string = good.clone();
    let n = bad_string.len();
    bad_string[n - 1] = b'x'; // string no longer NUL-terminated
    let packets: Vec<(&str, Vec<u8>)> = vec![
        ("wrong fingerprint", wrong_type),
        ("empty", vec![]),
        ("short", vec![1, 2, 3]),
        ("truncated", truncated),
        ("trailing", trailing),
        ("bad string", bad_string),
    ];
    for (_, p) in &packets {
        lcm.publish_raw("MIXED", p).unwrap();
    }
    // Garbage with Ping's fingerprint but a huge string length.
    let mut huge = Ping::FINGERPRINT.to_be_bytes().to_vec();
    huge.extend_from_slice(&0i64.to_be_bytes());
    huge.extend_from_slice(&i32::MAX.to_be_bytes());
    lcm.publish_raw("MIXED", &huge).unwrap();
    lcm.publish("MIXED", &ping(8)).unwrap();

    let r = sub.recv_timeout(WAIT).unwrap();
    assert_eq!(r.msg, ping(8), "only the valid message is queued");
    let st = sub.stats();
    // "empty" and "short" have no complete fingerprint: corrupt, not foreign.
    assert_eq!(st.wrong_fingerprint, 1);
    assert_eq!(st.corrupt, 6);
    assert_eq!(st.queued, 1);
    let ch = lcm.stats().channel("MIXED");
    assert_eq!((ch.wrong_fingerprint, ch.corrupt, ch.received), (1, 6, 8));
    assert_eq!(lcm.stats().callback_panics, 0);
}

#[test]
fn drop_while_busy_joins_and_disconnects() {
    let lcm = Lcm::new("memq://").unwrap();
    let sub = lcm.subscribe_raw("FLOOD", 1_000_000).unwrap();
    let payload = vec![0u8; 1000];
    for _ in 0..20_000 {
        lcm.publish_raw("FLOOD", &payload).unwrap();
    }
    // The dispatcher is still working through the queue; dropping must stop and join it.
    drop(lcm);
    let mut n = 0;
    loop {
        match sub.recv_timeout(WAIT) {
            Ok(_) => n += 1,
            Err(RecvTimeoutError::Disconnected) => break,
            Err(RecvTimeoutError::Timeout) => panic!("subscription not closed after Lcm drop"),
        }
    }
    assert!(n <= 20_000);
    assert_eq!(sub.stats().received, n);
    // Unsubscribing after the instance is gone is a no-op.
    sub.unsubscribe();
}

#[test]
fn bad_arguments_are_errors() {
    let lcm = Lcm::new_manual("memq://").unwrap();
    assert!(matches!(
        lcm.publish_raw("", b"x"),
        Err(Error::InvalidChannel { .. })
    ));
    let long = "C".repeat(64);
    assert!(matches!(
        lcm.publish_raw(&long, b"x"),
        Err(Error::InvalidChannel { .. })
    ));
    assert!(lcm.publish_raw(&"C".repeat(63), b"x").is_ok());
    assert!(matches!(
        lcm.subscribe_raw("X", 0),
        Err(Error::ZeroCapacity)
    ));
    assert!(matches!(
        lcm.subscribe_raw("", 1),
        Err(Error::InvalidRegex { .. })
    ));
    // GLib rejects an unbalanced group: liblcm returns NULL.
    let err = lcm.subscribe_raw("(", 1).unwrap_err();
    assert!(matches!(err, Error::Subscribe { .. }), "{err}");
    assert!(matches!(
        Lcm::new("tcpq://localhost"),
        Err(Error::InvalidUrl { .. })
    ));
    let bad = Ping {
        seq: 0,
        text: "nul\0inside".into(),
    };
    assert!(matches!(lcm.publish("X", &bad), Err(Error::Encode { .. })));
}

#[test]
fn lcm_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Lcm>();
    check::<bus::Subscription<Ping>>();
}

#[test]
fn callback_subscription_sees_borrowed_packets() {
    let clock = Arc::new(ManualClock::new(77));
    let lcm = Lcm::builder("memq://")
        .manual()
        .clock(clock)
        .build()
        .unwrap();
    let (tx, rx) = crossbeam_channel::unbounded();
    let sub = lcm
        .subscribe_callback("CB_.*", move |p| {
            tx.send((p.channel.to_owned(), p.recv_utime(), p.data.to_vec()))
                .unwrap();
        })
        .unwrap();
    lcm.publish_raw("CB_A", b"1").unwrap();
    lcm.publish_raw("CB_B", b"22").unwrap();
    lcm.publish_raw("NOT_CB", b"x").unwrap();
    assert_eq!(lcm.drain().unwrap(), 2);
    let got: Vec<_> = rx.try_iter().collect();
    assert_eq!(
        got,
        [
            ("CB_A".to_string(), 77, b"1".to_vec()),
            ("CB_B".to_string(), 77, b"22".to_vec())
        ]
    );
    assert_eq!(sub.stats().queued, 2);
    assert_eq!(lcm.stats().channel("CB_B").bytes, 2);
    sub.unsubscribe();
    lcm.publish_raw("CB_A", b"1").unwrap();
    lcm.drain().unwrap();
    assert!(rx.try_recv().is_err());
}

#[test]
fn callback_panics_are_caught_and_dispatch_continues() {
    let lcm = Lcm::new_manual("memq://").unwrap();
    let _boom = lcm
        .subscribe_callback("P", |p| {
            if p.data == b"boom" {
                panic!("callback bug");
            }
        })
        .unwrap();
    let after = lcm.subscribe_raw("P", 8).unwrap();
    lcm.publish_raw("P", b"boom").unwrap();
    lcm.publish_raw("P", b"fine").unwrap();
    assert_eq!(lcm.drain().unwrap(), 2);
    assert_eq!(lcm.stats().callback_panics, 1);
    // The other subscription still got both packets.
    assert_eq!(after.try_iter().count(), 2);
}

#[test]
fn dispatching_from_a_callback_is_refused_and_unsubscribing_works() {
    let lcm = Arc::new(Lcm::new_manual("memq://").unwrap());
    let weak = Arc::downgrade(&lcm);
    let (tx, rx) = crossbeam_channel::unbounded();
    let victim = Arc::new(std::sync::Mutex::new(Some(
        lcm.subscribe_raw("V", 8).unwrap(),
    )));
    let victim_in_cb = Arc::clone(&victim);
    let _cb = lcm
        .subscribe_callback("V", move |_| {
            let lcm = weak.upgrade().unwrap();
            let r = lcm.handle_timeout(Duration::ZERO);
            tx.send(matches!(r, Err(Error::InCallback))).unwrap();
            // Unsubscribing another subscription from inside a callback is allowed.
            victim_in_cb.lock().unwrap().take();
            lcm.publish_raw("OUT", b"published from a callback")
                .unwrap();
        })
        .unwrap();
    let out = lcm.subscribe_raw("OUT", 8).unwrap();
    lcm.publish_raw("V", b"x").unwrap();
    lcm.drain().unwrap();
    assert_eq!(rx.try_recv(), Ok(true));
    assert!(victim.lock().unwrap().is_none());
    assert_eq!(out.try_recv().unwrap().msg, b"published from a callback");
}
