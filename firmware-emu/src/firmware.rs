//! The robot side of the protocol: what an onboard controller's firmware does, as a pure
//! state machine over bytes and an injected clock. The firmware emulator
//! ([`crate::emulator`], `shoal firmware-emu`) runs it on a pseudo-terminal; a firmware
//! engineer can read it as the reference behaviour.
//!
//! - Heartbeat every `heartbeat_period_us`, session or not (so a host at the wrong baud
//!   sees bytes, and a host at the right one sees the robot).
//! - `HELLO` opens a session (thrust zeroed, sequence numbers restarted) and is answered by
//!   `HELLO_ACK`, also when the major version differs (the host then refuses cleanly).
//! - A command is applied only if its frame passed the CRC, has the exact length, came in
//!   a session, and every value is finite and within the limits; it is then `ACK`ed,
//!   otherwise `NACK`ed with the reason (CRC failures cannot be answered: the sender is
//!   unknown; they are counted and reported in the heartbeat).
//! - **Watchdog**: once a session is open, no valid thrust command for `watchdog_ms` →
//!   thrust zeroed, `ERROR_REPORT(WATCHDOG)`, flag in the heartbeat, until the next valid
//!   thrust command.
//! - In a session: every new IMU sample (with depth) and obstacle report is sent, and
//!   thruster feedback every `feedback_period_us`.

use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use hal::thrusters::ThrusterMeasurement;
use serial_protocol::frame::{encode_frame, FrameDecoder};
use serial_protocol::protocol::{
    capability, device_flags, error_code, link_role, nack_reason, DeviceHeartbeat, FeedbackMsg,
    HelloAck, ImuSampleMsg, Message, ObstacleMsg, Packet, SeqCheck, SeqTracker, VERSION_MAJOR,
    VERSION_MINOR,
};

/// The robot's own devices, as the firmware sees them. Commands reaching these methods
/// have passed every check.
pub trait Onboard: Send {
    /// Sets the four thrusts, N along each thruster's axis (negative = reverse), each within
    /// ±`max_thrust_n`. Also called with zeros when a session opens and when the watchdog
    /// trips (controller port).
    fn apply_thrust(&mut self, thrust_n: [f64; 4]);
    /// Sets the eight servo angles, rad: index `2k` is thruster `k`'s azimuth, `2k+1` its
    /// elevation, each within its limit.
    fn apply_servos(&mut self, angle_rad: [f64; 8]);
    /// The newest IMU sample at or before `now_us` not returned before.
    fn read_imu(&mut self, now_us: i64) -> Option<ImuReading>;
    /// Obstacle reports sensed at or before `now_us` not returned before.
    fn poll_obstacles(&mut self, now_us: i64) -> Vec<ObstacleReading>;
    /// Depth below the surface, m (positive down), sent with each IMU sample; `None` (the
    /// default: no depth sensor) is sent as NaN.
    fn read_depth_m(&mut self) -> Option<f64> {
        None
    }
    /// Measured thrust and motor current, sent every `feedback_period_us` in a session;
    /// `None` (the default) sends nothing.
    fn read_feedback(&mut self) -> Option<ThrusterMeasurement> {
        None
    }
    /// Lets a simulated robot advance its physics to `now_us`.
    fn advance_to(&mut self, now_us: i64) {
        let _ = now_us;
    }
}

