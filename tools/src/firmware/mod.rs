//! The firmware emulator's robots: the simulator's physics behind hal's firmware emulator.
//!
//! [`SimOnboard`] is one simulated robot as its onboard controller sees it (thrusters,
//! servos, IMU with depth, thruster feedback, obstacle sensing). Several share one
//! [`SharedWorld`]; each emulator thread advances the world to its own clock, all clocks
//! counting from one epoch, so the world runs in real time whichever thread steps it.
//! [`spawn_robots`] starts one emulator (one pty, or two with an obstacle link) per robot.

pub mod schedule;

use anyhow::Context;
use firmware_emu::emulator::{Emulator, EmulatorConfig, PortSpec};
use firmware_emu::firmware::{FirmwareConfig, Onboard};
use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use hal::thrusters::ThrusterMeasurement;
use sim_backend::{lock, SharedWorld};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One robot of a shared simulated world, as its firmware sees it.
pub struct SimOnboard {
    world: SharedWorld,
    robot: usize,
    /// Device errors seen (a poisoned world, a refused command); logged, never panicking.
    pub errors: u64,
}

impl SimOnboard {
    /// Robot `robot` (its index in the world) of `world`; errors if the world has no such
    /// robot or its lock is poisoned.
    pub fn new(world: SharedWorld, robot: usize) -> anyhow::Result<Self> {
        lock(&world)?.robot(robot)?;
        Ok(Self {
            world,
            robot,
            errors: 0,
        })
    }

    fn with<T>(
        &mut self,
        f: impl FnOnce(&mut sim_backend::World, usize) -> sim_backend::Result<T>,
    ) -> Option<T> {
        let r = lock(&self.world).and_then(|mut w| f(&mut w, self.robot));
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                self.errors += 1;
                tracing::debug!(robot = self.robot, error = %e, "simulated device");
                None
            }
        }
    }
}

impl Onboard for SimOnboard {
    fn apply_thrust(&mut self, thrust_n: [f64; 4]) {
        self.with(|w, i| w.set_thrust_command(i, thrust_n));
    }
    fn apply_servos(&mut self, angle_rad: [f64; 8]) {
        self.with(|w, i| w.set_servo_command(i, angle_rad));
    }
    fn read_imu(&mut self, now_us: i64) -> Option<ImuReading> {
        // A simulated IMU dropout is an error: the firmware sends nothing, as a real one would.
        self.with(|w, i| w.read_imu(i, now_us)).flatten()
    }
    fn poll_obstacles(&mut self, now_us: i64) -> Vec<ObstacleReading> {
        self.with(|w, i| w.poll_obstacles(i, now_us))
            .unwrap_or_default()
    }
    fn read_depth_m(&mut self) -> Option<f64> {
        self.with(|w, i| w.read_depth_m(i))
    }
    fn read_feedback(&mut self) -> Option<ThrusterMeasurement> {
        self.with(|w, i| w.thruster_feedback(i))
    }
    fn advance_to(&mut self, now_us: i64) {
        self.with(|w, _| {
            w.run_until(now_us);
            Ok(())
        });
    }
}

/// How to expose each robot.
#[derive(Debug, Clone)]
pub struct Exposure {
    /// Give each robot a second port for its obstacle reports (the Bluetooth link).
    pub obstacle_port: bool,
    /// Keep symlinks `DIR/ttySUR<id>` (and `DIR/rfcommSUR<id>`) pointing at the ptys.
    pub link_dir: Option<PathBuf>,
}

/// A running emulated robot and the paths a host opens.
pub struct RunningRobot {
    /// The robot's index in the world, also its firmware's robot id.
    pub id: usize,
    /// Its emulator; dropping it stops the robot's thread.
    pub emulator: Emulator,
    /// The controller port: the pty's path (`/dev/pts/N`), or the symlink in the link
    /// directory.
    pub device: PathBuf,
    /// The obstacle port (the Bluetooth RFCOMM link), with [`Exposure::obstacle_port`].
    pub obstacles: Option<PathBuf>,
}

impl RunningRobot {
    /// The `serial://` URL of this robot at `baud`.
    pub fn url(&self, baud: u32) -> String {
        let mut u = format!("serial://{}?baud={baud}", self.device.display());
        if let Some(o) = &self.obstacles {
            u.push_str(&format!("&obstacles={}", o.display()));
        }
        u
    }
}

fn link(dir: Option<&Path>, name: String) -> Option<PathBuf> {
    dir.map(|d| d.join(name))
}

/// Starts one emulator per robot in `robots`, all on `world` with a common clock epoch.
/// `emu` is the per-robot template (its seed is varied per robot).
pub fn spawn_robots(
    world: &SharedWorld,
    robots: &[usize],
    emu: &EmulatorConfig,
    firmware: &FirmwareConfig,
    exposure: &Exposure,
) -> anyhow::Result<Vec<RunningRobot>> {
    let epoch = Instant::now();
    if let Some(d) = &exposure.link_dir {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut out = Vec::new();
    for &id in robots {
        let robot_id = u16::try_from(id).context("robot id above 65535")?;
        let mut ports = vec![PortSpec {
            firmware: FirmwareConfig {
                robot_id,
                ..firmware.clone()
            },
            symlink: link(exposure.link_dir.as_deref(), format!("ttySUR{id}")),
        }];
        if exposure.obstacle_port {
            ports.push(PortSpec {
                firmware: FirmwareConfig {
                    robot_id,
                    ..FirmwareConfig::obstacle_link(robot_id)
                },
                symlink: link(exposure.link_dir.as_deref(), format!("rfcommSUR{id}")),
            });
        }
        let mut cfg = emu.clone();
        cfg.epoch = Some(epoch);
        cfg.seed = emu.seed.wrapping_add(id as u64 * 0x9E37_79B9);
        let onboard = SimOnboard::new(world.clone(), id)?;
        let emulator = Emulator::spawn(cfg, ports, Box::new(onboard))
            .with_context(|| format!("starting the emulator of robot {id}"))?;
        let device = emulator
            .path(0)
            .map(Path::to_path_buf)
            .context("emulator without a port")?;
        let obstacles = emulator.path(1).map(Path::to_path_buf);
        out.push(RunningRobot {
            id,
            emulator,
            device,
            obstacles,
        });
    }
    Ok(out)
}
