//! [`SimConfig`]: every parameter of a simulated run, with defaults, loadable from TOML.
//!
//! ```
//! let cfg = sim_backend::SimConfig::from_toml_str(r#"
//!     seed = 42
//!     [[robots]]
//!     position_in_world_m = [0.0, 0.0, -1.0]
//!     [[obstacles]]
//!     id = 7
//!     position_in_world_m = [4.0, 0.5]
//!     radius_m = 0.6
//!     appear_at_s = 20.0
//! "#).unwrap();
//! assert_eq!(cfg.robots.len(), 1);
//! assert_eq!(cfg.dt_us, 10_000);
//! ```

use crate::collision::Bounds;
use crate::current::CurrentConfig;
use crate::error::{check_range, Error, Result};
use crate::faults::FaultSpec;
use crate::geometry::GeometryConfig;
use crate::imu_model::ImuConfig;
use crate::obstacle::ObstacleConfig;
use crate::params::SurParams;
use crate::sensing::SensingConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Start pose of one robot. Robot ids are the indices in [`SimConfig::robots`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Start position (x, y, z), m (z up, negative under water).
    pub position_in_world_m: [f64; 3],
    /// Start heading, rad.
    #[serde(default)]
    pub heading_rad: f64,
}

/// The pressure depth sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthSensorConfig {
    /// White noise per reading, m.
    pub noise_std_m: f64,
}

impl Default for DepthSensorConfig {
    fn default() -> Self {
        Self { noise_std_m: 0.005 }
    }
}

/// Everything about a simulated run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Scenario seed; every random stream derives from it.
    pub seed: u64,
    /// Step length, µs (default 10 000 = 10 ms).
    pub dt_us: i64,
    /// Physical parameters, shared by all robots.
    pub params: SurParams,
    /// Thruster geometry (hal's allocation geometry).
    pub geometry: GeometryConfig,
    /// Tank walls or open water.
    pub bounds: Bounds,
    /// Water depth, m: the floor is at z = -depth (none = no floor). The surface is z = 0.
    pub water_depth_m: Option<f64>,
    /// The robots, in id order.
    pub robots: Vec<RobotConfig>,
    /// Obstacles.
    pub obstacles: Vec<ObstacleConfig>,
    /// Current and turbulence.
    pub current: CurrentConfig,
    /// IMU error model.
    pub imu: ImuConfig,
    /// Obstacle feed.
    pub sensing: SensingConfig,
    /// Depth sensor.
    pub depth_sensor: DepthSensorConfig,
    /// Scheduled faults.
    pub faults: Vec<FaultSpec>,
    /// Resolve contacts physically (push-out); off, robots pass through each other and
    /// obstacles, but events are still reported. Walls, floor and surface always hold.
    pub collision_response: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            dt_us: 10_000,
            params: SurParams::default(),
            geometry: GeometryConfig::default(),
            bounds: Bounds::default(),
            water_depth_m: Some(3.0),
            robots: vec![
                RobotConfig {
                    position_in_world_m: [0.0, 0.0, -1.0],
                    heading_rad: 0.0,
                },
                RobotConfig {
                    position_in_world_m: [-1.0, 1.0, -1.0],
                    heading_rad: 0.0,
                },
                RobotConfig {
                    position_in_world_m: [-1.0, -1.0, -1.0],
                    heading_rad: 0.0,
                },
            ],
            obstacles: Vec::new(),
            current: CurrentConfig::default(),
            imu: ImuConfig::default(),
            sensing: SensingConfig::default(),
            depth_sensor: DepthSensorConfig::default(),
            faults: Vec::new(),
            collision_response: true,
        }
    }
}