/// What the firmware announces and enforces.
#[derive(Debug, Clone, PartialEq)]
pub struct FirmwareConfig {
    /// Robot id announced in `HELLO_ACK`.
    pub robot_id: u16,
    /// [`link_role`] of this port.
    pub link_role: u8,
    /// [`capability`] bits.
    pub capabilities: u8,
    /// Protocol major version announced; a `HELLO` of another major is answered but opens no
    /// session.
    pub version_major: u8,
    /// Protocol minor version announced (additions a host may ignore).
    pub version_minor: u8,
    /// Free-form firmware version announced in `HELLO_ACK` (reference: `0x0001_0000`).
    pub firmware_version: u32,
    /// Largest accepted |thrust|, N; a command beyond it is NACKed `OUT_OF_RANGE`, never
    /// clamped.
    pub max_thrust_n: f32,
    /// Largest accepted |azimuth| (even servo indices), rad.
    pub azimuth_limit_rad: f32,
    /// Largest accepted |elevation| (odd servo indices), rad.
    pub elevation_limit_rad: f32,
    /// Watchdog when the host asks for 0 ms. Default 300 ms.
    pub default_watchdog_ms: u16,
    /// Time between `DEVICE_HEARTBEAT`s, µs, sent with or without a session.
    pub heartbeat_period_us: i64,
    /// Time between `THRUSTER_FEEDBACK` frames in a session, µs.
    pub feedback_period_us: i64,
}

impl FirmwareConfig {
    /// A controller port with every capability and the default SUR limits
    /// (±4 N, ±90° servos).
    pub fn controller(robot_id: u16) -> Self {
        Self {
            robot_id,
            link_role: link_role::CONTROLLER,
            capabilities: capability::IMU
                | capability::DEPTH
                | capability::THRUSTER_FEEDBACK
                | capability::OBSTACLES,
            version_major: VERSION_MAJOR,
            version_minor: VERSION_MINOR,
            firmware_version: 0x0001_0000,
            max_thrust_n: 4.0,
            azimuth_limit_rad: std::f32::consts::FRAC_PI_2,
            elevation_limit_rad: std::f32::consts::FRAC_PI_2,
            default_watchdog_ms: 300,
            heartbeat_period_us: 100_000,
            feedback_period_us: 100_000,
        }
    }

    /// An obstacle-only port (the Bluetooth link).
    pub fn obstacle_link(robot_id: u16) -> Self {
        Self {
            link_role: link_role::OBSTACLES,
            capabilities: capability::OBSTACLES,
            ..Self::controller(robot_id)
        }
    }
}

/// What the firmware has counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirmwareStats {
    /// Frames received that passed COBS, length and CRC checks.
    pub frames_ok: u64,
    /// Frames received whose CRC did not match (unanswerable; reported in the heartbeat).
    pub crc_errors: u64,
    /// Received segments that were not valid COBS, too short or too long.
    pub framing_errors: u64,
    /// CRC-valid frames that could not be used: unknown type, wrong length, or a
    /// robot → host type.
    pub malformed: u64,
    /// Frames dropped in a session because their `seq` was a repeat.
    pub duplicates: u64,
    /// `ACK`s sent.
    pub acks_sent: u64,
    /// `NACK`s sent.
    pub nacks_sent: u64,
    /// Valid `THRUST_CMD`s applied (the zeroing at session open and by the watchdog is not
    /// counted).
    pub thrust_applied: u64,
    /// Valid `SERVO_CMD`s applied.
    pub servos_applied: u64,
    /// Times the watchdog zeroed the thrust.
    pub watchdog_trips: u64,
    /// Sessions opened: every `HELLO` of the same major version, restarts included.
    pub sessions: u64,
    /// `IMU_SAMPLE` frames sent.
    pub imu_sent: u64,
    /// `OBSTACLE` frames sent.
    pub obstacles_sent: u64,
    /// Frames of any type queued for sending ([`Firmware::take_output`]); the emulator can
    /// still lose some to a full TX buffer or an unplug.
    pub frames_sent: u64,
}

