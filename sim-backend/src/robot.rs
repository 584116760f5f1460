//! One simulated robot: its rigid-body state, actuators, faults and private sensor models.

use crate::actuators::Actuators;
use crate::config::{RobotConfig, SimConfig};
use crate::current::{update_interval_steps, Turbulence};
use crate::dynamics::{wrap_angle_rad, RigidState};
use crate::faults::FaultState;
use crate::imu_model::ImuModel;
use crate::rng::{stream, Subsystem};
use crate::sensing::ObstacleSensor;
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

/// Command counters of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CommandCounters {
    /// Commands refused (non-finite values).
    pub rejected: u64,
    /// Commands accepted with at least one value saturated or clamped.
    pub saturated: u64,
    /// Commands accepted.
    pub accepted: u64,
}

/// One robot inside the [`crate::World`].
#[derive(Debug, Clone)]
pub struct RobotSim {
    /// Ground-truth state.
    pub state: RigidState,
    /// Thrusters and servos.
    pub actuators: Actuators,
    /// Active faults.
    pub faults: FaultState,
    /// Acceleration over the last step, world frame, m/s^2 (what the IMU senses).
    pub accel_in_world_m_s2: Vector3<f64>,
    /// Water velocity the robot feels (current + turbulence), m/s; refreshed at the
    /// current's update rate.
    pub water_velocity_in_world_m_s: Vector3<f64>,
    /// Command counters.
    pub commands: CommandCounters,
    pub(crate) turbulence: Turbulence,
    pub(crate) imu: ImuModel,
    pub(crate) sensor: ObstacleSensor,
    pub(crate) depth_rng: ChaCha8Rng,
}

impl RobotSim {
    /// Robot `index` of `cfg` at sim time `start_utime`.
    pub fn new(cfg: &SimConfig, index: u32, start: &RobotConfig, start_utime: i64) -> Self {
        let state = RigidState {
            position_in_world_m: Vector3::from(start.position_in_world_m),
            velocity_in_world_m_s: Vector3::zeros(),
            heading_rad: wrap_angle_rad(start.heading_rad),
            yaw_rate_rad_s: 0.0,
        };
        Self {
            state,
            actuators: Actuators::default(),
            faults: FaultState::default(),
            accel_in_world_m_s2: Vector3::zeros(),
            water_velocity_in_world_m_s: Vector3::zeros(),
            commands: CommandCounters::default(),
            turbulence: Turbulence::new(
                &cfg.current,
                update_interval_steps(&cfg.current, cfg.dt_us) as f64 * cfg.dt_s(),
                cfg.seed,
                index,
            ),
            imu: ImuModel::new(&cfg.imu, cfg.dt_us, cfg.seed, index, start_utime),
            sensor: ObstacleSensor::new(&cfg.sensing, cfg.dt_us, cfg.seed, index, start_utime),
            depth_rng: stream(cfg.seed, index, Subsystem::Depth),
        }
    }

    /// The IMU model (error state, for inspection).
    pub fn imu(&self) -> &ImuModel {
        &self.imu
    }

    /// The obstacle sensor (counters, for inspection).
    pub fn sensor(&self) -> &ObstacleSensor {
        &self.sensor
    }
}
