//! From a [`Scenario`] to the configurations of the sim, the drivers, the planner and the
//! formation node.

use crate::Context;
use driver::DriverConfig;
use formation::config::FormationConfig;
use planner::config::PlannerConfig;
use planner::grid::GridConfig;
use sim_backend::collision::Bounds;
use sim_backend::config::RobotConfig;
use sim_backend::params::sphere_volume_m3;
use sim_backend::{ObstacleConfig, SimConfig, SurParams};

use crate::scenario::{Scenario, WorldKind};

/// Goal and start z, m (negative under water).
pub fn mission_z_m(s: &Scenario) -> f64 {
    -s.goal.depth_m
}

/// The mission's `SHOAL_GOAL` (utime set when published).
pub fn goal_msg(s: &Scenario) -> lcm_types::shoal::Goal {
    lcm_types::shoal::Goal {
        utime: 0,
        position_in_world_m: [s.goal.position_m[0], s.goal.position_m[1], mission_z_m(s)],
        tolerance_m: s.goal.tolerance_m,
    }
}

/// `SHOAL_TRUTH` is published every this many sim steps (`run.truth_rate_hz`).
pub fn truth_every_steps(s: &Scenario) -> u64 {
    ((1e6 / s.run.truth_rate_hz / dt_us(s) as f64).round() as u64).max(1)
}

/// Sim step, µs.
pub fn dt_us(s: &Scenario) -> i64 {
    ((s.run.step_s * 1e6).round() as i64).max(1)
}

/// Physical parameters of a neutrally buoyant sphere of the scenario's radius.
pub fn sur_params(s: &Scenario) -> SurParams {
    let d = SurParams::default();
    let r = s.robot.radius_m;
    let mass = d.water_density_kg_m3 * sphere_volume_m3(r);
    SurParams {
        radius_m: r,
        mass_kg: mass,
        yaw_inertia_kg_m2: 0.4 * mass * r * r,
        ..d
    }
}

/// The simulator's configuration for `seed`.
pub fn sim_config(s: &Scenario, seed: u64) -> SimConfig {
    let params = sur_params(s);
    let z = mission_z_m(s);
    let geometry = sim_backend::geometry::GeometryConfig {
        mount_radius_m: s.robot.radius_m,
        ..Default::default()
    };
    SimConfig {
        seed,
        dt_us: dt_us(s),
        params,
        geometry,
        bounds: match s.world.kind {
            WorldKind::Tank => Bounds::Tank {
                min_in_world_m: s.world.min_m,
                max_in_world_m: s.world.max_m,
            },
            WorldKind::OpenWater => Bounds::OpenWater,
        },
        water_depth_m: Some(s.world.water_depth_m),
        robots: s
            .robots_by_id()
            .iter()
            .map(|r| RobotConfig {
                position_in_world_m: [r.start_m[0], r.start_m[1], z],
                heading_rad: r.heading_rad,
            })
            .collect(),
        obstacles: s
            .obstacles
            .iter()
            .map(|o| ObstacleConfig {
                id: o.id,
                position_in_world_m: o.position_m,
                radius_m: o.radius_m,
                appear_at_s: o.appear_at_s,
                vanish_at_s: o.vanish_at_s,
            })
            .collect(),
        current: s.current.clone(),
        imu: s.imu.clone(),
        sensing: s.sensing.clone(),
        // Fault times and targets drawn for this seed (a resolved scenario stays as it is).
        faults: s
            .for_seed(seed)
            .faults
            .iter()
            .map(|f| sim_backend::FaultSpec {
                robot: f.robot.id().and_then(|id| s.robot_index(id)).unwrap_or(0),
                at_s: f.at_s.min_s(),
                until_s: f.until_s,
                fault: f.sim_kind(),
            })
            .collect(),
        ..SimConfig::default()
    }
}

/// The driver configuration of robot `id`.
pub fn driver_config(s: &Scenario, id: i32) -> DriverConfig {
    let p = sur_params(s);
    let mut c = DriverConfig::new(id);
    c.setpoint_timeout_us = (s.robot.setpoint_timeout_s * 1e6).round() as i64;
    c.geometry.mount_radius_m = s.robot.radius_m;
    c.safety.hull_radius_m = s.robot.radius_m;
    if s.world.kind == crate::scenario::WorldKind::Tank {
        c.safety.walls_m = Some((s.world.min_m, s.world.max_m));
    }
    c.control.mass_kg = p.mass_kg * (1.0 + p.added_mass_coefficient);
    c.control.yaw_inertia_kg_m2 = p.yaw_inertia_kg_m2 + p.yaw_added_inertia_kg_m2;
    if let Some(g) = s.robot.position_gain_1_s {
        c.control.position_gain_1_s = g;
    }
    if let Some(g) = s.robot.velocity_gain_1_s {
        c.control.velocity_gain_1_s = g;
    }
    c
}

/// The planner node's configuration.
pub fn planner_config(s: &Scenario) -> PlannerConfig {
    let (min, max) = s.map_bounds();
    let p = &s.planner;
    let mut c = PlannerConfig::with_grid(GridConfig {
        x_min_m: min[0],
        x_max_m: max[0],
        y_min_m: min[1],
        y_max_m: max[1],
        resolution_m: s.world.cell_size_m,
        robot_radius_m: p.robot_radius_m.unwrap_or(s.robot.radius_m),
        safety_margin_m: p.safety_margin_m,
    });
    c.leader_id = s.first_leader();
    c.command_leader_before_formation = s.formation.is_none();
    if let Some(v) = p.lookahead_m {
        c.lookahead_m = v;
    }
    if let Some(v) = p.off_path_tolerance_m {
        c.off_path_tolerance_m = v;
    }
    if let Some(v) = p.max_speed_m_s {
        c.max_speed_m_s = v;
    }
    if let Some(v) = p.faulty_robot_radius_m {
        c.faulty_robot_radius_m = v;
    } else {
        c.faulty_robot_radius_m = s.robot.radius_m;
    }
    if let Some(v) = p.path_repeat_s {
        c.path_repeat_s = v;
    }
    if let Some(v) = p.setpoint_period_s {
        c.setpoint_period_s = v;
    }
    c
}

/// The formation node's configuration (team = every robot by id unless the scenario lists it).
pub fn formation_config(s: &Scenario) -> Option<FormationConfig> {
    let mut f = s.formation.clone()?;
    if f.robot_ids.is_empty() {
        f.robot_ids = s.robots_by_id().iter().map(|r| r.id).collect();
    }
    Some(f)
}

/// Checks the assembled configurations (the crates' own validation).
pub fn check(s: &Scenario) -> crate::Result<()> {
    sim_config(s, s.seed)
        .validate()
        .context("simulator configuration")?;
    planner_config(s)
        .validate()
        .context("planner configuration")?;
    for r in &s.robots {
        driver_config(s, r.id)
            .validate()
            .with_context(|| format!("driver configuration of robot {}", r.id))?;
    }
    if let Some(f) = formation_config(s) {
        f.validate().context("formation configuration")?;
    }
    Ok(())
}
