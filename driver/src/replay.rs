//! The replay backend: `replay://FILE.lcmlog?robot=N`.
//!
//! Plays robot `N`'s recorded `SHOAL_IMU_<N>` and `SHOAL_OBSTACLE_<N>` back through the
//! [`Imu`] and [`ObstacleFeed`] traits in log time: an event is due once the driver's `now`
//! has reached the event's log `utime`. Thruster and servo commands are accepted and
//! recorded in memory (with the time of the step that sent them) for inspection.
//!
//! The log is read once when the backend opens. Events that fail to decode (or hold NaN,
//! a zero quaternion, a negative radius) are counted in [`ReplayStats::corrupt_events`] and
//! skipped, as is garbage between events (counted by the log reader).

use crate::error::{Error, Result};
use bus::eventlog::LogReader;
use hal::backend::{Backend, DevicesMut};
use hal::imu::{DepthSensor, Imu, ImuReading};
use hal::obstacles::{ObstacleFeed, ObstacleReading};
use hal::servos::{Servos, NUM_SERVOS};
use hal::thrusters::{Thrusters, NUM_THRUSTERS};
use hal::ErrorKind;
use lcm_types::shoal::{ImuSample, ObstacleReport};
use lcm_types::Message;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Most commands kept per actuator; older ones are dropped first (counted).
pub const MAX_RECORDED_COMMANDS: usize = 1_000_000;

/// What opening the log found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReplayStats {
    /// Usable IMU samples of the robot.
    pub imu_samples: u64,
    /// Usable obstacle reports of the robot.
    pub obstacle_reports: u64,
    /// Events on the robot's channels that could not be used.
    pub corrupt_events: u64,
    /// Bytes of garbage the log reader skipped between events.
    pub skipped_bytes: u64,
    /// Bytes of a cut-off event at the end of the log.
    pub truncated_tail_bytes: u64,
    /// Events on other channels (ignored).
    pub other_events: u64,
}

impl std::fmt::Display for ReplayStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} IMU samples, {} obstacle reports, {} unusable events of the robot, {} garbage \
             bytes skipped, {} bytes of a cut-off last event, {} events of other channels",
            self.imu_samples,
            self.obstacle_reports,
            self.corrupt_events,
            self.skipped_bytes,
            self.truncated_tail_bytes,
            self.other_events
        )
    }
}

/// Recorded IMU samples, handed out as log time passes.
#[derive(Debug, Clone, Default)]
pub struct ReplayImu {
    samples: Vec<(i64, ImuReading)>,
    next: usize,
}

impl Imu for ReplayImu {
    type Error = ErrorKind;

    /// The newest sample whose log time is at or before `now_utime` (older due samples are
    /// skipped, as a live IMU's would be overwritten).
    fn read_sample(
        &mut self,
        now_utime: i64,
    ) -> std::result::Result<Option<ImuReading>, ErrorKind> {
        let due = self
            .samples
            .get(self.next..)
            .unwrap_or(&[])
            .iter()
            .take_while(|(t, _)| *t <= now_utime)
            .count();
        if due == 0 {
            return Ok(None);
        }
        self.next += due;
        Ok(self.samples.get(self.next - 1).map(|(_, s)| s.clone()))
    }
}

impl DepthSensor for ReplayImu {
    type Error = ErrorKind;

    /// Depth of the last sample handed out, from its recorded position estimate (`-z`):
    /// logs carry no separate pressure reading. Before the first sample:
    /// [`ErrorKind::Timeout`] (no data yet).
    fn read_depth_m(&mut self) -> std::result::Result<f64, ErrorKind> {
        self.next
            .checked_sub(1)
            .and_then(|i| self.samples.get(i))
            .map(|(_, s)| -s.position_in_world_m.z)
            .ok_or(ErrorKind::Timeout)
    }
}

impl ReplayImu {
    /// True once every sample has been handed out.
    pub fn is_exhausted(&self) -> bool {
        self.next >= self.samples.len()
    }
}

/// Recorded obstacle reports, handed out as log time passes.
#[derive(Debug, Clone, Default)]
pub struct ReplayObstacles {
    reports: Vec<(i64, ObstacleReading)>,
    next: usize,
}

impl ObstacleFeed for ReplayObstacles {
    type Error = ErrorKind;

    fn poll_reports(
        &mut self,
        now_utime: i64,
    ) -> std::result::Result<Vec<ObstacleReading>, ErrorKind> {
        let due: Vec<ObstacleReading> = self
            .reports
            .get(self.next..)
            .unwrap_or(&[])
            .iter()
            .take_while(|(t, _)| *t <= now_utime)
            .map(|(_, r)| *r)
            .collect();
        self.next += due.len();
        Ok(due)
    }
}

/// An actuator that records what it is told.
#[derive(Debug, Clone, Default)]
pub struct Recorder<const N: usize> {
    now_utime: i64,
    commands: VecDeque<(i64, [f64; N])>,
    dropped: u64,
    refused: u64,
}

impl<const N: usize> Recorder<N> {
    /// `(utime of the step, values)` of every accepted command, oldest first.
    pub fn commands(&self) -> &VecDeque<(i64, [f64; N])> {
        &self.commands
    }
    /// Commands refused because they held NaN or infinity.
    pub fn refused(&self) -> u64 {
        self.refused
    }
    /// Old commands dropped to stay within [`MAX_RECORDED_COMMANDS`].
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    fn record(&mut self, values: [f64; N]) -> std::result::Result<(), ErrorKind> {
        if !values.iter().all(|v| v.is_finite()) {
            self.refused += 1;
            return Err(ErrorKind::OutOfRange);
        }
        if self.commands.len() >= MAX_RECORDED_COMMANDS {
            self.commands.pop_front();
            self.dropped += 1;
        }
        self.commands.push_back((self.now_utime, values));
        Ok(())
    }
}

