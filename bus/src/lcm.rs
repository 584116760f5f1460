//! The `Lcm` instance: creation, publishing, subscribing and dispatch.

use std::collections::HashMap;
use std::ffi::{c_void, CString};
use std::os::raw::c_int;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError, TryLockError};
use std::thread::JoinHandle;
use std::time::Duration;

use lcm_types::Message;

use crate::channel::{validate_regex, CChannel, MAX_MESSAGE_SIZE};
use crate::clock::{Clock, SystemClock};
use crate::error::{Error, Result};
use crate::raw::{RawLcm, RawSub};
use crate::stats::{BusStats, Counters, StatsRegistry};
use crate::subscription::{
    in_callback, on_message, CallbackSink, CallbackSubscription, CtxKeepAlive, DecodeFn,
    HandlerCtx, Packet, QueueSink, Sink, Subscription,
};
use crate::url::{FileMode, LcmUrl};

/// Default time one `lcm_handle_timeout` call of the dispatch thread waits.
pub const DEFAULT_DISPATCH_TIMEOUT: Duration = Duration::from_millis(50);

/// The result of one manual dispatch step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandleStatus {
    /// One message was dispatched to the subscriptions matching it.
    Handled,
    /// Nothing arrived within the timeout.
    TimedOut,
    /// A played-back log (`file://` read mode) has no more events; every subscription has been
    /// closed.
    Finished,
}

struct Record {
    sub: RawSub,
    /// Keeps the callback's `user_data` alive.
    ctx: CtxKeepAlive,
}

struct RegState {
    destroyed: bool,
    closed: bool,
    next_id: u64,
    subs: HashMap<u64, Record>,
}

/// State shared by an [`Lcm`], its dispatch thread and its subscriptions.
pub(crate) struct Shared {
    raw: RawLcm,
    url: LcmUrl,
    stats: Arc<StatsRegistry>,
    clock: Arc<dyn Clock>,
    liblcm_queue_capacity: c_int,
    /// With a signing key: signs every publication.
    signer: Option<Mutex<crate::auth::Signer>>,
    /// ... and the key each subscription's verifier checks with.
    auth_key: Option<crate::auth::AuthKey>,
    state: Mutex<RegState>,
    /// Held by whoever is inside `lcm_handle_timeout`.
    handle_lock: Mutex<()>,
    /// Contexts of subscriptions removed while a handle call may still be running them.
    retired: Mutex<Vec<CtxKeepAlive>>,
    has_retired: AtomicBool,
    stop: AtomicBool,
    /// Mirrors `RegState::closed` for lock-free checks.
    closed: AtomicBool,
}

impl Shared {
    fn lock_state(&self) -> std::sync::MutexGuard<'_, RegState> {
        // Every critical section leaves RegState consistent, so a poisoned lock is still usable.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Unsubscribes `id` if it is still live. Safe from any thread, never from a handler
    /// (ours never do).
    pub(crate) fn remove_subscription(&self, id: u64) {
        let mut st = self.lock_state();
        if st.destroyed {
            return;
        }
        let Some(rec) = st.subs.remove(&id) else {
            return;
        };
        // Under the state lock so a concurrent shutdown cannot destroy the instance meanwhile.
        self.raw.unsubscribe(rec.sub);
        drop(st);
        self.retire(rec.ctx);
    }

    /// Frees a context now if no handle call is running, else after the running one returns.
    /// liblcm may still be inside the callback of an unsubscribed handler (it releases its
    /// lock around callbacks), but never starts a new one after `lcm_unsubscribe` returns.
    fn retire(&self, ctx: CtxKeepAlive) {
        match self.handle_lock.try_lock() {
            Ok(guard) => {
                drop(ctx);
                drop(guard);
            }
            Err(TryLockError::WouldBlock) | Err(TryLockError::Poisoned(_)) => {
                self.retired
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .push(ctx);
                self.has_retired.store(true, Ordering::Release);
            }
        }
    }

    /// One `lcm_handle_timeout` call, then frees contexts retired meanwhile.
    fn handle_once(&self, timeout_ms: c_int) -> c_int {
        let guard = self
            .handle_lock
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let r = self.raw.handle_timeout(timeout_ms);
        drop(guard);
        if self.has_retired.load(Ordering::Acquire)
            && self.has_retired.swap(false, Ordering::AcqRel)
        {
            // No handle call is running on this instance now (only one thread dispatches).
            let old =
                std::mem::take(&mut *self.retired.lock().unwrap_or_else(PoisonError::into_inner));
            drop(old);
        }
        r
    }

