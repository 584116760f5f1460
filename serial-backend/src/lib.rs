//! The serial backend: `serial:///dev/ttyUSB0?baud=115200[&obstacles=/dev/rfcomm0]`, the
//! host side of a real robot.
//!
//! The robot's onboard controller speaks the shoal serial protocol (`docs/serial-protocol.md`,
//! the `serial-protocol` crate): COBS-framed, CRC-16/CCITT-FALSE-checked, little-endian
//! messages over a UART, with a version handshake, sequence numbers, acknowledgements and a
//! watchdog on both sides.
//!
//! - [`clock_map`]: robot clock → host clock.
//! - [`link`]: one host link: handshake, liveness, reconnect with backoff, counters.
//! - [`backend`]: [`SerialBackend`], every hal trait over the links.
//!
//! The robot side (the reference firmware and the pty emulator `shoal firmware-emu` runs) is
//! the `firmware-emu` crate; the two share only `serial-protocol`.
//!
//! ```no_run
//! use hal::{Backend, Thrusters};
//! let mut robot = serial_backend::open("/dev/ttyUSB0".as_ref(), 115_200, None)?; // handshake
//! robot.advance_to(0)?;                         // services the link at the driver's time
//! robot.devices().thrusters.set_thrusts_n([0.5, 0.5, 0.5, 0.5])?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod backend;
pub mod clock_map;
pub mod link;

pub use backend::{SerialBackend, SerialConfig};
pub use link::{LinkConfig, LinkStats};
pub use serial_protocol::{SerialError, SerialResult};

use hal::backend::{boxed, DynBackend};
use std::path::Path;
use std::time::Instant;

/// Monotonic time since this clock was made, µs: the edge clock that times the handshake
/// at open (after that the backend runs on the driver's time).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock(Instant);

impl MonotonicClock {
    /// A clock that reads 0 now.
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
pub fn open(device: &Path, baud: u32, obstacles: Option<&Path>) -> SerialResult<DynBackend> {
    let mut cfg = SerialConfig::new(device, baud);
    cfg.obstacles = obstacles.map(Path::to_path_buf);
    let backend = SerialBackend::open(&cfg, &MonotonicClock::new())?;
    Ok(boxed(backend))
}

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
