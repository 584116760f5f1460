//! Seeded random streams: one independent ChaCha8 stream per (robot, subsystem).
//!
//! Giving every consumer its own stream keeps runs reproducible even when some consumers draw
//! a varying number of samples: the obstacle sensor of robot 2 drawing more because an
//! obstacle appeared never changes robot 0's turbulence.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Who draws from a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum Subsystem {
    /// The spatial/temporal current field (world-wide).
    CurrentField = 1,
    /// A robot's turbulence process.
    Turbulence = 2,
    /// A robot's IMU model.
    Imu = 3,
    /// A robot's obstacle sensor.
    Sensing = 4,
    /// A robot's depth sensor.
    Depth = 5,
}

/// Index used for world-wide streams in place of a robot index.
pub const WORLD: u32 = u32::MAX;

/// The stream for `(robot, subsystem)` of a run with `seed`.
///
/// ```
/// use rand::RngCore;
/// use sim_backend::rng::{stream, Subsystem};
/// let mut a = stream(7, 0, Subsystem::Imu);
/// let mut b = stream(7, 0, Subsystem::Imu);
/// let mut c = stream(7, 1, Subsystem::Imu);
/// let x = a.next_u64();
/// assert_eq!(x, b.next_u64());
/// assert_ne!(x, c.next_u64());
/// ```
pub fn stream(seed: u64, robot: u32, subsystem: Subsystem) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((u64::from(robot) << 8) | subsystem as u64);
    rng
}
