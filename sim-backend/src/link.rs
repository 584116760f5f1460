//! `sim://link?robot=N`: one robot's devices in a simulator that runs in another process
//! (`shoal sim`), reached over the LCM bus — the simulated counterpart of a serial link.
//!
//! The robot side ([`SimLink`], a hal [`Backend`]) and the sim side
//! ([`crate::link_host::LinkHost`]) exchange the shoal types the devices already speak:
//!
//! | channel | type | direction |
//! |---|---|---|
//! | `SHOAL_SIM_THRUST_<id>` | `thruster_command_t` | robot -> sim, every thruster command |
//! | `SHOAL_SIM_SERVO_<id>` | `servo_command_t` | robot -> sim, every servo command |
//! | `SHOAL_SIM_IMU_<id>` | `imu_sample_t` | sim -> robot, each new IMU sample |
//! | `SHOAL_SIM_OBSTACLE_<id>` | `obstacle_report_t` | sim -> robot, each delivered report |
//!
//! They are apart from the driver's own `SHOAL_THRUST_<id>` / `SHOAL_IMU_<id>` (what the
//! driver reports), so a multi-process log carries the same driver channels as a lockstep one
//! and the device traffic on top.
//!
//! **Delivery time.** The sim publishes a step's sensor data just before that step's
//! `SHOAL_CLOCK`. The link listens to both on one subscription (one ordered stream), so each
//! sample is tagged with the clock that follows it and handed to the driver when the driver
//! reaches that time — the samples a lockstep driver would have read at that step, no
//! earlier, even when the driver lags behind the bus.
//!
//! **Staleness.** No new IMU sample for more than the stale timeout (sim time, default
//! 100 ms = 5 samples at 50 Hz) makes [`Imu::read_sample`] fail with `Timeout`, so a silent
//! sim never shows up as a frozen attitude. The obstacle feed reports events (silence is
//! normal); it fails with `Disconnected` only when the bus is gone.
//!
//! **Bad input.** Undecodable packets, samples of another robot and non-finite samples are
//! counted ([`LinkStats`]) and skipped; non-finite commands are refused before they are sent.
//! A `SHOAL_CLOCK` tick that is no plausible next tick (`bus::stamp::TickGuard`: a forged +1 h)
//! and a sample or report stamped more than 1 s past the stream's clock are counted
//! (`ahead_of_clock`) and skipped, so one forged packet can neither hold back every later item
//! nor make every real sample look out of order.
//!
//! ```
//! use std::sync::Arc;
//! use hal::{Backend, Thrusters};
//! use sim_backend::link::{LinkConfig, SimLink};
//! let lcm = Arc::new(bus::Lcm::new("memq://").unwrap());
//! let mut link = SimLink::open(lcm, LinkConfig::new(0)).unwrap();
//! link.advance_to(10_000).unwrap();
//! link.devices().thrusters.set_thrusts_n([0.5; 4]).unwrap();   // -> SHOAL_SIM_THRUST_0
//! assert!(link.devices().thrusters.set_thrusts_n([f64::NAN; 4]).is_err());
//! ```

use std::collections::VecDeque;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;

use bus::rejects::InputCounters;
use bus::{Lcm, Subscription};
use hal::backend::{DevicesMut, LinkCounters};
use hal::{
    AnyError, Backend, Imu, ImuReading, ObstacleFeed, ObstacleReading, Servos, Thrusters,
    NUM_SERVOS, NUM_THRUSTERS,
};
use hal_lcm::{imu_from_msg, obstacle_from_msg};
use lcm_types::shoal::{ServoCommand, ThrusterCommand};
use lcm_types::{channels, Message};

use crate::error::{Error, Result};

/// Default stale timeout, µs of sim time.
pub const DEFAULT_STALE_TIMEOUT_US: i64 = 100_000;
/// Sensor items held for a lagging driver; beyond this the oldest are dropped (counted).
const MAX_HELD: usize = 4096;

/// How a link is set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkConfig {
    /// The robot id: channels `SHOAL_SIM_*_<id>`.
    pub robot_id: i32,
    /// No IMU sample for longer than this (sim time) is a `Timeout` error, µs.
    pub stale_timeout_us: i64,
    /// Capacity of the link's bus subscription, messages.
    pub queue_capacity: usize,
}

