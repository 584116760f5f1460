//! Physical parameters of one SUR ([`SurParams`]) and the numbers derived from them.
//!
//! The robot is the spherical underwater robot of the paper: a 0.4 m sphere with four vectored
//! water-jet thrusters, each pointed by two servos. Values below are either computed from the
//! geometry (mass, added mass, drag area), taken from textbook fluid mechanics (sphere drag
//! coefficient, added-mass coefficient), or engineering estimates for a robot of this size;
//! each field says which.

use crate::error::{check_range, Result};
use serde::{Deserialize, Serialize};

/// Physical parameters of one SUR. All SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurParams {
    /// Hull radius, m. The SUR is a 0.4 m diameter sphere.
    pub radius_m: f64,
    /// Water density, kg/m^3. Fresh water in a lab tank (sea water would be ~1025).
    pub water_density_kg_m3: f64,
    /// Dry mass, kg. Default: neutrally buoyant, `rho * 4/3 pi r^3` = 33.51 kg (the robot is
    /// ballasted to neutral buoyancy). Set lower to model a light hull; the difference to the
    /// displaced mass then becomes a net upward force (see [`SurParams::net_buoyancy_n`]).
    pub mass_kg: f64,
    /// Added-mass coefficient: added mass = coefficient x displaced mass. 0.5 is the
    /// potential-flow value for a sphere (any direction), e.g. Newman, *Marine Hydrodynamics*,
    /// section 4.11.
    pub added_mass_coefficient: f64,
    /// Quadratic drag coefficient on the frontal area pi r^2. 0.47 is the classic value for a
    /// smooth sphere at 1e3 < Re < 2e5 (Hoerner, *Fluid-Dynamic Drag*); at 0.1-0.3 m/s the
    /// SUR's Reynolds number is 4e4-1.2e5, inside that band.
    pub drag_coefficient: f64,
    /// Linear drag, N s/m: viscous skin friction plus the thruster housings, small next to the
    /// quadratic term above ~0.05 m/s. Engineering estimate; it keeps very slow motion damped.
    pub linear_drag_n_s_m: f64,
    /// Yaw moment of inertia, kg m^2. Default: uniform solid sphere, 2/5 m r^2 = 0.536.
    pub yaw_inertia_kg_m2: f64,
    /// Added yaw inertia, kg m^2. Zero for a sphere in potential flow (rotation displaces no
    /// fluid); kept as a knob for hulls with appendages.
    pub yaw_added_inertia_kg_m2: f64,
    /// Quadratic yaw drag, N m s^2/rad^2. Estimate: four thruster housings of ~20 cm^2 at the
    /// hull radius, each with Cd ~ 1: 4 x 0.5 rho Cd a r^3 = 0.032.
    pub yaw_quadratic_drag_n_m_s2: f64,
    /// Linear yaw drag, N m s/rad (skin friction of the rotating hull). Estimate.
    pub yaw_linear_drag_n_m_s: f64,
    /// Time constant of the first-order lag from a thrust command to the thrust a water-jet
    /// pump produces, s (motor and jet spin-up). Estimate for small pump-jet thrusters.
    pub thruster_time_constant_s: f64,
    /// Time constant of each servo's first-order lag, s.
    pub servo_time_constant_s: f64,
    /// Servo slew-rate limit, rad/s. Waterproof micro servos are rated ~0.12 s/60 deg
    /// (8.7 rad/s) unloaded; derated for the water load.
    pub servo_max_rate_rad_s: f64,
    /// Motor current at zero thrust, A (electronics and idle).
    pub motor_idle_current_a: f64,
    /// Motor current at the thruster's maximum thrust, A. Current in between follows |T|^1.5 (thrust ~ w^2,
    /// shaft power ~ w^3).
    pub motor_max_current_a: f64,
    /// Gravitational acceleration, m/s^2.
    pub gravity_m_s2: f64,
    /// Extra constant vertical force, N (positive up): trim error of the ballast.
    pub trim_force_n: f64,
}

impl Default for SurParams {
    fn default() -> Self {
        let radius_m = 0.2;
        let rho = 1000.0;
        Self {
            radius_m,
            water_density_kg_m3: rho,
            mass_kg: rho * sphere_volume_m3(radius_m),
            added_mass_coefficient: 0.5,
            drag_coefficient: 0.47,
            linear_drag_n_s_m: 1.0,
            yaw_inertia_kg_m2: 0.4 * rho * sphere_volume_m3(radius_m) * radius_m * radius_m,
            yaw_added_inertia_kg_m2: 0.0,
            yaw_quadratic_drag_n_m_s2: 0.032,
            yaw_linear_drag_n_m_s: 0.02,
            thruster_time_constant_s: 0.1,
            servo_time_constant_s: 0.05,
            servo_max_rate_rad_s: 6.0,
            motor_idle_current_a: 0.1,
            motor_max_current_a: 2.0,
            gravity_m_s2: 9.81,
            trim_force_n: 0.0,
        }
    }
}

/// Volume of a sphere of radius `r`, m^3.
///
/// ```
/// let v = sim_backend::params::sphere_volume_m3(0.2);
/// assert!((v - 0.033510).abs() < 1e-6);
/// ```
pub fn sphere_volume_m3(radius_m: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3)
}

