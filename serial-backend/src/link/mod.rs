//! One host-side link: port I/O, version handshake, liveness, reconnect with backoff, counters.
//!
//! The link never reads a clock: every call takes the time (`now`, µs) from its caller —
//! the driver's step time once running, an injected [`bus::Clock`] during the blocking
//! handshake at open. States:
//!
//! - **Handshaking**: `HELLO` every `hello_period_us` until a `HELLO_ACK` of the same
//!   session arrives (→ Up) or `handshake_timeout_us` passes (→ Closed, with the reason:
//!   no bytes at all, bytes but no valid frame (wrong baud), version mismatch).
//! - **Up**: commands are sent; a host heartbeat every `heartbeat_period_us`. No valid frame
//!   for `link_timeout_us` → `timeouts += 1`, zero thrust is sent (best effort) and the
//!   link re-handshakes on the same port. A read/write error or end of file (unplugged) →
//!   the port is closed.
//! - **Closed**: the port is reopened at `now >= next_attempt`; failed attempts back off
//!   exponentially from `backoff_initial_us` to `backoff_max_us`. Every return to Up after a
//!   loss counts one `reconnects`, and the first frame sent is zero thrust.

use crate::clock_map::ClockMap;
use serial_protocol::frame::{encode_frame, FrameDecoder};
use serial_protocol::port::SerialPort;
use serial_protocol::protocol::{
    nack_reason, DeviceHeartbeat, HelloAck, Message, Packet, SeqCheck, SeqTracker, VERSION_MAJOR,
    VERSION_MINOR,
};
use serial_protocol::{SerialError, SerialResult};
mod config;
mod stats;

pub use config::{LinkConfig, Role};
pub use stats::LinkStats;

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A data message from the robot, stamped in host time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inbound {
    /// The robot's `device_time_us` mapped to host time, µs ([`ClockMap`]).
    pub host_utime: i64,
    /// A `Message::Imu`, `Message::Obstacle` or `Message::Feedback` received while Up; other
    /// messages are handled by the link.
    pub msg: Message,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Handshaking {
        since: i64,
        next_hello: i64,
        session: u32,
    },
    Up,
    Closed {
        next_attempt: i64,
    },
}

/// One host-side link. See the module docs.
#[derive(Debug)]
pub struct Link {
    path: PathBuf,
    baud: u32,
    role: Role,
    cfg: LinkConfig,
    port: Option<SerialPort>,
    state: State,
    decoder: FrameDecoder,
    rx_seq: SeqTracker,
    tx_seq: u16,
    tx_queue: VecDeque<Vec<u8>>,
    tx_head_done: usize,
    pending_acks: VecDeque<(u8, u16, i64)>,
    last_rx_utime: i64,
    next_heartbeat_utime: i64,
    backoff_us: i64,
    sessions: u32,
    device: Option<HelloAck>,
    heartbeat: Option<DeviceHeartbeat>,
    clock: ClockMap,
    stats: LinkStats,
    rebase: bool,
    ever_up: bool,
    down_reason: String,
    handshake_bytes: u64,
    handshake_frames: u64,
    handshake_echoes: u64,
    handshake_error: Option<SerialError>,
    rx_buf: Vec<u8>,
    frames: Vec<Vec<u8>>,
}

impl Link {
    /// Opens `path` and completes the handshake, waiting on the port with OS timeouts and
    /// measuring the time with `clock`. Fails with the classified reason.
    pub fn connect(
        path: &Path,
        baud: u32,
        role: Role,
        cfg: LinkConfig,
        clock: &dyn bus::Clock,
    ) -> SerialResult<Self> {
        let port = SerialPort::open(path, baud)?;
        let start = clock.now_utime();
        let mut link = Self::new(path, baud, role, cfg, Some(port), start);
        let mut inbox = Vec::new();
        loop {
            let now = clock.now_utime();
            link.service(now, &mut inbox)?;
            if link.is_up() {
                link.rebase = true;
                return Ok(link);
            }
            if let Some(port) = &link.port {
                port.wait_readable(Duration::from_millis(10))?;
            } else {
                return Err(link.handshake_failure(now - start));
            }
        }
    }

