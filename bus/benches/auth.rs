//! Cost of message signing (`bus::auth`) per 100-byte message, against the unsigned path in the
//! same run: a `memq://` publish and queue receive through real liblcm without a key (the
//! baseline), the same with a key (sign on publish, verify and strip on receive), and signing
//! and verifying alone. Run with: `cargo bench -p bus --bench auth`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::time::Duration;

use bus::auth::{AuthKey, Signer, Verifier};
use bus::Lcm;
use criterion::{Criterion, Throughput};
use lcm_types::channels;

fn round_trip(lcm: &Lcm, channel: &str, sub: &bus::Subscription<Vec<u8>>, payload: &[u8]) {
    let _ = lcm.publish_raw(channel, payload);
    let _ = lcm.handle_timeout(Duration::from_millis(100));
    let _ = std::hint::black_box(sub.try_recv());
}

fn bench(c: &mut Criterion) {
    let setpoint = channels::SETPOINT.name(0);
    let channel = setpoint.as_str();
    let payload = vec![0x5au8; 100];
    let key = AuthKey::from_bytes(&[3; 32]).unwrap_or_else(|e| panic!("{e}"));
    let mut g = c.benchmark_group("auth_100B");
    g.throughput(Throughput::Elements(1));

    let plain = Lcm::new_manual("memq://").unwrap_or_else(|e| panic!("{e}"));
    let plain_sub = plain
        .subscribe_raw(channel, 1024)
        .unwrap_or_else(|e| panic!("{e}"));
    g.bench_function("memq_unsigned (baseline)", |b| {
        b.iter(|| round_trip(&plain, channel, &plain_sub, &payload))
    });

    let keyed = Lcm::builder("memq://")
        .manual()
        .auth(key.clone(), 1)
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    let keyed_sub = keyed
        .subscribe_raw(channel, 1024)
        .unwrap_or_else(|e| panic!("{e}"));
    g.bench_function("memq_signed", |b| {
        b.iter(|| round_trip(&keyed, channel, &keyed_sub, &payload))
    });

    let mut signer = Signer::new(key.clone(), 1);
    let mut t = 0u64;
    g.bench_function("sign", |b| {
        b.iter(|| {
            t += 1;
            std::hint::black_box(signer.sign(channel, &payload, t))
        })
    });

    let mut verifier = Verifier::new(key);
    // The HMAC is checked before the replay window, so every iteration pays for it.
    let packets: Vec<Vec<u8>> = (1..=100_000u64)
        .map(|t| signer.sign(channel, &payload, t))
        .collect();
    let mut i = 0usize;
    g.bench_function("verify", |b| {
        b.iter(|| {
            let p = &packets[i % packets.len()];
            i += 1;
            std::hint::black_box(verifier.verify(channel, p).is_ok())
        })
    });
    g.finish();
}

fn main() {
    let mut c = Criterion::default()
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1))
        .configure_from_args();
    bench(&mut c);
    c.final_summary();
}
