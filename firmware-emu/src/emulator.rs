//! The firmware emulator engine: [`Firmware`] state machines on pseudo-terminals, paced to
//! the baud rate, with injected faults, in one thread per robot.
//!
//! One [`Emulator`] is one robot: a controller port and optionally an obstacle port (the
//! Bluetooth link), sharing the robot's [`Onboard`] devices. The thread's clock (µs since
//! `epoch`) is the robot's clock; give several emulators the same `epoch` when their
//! robots share a simulated world. Faults:
//!
//! - per-byte bit flips, drops and duplicates in each direction ([`WireFaults`], seeded);
//! - **stall**: output paused for a time (frames queue in a bounded buffer, like a UART TX
//!   FIFO, the overflow dropped), input still processed;
//! - **unplug** [`UnplugMode::Close`]: the pty is closed (the host reads EOF/EIO) and a new
//!   one opened after the time; a `symlink` follows it, as udev's `/dev/serial/by-id` does.
//!   [`UnplugMode::Silent`]: nothing in or out for the time, without a hang-up;
//! - **wrong baud**: when the host's configured rate (read from the shared pty termios)
//!   differs from the robot's, bytes both ways go through [`uart_resample`].
//!
//! The firmware keeps running through a stall or an unplug, so its watchdog fires when the
//! host's commands stop reaching it.

use crate::firmware::{Firmware, FirmwareConfig, FirmwareStats, Onboard};
use crate::wire::{uart_resample, FaultInjector, FaultStats, WireFaults, WirePacer};
use crossbeam_channel::{Receiver, Sender};
use nix::poll::{PollFd, PollFlags};
use serial_protocol::frame::DELIMITER;
use serial_protocol::port::PtyDevice;
use serial_protocol::protocol::capability;
use serial_protocol::{SerialError, SerialResult};
use std::collections::VecDeque;
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How an unplug looks from the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnplugMode {
    /// The device node goes away and comes back (a USB adapter pulled out).
    Close,
    /// The line goes quiet both ways, no hang-up (a radio link out of range).
    Silent,
}

/// A fault at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultAction {
    /// Every port's output paused (frames queue in the TX buffer, the overflow dropped);
    /// input still reaches the firmware.
    Stall {
        /// Duration, µs.
        for_us: i64,
    },
    /// Every port unplugged; bytes queued in either direction are lost.
    Unplug {
        /// Duration, µs.
        for_us: i64,
        /// Whether the pty goes away or just goes quiet.
        mode: UnplugMode,
    },
}

/// One port of the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct PortSpec {
    /// The firmware on this port; its `link_role` makes it the controller or the obstacle
    /// link.
    pub firmware: FirmwareConfig,
    /// A symlink kept pointing at the current pty.
    pub symlink: Option<PathBuf>,
}

/// Everything about one emulated robot but its devices.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The robot's baud rate: the ptys are opened at it and bytes paced to it; a host set to
    /// another rate reads resampled garbage.
    pub baud: u32,
    /// Delay bytes to their wire time at `baud` (on by default; off: pty speed).
    pub pace: bool,
    /// Wire faults on bytes robot → host.
    pub faults_to_host: WireFaults,
    /// Wire faults on bytes host → robot.
    pub faults_to_robot: WireFaults,
    /// Seed of the fault generators; each port and direction draws its own stream from it.
    pub seed: u64,
    /// Faults at robot-clock times, µs.
    pub schedule: Vec<(i64, FaultAction)>,
    /// Robot TX buffer, bytes; frames that do not fit while the line is busy are dropped.
    pub tx_buffer_bytes: usize,
    /// Time zero of the robot clock (default: when the emulator starts).
    pub epoch: Option<Instant>,
}

impl EmulatorConfig {
    /// At `baud`: paced, no wire faults, seed 0, no scheduled faults, a 4096-byte TX buffer,
    /// the epoch when the emulator starts.
    pub fn new(baud: u32) -> Self {
        Self {
            baud,
            pace: true,
            faults_to_host: WireFaults::default(),
            faults_to_robot: WireFaults::default(),
            seed: 0,
            schedule: Vec::new(),
            tx_buffer_bytes: 4096,
            epoch: None,
        }
    }
}

