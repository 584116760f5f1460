//! `bus` over real UDP multicast (`udpm://...?ttl=0`), each test in its own private network
//! namespace (see `shoal_tests::netns`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::collections::HashSet;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus::{Error, Lcm, Received};
use lcm_types::runtime::{string_size, Reader, Writer};
use lcm_types::{DecodeError, EncodeError, Message};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shoal_tests::netns::{self, TEST_UDPM_URL};

const WAIT: Duration = Duration::from_secs(10);

/// `test.ping_t { int64_t seq; string text; }`
#[derive(Debug, Clone, PartialEq, Default)]
struct Ping {
    seq: i64,
    text: String,
}

impl Message for Ping {
    const TYPE_NAME: &'static str = "test.ping_t";
    const FINGERPRINT: u64 = 0x0123_4567_89ab_cdef;
    fn encode_body(&self, w: &mut Writer) -> Result<(), EncodeError> {
        w.put_i64(self.seq);
        w.put_string("text", &self.text)
    }
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            seq: r.get_i64()?,
            text: r.get_string("text")?,
        })
    }
    fn body_size(&self) -> usize {
        8 + string_size(&self.text)
    }
}

/// `test.blob_t { int32_t n; byte data[n]; }`
#[derive(Debug, Clone, PartialEq, Default)]
struct Blob {
    data: Vec<u8>,
}

impl Message for Blob {
    const TYPE_NAME: &'static str = "test.blob_t";
    const FINGERPRINT: u64 = 0x0fed_cba9_8765_4321;
    fn encode_body(&self, w: &mut Writer) -> Result<(), EncodeError> {
        w.put_i32(self.data.len() as i32);
        w.put_bytes(&self.data);
        Ok(())
    }
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let n = i64::from(r.get_i32()?);
        let n = r.check_array_len("data", n, 1)?;
        Ok(Self {
            data: r.take(n)?.to_vec(),
        })
    }
    fn body_size(&self) -> usize {
        4 + self.data.len()
    }
}

fn ping(seq: i64) -> Ping {
    Ping {
        seq,
        text: format!("ping {seq}"),
    }
}

#[test]
fn udpm_pubsub_between_instances() {
    netns::run_isolated("udpm_pubsub_between_instances", || {
        netns::check_udpm_url(TEST_UDPM_URL).unwrap();
        let a = Lcm::new(TEST_UDPM_URL).unwrap();
        let b = Lcm::new(TEST_UDPM_URL).unwrap();
        let typed = a.subscribe::<Ping>("UDPM_PING", 64).unwrap();
        let raw = b.subscribe_raw("UDPM_.*", 64).unwrap();
        let publisher = Lcm::new(TEST_UDPM_URL).unwrap();
        for burst in 0..10 {
            for i in 0..20 {
                publisher
                    .publish("UDPM_PING", &ping(burst * 20 + i))
                    .unwrap();
            }
            for i in 0..20 {
                let t = typed.recv_timeout(WAIT).unwrap();
                assert_eq!(t.msg, ping(burst * 20 + i));
                let r = raw.recv_timeout(WAIT).unwrap();
                assert_eq!(r.channel, "UDPM_PING");
                assert_eq!(Ping::decode(&r.msg).unwrap().seq, burst * 20 + i);
            }
        }
        publisher.publish_raw("UDPM_OTHER", b"x").unwrap();
        assert_eq!(raw.recv_timeout(WAIT).unwrap().channel, "UDPM_OTHER");
        assert!(typed.recv_timeout(Duration::from_millis(200)).is_err());
        assert_eq!(a.stats().channel("UDPM_PING").received, 200);
        assert_eq!(a.url().to_string(), TEST_UDPM_URL);
    });
}