impl SurParams {
    /// Checks every value is finite and physically sensible.
    pub fn validate(&self) -> Result<()> {
        check_range("params.radius_m", self.radius_m, 1e-3, 10.0)?;
        check_range(
            "params.water_density_kg_m3",
            self.water_density_kg_m3,
            1.0,
            2000.0,
        )?;
        check_range("params.mass_kg", self.mass_kg, 1e-3, 1e5)?;
        check_range(
            "params.added_mass_coefficient",
            self.added_mass_coefficient,
            0.0,
            10.0,
        )?;
        check_range("params.drag_coefficient", self.drag_coefficient, 0.0, 10.0)?;
        check_range("params.linear_drag_n_s_m", self.linear_drag_n_s_m, 0.0, 1e4)?;
        check_range(
            "params.yaw_inertia_kg_m2",
            self.yaw_inertia_kg_m2,
            1e-6,
            1e4,
        )?;
        check_range(
            "params.yaw_added_inertia_kg_m2",
            self.yaw_added_inertia_kg_m2,
            0.0,
            1e4,
        )?;
        check_range(
            "params.yaw_quadratic_drag_n_m_s2",
            self.yaw_quadratic_drag_n_m_s2,
            0.0,
            1e4,
        )?;
        check_range(
            "params.yaw_linear_drag_n_m_s",
            self.yaw_linear_drag_n_m_s,
            0.0,
            1e4,
        )?;
        check_range(
            "params.thruster_time_constant_s",
            self.thruster_time_constant_s,
            0.0,
            100.0,
        )?;
        check_range(
            "params.servo_time_constant_s",
            self.servo_time_constant_s,
            0.0,
            100.0,
        )?;
        check_range(
            "params.servo_max_rate_rad_s",
            self.servo_max_rate_rad_s,
            1e-3,
            1e3,
        )?;
        check_range(
            "params.motor_idle_current_a",
            self.motor_idle_current_a,
            0.0,
            1e3,
        )?;
        check_range(
            "params.motor_max_current_a",
            self.motor_max_current_a,
            0.0,
            1e3,
        )?;
        check_range("params.gravity_m_s2", self.gravity_m_s2, 0.0, 100.0)?;
        check_range("params.trim_force_n", self.trim_force_n, -1e4, 1e4)?;
        Ok(())
    }

    /// Displaced water mass, kg.
    pub fn displaced_mass_kg(&self) -> f64 {
        self.water_density_kg_m3 * sphere_volume_m3(self.radius_m)
    }

    /// Mass plus added mass, kg: what a force accelerates.
    pub fn effective_mass_kg(&self) -> f64 {
        self.mass_kg + self.added_mass_coefficient * self.displaced_mass_kg()
    }

    /// Yaw inertia plus added yaw inertia, kg m^2.
    pub fn effective_yaw_inertia_kg_m2(&self) -> f64 {
        self.yaw_inertia_kg_m2 + self.yaw_added_inertia_kg_m2
    }

    /// Frontal area pi r^2, m^2.
    pub fn frontal_area_m2(&self) -> f64 {
        std::f64::consts::PI * self.radius_m * self.radius_m
    }

    /// k in F_drag = k |u| u: 1/2 rho Cd A, kg/m.
    pub fn quadratic_drag_kg_m(&self) -> f64 {
        0.5 * self.water_density_kg_m3 * self.drag_coefficient * self.frontal_area_m2()
    }

    /// Net vertical force at rest, N (positive up): buoyancy - weight + trim.
    pub fn net_buoyancy_n(&self) -> f64 {
        (self.displaced_mass_kg() - self.mass_kg) * self.gravity_m_s2 + self.trim_force_n
    }

    /// Steady speed under a constant force `force_n` along one axis, m/s: the positive root
    /// of `k v^2 + b v = F` (k = [`Self::quadratic_drag_kg_m`], b = linear drag).
    pub fn terminal_speed_m_s(&self, force_n: f64) -> f64 {
        let k = self.quadratic_drag_kg_m();
        let b = self.linear_drag_n_s_m;
        let f = force_n.abs();
        let v = if k > 0.0 {
            (-b + (b * b + 4.0 * k * f).sqrt()) / (2.0 * k)
        } else if b > 0.0 {
            f / b
        } else {
            f64::INFINITY
        };
        v.copysign(force_n)
    }

    /// Motor current for a produced thrust, A, given the thruster's maximum thrust.
    pub fn motor_current_a(&self, thrust_n: f64, max_thrust_n: f64) -> f64 {
        if max_thrust_n <= 0.0 {
            return self.motor_idle_current_a;
        }
        let x = (thrust_n.abs() / max_thrust_n).min(1.0);
        self.motor_idle_current_a
            + (self.motor_max_current_a - self.motor_idle_current_a) * x.powf(1.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_neutral() {
        let p = SurParams::default();
        p.validate().unwrap();
        assert!((p.mass_kg - 33.51).abs() < 0.01);
        assert!(p.net_buoyancy_n().abs() < 1e-9);
        assert!((p.effective_mass_kg() - 1.5 * p.mass_kg).abs() < 1e-9);
    }

    #[test]
    fn terminal_speed_solves_the_balance() {
        let p = SurParams::default();
        for f in [0.1, 1.0, 4.0, -2.0] {
            let v = p.terminal_speed_m_s(f);
            let drag = p.quadratic_drag_kg_m() * v.abs() * v + p.linear_drag_n_s_m * v;
            assert!((drag - f).abs() < 1e-9, "f={f} v={v}");
        }
    }

    #[test]
    fn light_hull_floats() {
        let p = SurParams {
            mass_kg: 30.0,
            ..SurParams::default()
        };
        assert!(p.net_buoyancy_n() > 30.0);
    }

    #[test]
    fn validate_rejects_nan() {
        let p = SurParams {
            drag_coefficient: f64::NAN,
            ..SurParams::default()
        };
        assert!(p.validate().is_err());
    }
}
