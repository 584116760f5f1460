//! Running one module as a process: until Ctrl-C, a deadline or the node's end, then a report.
//!
//! `shoal planner`, `shoal formation` and `shoal robot --clock bus` run their node on its own
//! thread (`bus::node::spawn_node`). Ctrl-C (SIGINT) stops it cleanly, and `--stats-out FILE`
//! writes what it handled, published, dropped and rejected as JSON ([`NodeReport`]) — the
//! numbers a load test or an operator needs to see that bad traffic was counted, not lost in
//! silence.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use bus::node::{Node, NodeStats};
use bus::Lcm;
use serde::Serialize;

/// What a module process reports when it stops (`--stats-out`).
#[derive(Debug, Clone, Serialize)]
pub struct NodeReport {
    /// The node's name (`Node::name`).
    pub node: String,
    /// The channel regexes the node subscribed to.
    pub subscriptions: Vec<String>,
    /// Messages passed to the node.
    pub handled: u64,
    /// Messages published from its outbox.
    pub published: u64,
    /// Publishes liblcm rejected.
    pub publish_errors: u64,
    /// Outbox messages skipped (encode errors, invalid channels).
    pub outbox_rejected: u64,
    /// Messages dropped because the node's queue was full.
    pub dropped: u64,
    /// The node's own counters (decode errors, invalid values, ... by name).
    pub counters: std::collections::BTreeMap<String, u64>,
    /// Packets the bus dropped before the node saw them, over all channels: with a key
    /// (`--auth-key`) `unsigned`, `bad_signature` and `replayed` (`bus::auth`).
    pub bus_rejected: std::collections::BTreeMap<String, u64>,
}

impl NodeReport {
    /// The report of node `node` from its thread's statistics and its own counters; no bus
    /// rejections yet (filled in by [`run_node`]).
    pub fn new(
        node: &str,
        subscriptions: Vec<String>,
        stats: &NodeStats,
        counters: Vec<(String, u64)>,
    ) -> Self {
        Self {
            node: node.to_string(),
            subscriptions,
            handled: stats.handled,
            published: stats.published,
            publish_errors: stats.publish_errors,
            outbox_rejected: stats.outbox_rejected,
            dropped: stats.dropped,
            counters: counters.into_iter().collect(),
            bus_rejected: Default::default(),
        }
    }
}

/// A flag set by SIGINT, SIGTERM or SIGHUP ([`crate::interrupt::stop_flag`]).
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    crate::interrupt::stop_flag()
}

/// Spawns `node` on `lcm` and runs it until Ctrl-C, `deadline` or the end of its thread; then
/// logs its statistics and writes them to `stats_out` if given.
pub fn run_node(
    lcm: Arc<Lcm>,
    node: Box<dyn Node>,
    deadline: Option<Instant>,
    stats_out: Option<&Path>,
) -> anyhow::Result<()> {
    let stop = stop_flag()?;
    let name = node.name().to_string();
    let subscriptions = node.subscriptions();
    let handle = bus::node::spawn_node(Arc::clone(&lcm), node)?;
    tracing::info!(node = %name, "running");
    while !handle.is_finished()
        && !stop.load(Ordering::Relaxed)
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    let (stats, counters) = handle.stop_with_counters()?;
    let mut report = NodeReport::new(&name, subscriptions, &stats, counters);
    let total = lcm.stats().total();
    report.bus_rejected = [
        ("unsigned", total.unsigned),
        ("bad_signature", total.bad_signature),
        ("replayed", total.replayed),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    tracing::info!(?report, "stopped");
    if let Some(path) = stats_out {
        write_report(path, &report)?;
    }
    Ok(())
}

/// Writes `report` as pretty JSON.
pub fn write_report<T: Serialize>(path: &Path, report: &T) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}
