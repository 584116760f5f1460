//! The IMU model: noisy, biased rate and acceleration, a slowly wandering heading, and a
//! dead-reckoning position estimate that drifts between occasional fixes.
//!
//! Error processes (all per robot, seeded, advanced once per IMU sample):
//! - gyro and accelerometer: white noise plus a bias that is a first-order Gauss-Markov
//!   (Ornstein-Uhlenbeck) process with a long time constant — a bounded random walk;
//! - heading: a Gauss-Markov error (magnetometer-aided yaw: wanders, stays bounded);
//! - horizontal position: the estimate integrates a velocity error that is a random walk
//!   (the classic dead-reckoning drift, position std growing as t^1.5). Every
//!   `position_fix_interval_s` a fix (surfacing, acoustic beacon) resets the position error to
//!   `position_fix_std_m` and the velocity error to zero. With the interval at 0 the drift is
//!   unbounded. Vertical position is pressure-aided: white noise only.
//!
//! The reported covariance is the model's own: `fix^2 + q^2 tau^3 / 3 + white^2` per horizontal
//! axis, `tau` the time since the last fix.

use crate::dynamics::RigidState;
use crate::error::{check_range, Result};
use crate::rng::{stream, Subsystem};
use hal::ImuReading;
use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// IMU error model settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuConfig {
    /// Sample rate, Hz (rounded to whole sim steps).
    pub sample_rate_hz: f64,
    /// Gyro white noise per sample, rad/s.
    pub gyro_noise_std_rad_s: f64,
    /// Stationary std of the gyro bias, rad/s.
    pub gyro_bias_std_rad_s: f64,
    /// Correlation time of the gyro bias, s.
    pub gyro_bias_time_constant_s: f64,
    /// Accelerometer white noise per sample, m/s^2.
    pub accel_noise_std_m_s2: f64,
    /// Stationary std of the accelerometer bias, m/s^2.
    pub accel_bias_std_m_s2: f64,
    /// Correlation time of the accelerometer bias, s.
    pub accel_bias_time_constant_s: f64,
    /// Stationary std of the heading error, rad.
    pub heading_error_std_rad: f64,
    /// Correlation time of the heading error, s.
    pub heading_error_time_constant_s: f64,
    /// Random-walk intensity of the dead-reckoning velocity error, m/s per sqrt(s).
    pub velocity_walk_m_s_sqrt_s: f64,
    /// Interval between position fixes, s (0 = never: the drift is unbounded). Default 5 s,
    /// with [`Self::position_fix_std_m`] 0.02 m: an acoustic positioning fix (USBL/LBL, or
    /// the tank's camera) as every shoal scenario assumes. With 60 s between fixes the
    /// dead-reckoning error reaches 0.3-0.7 m before each fix, more than any margin a 0.4 m
    /// robot can keep from a pillar in a single-file passage.
    pub position_fix_interval_s: f64,
    /// Position error right after a fix, m (per horizontal axis).
    pub position_fix_std_m: f64,
    /// White noise on every position sample, m.
    pub position_noise_std_m: f64,
    /// White noise on the (pressure-aided) vertical position, m.
    pub vertical_noise_std_m: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 50.0,
            gyro_noise_std_rad_s: 0.003,
            gyro_bias_std_rad_s: 0.002,
            gyro_bias_time_constant_s: 600.0,
            accel_noise_std_m_s2: 0.02,
            accel_bias_std_m_s2: 0.01,
            accel_bias_time_constant_s: 600.0,
            heading_error_std_rad: 0.02,
            heading_error_time_constant_s: 60.0,
            velocity_walk_m_s_sqrt_s: 0.002,
            position_fix_interval_s: 5.0,
            position_fix_std_m: 0.02,
            position_noise_std_m: 0.005,
            vertical_noise_std_m: 0.01,
        }
    }
}

impl ImuConfig {
    /// A perfect IMU: no noise, bias, drift.
    pub fn perfect() -> Self {
        Self {
            gyro_noise_std_rad_s: 0.0,
            gyro_bias_std_rad_s: 0.0,
            accel_noise_std_m_s2: 0.0,
            accel_bias_std_m_s2: 0.0,
            heading_error_std_rad: 0.0,
            velocity_walk_m_s_sqrt_s: 0.0,
            position_fix_std_m: 0.0,
            position_noise_std_m: 0.0,
            vertical_noise_std_m: 0.0,
            ..Self::default()
        }
    }