impl LinkConfig {
    /// Defaults for robot `robot_id`.
    pub fn new(robot_id: i32) -> Self {
        Self {
            robot_id,
            stale_timeout_us: DEFAULT_STALE_TIMEOUT_US,
            queue_capacity: 8192,
        }
    }
}

/// Counters of one link (also in the driver's status as `sim_link_*`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Thruster and servo commands published to the sim.
    pub commands_sent: u64,
    /// Commands whose publish on the bus failed.
    pub publish_errors: u64,
    /// IMU samples handed to the driver.
    pub imu_samples: u64,
    /// Obstacle reports handed to the driver.
    pub obstacle_reports: u64,
    /// Packets that did not decode.
    pub bad_packets: u64,
    /// Decoded samples that were unusable (non-finite, another robot's id, out of order).
    pub bad_samples: u64,
    /// IMU samples replaced by a newer one before the driver read them.
    pub superseded: u64,
    /// Held items dropped because a driver lagged by more than the hold buffer.
    pub overflow: u64,
    /// Reads that failed because the IMU stream was stale.
    pub stale_reads: u64,
    /// `SHOAL_CLOCK` ticks that were no plausible next tick, and samples or reports stamped
    /// more than [`bus::stamp::DEFAULT_MAX_AHEAD_US`] past the stream's clock: ignored, so a
    /// forged far-future packet never holds back or outdates the real stream.
    pub ahead_of_clock: u64,
}

#[derive(Debug, Default)]
struct Counters {
    commands_sent: AtomicU64,
    publish_errors: AtomicU64,
    imu_samples: AtomicU64,
    obstacle_reports: AtomicU64,
    superseded: AtomicU64,
    overflow: AtomicU64,
    stale_reads: AtomicU64,
}

fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

impl Counters {
    /// The counters, with what the stream's intake refused folded in.
    fn snapshot(&self, input: &InputCounters) -> LinkStats {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        LinkStats {
            commands_sent: g(&self.commands_sent),
            publish_errors: g(&self.publish_errors),
            imu_samples: g(&self.imu_samples),
            obstacle_reports: g(&self.obstacle_reports),
            bad_packets: input.decode_errors,
            bad_samples: input.id_mismatches + input.invalid_values + input.stale_messages,
            superseded: g(&self.superseded),
            overflow: g(&self.overflow),
            stale_reads: g(&self.stale_reads),
            ahead_of_clock: input.bad_utimes,
        }
    }
}

/// State shared by the link's devices.
struct Shared {
    lcm: Arc<Lcm>,
    config: LinkConfig,
    /// The driver's time (from [`Backend::advance_to`]), stamped on commands.
    now_utime: AtomicI64,
    counters: Counters,
}

impl Shared {
    fn send<M: Message>(&self, channel: &str, msg: &M) -> Result<()> {
        let bytes = msg
            .encode()
            .map_err(|e| Error::Encode(format!("{}: {e}", M::TYPE_NAME)))?;
        match self.lcm.publish_raw(channel, &bytes) {
            Ok(()) => {
                bump(&self.counters.commands_sent);
                Ok(())
            }
            Err(e) => {
                bump(&self.counters.publish_errors);
                Err(Error::LinkDown(format!("publishing {channel}: {e}")))
            }
        }
    }
}

/// One sensor item from the stream.
#[derive(Debug, Clone)]
enum Item {
    Imu(ImuReading),
    Obstacle(ObstacleReading),
}

/// The sensor stream: items tagged with the `SHOAL_CLOCK` that followed them.
struct Stream {
    sub: Subscription<Vec<u8>>,
    imu_channel: String,
    obstacle_channel: String,
    /// (deliver at, item), in stream order.
    tagged: VecDeque<(i64, Item)>,
    /// Items after the last clock seen.
    untagged: VecDeque<Item>,
    last_clock_utime: Option<i64>,
    /// Judges the clock ticks: only plausible next ticks tag items (`bus::stamp`).
    clock: bus::stamp::TickGuard,
    last_imu_utime: Option<i64>,
    disconnected: bool,
    /// What the intake refused ([`bus::rejects`]).
    input: InputCounters,
}

