//! Message types and their byte layouts (`docs/serial-protocol.md` is the reference).
//!
//! A frame body is `type: u8, seq: u16, payload`. Every multi-byte field is little-endian;
//! reals are IEEE-754 `f32`. Each type has exactly one payload length: anything else is
//! malformed and dropped. Types `0x01..=0x7F` go host → robot, `0x80..=0xFF` robot → host.
//!
//! ```
//! use serial_protocol::protocol::{Message, Packet};
//! let p = Packet { seq: 7, msg: Message::ThrustCmd { thrust_n: [1.0, -1.0, 0.5, 0.0] } };
//! let body = p.encode();
//! assert_eq!(body.len(), 3 + 16);
//! assert_eq!(Packet::decode(&body).unwrap(), p);
//! ```

use std::fmt;

/// Major protocol version: a peer with another major version is refused.
pub const VERSION_MAJOR: u8 = 1;
/// Minor protocol version: additions a peer may ignore.
pub const VERSION_MINOR: u8 = 0;

/// Message type codes: the first byte of a frame body. `0x01..=0x7F` go host → robot,
/// `0x80..=0xFF` robot → host; [`payload_len`] gives each one's payload length.
pub mod msg_type {
    /// Host → robot, 8-byte payload: opens (or restarts) a session; sent every 100 ms until
    /// answered ([`Message::Hello`](super::Message::Hello)).
    pub const HELLO: u8 = 0x01;
    /// Host → robot, 1-byte payload: the host's heartbeat, every 100 ms in a session.
    pub const HOST_HEARTBEAT: u8 = 0x02;
    /// Host → robot, 16-byte payload: all four thrusts at once, acknowledged.
    pub const THRUST_CMD: u8 = 0x10;
    /// Host → robot, 32-byte payload: all eight servo angles at once, acknowledged.
    pub const SERVO_CMD: u8 = 0x11;
    /// Robot → host, 36-byte payload: the answer to every `HELLO` ([`super::HelloAck`]).
    pub const HELLO_ACK: u8 = 0x81;
    /// Robot → host, 20-byte payload: the robot's heartbeat, every 100 ms, with or without a
    /// session ([`super::DeviceHeartbeat`]).
    pub const DEVICE_HEARTBEAT: u8 = 0x82;
    /// Robot → host, 3-byte payload: a `THRUST_CMD` or `SERVO_CMD` was applied.
    pub const ACK: u8 = 0x83;
    /// Robot → host, 4-byte payload: a CRC-valid frame was refused, with a
    /// [`nack_reason`](super::nack_reason).
    pub const NACK: u8 = 0x84;
    /// Robot → host, 92-byte payload: one IMU (and depth) sample ([`super::ImuSampleMsg`]).
    pub const IMU_SAMPLE: u8 = 0x90;
    /// Robot → host, 24-byte payload: one sensed obstacle ([`super::ObstacleMsg`]).
    pub const OBSTACLE: u8 = 0x91;
    /// Robot → host, 40-byte payload: measured thrust and motor current, every 100 ms in a
    /// session ([`super::FeedbackMsg`]).
    pub const THRUSTER_FEEDBACK: u8 = 0x92;
    /// Robot → host, 12-byte payload: an event on the robot, with an
    /// [`error_code`](super::error_code).
    pub const ERROR_REPORT: u8 = 0x9F;
}

/// `HELLO_ACK.link_role`: which kind of link answered.
pub mod link_role {
    /// The onboard controller: actuators, IMU, and (multiplexed) obstacle reports.
    pub const CONTROLLER: u8 = 0;
    /// An obstacle-only link (the Bluetooth RFCOMM port).
    pub const OBSTACLES: u8 = 1;
}

/// `HELLO_ACK.capabilities` bits.
pub mod capability {
    /// The robot streams `IMU_SAMPLE`s in a session.
    pub const IMU: u8 = 1;
    /// The robot has a depth sensor: `IMU_SAMPLE.depth_m` is a measurement, not NaN.
    pub const DEPTH: u8 = 2;
    /// The robot sends `THRUSTER_FEEDBACK` (measured thrust and motor current).
    pub const THRUSTER_FEEDBACK: u8 = 4;
    /// This link carries `OBSTACLE` reports.
    pub const OBSTACLES: u8 = 8;
}