/// What the emulator has done, per port and in all.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EmulatorStatus {
    /// The pty each port is on now.
    pub pty_paths: Vec<PathBuf>,
    /// Each port's firmware counters, in port order.
    pub firmware: Vec<FirmwareStats>,
    /// Faults injected robot → host, summed over the ports.
    pub faults_to_host: FaultStats,
    /// Faults injected host → robot, summed over the ports.
    pub faults_to_robot: FaultStats,
    /// Stalls begun.
    pub stalls: u64,
    /// Unplugs begun, either mode (one per fault, whatever the number of ports).
    pub unplugs: u64,
    /// Ptys reopened after a [`UnplugMode::Close`] unplug (one per port).
    pub replugs: u64,
    /// Frames dropped because they did not fit in the TX buffer.
    pub tx_overflow_frames: u64,
    /// Bytes that went through the wrong-baud resampler.
    pub baud_mismatch_bytes: u64,
    /// Watchdog currently holding thrust at zero (controller port).
    pub watchdog_tripped: bool,
    /// The latest pty or symlink error, if any; the emulator keeps running.
    pub last_error: Option<String>,
}

enum Control {
    Fault(FaultAction),
    Stop,
}

/// A running emulated robot. Dropping it stops the thread.
pub struct Emulator {
    ctl: Sender<Control>,
    status: Arc<Mutex<EmulatorStatus>>,
    paths: Vec<PathBuf>,
    thread: Option<JoinHandle<Box<dyn Onboard>>>,
}

impl Emulator {
    /// Opens the ptys (one per port) and starts the robot's thread. Fails on a fault rate
    /// that is not a probability, no ports, or a pty, symlink or thread that cannot be made.
    pub fn spawn(
        cfg: EmulatorConfig,
        ports: Vec<PortSpec>,
        onboard: Box<dyn Onboard>,
    ) -> SerialResult<Self> {
        cfg.faults_to_host
            .validate()
            .and(cfg.faults_to_robot.validate())
            .map_err(SerialError::Pty)?;
        if ports.is_empty() {
            return Err(SerialError::Pty("an emulated robot needs a port".into()));
        }
        let mut states = Vec::new();
        let mut paths = Vec::new();
        for (i, spec) in ports.into_iter().enumerate() {
            let pty = PtyDevice::open(cfg.baud)?;
            if let Some(link) = &spec.symlink {
                point_symlink(link, pty.path())?;
            }
            paths.push(
                spec.symlink
                    .clone()
                    .unwrap_or_else(|| pty.path().to_path_buf()),
            );
            states.push(PortState::new(spec, pty, &cfg, i as u64));
        }
        let status = Arc::new(Mutex::new(EmulatorStatus {
            pty_paths: states
                .iter()
                .map(|p| {
                    p.pty
                        .as_ref()
                        .map(|d| d.path().to_path_buf())
                        .unwrap_or_default()
                })
                .collect(),
            ..Default::default()
        }));
        let (ctl, rx) = crossbeam_channel::unbounded();
        let status2 = status.clone();
        let thread = std::thread::Builder::new()
            .name("firmware-emu".into())
            .spawn(move || run(cfg, states, onboard, rx, status2))
            .map_err(|e| SerialError::Pty(format!("spawning the emulator thread: {e}")))?;
        Ok(Self {
            ctl,
            status,
            paths,
            thread: Some(thread),
        })
    }

    /// The device path of port `i` for the host (the symlink if one was asked for).
    pub fn path(&self, port: usize) -> Option<&Path> {
        self.paths.get(port).map(PathBuf::as_path)
    }

    /// A snapshot of the status, refreshed at every step of the robot's thread.
    pub fn status(&self) -> EmulatorStatus {
        self.status.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Injects a fault now.
    pub fn inject(&self, fault: FaultAction) {
        let _ = self.ctl.send(Control::Fault(fault));
    }

    /// Stops the thread and hands back the robot's devices.
    pub fn stop(mut self) -> Option<Box<dyn Onboard>> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Option<Box<dyn Onboard>> {
        let _ = self.ctl.send(Control::Stop);
        let onboard = self.thread.take().and_then(|t| t.join().ok());
        for p in &self.paths {
            if p.is_symlink() {
                let _ = std::fs::remove_file(p);
            }
        }
        onboard
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.shutdown();
        }
    }
}

