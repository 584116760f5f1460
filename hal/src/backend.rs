//! A backend bundles the four devices of one robot.
//!
//! [`Backend`] is what the robot driver (`driver::RobotDriver`) is generic over. Implement it directly
//! on a struct that owns its devices (return them from [`Backend::devices`]), or put four
//! separate device values into [`Parts`]. [`DynBackend`] is the boxed, type-erased form the
//! URL factory in `tools` returns, so one driver type runs every backend.

use crate::error::{AnyError, DeviceError};
use crate::imu::{Imu, ImuReading};
use crate::obstacles::{ObstacleFeed, ObstacleReading};
use crate::servos::{Servos, NUM_SERVOS};
use crate::thrusters::{ThrusterMeasurement, Thrusters, NUM_THRUSTERS};

/// Mutable access to all four devices at once (a split borrow of the backend).
pub struct DevicesMut<'a, T: ?Sized, S: ?Sized, I: ?Sized, O: ?Sized> {
    /// The four thrusters.
    pub thrusters: &'a mut T,
    /// The eight servos that point them.
    pub servos: &'a mut S,
    /// The IMU (with the robot's own position estimate).
    pub imu: &'a mut I,
    /// The obstacle feed (the short-range Bluetooth link).
    pub obstacles: &'a mut O,
}

/// The devices of one robot.
pub trait Backend: Send {
    /// The four thrusters.
    type Thrusters: Thrusters + ?Sized;
    /// The eight servos that point them.
    type Servos: Servos + ?Sized;
    /// The IMU.
    type Imu: Imu + ?Sized;
    /// The obstacle feed.
    type Obstacles: ObstacleFeed + ?Sized;

    /// URL scheme of this backend (`sim`, `serial`, `replay`, or a lab's own), for status.
    fn scheme(&self) -> &str;

    /// All four devices, borrowed together.
    #[allow(clippy::type_complexity)]
    fn devices(
        &mut self,
    ) -> DevicesMut<'_, Self::Thrusters, Self::Servos, Self::Imu, Self::Obstacles>;

    /// Called by the driver at the start of every `step(now_utime)`, before any device is
    /// read. A backend that must advance with time (a single-robot simulator) does it
    /// here; hardware and replay backends need not override it.
    fn advance_to(&mut self, now_utime: i64) -> Result<(), AnyError> {
        let _ = now_utime;
        Ok(())
    }

    /// The link to the robot, for a backend that has one (serial); the driver zeroes thrust
    /// and flags `FAULT_LINK` while it is down and publishes its counters.
    fn link(&self) -> Option<&dyn LinkCounters> {
        None
    }

    /// The thrusters' latest measurement, for a backend whose thrusters report one
    /// ([`crate::ThrusterFeedback`]); the driver flags `FAULT_THRUSTER` when a commanded
    /// thruster reads nothing (`driver::thruster_watch`). `None`: no feedback.
    fn thruster_feedback(&mut self) -> Option<Result<ThrusterMeasurement, AnyError>> {
        None
    }
}

/// Optional ability of a backend that talks to its robot over a link (`serial://`).
pub trait LinkCounters {
    /// True while the link is up (handshake done, valid frames arriving).
    fn link_up(&self) -> bool;
    /// Named counters (`serial_crc_errors`, ...) in a fixed order.
    fn link_counters(&self) -> Vec<(String, u64)>;
}

/// Four separate device values as one [`Backend`].
#[derive(Debug)]
pub struct Parts<T, S, I, O> {
    /// URL scheme reported by [`Backend::scheme`].
    pub scheme: String,
    /// The four thrusters.
    pub thrusters: T,
    /// The eight servos.
    pub servos: S,
    /// The IMU.
    pub imu: I,
    /// The obstacle feed.
    pub obstacles: O,
}

impl<T, S, I, O> Parts<T, S, I, O>
where
    T: Thrusters + Send,
    S: Servos + Send,
    I: Imu + Send,
    O: ObstacleFeed + Send,
{
    /// Bundles four devices under the URL scheme `scheme`.
    pub fn new(scheme: impl Into<String>, thrusters: T, servos: S, imu: I, obstacles: O) -> Self {
        Self {
            scheme: scheme.into(),
            thrusters,
            servos,
            imu,
            obstacles,
        }
    }
}

impl<T, S, I, O> Backend for Parts<T, S, I, O>
where
    T: Thrusters + Send,
    S: Servos + Send,
    I: Imu + Send,
    O: ObstacleFeed + Send,
{
    type Thrusters = T;
    type Servos = S;
    type Imu = I;
    type Obstacles = O;

    fn scheme(&self) -> &str {
        &self.scheme
    }

    fn devices(&mut self) -> DevicesMut<'_, T, S, I, O> {
        DevicesMut {
            thrusters: &mut self.thrusters,
            servos: &mut self.servos,
            imu: &mut self.imu,
            obstacles: &mut self.obstacles,
        }
    }
}

/// Wraps a device so that its error becomes [`AnyError`].
#[derive(Debug, Clone, Default)]
pub struct Erased<D>(pub D);

impl<D: Thrusters> Thrusters for Erased<D> {
    type Error = AnyError;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<(), AnyError> {
        self.0
            .set_thrusts_n(thrust_n)
            .map_err(|e| AnyError::from_device(&e))
    }
}

impl<D: Servos> Servos for Erased<D> {
    type Error = AnyError;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<(), AnyError> {
        self.0
            .set_angles_rad(angle_rad)
            .map_err(|e| AnyError::from_device(&e))
    }
}

