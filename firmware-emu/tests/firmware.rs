//! The reference firmware state machine on an injected clock: sessions, command checks,
//! corrupt frames, the watchdog's exact timing, version handling.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use firmware_emu::firmware::{Firmware, FirmwareConfig, Onboard};
use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use serial_protocol::frame::{encode_frame, FrameDecoder};
use serial_protocol::protocol::{
    device_flags, error_code, msg_type, nack_reason, Message, Packet, VERSION_MAJOR,
};

#[derive(Default)]
struct Rec {
    thrust: Vec<[f64; 4]>,
    servos: Vec<[f64; 8]>,
}

impl Onboard for Rec {
    fn apply_thrust(&mut self, t: [f64; 4]) {
        self.thrust.push(t);
    }
    fn apply_servos(&mut self, a: [f64; 8]) {
        self.servos.push(a);
    }
    fn read_imu(&mut self, _now: i64) -> Option<ImuReading> {
        None
    }
    fn poll_obstacles(&mut self, _now: i64) -> Vec<ObstacleReading> {
        Vec::new()
    }
}

fn frame(seq: u16, msg: Message) -> Vec<u8> {
    let mut out = Vec::new();
    encode_frame(&Packet { seq, msg }.encode(), &mut out).unwrap();
    out
}

fn replies(fw: &mut Firmware) -> Vec<Message> {
    let mut dec = FrameDecoder::new();
    let mut bodies = Vec::new();
    for f in fw.take_output() {
        dec.push(&f, &mut bodies);
    }
    bodies
        .iter()
        .map(|b| Packet::decode(b).unwrap().msg)
        .collect()
}

fn hello(session_id: u32) -> Message {
    Message::Hello {
        version_major: VERSION_MAJOR,
        version_minor: 0,
        watchdog_ms: 300,
        session_id,
    }
}

#[test]
fn commands_need_a_session_and_valid_values() {
    let mut fw = Firmware::new(FirmwareConfig::controller(3));
    let mut rec = Rec::default();
    let cmd = Message::ThrustCmd { thrust_n: [1.0; 4] };
    fw.on_bytes(&frame(0, cmd), 0, &mut rec);
    assert!(rec.thrust.is_empty());
    assert!(replies(&mut fw).contains(&Message::Nack {
        acked_type: msg_type::THRUST_CMD,
        acked_seq: 0,
        reason: nack_reason::NO_SESSION
    }));
    fw.on_bytes(&frame(1, hello(42)), 10, &mut rec);
    let r = replies(&mut fw);
    assert!(
        matches!(r.as_slice(), [Message::HelloAck(a)] if a.session_id == 42 && a.robot_id == 3)
    );
    assert_eq!(rec.thrust, vec![[0.0; 4]], "HELLO zeroes thrust");
    for (seq, t, reason) in [
        (2, [f32::NAN, 0.0, 0.0, 0.0], Some(nack_reason::NON_FINITE)),
        (3, [4.5, 0.0, 0.0, 0.0], Some(nack_reason::OUT_OF_RANGE)),
        (4, [-4.0, 1.0, 0.0, 0.25], None),
    ] {
        fw.on_bytes(
            &frame(seq, Message::ThrustCmd { thrust_n: t }),
            20,
            &mut rec,
        );
        let expect = match reason {
            Some(reason) => Message::Nack {
                acked_type: msg_type::THRUST_CMD,
                acked_seq: seq,
                reason,
            },
            None => Message::Ack {
                acked_type: msg_type::THRUST_CMD,
                acked_seq: seq,
            },
        };
        assert_eq!(replies(&mut fw), vec![expect]);
    }
    assert_eq!(rec.thrust, vec![[0.0; 4], [-4.0, 1.0, 0.0, 0.25]]);
    // A repeated sequence number is dropped, not applied twice.
    fw.on_bytes(
        &frame(4, Message::ThrustCmd { thrust_n: [2.0; 4] }),
        30,
        &mut rec,
    );
    assert_eq!(rec.thrust.len(), 2);
    assert_eq!(fw.stats().duplicates, 1);
    // Servo limits: ±90°.
    let mut a = [0.0f32; 8];
    a[3] = 1.6;
    fw.on_bytes(&frame(5, Message::ServoCmd { angle_rad: a }), 40, &mut rec);
    assert!(rec.servos.is_empty());
    a[3] = 1.5;
    fw.on_bytes(&frame(6, Message::ServoCmd { angle_rad: a }), 40, &mut rec);
    assert_eq!(rec.servos.len(), 1);
}