/// Points `link` at `target`, atomically replacing what was there.
fn point_symlink(link: &Path, target: &Path) -> SerialResult<()> {
    let tmp = link.with_extension("shoal-tmp");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)
        .and_then(|()| std::fs::rename(&tmp, link))
        .map_err(|e| {
            SerialError::Pty(format!(
                "symlink {} -> {}: {e}",
                link.display(),
                target.display()
            ))
        })
}

struct TxFrame {
    bytes: Vec<u8>,
    done: usize,
    queued_ns: i64,
}

struct PortState {
    spec: PortSpec,
    pty: Option<PtyDevice>,
    fw: Firmware,
    rx_pacer: WirePacer,
    tx_pacer: WirePacer,
    rx_pending: VecDeque<(u8, i64)>,
    tx_frames: VecDeque<TxFrame>,
    to_host: FaultInjector,
    to_robot: FaultInjector,
    host_baud: Option<u32>,
    silent_until_ns: Option<i64>,
    closed_until_ns: Option<i64>,
    stalled_until_ns: Option<i64>,
    read_buf: Vec<u8>,
    scratch: Vec<u8>,
}

impl PortState {
    fn new(spec: PortSpec, pty: PtyDevice, cfg: &EmulatorConfig, index: u64) -> Self {
        let pace_baud = if cfg.pace { cfg.baud } else { 0 };
        Self {
            fw: Firmware::new(spec.firmware.clone()),
            spec,
            pty: Some(pty),
            rx_pacer: WirePacer::new(pace_baud),
            tx_pacer: WirePacer::new(pace_baud),
            rx_pending: VecDeque::new(),
            tx_frames: VecDeque::new(),
            to_host: FaultInjector::new(cfg.faults_to_host, cfg.seed ^ (index * 2 + 1)),
            to_robot: FaultInjector::new(cfg.faults_to_robot, cfg.seed ^ (index * 2 + 2)),
            host_baud: None,
            silent_until_ns: None,
            closed_until_ns: None,
            stalled_until_ns: None,
            read_buf: Vec::with_capacity(4096),
            scratch: Vec::with_capacity(4096),
        }
    }

    fn mismatch(&self, baud: u32) -> Option<u32> {
        self.host_baud.filter(|h| *h != baud)
    }
}

struct Engine {
    cfg: EmulatorConfig,
    ports: Vec<PortState>,
    status: EmulatorStatus,
}

fn run(
    cfg: EmulatorConfig,
    ports: Vec<PortState>,
    mut onboard: Box<dyn Onboard>,
    ctl: Receiver<Control>,
    shared: Arc<Mutex<EmulatorStatus>>,
) -> Box<dyn Onboard> {
    let epoch = cfg.epoch.unwrap_or_else(Instant::now);
    let mut schedule = cfg.schedule.clone();
    schedule.sort_by_key(|(t, _)| *t);
    let mut schedule: VecDeque<_> = schedule.into();
    let mut e = Engine {
        status: EmulatorStatus {
            pty_paths: ports
                .iter()
                .map(|p| {
                    p.pty
                        .as_ref()
                        .map(|d| d.path().to_path_buf())
                        .unwrap_or_default()
                })
                .collect(),
            ..Default::default()
        },
        cfg,
        ports,
    };
    let clock_ns = || i64::try_from(epoch.elapsed().as_nanos()).unwrap_or(i64::MAX);
    loop {
        let now_ns = clock_ns();
        let now_us = now_ns / 1000;
        loop {
            match ctl.try_recv() {
                Ok(Control::Fault(f)) => e.begin(f, now_ns),
                Ok(Control::Stop) | Err(crossbeam_channel::TryRecvError::Disconnected) => {
                    return onboard
                }
                Err(crossbeam_channel::TryRecvError::Empty) => break,
            }
        }
        while schedule.front().is_some_and(|(t, _)| *t <= now_us) {
            if let Some((_, f)) = schedule.pop_front() {
                e.begin(f, now_ns);
            }
        }
        e.step(now_ns, onboard.as_mut());
        if let Ok(mut s) = shared.lock() {
            *s = e.status.clone();
        }
        let wake_ns = e.next_wake_ns(now_ns, schedule.front().map(|(t, _)| t * 1000));
        e.wait_until(wake_ns, clock_ns);
    }
}