    /// Maps a handle return code, closing everything when a played-back log ends.
    fn classify(&self, code: c_int) -> Result<HandleStatus> {
        match code {
            c if c > 0 => Ok(HandleStatus::Handled),
            0 => Ok(HandleStatus::TimedOut),
            c => {
                if self.url.is_log_playback() {
                    self.close_all();
                    Ok(HandleStatus::Finished)
                } else {
                    self.stats.handle_errors.fetch_add(1, Ordering::Relaxed);
                    Err(Error::Handle {
                        url: self.url.to_string(),
                        code: c,
                    })
                }
            }
        }
    }

    /// Unsubscribes everything (receivers disconnect after their queued messages) and refuses
    /// new subscriptions. Must not run while a handle call is running.
    fn close_all(&self) {
        let mut st = self.lock_state();
        st.closed = true;
        self.closed.store(true, Ordering::Release);
        if st.destroyed {
            return;
        }
        let recs: Vec<Record> = st.subs.drain().map(|(_, r)| r).collect();
        for r in &recs {
            self.raw.unsubscribe(r.sub);
        }
        drop(st);
        for r in recs {
            self.retire(r.ctx);
        }
    }

    /// Closes everything and destroys the liblcm instance. Called once, from `Lcm::drop`,
    /// after the dispatch thread has been joined.
    fn shutdown(&self) {
        self.close_all();
        let mut st = self.lock_state();
        if st.destroyed {
            return;
        }
        st.destroyed = true;
        // SAFETY: the dispatch thread is joined, `Lcm` (the only publisher/dispatcher) is being
        // dropped, and subscriptions check `destroyed` under this lock before touching `raw`.
        unsafe { self.raw.destroy() };
        drop(st);
        // Nothing can run a callback any more.
        let old = std::mem::take(&mut *self.retired.lock().unwrap_or_else(PoisonError::into_inner));
        drop(old);
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Thread { timeout_ms: c_int },
    Manual,
}

/// Configures an [`Lcm`]. Start with [`Lcm::builder`].
pub struct LcmBuilder {
    url: String,
    mode: Mode,
    clock: Arc<dyn Clock>,
    liblcm_queue_capacity: c_int,
    auth: Option<(crate::auth::AuthKey, u32)>,
}

impl std::fmt::Debug for LcmBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LcmBuilder")
            .field("url", &self.url)
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

fn millis(d: Duration) -> c_int {
    c_int::try_from(d.as_millis()).unwrap_or(c_int::MAX)
}

impl LcmBuilder {
    /// Manual dispatch: no thread; the caller runs [`Lcm::handle_timeout`] / [`Lcm::drain`].
    pub fn manual(mut self) -> Self {
        self.mode = Mode::Manual;
        self
    }
    /// How long each `lcm_handle_timeout` of the dispatch thread waits (bounds shutdown time).
    pub fn dispatch_timeout(mut self, timeout: Duration) -> Self {
        self.mode = Mode::Thread {
            timeout_ms: millis(timeout).max(1),
        };
        self
    }
    /// The clock stamping `recv_utime`.
    pub fn clock(mut self, clock: Arc<dyn Clock>) -> Self {
        self.clock = clock;
        self
    }
    /// liblcm's own per-subscription queue (between its receive thread and dispatch). The
    /// default 0 means unlimited, so the only place messages are dropped is the bounded,
    /// counted queue of each [`Subscription`]. Give a limit if a manual-mode `udpm://` user may
    /// stop dispatching for long (liblcm then drops silently beyond it).
    pub fn liblcm_queue_capacity(mut self, messages: u32) -> Self {
        self.liblcm_queue_capacity = c_int::try_from(messages).unwrap_or(c_int::MAX);
        self
    }
    /// Signs every publication with `key` as sender `sender_id` and drops (counting them per
    /// channel) unsigned, badly signed and replayed packets on every subscription
    /// ([`crate::auth`]). Subscribers see payloads without the trailer.
    pub fn auth(mut self, key: crate::auth::AuthKey, sender_id: u32) -> Self {
        self.auth = Some((key, sender_id));
        self
    }
    /// Validates the URL and creates the instance.
    pub fn build(self) -> Result<Lcm> {
        let url: LcmUrl = self.url.parse()?;
        let text = url.to_string();
        let c_url = CString::new(text.clone()).map_err(|_| Error::InvalidUrl {
            url: text.clone(),
            reason: "contains a NUL byte".into(),
        })?;
        let raw = RawLcm::create(&c_url).ok_or_else(|| Error::Create {
            url: text.clone(),
            hint: create_failure_hint(&url),
        })?;
        let shared = Arc::new(Shared {
            raw,
            url,
            stats: Arc::new(StatsRegistry::default()),
            clock: self.clock,
            liblcm_queue_capacity: self.liblcm_queue_capacity,
            auth_key: self.auth.as_ref().map(|(key, _)| key.clone()),
            signer: self
                .auth
                .map(|(key, id)| Mutex::new(crate::auth::Signer::new(key, id))),
            state: Mutex::new(RegState {
                destroyed: false,
                closed: false,
                next_id: 0,
                subs: HashMap::new(),
            }),
            handle_lock: Mutex::new(()),
            retired: Mutex::new(Vec::new()),
            has_retired: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            closed: AtomicBool::new(false),
        });
        Ok(Lcm {
            shared,
            mode: self.mode,
            dispatcher: Mutex::new(None),
            dispatcher_id: AtomicU64::new(0),
        })
    }
}

/// Why `lcm_create` most likely failed, for the error message.
fn create_failure_hint(url: &LcmUrl) -> String {
    match url {
        LcmUrl::Udpm { addr, .. } => format!(
            "liblcm could not reach multicast group {addr}: no multicast route. Inside a private \
             network namespace run `ip link set lo up && ip link set lo multicast on && ip route \
             add 224.0.0.0/4 dev lo`; otherwise check that a MULTICAST-enabled interface has a \
             route for 224.0.0.0/4 (`ip route get {addr}`)"
        ),
        LcmUrl::Memq => {
            "liblcm could not create the memq notify pipe (out of file descriptors?)".into()
        }
        LcmUrl::File { path, mode, .. } => file_failure_hint(path, *mode),
    }
}

fn file_failure_hint(path: &Path, mode: FileMode) -> String {
    let shown = path.display();
    match mode {
        FileMode::Read => match std::fs::metadata(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                format!("log file {shown} does not exist")
            }
            Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
                format!("no permission to read {shown}")
            }
            Err(e) => format!("cannot stat {shown}: {e}"),
            Ok(m) if m.is_dir() => format!("{shown} is a directory"),
            Ok(m) if m.len() == 0 => format!("log file {shown} is empty (liblcm needs one event)"),
            Ok(_) => match std::fs::File::open(path) {
                Err(e) => format!("cannot open {shown}: {e}"),
                Ok(_) => {
                    format!("{shown} does not start with a readable LCM event (not an LCM log?)")
                }
            },
        },
        FileMode::Write | FileMode::Append => {
            let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
            match parent.map(std::fs::metadata) {
                Some(Err(_)) => format!("directory of {shown} does not exist"),
                _ => format!("cannot open {shown} for writing (permission denied or read-only?)"),
            }
        }
    }
}