    /// Checks all values.
    pub fn validate(&self) -> Result<()> {
        check_range("imu.sample_rate_hz", self.sample_rate_hz, 1e-3, 1e6)?;
        for (name, v) in [
            ("imu.gyro_noise_std_rad_s", self.gyro_noise_std_rad_s),
            ("imu.gyro_bias_std_rad_s", self.gyro_bias_std_rad_s),
            ("imu.accel_noise_std_m_s2", self.accel_noise_std_m_s2),
            ("imu.accel_bias_std_m_s2", self.accel_bias_std_m_s2),
            ("imu.heading_error_std_rad", self.heading_error_std_rad),
            (
                "imu.velocity_walk_m_s_sqrt_s",
                self.velocity_walk_m_s_sqrt_s,
            ),
            ("imu.position_fix_interval_s", self.position_fix_interval_s),
            ("imu.position_fix_std_m", self.position_fix_std_m),
            ("imu.position_noise_std_m", self.position_noise_std_m),
            ("imu.vertical_noise_std_m", self.vertical_noise_std_m),
        ] {
            check_range(name, v, 0.0, 1e6)?;
        }
        for (name, v) in [
            (
                "imu.gyro_bias_time_constant_s",
                self.gyro_bias_time_constant_s,
            ),
            (
                "imu.accel_bias_time_constant_s",
                self.accel_bias_time_constant_s,
            ),
            (
                "imu.heading_error_time_constant_s",
                self.heading_error_time_constant_s,
            ),
        ] {
            check_range(name, v, 1e-3, 1e9)?;
        }
        Ok(())
    }
}

/// A Gauss-Markov scalar with exact discretisation.
#[derive(Debug, Clone, Copy)]
struct GaussMarkov {
    value: f64,
    a: f64,
    drive: f64,
}

impl GaussMarkov {
    fn new(std: f64, tau_s: f64, dt_s: f64, rng: &mut ChaCha8Rng) -> Self {
        let a = (-dt_s / tau_s).exp();
        let value = if std > 0.0 {
            std * rng.sample::<f64, _>(StandardNormal)
        } else {
            0.0
        };
        Self {
            value,
            a,
            drive: std * (1.0 - a * a).sqrt(),
        }
    }

    #[inline]
    fn step(&mut self, rng: &mut ChaCha8Rng) -> f64 {
        if self.drive > 0.0 {
            self.value = self.a * self.value + self.drive * rng.sample::<f64, _>(StandardNormal);
        }
        self.value
    }
}

#[inline]
fn noise(rng: &mut ChaCha8Rng, std: f64) -> f64 {
    if std > 0.0 {
        std * rng.sample::<f64, _>(StandardNormal)
    } else {
        0.0
    }
}

/// How many samples a robot's IMU keeps for readers that fall behind.
const BUFFER: usize = 8;

/// One robot's IMU: error state, sample schedule and the buffer of unread samples.
#[derive(Debug, Clone)]
pub struct ImuModel {
    cfg: ImuConfig,
    rng: ChaCha8Rng,
    interval_us: i64,
    next_sample_utime: i64,
    gyro_bias: [GaussMarkov; 3],
    accel_bias: [GaussMarkov; 3],
    heading_error: GaussMarkov,
    velocity_error_m_s: Vector2<f64>,
    position_error_m: Vector2<f64>,
    fix_interval_us: i64,
    last_fix_utime: i64,
    samples: VecDeque<ImuReading>,
    last_returned_utime: i64,
}

impl ImuModel {
    /// The IMU of `robot` in a run with `seed` and sim step `dt_us`. First sample at `start_utime`.
    pub fn new(cfg: &ImuConfig, dt_us: i64, seed: u64, robot: u32, start_utime: i64) -> Self {
        let mut rng = stream(seed, robot, Subsystem::Imu);
        let steps = (1e6 / cfg.sample_rate_hz / dt_us as f64).round().max(1.0) as i64;
        let interval_us = steps * dt_us;
        let dt_s = interval_us as f64 * 1e-6;
        let mut gm = |std, tau| GaussMarkov::new(std, tau, dt_s, &mut rng);
        let gyro_bias = [
            gm(cfg.gyro_bias_std_rad_s, cfg.gyro_bias_time_constant_s),
            gm(cfg.gyro_bias_std_rad_s, cfg.gyro_bias_time_constant_s),
            gm(cfg.gyro_bias_std_rad_s, cfg.gyro_bias_time_constant_s),
        ];
        let accel_bias = [
            gm(cfg.accel_bias_std_m_s2, cfg.accel_bias_time_constant_s),
            gm(cfg.accel_bias_std_m_s2, cfg.accel_bias_time_constant_s),
            gm(cfg.accel_bias_std_m_s2, cfg.accel_bias_time_constant_s),
        ];
        let heading_error = gm(cfg.heading_error_std_rad, cfg.heading_error_time_constant_s);
        let position_error_m = Vector2::new(
            noise(&mut rng, cfg.position_fix_std_m),
            noise(&mut rng, cfg.position_fix_std_m),
        );
        let fix_interval_us = if cfg.position_fix_interval_s > 0.0 {
            ((cfg.position_fix_interval_s * 1e6).round() as i64).max(1)
        } else {
            0
        };
        Self {
            cfg: cfg.clone(),
            rng,
            interval_us,
            next_sample_utime: start_utime,
            gyro_bias,
            accel_bias,
            heading_error,
            velocity_error_m_s: Vector2::zeros(),
            position_error_m,
            fix_interval_us,
            last_fix_utime: start_utime,
            samples: VecDeque::with_capacity(BUFFER),
            last_returned_utime: i64::MIN,
        }
    }