impl Engine {
    fn begin(&mut self, f: FaultAction, now_ns: i64) {
        match f {
            FaultAction::Stall { for_us } => {
                self.status.stalls += 1;
                for p in &mut self.ports {
                    p.stalled_until_ns = Some(now_ns + for_us * 1000);
                }
            }
            FaultAction::Unplug { for_us, mode } => {
                self.status.unplugs += 1;
                for p in &mut self.ports {
                    let until = Some(now_ns + for_us * 1000);
                    match mode {
                        UnplugMode::Silent => p.silent_until_ns = until,
                        UnplugMode::Close => {
                            p.pty = None; // closes master and slave: the host reads EOF/EIO
                            p.closed_until_ns = until;
                        }
                    }
                    p.rx_pending.clear();
                    p.tx_frames.clear();
                }
            }
        }
    }

    fn step(&mut self, now_ns: i64, onboard: &mut dyn Onboard) {
        let now_us = now_ns / 1000;
        let baud = self.cfg.baud;
        for (i, p) in self.ports.iter_mut().enumerate() {
            if p.closed_until_ns.is_some_and(|t| now_ns >= t) {
                match PtyDevice::open(baud) {
                    Ok(pty) => {
                        if let Some(link) = &p.spec.symlink {
                            if let Err(err) = point_symlink(link, pty.path()) {
                                self.status.last_error = Some(err.to_string());
                            }
                        }
                        if let Some(slot) = self.status.pty_paths.get_mut(i) {
                            *slot = pty.path().to_path_buf();
                        }
                        p.pty = Some(pty);
                        p.closed_until_ns = None;
                        p.host_baud = None;
                        self.status.replugs += 1;
                    }
                    Err(err) => self.status.last_error = Some(err.to_string()),
                }
            }
            if p.silent_until_ns.is_some_and(|t| now_ns >= t) {
                p.silent_until_ns = None;
            }
            if p.stalled_until_ns.is_some_and(|t| now_ns >= t) {
                p.stalled_until_ns = None;
            }
            let Some(pty) = p.pty.as_mut() else {
                continue;
            };
            // The host may change its rate at any time (one ioctl per step).
            p.host_baud = pty.host_baud();
            p.read_buf.clear();
            if let Err(err) = pty.read_available(&mut p.read_buf) {
                self.status.last_error = Some(err.to_string());
            }
            if p.read_buf.is_empty() || p.silent_until_ns.is_some() {
                continue;
            }
            let bytes = match p.mismatch(baud) {
                Some(host) => {
                    self.status.baud_mismatch_bytes += p.read_buf.len() as u64;
                    uart_resample(&p.read_buf, host, baud)
                }
                None => std::mem::take(&mut p.read_buf),
            };
            p.scratch.clear();
            p.to_robot.apply(&bytes, &mut p.scratch);
            for &b in &p.scratch {
                let done = p.rx_pacer.push(now_ns);
                p.rx_pending.push_back((b, done));
            }
        }
        // Bytes whose wire time has passed reach the firmware.
        for p in &mut self.ports {
            let due = p
                .rx_pending
                .iter()
                .take_while(|(_, t)| *t <= now_ns)
                .count();
            if due > 0 {
                let bytes: Vec<u8> = p.rx_pending.drain(..due).map(|(b, _)| b).collect();
                p.fw.on_bytes(&bytes, now_us, onboard);
            }
        }
        onboard.advance_to(now_us);
        let obstacles = onboard.poll_obstacles(now_us);
        let has_obstacle_port = self
            .ports
            .iter()
            .any(|p| p.spec.firmware.link_role == serial_protocol::protocol::link_role::OBSTACLES);
        for p in &mut self.ports {
            let carries = p.spec.firmware.capabilities & capability::OBSTACLES != 0
                && (!has_obstacle_port
                    || p.spec.firmware.link_role
                        == serial_protocol::protocol::link_role::OBSTACLES);
            p.fw.tick(now_us, onboard, if carries { &obstacles } else { &[] });
        }
        self.status.watchdog_tripped = self.ports.first().is_some_and(|p| p.fw.watchdog_tripped());
        // Frames into the TX buffer, then onto the wire as their time comes.
        let cap = self.cfg.tx_buffer_bytes;
        for p in &mut self.ports {
            let gone = p.pty.is_none() || p.silent_until_ns.is_some();
            for frame in p.fw.take_output() {
                if gone {
                    continue; // nobody on the line: lost
                }
                let queued: usize = p.tx_frames.iter().map(|f| f.bytes.len() - f.done).sum();
                if queued + frame.len() > cap {
                    self.status.tx_overflow_frames += 1;
                    continue;
                }
                p.tx_frames.push_back(TxFrame {
                    bytes: frame,
                    done: 0,
                    queued_ns: now_ns,
                });
            }
            if gone || p.stalled_until_ns.is_some() {
                continue;
            }
            let mut wire = Vec::new();
            while let Some(f) = p.tx_frames.front_mut() {
                let start = p.tx_pacer.free_at_ns().max(f.queued_ns);
                if start + p.tx_pacer.byte_ns() > now_ns {
                    break;
                }
                p.tx_pacer.push(f.queued_ns);
                if let Some(b) = f.bytes.get(f.done) {
                    wire.push(*b);
                }
                f.done += 1;
                if f.done >= f.bytes.len() {
                    p.tx_frames.pop_front();
                }
            }
            if wire.is_empty() {
                continue;
            }
            let wire = match p.mismatch(baud) {
                Some(host) => {
                    self.status.baud_mismatch_bytes += wire.len() as u64;
                    uart_resample(&wire, baud, host)
                }
                None => wire,
            };
            p.scratch.clear();
            p.to_host.apply(&wire, &mut p.scratch);
            if let Some(pty) = p.pty.as_mut() {
                if let Err(err) = pty.write_some(&p.scratch) {
                    self.status.last_error = Some(err.to_string());
                }
            }
        }
        self.status.firmware = self.ports.iter().map(|p| p.fw.stats()).collect();
        self.status.faults_to_host = sum_faults(self.ports.iter().map(|p| p.to_host.stats()));
        self.status.faults_to_robot = sum_faults(self.ports.iter().map(|p| p.to_robot.stats()));
    }

