//! Test doubles of hal's own traits and a simple plant. Test-only.
#![allow(dead_code)]

use hal::geometry::Geometry;
use hal::{ErrorKind, Imu, ImuReading, ObstacleFeed, ObstacleReading, Parts, Servos, Thrusters};
use lcm_types::shoal::Setpoint;
use nalgebra::{UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// An IMU fed by the test: `push` samples, the driver reads the newest due one.
#[derive(Debug, Default)]
pub struct FakeImu {
    pub queue: VecDeque<ImuReading>,
    /// Handed out at the next read whatever its stamp (a forged or corrupt packet).
    pub now: Option<ImuReading>,
}

impl Imu for FakeImu {
    type Error = ErrorKind;
    fn read_sample(&mut self, now_utime: i64) -> Result<Option<ImuReading>, ErrorKind> {
        let mut newest = None;
        while self.queue.front().is_some_and(|s| s.utime <= now_utime) {
            newest = self.queue.pop_front();
        }
        Ok(self.now.take().or(newest))
    }
}

#[derive(Debug, Default)]
pub struct FakeObstacles {
    pub queue: VecDeque<ObstacleReading>,
    /// Handed out at the next poll whatever their stamps.
    pub now: Vec<ObstacleReading>,
}

impl ObstacleFeed for FakeObstacles {
    type Error = ErrorKind;
    fn poll_reports(&mut self, now_utime: i64) -> Result<Vec<ObstacleReading>, ErrorKind> {
        let mut out = std::mem::take(&mut self.now);
        while self.queue.front().is_some_and(|s| s.utime <= now_utime) {
            out.extend(self.queue.pop_front());
        }
        Ok(out)
    }
}

/// Records every command; remembers whether anything non-finite or out of range arrived.
#[derive(Debug, Default)]
pub struct RecordingThrusters {
    pub commands: Vec<[f64; 4]>,
}

impl Thrusters for RecordingThrusters {
    type Error = ErrorKind;
    fn set_thrusts_n(&mut self, thrust_n: [f64; 4]) -> Result<(), ErrorKind> {
        self.commands.push(thrust_n);
        Ok(())
    }
}

#[derive(Debug, Default)]
pub struct RecordingServos {
    pub commands: Vec<[f64; 8]>,
}

impl Servos for RecordingServos {
    type Error = ErrorKind;
    fn set_angles_rad(&mut self, angle_rad: [f64; 8]) -> Result<(), ErrorKind> {
        self.commands.push(angle_rad);
        Ok(())
    }
}

pub type FakeBackend = Parts<RecordingThrusters, RecordingServos, FakeImu, FakeObstacles>;

pub fn fake_backend() -> FakeBackend {
    Parts::new(
        "fake",
        RecordingThrusters::default(),
        RecordingServos::default(),
        FakeImu::default(),
        FakeObstacles::default(),
    )
}

/// True if every command is finite and within the default geometry's limits.
pub fn commands_within_limits(b: &FakeBackend) -> bool {
    let g = Geometry::default();
    b.thrusters
        .commands
        .iter()
        .flatten()
        .all(|t| t.is_finite() && t.abs() <= g.max_thrust_n)
        && b.servos.commands.iter().all(|a| {
            a.iter().enumerate().all(|(i, x)| {
                let lim = if i % 2 == 0 {
                    g.azimuth_limit_rad
                } else {
                    g.elevation_limit_rad
                };
                x.is_finite() && x.abs() <= lim
            })
        })
}

pub fn position_setpoint(
    robot_id: i32,
    utime: i64,
    p: [f64; 3],
    heading: f64,
    speed: f64,
) -> Setpoint {
    Setpoint {
        utime,
        robot_id,
        mode: Setpoint::POSITION,
        position_in_world_m: p,
        heading_rad: heading,
        max_speed_m_s: speed,
        ..Default::default()
    }
}

/// A rigid body with mass and yaw inertia, no drag unless asked: the double integrator.
#[derive(Debug, Clone)]
pub struct Plant {
    pub mass_kg: f64,
    pub yaw_inertia_kg_m2: f64,
    pub position_in_world_m: Vector3<f64>,
    pub velocity_in_world_m_s: Vector3<f64>,
    pub heading_rad: f64,
    pub yaw_rate_rad_s: f64,
    /// Constant external force (a current), N.
    pub disturbance_in_world_n: Vector3<f64>,
    pub linear_drag_n_s_m: f64,
}

impl Plant {
    pub fn new(position: Vector3<f64>, heading_rad: f64) -> Self {
        Self {
            mass_kg: 50.3,
            yaw_inertia_kg_m2: 0.536,
            position_in_world_m: position,
            velocity_in_world_m_s: Vector3::zeros(),
            heading_rad,
            yaw_rate_rad_s: 0.0,
            disturbance_in_world_n: Vector3::zeros(),
            linear_drag_n_s_m: 0.0,
        }
    }

    pub fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(0.0, 0.0, self.heading_rad)
    }

    /// The IMU sample a perfect IMU would give at `utime`.
    pub fn imu(&self, utime: i64) -> ImuReading {
        ImuReading {
            utime,
            orientation_body_to_world: self.orientation(),
            angular_rate_in_body_rad_s: Vector3::new(0.0, 0.0, self.yaw_rate_rad_s),
            position_in_world_m: self.position_in_world_m,
            ..Default::default()
        }
    }

    /// Integrates `dt_s` under the given thrusts and servo angles (semi-implicit Euler).
    pub fn step(&mut self, thrust_n: &[f64; 4], angle_rad: &[f64; 8], dt_s: f64) {
        let (force_body, torque_body) = Geometry::default().forward(thrust_n, angle_rad);
        let force = self.orientation() * force_body + self.disturbance_in_world_n
            - self.velocity_in_world_m_s * self.linear_drag_n_s_m;
        self.velocity_in_world_m_s += force / self.mass_kg * dt_s;
        self.position_in_world_m += self.velocity_in_world_m_s * dt_s;
        self.yaw_rate_rad_s += torque_body.z / self.yaw_inertia_kg_m2 * dt_s;
        self.heading_rad += self.yaw_rate_rad_s * dt_s;
    }
}
