//! Water disturbance: a seeded current field plus per-robot turbulence.
//!
//! The **field** is a uniform current plus a sum of a few travelling Fourier modes of a
//! stream function `psi(x, y, t) = sum_i a_i / |k_i| sin(k_i . x - w_i t + phi_i)`, so the
//! varying part is divergence-free (water is incompressible) and smooth in space and time.
//! Mode directions, phases and periods are drawn once from the seed.
//!
//! **Turbulence** is an independent three-axis Ornstein-Uhlenbeck process per robot
//! (exact discretisation `x' = a x + s sqrt(1 - a^2) n`, `a = exp(-dt/T)`), i.e. the
//! small-scale eddies one robot feels; its stationary standard deviation and correlation
//! time are configured.
//!
//! Both are evaluated at `update_rate_hz` (default 20 Hz) per robot and held between updates
//! (see [`CurrentConfig::update_rate_hz`]); [`update_interval_steps`] gives the step count.

use crate::error::{check_range, Result};
use crate::rng::{stream, Subsystem, WORLD};
use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Current and turbulence settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurrentConfig {
    /// Uniform current (x, y), m/s.
    pub uniform_in_world_m_s: [f64; 2],
    /// RMS speed of the spatially/temporally varying part, m/s (0 disables it).
    pub varying_rms_m_s: f64,
    /// Typical wavelength of the varying part, m.
    pub wavelength_m: f64,
    /// Typical period of the varying part, s.
    pub period_s: f64,
    /// Number of Fourier modes of the varying part.
    pub num_modes: usize,
    /// Stationary standard deviation of turbulence per horizontal axis, m/s (0 disables).
    pub turbulence_std_m_s: f64,
    /// Vertical turbulence std as a fraction of the horizontal one.
    pub turbulence_vertical_ratio: f64,
    /// Correlation time of turbulence, s.
    pub turbulence_time_constant_s: f64,
    /// How often the water velocity at each robot (field + turbulence) is re-evaluated, Hz
    /// (rounded to whole steps); held in between. The field varies over metres and minutes and
    /// the turbulence over seconds, so 20 Hz loses nothing and saves most of the cost.
    pub update_rate_hz: f64,
}

impl Default for CurrentConfig {
    fn default() -> Self {
        Self {
            uniform_in_world_m_s: [0.01, 0.0],
            varying_rms_m_s: 0.01,
            wavelength_m: 8.0,
            period_s: 120.0,
            num_modes: 4,
            turbulence_std_m_s: 0.005,
            turbulence_vertical_ratio: 0.3,
            turbulence_time_constant_s: 2.0,
            update_rate_hz: 20.0,
        }
    }
}

impl CurrentConfig {
    /// No current and no turbulence at all.
    pub fn still() -> Self {
        Self {
            uniform_in_world_m_s: [0.0, 0.0],
            varying_rms_m_s: 0.0,
            turbulence_std_m_s: 0.0,
            ..Self::default()
        }
    }

    /// Checks all values.
    pub fn validate(&self) -> Result<()> {
        for (i, u) in self.uniform_in_world_m_s.iter().enumerate() {
            check_range(
                &format!("current.uniform_in_world_m_s[{i}]"),
                *u,
                -10.0,
                10.0,
            )?;
        }
        check_range("current.varying_rms_m_s", self.varying_rms_m_s, 0.0, 10.0)?;
        check_range("current.wavelength_m", self.wavelength_m, 1e-3, 1e6)?;
        check_range("current.period_s", self.period_s, 1e-3, 1e9)?;
        check_range("current.num_modes", self.num_modes as f64, 0.0, 64.0)?;
        check_range(
            "current.turbulence_std_m_s",
            self.turbulence_std_m_s,
            0.0,
            10.0,
        )?;
        check_range(
            "current.turbulence_vertical_ratio",
            self.turbulence_vertical_ratio,
            0.0,
            10.0,
        )?;
        check_range("current.update_rate_hz", self.update_rate_hz, 1e-3, 1e6)?;
        check_range(
            "current.turbulence_time_constant_s",
            self.turbulence_time_constant_s,
            1e-3,
            1e6,
        )?;
        Ok(())
    }
}

