//! The HAL traits over serial links: [`SerialBackend`].
//!
//! One controller link carries actuator commands, IMU (with depth) samples, thruster
//! feedback and — unless a second port is given — obstacle reports; an optional obstacle
//! link (the Bluetooth RFCOMM port) carries obstacle reports only. The devices share the
//! links behind one mutex, locked for one call at a time.
//!
//! Commands are checked before they are framed: non-finite values or values beyond the
//! limits the robot announced in its `HELLO_ACK` are refused ([`SerialError::OutOfRange`]),
//! and nothing is sent while the link is down ([`SerialError::LinkDown`]).

use crate::link::{Inbound, Link, LinkConfig, LinkStats, Role};
use hal::backend::{Backend, DevicesMut, LinkCounters};
use hal::imu::{DepthSensor, Imu, ImuReading};
use hal::obstacles::{ObstacleFeed, ObstacleReading};
use hal::servos::{Servos, NUM_SERVOS};
use hal::thrusters::{ThrusterFeedback, ThrusterMeasurement, Thrusters, NUM_THRUSTERS};
use hal::AnyError;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3};
use serial_protocol::protocol::{capability, FeedbackMsg, ImuSampleMsg, Message, ObstacleMsg};
use serial_protocol::{SerialError, SerialResult};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};

/// Most obstacle reports buffered between two polls; older ones are dropped (counted).
const MAX_QUEUED_OBSTACLES: usize = 1024;

/// Where and how to connect.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialConfig {
    /// The controller link's device, e.g. `/dev/ttyUSB0`.
    pub device: PathBuf,
    /// Baud rate of both links (8N1); must be the robot's, there is no auto-detection.
    pub baud: u32,
    /// A separate obstacle link, if any.
    pub obstacles: Option<PathBuf>,
    /// Timing of both links.
    pub link: LinkConfig,
}

impl SerialConfig {
    /// The controller link on `device` at `baud`, no obstacle link, default timing.
    pub fn new(device: impl Into<PathBuf>, baud: u32) -> Self {
        Self {
            device: device.into(),
            baud,
            obstacles: None,
            link: LinkConfig::default(),
        }
    }
}

/// Counters of the backend itself (on top of each link's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BackendStats {
    /// Samples or reports with NaN, a degenerate quaternion, a negative radius...
    pub bad_values: u64,
    /// Commands refused before framing (non-finite or beyond the robot's limits).
    pub refused_commands: u64,
    /// Obstacle reports dropped, oldest first, because 1024 were already waiting for
    /// [`ObstacleFeed::poll_reports`].
    pub obstacles_dropped: u64,
}

#[derive(Debug)]
struct Shared {
    main: Link,
    obstacle_link: Option<Link>,
    now: i64,
    imu: Option<ImuReading>,
    depth_m: Option<f64>,
    feedback: Option<ThrusterMeasurement>,
    obstacles: VecDeque<ObstacleReading>,
    obstacle_link_error: Option<String>,
    stats: BackendStats,
    inbox: Vec<Inbound>,
}

fn lock(shared: &Mutex<Shared>) -> SerialResult<MutexGuard<'_, Shared>> {
    shared.lock().map_err(|_| SerialError::Poisoned)
}

impl Shared {
    fn service(&mut self, now: i64) -> SerialResult<()> {
        self.now = self.now.max(now);
        let now = self.now;
        let mut inbox = std::mem::take(&mut self.inbox);
        inbox.clear();
        let main = self.main.service(now, &mut inbox);
        if let Some(link) = self.obstacle_link.as_mut() {
            if let Err(e) = link.service(now, &mut inbox) {
                self.obstacle_link_error = Some(e.to_string());
            }
        }
        for m in &inbox {
            self.dispatch(m);
        }
        self.inbox = inbox;
        main
    }

    fn dispatch(&mut self, m: &Inbound) {
        match &m.msg {
            Message::Imu(s) => match imu_reading(s, m.host_utime) {
                Some((reading, depth)) => {
                    self.imu = Some(reading);
                    if depth.is_some() {
                        self.depth_m = depth;
                    }
                }
                None => self.stats.bad_values += 1,
            },
            Message::Obstacle(o) => match obstacle_reading(o, m.host_utime) {
                Some(r) => {
                    if self.obstacles.len() >= MAX_QUEUED_OBSTACLES {
                        self.obstacles.pop_front();
                        self.stats.obstacles_dropped += 1;
                    }
                    self.obstacles.push_back(r);
                }
                None => self.stats.bad_values += 1,
            },
            Message::Feedback(f) => match feedback(f, m.host_utime) {
                Some(fb) => self.feedback = Some(fb),
                None => self.stats.bad_values += 1,
            },
            _ => {}
        }
    }