impl Thrusters for Recorder<NUM_THRUSTERS> {
    type Error = ErrorKind;
    fn set_thrusts_n(
        &mut self,
        thrust_n: [f64; NUM_THRUSTERS],
    ) -> std::result::Result<(), ErrorKind> {
        self.record(thrust_n)
    }
}

impl Servos for Recorder<NUM_SERVOS> {
    type Error = ErrorKind;
    fn set_angles_rad(
        &mut self,
        angle_rad: [f64; NUM_SERVOS],
    ) -> std::result::Result<(), ErrorKind> {
        self.record(angle_rad)
    }
}

/// A recorded robot played back as a [`Backend`].
#[derive(Debug, Clone)]
pub struct ReplayBackend {
    path: PathBuf,
    robot_id: i32,
    stats: ReplayStats,
    /// The robot's recorded IMU samples (and depth from their position estimate).
    pub imu: ReplayImu,
    /// The robot's recorded obstacle reports.
    pub obstacles: ReplayObstacles,
    /// The thrust commands received, N per thruster, with the step time.
    pub thrusters: Recorder<NUM_THRUSTERS>,
    /// The servo commands received, rad per servo, with the step time.
    pub servos: Recorder<NUM_SERVOS>,
}

impl ReplayBackend {
    /// Reads robot `robot_id`'s IMU and obstacle events from the log at `path`. Fails with
    /// [`Error::Replay`] when the file cannot be opened or read; unusable events and garbage
    /// are skipped and counted in [`stats`](Self::stats) instead.
    pub fn open(path: impl AsRef<Path>, robot_id: i32) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let replay_err = |reason: String| Error::Replay {
            path: path.display().to_string(),
            reason,
        };
        let mut reader = LogReader::open(&path).map_err(|e| replay_err(e.to_string()))?;
        let imu_channel = lcm_types::channels::IMU.name(robot_id);
        let obstacle_channel = lcm_types::channels::OBSTACLE.name(robot_id);
        let mut stats = ReplayStats::default();
        let mut samples = Vec::new();
        let mut reports = Vec::new();
        for event in reader.by_ref() {
            let event = event.map_err(|e| replay_err(e.to_string()))?;
            if event.channel == imu_channel {
                match ImuSample::decode(&event.data)
                    .ok()
                    .filter(|m| m.robot_id == robot_id)
                    .and_then(|m| hal_lcm::imu_from_msg(&m).ok())
                {
                    Some(r) => {
                        stats.imu_samples += 1;
                        samples.push((event.utime, r));
                    }
                    None => stats.corrupt_events += 1,
                }
            } else if event.channel == obstacle_channel {
                match ObstacleReport::decode(&event.data)
                    .ok()
                    .filter(|m| m.robot_id == robot_id)
                    .map(|m| hal_lcm::obstacle_from_msg(&m))
                    .filter(ObstacleReading::is_valid)
                {
                    Some(r) => {
                        stats.obstacle_reports += 1;
                        reports.push((event.utime, r));
                    }
                    None => stats.corrupt_events += 1,
                }
            } else {
                stats.other_events += 1;
            }
        }
        let log_stats = reader.stats();
        stats.skipped_bytes = log_stats.skipped_bytes;
        stats.truncated_tail_bytes = log_stats.truncated_tail_bytes;
        if stats.corrupt_events > 0 || !log_stats.is_clean() {
            tracing::warn!(path = %path.display(), %stats, "replay log had corrupt events (skipped)");
        }
        // Logs are written in receive order; sort (stably) in case they are not.
        samples.sort_by_key(|(t, _)| *t);
        reports.sort_by_key(|(t, _)| *t);
        Ok(Self {
            path,
            robot_id,
            stats,
            imu: ReplayImu { samples, next: 0 },
            obstacles: ReplayObstacles { reports, next: 0 },
            thrusters: Recorder::default(),
            servos: Recorder::default(),
        })
    }

    /// The log file played back.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// The recorded robot whose events are played back.
    pub fn robot_id(&self) -> i32 {
        self.robot_id
    }
    /// What reading the log found: usable, corrupt and foreign events, skipped bytes.
    pub fn stats(&self) -> ReplayStats {
        self.stats
    }
    /// Log time of the first and last IMU sample, if any.
    pub fn time_span(&self) -> Option<(i64, i64)> {
        Some((self.imu.samples.first()?.0, self.imu.samples.last()?.0))
    }
}

impl Backend for ReplayBackend {
    type Thrusters = Recorder<NUM_THRUSTERS>;
    type Servos = Recorder<NUM_SERVOS>;
    type Imu = ReplayImu;
    type Obstacles = ReplayObstacles;

    fn scheme(&self) -> &str {
        "replay"
    }

    fn devices(
        &mut self,
    ) -> DevicesMut<'_, Self::Thrusters, Self::Servos, Self::Imu, Self::Obstacles> {
        DevicesMut {
            thrusters: &mut self.thrusters,
            servos: &mut self.servos,
            imu: &mut self.imu,
            obstacles: &mut self.obstacles,
        }
    }

    fn advance_to(&mut self, now_utime: i64) -> std::result::Result<(), hal::AnyError> {
        self.thrusters.now_utime = now_utime;
        self.servos.now_utime = now_utime;
        Ok(())
    }
}