impl<D: Imu> Imu for Erased<D> {
    type Error = AnyError;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>, AnyError> {
        self.0
            .read_sample(now_utime)
            .map_err(|e| AnyError::from_device(&e))
    }
}

impl<D: ObstacleFeed> ObstacleFeed for Erased<D> {
    type Error = AnyError;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>, AnyError> {
        self.0
            .poll_reports(now_utime)
            .map_err(|e| AnyError::from_device(&e))
    }
}

/// Wraps a whole backend so that it can be boxed as a [`DynBackend`].
pub struct ErasedBackend<B>(pub B);

impl<B: Backend> Backend for ErasedBackend<B>
where
    B::Thrusters: Sized + 'static,
    B::Servos: Sized + 'static,
    B::Imu: Sized + 'static,
    B::Obstacles: Sized + 'static,
{
    type Thrusters = dyn Thrusters<Error = AnyError>;
    type Servos = dyn Servos<Error = AnyError>;
    type Imu = dyn Imu<Error = AnyError>;
    type Obstacles = dyn ObstacleFeed<Error = AnyError>;

    fn scheme(&self) -> &str {
        self.0.scheme()
    }

    fn devices(
        &mut self,
    ) -> DevicesMut<'_, Self::Thrusters, Self::Servos, Self::Imu, Self::Obstacles> {
        let d = self.0.devices();
        DevicesMut {
            thrusters: ErasedRef::cast(d.thrusters),
            servos: ErasedRef::cast(d.servos),
            imu: ErasedRef::cast(d.imu),
            obstacles: ErasedRef::cast(d.obstacles),
        }
    }

    fn advance_to(&mut self, now_utime: i64) -> Result<(), AnyError> {
        self.0.advance_to(now_utime)
    }

    fn link(&self) -> Option<&dyn LinkCounters> {
        self.0.link()
    }

    fn thruster_feedback(&mut self) -> Option<Result<ThrusterMeasurement, AnyError>> {
        self.0.thruster_feedback()
    }
}

/// A transparent view of `D` whose device errors are erased; lets a `&mut D` be used as a
/// `&mut dyn Trait<Error = AnyError>` without moving `D`.
#[repr(transparent)]
struct ErasedRef<D>(D);

impl<D> ErasedRef<D> {
    fn cast(d: &mut D) -> &mut Self {
        // SAFETY: `ErasedRef<D>` is `#[repr(transparent)]` over `D`, so the layouts are
        // identical and the lifetime and uniqueness of the borrow are carried over.
        unsafe { &mut *(d as *mut D as *mut Self) }
    }
}

impl<D: Thrusters> Thrusters for ErasedRef<D> {
    type Error = AnyError;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<(), AnyError> {
        self.0
            .set_thrusts_n(thrust_n)
            .map_err(|e| AnyError::from_device(&e))
    }
}

impl<D: Servos> Servos for ErasedRef<D> {
    type Error = AnyError;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<(), AnyError> {
        self.0
            .set_angles_rad(angle_rad)
            .map_err(|e| AnyError::from_device(&e))
    }
}

impl<D: Imu> Imu for ErasedRef<D> {
    type Error = AnyError;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>, AnyError> {
        self.0
            .read_sample(now_utime)
            .map_err(|e| AnyError::from_device(&e))
    }
}

impl<D: ObstacleFeed> ObstacleFeed for ErasedRef<D> {
    type Error = AnyError;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>, AnyError> {
        self.0
            .poll_reports(now_utime)
            .map_err(|e| AnyError::from_device(&e))
    }
}

/// The boxed, type-erased backend every URL opens to.
pub type DynBackend = Box<
    dyn Backend<
        Thrusters = dyn Thrusters<Error = AnyError>,
        Servos = dyn Servos<Error = AnyError>,
        Imu = dyn Imu<Error = AnyError>,
        Obstacles = dyn ObstacleFeed<Error = AnyError>,
    >,
>;

/// Boxes any backend whose devices are sized as a [`DynBackend`].
pub fn boxed<B>(backend: B) -> DynBackend
where
    B: Backend + 'static,
    B::Thrusters: Sized + 'static,
    B::Servos: Sized + 'static,
    B::Imu: Sized + 'static,
    B::Obstacles: Sized + 'static,
{
    Box::new(ErasedBackend(backend))
}

impl<B: Backend + ?Sized> Backend for Box<B> {
    type Thrusters = B::Thrusters;
    type Servos = B::Servos;
    type Imu = B::Imu;
    type Obstacles = B::Obstacles;

    fn scheme(&self) -> &str {
        (**self).scheme()
    }

    fn devices(
        &mut self,
    ) -> DevicesMut<'_, Self::Thrusters, Self::Servos, Self::Imu, Self::Obstacles> {
        (**self).devices()
    }

    fn advance_to(&mut self, now_utime: i64) -> Result<(), AnyError> {
        (**self).advance_to(now_utime)
    }

    fn link(&self) -> Option<&dyn LinkCounters> {
        (**self).link()
    }

    fn thruster_feedback(&mut self) -> Option<Result<ThrusterMeasurement, AnyError>> {
        (**self).thruster_feedback()
    }
}

/// Lets generic code print any device error uniformly.
pub fn describe<E: DeviceError>(e: &E) -> String {
    format!("{} ({})", e, e.kind())
}