/// An LCM instance over liblcm.
///
/// # Thread safety
/// `Lcm` is `Send + Sync`: share it with `Arc`. `publish`/`publish_raw`/`subscribe*`/`stats`
/// may be called from any thread at any time. In the default mode a dispatch thread (started at
/// the first subscription) runs `lcm_handle_timeout` and is joined on drop; in manual mode
/// exactly the threads calling [`Lcm::handle_timeout`]/[`Lcm::drain`] dispatch (one at a time).
pub struct Lcm {
    shared: Arc<Shared>,
    mode: Mode,
    dispatcher: Mutex<Option<JoinHandle<()>>>,
    dispatcher_id: AtomicU64,
}

impl std::fmt::Debug for Lcm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lcm")
            .field("url", &self.shared.url.to_string())
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

impl Lcm {
    /// An instance with a dispatch thread. `udpm://` URLs get `ttl=0` unless they set `ttl`.
    pub fn new(url: &str) -> Result<Self> {
        Self::builder(url).build()
    }

    /// An instance dispatched by the caller ([`Lcm::handle_timeout`], [`Lcm::drain`]).
    pub fn new_manual(url: &str) -> Result<Self> {
        Self::builder(url).manual().build()
    }

    /// A builder for `url` (dispatch thread, system clock, unlimited liblcm queue).
    pub fn builder(url: &str) -> LcmBuilder {
        LcmBuilder {
            url: url.to_owned(),
            mode: Mode::Thread {
                timeout_ms: millis(DEFAULT_DISPATCH_TIMEOUT),
            },
            clock: Arc::new(SystemClock),
            liblcm_queue_capacity: 0,
            auth: None,
        }
    }

