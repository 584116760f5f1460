//! Subscriptions: the C callback, the bounded queue behind it, and the handle users hold.

use std::any::Any;
use std::borrow::Cow;
use std::ffi::{c_void, CStr};
use std::os::raw::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use crossbeam_channel::{Receiver, RecvError, RecvTimeoutError, Sender, TryRecvError};
use lcm_types::DecodeError;

use crate::clock::Clock;
use crate::ffi;
use crate::lcm::Shared;
use crate::stats::{Counters, Outcome, StatsRegistry, SubscriptionStats};

/// One message as delivered to a subscriber.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<T> {
    /// When the dispatcher saw it, from the `Lcm`'s [`Clock`]. Metadata for tools only: module
    /// logic takes time from the message's own `utime`.
    pub recv_utime: i64,
    /// The channel it arrived on.
    pub channel: String,
    /// The decoded message (raw bytes for [`crate::Lcm::subscribe_raw`]).
    pub msg: T,
}

/// Turns a packet into the subscription's message type.
pub(crate) type DecodeFn<T> = fn(&[u8]) -> Result<T, DecodeError>;

/// What the C callback sees through its `user_data` pointer.
pub(crate) struct HandlerCtx<T> {
    pub(crate) tx: Sender<Received<T>>,
    pub(crate) decode: DecodeFn<T>,
    pub(crate) counters: Arc<Counters>,
    pub(crate) stats: Arc<StatsRegistry>,
    pub(crate) clock: Arc<dyn Clock>,
}

impl<T: Send + 'static> HandlerCtx<T> {
    fn deliver(&self, channel: &str, data: &[u8]) {
        let outcome = match (self.decode)(data) {
            Ok(msg) => {
                let r = Received {
                    recv_utime: self.clock.now_utime(),
                    channel: channel.to_owned(),
                    msg,
                };
                // Drop-newest: a full (or abandoned) queue loses this message, counted.
                match self.tx.try_send(r) {
                    Ok(()) => Outcome::Queued,
                    Err(_) => Outcome::Dropped,
                }
            }
            Err(e) => {
                tracing::debug!(channel, error = %e, "undecodable packet");
                Outcome::of_decode_error(&e)
            }
        };
        self.stats.channel(channel).record(data.len(), outcome);
        self.counters.record(data.len(), outcome);
    }
}

/// Reads the channel and payload liblcm hands to a callback.
///
/// # Safety
/// `rbuf` and `channel` must be the pointers liblcm passed to the callback that is running.
unsafe fn packet_parts<'a>(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
) -> Option<(Cow<'a, str>, &'a [u8])> {
    if rbuf.is_null() || channel.is_null() {
        return None;
    }
    // SAFETY: liblcm passes a NUL-terminated channel valid for the whole callback.
    let channel = unsafe { CStr::from_ptr(channel) }.to_string_lossy();
    // SAFETY: `rbuf` is non-null and valid for the callback.
    let rbuf = unsafe { &*rbuf };
    let data: &[u8] = if rbuf.data.is_null() || rbuf.data_size == 0 {
        &[]
    } else {
        let len = usize::try_from(rbuf.data_size).ok()?;
        // SAFETY: liblcm guarantees `data` points at `data_size` readable bytes for the call.
        unsafe { std::slice::from_raw_parts(rbuf.data.cast::<u8>(), len) }
    };
    Some((channel, data))
}

/// The `lcm_msg_handler_t` for a subscription of `T`. Never unwinds into C.
pub(crate) unsafe extern "C" fn on_message<T: Send + 'static>(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
    user: *mut c_void,
) {
    if user.is_null() {
        return;
    }
    // SAFETY: `user` is `Arc::as_ptr` of a `HandlerCtx<T>` that `Shared` keeps alive until this
    // subscription is unsubscribed and no `lcm_handle` call can still be running it.
    let ctx = unsafe { &*user.cast::<HandlerCtx<T>>() };
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: these are the pointers liblcm passed to this very call.
        if let Some((channel, data)) = unsafe { packet_parts(rbuf, channel) } {
            ctx.deliver(&channel, data);
        }
    }));
    if result.is_err() {
        ctx.stats.callback_panics.fetch_add(1, Ordering::Relaxed);
    }
}

/// A type-erased, keep-alive reference to a handler context.
pub(crate) type CtxKeepAlive = Arc<dyn Any + Send + Sync>;

/// A live subscription. Messages arrive on [`Subscription::receiver`]; dropping it (or calling
/// [`Subscription::unsubscribe`]) unsubscribes.
///
/// The queue is bounded: when it is full the newest message is dropped and counted in
/// [`Subscription::stats`] and in the channel's [`crate::ChannelStats::dropped`].
pub struct Subscription<T> {
    pub(crate) id: u64,
    pub(crate) regex: String,
    pub(crate) rx: Receiver<Received<T>>,
    pub(crate) counters: Arc<Counters>,
    pub(crate) shared: Arc<Shared>,
}

impl<T> std::fmt::Debug for Subscription<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscription")
            .field("id", &self.id)
            .field("regex", &self.regex)
            .field("queued", &self.rx.len())
            .finish()
    }
}

impl<T> Subscription<T> {
    /// The channel regex this subscription was made with.
    pub fn regex(&self) -> &str {
        &self.regex
    }
    /// The queue, for `select!` and iteration. It disconnects (after the queued messages) when
    /// the subscription ends: `unsubscribe`, `Lcm` dropped, or end of a played-back log.
    pub fn receiver(&self) -> &Receiver<Received<T>> {
        &self.rx
    }
    /// Blocks for the next message.
    pub fn recv(&self) -> Result<Received<T>, RecvError> {
        self.rx.recv()
    }
    /// Waits up to `timeout` for the next message.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Received<T>, RecvTimeoutError> {
        self.rx.recv_timeout(timeout)
    }
    /// The next message if one is queued.
    pub fn try_recv(&self) -> Result<Received<T>, TryRecvError> {
        self.rx.try_recv()
    }
    /// Everything queued right now.
    pub fn try_iter(&self) -> crossbeam_channel::TryIter<'_, Received<T>> {
        self.rx.try_iter()
    }
    /// This subscription's counters.
    pub fn stats(&self) -> SubscriptionStats {
        self.counters.subscription_snapshot()
    }
    /// Unsubscribes now (idempotent; dropping the handle does the same). Messages already
    /// queued stay readable; after them the receiver reports disconnection.
    pub fn unsubscribe(&self) {
        self.shared.remove_subscription(self.id);
    }
}

impl<T> Drop for Subscription<T> {
    fn drop(&mut self) {
        self.shared.remove_subscription(self.id);
    }
}
