//! The robot side of the serial protocol: the reference firmware and the emulator that runs it
//! on pseudo-terminals (`shoal firmware-emu` puts the simulator's physics behind it).
//!
//! - [`firmware`]: the reference firmware state machine (handshake, watchdog, sequence
//!   numbers, acknowledgements) over an [`firmware::Onboard`] set of devices.
//! - [`wire`]: pacing bytes to the baud rate, seeded bit flips, drops and duplicates, and a
//!   wrong-baud resampler.
//! - [`emulator`]: one robot per thread on a pty (plus an optional obstacle-link pty), with
//!   stalls and unplugs.
//!
//! It depends on `hal` and `serial-protocol` only: the host side (`serial-backend`) is not a
//! dependency, so the emulator tests a host the way real firmware would.

pub mod emulator;
pub mod firmware;
pub mod wire;

pub use serial_protocol::{SerialError, SerialResult};

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