/// `DEVICE_HEARTBEAT.flags` bits.
pub mod device_flags {
    /// A host session is open (a HELLO was answered).
    pub const SESSION: u8 = 1;
    /// The watchdog has zeroed the thrusters and holds them until the next thrust command.
    pub const WATCHDOG_TRIPPED: u8 = 2;
    /// The IMU reports a fault.
    pub const IMU_FAULT: u8 = 4;
    /// The obstacle sensor reports a fault.
    pub const OBSTACLE_FAULT: u8 = 8;
}

/// `HOST_HEARTBEAT.flags` bits.
pub mod host_flags {
    /// The host is in failsafe (it commands zero thrust).
    pub const FAILSAFE: u8 = 1;
}

/// `NACK.reason` codes: why the robot refused a CRC-valid frame (nothing was applied).
pub mod nack_reason {
    /// The payload length is not the one of its type.
    pub const MALFORMED: u8 = 1;
    /// A value is NaN or infinite.
    pub const NON_FINITE: u8 = 2;
    /// A value is beyond the limits announced in `HELLO_ACK` (never clamped).
    pub const OUT_OF_RANGE: u8 = 3;
    /// An unknown type, a robot → host type, or a command on a link that takes none (the
    /// obstacle link).
    pub const UNKNOWN_TYPE: u8 = 4;
    /// A command arrived while no session is open: send `HELLO` first.
    pub const NO_SESSION: u8 = 5;
    /// The frame's protocol version is not supported.
    pub const VERSION: u8 = 6;

    /// A short name for logs and counters.
    pub fn name(reason: u8) -> &'static str {
        match reason {
            MALFORMED => "malformed",
            NON_FINITE => "non_finite",
            OUT_OF_RANGE => "out_of_range",
            UNKNOWN_TYPE => "unknown_type",
            NO_SESSION => "no_session",
            VERSION => "version",
            _ => "unknown_reason",
        }
    }
}

/// `ERROR_REPORT.code` values.
pub mod error_code {
    /// Host commands stopped for longer than the watchdog: thrusters zeroed. Detail: ms.
    pub const WATCHDOG: u16 = 1;
    /// The IMU reported a fault.
    pub const IMU_FAULT: u16 = 2;
    /// The obstacle sensor reported a fault.
    pub const OBSTACLE_FAULT: u16 = 3;
    /// A thruster reported a fault.
    pub const THRUSTER_FAULT: u16 = 4;
    /// Received bytes were lost (UART overrun). Detail: bytes.
    pub const RX_OVERRUN: u16 = 5;
    /// The firmware restarted. Detail: reset cause.
    pub const RESET: u16 = 6;
}

/// The robot's answer to `HELLO` (also to one of another major version, then without
/// opening a session).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HelloAck {
    /// The robot's major protocol version; the host refuses one other than [`VERSION_MAJOR`].
    pub version_major: u8,
    /// The robot's minor protocol version (additions the host may ignore).
    pub version_minor: u8,
    /// Which kind of link answered: a [`link_role`] code.
    pub link_role: u8,
    /// What the robot has: [`capability`] bits.
    pub capabilities: u8,
    /// The robot's id.
    pub robot_id: u16,
    /// Watchdog timeout in force, ms.
    pub watchdog_ms: u16,
    /// Echo of `HELLO.session_id`.
    pub session_id: u32,
    /// Firmware version, free form (the reference firmware sends `0x00010000`).
    pub firmware_version: u32,
    /// Largest |thrust| the robot accepts, N.
    pub max_thrust_n: f32,
    /// Largest |azimuth| (even servos), rad.
    pub azimuth_limit_rad: f32,
    /// Largest |elevation| (odd servos), rad.
    pub elevation_limit_rad: f32,
    /// Robot clock, µs since its boot.
    pub device_time_us: u64,
}

