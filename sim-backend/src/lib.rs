//! Simulator backend implementing the shoal HAL for a team of SURs (small spherical
//! underwater robots).
//!
//! - [`dynamics`], [`params`], [`actuators`], [`geometry`]: a 0.4 m sphere in water with four
//!   vectored thrusters (hal's geometry), added mass, quadratic + linear drag, yaw, thruster
//!   and servo lag, RK4 at a fixed step.
//! - [`current`]: seeded current field and turbulence; [`imu_model`]: IMU noise, bias and
//!   dead-reckoning drift; [`sensing`]: the short-range obstacle feed with range, latency,
//!   noise and dropouts.
//! - [`world`]: tank or open water, obstacles appearing on schedule, N robots, collisions
//!   ([`collision`]), faults ([`faults`]), deterministic lockstep [`World::step`].
//! - [`hal_impl`]: per-robot device handles ([`SimRobot`]) implementing every hal trait.
//! - [`link`], [`link_host`]: `sim://link`, a robot's devices in a sim running in another
//!   process, over the bus (`shoal sim`).
//! - [`pacer`]: real-time pacing at the edge; [`url`]: `sim://` URLs; [`config`]:
//!   [`SimConfig`] (TOML).
//!
//! ```
//! use sim_backend::{SimConfig, World};
//! let mut world = World::new(SimConfig::default()).unwrap();
//! world.set_thrust_command(0, [1.0; 4]).unwrap();
//! world.run_until(1_000_000);
//! assert!(world.truth().robots[0].state.velocity_in_world_m_s.x > 0.05);
//! ```

pub mod actuators;
pub mod collision;
pub mod config;
pub mod current;
pub mod dynamics;
pub mod error;
pub mod faults;
pub mod geometry;
pub mod hal_impl;
pub mod imu_model;
pub mod link;
pub mod link_host;
pub mod messages;
pub mod obstacle;
pub mod pacer;
pub mod params;
pub mod rng;
pub mod robot;
pub mod sensing;
pub mod url;
pub mod world;

pub use collision::{Bounds, CollisionEvent, CollisionKind};
pub use config::{RobotConfig, SimConfig};
pub use error::{Error, Result};
pub use faults::{FaultKind, FaultSpec};
pub use hal_impl::{
    lock, shared, SharedWorld, SimImu, SimObstacleFeed, SimRobot, SimServos, SimThrusters,
};
pub use obstacle::ObstacleConfig;
pub use pacer::Pacer;
pub use params::SurParams;
pub use url::SimUrl;
pub use world::{RobotTruth, TruthSnapshot, World};
