//! Signed traffic through real liblcm: a keyed `Lcm` signs what it publishes (a liblcm-written
//! log holds the trailers) and, playing a log back, drops and counts unsigned, badly signed and
//! replayed packets on every subscription while typed subscribers still decode the rest.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use std::time::Duration;

use bus::auth::{AuthKey, Signer, TRAILER_LEN};
use bus::eventlog::{LogReader, LogWriter};
use bus::{HandleStatus, Lcm};
use common::{ping, Ping};
use lcm_types::Message;

fn key(b: u8) -> AuthKey {
    AuthKey::from_bytes(&[b; 32]).unwrap()
}

#[test]
fn a_keyed_instance_signs_what_it_publishes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("signed.lcmlog");
    {
        let lcm = Lcm::builder(&format!("file://{}?mode=w", path.display()))
            .manual()
            .auth(key(1), 42)
            .build()
            .unwrap();
        for i in 0..3 {
            lcm.publish("PING", &ping(i)).unwrap();
        }
    }
    let (events, _) = LogReader::read_all(&path).unwrap();
    assert_eq!(events.len(), 3);
    let mut v = bus::auth::Verifier::new(key(1));
    for (i, e) in events.iter().enumerate() {
        let plain = ping(i as i64).encode().unwrap();
        assert_eq!(e.data.len(), plain.len() + TRAILER_LEN);
        // The payload is the plain encoding; shoal's strict decoder refuses the trailer (a keyed
        // `Lcm` strips it), liblcm, lcm-java and Python `lcm` ignore it (tests/tests/interop).
        assert_eq!(&e.data[..plain.len()], &plain[..]);
        assert!(Ping::decode(&e.data).is_err());
        assert_eq!(v.verify("PING", &e.data).unwrap(), &plain[..]);
    }
}

#[test]
fn unsigned_badly_signed_and_replayed_packets_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mixed.lcmlog");
    let mut good = Signer::new(key(1), 7);
    let mut forger = Signer::new(key(2), 7);
    let mut w = LogWriter::create(&path).unwrap();
    let signed = good.sign("PING", &ping(1).encode().unwrap(), 10);
    w.write_event(1, "PING", &signed).unwrap();
    w.write_event(2, "PING", &ping(2).encode().unwrap())
        .unwrap(); // unsigned
    w.write_event(
        3,
        "PING",
        &forger.sign("PING", &ping(3).encode().unwrap(), 20),
    )
    .unwrap(); // wrong key
    w.write_event(4, "PING", &signed).unwrap(); // replayed
    w.write_event(
        5,
        "PING",
        &good.sign("PING", &ping(5).encode().unwrap(), 30),
    )
    .unwrap();
    // Signed for another channel, replayed here.
    w.write_event(
        6,
        "PING",
        &good.sign("PONG", &ping(6).encode().unwrap(), 40),
    )
    .unwrap();
    w.finish().unwrap();

    let lcm = Lcm::builder(&format!("file://{}?speed=0", path.display()))
        .manual()
        .auth(key(1), 1)
        .build()
        .unwrap();
    let typed = lcm.subscribe::<Ping>("PING", 16).unwrap();
    let raw = lcm.subscribe_raw(".*", 16).unwrap();
    loop {
        match lcm.handle_timeout(Duration::from_secs(10)).unwrap() {
            HandleStatus::Handled => {}
            HandleStatus::Finished => break,
            HandleStatus::TimedOut => panic!("playback stalled"),
        }
    }
    let got: Vec<i64> = typed.try_iter().map(|m| m.msg.seq).collect();
    assert_eq!(got, vec![1, 5]);
    // Raw subscribers see payloads without the trailer.
    let raw: Vec<Vec<u8>> = raw.try_iter().map(|m| m.msg).collect();
    assert_eq!(
        raw,
        vec![ping(1).encode().unwrap(), ping(5).encode().unwrap()]
    );
    let c = lcm.stats().channel("PING");
    // Two subscriptions saw each packet.
    assert_eq!((c.unsigned, c.bad_signature, c.replayed), (2, 4, 2));
    assert_eq!(typed.stats().auth_rejected, 4);
}
