//! The simulator as a hal backend: per-robot device handles over a shared world.
//!
//! Design: one [`World`] behind `Arc<Mutex<_>>` ([`SharedWorld`]); each device handle holds
//! the `Arc` and its robot's index. A lockstep runner owns a clone of the `Arc` and steps the
//! world between driver steps; drivers in threads can also share it. The lock is held only
//! for one device call or one step, never across calls, so there is no lock ordering to get
//! wrong; a poisoned lock (a thread panicked mid-step) becomes [`Error::Poisoned`]
//! (`Disconnected`), not a panic.
//!
//! With [`SimRobot::self_advancing`] the backend's `advance_to` steps the world itself up to
//! the driver's time, so a single driver can run the sim without a separate runner.
//!
//! ```
//! use hal::{Backend, Thrusters, Imu};
//! use sim_backend::{shared, SimConfig, SimRobot, World};
//! let world = shared(World::new(SimConfig::default()).unwrap());
//! let mut robot = SimRobot::new(world.clone(), 0).unwrap().self_advancing(true);
//! robot.advance_to(100_000).unwrap();
//! let d = robot.devices();
//! d.thrusters.set_thrusts_n([1.0; 4]).unwrap();
//! assert!(d.thrusters.set_thrusts_n([f64::NAN; 4]).is_err());
//! assert!(d.imu.read_sample(100_000).unwrap().is_some());
//! ```

use crate::error::{Error, Result};
use crate::world::World;
use hal::backend::DevicesMut;
use hal::{
    AnyError, Backend, DepthSensor, Imu, ImuReading, ObstacleFeed, ObstacleReading, Servos,
    ThrusterFeedback, ThrusterMeasurement, Thrusters, NUM_SERVOS, NUM_THRUSTERS,
};
use std::sync::{Arc, Mutex, MutexGuard};

/// The world shared by a runner and the robots' device handles.
pub type SharedWorld = Arc<Mutex<World>>;

/// Wraps a world for sharing.
pub fn shared(world: World) -> SharedWorld {
    Arc::new(Mutex::new(world))
}

/// Locks the world; a poisoned lock is an error.
pub fn lock(world: &SharedWorld) -> Result<MutexGuard<'_, World>> {
    world.lock().map_err(|_| Error::Poisoned)
}

/// Handle to one robot's part of the shared world.
#[derive(Debug, Clone)]
struct Handle {
    world: SharedWorld,
    robot: usize,
}

impl Handle {
    fn with<T>(&self, f: impl FnOnce(&mut World, usize) -> Result<T>) -> Result<T> {
        let mut w = lock(&self.world)?;
        f(&mut w, self.robot)
    }
}

/// Robot `N`'s thrusters (also its thruster feedback).
#[derive(Debug, Clone)]
pub struct SimThrusters(Handle);

/// Robot `N`'s servos.
#[derive(Debug, Clone)]
pub struct SimServos(Handle);

/// Robot `N`'s IMU (also its depth sensor).
#[derive(Debug, Clone)]
pub struct SimImu(Handle);

/// Robot `N`'s obstacle feed.
#[derive(Debug, Clone)]
pub struct SimObstacleFeed(Handle);

impl Thrusters for SimThrusters {
    type Error = Error;
    fn set_thrusts_n(&mut self, thrust_n: [f64; NUM_THRUSTERS]) -> Result<()> {
        self.0.with(|w, i| w.set_thrust_command(i, thrust_n))
    }
}

impl ThrusterFeedback for SimThrusters {
    type Error = Error;
    fn read_feedback(&mut self) -> Result<ThrusterMeasurement> {
        self.0.with(|w, i| w.thruster_feedback(i))
    }
}

impl Servos for SimServos {
    type Error = Error;
    fn set_angles_rad(&mut self, angle_rad: [f64; NUM_SERVOS]) -> Result<()> {
        self.0.with(|w, i| w.set_servo_command(i, angle_rad))
    }
}

impl Imu for SimImu {
    type Error = Error;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>> {
        self.0.with(|w, i| w.read_imu(i, now_utime))
    }
}

impl DepthSensor for SimImu {
    type Error = Error;
    fn read_depth_m(&mut self) -> Result<f64> {
        self.0.with(|w, i| w.read_depth_m(i))
    }
}

impl ObstacleFeed for SimObstacleFeed {
    type Error = Error;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>> {
        self.0.with(|w, i| w.poll_obstacles(i, now_utime))
    }
}

/// All devices of one simulated robot: a hal [`Backend`].
#[derive(Debug, Clone)]
pub struct SimRobot {
    world: SharedWorld,
    robot: usize,
    self_advancing: bool,
    thrusters: SimThrusters,
    servos: SimServos,
    imu: SimImu,
    obstacles: SimObstacleFeed,
}

