//! shoal's LCM bus: safe bindings over liblcm 1.3.1 (bindgen), typed publish/subscribe with
//! bounded counted queues, LCM event logs in Rust, and the [`node::Node`] module contract.
//!
//! ```
//! use bus::Lcm;
//! let lcm = Lcm::new_manual("memq://").unwrap();
//! let sub = lcm.subscribe_raw("SHOAL_.*", 16).unwrap();
//! lcm.publish_raw("SHOAL_GOAL", b"hello").unwrap();
//! lcm.drain().unwrap();
//! let got = sub.try_recv().unwrap();
//! assert_eq!((got.channel.as_str(), got.msg.as_slice()), ("SHOAL_GOAL", &b"hello"[..]));
//! ```
//!
//! # URLs
//! `udpm://239.255.76.67:7667?ttl=0` (multicast; `ttl=0` is added when absent), `memq://`
//! (in-process, private to one [`Lcm`]), `file://path?mode=r|w|a&speed=N` (event logs). See
//! [`LcmUrl`].
//!
//! # Thread safety
//! - [`Lcm`] is `Send + Sync`; share it as `Arc<Lcm>`. `publish`, `publish_raw`, `subscribe*`,
//!   `stats` and dropping a [`Subscription`] may happen on any thread, concurrently.
//! - Messages are dispatched by exactly one thread at a time: the instance's dispatch thread
//!   (default; started at the first subscription, joined when the `Lcm` drops, then
//!   `lcm_destroy`), or in manual mode ([`Lcm::new_manual`]) whichever thread calls
//!   [`Lcm::handle_timeout`] / [`Lcm::drain`] (calls are serialised).
//! - liblcm runs callbacks on the dispatching thread. Ours only decode, count and `try_send` into
//!   the subscription's bounded queue, never block, never call back into liblcm (recursive
//!   `lcm_handle` aborts), and catch panics so nothing unwinds into C. A corrupt packet is
//!   counted and skipped; dispatch continues.
//! - Subscription queues drop the newest message when full; drops and decode errors (wrong
//!   fingerprint vs corrupt body) are counted per subscription and per channel ([`Lcm::stats`]).
//!   liblcm's own queue is unlimited by default so these are the only drops (besides the
//!   kernel's, for udpm).
//! - [`Lcm::subscribe_callback`] runs a closure in place on the dispatching thread with the
//!   payload borrowed from liblcm (no copy, no queue); it may publish, subscribe and unsubscribe
//!   but not dispatch ([`Lcm::handle_timeout`] returns [`Error::InCallback`] there).
//! - `recv_utime` comes from an injected [`Clock`] (default [`SystemClock`]); it is metadata for
//!   tools and never used by module logic.
//!
//! # Caveats
//! - `memq://` drops messages published while no subscription matches (liblcm behaviour).
//! - `file://` playback starts at creation; subscribe before dispatching. With a dispatch thread
//!   only the first subscription is guaranteed to see the first events, so prefer manual mode
//!   for playback. When the log ends every subscription disconnects.

pub mod auth;
pub mod channel;
pub mod clock;
pub mod error;
pub mod eventlog;
pub mod ffi;
pub mod lcm;
pub mod node;
mod raw;
pub mod rejects;
pub mod source;
pub mod stamp;
pub mod stats;
pub mod subscription;
pub mod url;

pub use channel::{validate_channel, ChannelMatcher, MAX_CHANNEL_LEN, MAX_MESSAGE_SIZE};
pub use clock::{Clock, ManualClock, SystemClock};
pub use error::{Error, Result};
pub use lcm::{HandleStatus, Lcm, LcmBuilder, DEFAULT_DISPATCH_TIMEOUT};
pub use stats::{BusStats, ChannelStats, SubscriptionStats};
pub use subscription::{CallbackSubscription, Packet, Received, Subscription};
pub use url::{FileMode, LcmUrl};
