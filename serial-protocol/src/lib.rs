//! The shoal serial protocol (`docs/serial-protocol.md`), what both ends of the wire share:
//! the host driver (`serial-backend`) and the robot's firmware (`firmware-emu`, or a lab's
//! own).
//!
//! - [`frame`]: CRC-16/CCITT-FALSE, COBS, the resynchronising stream decoder.
//! - [`protocol`]: message types and payload layouts (little-endian, versioned).
//! - [`seq`]: sequence numbers and their gap and duplicate checks.
//! - [`port`]: termios serial ports and pseudo-terminals (the OS edge).
//! - [`SerialError`]: everything that can go wrong on a serial link, each error mapped onto a
//!   `hal::ErrorKind`.

mod error;
pub mod frame;
pub mod port;
pub mod protocol;
pub mod seq;

pub use error::{SerialError, SerialResult};

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
