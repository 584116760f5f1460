//! Circular obstacles (vertical pillars, full water depth) that may appear and vanish at
//! scheduled times.

use crate::error::{check_range, Error, Result};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// One obstacle as configured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Identity, reported by the obstacle feed; unique within a world.
    pub id: i32,
    /// Centre (x, y), m.
    pub position_in_world_m: [f64; 2],
    /// Radius, m.
    pub radius_m: f64,
    /// Sim time the obstacle appears, s (0 = present from the start).
    #[serde(default)]
    pub appear_at_s: f64,
    /// Sim time it vanishes, s (none = stays).
    #[serde(default)]
    pub vanish_at_s: Option<f64>,
}

impl ObstacleConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let name = format!("obstacles[id={}]", self.id);
        check_range(&format!("{name}.x"), self.position_in_world_m[0], -1e6, 1e6)?;
        check_range(&format!("{name}.y"), self.position_in_world_m[1], -1e6, 1e6)?;
        check_range(&format!("{name}.radius_m"), self.radius_m, 1e-3, 1e4)?;
        check_range(&format!("{name}.appear_at_s"), self.appear_at_s, 0.0, 1e9)?;
        if let Some(v) = self.vanish_at_s {
            check_range(&format!("{name}.vanish_at_s"), v, 0.0, 1e9)?;
            if v <= self.appear_at_s {
                return Err(Error::Config(format!("{name}: vanish_at_s <= appear_at_s")));
            }
        }
        Ok(())
    }
}

/// An obstacle in the running world.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Identity from the config, reported by the obstacle feed.
    pub id: i32,
    /// Centre (x east, y north) in the world frame, m.
    pub center_in_world_m: Vector2<f64>,
    /// Radius of the pillar, m.
    pub radius_m: f64,
    /// First sim time it exists, µs.
    pub appear_utime: i64,
    /// First sim time it no longer exists, µs.
    pub vanish_utime: Option<i64>,
}

impl Obstacle {
    /// From a (validated) config.
    pub fn from_config(c: &ObstacleConfig) -> Self {
        Self {
            id: c.id,
            center_in_world_m: Vector2::from(c.position_in_world_m),
            radius_m: c.radius_m,
            appear_utime: (c.appear_at_s * 1e6).round() as i64,
            vanish_utime: c.vanish_at_s.map(|v| (v * 1e6).round() as i64),
        }
    }

    /// True when the obstacle exists at `utime`.
    ///
    /// ```
    /// use sim_backend::obstacle::{Obstacle, ObstacleConfig};
    /// let o = Obstacle::from_config(&ObstacleConfig {
    ///     id: 1, position_in_world_m: [0.0, 0.0], radius_m: 0.5,
    ///     appear_at_s: 10.0, vanish_at_s: Some(20.0),
    /// });
    /// assert!(!o.present_at(9_999_999) && o.present_at(10_000_000) && !o.present_at(20_000_000));
    /// ```
    pub fn present_at(&self, utime: i64) -> bool {
        utime >= self.appear_utime && self.vanish_utime.is_none_or(|v| utime < v)
    }
}