/// The firmware state machine of one port. See the module docs.
///
/// ```
/// use firmware_emu::firmware::{Firmware, FirmwareConfig, Onboard};
/// use hal::{imu::ImuReading, obstacles::ObstacleReading};
/// use serial_protocol::frame::{encode_frame, FrameDecoder};
/// use serial_protocol::protocol::{error_code, Message, Packet, VERSION_MAJOR};
///
/// #[derive(Default)]
/// struct Plant {
///     thrust_n: [f64; 4],
/// }
/// impl Onboard for Plant {
///     fn apply_thrust(&mut self, thrust_n: [f64; 4]) {
///         self.thrust_n = thrust_n;
///     }
///     fn apply_servos(&mut self, _angle_rad: [f64; 8]) {}
///     fn read_imu(&mut self, _now_us: i64) -> Option<ImuReading> {
///         None
///     }
///     fn poll_obstacles(&mut self, _now_us: i64) -> Vec<ObstacleReading> {
///         Vec::new()
///     }
/// }
/// let frame = |seq, msg| {
///     let mut bytes = Vec::new();
///     encode_frame(&Packet { seq, msg }.encode(), &mut bytes).unwrap();
///     bytes
/// };
///
/// let mut fw = Firmware::new(FirmwareConfig::controller(3));
/// let mut plant = Plant::default();
/// let hello = Message::Hello {
///     version_major: VERSION_MAJOR,
///     version_minor: 0,
///     watchdog_ms: 300,
///     session_id: 42,
/// };
/// fw.on_bytes(&frame(0, hello), 0, &mut plant);
/// assert!(fw.in_session());
/// let thrust = Message::ThrustCmd { thrust_n: [1.0, 1.0, 0.0, 0.0] };
/// fw.on_bytes(&frame(1, thrust), 10_000, &mut plant);
/// assert_eq!(plant.thrust_n, [1.0, 1.0, 0.0, 0.0]);
///
/// // No thrust command for more than 300 ms: the watchdog zeroes the thrust.
/// fw.tick(400_000, &mut plant, &[]);
/// assert!(fw.watchdog_tripped());
/// assert_eq!(plant.thrust_n, [0.0; 4]);
///
/// let mut decoder = FrameDecoder::new();
/// let mut bodies = Vec::new();
/// for f in fw.take_output() {
///     decoder.push(&f, &mut bodies);
/// }
/// let sent: Vec<Message> = bodies.iter().map(|b| Packet::decode(b).unwrap().msg).collect();
/// assert!(matches!(sent[0], Message::HelloAck(ack) if ack.session_id == 42));
/// assert!(matches!(sent[1], Message::Ack { acked_seq: 1, .. }));
/// assert!(matches!(
///     sent[2],
///     Message::ErrorReport { code: error_code::WATCHDOG, detail: 390, .. } // ms since the command
/// ));
/// assert!(matches!(sent[3], Message::DeviceHeartbeat(_)));
/// ```
#[derive(Debug, Clone)]
pub struct Firmware {
    cfg: FirmwareConfig,
    decoder: FrameDecoder,
    rx_seq: SeqTracker,
    tx_seq: u16,
    session: Option<u32>,
    watchdog_us: i64,
    last_thrust_cmd_us: Option<i64>,
    watchdog_tripped: bool,
    next_heartbeat_us: i64,
    next_feedback_us: i64,
    stats: FirmwareStats,
    frames: Vec<Vec<u8>>,
    out: Vec<Vec<u8>>,
}

impl Firmware {
    /// A port with no session yet and the watchdog at `cfg.default_watchdog_ms`; its first
    /// [`Self::tick`] sends a heartbeat.
    pub fn new(cfg: FirmwareConfig) -> Self {
        let watchdog_us = i64::from(cfg.default_watchdog_ms) * 1000;
        Self {
            cfg,
            decoder: FrameDecoder::new(),
            rx_seq: SeqTracker::default(),
            tx_seq: 0,
            session: None,
            watchdog_us,
            last_thrust_cmd_us: None,
            watchdog_tripped: false,
            next_heartbeat_us: i64::MIN,
            next_feedback_us: i64::MIN,
            stats: FirmwareStats::default(),
            frames: Vec::new(),
            out: Vec::new(),
        }
    }

    /// What this port announces and enforces.
    pub fn config(&self) -> &FirmwareConfig {
        &self.cfg
    }