#[test]
fn corrupt_frames_never_reach_the_thrusters() {
    let mut fw = Firmware::new(FirmwareConfig::controller(0));
    let mut rec = Rec::default();
    fw.on_bytes(&frame(0, hello(1)), 0, &mut rec);
    let good = frame(1, Message::ThrustCmd { thrust_n: [1.0; 4] });
    for i in 0..good.len() - 1 {
        for bit in 0..8 {
            let mut bad = good.clone();
            bad[i] ^= 1 << bit;
            fw.on_bytes(&bad, 5, &mut rec);
            fw.on_bytes(&[0], 5, &mut rec); // resync
        }
    }
    assert_eq!(rec.thrust, vec![[0.0; 4]], "only the HELLO's zeroing");
    assert!(fw.stats().crc_errors + fw.stats().framing_errors > 0);
    fw.on_bytes(&good, 6, &mut rec);
    assert_eq!(rec.thrust.last(), Some(&[1.0; 4]));
}

#[test]
fn watchdog_zeroes_thrust_after_its_timeout_and_clears_on_a_command() {
    let mut fw = Firmware::new(FirmwareConfig::controller(0));
    let mut rec = Rec::default();
    fw.on_bytes(&frame(0, hello(1)), 0, &mut rec);
    fw.on_bytes(
        &frame(1, Message::ThrustCmd { thrust_n: [2.0; 4] }),
        100_000,
        &mut rec,
    );
    for now in (100_000..=400_000).step_by(1000) {
        fw.tick(now, &mut rec, &[]);
    }
    assert!(!fw.watchdog_tripped(), "300 ms have not passed yet");
    assert_eq!(rec.thrust.last(), Some(&[2.0; 4]));
    assert!(fw.next_deadline_us() <= 400_001);
    fw.tick(400_001, &mut rec, &[]);
    assert!(fw.watchdog_tripped());
    assert_eq!(rec.thrust.last(), Some(&[0.0; 4]));
    let r = replies(&mut fw);
    assert!(r.iter().any(|m| matches!(
        m,
        Message::ErrorReport {
            code: error_code::WATCHDOG,
            ..
        }
    )));
    fw.tick(500_000, &mut rec, &[]);
    let hb = replies(&mut fw).into_iter().find_map(|m| match m {
        Message::DeviceHeartbeat(h) => Some(h),
        _ => None,
    });
    assert!(
        hb.is_some_and(|h| h.flags & device_flags::WATCHDOG_TRIPPED != 0 && h.watchdog_trips == 1)
    );
    fw.on_bytes(
        &frame(2, Message::ThrustCmd { thrust_n: [1.0; 4] }),
        510_000,
        &mut rec,
    );
    assert!(!fw.watchdog_tripped());
    assert_eq!(fw.stats().watchdog_trips, 1);
}

#[test]
fn answers_a_hello_of_another_major_version_without_a_session() {
    let mut fw = Firmware::new(FirmwareConfig::controller(0));
    let mut rec = Rec::default();
    let h = Message::Hello {
        version_major: VERSION_MAJOR + 1,
        version_minor: 0,
        watchdog_ms: 0,
        session_id: 5,
    };
    fw.on_bytes(&frame(0, h), 0, &mut rec);
    assert!(!fw.in_session());
    assert!(
        matches!(replies(&mut fw).as_slice(), [Message::HelloAck(a)] if a.version_major == VERSION_MAJOR)
    );
}
