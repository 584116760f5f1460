//! Hardware abstraction for a SUR (small spherical underwater robot): the device traits and
//! nothing that implements them.
//!
//! - Device traits, one module per device, embedded-hal style: [`thrusters::Thrusters`],
//!   [`servos::Servos`], [`imu::Imu`], [`obstacles::ObstacleFeed`], and optional abilities
//!   [`thrusters::ThrusterFeedback`], [`imu::DepthSensor`] and [`backend::LinkCounters`].
//!   Every trait has its own `Error` type implementing [`DeviceError`], classified by
//!   [`ErrorKind`].
//! - [`backend::Backend`]: the four devices of one robot; [`backend::DynBackend`] boxes any.
//! - [`backend_url`]: the `sim://`, `serial://` and `replay://` URLs a backend is chosen by
//!   at run time (the factory that opens them is in `tools`).
//! - [`geometry`]: where the thrusters sit and what force a set of thrusts produces, shared
//!   by the backends that simulate the robot and the driver that allocates thrust.
//!
//! The crate builds without the bus or liblcm. Backends are sibling crates over it
//! (`sim-backend`, `serial-backend`, `driver::replay`); the robot driver (`driver`) is generic
//! over [`Backend`]. See `docs/hal.md`.
//!
//! # The smallest backend
//!
//! Four devices that accept every command and report nothing, bundled with [`Parts`]:
//!
//! ```
//! use hal::{Backend, ImuReading, ObstacleReading, Parts, NUM_SERVOS, NUM_THRUSTERS};
//! use hal::{ErrorKind, Imu, ObstacleFeed, Servos, Thrusters};
//!
//! #[derive(Default)]
//! struct Bench {
//!     thrust_n: [f64; NUM_THRUSTERS],
//! }
//! impl Thrusters for Bench {
//!     type Error = ErrorKind;
//!     fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<(), ErrorKind> {
//!         self.thrust_n = thrust_n;
//!         Ok(())
//!     }
//! }
//! struct Fixed;
//! impl Servos for Fixed {
//!     type Error = ErrorKind;
//!     fn set_angles_rad(&mut self, _angle_rad: [f64; NUM_SERVOS]) -> Result<(), ErrorKind> {
//!         Ok(())
//!     }
//! }
//! struct NoImu;
//! impl Imu for NoImu {
//!     type Error = ErrorKind;
//!     fn read_sample(&mut self, _now_utime: i64) -> Result<Option<ImuReading>, ErrorKind> {
//!         Ok(None)
//!     }
//! }
//! struct Blind;
//! impl ObstacleFeed for Blind {
//!     type Error = ErrorKind;
//!     fn poll_reports(&mut self, _now_utime: i64) -> Result<Vec<ObstacleReading>, ErrorKind> {
//!         Ok(Vec::new())
//!     }
//! }
//!
//! let mut robot = Parts::new("bench", Bench::default(), Fixed, NoImu, Blind);
//! robot.devices().thrusters.set_thrusts_n([0.5; NUM_THRUSTERS]).unwrap();
//! assert_eq!(robot.scheme(), "bench");
//! assert_eq!(robot.devices().thrusters.thrust_n, [0.5; NUM_THRUSTERS]);
//! // a driver runs it like any other: driver::RobotDriver::new(robot, DriverConfig::new(0))
//! ```

pub mod backend;
pub mod backend_url;
pub mod error;
pub mod geometry;
pub mod imu;
pub mod obstacles;
pub mod servos;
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
