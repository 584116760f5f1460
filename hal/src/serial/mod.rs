//! The serial backend: `serial:///dev/ttyUSB0?baud=115200[&obstacles=/dev/rfcomm0]`.
//!
//! The robot's onboard controller speaks the shoal serial protocol (`docs/serial-protocol.md`):
//! COBS-framed, CRC-16/CCITT-FALSE-checked, little-endian messages over a UART, with a
//! version handshake, sequence numbers, acknowledgements and a watchdog on both sides.
//!
//! - [`frame`]: CRC, COBS, the resynchronising stream decoder.
//! - [`protocol`]: message types and payload layouts.
//! - [`seq`]: sequence numbers; [`clock_map`]: robot clock → host clock.
//! - [`port`]: termios ports and pseudo-terminals (the OS edge).
//! - [`link`]: one host link: handshake, liveness, reconnect with backoff, counters.
//! - [`backend`]: [`SerialBackend`], every hal trait over the links.
//! - [`firmware`], [`wire`], [`emulator`]: the robot side — the reference firmware state
//!   machine, wire pacing and fault injection, and the pty emulator that runs them
//!   (`shoal firmware-emu` puts the simulator's physics behind it).
//!
//! ```no_run
//! use hal::{Backend, Thrusters};
//! let mut robot = hal::serial::open("/dev/ttyUSB0".as_ref(), 115_200, None)?; // handshake
//! robot.advance_to(0)?;                         // services the link at the driver's time
//! robot.devices().thrusters.set_thrusts_n([0.5, 0.5, 0.5, 0.5])?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod backend;
pub mod clock_map;
pub mod emulator;
mod error;
pub mod firmware;
pub mod frame;
pub mod link;
pub mod port;
pub mod protocol;
pub mod seq;
pub mod wire;

pub use backend::{SerialBackend, SerialConfig};
pub use error::{SerialError, SerialResult};
pub use link::{LinkConfig, LinkStats};

use crate::backend::{boxed, DynBackend};
use std::path::Path;
use std::time::Instant;

/// Monotonic time since this clock was made, µs: the edge clock that times the handshake
/// at open (after that the backend runs on the driver's time).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock(Instant);

impl MonotonicClock {
    pub fn new() -> Self {
        Self(Instant::now())
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl bus::Clock for MonotonicClock {
    fn now_utime(&self) -> i64 {
        i64::try_from(self.0.elapsed().as_micros()).unwrap_or(i64::MAX)
    }
}

/// Opens a serial backend (what `serial://` URLs open to): both links, with handshakes
/// timed by a [`MonotonicClock`]. Fails with a clear [`SerialError`]: missing device, no
/// permission, not a tty, unsupported baud, no answer, garbage only (wrong baud), version
/// mismatch.
pub fn open(device: &Path, baud: u32, obstacles: Option<&Path>) -> crate::Result<DynBackend> {
    let mut cfg = SerialConfig::new(device, baud);
    cfg.obstacles = obstacles.map(Path::to_path_buf);
    let backend = SerialBackend::open(&cfg, &MonotonicClock::new())?;
    Ok(boxed(backend))
}
