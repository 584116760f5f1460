//! The crate's error type.

use std::path::PathBuf;

use lcm_types::{DecodeError, EncodeError};

/// Everything that can go wrong in `bus`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A signing key that cannot be used (see [`crate::auth::AuthKey::from_file`]).
    #[error("auth key {path}: {reason}")]
    AuthKey { path: String, reason: String },
    /// The URL is not one `bus` accepts (see [`crate::LcmUrl`]).
    #[error("invalid LCM URL `{url}`: {reason}")]
    InvalidUrl { url: String, reason: String },
    /// `lcm_create` returned NULL.
    #[error("lcm_create failed for `{url}`: {hint}")]
    Create { url: String, hint: String },
    /// A channel name liblcm would reject or truncate.
    #[error("invalid channel name `{channel}`: {reason}")]
    InvalidChannel {
        channel: String,
        reason: &'static str,
    },
    /// `lcm_subscribe` returned NULL.
    #[error("subscribing to `{regex}` on `{url}` failed: {hint}")]
    Subscribe {
        regex: String,
        url: String,
        hint: String,
    },
    /// A subscription queue must hold at least one message.
    #[error("subscription queue capacity must be at least 1")]
    ZeroCapacity,
    /// `lcm_publish` reported a failure.
    #[error("publishing on `{channel}` failed (liblcm returned {code})")]
    Publish { channel: String, code: i32 },
    /// A message larger than liblcm's limit of 2^28 bytes.
    #[error("message of {len} bytes on `{channel}` exceeds liblcm's limit of {max} bytes")]
    MessageTooLarge {
        channel: String,
        len: usize,
        max: usize,
    },
    /// A message could not be encoded.
    #[error("encoding a message for `{channel}` failed: {source}")]
    Encode {
        channel: String,
        #[source]
        source: EncodeError,
    },
    /// A message could not be decoded.
    #[error("decoding a message from `{channel}` failed: {source}")]
    Decode {
        channel: String,
        #[source]
        source: DecodeError,
    },
    /// `handle_timeout`/`drain` were called while a dispatch thread owns dispatching.
    #[error("this Lcm has a dispatch thread; handle_timeout/drain need Lcm::new_manual")]
    NotManual,
    /// `handle_timeout`/`drain` were called from inside a subscription callback.
    #[error("handle_timeout/drain called from inside a bus callback (would deadlock)")]
    InCallback,
    /// `lcm_handle_timeout` returned an error (other than a finished log).
    #[error("lcm_handle_timeout failed on `{url}` (returned {code})")]
    Handle { url: String, code: i32 },
    /// The Lcm was shut down, or the log it was playing has ended.
    #[error("the LCM instance is closed")]
    Closed,
    /// A thread could not be started.
    #[error("could not spawn thread `{name}`: {source}")]
    Spawn {
        name: String,
        #[source]
        source: std::io::Error,
    },
    /// A node's `on_message` panicked; its thread stopped.
    #[error("node `{name}` panicked: {message}")]
    NodePanicked { name: String, message: String },
    /// File I/O on an event log.
    #[error("{op} `{path}`: {source}")]
    Io {
        op: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An event that the log format cannot represent.
    #[error("cannot write event to `{path}`: {reason}")]
    BadEvent { path: PathBuf, reason: String },
    /// A channel regex the in-process matcher cannot compile.
    #[error("invalid channel regex `{regex}`: {reason}")]
    InvalidRegex { regex: String, reason: String },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