    /// The validated URL this instance was created with.
    pub fn url(&self) -> &LcmUrl {
        &self.shared.url
    }

    /// True in manual dispatch mode.
    pub fn is_manual(&self) -> bool {
        self.mode == Mode::Manual
    }

    /// True once a played-back log has ended (no more subscriptions possible).
    pub fn is_closed(&self) -> bool {
        self.shared.closed.load(Ordering::Acquire)
    }

    /// Encodes and publishes `msg` on `channel`.
    pub fn publish<T: Message>(&self, channel: &str, msg: &T) -> Result<()> {
        let bytes = msg.encode().map_err(|source| Error::Encode {
            channel: channel.to_owned(),
            source,
        })?;
        self.publish_raw(channel, &bytes)
    }

    /// Publishes raw bytes on `channel` (at most 63 bytes, non-empty).
    pub fn publish_raw(&self, channel: &str, data: &[u8]) -> Result<()> {
        let c = CChannel::new(channel)?;
        let signed;
        let data = match &self.shared.signer {
            None => data,
            Some(signer) => {
                let now_us = u64::try_from(self.shared.clock.now_utime()).unwrap_or(0);
                signed = signer
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .sign(channel, data, now_us);
                &signed[..]
            }
        };
        if data.len() > MAX_MESSAGE_SIZE {
            return Err(Error::MessageTooLarge {
                channel: channel.to_owned(),
                len: data.len(),
                max: MAX_MESSAGE_SIZE,
            });
        }
        match self.shared.raw.publish(&c, data) {
            0 => Ok(()),
            code => Err(Error::Publish {
                channel: channel.to_owned(),
                code,
            }),
        }
    }

    /// Subscribes to channels matching `channel_regex` (anchored, GLib/PCRE syntax), decoding
    /// each packet as `T`. Undecodable packets are counted, never queued.
    pub fn subscribe<T: Message>(
        &self,
        channel_regex: &str,
        capacity: usize,
    ) -> Result<Subscription<T>> {
        self.subscribe_with(channel_regex, capacity, T::decode)
    }

    /// Subscribes to raw payloads.
    pub fn subscribe_raw(
        &self,
        channel_regex: &str,
        capacity: usize,
    ) -> Result<Subscription<Vec<u8>>> {
        self.subscribe_with(channel_regex, capacity, |b| Ok(b.to_vec()))
    }