impl SimConfig {
    /// Parses TOML and validates.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let cfg: SimConfig = toml::from_str(text).map_err(|e| Error::ConfigParse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads a TOML file and validates.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
        Self::from_toml_str(&text)
    }

    /// The config as TOML text.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::Config(e.to_string()))
    }

    /// Replaces the robots by `n` robots on a grid with `spacing_m` between neighbours,
    /// starting at (0, 0), rows along y, at depth 1 m.
    pub fn with_grid_robots(mut self, n: usize, spacing_m: f64) -> Self {
        let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
        self.robots = (0..n)
            .map(|i| RobotConfig {
                position_in_world_m: [
                    (i % cols) as f64 * spacing_m,
                    (i / cols) as f64 * spacing_m,
                    -1.0,
                ],
                heading_rad: 0.0,
            })
            .collect();
        self
    }

    /// Step length, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_us as f64 * 1e-6
    }

    /// Checks every value, including that robots start inside the water.
    pub fn validate(&self) -> Result<()> {
        check_range("dt_us", self.dt_us as f64, 100.0, 1e6)?;
        self.params.validate()?;
        self.geometry.validate()?;
        self.current.validate()?;
        self.imu.validate()?;
        self.sensing.validate()?;
        check_range(
            "depth_sensor.noise_std_m",
            self.depth_sensor.noise_std_m,
            0.0,
            100.0,
        )?;
        if let Some(d) = self.water_depth_m {
            check_range("water_depth_m", d, 2.0 * self.params.radius_m, 1e5)?;
        }
        if let Bounds::Tank {
            min_in_world_m,
            max_in_world_m,
        } = &self.bounds
        {
            for i in 0..2 {
                check_range("bounds.min_in_world_m", min_in_world_m[i], -1e6, 1e6)?;
                check_range("bounds.max_in_world_m", max_in_world_m[i], -1e6, 1e6)?;
                if max_in_world_m[i] - min_in_world_m[i] < 2.0 * self.params.radius_m {
                    return Err(Error::Config("bounds: tank narrower than a robot".into()));
                }
            }
        }
        for (i, r) in self.robots.iter().enumerate() {
            for (j, v) in r.position_in_world_m.iter().enumerate() {
                check_range(
                    &format!("robots[{i}].position_in_world_m[{j}]"),
                    *v,
                    -1e6,
                    1e6,
                )?;
            }
            check_range(
                &format!("robots[{i}].heading_rad"),
                r.heading_rad,
                -1e3,
                1e3,
            )?;
            if r.position_in_world_m[2] > 0.0 {
                return Err(Error::Config(format!(
                    "robots[{i}] starts above the surface"
                )));
            }
        }
        let mut ids: Vec<i32> = self.obstacles.iter().map(|o| o.id).collect();
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) {
            return Err(Error::Config("obstacle ids must be unique".into()));
        }
        for o in &self.obstacles {
            o.validate()?;
        }
        for f in &self.faults {
            f.validate(self.robots.len())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_toml() {
        let cfg = SimConfig::default();
        cfg.validate().unwrap();
        let text = cfg.to_toml_string().unwrap();
        let back = SimConfig::from_toml_str(&text).unwrap();
        assert_eq!(back, cfg);
    }

    #[test]
    fn unknown_fields_and_bad_values_are_errors() {
        assert!(matches!(
            SimConfig::from_toml_str("sed = 3"),
            Err(Error::ConfigParse(_))
        ));
        assert!(matches!(
            SimConfig::from_toml_str("dt_us = 0"),
            Err(Error::Config(_))
        ));
        assert!(SimConfig::from_toml_str("[params]\nmass_kg = -1.0").is_err());
        let dup = r#"
            [[obstacles]]
            id = 1
            position_in_world_m = [1.0, 1.0]
            radius_m = 0.5
            [[obstacles]]
            id = 1
            position_in_world_m = [2.0, 1.0]
            radius_m = 0.5
        "#;
        assert!(SimConfig::from_toml_str(dup).is_err());
    }

    #[test]
    fn open_water_bounds_parse() {
        let cfg = SimConfig::from_toml_str("water_depth_m = 10.0\n[bounds]\nkind = \"open_water\"")
            .unwrap();
        assert_eq!(cfg.bounds, Bounds::OpenWater);
    }

    #[test]
    fn grid_layout() {
        let cfg = SimConfig::default().with_grid_robots(50, 1.0);
        assert_eq!(cfg.robots.len(), 50);
        assert_eq!(cfg.robots[49].position_in_world_m, [1.0, 6.0, -1.0]);
    }
}
