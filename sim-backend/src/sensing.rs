//! Obstacle sensing: the short-range obstacle link of the paper, which tells a robot the
//! position and size of nearby obstacles.
//!
//! At `scan_rate_hz` each robot checks every present obstacle; one whose **edge** is within
//! `range_m` of the robot's centre is detected, unless the report is dropped (probability
//! `dropout_probability`, independently per obstacle and scan). A detection becomes a report
//! with Gaussian noise on centre and radius, stamped with the scan time, and is delivered
//! after a latency uniform in `latency_s ± latency_jitter_s`. Reports are delivered in order
//! of arrival; the queue holds at most `queue_capacity` undelivered and unread reports (the
//! oldest are dropped and counted).

use crate::error::{check_range, Result};
use crate::obstacle::Obstacle;
use crate::rng::{stream, Subsystem};
use hal::ObstacleReading;
use nalgebra::Vector2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Obstacle feed settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingConfig {
    /// Off switch for the whole feed.
    pub enabled: bool,
    /// Detection range from the robot's centre to the obstacle's edge, m.
    pub range_m: f64,
    /// Scans per second (at most one report per obstacle per scan).
    pub scan_rate_hz: f64,
    /// Mean delivery latency, s.
    pub latency_s: f64,
    /// Half-width of the uniform latency jitter, s.
    pub latency_jitter_s: f64,
    /// Probability that one detection is lost.
    pub dropout_probability: f64,
    /// Std of the reported centre per axis, m.
    pub position_noise_std_m: f64,
    /// Std of the reported radius, m (reported radius never below 0).
    pub radius_noise_std_m: f64,
    /// Undelivered or unread reports kept per robot.
    pub queue_capacity: usize,
}

impl Default for SensingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            range_m: 2.0,
            scan_rate_hz: 10.0,
            latency_s: 0.15,
            latency_jitter_s: 0.05,
            dropout_probability: 0.1,
            position_noise_std_m: 0.03,
            radius_noise_std_m: 0.01,
            queue_capacity: 256,
        }
    }
}

impl SensingConfig {
    /// Checks all values.
    pub fn validate(&self) -> Result<()> {
        check_range("sensing.range_m", self.range_m, 0.0, 1e6)?;
        check_range("sensing.scan_rate_hz", self.scan_rate_hz, 1e-3, 1e6)?;
        check_range("sensing.latency_s", self.latency_s, 0.0, 1e3)?;
        check_range(
            "sensing.latency_jitter_s",
            self.latency_jitter_s,
            0.0,
            self.latency_s,
        )?;
        check_range(
            "sensing.dropout_probability",
            self.dropout_probability,
            0.0,
            1.0,
        )?;
        check_range(
            "sensing.position_noise_std_m",
            self.position_noise_std_m,
            0.0,
            1e3,
        )?;
        check_range(
            "sensing.radius_noise_std_m",
            self.radius_noise_std_m,
            0.0,
            1e3,
        )?;
        check_range(
            "sensing.queue_capacity",
            self.queue_capacity as f64,
            1.0,
            1e7,
        )?;
        Ok(())
    }
}

/// Counters of one robot's sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensingStats {
    /// Scans performed.
    pub scans: u64,
    /// Obstacles in range, summed over scans.
    pub in_range: u64,
    /// Of those, detections lost to dropout.
    pub dropped: u64,
    /// Reports queued for delivery.
    pub queued: u64,
    /// Reports lost because the queue was full.
    pub overflowed: u64,
}

#[derive(Debug, Clone, PartialEq)]
struct Pending {
    deliver_utime: i64,
    reading: ObstacleReading,
}

/// One robot's obstacle sensor.
#[derive(Debug, Clone)]
pub struct ObstacleSensor {
    cfg: SensingConfig,
    rng: ChaCha8Rng,
    interval_us: i64,
    next_scan_utime: i64,
    pending: VecDeque<Pending>,
    stats: SensingStats,
}

