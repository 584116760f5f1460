//! Errors of the driver crate: configuration, non-finite commands, replay files.

/// Errors of the driver's own logic (configuration, commands, replay files, bus glue).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An error from the hal crate (a backend URL, the propulsion geometry).
    #[error(transparent)]
    Hal(#[from] hal::Error),
    /// A configuration value is out of its allowed range.
    #[error("invalid configuration `{field}` = {value}: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: String,
    },
    /// A wrench or command holds NaN or infinity.
    #[error("non-finite {what}")]
    NonFinite { what: &'static str },
    /// A replay log could not be opened or read.
    #[error("replay log {path}: {reason}")]
    Replay { path: String, reason: String },
    /// An I/O error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Result type of the driver crate.
pub type Result<T> = std::result::Result<T, Error>;
