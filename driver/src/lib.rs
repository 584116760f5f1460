//! The robot driver of a SUR: everything between a robot's devices (the `hal` traits) and
//! the bus, the same on every backend.
//!
//! - [`RobotDriver`]: stepped by the time it is given; each control tick runs
//!   setpoint validation ([`setpoint`]) → controller ([`control`]) → safety layer
//!   ([`safety`]) → thrust allocation ([`allocation`]) → actuators, with the pose estimate
//!   ([`pose`]) from IMU samples, the failsafe, and the thruster and propulsion watches
//!   ([`thruster_watch`], [`propulsion_watch`]).
//! - [`node::DriverNode`] runs it as a `bus::node::Node`.
//! - [`replay`]: the `replay://` backend, a recorded robot played back through the traits.
//! - [`convert`]: the driver's own messages (pose, setpoint) to and from hal types; sensor
//!   readings are converted by `hal-lcm`.
//!
//! Backends (`sim-backend`, `serial-backend`, or a lab's own) implement `hal::Backend`; the
//! driver is generic over it. See `docs/hal.md` for geometry, gains and the failsafe.

pub mod allocation;
pub mod control;
pub mod convert;
pub mod error;
pub mod node;
pub mod pose;
pub mod propulsion_watch;
pub mod replay;
mod robot;
pub mod safety;
pub mod setpoint;
pub mod throttle;
pub mod thruster_watch;

pub use error::{Error, Result};
pub use robot::{Counters, DriverConfig, Outgoing, RobotDriver, FAULT_HOLD_US, MAX_CONTROL_DT_S};

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