    fn new(
        path: &Path,
        baud: u32,
        role: Role,
        cfg: LinkConfig,
        port: Option<SerialPort>,
        now: i64,
    ) -> Self {
        let backoff_us = cfg.backoff_initial_us;
        let mut link = Self {
            path: path.to_path_buf(),
            baud,
            role,
            cfg,
            port: None,
            state: State::Closed { next_attempt: now },
            decoder: FrameDecoder::new(),
            rx_seq: SeqTracker::default(),
            tx_seq: 0,
            tx_queue: VecDeque::new(),
            tx_head_done: 0,
            pending_acks: VecDeque::new(),
            last_rx_utime: now,
            next_heartbeat_utime: now,
            backoff_us,
            sessions: 0,
            device: None,
            heartbeat: None,
            clock: ClockMap::default(),
            stats: LinkStats::default(),
            rebase: false,
            ever_up: false,
            down_reason: "not connected yet".into(),
            handshake_bytes: 0,
            handshake_frames: 0,
            handshake_echoes: 0,
            handshake_error: None,
            rx_buf: Vec::with_capacity(4096),
            frames: Vec::new(),
        };
        if let Some(p) = port {
            link.port = Some(p);
            link.start_handshake(now);
        }
        link
    }

    /// The device this link opens and reopens.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// True in the Up state: handshake done, no timeout or port error since.
    pub fn is_up(&self) -> bool {
        self.state == State::Up
    }
    /// What the robot said in the last handshake.
    pub fn device(&self) -> Option<&HelloAck> {
        self.device.as_ref()
    }
    /// The robot's last heartbeat.
    pub fn device_heartbeat(&self) -> Option<&DeviceHeartbeat> {
        self.heartbeat.as_ref()
    }
    /// Counters since the link was made (kept across reconnects).
    pub fn stats(&self) -> LinkStats {
        let d = self.decoder.stats();
        LinkStats {
            bytes_rx: d.bytes,
            frames_ok: d.frames_ok,
            crc_errors: d.crc_errors,
            framing_errors: d.framing_errors,
            resyncs: d.resyncs,
            ..self.stats
        }
    }
    /// Why the link is down (meaningless while up).
    pub fn down_reason(&self) -> &str {
        &self.down_reason
    }

    /// Runs the link at `now`: reconnects when due, reads and decodes what arrived (data
    /// messages go to `inbox`), runs the timers and flushes what is queued. Returns an error
    /// only when the link is lost or a reconnect attempt fails at this call.
    pub fn service(&mut self, now: i64, inbox: &mut Vec<Inbound>) -> SerialResult<()> {
        if std::mem::take(&mut self.rebase) {
            self.rebase_to(now);
        }
        if let State::Closed { next_attempt } = self.state {
            if now < next_attempt {
                return Ok(());
            }
            match SerialPort::open(&self.path, self.baud) {
                Ok(p) => {
                    self.port = Some(p);
                    self.start_handshake(now);
                }
                Err(e) => {
                    self.schedule_retry(now, e.to_string());
                    return Err(e);
                }
            }
        }
        self.read_and_dispatch(now, inbox)?;
        self.run_timers(now)?;
        self.flush(now)
    }

    /// Queues a command (thrust or servo) and writes it out now. Refused while not Up.
    pub fn send_command(&mut self, msg: Message, now: i64) -> SerialResult<()> {
        if !self.is_up() {
            return Err(SerialError::LinkDown {
                path: self.path.clone(),
                reason: self.down_reason.clone(),
            });
        }
        let seq = self.queue(msg)?;
        if self.pending_acks.len() >= 64 {
            self.pending_acks.pop_front();
        }
        self.pending_acks.push_back((msg.type_code(), seq, now));
        self.flush(now)
    }

    fn rebase_to(&mut self, now: i64) {
        self.last_rx_utime = now;
        self.next_heartbeat_utime = now;
        self.pending_acks.clear();
        self.clock.reset();
        self.state = match self.state {
            State::Handshaking { session, .. } => State::Handshaking {
                since: now,
                next_hello: now,
                session,
            },
            State::Up => State::Up,
            State::Closed { .. } => State::Closed { next_attempt: now },
        };
    }