#[test]
fn udpm_large_fragmented_messages() {
    netns::run_isolated("udpm_large_fragmented_messages", || {
        let rx = Lcm::new(TEST_UDPM_URL).unwrap();
        let tx = Lcm::new(TEST_UDPM_URL).unwrap();
        let sub = rx.subscribe::<Blob>("BIG", 4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // 100 kB is above liblcm's 65499-byte single-packet limit: sent as fragments.
        for size in [100_000usize, 65_499, 65_500, 100_000, 250_000 / 2] {
            let data: Vec<u8> = (0..size).map(|_| rng.gen()).collect();
            let msg = Blob { data };
            tx.publish("BIG", &msg).unwrap();
            let got = sub.recv_timeout(WAIT).unwrap();
            assert_eq!(got.msg.data.len(), size);
            assert!(got.msg == msg, "payload of {size} bytes differs");
        }
        let st = sub.stats();
        assert_eq!((st.received, st.decode_errors(), st.dropped), (5, 0, 0));
    });
}

/// LCM short-message framing (`LC02`) of `payload` on `channel`, sent from a raw socket.
fn lc02_packet(seqno: u32, channel: &str, payload: &[u8]) -> Vec<u8> {
    let mut p = 0x4c43_3032u32.to_be_bytes().to_vec();
    p.extend_from_slice(&seqno.to_be_bytes());
    p.extend_from_slice(channel.as_bytes());
    p.push(0);
    p.extend_from_slice(payload);
    p
}

/// A garbage payload: random bytes, another type, or a cut-off `Ping`.
fn garbage(rng: &mut ChaCha8Rng, i: usize) -> Vec<u8> {
    match i % 3 {
        0 => (0..rng.gen_range(0..200)).map(|_| rng.gen()).collect(),
        1 => Blob {
            data: vec![rng.gen(); rng.gen_range(0..50)],
        }
        .encode()
        .unwrap(),
        _ => {
            let mut p = ping(rng.gen()).encode().unwrap();
            p.truncate(rng.gen_range(0..p.len()));
            p
        }
    }
}

#[test]
fn udpm_flood_with_garbage() {
    netns::run_isolated("udpm_flood_with_garbage", || {
        const N: i64 = 20_000;
        let rx = Lcm::new(TEST_UDPM_URL).unwrap();
        let typed = rx.subscribe::<Ping>("FLOOD", 256).unwrap();
        // A witness that sees every dispatched packet (its queue cannot fill).
        let raw = rx.subscribe_raw("FLOOD", 1 << 20).unwrap();
        let tx = Lcm::new(TEST_UDPM_URL).unwrap();
        let group = SocketAddrV4::new(Ipv4Addr::new(239, 255, 76, 67), 7667);
        let sock = UdpSocket::bind("0.0.0.0:0").unwrap();
        sock.set_multicast_ttl_v4(0).unwrap();

        // The typed subscriber consumes as fast as it can, concurrently with the flood.
        let stop = Arc::new(AtomicBool::new(false));
        let consumer = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                let mut seqs = Vec::new();
                while !stop.load(Ordering::Acquire) {
                    if let Ok(r) = typed.recv_timeout(Duration::from_millis(50)) {
                        seqs.push(r.msg.seq);
                    }
                }
                seqs.extend(typed.try_iter().map(|r: Received<Ping>| r.msg.seq));
                (seqs, typed.stats())
            })
        };

        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let mut sent_garbage: HashSet<Vec<u8>> = HashSet::new();
        let mut garbage_sent = 0u64;
        for i in 0..N {
            tx.publish("FLOOD", &ping(i)).unwrap();
            if i % 5 == 0 {
                let g = garbage(&mut rng, i as usize);
                tx.publish_raw("FLOOD", &g).unwrap();
                sent_garbage.insert(g);
                garbage_sent += 1;
            }
            if i % 50 == 0 {
                // Garbage framed by hand on the same channel...
                let g = garbage(&mut rng, i as usize / 50);
                sock.send_to(&lc02_packet(rng.gen(), "FLOOD", &g), group)
                    .unwrap();
                sent_garbage.insert(g);
                garbage_sent += 1;
                // ...and datagrams that are not LCM at all (liblcm discards them unseen).
                let noise: Vec<u8> = (0..rng.gen_range(0..1500)).map(|_| rng.gen()).collect();
                sock.send_to(&noise, group).unwrap();
                let mut bad_frag = 0x4c43_3033u32.to_be_bytes().to_vec();
                bad_frag.extend((0..40).map(|_| rng.gen::<u8>()));
                sock.send_to(&bad_frag, group).unwrap();
            }
        }

        // Wait until the receiver has gone quiet.
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut last = u64::MAX;
        while Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(300));
            let now = raw.stats().received;
            if now == last {
                break;
            }
            last = now;
        }
        stop.store(true, Ordering::Release);
        let (seqs, t) = consumer.join().unwrap();
        let r = raw.stats();
        eprintln!("flood: sent {N} pings + {garbage_sent} garbage; typed {t:?}; witness {r:?}");

        let witnessed: Vec<Vec<u8>> = raw.try_iter().map(|m| m.msg).collect();
        assert_eq!(r.dropped, 0);
        assert_eq!(witnessed.len() as u64, r.received);
        // Both subscriptions were offered exactly the same packets.
        assert_eq!(t.received, r.received);
        assert!(r.received > 0);
        assert!(r.received <= N as u64 + garbage_sent);
        // Every packet is accounted for: queued, dropped (counted) or a decode error.
        assert_eq!(t.queued + t.dropped + t.decode_errors(), t.received);
        assert_eq!(seqs.len() as u64, t.queued);
        assert!(
            seqs.windows(2).all(|w| w[0] < w[1]),
            "pings reordered or duplicated"
        );
        assert!(seqs.iter().all(|s| (0..N).contains(s)));
        // Every counted decode error is one of the garbage packets sent, and vice versa.
        let (mut wrong_fp, mut corrupt, mut valid) = (0u64, 0u64, 0u64);
        for p in &witnessed {
            match Ping::decode(p) {
                Ok(_) => valid += 1,
                Err(e) => {
                    assert!(
                        sent_garbage.contains(p),
                        "decode error on a packet nobody sent as garbage"
                    );
                    if matches!(e, DecodeError::WrongFingerprint { .. }) {
                        wrong_fp += 1;
                    } else {
                        corrupt += 1;
                    }
                }
            }
        }
        assert_eq!((t.wrong_fingerprint, t.corrupt), (wrong_fp, corrupt));
        assert!(t.decode_errors() <= garbage_sent);
        assert_eq!(t.queued + t.dropped, valid);
        let ch = rx.stats().channel("FLOOD");
        assert_eq!(ch.received, t.received + r.received);
        assert_eq!(ch.decode_errors(), t.decode_errors());
        assert_eq!(ch.dropped, t.dropped);
        assert_eq!(rx.stats().callback_panics, 0);
        // The dispatcher survived all of it.
        tx.publish("FLOOD", &ping(N)).unwrap();
        let after = raw.recv_timeout(WAIT).unwrap();
        assert_eq!(Ping::decode(&after.msg).unwrap().seq, N);
    });
}

#[test]
fn udpm_without_route_explains_the_fix() {
    // Loopback up but no multicast route: liblcm cannot reach the group.
    netns::run_isolated_with_setup(
        "udpm_without_route_explains_the_fix",
        "ip link set lo up",
        || {
            let err = Lcm::new(TEST_UDPM_URL).unwrap_err();
            let text = err.to_string();
            assert!(matches!(err, Error::Create { .. }), "{text}");
            assert!(text.contains(TEST_UDPM_URL), "{text}");
            assert!(text.contains("ip route add 224.0.0.0/4 dev lo"), "{text}");
        },
    );
}

#[test]
fn udpm_default_ttl_is_zero() {
    // Parsing needs no namespace; the explicit ttl is kept (the harness would refuse it).
    let lcm_url: bus::LcmUrl = "udpm://239.255.76.67:7667".parse().unwrap();
    assert_eq!(lcm_url.to_string(), TEST_UDPM_URL);
    assert!(netns::check_udpm_url(&lcm_url.to_string()).is_ok());
    let one: bus::LcmUrl = "udpm://239.255.76.67:7667?ttl=1".parse().unwrap();
    assert!(netns::check_udpm_url(&one.to_string()).is_err());
}
