//! The protocol document's worked example, byte for byte, and re-encoding identity of
//! every message type (an oracle that holds for NaN payloads too).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use proptest::prelude::*;
use serial_protocol::frame::{crc16, encode_frame, FrameDecoder};
use serial_protocol::protocol::{
    payload_len, DeviceHeartbeat, FeedbackMsg, HelloAck, ImuSampleMsg, Message, ObstacleMsg, Packet,
};

fn fixture(name: &str) -> Vec<u8> {
    let text = std::fs::read_to_string(format!(
        "{}/tests/fixtures/thrust_cmd_seq1.hex",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with(name))
        .unwrap_or_else(|| panic!("no `{name}` line"));
    line.split_whitespace()
        .skip(1)
        .map(|h| u8::from_str_radix(h, 16).unwrap())
        .collect()
}

#[test]
fn worked_example_matches_the_document() {
    let p = Packet {
        seq: 1,
        msg: Message::ThrustCmd {
            thrust_n: [1.0, -1.0, 0.5, 0.0],
        },
    };
    let body = p.encode();
    assert_eq!(body, fixture("body"));
    let crc = crc16(&body);
    assert_eq!(crc, 0x803A);
    assert_eq!(crc.to_le_bytes().to_vec(), fixture("crc"));
    let mut wire = Vec::new();
    encode_frame(&body, &mut wire).unwrap();
    assert_eq!(wire, fixture("wire"));
    let mut dec = FrameDecoder::new();
    let mut out = Vec::new();
    dec.push(&fixture("wire"), &mut out);
    assert_eq!(out.len(), 1);
    assert_eq!(Packet::decode(&out[0]).unwrap(), p);
    assert_eq!(crc16(b"123456789"), 0x29B1);
}

fn f32s<const N: usize>() -> impl Strategy<Value = [f32; N]> {
    proptest::array::uniform::<_, N>(any::<u32>().prop_map(f32::from_bits))
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<u8>(), any::<u8>(), any::<u16>(), any::<u32>()).prop_map(|(a, b, c, d)| {
            Message::Hello {
                version_major: a,
                version_minor: b,
                watchdog_ms: c,
                session_id: d,
            }
        }),
        any::<u8>().prop_map(|flags| Message::HostHeartbeat { flags }),
        f32s::<4>().prop_map(|thrust_n| Message::ThrustCmd { thrust_n }),
        f32s::<8>().prop_map(|angle_rad| Message::ServoCmd { angle_rad }),
        (
            any::<[u8; 4]>(),
            any::<[u16; 2]>(),
            any::<[u32; 2]>(),
            f32s::<3>(),
            any::<u64>()
        )
            .prop_map(|(b, s, w, f, t)| Message::HelloAck(HelloAck {
                version_major: b[0],
                version_minor: b[1],
                link_role: b[2],
                capabilities: b[3],
                robot_id: s[0],
                watchdog_ms: s[1],
                session_id: w[0],
                firmware_version: w[1],
                max_thrust_n: f[0],
                azimuth_limit_rad: f[1],
                elevation_limit_rad: f[2],
                device_time_us: t,
            })),
        (any::<u64>(), any::<u8>(), any::<u16>(), any::<[u32; 2]>()).prop_map(|(t, f, w, c)| {
            Message::DeviceHeartbeat(DeviceHeartbeat {
                device_time_us: t,
                flags: f,
                watchdog_trips: w,
                rx_crc_errors: c[0],
                nacks_sent: c[1],
            })
        }),
        (any::<u8>(), any::<u16>()).prop_map(|(acked_type, acked_seq)| Message::Ack {
            acked_type,
            acked_seq
        }),
        (any::<u8>(), any::<u16>(), any::<u8>()).prop_map(|(acked_type, acked_seq, reason)| {
            Message::Nack {
                acked_type,
                acked_seq,
                reason,
            }
        }),
        (
            any::<u64>(),
            f32s::<4>(),
            f32s::<9>(),
            f32s::<6>(),
            f32s::<3>(),
            f32s::<2>()
        )
            .prop_map(|(t, q, a, c, p, dq)| Message::Imu(ImuSampleMsg {
                device_time_us: t,
                orientation_wxyz: q,
                angular_rate_in_body_rad_s: [a[0], a[1], a[2]],
                linear_accel_in_body_m_s2: [a[3], a[4], a[5]],
                position_in_world_m: p,
                position_cov_m2: c,
                depth_m: dq[0],
                quality: dq[1],
            })),
        (any::<u64>(), any::<i32>(), f32s::<3>()).prop_map(|(t, id, f)| Message::Obstacle(
            ObstacleMsg {
                device_time_us: t,
                obstacle_id: id,
                position_in_world_m: [f[0], f[1]],
                radius_m: f[2],
            }
        )),
        (any::<u64>(), f32s::<4>(), f32s::<4>()).prop_map(|(t, a, b)| Message::Feedback(
            FeedbackMsg {
                device_time_us: t,
                thrust_n: a,
                current_a: b,
            }
        )),
        (any::<u64>(), any::<u16>(), any::<u16>()).prop_map(|(t, code, detail)| {
            Message::ErrorReport {
                device_time_us: t,
                code,
                detail,
            }
        }),
    ]
}

proptest! {
    #[test]
    fn every_message_re_encodes_to_the_same_bytes(msg in message(), seq in any::<u16>()) {
        let body = Packet { seq, msg }.encode();
        prop_assert_eq!(body.len(), 3 + payload_len(msg.type_code()).unwrap());
        let back = Packet::decode(&body).unwrap();
        prop_assert_eq!(back.seq, seq);
        prop_assert_eq!(back.encode(), body);
    }

    #[test]
    fn arbitrary_bodies_decode_or_fail_cleanly(body in proptest::collection::vec(any::<u8>(), 0..300)) {
        if let Ok(p) = Packet::decode(&body) {
            prop_assert_eq!(p.encode(), body);
        }
    }
}
