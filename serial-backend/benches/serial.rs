//! Command-to-actuator latency through the firmware emulator over a real pty: from
//! `Thrusters::set_thrusts_n` on the host to the robot's `apply_thrust`, at 115200 and
//! 921600 baud, against the theoretical time of the frame on the wire (10 bits per byte /
//! baud) and against the same path unpaced (the pty + threads baseline, same process).
//!
//! A pty moves bytes as fast as they are written, so the emulator itself delays every
//! byte to its wire time at the configured baud (`firmware_emu::wire::WirePacer`); without
//! that the baud rate would not show at all. `cargo bench -p serial-backend --bench serial`.
#![allow(missing_docs)] // criterion_group!/criterion_main! define public, undocumented functions
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use criterion::{criterion_group, criterion_main, Criterion};
use crossbeam_channel::{Receiver, Sender};
use firmware_emu::emulator::{Emulator, EmulatorConfig, PortSpec};
use firmware_emu::firmware::{FirmwareConfig, Onboard};
use firmware_emu::wire::BITS_PER_BYTE;
use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use hal::{Backend, Thrusters};
use serial_backend::{MonotonicClock, SerialBackend, SerialConfig};
use serial_protocol::frame::encode_frame;
use serial_protocol::protocol::{Message, Packet};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Reports when each thrust command reaches the actuator.
struct Stamp(Sender<([f64; 4], Instant)>);

impl Onboard for Stamp {
    fn apply_thrust(&mut self, t: [f64; 4]) {
        let _ = self.0.send((t, Instant::now()));
    }
    fn apply_servos(&mut self, _: [f64; 8]) {}
    fn read_imu(&mut self, _: i64) -> Option<ImuReading> {
        None
    }
    fn poll_obstacles(&mut self, _: i64) -> Vec<ObstacleReading> {
        Vec::new()
    }
}

struct Rig {
    _emu: Emulator,
    host: SerialBackend,
    clock: MonotonicClock,
    applied: Receiver<([f64; 4], Instant)>,
    k: u32,
}

impl Rig {
    fn new(baud: u32, pace: bool) -> Self {
        let (tx, rx) = crossbeam_channel::unbounded();
        let mut cfg = EmulatorConfig::new(baud);
        cfg.pace = pace;
        let emu = Emulator::spawn(
            cfg,
            vec![PortSpec {
                firmware: FirmwareConfig::controller(0),
                symlink: None,
            }],
            Box::new(Stamp(tx)),
        )
        .expect("emulator");
        let clock = MonotonicClock::new();
        let host = SerialBackend::open(&SerialConfig::new(emu.path(0).unwrap(), baud), &clock)
            .expect("handshake");
        Self {
            _emu: emu,
            host,
            clock,
            applied: rx,
            k: 0,
        }
    }

    /// One command, host call to actuator.
    fn once(&mut self) -> Duration {
        let now = bus::Clock::now_utime(&self.clock);
        let _ = self.host.advance_to(now);
        while self.applied.try_recv().is_ok() {}
        self.k += 1;
        let t = f64::from(self.k % 1000) * 0.001 + 0.5;
        let cmd = [t, -t, 0.25, 1.0];
        let t0 = Instant::now();
        self.host
            .devices()
            .thrusters
            .set_thrusts_n(cmd)
            .expect("command sent");
        loop {
            match self.applied.recv_timeout(Duration::from_secs(5)) {
                Ok((got, at)) if got == cmd.map(|x| f64::from(x as f32)) => return at - t0,
                Ok(_) => continue, // an older command or the handshake's zeroing
                Err(_) => panic!("command never reached the actuator"),
            }
        }
    }
}

/// Bytes of a thrust command on the wire (COBS-stuffed, with CRC and delimiter).
fn thrust_frame_bytes() -> usize {
    let mut wire = Vec::new();
    let body = Packet {
        seq: 1234,
        msg: Message::ThrustCmd {
            thrust_n: [0.5, -0.5, 0.25, 1.0],
        },
    }
    .encode();
    encode_frame(&body, &mut wire).expect("frame");
    wire.len()
}

static SAMPLES: Mutex<Vec<(String, Vec<Duration>)>> = Mutex::new(Vec::new());

fn record(name: &str, d: Duration) {
    if let Ok(mut s) = SAMPLES.lock() {
        match s.iter_mut().find(|(n, _)| n == name) {
            Some((_, v)) => v.push(d),
            None => s.push((name.to_string(), vec![d])),
        }
    }
}

fn latency(c: &mut Criterion) {
    let mut g = c.benchmark_group("serial_command_to_actuator");
    g.sample_size(30);
    g.measurement_time(Duration::from_secs(4));
    for (name, baud, pace) in [
        ("unpaced_pty", 921_600, false),
        ("115200", 115_200, true),
        ("921600", 921_600, true),
    ] {
        let mut rig = Rig::new(baud, pace);
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let d = rig.once();
                    record(name, d);
                    total += d;
                }
                total
            })
        });
    }
    g.finish();
    summary();
}

fn summary() {
    let frame = thrust_frame_bytes();
    let Ok(samples) = SAMPLES.lock() else {
        return;
    };
    let median = |v: &[Duration]| -> f64 {
        let mut v: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e6).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let p99 = |v: &[Duration]| -> f64 {
        let mut v: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e6).collect();
        v.sort_by(f64::total_cmp);
        v.get((v.len() * 99) / 100).copied().unwrap_or(f64::NAN)
    };
    let base = samples
        .iter()
        .find(|(n, _)| n == "unpaced_pty")
        .map(|(_, v)| median(v))
        .unwrap_or(f64::NAN);
    eprintln!(
        "\nthrust command frame: {frame} bytes on the wire ({} bits)",
        frame as u64 * BITS_PER_BYTE
    );
    eprintln!("| path | samples | median µs | p99 µs | wire time µs | median / wire | median - unpaced µs |");
    eprintln!("|---|---|---|---|---|---|---|");
    for (name, v) in samples.iter() {
        let m = median(v);
        let wire = match name.as_str() {
            "115200" => frame as f64 * BITS_PER_BYTE as f64 / 115_200.0 * 1e6,
            "921600" => frame as f64 * BITS_PER_BYTE as f64 / 921_600.0 * 1e6,
            _ => 0.0,
        };
        let ratio = if wire > 0.0 {
            format!("{:.2}", m / wire)
        } else {
            "-".into()
        };
        eprintln!(
            "| {name} | {} | {m:.0} | {:.0} | {wire:.0} | {ratio} | {:.0} |",
            v.len(),
            p99(v),
            m - base
        );
    }
}

criterion_group!(benches, latency);
criterion_main!(benches);