impl Stream {
    /// Takes everything received so far through the bus intake: decoded as its channel's
    /// type, naming this robot, stamped within the stream's clock, in order and finite;
    /// what fails is counted in `input` ([`LinkStats`] folds it in) and skipped.
    fn pull(&mut self, counters: &Counters, robot_id: i32) {
        loop {
            let m = match self.sub.try_recv() {
                Ok(m) => m,
                Err(e) => {
                    self.disconnected |= e.is_disconnected();
                    break;
                }
            };
            if channels::CLOCK.is(&m.channel) {
                let Some(c) = self.input.decode_on(&channels::CLOCK, &m.msg) else {
                    continue;
                };
                if !self.clock.observe(c.utime).is_accepted() {
                    self.input.bad_utimes += 1;
                    continue;
                }
                self.last_clock_utime = Some(c.utime);
                for item in self.untagged.drain(..) {
                    self.tagged.push_back((c.utime, item));
                }
            } else if m.channel == self.imu_channel {
                let Some(s) =
                    self.input
                        .decode_from(&channels::SIM_IMU, robot_id, &m.channel, &m.msg)
                else {
                    continue;
                };
                if !self.within_clock(s.utime) {
                    self.input.bad_utimes += 1;
                    continue;
                }
                match imu_from_msg(&s) {
                    Ok(r) if self.last_imu_utime.is_some_and(|t| r.utime <= t) => {
                        self.input.stale_messages += 1
                    }
                    Ok(r) => {
                        self.last_imu_utime = Some(r.utime);
                        self.untagged.push_back(Item::Imu(r));
                    }
                    Err(_) => self.input.invalid_values += 1,
                }
            } else if m.channel == self.obstacle_channel {
                let Some(r) =
                    self.input
                        .decode_from(&channels::SIM_OBSTACLE, robot_id, &m.channel, &m.msg)
                else {
                    continue;
                };
                if !self.within_clock(r.utime) {
                    self.input.bad_utimes += 1;
                    continue;
                }
                self.untagged
                    .push_back(Item::Obstacle(obstacle_from_msg(&r)));
            }
            while self.tagged.len() + self.untagged.len() > MAX_HELD {
                bump(&counters.overflow);
                if self.tagged.pop_front().is_none() {
                    self.untagged.pop_front();
                }
            }
        }
    }

    /// Whether an item stamped `utime` is plausible against the stream's clock.
    fn within_clock(&self, utime: i64) -> bool {
        bus::stamp::within_clock(
            utime,
            self.clock.last_utime(),
            bus::stamp::DEFAULT_MAX_AHEAD_US,
        )
    }

    /// Takes the items deliverable at `now`: tagged at or before it, and — when no clock at
    /// `now` or later has been seen yet — the untagged ones (they precede that clock).
    fn take_due(&mut self, now: i64, mut keep: impl FnMut(Item)) {
        while self.tagged.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, item)) = self.tagged.pop_front() {
                keep(item);
            }
        }
        if self.last_clock_utime.is_none_or(|c| c < now) {
            for item in self.untagged.drain(..) {
                keep(item);
            }
        }
    }
}

/// Sensor side of the link, shared by the IMU and the obstacle feed (one ordered stream).
struct Sensors {
    shared: Arc<Shared>,
    stream: Stream,
    imu_ready: Option<ImuReading>,
    obstacles_ready: Vec<ObstacleReading>,
    /// Time of the newest IMU sample handed out, or of the first read before any.
    imu_reference_utime: Option<i64>,
}

impl Sensors {
    fn refresh(&mut self, now: i64) {
        let c = &self.shared.counters;
        self.stream.pull(c, self.shared.config.robot_id);
        let (imu, obstacles) = (&mut self.imu_ready, &mut self.obstacles_ready);
        self.stream.take_due(now, |item| match item {
            Item::Imu(r) => {
                if imu.replace(r).is_some() {
                    bump(&c.superseded);
                }
            }
            Item::Obstacle(o) => obstacles.push(o),
        });
    }
}

type SensorsRef = Arc<std::sync::Mutex<Sensors>>;

fn lock_sensors(s: &SensorsRef) -> Result<std::sync::MutexGuard<'_, Sensors>> {
    s.lock().map_err(|_| Error::Poisoned)
}

