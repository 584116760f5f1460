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
        /// The setting, e.g. `control.mass_kg` or `geometry`.
        field: &'static str,
        /// The rejected value as text (empty where no single value is to blame).
        value: String,
        /// What the value must be, or why it was refused.
        reason: String,
    },
    /// A wrench or command holds NaN or infinity.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which input was not finite, e.g. `wrench` or `control dt`.
        what: &'static str,
    },
    /// A replay log could not be opened or read.
    #[error("replay log {path}: {reason}")]
    Replay {
        /// The log file's path as given.
        path: String,
        /// What went wrong opening or reading it.
        reason: String,
    },
    /// An I/O error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Result type of the driver crate.
pub type Result<T> = std::result::Result<T, Error>;