    /// The next time something is due: a received frame completing on the wire, the next
    /// byte to send, the firmware's timers, a scheduled fault; at most 2 ms away (sensor
    /// polling).
    fn next_wake_ns(&self, now_ns: i64, scheduled_ns: Option<i64>) -> i64 {
        let mut wake = now_ns + 2_000_000;
        if let Some(t) = scheduled_ns {
            wake = wake.min(t);
        }
        for p in &self.ports {
            if let Some((_, t)) = p.rx_pending.iter().find(|(b, _)| *b == DELIMITER) {
                wake = wake.min(*t);
            }
            if !p.tx_frames.is_empty() && p.stalled_until_ns.is_none() {
                let next = p.tx_pacer.free_at_ns().max(now_ns) + p.tx_pacer.byte_ns();
                // Send in bursts of at least 0.5 ms: fewer wake-ups, ≤ 0.5 ms of extra delay.
                wake = wake.min(next.max(now_ns + 500_000));
            }
            wake = wake.min(p.fw.next_deadline_us().saturating_mul(1000));
            for t in [p.silent_until_ns, p.closed_until_ns, p.stalled_until_ns]
                .into_iter()
                .flatten()
            {
                wake = wake.min(t);
            }
        }
        wake
    }

    /// Sleeps until `wake_ns`, returning early when a host writes: `ppoll` on every pty
    /// with a nanosecond timeout (the kernel's timer slack, ~50 µs, is the precision).
    fn wait_until(&self, wake_ns: i64, clock_ns: impl Fn() -> i64) {
        let left = wake_ns - clock_ns();
        if left <= 0 {
            return;
        }
        let timeout = nix::sys::time::TimeSpec::from_duration(Duration::from_nanos(
            u64::try_from(left).unwrap_or(0),
        ));
        let mut fds: Vec<PollFd<'_>> = self
            .ports
            .iter()
            .filter(|p| p.silent_until_ns.is_none())
            .filter_map(|p| p.pty.as_ref())
            .map(|pty| PollFd::new(pty.as_fd(), PollFlags::POLLIN))
            .collect();
        if nix::poll::ppoll(&mut fds, Some(timeout), None).is_err() {
            // EINTR or a closed fd: fall back to a short sleep, the loop re-checks everything.
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}

fn sum_faults(it: impl Iterator<Item = FaultStats>) -> FaultStats {
    it.fold(FaultStats::default(), |a, b| FaultStats {
        bytes: a.bytes + b.bytes,
        bits_flipped: a.bits_flipped + b.bits_flipped,
        bytes_dropped: a.bytes_dropped + b.bytes_dropped,
        bytes_duplicated: a.bytes_duplicated + b.bytes_duplicated,
    })
}