impl ObstacleSensor {
    /// The sensor of `robot`; first scan at `start_utime`, scans on whole steps of `dt_us`.
    pub fn new(cfg: &SensingConfig, dt_us: i64, seed: u64, robot: u32, start_utime: i64) -> Self {
        let steps = (1e6 / cfg.scan_rate_hz / dt_us as f64).round().max(1.0) as i64;
        Self {
            cfg: cfg.clone(),
            rng: stream(seed, robot, Subsystem::Sensing),
            interval_us: steps * dt_us,
            next_scan_utime: start_utime,
            pending: VecDeque::new(),
            stats: SensingStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> SensingStats {
        self.stats
    }

    /// Scan interval, µs.
    pub fn interval_us(&self) -> i64 {
        self.interval_us
    }

    /// Called every step; scans when one is due. `silent` (feed fault) skips the scan.
    pub fn update(
        &mut self,
        utime: i64,
        robot_position_in_world_m: &Vector2<f64>,
        obstacles: &[Obstacle],
        silent: bool,
    ) {
        if !self.cfg.enabled || utime < self.next_scan_utime {
            return;
        }
        self.next_scan_utime = utime + self.interval_us;
        if silent {
            return;
        }
        self.stats.scans += 1;
        let cfg = &self.cfg;
        for o in obstacles {
            if !o.present_at(utime) {
                continue;
            }
            let edge_m = (o.center_in_world_m - robot_position_in_world_m).norm() - o.radius_m;
            if edge_m > cfg.range_m {
                continue;
            }
            self.stats.in_range += 1;
            if cfg.dropout_probability > 0.0 && self.rng.gen::<f64>() < cfg.dropout_probability {
                self.stats.dropped += 1;
                continue;
            }
            let jitter = if cfg.latency_jitter_s > 0.0 {
                self.rng
                    .gen_range(-cfg.latency_jitter_s..=cfg.latency_jitter_s)
            } else {
                0.0
            };
            let latency_us = ((cfg.latency_s + jitter) * 1e6).round().max(0.0) as i64;
            let n = |rng: &mut ChaCha8Rng, std: f64| {
                if std > 0.0 {
                    std * rng.sample::<f64, _>(StandardNormal)
                } else {
                    0.0
                }
            };
            let dx = n(&mut self.rng, cfg.position_noise_std_m);
            let dy = n(&mut self.rng, cfg.position_noise_std_m);
            let dr = n(&mut self.rng, cfg.radius_noise_std_m);
            let reading = ObstacleReading {
                utime,
                obstacle_id: o.id,
                position_in_world_m: o.center_in_world_m + Vector2::new(dx, dy),
                radius_m: (o.radius_m + dr).max(0.0),
            };
            let p = Pending {
                deliver_utime: utime.saturating_add(latency_us),
                reading,
            };
            // Insert by delivery time, after equal times (stable, deterministic).
            let at = self
                .pending
                .iter()
                .rposition(|q| q.deliver_utime <= p.deliver_utime)
                .map_or(0, |i| i + 1);
            self.pending.insert(at, p);
            self.stats.queued += 1;
            if self.pending.len() > cfg.queue_capacity {
                self.pending.pop_front();
                self.stats.overflowed += 1;
            }
        }
    }

    /// Drops everything undelivered (the link went down).
    pub fn clear(&mut self) {
        self.pending.clear();
    }

    /// All reports delivered by `now_utime` and not returned before, in delivery order.
    pub fn poll(&mut self, now_utime: i64) -> Vec<ObstacleReading> {
        let mut out = Vec::new();
        while let Some(front) = self.pending.front() {
            if front.deliver_utime > now_utime {
                break;
            }
            if let Some(p) = self.pending.pop_front() {
                out.push(p.reading);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obstacle(id: i32, x: f64, r: f64) -> Obstacle {
        Obstacle {
            id,
            center_in_world_m: Vector2::new(x, 0.0),
            radius_m: r,
            appear_utime: 0,
            vanish_utime: None,
        }
    }

    fn exact() -> SensingConfig {
        SensingConfig {
            latency_jitter_s: 0.0,
            dropout_probability: 0.0,
            position_noise_std_m: 0.0,
            radius_noise_std_m: 0.0,
            ..SensingConfig::default()
        }
    }

    #[test]
    fn range_is_to_the_edge() {
        let mut s = ObstacleSensor::new(&exact(), 10_000, 1, 0, 0);
        let obs = [obstacle(1, 2.4, 0.5), obstacle(2, 2.6, 0.5)];
        s.update(0, &Vector2::zeros(), &obs, false);
        let got = s.poll(1_000_000);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].obstacle_id, 1);
        assert_eq!(got[0].radius_m, 0.5);
        assert_eq!(got[0].utime, 0);
    }

    #[test]
    fn latency_delays_delivery() {
        let mut s = ObstacleSensor::new(&exact(), 10_000, 1, 0, 0);
        s.update(0, &Vector2::zeros(), &[obstacle(1, 1.0, 0.2)], false);
        assert!(s.poll(149_999).is_empty());
        assert_eq!(s.poll(150_000).len(), 1);
        assert!(s.poll(10_000_000).is_empty());
    }

    #[test]
    fn silent_feed_reports_nothing() {
        let mut s = ObstacleSensor::new(&exact(), 10_000, 1, 0, 0);
        s.update(0, &Vector2::zeros(), &[obstacle(1, 1.0, 0.2)], true);
        assert!(s.poll(1_000_000).is_empty());
        assert_eq!(s.stats().scans, 0);
    }

    #[test]
    fn queue_is_bounded() {
        let cfg = SensingConfig {
            queue_capacity: 5,
            ..exact()
        };
        let mut s = ObstacleSensor::new(&cfg, 10_000, 1, 0, 0);
        let obs: Vec<_> = (0..3).map(|i| obstacle(i, 1.0, 0.2)).collect();
        for k in 0..10 {
            s.update(k * 100_000, &Vector2::zeros(), &obs, false);
        }
        assert_eq!(s.stats().overflowed, 25);
        assert_eq!(s.poll(i64::MAX).len(), 5);
    }
}