/// The link's thrusters.
pub struct LinkThrusters {
    shared: Arc<Shared>,
    channel: String,
}

/// The link's servos.
pub struct LinkServos {
    shared: Arc<Shared>,
    channel: String,
}

/// The link's IMU.
pub struct LinkImu(SensorsRef);

/// The link's obstacle feed.
pub struct LinkObstacles(SensorsRef);

impl Thrusters for LinkThrusters {
    type Error = Error;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<()> {
        if let Some(bad) = thrust_n.iter().find(|t| !t.is_finite()) {
            return Err(Error::InvalidCommand(format!("thrust {bad}")));
        }
        let msg = ThrusterCommand {
            utime: self.shared.now_utime.load(Ordering::Relaxed),
            robot_id: self.shared.config.robot_id,
            thrust_n,
        };
        self.shared.send(&self.channel, &msg)
    }
}

impl Servos for LinkServos {
    type Error = Error;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<()> {
        if let Some(bad) = angle_rad.iter().find(|a| !a.is_finite()) {
            return Err(Error::InvalidCommand(format!("servo angle {bad}")));
        }
        let msg = ServoCommand {
            utime: self.shared.now_utime.load(Ordering::Relaxed),
            robot_id: self.shared.config.robot_id,
            angle_rad,
        };
        self.shared.send(&self.channel, &msg)
    }
}

impl Imu for LinkImu {
    type Error = Error;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>> {
        let mut s = lock_sensors(&self.0)?;
        s.refresh(now_utime);
        if let Some(r) = s.imu_ready.take() {
            bump(&s.shared.counters.imu_samples);
            s.imu_reference_utime = Some(r.utime);
            return Ok(Some(r));
        }
        if s.stream.disconnected {
            return Err(Error::LinkDown("the bus subscription closed".into()));
        }
        let reference = *s.imu_reference_utime.get_or_insert(now_utime);
        let age_us = now_utime - reference;
        if age_us > s.shared.config.stale_timeout_us {
            bump(&s.shared.counters.stale_reads);
            return Err(Error::LinkStale {
                robot: s.shared.config.robot_id,
                age_us,
            });
        }
        Ok(None)
    }
}

impl ObstacleFeed for LinkObstacles {
    type Error = Error;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>> {
        let mut s = lock_sensors(&self.0)?;
        s.refresh(now_utime);
        let out = std::mem::take(&mut s.obstacles_ready);
        if out.is_empty() && s.stream.disconnected {
            return Err(Error::LinkDown("the bus subscription closed".into()));
        }
        s.shared
            .counters
            .obstacle_reports
            .fetch_add(out.len() as u64, Ordering::Relaxed);
        Ok(out)
    }
}

/// A robot's devices in a simulator in another process. See the module docs.
pub struct SimLink {
    shared: Arc<Shared>,
    sensors: SensorsRef,
    thrusters: LinkThrusters,
    servos: LinkServos,
    imu: LinkImu,
    obstacles: LinkObstacles,
}

impl std::fmt::Debug for SimLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimLink")
            .field("config", &self.shared.config)
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

