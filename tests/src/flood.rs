//! A paced flood of valid-looking noise on shoal's channels, for load tests.
//!
//! "Valid-looking" means every packet is a well-formed LCM datagram on a real shoal channel name
//! (the channels a mission's processes subscribe to), but no packet decodes as a message: a
//! subscriber must count it and go on. Real messages with false content would be spoofing, which
//! LCM has no defence against and which is not what this load test measures. Kinds, drawn from a
//! seeded ChaCha8 stream:
//!
//! - [`NoiseKind::WrongFingerprint`]: a random 8-byte fingerprint (never the channel type's) and
//!   40-200 random bytes, the size of a real message;
//! - [`NoiseKind::Truncated`]: the channel type's own fingerprint followed by 0-7 bytes (every shoal
//!   type starts with an 8-byte utime, so the body is always short);
//! - [`NoiseKind::Runt`]: 0-7 random bytes, shorter than a fingerprint.
//!
//! ```no_run
//! use shoal_tests::flood::{Flood, mission_channels};
//! let flood = Flood::start("udpm://239.255.76.67:7667?ttl=0", mission_channels(&[0, 1, 2]), 10_000.0, 7).unwrap();
//! std::thread::sleep(std::time::Duration::from_secs(1));
//! let report = flood.stop();
//! assert!(report.sent() > 0);
//! ```

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::Lcm;
use lcm_types::channels;
use lcm_types::shoal::{
    FormationState, Goal, ImuSample, ObstacleList, ObstacleReport, Path, Pose, RobotStatus,
    RunInfo, ServoCommand, Setpoint, SimClock, ThrusterCommand,
};
use lcm_types::Message;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::peers::{PeerError, Result};

/// What a noise packet is; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum NoiseKind {
    /// A random fingerprint other than the channel type's, then 40-200 random bytes.
    WrongFingerprint,
    /// The channel type's fingerprint, then 0-7 bytes: too short for any shoal body.
    Truncated,
    /// 0-7 random bytes, shorter than a fingerprint.
    Runt,
}

/// A channel to flood and the fingerprint of the type shoal expects on it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// The LCM channel name, e.g. `SHOAL_POSE_0`.
    pub channel: String,
    /// The 8-byte LCM fingerprint of the type shoal's subscribers decode on it.
    pub fingerprint: u64,
}

impl Target {
    fn of<T: Message>(channel: impl Into<String>) -> Self {
        Self {
            channel: channel.into(),
            fingerprint: T::FINGERPRINT,
        }
    }
}

/// Every channel a mission's processes (sim, robots, planner, formation) subscribe to, for a
/// team with `robot_ids`, with its expected type.
pub fn mission_channels(robot_ids: &[i32]) -> Vec<Target> {
    let mut t = vec![
        Target::of::<SimClock>(channels::CLOCK.name()),
        Target::of::<Goal>(channels::GOAL.name()),
        Target::of::<FormationState>(channels::FORMATION.name()),
        Target::of::<Path>(channels::PATH.name()),
        Target::of::<ObstacleList>(channels::OBSTACLES.name()),
        Target::of::<RunInfo>(channels::RUN.name()),
    ];
    for &id in robot_ids {
        t.push(Target::of::<Pose>(channels::POSE.name(id)));
        t.push(Target::of::<ObstacleReport>(channels::OBSTACLE.name(id)));
        t.push(Target::of::<RobotStatus>(channels::STATUS.name(id)));
        t.push(Target::of::<Setpoint>(channels::SETPOINT.name(id)));
        t.push(Target::of::<ThrusterCommand>(channels::SIM_THRUST.name(id)));
        t.push(Target::of::<ServoCommand>(channels::SIM_SERVO.name(id)));
        t.push(Target::of::<ImuSample>(channels::SIM_IMU.name(id)));
        t.push(Target::of::<ObstacleReport>(
            channels::SIM_OBSTACLE.name(id),
        ));
    }
    t
}

