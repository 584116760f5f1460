//! What "recovered" means for a run with injected faults (`shoal eval`'s `recovery_rate`).
//!
//! A run recovers when it succeeds (complete, every robot still expected at its place, no
//! collision of a powered robot) **and** each of its faults was handled the way shoal
//! promises (RELIABILITY.md):
//!
//! | fault | on the robot leading at injection | on a follower |
//! |---|---|---|
//! | `propulsion_stop` | detected, and the leader replaced (a leader change away from it) | detected, and taken out of the ranks (final role `faulty`; the ranks behind it shift up) |
//! | `thruster_failure` | detected (three thrusters still steer: it may keep its role) | detected |
//! | `imu_dropout` | detected | detected |
//! | `obstacle_feed_silent` | nothing to detect (a silent feed looks like open water): success alone | same |
//!
//! A run where the formation took out a robot that had no injected fault (a false motion
//! fault: [`healthy_taken_out`]) never recovers, however the mission ended.
//!
//! The leader at injection is the first leader, or the last robot a leader change made leader
//! at or before the injection time; while the formation is in V (or forming) no robot leads —
//! the virtual leader does — so a fault then is a follower fault (the robot leaves its slot
//! and the ranks behind it shift up).

use serde::{Deserialize, Serialize};

use crate::measure::summary::{FaultSummary, Summary};

/// Who a fault hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The robot leading at injection (see the module docs: never in V mode or while forming).
    Leader,
    /// Any other robot, including every robot while the virtual leader leads.
    Follower,
}

/// How one fault of a run was handled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultOutcome {
    /// Robot id the fault hit.
    pub robot: i32,
    /// The fault kind, as in [`FaultSummary::kind`].
    pub kind: String,
    /// The robot's role at injection.
    pub role: Role,
    /// Some signal detected the fault ([`FaultSummary::detected_s`] is set).
    pub detected: bool,
    /// Leader faults: another robot took over after the injection.
    pub leader_replaced: bool,
    /// The formation took the robot out of the ranks (final role `faulty`).
    pub taken_out: bool,
    /// This fault's part of the recovery definition holds (not counting the run's success).
    pub handled: bool,
}

/// The robot leading at sim time `t_s`, if one does (none in V mode or while forming).
fn leader_at(s: &Summary, first_leader: i32, t_s: f64) -> Option<i32> {
    let Some(f) = s.formation.as_ref() else {
        return Some(first_leader);
    };
    let mode = f
        .mode_switches
        .iter()
        .rev()
        .find(|m| m.t_s <= t_s)
        .map_or("FORMING", |m| m.to.as_str());
    if matches!(mode, "V" | "FORMING") {
        return None;
    }
    Some(
        f.leader_changes
            .iter()
            .rev()
            .find(|c| c.t_s <= t_s)
            .map_or(first_leader, |c| c.to),
    )
}

/// How fault `f` of run `s` was handled.
pub fn outcome(s: &Summary, first_leader: i32, f: &FaultSummary) -> FaultOutcome {
    let role = if leader_at(s, first_leader, f.injected_s) == Some(f.robot) {
        Role::Leader
    } else {
        Role::Follower
    };
    let detected = f.detected_s.is_some();
    let leader_replaced = s.formation.as_ref().is_some_and(|fo| {
        fo.leader_changes
            .iter()
            .any(|c| c.from == f.robot && c.t_s >= f.injected_s)
    });
    let taken_out = s
        .robots
        .iter()
        .any(|r| r.id == f.robot && r.final_role == "faulty");
    let handled = match (f.kind.as_str(), role) {
        ("propulsion_stop", Role::Leader) => detected && leader_replaced,
        ("propulsion_stop", Role::Follower) => detected && taken_out,
        ("obstacle_feed_silent", _) => true,
        _ => detected,
    };
    FaultOutcome {
        robot: f.robot,
        kind: f.kind.clone(),
        role,
        detected,
        leader_replaced,
        taken_out,
        handled,
    }
}

/// Robots the formation took out (final role `faulty`) without an injected fault.
pub fn healthy_taken_out(s: &Summary) -> Vec<i32> {
    s.robots
        .iter()
        .filter(|r| r.final_role == "faulty" && !s.faults.iter().any(|f| f.robot == r.id))
        .map(|r| r.id)
        .collect()
}

