//! The error trio shared by every device trait, in the style of embedded-hal:
//! each trait has its own `Error` associated type, every such type implements
//! [`DeviceError`], and [`DeviceError::kind`] classifies it into a common [`ErrorKind`]
//! that generic code (the driver node) can act on without knowing the backend.

use std::fmt;

/// A backend-independent classification of a device error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The device did not answer in time.
    Timeout,
    /// The link to the device is gone (cable, Bluetooth, process).
    Disconnected,
    /// A command was outside what the device accepts (should have been caught before).
    OutOfRange,
    /// Data from the device failed a check (CRC, framing, decode).
    Corrupt,
    /// The device or backend does not support this operation.
    Unsupported,
    /// A recorded source (replay) has no more data.
    Exhausted,
    /// Anything else.
    Other,
}

impl ErrorKind {
    /// A short lowercase name, used in counters and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::Disconnected => "disconnected",
            ErrorKind::OutOfRange => "out_of_range",
            ErrorKind::Corrupt => "corrupt",
            ErrorKind::Unsupported => "unsupported",
            ErrorKind::Exhausted => "exhausted",
            ErrorKind::Other => "other",
        }
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Implemented by every device trait's `Error` type.
pub trait DeviceError: fmt::Debug + fmt::Display {
    /// The backend-independent kind of this error.
    fn kind(&self) -> ErrorKind;
}

impl DeviceError for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

impl DeviceError for std::convert::Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// A type-erased device error: the kind plus the backend's message.
/// Used by boxed backends ([`crate::backend::DynBackend`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{kind}: {message}")]
pub struct AnyError {
    /// The backend-independent kind.
    pub kind: ErrorKind,
    /// The backend's own description.
    pub message: String,
}

impl AnyError {
    /// An error of `kind` with the backend's `message`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// Erases any device error, keeping its kind and message.
    pub fn from_device<E: DeviceError>(e: &E) -> Self {
        Self::new(e.kind(), e.to_string())
    }
}

impl DeviceError for AnyError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

/// Errors of the hal crate's own logic: backend URLs and the propulsion geometry.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A backend URL could not be parsed.
    #[error("bad backend URL `{url}`: {reason}")]
    BadUrl {
        /// The URL as given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A configuration value is out of its allowed range.
    #[error("invalid configuration `{field}` = {value}: {reason}")]
    Config {
        /// The key, as a user writes it (`geometry.max_thrust_n`).
        field: &'static str,
        /// The value given.
        value: String,
        /// Why it is refused.
        reason: String,
    },
}

/// Result type of the hal crate.
pub type Result<T> = std::result::Result<T, Error>;