    fn start_handshake(&mut self, now: i64) {
        self.sessions = self.sessions.wrapping_add(1);
        self.state = State::Handshaking {
            since: now,
            next_hello: now,
            session: self.sessions,
        };
        self.decoder.reset();
        self.handshake_bytes = 0;
        self.handshake_frames = 0;
        self.handshake_echoes = 0;
        self.handshake_error = None;
        self.tx_queue.clear();
        self.tx_head_done = 0;
        // A leading delimiter ends whatever partial frame the robot was receiving.
        self.tx_queue.push_back(vec![0]);
    }

    fn schedule_retry(&mut self, now: i64, reason: String) {
        self.port = None;
        self.down_reason = reason;
        self.state = State::Closed {
            next_attempt: now.saturating_add(self.backoff_us),
        };
        self.backoff_us = (self.backoff_us.saturating_mul(2)).min(self.cfg.backoff_max_us);
    }

    /// Leaves Up: zero thrust (best effort), then handshake again or close the port.
    fn lose(&mut self, now: i64, reason: String, close_port: bool) -> SerialError {
        tracing::warn!(path = %self.path.display(), %reason, "serial link lost");
        self.pending_acks.clear();
        self.down_reason = reason.clone();
        if close_port {
            self.stats.disconnects += 1;
            self.schedule_retry(now, reason.clone());
        } else {
            self.start_handshake(now);
            if self.role == Role::Controller {
                let _ = self.queue(Message::ThrustCmd { thrust_n: [0.0; 4] });
            }
            let _ = self.flush_quietly();
        }
        SerialError::LinkDown {
            path: self.path.clone(),
            reason,
        }
    }

    fn handshake_failure(&self, waited_us: i64) -> SerialError {
        if let Some(e) = &self.handshake_error {
            return clone_error(e);
        }
        let waited_ms = u64::try_from(waited_us / 1000).unwrap_or(0);
        if self.handshake_frames == 0 && self.handshake_echoes > 0 {
            return SerialError::Echo {
                path: self.path.clone(),
            };
        }
        if self.handshake_frames == 0 && self.handshake_bytes > 0 {
            SerialError::NoValidFrame {
                path: self.path.clone(),
                baud: self.baud,
                bytes: self.handshake_bytes,
                waited_ms,
            }
        } else {
            SerialError::HandshakeTimeout {
                path: self.path.clone(),
                baud: self.baud,
                waited_ms,
            }
        }
    }

    fn read_and_dispatch(&mut self, now: i64, inbox: &mut Vec<Inbound>) -> SerialResult<()> {
        let Some(port) = self.port.as_mut() else {
            return Ok(());
        };
        self.rx_buf.clear();
        if let Err(e) = port.read_available(&mut self.rx_buf) {
            let reason = e.to_string();
            return Err(self.lose(now, reason, true));
        }
        if matches!(self.state, State::Handshaking { .. }) {
            self.handshake_bytes += self.rx_buf.len() as u64;
        }
        let mut frames = std::mem::take(&mut self.frames);
        frames.clear();
        self.decoder.push(&self.rx_buf, &mut frames);
        let mut result = Ok(());
        for body in &frames {
            if let Err(e) = self.handle_frame(body, now, inbox) {
                result = Err(e);
                break;
            }
        }
        self.frames = frames;
        result
    }