/// `Some(recovered)` for a run with faults, `None` without.
pub fn recovered(s: &Summary, first_leader: i32) -> Option<bool> {
    if s.faults.is_empty() {
        return None;
    }
    Some(
        s.success
            && healthy_taken_out(s).is_empty()
            && s.faults.iter().all(|f| outcome(s, first_leader, f).handled),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::summary::LeaderChange;

    fn run(kind: &str, robot: i32, detected: bool, changes: &[(f64, i32, i32)]) -> Summary {
        let text = include_str!("../../tests/fixtures/summary-leader-fault.json");
        let mut s: Summary = serde_json::from_str(text).unwrap();
        s.faults[0].kind = kind.into();
        s.faults[0].robot = robot;
        s.faults[0].detected_s = detected.then_some(77.1);
        if let Some(f) = s.formation.as_mut() {
            f.leader_changes = changes
                .iter()
                .map(|&(t_s, from, to)| LeaderChange { t_s, from, to })
                .collect();
        }
        s
    }

    fn role(s: &mut Summary, id: i32, r: &str) {
        if let Some(x) = s.robots.iter_mut().find(|x| x.id == id) {
            x.final_role = r.into();
        }
    }

    #[test]
    fn leader_fault_needs_detection_and_a_new_leader() {
        let s = run("propulsion_stop", 0, true, &[(77.1, 0, 1)]);
        assert_eq!(recovered(&s, 0), Some(true));
        let o = outcome(&s, 0, &s.faults[0]);
        assert_eq!((o.role, o.leader_replaced), (Role::Leader, true));
        // Not replaced: not recovered even though the run succeeded.
        let s = run("propulsion_stop", 0, true, &[]);
        assert!(s.success);
        assert_eq!(recovered(&s, 0), Some(false));
        // Not detected.
        let s = run("propulsion_stop", 0, false, &[(77.1, 0, 1)]);
        assert_eq!(recovered(&s, 0), Some(false));
        // Taking out a healthy robot as well is not a recovery.
        let mut s = run("propulsion_stop", 0, true, &[(77.1, 0, 1), (83.0, 1, 2)]);
        role(&mut s, 1, "faulty");
        assert_eq!(healthy_taken_out(&s), vec![1]);
        assert_eq!(recovered(&s, 0), Some(false));
        // A failed run never recovers.
        let mut s = run("propulsion_stop", 0, true, &[(77.1, 0, 1)]);
        s.success = false;
        assert_eq!(recovered(&s, 0), Some(false));
    }

    #[test]
    fn follower_fault_needs_the_robot_out_of_the_ranks() {
        // Robot 1 is a follower at 62 s (robot 0 leads).
        let mut s = run("propulsion_stop", 1, true, &[]);
        role(&mut s, 0, "leader");
        role(&mut s, 1, "follower 1");
        let o = outcome(&s, 0, &s.faults[0]);
        assert_eq!((o.role, o.taken_out), (Role::Follower, false));
        assert_eq!(recovered(&s, 0), Some(false));
        role(&mut s, 1, "faulty");
        assert_eq!(recovered(&s, 0), Some(true));
        // Once robot 1 leads (an earlier change), the same fault is a leader fault.
        let s = run("propulsion_stop", 1, true, &[(40.0, 0, 1)]);
        assert_eq!(outcome(&s, 0, &s.faults[0]).role, Role::Leader);
        // In V mode (before the switch to line at 36.2 s) the virtual leader leads: robot 0
        // is a follower there.
        let mut s = run("propulsion_stop", 0, true, &[]);
        s.faults[0].injected_s = 20.0;
        let o = outcome(&s, 0, &s.faults[0]);
        assert_eq!((o.role, o.taken_out), (Role::Follower, true));
        assert_eq!(recovered(&s, 0), Some(true));
    }

    #[test]
    fn other_kinds() {
        let s = run("thruster_failure", 0, true, &[]);
        assert_eq!(recovered(&s, 0), Some(true));
        let s = run("thruster_failure", 0, false, &[]);
        assert_eq!(recovered(&s, 0), Some(false));
        let s = run("obstacle_feed_silent", 0, false, &[]);
        assert_eq!(recovered(&s, 0), Some(true));
        let mut s = run("obstacle_feed_silent", 0, false, &[]);
        s.faults.clear();
        assert_eq!(recovered(&s, 0), None);
    }
}