/// Steps between two water-velocity updates for a step of `dt_us`.
pub fn update_interval_steps(cfg: &CurrentConfig, dt_us: i64) -> u64 {
    (1e6 / cfg.update_rate_hz / dt_us as f64).round().max(1.0) as u64
}

/// One travelling mode of the stream function.
#[derive(Debug, Clone, PartialEq)]
struct Mode {
    /// Velocity direction times amplitude, m/s: perpendicular to the wave vector.
    amp_dir: Vector2<f64>,
    wave_vector_rad_m: Vector2<f64>,
    omega_rad_s: f64,
    phase_rad: f64,
}

/// The deterministic large-scale current.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentField {
    uniform: Vector2<f64>,
    modes: Vec<Mode>,
}

impl CurrentField {
    /// Builds the field, drawing mode parameters from the `seed`'s world stream.
    pub fn new(cfg: &CurrentConfig, seed: u64) -> Self {
        let mut rng = stream(seed, WORLD, Subsystem::CurrentField);
        let n = cfg.num_modes;
        let mut modes = Vec::with_capacity(n);
        if cfg.varying_rms_m_s > 0.0 && n > 0 {
            // Each mode contributes amplitude^2 / 2 to the mean square speed.
            let amp = cfg.varying_rms_m_s * (2.0 / n as f64).sqrt();
            for _ in 0..n {
                let dir: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let scale: f64 = rng.gen_range(0.5..2.0);
                let kmag = std::f64::consts::TAU / (cfg.wavelength_m * scale);
                let k = Vector2::new(dir.cos(), dir.sin()) * kmag;
                let period = cfg.period_s * rng.gen_range(0.5..2.0);
                let phase = rng.gen_range(0.0..std::f64::consts::TAU);
                // u = d psi/dy, v = -d psi/dx  ->  velocity along (k_y, -k_x)/|k|.
                let amp_dir = Vector2::new(k.y, -k.x) / kmag * amp;
                modes.push(Mode {
                    amp_dir,
                    wave_vector_rad_m: k,
                    omega_rad_s: std::f64::consts::TAU / period,
                    phase_rad: phase,
                });
            }
        }
        Self {
            uniform: Vector2::from(cfg.uniform_in_world_m_s),
            modes,
        }
    }

    /// Current velocity (x, y) at a point and time, m/s.
    ///
    /// ```
    /// use sim_backend::current::{CurrentConfig, CurrentField};
    /// use nalgebra::Vector2;
    /// let f = CurrentField::new(&CurrentConfig::default(), 1);
    /// let v = f.velocity_m_s(&Vector2::new(1.0, 2.0), 10.0);
    /// assert!(v.norm() < 0.2);
    /// ```
    #[inline]
    pub fn velocity_m_s(&self, position_in_world_m: &Vector2<f64>, t_s: f64) -> Vector2<f64> {
        let mut v = self.uniform;
        for m in &self.modes {
            let arg =
                m.wave_vector_rad_m.dot(position_in_world_m) - m.omega_rad_s * t_s + m.phase_rad;
            v += m.amp_dir * arg.cos();
        }
        v
    }
}

/// One robot's turbulence process.
#[derive(Debug, Clone)]
pub struct Turbulence {
    value_m_s: Vector3<f64>,
    a: f64,
    scale_h: f64,
    scale_v: f64,
    rng: ChaCha8Rng,
}

impl Turbulence {
    /// A process for `robot` advanced every `dt_s`, started from its stationary distribution.
    pub fn new(cfg: &CurrentConfig, dt_s: f64, seed: u64, robot: u32) -> Self {
        let mut rng = stream(seed, robot, Subsystem::Turbulence);
        let a = (-dt_s / cfg.turbulence_time_constant_s).exp();
        let std_h = cfg.turbulence_std_m_s;
        let std_v = std_h * cfg.turbulence_vertical_ratio;
        let mut value_m_s = Vector3::zeros();
        if std_h > 0.0 {
            value_m_s = Vector3::new(
                std_h * rng.sample::<f64, _>(StandardNormal),
                std_h * rng.sample::<f64, _>(StandardNormal),
                std_v * rng.sample::<f64, _>(StandardNormal),
            );
        }
        let k = (1.0 - a * a).sqrt();
        Self {
            value_m_s,
            a,
            scale_h: std_h * k,
            scale_v: std_v * k,
            rng,
        }
    }

