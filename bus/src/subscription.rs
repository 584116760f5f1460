//! Subscriptions: the C callback, the bounded queue behind it, and the handle users hold.

use std::any::Any;
use std::borrow::Cow;
use std::cell::Cell;
use std::ffi::{c_void, CStr};
use std::os::raw::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, PoisonError};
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

/// A packet as seen by a callback subscription, borrowed from liblcm's buffer for the duration
/// of the call (no copy).
#[derive(Clone, Copy)]
pub struct Packet<'a> {
    /// The channel it arrived on.
    pub channel: &'a str,
    /// The raw payload.
    pub data: &'a [u8],
    clock: &'a dyn Clock,
}

impl std::fmt::Debug for Packet<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Packet")
            .field("channel", &self.channel)
            .field("len", &self.data.len())
            .finish()
    }
}

impl Packet<'_> {
    /// Now, from the `Lcm`'s [`Clock`] (read on demand, so callbacks that do not need it do
    /// not pay for it). Metadata only.
    pub fn recv_utime(&self) -> i64 {
        self.clock.now_utime()
    }
}

/// Where a subscription's packets go. Runs on the dispatching thread; `local` is state only
/// the dispatching thread touches.
pub(crate) trait Sink: Send + Sync + 'static {
    type Local: Send + 'static;
    fn deliver(
        &self,
        local: &mut Self::Local,
        channel: &str,
        data: &[u8],
        clock: &dyn Clock,
    ) -> Outcome;
}

/// Decode, then `try_send` into a bounded queue (drop-newest when full).
pub(crate) struct QueueSink<T> {
    pub(crate) tx: Sender<Received<T>>,
    pub(crate) decode: DecodeFn<T>,
}

impl<T: Send + 'static> Sink for QueueSink<T> {
    type Local = ();

    #[inline]
    fn deliver(&self, _: &mut (), channel: &str, data: &[u8], clock: &dyn Clock) -> Outcome {
        match (self.decode)(data) {
            Ok(msg) => {
                let r = Received {
                    recv_utime: clock.now_utime(),
                    channel: channel.to_owned(),
                    msg,
                };
                match self.tx.try_send(r) {
                    Ok(()) => Outcome::Queued,
                    Err(_) => Outcome::Dropped,
                }
            }
            Err(e) => {
                tracing::debug!(channel, error = %e, "undecodable packet");
                Outcome::of_decode_error(&e)
            }
        }
    }
}