impl SimRobot {
    /// Robot `robot` of the shared world (an error if the world has no such robot).
    pub fn new(world: SharedWorld, robot: usize) -> Result<Self> {
        {
            let w = lock(&world)?;
            w.robot(robot)?;
        }
        let h = Handle {
            world: world.clone(),
            robot,
        };
        Ok(Self {
            world,
            robot,
            self_advancing: false,
            thrusters: SimThrusters(h.clone()),
            servos: SimServos(h.clone()),
            imu: SimImu(h.clone()),
            obstacles: SimObstacleFeed(h),
        })
    }

    /// When true, [`Backend::advance_to`] steps the shared world up to the driver's time.
    pub fn self_advancing(mut self, on: bool) -> Self {
        self.self_advancing = on;
        self
    }

    /// Robot index.
    pub fn robot(&self) -> usize {
        self.robot
    }

    /// The shared world.
    pub fn world(&self) -> &SharedWorld {
        &self.world
    }

    /// The thrusters (with feedback).
    pub fn thrusters(&mut self) -> &mut SimThrusters {
        &mut self.thrusters
    }

    /// The IMU (with depth sensor).
    pub fn imu(&mut self) -> &mut SimImu {
        &mut self.imu
    }
}

impl Backend for SimRobot {
    type Thrusters = SimThrusters;
    type Servos = SimServos;
    type Imu = SimImu;
    type Obstacles = SimObstacleFeed;

    fn scheme(&self) -> &str {
        "sim"
    }

    fn devices(&mut self) -> DevicesMut<'_, SimThrusters, SimServos, SimImu, SimObstacleFeed> {
        DevicesMut {
            thrusters: &mut self.thrusters,
            servos: &mut self.servos,
            imu: &mut self.imu,
            obstacles: &mut self.obstacles,
        }
    }

    fn thruster_feedback(&mut self) -> Option<std::result::Result<ThrusterMeasurement, AnyError>> {
        Some(
            self.thrusters
                .read_feedback()
                .map_err(|e| AnyError::from_device(&e)),
        )
    }

    fn advance_to(&mut self, now_utime: i64) -> std::result::Result<(), AnyError> {
        if !self.self_advancing {
            return Ok(());
        }
        let mut w = lock(&self.world).map_err(|e| AnyError::from_device(&e))?;
        w.run_until(now_utime);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::faults::FaultKind;
    use hal::{DeviceError, ErrorKind};

    fn world() -> SharedWorld {
        shared(World::new(SimConfig::default()).unwrap())
    }

    #[test]
    fn unknown_robot_is_an_error() {
        assert!(matches!(
            SimRobot::new(world(), 3),
            Err(Error::NoSuchRobot(3))
        ));
    }

    #[test]
    fn nan_commands_are_rejected_and_counted() {
        let w = world();
        let mut r = SimRobot::new(w.clone(), 1).unwrap();
        let d = r.devices();
        let e = d
            .thrusters
            .set_thrusts_n([0.0, f64::NAN, 0.0, 0.0])
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        let e = d.servos.set_angles_rad([f64::INFINITY; 8]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        assert_eq!(lock(&w).unwrap().robot(1).unwrap().commands.rejected, 2);
        assert_eq!(
            lock(&w)
                .unwrap()
                .robot(1)
                .unwrap()
                .actuators
                .thrust_command_n,
            [0.0; 4]
        );
    }

    #[test]
    fn out_of_range_commands_saturate() {
        let w = world();
        let mut r = SimRobot::new(w.clone(), 0).unwrap();
        r.devices()
            .thrusters
            .set_thrusts_n([100.0, -100.0, 1.0, 0.0])
            .unwrap();
        r.devices().servos.set_angles_rad([10.0; 8]).unwrap();
        let g = lock(&w).unwrap();
        let a = &g.robot(0).unwrap().actuators;
        assert_eq!(a.thrust_command_n, [4.0, -4.0, 1.0, 0.0]);
        assert!(a
            .servo_command_rad
            .iter()
            .all(|x| (*x - std::f64::consts::FRAC_PI_2).abs() < 1e-12));
        assert_eq!(g.robot(0).unwrap().commands.saturated, 2);
    }

    #[test]
    fn imu_dropout_is_a_timeout_error() {
        let w = world();
        let mut r = SimRobot::new(w.clone(), 0).unwrap().self_advancing(true);
        r.advance_to(50_000).unwrap();
        assert!(r.devices().imu.read_sample(50_000).unwrap().is_some());
        lock(&w)
            .unwrap()
            .set_fault(0, FaultKind::ImuDropout { silent: false }, true)
            .unwrap();
        r.advance_to(100_000).unwrap();
        let e = r.devices().imu.read_sample(100_000).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Timeout);
        assert!(r.imu().read_depth_m().unwrap() > 0.9);
    }

    #[test]
    fn poisoned_world_is_disconnected() {
        let w = world();
        let w2 = w.clone();
        let _ = std::thread::spawn(move || {
            let _g = w2.lock().unwrap();
            panic!("poison it");
        })
        .join();
        let mut t = SimThrusters(Handle { world: w, robot: 0 });
        assert_eq!(
            t.set_thrusts_n([0.0; 4]).unwrap_err().kind(),
            ErrorKind::Disconnected
        );
    }
}