impl SimLink {
    /// Subscribes to the robot's sensor stream on `lcm` (before this returns).
    ///
    /// Share the `Lcm` with the driver's node so the link's stream and the driver's clock
    /// come from the same socket, in order.
    pub fn open(lcm: Arc<Lcm>, config: LinkConfig) -> Result<Self> {
        if config.robot_id < 0 {
            return Err(Error::Url(format!("robot id {} < 0", config.robot_id)));
        }
        if config.stale_timeout_us <= 0 || config.queue_capacity == 0 {
            return Err(Error::Config(
                "link stale timeout and queue capacity must be positive".into(),
            ));
        }
        let id = config.robot_id;
        let (imu_channel, obstacle_channel) =
            (channels::SIM_IMU.name(id), channels::SIM_OBSTACLE.name(id));
        let regex = format!(
            "{}|{imu_channel}|{obstacle_channel}",
            channels::CLOCK.name()
        );
        let sub = lcm
            .subscribe_raw(&regex, config.queue_capacity)
            .map_err(|e| Error::LinkDown(format!("subscribing {regex}: {e}")))?;
        let shared = Arc::new(Shared {
            lcm,
            config,
            now_utime: AtomicI64::new(0),
            counters: Counters::default(),
        });
        let sensors = Arc::new(std::sync::Mutex::new(Sensors {
            shared: shared.clone(),
            stream: Stream {
                sub,
                imu_channel,
                obstacle_channel,
                tagged: VecDeque::new(),
                untagged: VecDeque::new(),
                last_clock_utime: None,
                clock: bus::stamp::TickGuard::new(
                    bus::stamp::DEFAULT_MAX_AHEAD_US,
                    bus::stamp::DEFAULT_RESYNC_AFTER,
                ),
                last_imu_utime: None,
                disconnected: false,
                input: InputCounters::default(),
            },
            imu_ready: None,
            obstacles_ready: Vec::new(),
            imu_reference_utime: None,
        }));
        Ok(Self {
            thrusters: LinkThrusters {
                shared: shared.clone(),
                channel: channels::SIM_THRUST.name(id),
            },
            servos: LinkServos {
                shared: shared.clone(),
                channel: channels::SIM_SERVO.name(id),
            },
            imu: LinkImu(sensors.clone()),
            obstacles: LinkObstacles(sensors.clone()),
            sensors,
            shared,
        })
    }

    /// The link's counters.
    pub fn stats(&self) -> LinkStats {
        let input = lock_sensors(&self.sensors)
            .map(|s| s.stream.input)
            .unwrap_or_default();
        self.shared.counters.snapshot(&input)
    }

    /// The link's configuration.
    pub fn config(&self) -> &LinkConfig {
        &self.shared.config
    }
}

impl LinkCounters for SimLink {
    /// Down only once the bus subscription has closed (staleness is the IMU's `Timeout`).
    fn link_up(&self) -> bool {
        lock_sensors(&self.sensors).is_ok_and(|s| !s.stream.disconnected)
    }

