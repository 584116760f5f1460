//! The crate's error type.

use std::path::PathBuf;

use lcm_types::{DecodeError, EncodeError};

/// Everything that can go wrong in `bus`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A signing key that cannot be used (see [`crate::auth::AuthKey::from_file`]).
    #[error("auth key {path}: {reason}")]
    AuthKey {
        /// The file.
        path: String,
        /// Why it failed.
        reason: String,
    },
    /// The URL is not one `bus` accepts (see [`crate::LcmUrl`]).
    #[error("invalid LCM URL `{url}`: {reason}")]
    InvalidUrl {
        /// The URL as given.
        url: String,
        /// Why it failed.
        reason: String,
    },
    /// `lcm_create` returned NULL.
    #[error("lcm_create failed for `{url}`: {hint}")]
    Create {
        /// The URL as given.
        url: String,
        /// What to check.
        hint: String,
    },
    /// A channel name liblcm would reject or truncate.
    #[error("invalid channel name `{channel}`: {reason}")]
    InvalidChannel {
        /// The channel.
        channel: String,
        /// Why it failed.
        reason: &'static str,
    },
    /// `lcm_subscribe` returned NULL.
    #[error("subscribing to `{regex}` on `{url}` failed: {hint}")]
    Subscribe {
        /// The channel regex.
        regex: String,
        /// The URL as given.
        url: String,
        /// What to check.
        hint: String,
    },
    /// A subscription queue must hold at least one message.
    #[error("subscription queue capacity must be at least 1")]
    ZeroCapacity,
    /// `lcm_publish` reported a failure.
    #[error("publishing on `{channel}` failed (liblcm returned {code})")]
    Publish {
        /// The channel.
        channel: String,
        /// liblcm's return code.
        code: i32,
    },
    /// A message larger than liblcm's limit of 2^28 bytes.
    #[error("message of {len} bytes on `{channel}` exceeds liblcm's limit of {max} bytes")]
    MessageTooLarge {
        /// The channel.
        channel: String,
        /// The message size, bytes.
        len: usize,
        /// liblcm's limit, bytes.
        max: usize,
    },
    /// A message could not be encoded.
    #[error("encoding a message for `{channel}` failed: {source}")]
    Encode {
        /// The channel.
        channel: String,
        /// The underlying error.
        #[source]
        source: EncodeError,
    },
    /// A message could not be decoded.
    #[error("decoding a message from `{channel}` failed: {source}")]
    Decode {
        /// The channel.
        channel: String,
        /// The underlying error.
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
    Handle {
        /// The URL as given.
        url: String,
        /// liblcm's return code.
        code: i32,
    },
    /// The Lcm was shut down, or the log it was playing has ended.
    #[error("the LCM instance is closed")]
    Closed,
    /// A thread could not be started.
    #[error("could not spawn thread `{name}`: {source}")]
    Spawn {
        /// The thread's name.
        name: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A node's `on_message` panicked; its thread stopped.
    #[error("node `{name}` panicked: {message}")]
    NodePanicked {
        /// The node's name.
        name: String,
        /// The panic message.
        message: String,
    },
    /// File I/O on an event log.
    #[error("{op} `{path}`: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An event that the log format cannot represent.
    #[error("cannot write event to `{path}`: {reason}")]
    BadEvent {
        /// The file.
        path: PathBuf,
        /// Why it failed.
        reason: String,
    },
    /// A channel regex the in-process matcher cannot compile.
    #[error("invalid channel regex `{regex}`: {reason}")]
    InvalidRegex {
        /// The channel regex.
        regex: String,
        /// Why it failed.
        reason: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