    fn refuse(&mut self, what: &'static str, value: String, reason: String) -> SerialError {
        self.stats.refused_commands += 1;
        SerialError::OutOfRange {
            what,
            value,
            reason,
        }
    }

    fn set_thrusts(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> SerialResult<()> {
        let max = self.main.device().map_or(0.0, |d| d.max_thrust_n);
        let cmd = thrust_n.map(|t| t as f32);
        if let Some(bad) = cmd.iter().find(|t| !(t.is_finite() && t.abs() <= max)) {
            return Err(self.refuse(
                "thrust_n",
                format!("{thrust_n:?}"),
                format!("{bad} is not finite within ±{max} N (the robot's limit)"),
            ));
        }
        let now = self.now;
        self.main
            .send_command(Message::ThrustCmd { thrust_n: cmd }, now)
    }

    fn set_angles(&mut self, angle_rad: [f64; NUM_SERVOS]) -> SerialResult<()> {
        let (az, el) = self
            .main
            .device()
            .map_or((0.0, 0.0), |d| (d.azimuth_limit_rad, d.elevation_limit_rad));
        let cmd = angle_rad.map(|a| a as f32);
        let bad = cmd.iter().enumerate().find(|(i, a)| {
            let lim = if i % 2 == 0 { az } else { el };
            !(a.is_finite() && a.abs() <= lim)
        });
        if let Some((i, a)) = bad {
            return Err(self.refuse(
                "angle_rad",
                format!("{angle_rad:?}"),
                format!("servo {i}: {a} is not finite within the robot's limits (±{az} azimuth, ±{el} elevation rad)"),
            ));
        }
        let now = self.now;
        self.main
            .send_command(Message::ServoCmd { angle_rad: cmd }, now)
    }

    fn has(&self, cap: u8) -> bool {
        self.main
            .device()
            .is_some_and(|d| d.capabilities & cap != 0)
    }
}

fn finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn imu_reading(s: &ImuSampleMsg, utime: i64) -> Option<(ImuReading, Option<f64>)> {
    let ok = finite(&s.orientation_wxyz)
        && finite(&s.angular_rate_in_body_rad_s)
        && finite(&s.linear_accel_in_body_m_s2)
        && finite(&s.position_in_world_m)
        && finite(&s.position_cov_m2)
        && s.quality.is_finite()
        && (0.0..=1.0).contains(&s.quality);
    let [w, x, y, z] = s.orientation_wxyz.map(f64::from);
    let q = Quaternion::new(w, x, y, z);
    if !ok || !(0.5..=1.5).contains(&q.norm()) {
        return None;
    }
    let v3 = |a: [f32; 3]| Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
    let [xx, xy, xz, yy, yz, zz] = s.position_cov_m2.map(f64::from);
    let reading = ImuReading {
        utime,
        orientation_body_to_world: UnitQuaternion::from_quaternion(q),
        angular_rate_in_body_rad_s: v3(s.angular_rate_in_body_rad_s),
        linear_accel_in_body_m_s2: v3(s.linear_accel_in_body_m_s2),
        position_in_world_m: v3(s.position_in_world_m),
        position_cov_m2: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        quality: s.quality,
    };
    let depth = s.depth_m.is_finite().then_some(f64::from(s.depth_m));
    Some((reading, depth))
}

fn obstacle_reading(o: &ObstacleMsg, utime: i64) -> Option<ObstacleReading> {
    let r = ObstacleReading {
        utime,
        obstacle_id: o.obstacle_id,
        position_in_world_m: Vector2::new(
            f64::from(o.position_in_world_m[0]),
            f64::from(o.position_in_world_m[1]),
        ),
        radius_m: f64::from(o.radius_m),
    };
    r.is_valid().then_some(r)
}

fn feedback(f: &FeedbackMsg, utime: i64) -> Option<ThrusterMeasurement> {
    (finite(&f.thrust_n) && finite(&f.current_a)).then(|| ThrusterMeasurement {
        utime,
        thrust_n: f.thrust_n.map(f64::from),
        current_a: f.current_a.map(f64::from),
    })
}

/// The thrusters (and their feedback).
#[derive(Debug, Clone)]
pub struct SerialThrusters(Arc<Mutex<Shared>>);
/// The servos.
#[derive(Debug, Clone)]
pub struct SerialServos(Arc<Mutex<Shared>>);
/// The IMU (and the depth sensor).
#[derive(Debug, Clone)]
pub struct SerialImu(Arc<Mutex<Shared>>);
/// The obstacle feed (second port or multiplexed).
#[derive(Debug, Clone)]
pub struct SerialObstacles(Arc<Mutex<Shared>>);

impl Thrusters for SerialThrusters {
    type Error = SerialError;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> SerialResult<()> {
        lock(&self.0)?.set_thrusts(thrust_n)
    }
}

impl ThrusterFeedback for SerialThrusters {
    type Error = SerialError;
    fn read_feedback(&mut self) -> SerialResult<ThrusterMeasurement> {
        let s = lock(&self.0)?;
        if !s.has(capability::THRUSTER_FEEDBACK) {
            return Err(SerialError::Unsupported {
                what: "thruster feedback",
            });
        }
        s.feedback.ok_or(SerialError::NoData {
            what: "thruster feedback",
        })
    }
}

impl Servos for SerialServos {
    type Error = SerialError;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> SerialResult<()> {
        lock(&self.0)?.set_angles(angle_rad)
    }
}

impl Imu for SerialImu {
    type Error = SerialError;
    fn read_sample(&mut self, now_utime: i64) -> SerialResult<Option<ImuReading>> {
        let mut s = lock(&self.0)?;
        let _ = s.service(now_utime);
        if s.imu.as_ref().is_some_and(|r| r.utime <= now_utime) {
            return Ok(s.imu.take());
        }
        if !s.main.is_up() {
            return Err(SerialError::LinkDown {
                path: s.main.path().to_path_buf(),
                reason: s.main.down_reason().to_string(),
            });
        }
        Ok(None)
    }
}

impl DepthSensor for SerialImu {
    type Error = SerialError;
    fn read_depth_m(&mut self) -> SerialResult<f64> {
        let s = lock(&self.0)?;
        if !s.has(capability::DEPTH) {
            return Err(SerialError::Unsupported {
                what: "depth sensor",
            });
        }
        s.depth_m.ok_or(SerialError::NoData { what: "depth" })
    }
}

impl ObstacleFeed for SerialObstacles {
    type Error = SerialError;
    fn poll_reports(&mut self, now_utime: i64) -> SerialResult<Vec<ObstacleReading>> {
        let mut s = lock(&self.0)?;
        let _ = s.service(now_utime);
        if let Some(reason) = s.obstacle_link_error.take() {
            return Err(SerialError::LinkDown {
                path: s
                    .obstacle_link
                    .as_ref()
                    .map_or_else(PathBuf::new, |l| l.path().to_path_buf()),
                reason,
            });
        }
        let mut out = Vec::new();
        while s.obstacles.front().is_some_and(|r| r.utime <= now_utime) {
            out.extend(s.obstacles.pop_front());
        }
        Ok(out)
    }
}

/// A robot over serial links: every hal trait, plus [`LinkCounters`].
///
/// Against the firmware emulator on a pseudo-terminal (as the tests run it):
///
/// ```
/// use firmware_emu::emulator::{Emulator, EmulatorConfig, PortSpec};
/// use firmware_emu::firmware::{FirmwareConfig, Onboard};
/// use hal::{backend::LinkCounters, imu::ImuReading, obstacles::ObstacleReading};
/// use serial_backend::{MonotonicClock, SerialBackend, SerialConfig};
///
/// struct Idle;
/// impl Onboard for Idle {
///     fn apply_thrust(&mut self, _thrust_n: [f64; 4]) {}
///     fn apply_servos(&mut self, _angle_rad: [f64; 8]) {}
///     fn read_imu(&mut self, _now_us: i64) -> Option<ImuReading> {
///         None
///     }
///     fn poll_obstacles(&mut self, _now_us: i64) -> Vec<ObstacleReading> {
///         Vec::new()
///     }
/// }
/// let port = PortSpec { firmware: FirmwareConfig::controller(5), symlink: None };
/// let emu = Emulator::spawn(EmulatorConfig::new(921_600), vec![port], Box::new(Idle))?;
///
/// let cfg = SerialConfig::new(emu.path(0).unwrap(), 921_600);
/// let robot = SerialBackend::open(&cfg, &MonotonicClock::new())?; // returns after the handshake
/// assert!(robot.link_up());
/// let info = robot.device_info().unwrap();
/// assert_eq!((info.robot_id, info.max_thrust_n), (5, 4.0));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct SerialBackend {
    shared: Arc<Mutex<Shared>>,
    thrusters: SerialThrusters,
    servos: SerialServos,
    imu: SerialImu,
    obstacles: SerialObstacles,
}