    fn link_counters(&self) -> Vec<(String, u64)> {
        let s = self.stats();
        [
            ("sim_link_commands_sent", s.commands_sent),
            ("sim_link_publish_errors", s.publish_errors),
            ("sim_link_imu_samples", s.imu_samples),
            ("sim_link_obstacle_reports", s.obstacle_reports),
            ("sim_link_bad_packets", s.bad_packets),
            ("sim_link_bad_samples", s.bad_samples),
            ("sim_link_superseded", s.superseded),
            ("sim_link_overflow", s.overflow),
            ("sim_link_stale_reads", s.stale_reads),
            ("sim_link_ahead_of_clock", s.ahead_of_clock),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

impl Backend for SimLink {
    type Thrusters = LinkThrusters;
    type Servos = LinkServos;
    type Imu = LinkImu;
    type Obstacles = LinkObstacles;

    fn scheme(&self) -> &str {
        "sim"
    }

    fn devices(&mut self) -> DevicesMut<'_, LinkThrusters, LinkServos, LinkImu, LinkObstacles> {
        DevicesMut {
            thrusters: &mut self.thrusters,
            servos: &mut self.servos,
            imu: &mut self.imu,
            obstacles: &mut self.obstacles,
        }
    }

    fn advance_to(&mut self, now_utime: i64) -> std::result::Result<(), AnyError> {
        self.shared.now_utime.store(now_utime, Ordering::Relaxed);
        Ok(())
    }

    fn link(&self) -> Option<&dyn LinkCounters> {
        Some(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link_host::LinkHost;
    use crate::{SimConfig, World};
    use hal::{DeviceError, ErrorKind};
    use lcm_types::shoal::SimClock;

    fn manual_bus() -> Arc<Lcm> {
        Arc::new(Lcm::new_manual("memq://").unwrap())
    }

    fn clock(utime: i64) -> Vec<u8> {
        SimClock {
            utime,
            step: utime / 10_000,
            dt_us: 10_000,
            seed: 1,
        }
        .encode()
        .unwrap()
    }

    fn imu(id: i32, utime: i64) -> Vec<u8> {
        hal_lcm::imu_to_msg(
            id,
            &ImuReading {
                utime,
                ..Default::default()
            },
        )
        .encode()
        .unwrap()
    }

    #[test]
    fn samples_are_delivered_at_the_clock_that_follows_them() {
        let lcm = manual_bus();
        let mut link = SimLink::open(lcm.clone(), LinkConfig::new(0)).unwrap();
        for t in [20_000, 40_000] {
            lcm.publish_raw(&channels::SIM_IMU.name(0), &imu(0, t))
                .unwrap();
            lcm.publish_raw(channels::CLOCK.name(), &clock(t)).unwrap();
        }
        lcm.drain().unwrap();
        let d = link.devices();
        assert_eq!(d.imu.read_sample(20_000).unwrap().unwrap().utime, 20_000);
        assert!(d.imu.read_sample(30_000).unwrap().is_none());
        assert_eq!(d.imu.read_sample(40_000).unwrap().unwrap().utime, 40_000);
        // A sample not yet followed by its clock is due once the driver is past every clock.
        lcm.publish_raw(&channels::SIM_IMU.name(0), &imu(0, 60_000))
            .unwrap();
        lcm.drain().unwrap();
        assert_eq!(d.imu.read_sample(60_000).unwrap().unwrap().utime, 60_000);
        assert_eq!(link.stats().imu_samples, 3);
    }

    #[test]
    fn a_stale_imu_is_a_timeout_not_a_frozen_value() {
        let lcm = manual_bus();
        let mut link = SimLink::open(lcm.clone(), LinkConfig::new(0)).unwrap();
        // Before any sample: stale once the timeout has passed since the first read.
        assert!(link.devices().imu.read_sample(0).unwrap().is_none());
        let e = link.devices().imu.read_sample(150_000).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Timeout);
        lcm.publish_raw(&channels::SIM_IMU.name(0), &imu(0, 160_000))
            .unwrap();
        lcm.publish_raw(channels::CLOCK.name(), &clock(160_000))
            .unwrap();
        lcm.drain().unwrap();
        assert!(link.devices().imu.read_sample(160_000).unwrap().is_some());
        assert!(link.devices().imu.read_sample(260_000).unwrap().is_none());
        let e = link.devices().imu.read_sample(260_001).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Timeout);
        assert_eq!(link.stats().stale_reads, 2);
    }

    #[test]
    fn a_forged_far_future_clock_or_sample_holds_nothing_back() {
        let lcm = manual_bus();
        let mut link = SimLink::open(lcm.clone(), LinkConfig::new(0)).unwrap();
        lcm.publish_raw(&channels::SIM_IMU.name(0), &imu(0, 20_000))
            .unwrap();
        lcm.publish_raw(channels::CLOCK.name(), &clock(20_000))
            .unwrap();
        // One hour ahead, and 2^62: before the guard the first tagged every later sample for
        // a time the driver never reaches, the second outdated every real sample.
        lcm.publish_raw(channels::CLOCK.name(), &clock(3_600_020_000))
            .unwrap();
        lcm.publish_raw(&channels::SIM_IMU.name(0), &imu(0, 1 << 62))
            .unwrap();
        for t in [40_000, 60_000] {
            lcm.publish_raw(&channels::SIM_IMU.name(0), &imu(0, t))
                .unwrap();
            lcm.publish_raw(channels::CLOCK.name(), &clock(t)).unwrap();
        }
        lcm.drain().unwrap();
        let d = link.devices();
        assert_eq!(d.imu.read_sample(20_000).unwrap().unwrap().utime, 20_000);
        assert_eq!(d.imu.read_sample(40_000).unwrap().unwrap().utime, 40_000);
        assert_eq!(d.imu.read_sample(60_000).unwrap().unwrap().utime, 60_000);
        let s = link.stats();
        assert_eq!(
            (s.ahead_of_clock, s.bad_samples, s.imu_samples),
            (2, 0, 3),
            "{s:?}"
        );
    }

    #[test]
    fn bad_packets_are_counted_and_skipped() {
        let lcm = manual_bus();
        let mut link = SimLink::open(lcm.clone(), LinkConfig::new(0)).unwrap();
        let mut nan = hal_lcm::imu_to_msg(0, &ImuReading::default());
        nan.utime = 10_000;
        nan.angular_rate_rad_s[1] = f64::NAN;
        for (c, d) in [
            (&channels::SIM_IMU.name(0), vec![0u8; 3]),
            (&channels::SIM_IMU.name(0), imu(1, 10_000)),
            (&channels::SIM_IMU.name(0), nan.encode().unwrap()),
            (&channels::SIM_OBSTACLE.name(0), vec![0xff; 40]),
            (&channels::CLOCK.name().to_string(), vec![1, 2]),
            (&channels::SIM_IMU.name(0), imu(0, 20_000)),
            (&channels::SIM_IMU.name(0), imu(0, 20_000)),
        ] {
            lcm.publish_raw(c, &d).unwrap();
        }
        lcm.drain().unwrap();
        let r = link.devices().imu.read_sample(20_000).unwrap().unwrap();
        assert_eq!(r.utime, 20_000);
        assert!(link
            .devices()
            .obstacles
            .poll_reports(20_000)
            .unwrap()
            .is_empty());
        let s = link.stats();
        assert_eq!((s.bad_packets, s.bad_samples), (3, 3), "{s:?}");
        let names: Vec<String> = link.link_counters().into_iter().map(|c| c.0).collect();
        assert!(names.contains(&"sim_link_bad_packets".to_string()));
        assert!(link.link_up());
    }

    #[test]
    fn commands_go_out_stamped_with_the_driver_time() {
        let lcm = manual_bus();
        let cmds = lcm
            .subscribe::<ThrusterCommand>(&channels::SIM_THRUST.name(3), 16)
            .unwrap();
        let servos = lcm
            .subscribe::<ServoCommand>(&channels::SIM_SERVO.name(3), 16)
            .unwrap();
        let mut link = SimLink::open(lcm.clone(), LinkConfig::new(3)).unwrap();
        link.advance_to(70_000).unwrap();
        link.devices()
            .thrusters
            .set_thrusts_n([0.5, -0.5, 1.0, 0.0])
            .unwrap();
        link.devices().servos.set_angles_rad([0.1; 8]).unwrap();
        let e = link
            .devices()
            .servos
            .set_angles_rad([f64::INFINITY; 8])
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        lcm.drain().unwrap();
        let m = cmds.try_recv().unwrap().msg;
        assert_eq!(
            (m.utime, m.robot_id, m.thrust_n),
            (70_000, 3, [0.5, -0.5, 1.0, 0.0])
        );
        assert_eq!(servos.try_recv().unwrap().msg.angle_rad, [0.1; 8]);
        assert!(servos.try_recv().is_err());
        assert_eq!(link.stats().commands_sent, 2);
    }

    /// The link with the host over a bus gives the driver what a `SimRobot` would have.
    #[test]
    fn host_and_link_reproduce_the_worlds_devices() {
        let lcm = manual_bus();
        let cfg = SimConfig::default();
        let mut w = World::new(cfg.clone()).unwrap();
        let mut twin = World::new(cfg).unwrap();
        let mut host = LinkHost::new(vec![0, 1, 2], 500_000).unwrap();
        let mut link = SimLink::open(lcm.clone(), LinkConfig::new(1)).unwrap();
        let cmds = lcm
            .subscribe_raw(&crate::link_host::command_regex(), 64)
            .unwrap();
        let mut got = 0;
        for k in 0..30 {
            w.step();
            twin.step();
            for (c, d) in host.sensor_messages(&mut w) {
                lcm.publish_raw(&c, &d).unwrap();
            }
            lcm.publish_raw(channels::CLOCK.name(), &clock(w.utime()))
                .unwrap();
            lcm.drain().unwrap();
            let now = w.utime();
            link.advance_to(now).unwrap();
            let direct = twin.read_imu(1, now).unwrap();
            let linked = link.devices().imu.read_sample(now).unwrap();
            assert_eq!(direct, linked, "step {k}");
            got += usize::from(linked.is_some());
            link.devices()
                .thrusters
                .set_thrusts_n([0.2 * k as f64; 4])
                .unwrap();
            lcm.drain().unwrap();
            for m in cmds.try_iter() {
                host.on_command(&mut w, &m.channel, &m.msg);
            }
            twin.set_thrust_command(1, [0.2 * k as f64; 4]).unwrap();
        }
        assert!(got >= 10, "{got}");
        assert_eq!(host.stats().commands_applied, 30);
        assert_eq!(w.truth().robots[1].state, twin.truth().robots[1].state);
    }
}
