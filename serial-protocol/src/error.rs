//! Errors of the serial backend, each mapped onto a [`ErrorKind`].

use hal::error::{DeviceError, ErrorKind};
use std::path::PathBuf;

/// Everything that can go wrong on a serial link, with what to do about it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SerialError {
    #[error(
        "serial device {path} does not exist (is the adapter plugged in? try `ls /dev/serial/by-id`)"
    )]
    NoSuchDevice { path: PathBuf },
    #[error(
        "permission denied opening {path}: add your user to the `dialout` group \
         (`sudo usermod -aG dialout $USER`, then log in again) or fix the udev rule"
    )]
    PermissionDenied { path: PathBuf },
    #[error("{path} is not a serial port (not a tty)")]
    NotATty { path: PathBuf },
    #[error("{path} is busy: another process has it open exclusively")]
    Busy { path: PathBuf },
    #[error(
        "baud rate {baud} is not supported (standard rates 9600 .. 4000000, e.g. 115200, 921600)"
    )]
    UnsupportedBaud { baud: u32 },
    #[error("{path}: {what}: {source}")]
    Io {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path}: no answer to HELLO within {waited_ms} ms at {baud} baud (handshake timeout): \
         is the robot powered and its firmware running, and is this the right port?"
    )]
    HandshakeTimeout {
        path: PathBuf,
        baud: u32,
        waited_ms: u64,
    },
    #[error(
        "{path}: received {bytes} bytes but no valid frame within {waited_ms} ms at {baud} baud: \
         wrong baud rate? (the robot's firmware sets it; try 115200 or 921600)"
    )]
    NoValidFrame {
        path: PathBuf,
        baud: u32,
        bytes: u64,
        waited_ms: u64,
    },
    #[error(
        "{path}: robot speaks serial protocol v{device_major}.{device_minor}, this host v{host_major}.x: \
         update the firmware or shoal"
    )]
    VersionMismatch {
        path: PathBuf,
        device_major: u8,
        device_minor: u8,
        host_major: u8,
    },
    #[error(
        "{path}: the line echoes what the host sends and nothing else answers \
         (a loopback plug, TX wired to RX, or a terminal with echo on)"
    )]
    Echo { path: PathBuf },
    #[error("{path}: expected a {expected} link, the device says it is a {got} link")]
    WrongLinkRole {
        path: PathBuf,
        expected: &'static str,
        got: &'static str,
    },
    #[error("{path}: link down ({reason})")]
    LinkDown { path: PathBuf, reason: String },
    #[error("{what} = {value} refused: {reason}")]
    OutOfRange {
        what: &'static str,
        value: String,
        reason: String,
    },
    #[error("frame body of {len} bytes does not fit a frame (3..=254)")]
    FrameTooLong { len: usize },
    #[error("the device has no {what}")]
    Unsupported { what: &'static str },
    #[error("no {what} received yet")]
    NoData { what: &'static str },
    #[error("serial backend state lock poisoned (a thread panicked)")]
    Poisoned,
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