    /// Counters since [`Self::new`] (not reset by a new session).
    pub fn stats(&self) -> FirmwareStats {
        let d = self.decoder.stats();
        FirmwareStats {
            frames_ok: d.frames_ok,
            crc_errors: d.crc_errors,
            framing_errors: d.framing_errors,
            ..self.stats
        }
    }

    /// True while the watchdog holds the thrusters at zero.
    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog_tripped
    }

    /// True once a compatible `HELLO` has opened a session. A session never closes; a new
    /// `HELLO` restarts it.
    pub fn in_session(&self) -> bool {
        self.session.is_some()
    }

    /// Bytes received from the host at `now_us`.
    pub fn on_bytes(&mut self, bytes: &[u8], now_us: i64, onboard: &mut dyn Onboard) {
        let mut frames = std::mem::take(&mut self.frames);
        frames.clear();
        self.decoder.push(bytes, &mut frames);
        for body in &frames {
            self.on_frame(body, now_us, onboard);
        }
        self.frames = frames;
    }

    /// Periodic work at `now_us`: watchdog, heartbeat, sensor streams. `obstacles` are the
    /// reports this port should carry (the caller polls the feed once for all ports).
    pub fn tick(&mut self, now_us: i64, onboard: &mut dyn Onboard, obstacles: &[ObstacleReading]) {
        let controller = self.cfg.link_role == link_role::CONTROLLER;
        if controller && self.session.is_some() && !self.watchdog_tripped {
            if let Some(last) = self.last_thrust_cmd_us {
                if now_us - last > self.watchdog_us {
                    onboard.apply_thrust([0.0; 4]);
                    self.watchdog_tripped = true;
                    self.stats.watchdog_trips += 1;
                    let ms = u16::try_from((now_us - last) / 1000).unwrap_or(u16::MAX);
                    self.send(Message::ErrorReport {
                        device_time_us: device_time(now_us),
                        code: error_code::WATCHDOG,
                        detail: ms,
                    });
                }
            }
        }
        if now_us >= self.next_heartbeat_us {
            let mut flags = 0;
            if self.session.is_some() {
                flags |= device_flags::SESSION;
            }
            if self.watchdog_tripped {
                flags |= device_flags::WATCHDOG_TRIPPED;
            }
            let s = self.stats();
            self.send(Message::DeviceHeartbeat(DeviceHeartbeat {
                device_time_us: device_time(now_us),
                flags,
                watchdog_trips: u16::try_from(s.watchdog_trips).unwrap_or(u16::MAX),
                rx_crc_errors: u32::try_from(s.crc_errors).unwrap_or(u32::MAX),
                nacks_sent: u32::try_from(s.nacks_sent).unwrap_or(u32::MAX),
            }));
            self.next_heartbeat_us = now_us + self.cfg.heartbeat_period_us;
        }
        if self.session.is_none() {
            return;
        }
        if controller && self.cfg.capabilities & capability::IMU != 0 {
            if let Some(r) = onboard.read_imu(now_us) {
                let depth = if self.cfg.capabilities & capability::DEPTH != 0 {
                    onboard.read_depth_m().map_or(f32::NAN, |d| d as f32)
                } else {
                    f32::NAN
                };
                self.send(Message::Imu(imu_msg(&r, depth)));
                self.stats.imu_sent += 1;
            }
        }
        if controller
            && self.cfg.capabilities & capability::THRUSTER_FEEDBACK != 0
            && now_us >= self.next_feedback_us
        {
            if let Some(f) = onboard.read_feedback() {
                self.send(Message::Feedback(FeedbackMsg {
                    device_time_us: device_time(f.utime),
                    thrust_n: f.thrust_n.map(|x| x as f32),
                    current_a: f.current_a.map(|x| x as f32),
                }));
            }
            self.next_feedback_us = now_us + self.cfg.feedback_period_us;
        }
        if self.cfg.capabilities & capability::OBSTACLES != 0 {
            for o in obstacles {
                self.send(Message::Obstacle(ObstacleMsg {
                    device_time_us: device_time(o.utime),
                    obstacle_id: o.obstacle_id,
                    position_in_world_m: [
                        o.position_in_world_m.x as f32,
                        o.position_in_world_m.y as f32,
                    ],
                    radius_m: o.radius_m as f32,
                }));
                self.stats.obstacles_sent += 1;
            }
        }
    }

    /// Encoded frames waiting to be sent, oldest first.
    pub fn take_output(&mut self) -> Vec<Vec<u8>> {
        std::mem::take(&mut self.out)
    }

    /// The next time [`Self::tick`] has periodic work (heartbeat or watchdog).
    pub fn next_deadline_us(&self) -> i64 {
        let mut t = self.next_heartbeat_us;
        if let (Some(last), false) = (self.last_thrust_cmd_us, self.watchdog_tripped) {
            if self.session.is_some() {
                t = t.min(last + self.watchdog_us + 1);
            }
        }
        t
    }

    fn send(&mut self, msg: Message) {
        let seq = self.tx_seq;
        self.tx_seq = self.tx_seq.wrapping_add(1);
        let mut bytes = Vec::with_capacity(100);
        if encode_frame(&Packet { seq, msg }.encode(), &mut bytes).is_ok() {
            self.out.push(bytes);
            self.stats.frames_sent += 1;
        }
    }

    fn answer(&mut self, acked_type: u8, acked_seq: u16, nack: Option<u8>) {
        match nack {
            None => {
                self.stats.acks_sent += 1;
                self.send(Message::Ack {
                    acked_type,
                    acked_seq,
                });
            }
            Some(reason) => {
                self.stats.nacks_sent += 1;
                self.send(Message::Nack {
                    acked_type,
                    acked_seq,
                    reason,
                });
            }
        }
    }

    fn on_frame(&mut self, body: &[u8], now_us: i64, onboard: &mut dyn Onboard) {
        let packet = match Packet::decode(body) {
            Ok(p) => p,
            Err(e) => {
                self.stats.malformed += 1;
                if let serial_protocol::protocol::DecodeError::UnknownType { type_code, seq }
                | serial_protocol::protocol::DecodeError::BadLength {
                    type_code, seq, ..
                } = e
                {
                    let reason = if matches!(
                        e,
                        serial_protocol::protocol::DecodeError::UnknownType { .. }
                    ) {
                        nack_reason::UNKNOWN_TYPE
                    } else {
                        nack_reason::MALFORMED
                    };
                    self.answer(type_code, seq, Some(reason));
                }
                return;
            }
        };
        if let Message::Hello {
            version_major,
            watchdog_ms,
            session_id,
            ..
        } = packet.msg
        {
            self.on_hello(
                version_major,
                watchdog_ms,
                session_id,
                packet.seq,
                now_us,
                onboard,
            );
            return;
        }
        if self.session.is_some() {
            match self.rx_seq.observe(packet.seq) {
                SeqCheck::Repeat => {
                    self.stats.duplicates += 1;
                    return;
                }
                SeqCheck::New { .. } => {}
            }
        }
        let type_code = packet.msg.type_code();
        let controller = self.cfg.link_role == link_role::CONTROLLER;
        match packet.msg {
            Message::HostHeartbeat { .. } => {}
            Message::ThrustCmd { thrust_n } => {
                let verdict = if !controller {
                    Some(nack_reason::UNKNOWN_TYPE)
                } else if self.session.is_none() {
                    Some(nack_reason::NO_SESSION)
                } else if !thrust_n.iter().all(|t| t.is_finite()) {
                    Some(nack_reason::NON_FINITE)
                } else if !thrust_n.iter().all(|t| t.abs() <= self.cfg.max_thrust_n) {
                    Some(nack_reason::OUT_OF_RANGE)
                } else {
                    None
                };
                if verdict.is_none() {
                    onboard.apply_thrust(thrust_n.map(f64::from));
                    self.stats.thrust_applied += 1;
                    self.last_thrust_cmd_us = Some(now_us);
                    self.watchdog_tripped = false;
                }
                self.answer(type_code, packet.seq, verdict);
            }
            Message::ServoCmd { angle_rad } => {
                let within = angle_rad.iter().enumerate().all(|(i, a)| {
                    let lim = if i % 2 == 0 {
                        self.cfg.azimuth_limit_rad
                    } else {
                        self.cfg.elevation_limit_rad
                    };
                    a.abs() <= lim
                });
                let verdict = if !controller {
                    Some(nack_reason::UNKNOWN_TYPE)
                } else if self.session.is_none() {
                    Some(nack_reason::NO_SESSION)
                } else if !angle_rad.iter().all(|a| a.is_finite()) {
                    Some(nack_reason::NON_FINITE)
                } else if !within {
                    Some(nack_reason::OUT_OF_RANGE)
                } else {
                    None
                };
                if verdict.is_none() {
                    onboard.apply_servos(angle_rad.map(f64::from));
                    self.stats.servos_applied += 1;
                }
                self.answer(type_code, packet.seq, verdict);
            }
            _ => {
                // A robot → host type arriving here: an echo or a confused peer.
                self.stats.malformed += 1;
                self.answer(type_code, packet.seq, Some(nack_reason::UNKNOWN_TYPE));
            }
        }
    }

    fn on_hello(
        &mut self,
        version_major: u8,
        watchdog_ms: u16,
        session_id: u32,
        seq: u16,
        now_us: i64,
        onboard: &mut dyn Onboard,
    ) {
        let compatible = version_major == self.cfg.version_major;
        if compatible {
            self.session = Some(session_id);
            self.stats.sessions += 1;
            let ms = if watchdog_ms == 0 {
                self.cfg.default_watchdog_ms
            } else {
                watchdog_ms.clamp(50, 5000)
            };
            self.watchdog_us = i64::from(ms) * 1000;
            self.rx_seq.reset();
            self.rx_seq.observe(seq);
            self.tx_seq = 0;
            self.out.clear();
            self.last_thrust_cmd_us = None;
            self.watchdog_tripped = false;
            if self.cfg.link_role == link_role::CONTROLLER {
                onboard.apply_thrust([0.0; 4]);
            }
        }
        let ack = HelloAck {
            version_major: self.cfg.version_major,
            version_minor: self.cfg.version_minor,
            link_role: self.cfg.link_role,
            capabilities: self.cfg.capabilities,
            robot_id: self.cfg.robot_id,
            watchdog_ms: u16::try_from(self.watchdog_us / 1000).unwrap_or(u16::MAX),
            session_id,
            firmware_version: self.cfg.firmware_version,
            max_thrust_n: self.cfg.max_thrust_n,
            azimuth_limit_rad: self.cfg.azimuth_limit_rad,
            elevation_limit_rad: self.cfg.elevation_limit_rad,
            device_time_us: device_time(now_us),
        };
        self.send(Message::HelloAck(ack));
    }
}

fn device_time(us: i64) -> u64 {
    u64::try_from(us).unwrap_or(0)
}

fn imu_msg(r: &ImuReading, depth_m: f32) -> ImuSampleMsg {
    let q = r.orientation_body_to_world.quaternion();
    let v3 = |v: &nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    let c = &r.position_cov_m2;
    ImuSampleMsg {
        device_time_us: device_time(r.utime),
        orientation_wxyz: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        angular_rate_in_body_rad_s: v3(&r.angular_rate_in_body_rad_s),
        linear_accel_in_body_m_s2: v3(&r.linear_accel_in_body_m_s2),
        position_in_world_m: v3(&r.position_in_world_m),
        position_cov_m2: [
            c[(0, 0)] as f32,
            c[(0, 1)] as f32,
            c[(0, 2)] as f32,
            c[(1, 1)] as f32,
            c[(1, 2)] as f32,
            c[(2, 2)] as f32,
        ],
        depth_m,
        quality: r.quality,
    }
}