/// One noise packet for `target`.
pub fn noise_packet(rng: &mut ChaCha8Rng, target: &Target) -> (NoiseKind, Vec<u8>) {
    match rng.gen_range(0..3) {
        0 => {
            let mut fp: u64 = rng.gen();
            if fp == target.fingerprint {
                fp ^= 1;
            }
            let mut data = fp.to_be_bytes().to_vec();
            let n = rng.gen_range(40..=200);
            data.extend((0..n).map(|_| rng.gen::<u8>()));
            (NoiseKind::WrongFingerprint, data)
        }
        1 => {
            let mut data = target.fingerprint.to_be_bytes().to_vec();
            let n = rng.gen_range(0..8);
            data.extend((0..n).map(|_| rng.gen::<u8>()));
            (NoiseKind::Truncated, data)
        }
        _ => {
            let n = rng.gen_range(0..8);
            (NoiseKind::Runt, (0..n).map(|_| rng.gen::<u8>()).collect())
        }
    }
}

/// What a flood sent.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FloodReport {
    /// Packets published, per channel.
    pub by_channel: BTreeMap<String, u64>,
    /// Packets published, per kind of noise.
    pub by_kind: BTreeMap<NoiseKind, u64>,
    /// Publishes liblcm refused (counted, not retried).
    pub publish_errors: u64,
    /// Wall time the flood ran.
    pub elapsed: Duration,
}

impl FloodReport {
    /// Packets sent.
    pub fn sent(&self) -> u64 {
        self.by_kind.values().sum()
    }

    /// Achieved rate, packets per second of wall time.
    pub fn rate_hz(&self) -> f64 {
        self.sent() as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }
}

/// A running flood (a thread publishing at a paced rate).
pub struct Flood {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<FloodReport>>,
}

impl Flood {
    /// Starts publishing `rate_hz` noise packets per second on `url`, round-robin over
    /// `targets` with kinds drawn from `seed`.
    pub fn start(url: &str, targets: Vec<Target>, rate_hz: f64, seed: u64) -> Result<Self> {
        if targets.is_empty() || !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(PeerError::from(format!(
                "flood needs targets and a positive rate (got {} targets, {rate_hz} Hz)",
                targets.len()
            )));
        }
        let lcm =
            Lcm::new(url).map_err(|e| PeerError::from(format!("flood: opening {url}: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut report = FloodReport::default();
            let start = Instant::now();
            let mut next = 0usize;
            while !flag.load(Ordering::Relaxed) {
                // Catch up to the rate in bursts, then sleep a millisecond.
                let due = (start.elapsed().as_secs_f64() * rate_hz) as u64;
                while report.sent() + report.publish_errors < due {
                    let target = &targets[next % targets.len()];
                    next += 1;
                    let (kind, data) = noise_packet(&mut rng, target);
                    if lcm.publish_raw(&target.channel, &data).is_ok() {
                        *report.by_kind.entry(kind).or_default() += 1;
                        *report.by_channel.entry(target.channel.clone()).or_default() += 1;
                    } else {
                        report.publish_errors += 1;
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            report.elapsed = start.elapsed();
            report
        });
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    /// Stops the flood and returns what it sent.
    pub fn stop(mut self) -> FloodReport {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for Flood {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_noise_packet_decodes_as_its_channel_type() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let targets = mission_channels(&[0, 1, 2]);
        let mut kinds = BTreeMap::new();
        for i in 0..3000 {
            let t = &targets[i % targets.len()];
            let (kind, data) = noise_packet(&mut rng, t);
            *kinds.entry(kind).or_insert(0) += 1;
            let decodes = match t.channel.as_str() {
                c if c.starts_with(channels::POSE.prefix()) => Pose::decode(&data).is_ok(),
                c if c.starts_with(channels::SIM_IMU.prefix()) => ImuSample::decode(&data).is_ok(),
                c if channels::CLOCK.is(c) => SimClock::decode(&data).is_ok(),
                c if channels::FORMATION.is(c) => FormationState::decode(&data).is_ok(),
                c if c.starts_with(channels::SETPOINT.prefix()) => Setpoint::decode(&data).is_ok(),
                _ => false,
            };
            assert!(!decodes, "{kind:?} on {} decoded", t.channel);
        }
        assert_eq!(kinds.len(), 3, "every kind drawn: {kinds:?}");
    }

    #[test]
    fn channel_names_are_valid_lcm_channels() {
        for t in mission_channels(&[0, 17]) {
            assert!(bus::validate_channel(&t.channel).is_ok(), "{}", t.channel);
        }
    }
}