/// The robot's periodic heartbeat (sent even without a session, 10 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeviceHeartbeat {
    /// Robot clock, µs since its boot.
    pub device_time_us: u64,
    /// [`device_flags`] bits.
    pub flags: u8,
    /// Times the watchdog zeroed the thrusters since boot.
    pub watchdog_trips: u16,
    /// CRC failures the robot has seen on what the host sent, since boot.
    pub rx_crc_errors: u32,
    /// `NACK`s the robot has sent since boot.
    pub nacks_sent: u32,
}

/// One IMU (and depth) sample on the robot's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSampleMsg {
    /// Sample time on the robot clock, µs since its boot.
    pub device_time_us: u64,
    /// Orientation body → world as a unit quaternion (w, x, y, z).
    pub orientation_wxyz: [f32; 4],
    /// Angular rate in the body frame (x forward, y left, z up), rad/s.
    pub angular_rate_in_body_rad_s: [f32; 3],
    /// Linear acceleration in the body frame with gravity removed, m/s².
    pub linear_accel_in_body_m_s2: [f32; 3],
    /// The IMU's own dead-reckoned position in the world frame (x east, y north, z up), m.
    pub position_in_world_m: [f32; 3],
    /// Position covariance (xx, xy, xz, yy, yz, zz), m².
    pub position_cov_m2: [f32; 6],
    /// Depth below the surface (positive down), m; NaN when the robot has no depth sensor.
    pub depth_m: f32,
    /// Sensor self-assessed quality, 0 (unusable) to 1 (nominal).
    pub quality: f32,
}

/// One obstacle circle in the world's horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleMsg {
    /// Time the obstacle was sensed, robot clock, µs since its boot.
    pub device_time_us: u64,
    /// Obstacle identity, stable across reports of the same obstacle.
    pub obstacle_id: i32,
    /// Centre (x, y) in the world frame, m.
    pub position_in_world_m: [f32; 2],
    /// Radius, m (≥ 0).
    pub radius_m: f32,
}

/// Measured thrust and motor current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedbackMsg {
    /// Measurement time, robot clock, µs since its boot.
    pub device_time_us: u64,
    /// Measured thrust of each thruster along its own axis, N.
    pub thrust_n: [f32; 4],
    /// Motor current of each thruster, A.
    pub current_a: [f32; 4],
}

/// Every message of the protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// `HELLO`, host → robot: opens a session (a `HELLO` during a session restarts it).
    Hello {
        /// The host's major protocol version, [`VERSION_MAJOR`].
        version_major: u8,
        /// The host's minor protocol version, [`VERSION_MINOR`].
        version_minor: u8,
        /// Watchdog timeout the host asks for, ms (0: the robot's default; the robot clamps
        /// it to 50..=5000).
        watchdog_ms: u16,
        /// Session id, a new value per attempt; echoed in `HELLO_ACK`.
        session_id: u32,
    },
    /// `HOST_HEARTBEAT`, host → robot, every 100 ms in a session.
    HostHeartbeat {
        /// [`host_flags`] bits.
        flags: u8,
    },
    /// `THRUST_CMD`, host → robot: all four thrusts, applied atomically.
    ThrustCmd {
        /// Thrust of each thruster along its own axis, N (negative = reverse);
        /// |t| ≤ `HELLO_ACK.max_thrust_n`.
        thrust_n: [f32; 4],
    },
    /// `SERVO_CMD`, host → robot: all eight servo angles, applied atomically.
    ServoCmd {
        /// Servo angles, rad: servo 2k is thruster k's azimuth (|a| ≤ `azimuth_limit_rad`),
        /// servo 2k+1 its elevation (|a| ≤ `elevation_limit_rad`).
        angle_rad: [f32; 8],
    },
    /// `HELLO_ACK`, robot → host.
    HelloAck(HelloAck),
    /// `DEVICE_HEARTBEAT`, robot → host.
    DeviceHeartbeat(DeviceHeartbeat),
    /// `ACK`, robot → host: the command was applied.
    Ack {
        /// Type code of the frame answered.
        acked_type: u8,
        /// Sequence number of the frame answered.
        acked_seq: u16,
    },
    /// `NACK`, robot → host: the frame was refused and nothing changed.
    Nack {
        /// Type code of the frame answered.
        acked_type: u8,
        /// Sequence number of the frame answered.
        acked_seq: u16,
        /// Why: a [`nack_reason`] code.
        reason: u8,
    },
    /// `IMU_SAMPLE`, robot → host.
    Imu(ImuSampleMsg),
    /// `OBSTACLE`, robot → host.
    Obstacle(ObstacleMsg),
    /// `THRUSTER_FEEDBACK`, robot → host.
    Feedback(FeedbackMsg),
    /// `ERROR_REPORT`, robot → host: an event on the robot.
    ErrorReport {
        /// Time of the event, robot clock, µs since its boot.
        device_time_us: u64,
        /// What happened: an [`error_code`].
        code: u16,
        /// Depends on `code`: watchdog, ms since the last command; overrun, bytes lost;
        /// reset, the reset cause.
        detail: u16,
    },
}

