//! `counters.json`: what every module of a run counted, rejected and skipped.
//!
//! The planner's and the formation node's [`NodeCounters`](planner::node::NodeCounters)
//! (undecodable messages, invalid values, id mismatches, bad or stale utimes, unknown
//! channels) and each driver's `robot_status_t` counters at the end of the run (setpoints
//! accepted and rejected by reason, decode errors, actuator guard trips, ...), plus the
//! number of messages injected with `--inject`. Written by the runner next to
//! `summary.json`; the bad-input suite (`tests/tests/bad_input.rs`) compares it between a
//! clean and an injected run.

use std::collections::BTreeMap;

use bus::node::Node;
use driver::node::DriverNode;
use formation::node::FormationNode;
use hal::backend::DynBackend;
use planner::node::PlannerNode;
use serde::{Deserialize, Serialize};

/// Named counter values of one module.
pub type Named = BTreeMap<String, u64>;

/// The contents of `counters.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunCounters {
    /// Messages published from the `--inject` log.
    pub injected: u64,
    /// With a key (`--auth-key`): injected events dropped by the signature check.
    #[serde(default)]
    pub inject_rejected: AuthRejects,
    /// The planner node's counters by name: its input checks and its engine's (replans,
    /// expansions, path flips, ...).
    pub planner: Named,
    /// Absent without a formation.
    pub formation: Option<Named>,
    /// By robot id: the counters of its last `robot_status_t` (as of the end of the run).
    pub robots: BTreeMap<i32, Named>,
    /// Channel regexes each module subscribes to, by module name (`Node::subscriptions`).
    pub subscriptions: BTreeMap<String, Vec<String>>,
}

/// Packets dropped by signature checks, by reason ([`bus::auth::AuthReject`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AuthRejects {
    /// Packets without a signature trailer.
    pub unsigned: u64,
    /// Packets whose HMAC does not match (wrong key, or altered in transit).
    pub bad_signature: u64,
    /// Correctly signed packets not newer than their sender's last one.
    pub replayed: u64,
}

impl AuthRejects {
    /// Counts one rejection.
    pub fn count(&mut self, r: bus::auth::AuthReject) {
        match r {
            bus::auth::AuthReject::Unsigned => self.unsigned += 1,
            bus::auth::AuthReject::BadSignature => self.bad_signature += 1,
            bus::auth::AuthReject::Replayed => self.replayed += 1,
        }
    }
}

/// A node's (name, subscriptions).
pub fn subscriptions(n: &dyn Node) -> (String, Vec<String>) {
    (n.name().to_string(), n.subscriptions())
}

/// The planner node's counters by name.
pub fn planner(p: &PlannerNode) -> Named {
    p.counters().named().into_iter().collect()
}

/// The formation node's counters by name.
pub fn formation(f: &FormationNode) -> Named {
    f.counters().named().into_iter().collect()
}

/// A driver's status counters at `now`.
pub fn driver(d: &DriverNode<DynBackend>, now: i64) -> Named {
    let s = d.driver().status(now);
    s.counter_names
        .into_iter()
        .zip(s.counter_values)
        .map(|(k, v)| (k, u64::try_from(v).unwrap_or(0)))
        .collect()
}