    fn handle_frame(
        &mut self,
        body: &[u8],
        now: i64,
        inbox: &mut Vec<Inbound>,
    ) -> SerialResult<()> {
        let packet = match Packet::decode(body) {
            Ok(p) => p,
            Err(e) => {
                self.stats.malformed += 1;
                tracing::debug!(path = %self.path.display(), error = %e, "malformed frame");
                return Ok(());
            }
        };
        if packet.msg.type_code() < 0x80 {
            // A host message coming back: an echoing line, or a loopback plug.
            self.stats.malformed += 1;
            if let State::Handshaking { .. } = self.state {
                self.handshake_echoes += 1;
            }
            return Ok(());
        }
        self.last_rx_utime = now;
        if let State::Handshaking { .. } = self.state {
            self.handshake_frames += 1;
        }
        if let Message::HelloAck(ack) = packet.msg {
            return self.on_hello_ack(ack, packet.seq, now);
        }
        match self.rx_seq.observe(packet.seq) {
            SeqCheck::Repeat => {
                self.stats.duplicates += 1;
                return Ok(());
            }
            SeqCheck::New { lost } => self.stats.seq_lost += u64::from(lost),
        }
        match packet.msg {
            Message::DeviceHeartbeat(h) => {
                let prev = self.heartbeat.unwrap_or_default();
                if h.watchdog_trips > prev.watchdog_trips {
                    self.stats.device_watchdog_trips +=
                        u64::from(h.watchdog_trips - prev.watchdog_trips);
                }
                if h.rx_crc_errors > prev.rx_crc_errors {
                    self.stats.device_rx_crc_errors +=
                        u64::from(h.rx_crc_errors - prev.rx_crc_errors);
                }
                self.heartbeat = Some(h);
            }
            Message::Ack {
                acked_type,
                acked_seq,
            } => self.settle(acked_type, acked_seq),
            Message::Nack {
                acked_type,
                acked_seq,
                reason,
            } => {
                self.stats.nacks += 1;
                self.settle(acked_type, acked_seq);
                tracing::warn!(path = %self.path.display(), acked_type, acked_seq, reason = nack_reason::name(reason), "robot refused a frame");
            }
            Message::ErrorReport { code, detail, .. } => {
                self.stats.error_reports += 1;
                tracing::warn!(path = %self.path.display(), code, detail, "robot error report");
            }
            Message::Imu(s) if self.is_up() => {
                let host_utime = self.clock.map(s.device_time_us, now);
                inbox.push(Inbound {
                    host_utime,
                    msg: packet.msg,
                });
            }
            Message::Obstacle(o) if self.is_up() => {
                let host_utime = self.clock.map(o.device_time_us, now);
                inbox.push(Inbound {
                    host_utime,
                    msg: packet.msg,
                });
            }
            Message::Feedback(f) if self.is_up() => {
                let host_utime = self.clock.map(f.device_time_us, now);
                inbox.push(Inbound {
                    host_utime,
                    msg: packet.msg,
                });
            }
            _ => {}
        }
        Ok(())
    }

    fn on_hello_ack(&mut self, ack: HelloAck, seq: u16, now: i64) -> SerialResult<()> {
        let State::Handshaking { session, .. } = self.state else {
            return Ok(()); // a late duplicate answer
        };
        if ack.session_id != session {
            return Ok(()); // an answer to an older HELLO
        }
        if ack.version_major != VERSION_MAJOR {
            let e = SerialError::VersionMismatch {
                path: self.path.clone(),
                device_major: ack.version_major,
                device_minor: ack.version_minor,
                host_major: VERSION_MAJOR,
            };
            self.handshake_error = Some(clone_error(&e));
            self.stats.handshake_failures += 1;
            self.schedule_retry(now, e.to_string());
            return Err(e);
        }
        if ack.link_role != self.role.code() {
            let e = SerialError::WrongLinkRole {
                path: self.path.clone(),
                expected: Role::name(self.role.code()),
                got: Role::name(ack.link_role),
            };
            self.handshake_error = Some(clone_error(&e));
            self.stats.handshake_failures += 1;
            self.schedule_retry(now, e.to_string());
            return Err(e);
        }
        self.rx_seq.reset();
        self.rx_seq.observe(seq);
        self.clock.reset();
        self.device = Some(ack);
        self.state = State::Up;
        self.backoff_us = self.cfg.backoff_initial_us;
        self.next_heartbeat_utime = now;
        if self.ever_up {
            self.stats.reconnects += 1;
            tracing::info!(path = %self.path.display(), "serial link back up");
        }
        self.ever_up = true;
        if self.role == Role::Controller {
            // Host failsafe: whatever the robot held before the loss, it starts from zero.
            self.queue(Message::ThrustCmd { thrust_n: [0.0; 4] })?;
        }
        Ok(())
    }

    fn settle(&mut self, acked_type: u8, acked_seq: u16) {
        if let Some(i) = self
            .pending_acks
            .iter()
            .position(|(t, s, _)| *t == acked_type && *s == acked_seq)
        {
            // Older pending entries of the same type were passed over: their acks are lost.
            self.pending_acks.remove(i);
        }
    }