impl Message {
    /// The type code.
    pub fn type_code(&self) -> u8 {
        use msg_type::*;
        match self {
            Message::Hello { .. } => HELLO,
            Message::HostHeartbeat { .. } => HOST_HEARTBEAT,
            Message::ThrustCmd { .. } => THRUST_CMD,
            Message::ServoCmd { .. } => SERVO_CMD,
            Message::HelloAck(_) => HELLO_ACK,
            Message::DeviceHeartbeat(_) => DEVICE_HEARTBEAT,
            Message::Ack { .. } => ACK,
            Message::Nack { .. } => NACK,
            Message::Imu(_) => IMU_SAMPLE,
            Message::Obstacle(_) => OBSTACLE,
            Message::Feedback(_) => THRUSTER_FEEDBACK,
            Message::ErrorReport { .. } => ERROR_REPORT,
        }
    }
}

/// The payload length of a type, or `None` for an unknown type.
pub fn payload_len(type_code: u8) -> Option<usize> {
    use msg_type::*;
    Some(match type_code {
        HELLO => 8,
        HOST_HEARTBEAT => 1,
        THRUST_CMD => 16,
        SERVO_CMD => 32,
        HELLO_ACK => 36,
        DEVICE_HEARTBEAT => 20,
        ACK => 3,
        NACK => 4,
        IMU_SAMPLE => 92,
        OBSTACLE => 24,
        THRUSTER_FEEDBACK => 40,
        ERROR_REPORT => 12,
        _ => return None,
    })
}

/// Why a CRC-valid body is still not a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeError {
    /// Shorter than the 3-byte header.
    TooShort {
        /// Length of the body, bytes (0..=2).
        len: usize,
    },
    /// The type code is not one of [`msg_type`].
    UnknownType {
        /// The type code received.
        type_code: u8,
        /// The frame's sequence number (for the `NACK`).
        seq: u16,
    },
    /// The payload length is not the one of its type ([`payload_len`]).
    BadLength {
        /// The type code received.
        type_code: u8,
        /// The frame's sequence number (for the `NACK`).
        seq: u16,
        /// Payload length of this type, bytes.
        expected: usize,
        /// Payload length received, bytes.
        got: usize,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::TooShort { len } => write!(f, "frame body of {len} bytes has no header"),
            DecodeError::UnknownType { type_code, .. } => {
                write!(f, "unknown message type 0x{type_code:02X}")
            }
            DecodeError::BadLength {
                type_code,
                expected,
                got,
                ..
            } => write!(
                f,
                "message type 0x{type_code:02X} needs a {expected}-byte payload, got {got}"
            ),
        }
    }
}

/// A sequence-numbered message: one frame body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// The sender's sequence number: per link and direction, u16 wrapping, restarting at 0
    /// with each session ([`SeqTracker`]).
    pub seq: u16,
    /// The message; its type code is [`Message::type_code`].
    pub msg: Message,
}

