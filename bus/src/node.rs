//! The module contract: a [`Node`] handles one raw message at a time and writes what it
//! publishes into an [`Outbox`].
//!
//! Nodes take time only from message `utime`s, so the same node runs on a live bus
//! ([`spawn_node`], one thread per node) or in a deterministic lockstep runner that calls
//! [`Node::on_message`] itself in a fixed order (use [`ChannelMatcher`](crate::ChannelMatcher)
//! to route channels to nodes with liblcm's matching rules).
//!
//! ```
//! use bus::node::{Node, Outbox};
//!
//! struct Echo;
//! impl Node for Echo {
//!     fn name(&self) -> &str { "echo" }
//!     fn subscriptions(&self) -> Vec<String> { vec!["PING".into()] }
//!     fn on_message(&mut self, _channel: &str, data: &[u8], out: &mut Outbox) {
//!         out.publish_raw("PONG", data.to_vec());
//!     }
//! }
//!
//! // Driven directly, without any bus:
//! let mut node = Echo;
//! let mut out = Outbox::new();
//! node.on_message("PING", b"hi", &mut out);
//! assert_eq!(out.drain(), vec![("PONG".to_string(), b"hi".to_vec())]);
//! ```

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam_channel::{select, Receiver, Sender};
use lcm_types::Message;

use crate::channel::{combine_regexes, validate_channel};
use crate::error::{Error, Result};
use crate::lcm::Lcm;
use crate::stats::Counters;

/// A bus module.
pub trait Node: Send {
    /// A short name for logs and thread names.
    fn name(&self) -> &str;
    /// Channel regexes (liblcm syntax, anchored) this node wants.
    fn subscriptions(&self) -> Vec<String>;
    /// Handles one message; everything to publish goes into `out`.
    fn on_message(&mut self, channel: &str, data: &[u8], out: &mut Outbox);
    /// The node's own named counters (messages rejected by reason, replans, ...), for the
    /// report a process writes when it stops ([`NodeHandle::stop_with_counters`]). A node that
    /// counts nothing of its own keeps the default: no counters.
    fn named_counters(&self) -> NamedCounters {
        Vec::new()
    }
    /// What the bus did with this node's subscription so far (packets dropped by signature
    /// checks, queue overflows), given before each message by [`spawn_node`], so a node with a
    /// status message can show it there. Default: ignored.
    fn on_bus_stats(&mut self, _stats: &crate::stats::SubscriptionStats) {}
}

/// A node's own counters by name ([`Node::named_counters`]).
pub type NamedCounters = Vec<(String, u64)>;

/// Messages a node wants published, in order.
#[derive(Debug, Default, Clone)]
pub struct Outbox {
    msgs: Vec<(String, Vec<u8>)>,
    encode_errors: u64,
    invalid_channels: u64,
}

impl Outbox {
    /// An empty outbox.
    pub fn new() -> Self {
        Self::default()
    }

    /// Encodes and queues `msg` for `channel`. An encode error or invalid channel is counted,
    /// logged and the message skipped; returns whether it was queued.
    pub fn publish<T: Message>(&mut self, channel: &str, msg: &T) -> bool {
        if !self.channel_ok(channel) {
            return false;
        }
        match msg.encode() {
            Ok(bytes) => {
                self.msgs.push((channel.to_owned(), bytes));
                true
            }
            Err(e) => {
                self.encode_errors += 1;
                tracing::warn!(channel, error = %e, type_name = T::TYPE_NAME, "encode failed");
                false
            }
        }
    }

    /// Queues raw bytes for `channel` (skipped and counted if the channel is invalid).
    pub fn publish_raw(&mut self, channel: &str, data: impl Into<Vec<u8>>) -> bool {
        if !self.channel_ok(channel) {
            return false;
        }
        self.msgs.push((channel.to_owned(), data.into()));
        true
    }

    fn channel_ok(&mut self, channel: &str) -> bool {
        match validate_channel(channel) {
            Ok(()) => true,
            Err(e) => {
                self.invalid_channels += 1;
                tracing::warn!(error = %e, "outbox rejected channel");
                false
            }
        }
    }

    /// Takes everything queued, oldest first.
    pub fn drain(&mut self) -> Vec<(String, Vec<u8>)> {
        std::mem::take(&mut self.msgs)
    }

    /// Number of queued messages.
    pub fn len(&self) -> usize {
        self.msgs.len()
    }

    /// True if nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.msgs.is_empty()
    }

    /// Messages skipped because they failed to encode (since creation).
    pub fn encode_errors(&self) -> u64 {
        self.encode_errors
    }

    /// Messages skipped because of an invalid channel name (since creation).
    pub fn invalid_channels(&self) -> u64 {
        self.invalid_channels
    }
}

/// Counters of a running node.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Messages passed to `on_message`.
    pub handled: u64,
    /// Messages published from its outbox.
    pub published: u64,
    /// Publishes liblcm rejected.
    pub publish_errors: u64,
    /// Messages the outbox skipped (encode errors and invalid channels).
    pub outbox_rejected: u64,
    /// Messages dropped because the node's queue was full.
    pub dropped: u64,
}

#[derive(Debug, Default)]
struct NodeCounters {
    handled: AtomicU64,
    published: AtomicU64,
    publish_errors: AtomicU64,
    outbox_rejected: AtomicU64,
}

/// Queue capacity used by [`spawn_node`].
pub const DEFAULT_NODE_QUEUE: usize = 1024;

