//! What the judge of a run ([`crate::measure::analysis::Recorder`]) believes: it reads the bus like any
//! module, so it applies the modules' rules (`bus::stamp`, `bus::source`) before a message can
//! change the verdict. A message stamped more than [`bus::stamp::DEFAULT_MAX_AHEAD_US`] past the
//! sim time it was heard at, and a formation state from a second formation node, are ignored
//! and counted (`ignored` in `summary.json`), so a forged packet on a multi-process bus cannot
//! put a leader change or a fault detection at t = 4.6e12 s.
//!
//! **Robots not simulated in-process** (`serial://`, `replay://` backends) move in another world
//! (the robot's, or a firmware emulator's); the runner's own world holds an idle copy of them.
//! For those the judge takes positions from the robot's own estimate (`SHOAL_POSE_<id>`) instead
//! of the simulated truth, ignores the idle copy's collisions, and the summary says so
//! (`robots[].position_source`, `judged_from`).
//!
//! Without a bus key a forger can still send plausible `SHOAL_TRUTH` or `SHOAL_COLLISION`
//! messages and mislead the summary (never a robot: no module acts on them); with one, the
//! keyed `shoal sim` drops them (`docs/security.md`).

use std::collections::{BTreeMap, BTreeSet};

use bus::source::{SourceCheck, SourceLatch};
use lcm_types::shoal::{Collision, Pose, SimTruth};

/// `robots[].position_source` of a robot simulated in-process.
pub const SOURCE_SIM: &str = "simulated truth";
/// `robots[].position_source` of a robot judged from its own estimate.
pub const SOURCE_ESTIMATE: &str = "robot's own estimate (SHOAL_POSE)";

/// The judge's intake rules and what they ignored.
#[derive(Debug, Clone, Default)]
pub struct Intake {
    formation_source: SourceLatch,
    /// Reason -> messages ignored.
    pub ignored: BTreeMap<String, u64>,
    /// Robots judged from their own estimates.
    external: BTreeSet<i32>,
    /// Latest estimate of each external robot.
    estimates: BTreeMap<i32, Pose>,
}

impl Intake {
    /// Whether a message stamped `stamp_us`, heard at sim time `now_us`, may be believed.
    /// `formation_source`: the `source_id` of a formation state.
    ///
    /// ```
    /// use mission::measure::intake::Intake;
    /// let mut i = Intake::default();
    /// assert!(i.accept(5_000_000, None, 5_000_000)); // a path
    /// assert!(!i.accept(1 << 62, None, 5_000_000));
    /// assert!(i.accept(5_000_000, Some(1), 5_000_000)); // a formation state
    /// assert!(!i.accept(5_000_000, Some(2), 5_010_000));
    /// assert_eq!(i.ignored["ahead_of_clock"], 1);
    /// assert_eq!(i.ignored["foreign_formation_source"], 1);
    /// ```
    pub fn accept(&mut self, stamp_us: i64, formation_source: Option<i64>, now_us: i64) -> bool {
        if !bus::stamp::within_clock(stamp_us, Some(now_us), bus::stamp::DEFAULT_MAX_AHEAD_US) {
            self.count("ahead_of_clock");
            return false;
        }
        if let Some(source) = formation_source {
            if let SourceCheck::Foreign { .. } = self.formation_source.check(source, now_us) {
                self.count("foreign_formation_source");
                return false;
            }
        }
        true
    }

    /// An intake that judges robots `external` from their own estimates.
    pub fn with_external(external: impl IntoIterator<Item = i32>) -> Self {
        Intake {
            external: external.into_iter().collect(),
            ..Intake::default()
        }
    }

    /// Where robot `id`'s positions come from ([`SOURCE_SIM`] or [`SOURCE_ESTIMATE`]).
    pub fn position_source(&self, id: i32) -> &'static str {
        if self.external.contains(&id) {
            SOURCE_ESTIMATE
        } else {
            SOURCE_SIM
        }
    }

    /// The robots judged from their own estimates.
    pub fn external(&self) -> &BTreeSet<i32> {
        &self.external
    }

    /// A robot's pose estimate (finite ones only).
    pub fn on_pose(&mut self, p: &Pose) {
        let finite = p
            .position_in_world_m
            .iter()
            .chain(&p.velocity_in_world_m_s)
            .chain([&p.heading_rad, &p.yaw_rate_rad_s])
            .all(|v| v.is_finite());
        if finite && self.external.contains(&p.robot_id) {
            self.estimates.insert(p.robot_id, p.clone());
        }
    }

    /// The truth the judge uses: the simulated truth, with each external robot at its latest
    /// estimate (left out until it has sent one) and never marked as failed by the idle copy.
    pub fn judged_truth(&self, m: &SimTruth) -> SimTruth {
        if self.external.is_empty() {
            return m.clone();
        }
        let mut t = m.clone();
        t.robots.retain_mut(|r| {
            if !self.external.contains(&r.robot_id) {
                return true;
            }
            let Some(p) = self.estimates.get(&r.robot_id) else {
                return false;
            };
            r.position_in_world_m = p.position_in_world_m;
            r.velocity_in_world_m_s = p.velocity_in_world_m_s;
            r.heading_rad = p.heading_rad;
            r.yaw_rate_rad_s = p.yaw_rate_rad_s;
            r.propulsion_failed = false;
            true
        });
        t.num_robots = i32::try_from(t.robots.len()).unwrap_or(i32::MAX);
        t
    }

    /// Whether a collision of the runner's world concerns only robots simulated there.
    pub fn believe_collision(&self, c: &Collision) -> bool {
        let with_external_robot =
            c.kind == Collision::WITH_ROBOT && self.external.contains(&c.other_id);
        !(self.external.contains(&c.robot_id) || with_external_robot)
    }

    fn count(&mut self, reason: &str) {
        *self.ignored.entry(reason.to_string()).or_default() += 1;
    }
}