impl Packet {
    /// The frame body: type, seq, payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer(Vec::with_capacity(40));
        w.u8(self.msg.type_code());
        w.u16(self.seq);
        match &self.msg {
            Message::Hello {
                version_major,
                version_minor,
                watchdog_ms,
                session_id,
            } => {
                w.u8(*version_major);
                w.u8(*version_minor);
                w.u16(*watchdog_ms);
                w.u32(*session_id);
            }
            Message::HostHeartbeat { flags } => w.u8(*flags),
            Message::ThrustCmd { thrust_n } => w.f32s(thrust_n),
            Message::ServoCmd { angle_rad } => w.f32s(angle_rad),
            Message::HelloAck(a) => {
                w.u8(a.version_major);
                w.u8(a.version_minor);
                w.u8(a.link_role);
                w.u8(a.capabilities);
                w.u16(a.robot_id);
                w.u16(a.watchdog_ms);
                w.u32(a.session_id);
                w.u32(a.firmware_version);
                w.f32(a.max_thrust_n);
                w.f32(a.azimuth_limit_rad);
                w.f32(a.elevation_limit_rad);
                w.u64(a.device_time_us);
            }
            Message::DeviceHeartbeat(h) => {
                w.u64(h.device_time_us);
                w.u8(h.flags);
                w.u8(0);
                w.u16(h.watchdog_trips);
                w.u32(h.rx_crc_errors);
                w.u32(h.nacks_sent);
            }
            Message::Ack {
                acked_type,
                acked_seq,
            } => {
                w.u8(*acked_type);
                w.u16(*acked_seq);
            }
            Message::Nack {
                acked_type,
                acked_seq,
                reason,
            } => {
                w.u8(*acked_type);
                w.u16(*acked_seq);
                w.u8(*reason);
            }
            Message::Imu(s) => {
                w.u64(s.device_time_us);
                w.f32s(&s.orientation_wxyz);
                w.f32s(&s.angular_rate_in_body_rad_s);
                w.f32s(&s.linear_accel_in_body_m_s2);
                w.f32s(&s.position_in_world_m);
                w.f32s(&s.position_cov_m2);
                w.f32(s.depth_m);
                w.f32(s.quality);
            }
            Message::Obstacle(o) => {
                w.u64(o.device_time_us);
                w.u32(o.obstacle_id as u32);
                w.f32s(&o.position_in_world_m);
                w.f32(o.radius_m);
            }
            Message::Feedback(m) => {
                w.u64(m.device_time_us);
                w.f32s(&m.thrust_n);
                w.f32s(&m.current_a);
            }
            Message::ErrorReport {
                device_time_us,
                code,
                detail,
            } => {
                w.u64(*device_time_us);
                w.u16(*code);
                w.u16(*detail);
            }
        }
        w.0
    }

    /// Parses a CRC-checked frame body. Values are not range-checked here.
    pub fn decode(body: &[u8]) -> Result<Self, DecodeError> {
        let (&type_code, rest) = body
            .split_first()
            .ok_or(DecodeError::TooShort { len: body.len() })?;
        let (seq_bytes, payload) = rest
            .split_first_chunk::<2>()
            .ok_or(DecodeError::TooShort { len: body.len() })?;
        let seq = u16::from_le_bytes(*seq_bytes);
        let expected = payload_len(type_code).ok_or(DecodeError::UnknownType { type_code, seq })?;
        if payload.len() != expected {
            return Err(DecodeError::BadLength {
                type_code,
                seq,
                expected,
                got: payload.len(),
            });
        }
        let mut r = Reader(payload);
        use msg_type::*;
        let msg = match type_code {
            HELLO => Message::Hello {
                version_major: r.u8(),
                version_minor: r.u8(),
                watchdog_ms: r.u16(),
                session_id: r.u32(),
            },
            HOST_HEARTBEAT => Message::HostHeartbeat { flags: r.u8() },
            THRUST_CMD => Message::ThrustCmd { thrust_n: r.f32s() },
            SERVO_CMD => Message::ServoCmd {
                angle_rad: r.f32s(),
            },
            HELLO_ACK => Message::HelloAck(HelloAck {
                version_major: r.u8(),
                version_minor: r.u8(),
                link_role: r.u8(),
                capabilities: r.u8(),
                robot_id: r.u16(),
                watchdog_ms: r.u16(),
                session_id: r.u32(),
                firmware_version: r.u32(),
                max_thrust_n: r.f32(),
                azimuth_limit_rad: r.f32(),
                elevation_limit_rad: r.f32(),
                device_time_us: r.u64(),
            }),
            DEVICE_HEARTBEAT => {
                let device_time_us = r.u64();
                let flags = r.u8();
                let _reserved = r.u8();
                Message::DeviceHeartbeat(DeviceHeartbeat {
                    device_time_us,
                    flags,
                    watchdog_trips: r.u16(),
                    rx_crc_errors: r.u32(),
                    nacks_sent: r.u32(),
                })
            }
            ACK => Message::Ack {
                acked_type: r.u8(),
                acked_seq: r.u16(),
            },
            NACK => Message::Nack {
                acked_type: r.u8(),
                acked_seq: r.u16(),
                reason: r.u8(),
            },
            IMU_SAMPLE => Message::Imu(ImuSampleMsg {
                device_time_us: r.u64(),
                orientation_wxyz: r.f32s(),
                angular_rate_in_body_rad_s: r.f32s(),
                linear_accel_in_body_m_s2: r.f32s(),
                position_in_world_m: r.f32s(),
                position_cov_m2: r.f32s(),
                depth_m: r.f32(),
                quality: r.f32(),
            }),
            OBSTACLE => Message::Obstacle(ObstacleMsg {
                device_time_us: r.u64(),
                obstacle_id: r.u32() as i32,
                position_in_world_m: r.f32s(),
                radius_m: r.f32(),
            }),
            THRUSTER_FEEDBACK => Message::Feedback(FeedbackMsg {
                device_time_us: r.u64(),
                thrust_n: r.f32s(),
                current_a: r.f32s(),
            }),
            ERROR_REPORT => Message::ErrorReport {
                device_time_us: r.u64(),
                code: r.u16(),
                detail: r.u16(),
            },
            _ => return Err(DecodeError::UnknownType { type_code, seq }),
        };
        Ok(Packet { seq, msg })
    }
}

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.f32(*x);
        }
    }
}