impl SerialBackend {
    /// Connects (both links, with their handshakes), timing the handshakes with `clock`.
    pub fn open(cfg: &SerialConfig, clock: &dyn bus::Clock) -> SerialResult<Self> {
        let main = Link::connect(
            &cfg.device,
            cfg.baud,
            Role::Controller,
            cfg.link.clone(),
            clock,
        )?;
        if let Some(d) = main.device() {
            tracing::info!(path = %cfg.device.display(), robot_id = d.robot_id, firmware = d.firmware_version,
                version = format!("{}.{}", d.version_major, d.version_minor), "serial link up");
        }
        let obstacle_link = match &cfg.obstacles {
            Some(p) => Some(Link::connect(
                p,
                cfg.baud,
                Role::Obstacles,
                cfg.link.clone(),
                clock,
            )?),
            None => None,
        };
        let shared = Arc::new(Mutex::new(Shared {
            main,
            obstacle_link,
            now: i64::MIN,
            imu: None,
            depth_m: None,
            feedback: None,
            obstacles: VecDeque::new(),
            obstacle_link_error: None,
            stats: BackendStats::default(),
            inbox: Vec::new(),
        }));
        Ok(Self {
            thrusters: SerialThrusters(shared.clone()),
            servos: SerialServos(shared.clone()),
            imu: SerialImu(shared.clone()),
            obstacles: SerialObstacles(shared.clone()),
            shared,
        })
    }

