//! Hardware abstraction for a SUR (small spherical underwater robot).
//!
//! - Device traits, one module per device, embedded-hal style: [`thrusters::Thrusters`],
//!   [`servos::Servos`], [`imu::Imu`], [`obstacles::ObstacleFeed`], and optional abilities
//!   [`thrusters::ThrusterFeedback`] and [`imu::DepthSensor`]. Every trait has its own
//!   `Error` type implementing [`DeviceError`], classified by [`ErrorKind`].
//! - [`backend::Backend`]: the four devices of one robot; [`backend::DynBackend`] boxes any.
//! - [`backend_url`]: `sim://`, `serial://` ([`serial`]: framing, protocol, link, emulator), `replay://`
//!   ([`replay`]).
//! - [`allocation`]: body wrench -> thrusts and servo angles (direction-keeping saturation,
//!   servo rate limits). [`setpoint`]: validation. [`control`]: the setpoint controller.
//!   [`pose`]: the pose estimate from IMU samples.
//! - [`driver`]: the robot driver node, stepped by the time it is given; [`driver::node`]
//!   runs it as a `bus::node::Node`.
//!
//! See `docs/hal.md` for geometry, gains, failsafe and how to write a new driver.

pub mod allocation;
pub mod backend;
pub mod backend_url;
pub mod control;
pub mod convert;
pub mod driver;
pub mod error;
pub mod imu;
pub mod obstacles;
pub mod pose;
pub mod replay;
pub mod safety;
pub mod serial;
pub mod servos;
pub mod setpoint;
pub mod thrusters;

pub use backend::{Backend, DevicesMut, DynBackend, Parts};
pub use error::{AnyError, DeviceError, Error, ErrorKind, Result};
pub use imu::{DepthSensor, Imu, ImuReading};
pub use obstacles::{ObstacleFeed, ObstacleReading};
pub use servos::{Servos, NUM_SERVOS};
pub use thrusters::{ThrusterFeedback, ThrusterMeasurement, Thrusters, NUM_THRUSTERS};

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