    fn subscribe_with<T: Send + 'static>(
        &self,
        channel_regex: &str,
        capacity: usize,
        decode: DecodeFn<T>,
    ) -> Result<Subscription<T>> {
        if capacity == 0 {
            return Err(Error::ZeroCapacity);
        }
        let (tx, rx) = crossbeam_channel::bounded(capacity);
        let (id, counters) = self.register(channel_regex, QueueSink { tx, decode }, ())?;
        Ok(Subscription {
            id,
            regex: channel_regex.to_owned(),
            rx,
            counters,
            shared: Arc::clone(&self.shared),
        })
    }

    /// Calls `f` on the dispatching thread for every packet on a channel matching
    /// `channel_regex`, with the payload borrowed from liblcm (no copy, no queue). `f` must be
    /// quick and must not call [`Lcm::handle_timeout`]/[`Lcm::drain`] (they return
    /// [`Error::InCallback`] there); publishing, subscribing and unsubscribing are fine. A panic
    /// in `f` is caught and counted in [`BusStats::callback_panics`].
    pub fn subscribe_callback<F>(&self, channel_regex: &str, f: F) -> Result<CallbackSubscription>
    where
        F: FnMut(Packet<'_>) + Send + 'static,
    {
        let f: crate::subscription::RawCallback = Box::new(f);
        let (id, counters) = self.register(channel_regex, CallbackSink, f)?;
        Ok(CallbackSubscription {
            id,
            regex: channel_regex.to_owned(),
            counters,
            shared: Arc::clone(&self.shared),
        })
    }

    /// Subscribes `sink` in liblcm and records it; starts the dispatch thread if needed.
    fn register<S: Sink>(
        &self,
        channel_regex: &str,
        sink: S,
        local: S::Local,
    ) -> Result<(u64, Arc<Counters>)> {
        validate_regex(channel_regex)?;
        let c_regex = CString::new(channel_regex).map_err(|_| Error::InvalidRegex {
            regex: channel_regex.to_owned(),
            reason: "contains a NUL byte".into(),
        })?;
        let ctx = Arc::new(HandlerCtx::new(
            sink,
            local,
            Arc::clone(&self.shared.stats),
            Arc::clone(&self.shared.clock),
            self.shared.auth_key.clone().map(crate::auth::Verifier::new),
        ));
        let counters = Arc::clone(&ctx.counters);
        let user = Arc::as_ptr(&ctx).cast_mut().cast::<c_void>();

        let mut st = self.shared.lock_state();
        if st.closed || st.destroyed {
            return Err(Error::Closed);
        }
        let sub = self
            .shared
            .raw
            .subscribe(&c_regex, on_message::<S>, user)
            .ok_or_else(|| Error::Subscribe {
                regex: channel_regex.to_owned(),
                url: self.shared.url.to_string(),
                hint: subscribe_failure_hint(&self.shared.url),
            })?;
        self.shared
            .raw
            .set_queue_capacity(sub, self.shared.liblcm_queue_capacity);
        let id = st.next_id;
        st.next_id += 1;
        st.subs.insert(id, Record { sub, ctx });
        drop(st);

        self.ensure_dispatcher()?;
        Ok((id, counters))
    }

    /// Starts the dispatch thread if this instance has one and it is not running yet.
    fn ensure_dispatcher(&self) -> Result<()> {
        let Mode::Thread { timeout_ms } = self.mode else {
            return Ok(());
        };
        let mut slot = self
            .dispatcher
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        if slot.is_some() {
            return Ok(());
        }
        let shared = Arc::clone(&self.shared);
        let n = self.dispatcher_id.fetch_add(1, Ordering::Relaxed);
        let name = format!("lcm-dispatch-{n}");
        let handle = std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || dispatch_loop(&shared, timeout_ms))
            .map_err(|source| Error::Spawn { name, source })?;
        *slot = Some(handle);
        Ok(())
    }

    /// Manual mode: dispatches at most one message, waiting up to `timeout`.
    pub fn handle_timeout(&self, timeout: Duration) -> Result<HandleStatus> {
        if self.mode != Mode::Manual {
            return Err(Error::NotManual);
        }
        if in_callback() {
            return Err(Error::InCallback);
        }
        if self.shared.closed.load(Ordering::Acquire) {
            return Ok(HandleStatus::Finished);
        }
        let code = self.shared.handle_once(millis(timeout));
        self.shared.classify(code)
    }

    /// Manual mode: dispatches everything already queued; returns how many messages. On
    /// `memq://` this delivers every message published before the call.
    pub fn drain(&self) -> Result<usize> {
        let mut n = 0;
        loop {
            match self.handle_timeout(Duration::ZERO)? {
                HandleStatus::Handled => n += 1,
                HandleStatus::TimedOut | HandleStatus::Finished => return Ok(n),
            }
        }
    }

    /// A snapshot of all counters.
    pub fn stats(&self) -> BusStats {
        self.shared.stats.snapshot()
    }
}

fn subscribe_failure_hint(url: &LcmUrl) -> String {
    match url {
        LcmUrl::Udpm { .. } => {
            "either the regex is not valid GLib/PCRE syntax, or liblcm could not \
             open its multicast receive socket / its self-test failed (needs a route for \
             224.0.0.0/4 on a MULTICAST interface: `ip link set lo multicast on && ip route add \
             224.0.0.0/4 dev lo` in a private namespace)"
                .into()
        }
        _ => "the regex is not valid GLib/PCRE syntax".into(),
    }
}

fn dispatch_loop(shared: &Shared, timeout_ms: c_int) {
    while !shared.stop.load(Ordering::Acquire) {
        let code = shared.handle_once(timeout_ms);
        match shared.classify(code) {
            Ok(HandleStatus::Handled | HandleStatus::TimedOut) => {}
            Ok(HandleStatus::Finished) => return,
            Err(e) => {
                // Do not spin on a persistent error.
                tracing::warn!(error = %e, "dispatch error");
                std::thread::sleep(Duration::from_millis(
                    u64::try_from(timeout_ms).unwrap_or(50),
                ));
            }
        }
    }
}

impl Drop for Lcm {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        let handle = self
            .dispatcher
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(h) = handle {
            if h.join().is_err() {
                tracing::error!("lcm dispatch thread panicked");
            }
        }
        self.shared.shutdown();
    }
}
