//! A circular obstacle, the planner's one obstacle shape: grids are inflated from circles
//! ([`crate::inflation`]), fused estimates are circles ([`crate::fusion`]).

use crate::{Error, Result};

/// A circular obstacle in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, world x, m.
    pub x_m: f64,
    /// Centre, world y, m.
    pub y_m: f64,
    /// Radius before inflation, m (>= 0).
    pub radius_m: f64,
}

impl Circle {
    /// Checks that the centre is finite and the radius finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        if !(self.x_m.is_finite() && self.y_m.is_finite()) {
            return Err(Error::InvalidObstacle("centre is not finite".into()));
        }
        if !(self.radius_m.is_finite() && self.radius_m >= 0.0) {
            return Err(Error::InvalidObstacle(format!(
                "bad radius {}",
                self.radius_m
            )));
        }
        Ok(())
    }
}