/// Reads fields in order; the caller has checked the exact length, and a short read
/// yields zeros rather than a panic.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        match self.0.split_first_chunk::<N>() {
            Some((head, rest)) => {
                self.0 = rest;
                *head
            }
            None => [0; N],
        }
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f32s<const N: usize>(&mut self) -> [f32; N] {
        std::array::from_fn(|_| self.f32())
    }
}

pub use crate::seq::{SeqCheck, SeqTracker};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_has_its_length() {
        let msgs = [
            Message::Hello {
                version_major: 1,
                version_minor: 0,
                watchdog_ms: 300,
                session_id: 9,
            },
            Message::HostHeartbeat { flags: 1 },
            Message::ThrustCmd { thrust_n: [1.0; 4] },
            Message::ServoCmd {
                angle_rad: [0.5; 8],
            },
            Message::Ack {
                acked_type: 0x10,
                acked_seq: 3,
            },
            Message::Nack {
                acked_type: 0x10,
                acked_seq: 3,
                reason: 2,
            },
            Message::ErrorReport {
                device_time_us: 5,
                code: 1,
                detail: 300,
            },
        ];
        for msg in msgs {
            let p = Packet { seq: 0xBEEF, msg };
            let body = p.encode();
            assert_eq!(
                body.len(),
                3 + payload_len(msg.type_code()).unwrap(),
                "{msg:?}"
            );
            assert_eq!(Packet::decode(&body), Ok(p));
            let mut longer = body.clone();
            longer.push(0);
            assert!(matches!(
                Packet::decode(&longer),
                Err(DecodeError::BadLength { .. })
            ));
            assert!(matches!(
                Packet::decode(&body[..body.len() - 1]),
                Err(DecodeError::BadLength { .. })
            ));
        }
    }

    #[test]
    fn unknown_and_short_bodies() {
        assert_eq!(
            Packet::decode(&[0x55, 1, 0]),
            Err(DecodeError::UnknownType {
                type_code: 0x55,
                seq: 1
            })
        );
        assert_eq!(
            Packet::decode(&[0x10, 1]),
            Err(DecodeError::TooShort { len: 2 })
        );
        assert_eq!(Packet::decode(&[]), Err(DecodeError::TooShort { len: 0 }));
    }
}
