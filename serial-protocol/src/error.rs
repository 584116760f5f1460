//! Errors of the serial backend, each mapped onto a [`ErrorKind`].

use hal::error::{DeviceError, ErrorKind};
use std::path::PathBuf;

/// Everything that can go wrong on a serial link, with what to do about it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SerialError {
    /// Opening the port failed with `ENOENT`, `ENXIO` or `ENODEV`: nothing is there (adapter
    /// unplugged, wrong path).
    #[error(
        "serial device {path} does not exist (is the adapter plugged in? try `ls /dev/serial/by-id`)"
    )]
    NoSuchDevice {
        /// The device path, as given.
        path: PathBuf,
    },
    /// Opening the port failed with `EACCES` or `EPERM`.
    #[error(
        "permission denied opening {path}: add your user to the `dialout` group \
         (`sudo usermod -aG dialout $USER`, then log in again) or fix the udev rule"
    )]
    PermissionDenied {
        /// The device path, as given.
        path: PathBuf,
    },
    /// The path opened but termios refused it (`ENOTTY` or `EINVAL`): not a terminal device.
    #[error("{path} is not a serial port (not a tty)")]
    NotATty {
        /// The device path, as given.
        path: PathBuf,
    },
    /// Opening the port failed with `EBUSY`.
    #[error("{path} is busy: another process has it open exclusively")]
    Busy {
        /// The device path, as given.
        path: PathBuf,
    },
    /// Not a standard rate: it has no termios constant ([`crate::port::baud_rate`]).
    #[error(
        "baud rate {baud} is not supported (standard rates 9600 .. 4000000, e.g. 115200, 921600)"
    )]
    UnsupportedBaud {
        /// The rate asked for, baud.
        baud: u32,
    },
    /// Another OS error opening, configuring or polling the port (read and write errors
    /// are [`SerialError::LinkDown`]).
    #[error("{path}: {what}: {source}")]
    Io {
        /// The device path, as given.
        path: PathBuf,
        /// The operation that failed: `open`, `configure (termios)` or `poll`.
        what: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// No `HELLO_ACK` for the current session within the handshake time: the line stayed
    /// silent, or the robot sent frames but never answered this session's `HELLO`.
    #[error(
        "{path}: no answer to HELLO within {waited_ms} ms at {baud} baud (handshake timeout): \
         is the robot powered and its firmware running, and is this the right port?"
    )]
    HandshakeTimeout {
        /// The device path, as given.
        path: PathBuf,
        /// The host's baud rate.
        baud: u32,
        /// How long the host waited, ms.
        waited_ms: u64,
    },
    /// The handshake timed out with bytes received but not one valid frame from the robot:
    /// usually a baud-rate mismatch.
    #[error(
        "{path}: received {bytes} bytes but no valid frame within {waited_ms} ms at {baud} baud: \
         wrong baud rate? (the robot's firmware sets it; try 115200 or 921600)"
    )]
    NoValidFrame {
        /// The device path, as given.
        path: PathBuf,
        /// The host's baud rate.
        baud: u32,
        /// Bytes received during the handshake.
        bytes: u64,
        /// How long the host waited, ms.
        waited_ms: u64,
    },
    /// The `HELLO_ACK` carries another major protocol version than
    /// [`VERSION_MAJOR`](crate::protocol::VERSION_MAJOR).
    #[error(
        "{path}: robot speaks serial protocol v{device_major}.{device_minor}, this host v{host_major}.x: \
         update the firmware or shoal"
    )]
    VersionMismatch {
        /// The device path, as given.
        path: PathBuf,
        /// The robot's major version.
        device_major: u8,
        /// The robot's minor version.
        device_minor: u8,
        /// The host's major version.
        host_major: u8,
    },
    /// The handshake timed out and the only valid frames received were host → robot ones
    /// (the host's own, coming back).
    #[error(
        "{path}: the line echoes what the host sends and nothing else answers \
         (a loopback plug, TX wired to RX, or a terminal with echo on)"
    )]
    Echo {
        /// The device path, as given.
        path: PathBuf,
    },
    /// The `HELLO_ACK`'s `link_role` is not the one this port was opened for (the controller
    /// on the main port, the obstacle link on the second).
    #[error("{path}: expected a {expected} link, the device says it is a {got} link")]
    WrongLinkRole {
        /// The device path, as given.
        path: PathBuf,
        /// The role the host expected: `controller` or `obstacle`.
        expected: &'static str,
        /// The role the device announced: `controller`, `obstacle` or `unknown`.
        got: &'static str,
    },
    /// The link is not up (end of file, a read or write error, a timeout, a failed
    /// handshake): nothing is sent until it is back.
    #[error("{path}: link down ({reason})")]
    LinkDown {
        /// The device path, as given (empty when not known).
        path: PathBuf,
        /// What took it down, for people.
        reason: String,
    },
    /// A command value the host refuses to send: non-finite, or beyond the limits the robot
    /// announced in `HELLO_ACK`.
    #[error("{what} = {value} refused: {reason}")]
    OutOfRange {
        /// The quantity, e.g. a thrust or a servo angle.
        what: &'static str,
        /// The value as given, formatted.
        value: String,
        /// Which check it failed.
        reason: String,
    },
    /// [`encode_frame`](crate::frame::encode_frame) was given a body shorter than
    /// [`MIN_BODY_LEN`](crate::frame::MIN_BODY_LEN) or longer than
    /// [`MAX_BODY_LEN`](crate::frame::MAX_BODY_LEN) bytes.
    #[error("frame body of {len} bytes does not fit a frame (3..=254)")]
    FrameTooLong {
        /// Length of the body, bytes.
        len: usize,
    },
    /// The robot did not announce this capability in its `HELLO_ACK`.
    #[error("the device has no {what}")]
    Unsupported {
        /// The missing device, e.g. `depth sensor`.
        what: &'static str,
    },
    /// The capability exists but no reading has arrived yet.
    #[error("no {what} received yet")]
    NoData {
        /// The reading asked for, e.g. `depth`.
        what: &'static str,
    },
    /// A thread panicked while holding the serial backend's shared state.
    #[error("serial backend state lock poisoned (a thread panicked)")]
    Poisoned,
    /// Setting up or using a pseudo-terminal (the emulator's side) failed; the text says which
    /// step and why.
    #[error("pseudo-terminal: {0}")]
    Pty(String),
}

impl DeviceError for SerialError {
    fn kind(&self) -> ErrorKind {
        match self {
            SerialError::HandshakeTimeout { .. } | SerialError::NoData { .. } => ErrorKind::Timeout,
            SerialError::NoSuchDevice { .. }
            | SerialError::LinkDown { .. }
            | SerialError::Poisoned => ErrorKind::Disconnected,
            SerialError::NoValidFrame { .. } => ErrorKind::Corrupt,
            SerialError::OutOfRange { .. } | SerialError::FrameTooLong { .. } => {
                ErrorKind::OutOfRange
            }
            SerialError::Unsupported { .. } | SerialError::UnsupportedBaud { .. } => {
                ErrorKind::Unsupported
            }
            SerialError::PermissionDenied { .. }
            | SerialError::NotATty { .. }
            | SerialError::Busy { .. }
            | SerialError::Io { .. }
            | SerialError::VersionMismatch { .. }
            | SerialError::WrongLinkRole { .. }
            | SerialError::Echo { .. }
            | SerialError::Pty(_) => ErrorKind::Other,
        }
    }
}

/// Result type of the serial backend.
pub type SerialResult<T> = std::result::Result<T, SerialError>;