    fn run_timers(&mut self, now: i64) -> SerialResult<()> {
        match self.state {
            State::Up => {
                if now - self.last_rx_utime > self.cfg.link_timeout_us {
                    self.stats.timeouts += 1;
                    let ms = (now - self.last_rx_utime) / 1000;
                    return Err(self.lose(now, format!("no valid frame for {ms} ms"), false));
                }
                if now >= self.next_heartbeat_utime {
                    self.queue(Message::HostHeartbeat { flags: 0 })?;
                    self.next_heartbeat_utime = now + self.cfg.heartbeat_period_us;
                }
                let timeout = self.cfg.ack_timeout_us;
                while self
                    .pending_acks
                    .front()
                    .is_some_and(|(_, _, sent)| now - sent > timeout)
                {
                    self.pending_acks.pop_front();
                    self.stats.ack_timeouts += 1;
                }
            }
            State::Handshaking {
                since,
                next_hello,
                session,
            } => {
                if now - since > self.cfg.handshake_timeout_us {
                    self.stats.handshake_failures += 1;
                    let e = self.handshake_failure(now - since);
                    self.schedule_retry(now, e.to_string());
                    return Err(e);
                }
                if now >= next_hello {
                    self.queue(Message::Hello {
                        version_major: VERSION_MAJOR,
                        version_minor: VERSION_MINOR,
                        watchdog_ms: self.cfg.watchdog_ms,
                        session_id: session,
                    })?;
                    self.state = State::Handshaking {
                        since,
                        next_hello: now + self.cfg.hello_period_us,
                        session,
                    };
                }
            }
            State::Closed { .. } => {}
        }
        Ok(())
    }

    fn queue(&mut self, msg: Message) -> SerialResult<u16> {
        let seq = self.tx_seq;
        self.tx_seq = self.tx_seq.wrapping_add(1);
        let mut bytes = Vec::with_capacity(48);
        encode_frame(&Packet { seq, msg }.encode(), &mut bytes)?;
        let backlog: usize = self.tx_queue.iter().map(Vec::len).sum::<usize>() - self.tx_head_done;
        if backlog + bytes.len() > self.cfg.max_tx_backlog_bytes {
            // Drop the oldest frames not yet started: newer commands supersede them.
            while self.tx_queue.len() > 1
                && self.tx_queue.iter().map(Vec::len).sum::<usize>() - self.tx_head_done
                    + bytes.len()
                    > self.cfg.max_tx_backlog_bytes
            {
                self.tx_queue.remove(1);
                self.stats.tx_dropped += 1;
            }
        }
        self.tx_queue.push_back(bytes);
        self.stats.frames_tx += 1;
        Ok(seq)
    }

    fn flush(&mut self, now: i64) -> SerialResult<()> {
        match self.flush_quietly() {
            Ok(()) => Ok(()),
            Err(reason) => Err(self.lose(now, reason, true)),
        }
    }

    fn flush_quietly(&mut self) -> Result<(), String> {
        let Some(port) = self.port.as_mut() else {
            return Ok(());
        };
        while let Some(head) = self.tx_queue.front() {
            let rest = head.get(self.tx_head_done..).unwrap_or(&[]);
            let n = port.write_some(rest).map_err(|e| e.to_string())?;
            self.stats.bytes_tx += n as u64;
            self.tx_head_done += n;
            if self.tx_head_done < head.len() {
                break; // the port is full for now
            }
            self.tx_queue.pop_front();
            self.tx_head_done = 0;
        }
        Ok(())
    }
}

/// `SerialError` holds an `io::Error` and so is not `Clone`; handshake errors are kept and
/// re-reported, so they are rebuilt here (they never hold an `io::Error`).
fn clone_error(e: &SerialError) -> SerialError {
    match e {
        SerialError::VersionMismatch {
            path,
            device_major,
            device_minor,
            host_major,
        } => SerialError::VersionMismatch {
            path: path.clone(),
            device_major: *device_major,
            device_minor: *device_minor,
            host_major: *host_major,
        },
        SerialError::WrongLinkRole {
            path,
            expected,
            got,
        } => SerialError::WrongLinkRole {
            path: path.clone(),
            expected,
            got,
        },
        other => SerialError::LinkDown {
            path: PathBuf::new(),
            reason: other.to_string(),
        },
    }
}