/// A node running on its own thread. Dropping it stops and joins the thread.
pub struct NodeHandle {
    name: String,
    stop_tx: Option<Sender<()>>,
    thread: Option<JoinHandle<Result<NamedCounters>>>,
    counters: Arc<NodeCounters>,
    sub_counters: Option<Arc<Counters>>,
}

impl std::fmt::Debug for NodeHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeHandle")
            .field("name", &self.name)
            .field("stats", &self.stats())
            .finish()
    }
}

impl NodeHandle {
    /// The node's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Live counters.
    pub fn stats(&self) -> NodeStats {
        let c = &self.counters;
        NodeStats {
            handled: c.handled.load(Ordering::Relaxed),
            published: c.published.load(Ordering::Relaxed),
            publish_errors: c.publish_errors.load(Ordering::Relaxed),
            outbox_rejected: c.outbox_rejected.load(Ordering::Relaxed),
            dropped: self
                .sub_counters
                .as_ref()
                .map_or(0, |c| c.subscription_snapshot().dropped),
        }
    }

    /// True once the thread has ended (stopped, bus closed, or the node panicked).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Stops the node and returns its final counters, or the panic that stopped it.
    pub fn stop(mut self) -> Result<NodeStats> {
        self.stop_and_join()?;
        Ok(self.stats())
    }

    /// Like [`NodeHandle::stop`], also returning the node's own [`Node::named_counters`] as of the
    /// moment its thread ended.
    pub fn stop_with_counters(mut self) -> Result<(NodeStats, NamedCounters)> {
        let counters = self.stop_and_join()?;
        Ok((self.stats(), counters))
    }

    fn stop_and_join(&mut self) -> Result<NamedCounters> {
        self.stop_tx.take();
        match self.thread.take() {
            None => Ok(Vec::new()),
            Some(h) => h.join().unwrap_or_else(|p| {
                Err(Error::NodePanicked {
                    name: self.name.clone(),
                    message: panic_message(p.as_ref()),
                })
            }),
        }
    }
}

impl Drop for NodeHandle {
    fn drop(&mut self) {
        if let Err(e) = self.stop_and_join().map(drop) {
            tracing::error!(node = %self.name, error = %e, "node ended with an error");
        }
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".into()
    }
}

/// Runs `node` on its own thread with a queue of [`DEFAULT_NODE_QUEUE`] messages.
pub fn spawn_node(lcm: Arc<Lcm>, node: Box<dyn Node>) -> Result<NodeHandle> {
    spawn_node_with_capacity(lcm, node, DEFAULT_NODE_QUEUE)
}

/// Runs `node` on its own thread. It is subscribed (one subscription for all its regexes, so
/// a channel matching two of them arrives once) before this returns; it publishes its outbox
/// after every message, and stops when the handle is dropped or the bus closes.
pub fn spawn_node_with_capacity(
    lcm: Arc<Lcm>,
    mut node: Box<dyn Node>,
    capacity: usize,
) -> Result<NodeHandle> {
    let name = node.name().to_owned();
    let regexes = node.subscriptions();
    let sub = if regexes.is_empty() {
        None
    } else {
        Some(lcm.subscribe_raw(&combine_regexes(&regexes), capacity)?)
    };
    let counters = Arc::new(NodeCounters::default());
    let sub_counters = sub.as_ref().map(|s| Arc::clone(&s.counters));
    let (stop_tx, stop_rx) = crossbeam_channel::bounded::<()>(0);

    let thread_counters = Arc::clone(&counters);
    let thread_name = format!("node-{name}");
    let node_name = name.clone();
    let thread = std::thread::Builder::new()
        .name(thread_name.clone())
        .spawn(move || -> Result<NamedCounters> {
            let never = crossbeam_channel::never();
            let rx: &Receiver<_> = sub.as_ref().map_or(&never, |s| s.receiver());
            let mut out = Outbox::new();
            let mut rejected_seen = 0u64;
            loop {
                let received = select! {
                    recv(rx) -> m => match m { Ok(m) => m, Err(_) => return Ok(node.named_counters()) },
                    recv(stop_rx) -> _ => return Ok(node.named_counters()),
                };
                let handled = catch_unwind(AssertUnwindSafe(|| {
                    if let Some(s) = &sub {
                        node.on_bus_stats(&s.stats());
                    }
                    node.on_message(&received.channel, &received.msg, &mut out);
                }));
                if let Err(p) = handled {
                    return Err(Error::NodePanicked {
                        name: node_name,
                        message: panic_message(p.as_ref()),
                    });
                }
                thread_counters.handled.fetch_add(1, Ordering::Relaxed);
                let rejected = out.encode_errors() + out.invalid_channels();
                thread_counters
                    .outbox_rejected
                    .fetch_add(rejected - rejected_seen, Ordering::Relaxed);
                rejected_seen = rejected;
                for (channel, data) in out.drain() {
                    match lcm.publish_raw(&channel, &data) {
                        Ok(()) => thread_counters.published.fetch_add(1, Ordering::Relaxed),
                        Err(e) => {
                            tracing::warn!(node = %node_name, error = %e, "publish failed");
                            thread_counters
                                .publish_errors
                                .fetch_add(1, Ordering::Relaxed)
                        }
                    };
                }
            }
        })
        .map_err(|source| Error::Spawn {
            name: thread_name,
            source,
        })?;
    Ok(NodeHandle {
        name,
        stop_tx: Some(stop_tx),
        thread: Some(thread),
        counters,
        sub_counters,
    })
}