    /// Advances one interval and returns the new turbulent velocity, m/s.
    #[inline]
    pub fn step(&mut self) -> Vector3<f64> {
        if self.scale_h > 0.0 {
            let nx: f64 = self.rng.sample(StandardNormal);
            let ny: f64 = self.rng.sample(StandardNormal);
            let nz: f64 = self.rng.sample(StandardNormal);
            self.value_m_s = self.value_m_s * self.a
                + Vector3::new(self.scale_h * nx, self.scale_h * ny, self.scale_v * nz);
        }
        self.value_m_s
    }

    /// The current turbulent velocity, m/s.
    pub fn value_m_s(&self) -> Vector3<f64> {
        self.value_m_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_is_divergence_free() {
        let f = CurrentField::new(&CurrentConfig::default(), 3);
        let h = 1e-4;
        for &(x, y) in &[(0.0, 0.0), (1.3, -2.0), (5.0, 7.5)] {
            let p = Vector2::new(x, y);
            let dudx = (f.velocity_m_s(&(p + Vector2::new(h, 0.0)), 4.0).x
                - f.velocity_m_s(&(p - Vector2::new(h, 0.0)), 4.0).x)
                / (2.0 * h);
            let dvdy = (f.velocity_m_s(&(p + Vector2::new(0.0, h)), 4.0).y
                - f.velocity_m_s(&(p - Vector2::new(0.0, h)), 4.0).y)
                / (2.0 * h);
            assert!((dudx + dvdy).abs() < 1e-8);
        }
    }

    #[test]
    fn field_rms_matches_config() {
        let cfg = CurrentConfig {
            uniform_in_world_m_s: [0.0, 0.0],
            varying_rms_m_s: 0.05,
            num_modes: 8,
            ..CurrentConfig::default()
        };
        let f = CurrentField::new(&cfg, 11);
        let mut sum2 = 0.0;
        let mut n = 0.0;
        for i in 0..200 {
            for j in 0..200 {
                let p = Vector2::new(i as f64 * 0.37, j as f64 * 0.41);
                sum2 += f.velocity_m_s(&p, (i * j) as f64 * 0.7).norm_squared();
                n += 1.0;
            }
        }
        let rms = (sum2 / n).sqrt();
        assert!((rms - 0.05).abs() < 0.01, "rms {rms}");
    }

    #[test]
    fn still_config_has_no_current() {
        let cfg = CurrentConfig::still();
        let f = CurrentField::new(&cfg, 1);
        assert_eq!(
            f.velocity_m_s(&Vector2::new(3.0, 4.0), 9.0),
            Vector2::zeros()
        );
        let mut t = Turbulence::new(&cfg, 0.01, 1, 0);
        assert_eq!(t.step(), Vector3::zeros());
    }

    #[test]
    fn turbulence_has_configured_std_and_correlation() {
        let cfg = CurrentConfig {
            turbulence_std_m_s: 0.02,
            turbulence_time_constant_s: 1.0,
            ..CurrentConfig::default()
        };
        let dt = 0.01;
        let mut t = Turbulence::new(&cfg, dt, 5, 0);
        let n = 400_000;
        let lag = 100; // 1 s = one time constant
        let mut xs = Vec::with_capacity(n);
        for _ in 0..n {
            xs.push(t.step().x);
        }
        let var = xs.iter().map(|x| x * x).sum::<f64>() / n as f64;
        let cov = xs.windows(lag + 1).map(|w| w[0] * w[lag]).sum::<f64>() / (n - lag) as f64;
        let std = var.sqrt();
        assert!((std - 0.02).abs() < 0.002, "std {std}");
        let rho = cov / var;
        assert!((rho - (-1.0f64).exp()).abs() < 0.08, "rho {rho}");
    }
}
