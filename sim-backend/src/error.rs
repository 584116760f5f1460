//! The crate's error type.

use hal::error::{DeviceError, ErrorKind};

/// Everything that can go wrong in the simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is missing, non-finite or out of its range.
    #[error("invalid sim config: {0}")]
    Config(String),
    /// The TOML text of a config could not be parsed.
    #[error("cannot parse sim config: {0}")]
    ConfigParse(String),
    /// A command (thrust, servo angle) was non-finite or otherwise unusable; it was not applied.
    #[error("rejected command: {0}")]
    InvalidCommand(String),
    /// A robot index that the world does not have.
    #[error("no robot with index {0}")]
    NoSuchRobot(usize),
    /// The robot's IMU is dropped out (fault injection).
    #[error("imu dropout on robot {0}")]
    ImuDropout(usize),
    /// The shared world's lock was poisoned by a panicking thread.
    #[error("sim world lock poisoned")]
    Poisoned,
    /// A `sim://` URL could not be parsed.
    #[error("bad sim url: {0}")]
    Url(String),
    /// A file could not be read.
    #[error("io error: {0}")]
    Io(String),
    /// A message could not be encoded.
    #[error("cannot encode {0}")]
    Encode(String),
    /// `sim://link`: no IMU sample from the sim for longer than the stale timeout.
    #[error("sim link of robot {robot}: no IMU sample for {age_us} µs")]
    LinkStale {
        /// The linked robot's id.
        robot: i32,
        /// The driver's time minus the last sample's stamp (or the first read's time if no
        /// sample came yet), µs.
        age_us: i64,
    },
    /// `sim://link`: the bus is gone (publish failed, subscription closed).
    #[error("sim link down: {0}")]
    LinkDown(String),
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl DeviceError for Error {
    fn kind(&self) -> ErrorKind {
        match self {
            Error::InvalidCommand(_) => ErrorKind::OutOfRange,
            Error::ImuDropout(_) | Error::LinkStale { .. } => ErrorKind::Timeout,
            Error::LinkDown(_) => ErrorKind::Disconnected,
            Error::Poisoned | Error::NoSuchRobot(_) => ErrorKind::Disconnected,
            Error::Config(_)
            | Error::ConfigParse(_)
            | Error::Url(_)
            | Error::Io(_)
            | Error::Encode(_) => ErrorKind::Other,
        }
    }
}

/// Checks that `value` is finite and within `min..=max`, naming it in the error.
pub(crate) fn check_range(name: &str, value: f64, min: f64, max: f64) -> Result<()> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "{name} = {value} is outside {min}..={max}"
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_map_to_hal() {
        assert_eq!(
            Error::InvalidCommand("x".into()).kind(),
            ErrorKind::OutOfRange
        );
        assert_eq!(Error::ImuDropout(0).kind(), ErrorKind::Timeout);
        assert_eq!(Error::Poisoned.kind(), ErrorKind::Disconnected);
    }

    #[test]
    fn check_range_rejects_nan_and_out_of_range() {
        assert!(check_range("a", 1.0, 0.0, 2.0).is_ok());
        assert!(check_range("a", f64::NAN, 0.0, 2.0).is_err());
        assert!(check_range("a", 3.0, 0.0, 2.0).is_err());
        assert!(check_range("a", f64::INFINITY, 0.0, f64::INFINITY).is_err());
    }
}