    /// Sample interval, µs.
    pub fn interval_us(&self) -> i64 {
        self.interval_us
    }

    /// The current horizontal dead-reckoning position error, m (for tests and truth views).
    pub fn position_error_m(&self) -> Vector2<f64> {
        self.position_error_m
    }

    /// Called every sim step after integration. Takes a sample when one is due; `store` false
    /// (IMU dropped out) advances the error processes but keeps no sample.
    pub fn update(
        &mut self,
        utime: i64,
        truth: &RigidState,
        accel_in_world_m_s2: &Vector3<f64>,
        store: bool,
    ) {
        if utime < self.next_sample_utime {
            return;
        }
        self.next_sample_utime = utime + self.interval_us;
        let dt_s = self.interval_us as f64 * 1e-6;
        let cfg = &self.cfg;
        let rng = &mut self.rng;

        // Dead-reckoning drift, or a fix.
        if self.fix_interval_us > 0 && utime - self.last_fix_utime >= self.fix_interval_us {
            self.last_fix_utime = utime;
            self.velocity_error_m_s = Vector2::zeros();
            self.position_error_m = Vector2::new(
                noise(rng, cfg.position_fix_std_m),
                noise(rng, cfg.position_fix_std_m),
            );
        } else if cfg.velocity_walk_m_s_sqrt_s > 0.0 {
            let q = cfg.velocity_walk_m_s_sqrt_s * dt_s.sqrt();
            self.velocity_error_m_s += Vector2::new(noise(rng, q), noise(rng, q));
            self.position_error_m += self.velocity_error_m_s * dt_s;
        }
        let heading_err = self.heading_error.step(rng);
        let gb = [
            self.gyro_bias[0].step(rng),
            self.gyro_bias[1].step(rng),
            self.gyro_bias[2].step(rng),
        ];
        let ab = [
            self.accel_bias[0].step(rng),
            self.accel_bias[1].step(rng),
            self.accel_bias[2].step(rng),
        ];
        if !store {
            return;
        }
        let (s, c) = truth.heading_rad.sin_cos();
        let a = accel_in_world_m_s2;
        let accel_body = Vector3::new(c * a.x + s * a.y, -s * a.x + c * a.y, a.z);
        let gn = cfg.gyro_noise_std_rad_s;
        let an = cfg.accel_noise_std_m_s2;
        let angular_rate_in_body_rad_s = Vector3::new(
            gb[0] + noise(rng, gn),
            gb[1] + noise(rng, gn),
            truth.yaw_rate_rad_s + gb[2] + noise(rng, gn),
        );
        let linear_accel_in_body_m_s2 = Vector3::new(
            accel_body.x + ab[0] + noise(rng, an),
            accel_body.y + ab[1] + noise(rng, an),
            accel_body.z + ab[2] + noise(rng, an),
        );
        let pn = cfg.position_noise_std_m;
        let p = truth.position_in_world_m;
        let position_in_world_m = Vector3::new(
            p.x + self.position_error_m.x + noise(rng, pn),
            p.y + self.position_error_m.y + noise(rng, pn),
            p.z + noise(rng, cfg.vertical_noise_std_m),
        );
        let tau = (utime - self.last_fix_utime) as f64 * 1e-6;
        let q2 = cfg.velocity_walk_m_s_sqrt_s.powi(2);
        let var_h = cfg.position_fix_std_m.powi(2) + q2 * tau.powi(3) / 3.0 + pn * pn;
        let var_v = cfg.vertical_noise_std_m.powi(2);
        let position_cov_m2 = Matrix3::from_diagonal(&Vector3::new(var_h, var_h, var_v));
        let heading = truth.heading_rad + heading_err;
        let reading = ImuReading {
            utime,
            orientation_body_to_world: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading),
            angular_rate_in_body_rad_s,
            linear_accel_in_body_m_s2,
            position_in_world_m,
            position_cov_m2,
            quality: 1.0,
        };
        if self.samples.len() == BUFFER {
            self.samples.pop_front();
        }
        self.samples.push_back(reading);
    }

    /// Drops all buffered samples (the IMU went away).
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// The newest sample with `utime <= now_utime` not returned before, if any.
    pub fn read(&mut self, now_utime: i64) -> Option<ImuReading> {
        let newest = self
            .samples
            .iter()
            .rev()
            .find(|s| s.utime <= now_utime && s.utime > self.last_returned_utime)?
            .clone();
        self.last_returned_utime = newest.utime;
        Some(newest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> RigidState {
        RigidState {
            position_in_world_m: Vector3::new(1.0, 2.0, -0.5),
            heading_rad: 0.3,
            yaw_rate_rad_s: 0.1,
            ..RigidState::default()
        }
    }

    #[test]
    fn perfect_imu_reports_truth() {
        let mut m = ImuModel::new(&ImuConfig::perfect(), 10_000, 1, 0, 0);
        let t = truth();
        m.update(0, &t, &Vector3::new(0.1, 0.0, 0.0), true);
        let r = m.read(0).unwrap();
        assert_eq!(r.position_in_world_m, t.position_in_world_m);
        assert!((r.orientation_body_to_world.euler_angles().2 - 0.3).abs() < 1e-12);
        assert!((r.angular_rate_in_body_rad_s.z - 0.1).abs() < 1e-12);
        // world accel along x seen in a body turned by 0.3 rad
        assert!((r.linear_accel_in_body_m_s2.x - 0.1 * 0.3f64.cos()).abs() < 1e-12);
        assert!((r.linear_accel_in_body_m_s2.y + 0.1 * 0.3f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn samples_at_configured_rate_and_read_once() {
        let mut m = ImuModel::new(&ImuConfig::default(), 10_000, 1, 0, 0);
        assert_eq!(m.interval_us(), 20_000);
        let t = truth();
        let mut count = 0;
        for step in 0..100 {
            let u = step * 10_000;
            m.update(u, &t, &Vector3::zeros(), true);
            if m.read(u).is_some() {
                count += 1;
            }
            assert!(m.read(u).is_none(), "a sample is returned once");
        }
        assert_eq!(count, 50);
    }

    #[test]
    fn read_respects_now() {
        let mut m = ImuModel::new(&ImuConfig::default(), 10_000, 1, 0, 0);
        let t = truth();
        m.update(0, &t, &Vector3::zeros(), true);
        m.update(20_000, &t, &Vector3::zeros(), true);
        assert_eq!(m.read(10_000).unwrap().utime, 0);
        assert_eq!(m.read(30_000).unwrap().utime, 20_000);
    }

    #[test]
    fn drift_grows_without_fixes_and_is_bounded_with_them() {
        let no_fix = ImuConfig {
            position_fix_interval_s: 0.0,
            velocity_walk_m_s_sqrt_s: 0.01,
            ..ImuConfig::default()
        };
        let with_fix = ImuConfig {
            position_fix_interval_s: 10.0,
            ..no_fix.clone()
        };
        let t = truth();
        let mut worst_fix: f64 = 0.0;
        let mut sum_no_fix = 0.0;
        for seed in 0..20 {
            let mut a = ImuModel::new(&no_fix, 10_000, seed, 0, 0);
            let mut b = ImuModel::new(&with_fix, 10_000, seed, 0, 0);
            for step in 0..60_000 {
                a.update(step * 10_000, &t, &Vector3::zeros(), false);
                b.update(step * 10_000, &t, &Vector3::zeros(), false);
                worst_fix = worst_fix.max(b.position_error_m().norm());
            }
            sum_no_fix += a.position_error_m().norm();
        }
        // 600 s of drift: std per axis = q sqrt(t^3/3) = 0.01 * sqrt(7.2e7) ~ 85 m.
        assert!(
            sum_no_fix / 20.0 > 20.0,
            "no-fix drift {}",
            sum_no_fix / 20.0
        );
        // 10 s between fixes: std ~ 0.01*sqrt(333) ~ 0.18 m; never near the unfixed case.
        assert!(worst_fix < 2.0, "fixed drift {worst_fix}");
    }
}