    /// The thrusters (for [`ThrusterFeedback`]).
    pub fn thrusters(&mut self) -> &mut SerialThrusters {
        &mut self.thrusters
    }

    /// The IMU (for [`DepthSensor`]).
    pub fn imu(&mut self) -> &mut SerialImu {
        &mut self.imu
    }

    /// Counters of the controller link, the obstacle link (if any) and the backend.
    pub fn stats(&self) -> (LinkStats, Option<LinkStats>, BackendStats) {
        match lock(&self.shared) {
            Ok(s) => (
                s.main.stats(),
                s.obstacle_link.as_ref().map(Link::stats),
                s.stats,
            ),
            Err(_) => Default::default(),
        }
    }

    /// What the robot announced in its last handshake.
    pub fn device_info(&self) -> Option<serial_protocol::protocol::HelloAck> {
        lock(&self.shared).ok()?.main.device().copied()
    }
}

impl LinkCounters for SerialBackend {
    fn link_up(&self) -> bool {
        lock(&self.shared).is_ok_and(|s| s.main.is_up())
    }

    fn link_counters(&self) -> Vec<(String, u64)> {
        let Ok(s) = lock(&self.shared) else {
            return Vec::new();
        };
        let mut out = s.main.stats().named("serial_");
        if let Some(l) = &s.obstacle_link {
            out.extend(l.stats().named("serial_obstacle_link_"));
        }
        out.push(("serial_bad_values".into(), s.stats.bad_values));
        out.push(("serial_refused_commands".into(), s.stats.refused_commands));
        out.push(("serial_obstacles_dropped".into(), s.stats.obstacles_dropped));
        out
    }
}

impl Backend for SerialBackend {
    type Thrusters = SerialThrusters;
    type Servos = SerialServos;
    type Imu = SerialImu;
    type Obstacles = SerialObstacles;

    fn scheme(&self) -> &str {
        "serial"
    }

    fn devices(
        &mut self,
    ) -> DevicesMut<'_, SerialThrusters, SerialServos, SerialImu, SerialObstacles> {
        DevicesMut {
            thrusters: &mut self.thrusters,
            servos: &mut self.servos,
            imu: &mut self.imu,
            obstacles: &mut self.obstacles,
        }
    }

    /// Services the links at the driver's time. An error means the link was lost (or a
    /// reconnect attempt failed) at this step; while it stays down the driver learns it
    /// from [`LinkCounters::link_up`].
    fn advance_to(&mut self, now_utime: i64) -> Result<(), AnyError> {
        let mut s = lock(&self.shared).map_err(|e| AnyError::from_device(&e))?;
        s.service(now_utime).map_err(|e| AnyError::from_device(&e))
    }

    fn link(&self) -> Option<&dyn LinkCounters> {
        Some(self)
    }
}