/// A user callback (raw packets), called in place on the dispatching thread.
pub(crate) type RawCallback = Box<dyn FnMut(Packet<'_>) + Send>;

/// Calls the callback kept in the context's dispatch-local state.
pub(crate) struct CallbackSink;

impl Sink for CallbackSink {
    type Local = RawCallback;

    #[inline]
    fn deliver(
        &self,
        f: &mut RawCallback,
        channel: &str,
        data: &[u8],
        clock: &dyn Clock,
    ) -> Outcome {
        f(Packet {
            channel,
            data,
            clock,
        });
        Outcome::Queued
    }
}

/// State of a context that only the dispatching thread touches.
pub(crate) struct Local<L> {
    /// The last channel seen and its counters (most subscriptions see one channel).
    channel_cache: Option<(String, Arc<Counters>)>,
    /// With a signing key: checks every packet before the sink sees its payload.
    verifier: Option<crate::auth::Verifier>,
    sink: L,
}

/// What the C callback sees through its `user_data` pointer.
pub(crate) struct HandlerCtx<S: Sink> {
    pub(crate) sink: S,
    pub(crate) counters: Arc<Counters>,
    pub(crate) stats: Arc<StatsRegistry>,
    pub(crate) clock: Arc<dyn Clock>,
    /// Uncontended in practice (callbacks are serialised); the Mutex makes it `Sync`.
    local: Mutex<Local<S::Local>>,
}

impl<S: Sink> HandlerCtx<S> {
    pub(crate) fn new(
        sink: S,
        local: S::Local,
        stats: Arc<StatsRegistry>,
        clock: Arc<dyn Clock>,
        verifier: Option<crate::auth::Verifier>,
    ) -> Self {
        Self {
            sink,
            counters: Arc::new(Counters::default()),
            stats,
            clock,
            local: Mutex::new(Local {
                channel_cache: None,
                verifier,
                sink: local,
            }),
        }
    }

    #[inline]
    fn deliver(&self, channel: &str, data: &[u8]) {
        let mut local = self.local.lock().unwrap_or_else(PoisonError::into_inner);
        let local = &mut *local;
        let outcome = match local.verifier.as_mut().map(|v| v.verify(channel, data)) {
            None => self
                .sink
                .deliver(&mut local.sink, channel, data, &*self.clock),
            Some(Ok(payload)) => self
                .sink
                .deliver(&mut local.sink, channel, payload, &*self.clock),
            Some(Err(r)) => {
                tracing::debug!(channel, reason = %r, "packet dropped by signature check");
                Outcome::of_auth_reject(r)
            }
        };
        self.counters.record(data.len(), outcome);
        match &local.channel_cache {
            Some((name, c)) if name == channel => c.record(data.len(), outcome),
            _ => {
                let c = self.stats.channel(channel);
                c.record(data.len(), outcome);
                local.channel_cache = Some((channel.to_owned(), c));
            }
        }
    }
}

thread_local! {
    /// True while this thread runs one of our liblcm callbacks.
    static IN_CALLBACK: Cell<bool> = const { Cell::new(false) };
}

/// True if the current thread is inside a bus callback (where dispatching would deadlock).
pub(crate) fn in_callback() -> bool {
    IN_CALLBACK.with(Cell::get)
}

struct CallbackFlag;

impl CallbackFlag {
    fn set() -> Self {
        IN_CALLBACK.with(|f| f.set(true));
        CallbackFlag
    }
}

impl Drop for CallbackFlag {
    fn drop(&mut self) {
        IN_CALLBACK.with(|f| f.set(false));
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

/// The `lcm_msg_handler_t` for a subscription with sink `S`. Never unwinds into C.
pub(crate) unsafe extern "C" fn on_message<S: Sink>(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
    user: *mut c_void,
) {
    if user.is_null() {
        return;
    }
    // SAFETY: `user` is `Arc::as_ptr` of a `HandlerCtx<S>` that `Shared` keeps alive until this
    // subscription is unsubscribed and no `lcm_handle` call can still be running it.
    let ctx = unsafe { &*user.cast::<HandlerCtx<S>>() };
    let _flag = CallbackFlag::set();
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

/// A callback subscription ([`crate::Lcm::subscribe_callback`]). Dropping it (or calling
/// [`CallbackSubscription::unsubscribe`]) unsubscribes; the callback is dropped once no
/// dispatch can still be running it.
pub struct CallbackSubscription {
    pub(crate) id: u64,
    pub(crate) regex: String,
    pub(crate) counters: Arc<Counters>,
    pub(crate) shared: Arc<Shared>,
}

impl std::fmt::Debug for CallbackSubscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CallbackSubscription")
            .field("id", &self.id)
            .field("regex", &self.regex)
            .finish()
    }
}

impl CallbackSubscription {
    /// The channel regex this subscription was made with.
    pub fn regex(&self) -> &str {
        &self.regex
    }
    /// This subscription's counters (`queued` counts callback invocations).
    pub fn stats(&self) -> SubscriptionStats {
        self.counters.subscription_snapshot()
    }
    /// Unsubscribes now (idempotent).
    pub fn unsubscribe(&self) {
        self.shared.remove_subscription(self.id);
    }
}

impl Drop for CallbackSubscription {
    fn drop(&mut self) {
        self.shared.remove_subscription(self.id);
    }
}
