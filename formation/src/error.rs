//! The crate's error type.

/// Everything that can go wrong in the formation crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A shape's parameters do not describe a usable formation.
    #[error("invalid shape: {0}")]
    InvalidShape(String),
    /// A configuration value is out of range or inconsistent.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// The configuration file is not valid TOML for [`crate::config::FormationConfig`].
    #[error("cannot parse configuration: {0}")]
    ConfigParse(#[from] toml::de::Error),
    /// The configuration file could not be read.
    #[error("cannot read configuration {path}: {source}")]
    ConfigRead {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;
