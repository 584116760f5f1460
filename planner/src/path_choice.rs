//! Plan hysteresis: whether a freshly planned route replaces the one the leader follows.
//!
//! D* Lite returns *a* shortest path of the current grid; when obstacle estimates move by a
//! cell, a route of almost the same length on the other side of a pillar can win, and
//! following every such answer makes the leader flip back and forth. [`decide`] keeps the
//! current route unless
//!
//! - there is none, or the status, the robot or the goal differ (START_BLOCKED, NO_PATH,
//!   AT_GOAL, a goal or leader change take effect at once);
//! - the leader is farther than `off_path_tolerance_m` from it (no longer valid for it);
//! - its remaining part (from the leader's projection on) crosses a blocked cell of the
//!   current grid ([`blocked_from`]);
//! - the new route is shorter than the remaining one by more than
//!   `min_gain_fraction x remaining + min_gain_m`.
//!
//! ```
//! use planner::grid::Grid;
//! use planner::grid_planner::PlanStatus;
//! use planner::path_choice::{decide, Decision, HysteresisConfig, Reason, Route};
//! let grid = Grid::with_size(20, 10, 1.0).unwrap();
//! let route = |wps: Vec<[f64; 2]>, cost_m| Route {
//!     status: PlanStatus::Ok, robot_id: 0, goal: Some(([19.5, 0.5, 0.0], 0.3)),
//!     waypoints_m: wps, cost_m, expansions: 0,
//! };
//! let cur = route(vec![[0.5, 0.5], [19.5, 0.5]], 19.0);
//! let cfg = HysteresisConfig { min_gain_fraction: 0.05, min_gain_m: 0.3, off_path_tolerance_m: 0.5 };
//! let marginal = route(vec![[0.5, 0.5], [10.0, 1.5], [19.5, 0.5]], 18.9);
//! assert_eq!(decide(Some(&cur), &marginal, Some([0.5, 0.5]), &grid, &cfg), Decision::Keep);
//! let much_shorter = route(vec![[0.5, 0.5], [15.5, 0.5]], 15.0);
//! assert_eq!(decide(Some(&cur), &much_shorter, Some([0.5, 0.5]), &grid, &cfg),
//!            Decision::Replace(Reason::Shorter));
//! ```

use crate::grid::Grid;
use crate::grid_planner::{Plan, PlanStatus};
use crate::polyline::{self, P2};

/// A planned route in world coordinates, as published on `SHOAL_PATH`.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The plan's status, as [`Route::from_plan`] adjusted it.
    pub status: PlanStatus,
    /// The robot it was planned for (-1: the virtual leader).
    pub robot_id: i32,
    /// The goal (position, tolerance) it was planned for.
    pub goal: Option<([f64; 3], f64)>,
    /// Waypoints (x, y) in the world frame, m; empty unless OK or AT_GOAL.
    pub waypoints_m: Vec<P2>,
    /// Length of the cell path, m (AT_GOAL: the leader's distance to the goal; 0 without
    /// waypoints).
    pub cost_m: f64,
    /// D* Lite expansions of the plan.
    pub expansions: u64,
}

impl Route {
    /// The route of a plan for `robot_id` at `leader_m`: cell centres from the start cell,
    /// collinear steps merged, the last point the exact goal; AT_GOAL (also when the leader
    /// is within the goal tolerance) is `[leader, goal]`; no waypoints for other statuses.
    /// NO_GOAL with a goal (one outside the grid) becomes GOAL_BLOCKED.
    pub fn from_plan(
        plan: &Plan,
        grid: &Grid,
        goal: Option<([f64; 3], f64)>,
        leader_m: Option<P2>,
        robot_id: i32,
    ) -> Self {
        let mut status = plan.status;
        if status == PlanStatus::NoGoal && goal.is_some() {
            status = PlanStatus::GoalBlocked;
        }
        let mut waypoints_m: Vec<P2> = plan
            .cells
            .iter()
            .map(|&c| grid.center_m(c).into())
            .collect();
        let mut cost_m = plan.length_cells * grid.resolution_m();
        if let (Some((g, tolerance_m)), Some(p)) = (goal, leader_m) {
            let goal_m = [g[0], g[1]];
            let d = (goal_m[0] - p[0]).hypot(goal_m[1] - p[1]);
            if d <= tolerance_m || status == PlanStatus::AtGoal {
                status = PlanStatus::AtGoal;
                waypoints_m = vec![p, goal_m];
                cost_m = d;
            } else if status == PlanStatus::Ok {
                if let Some(last) = waypoints_m.last_mut() {
                    *last = goal_m;
                }
                waypoints_m = polyline::simplify(&waypoints_m);
            }
        }
        if status != PlanStatus::Ok && status != PlanStatus::AtGoal {
            waypoints_m.clear();
            cost_m = 0.0;
        }
        Self {
            status,
            robot_id,
            goal,
            waypoints_m,
            cost_m,
            expansions: plan.expansions,
        }
    }
}

/// Margins of the hysteresis (from `PlannerConfig`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HysteresisConfig {
    /// A shorter route must gain this fraction of the remaining length...
    pub min_gain_fraction: f64,
    /// ...plus this much, m.
    pub min_gain_m: f64,
    /// The current route is invalid when the leader is farther than this from it, m.
    pub off_path_tolerance_m: f64,
}

/// Why a route was replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// No current route.
    First,
    /// Status, robot or goal changed.
    Changed,
    /// The leader is off the current route.
    OffPath,
    /// The current route crosses a blocked cell.
    Blocked,
    /// The new route is shorter by more than the margin.
    Shorter,
}

/// Keep the current route or replace it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// The current route stays.
    Keep,
    /// The new route replaces it, for this reason.
    Replace(Reason),
}

/// Length of a polyline, m.
pub fn length_m(pts: &[P2]) -> f64 {
    pts.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// Whether the polyline from arc length `from_m` on enters a blocked cell or leaves the
/// grid, sampled every quarter cell (a grid path's segments join cell centres, so its
/// samples lie in its own cells or, at a diagonal's corner, in the free cells beside it).
pub fn blocked_from(grid: &Grid, pts: &[P2], from_m: f64) -> bool {
    let step = grid.resolution_m() / 4.0;
    let total = length_m(pts);
    let mut s = from_m.max(0.0);
    loop {
        let Some((p, _)) = polyline::point_at(pts, s) else {
            return false;
        };
        if grid.cell_at(p[0], p[1]).is_none_or(|c| !grid.is_free(c)) {
            return true;
        }
        if s >= total {
            return false;
        }
        s = (s + step).min(total);
    }
}

/// The largest distance from a point of `a` (sampled every `step_m`) to the polyline `b`.
fn one_sided_deviation_m(a: &[P2], b: &[P2], step_m: f64) -> f64 {
    let total = length_m(a);
    let mut worst: f64 = 0.0;
    let mut s = 0.0;
    while let Some((p, _)) = polyline::point_at(a, s) {
        if let Some((d, _)) = polyline::closest(b, p) {
            worst = worst.max(d);
        }
        if s >= total {
            break;
        }
        s = (s + step_m).min(total);
    }
    worst
}

/// Whether two routes differ substantially (a **path flip**): each has a point farther than
/// `tolerance_m` from the other. A route that merely starts elsewhere and joins the other
/// (a replan after the leader left its path) or shortcuts a small bend is not a flip; going
/// round an obstacle on its other side is.
pub fn is_flip(a: &[P2], b: &[P2], tolerance_m: f64, step_m: f64) -> bool {
    one_sided_deviation_m(a, b, step_m) > tolerance_m
        && one_sided_deviation_m(b, a, step_m) > tolerance_m
}

/// The part of `pts` from the projection of `p` on, starting at that projection.
pub fn remaining_part(pts: &[P2], p: P2) -> Vec<P2> {
    let Some((_, s0)) = polyline::closest(pts, p) else {
        return Vec::new();
    };
    let Some((start, _)) = polyline::point_at(pts, s0) else {
        return Vec::new();
    };
    let mut out = vec![start];
    let mut arc = 0.0;
    for w in pts.windows(2) {
        arc += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if arc > s0 {
            out.push(w[1]);
        }
    }
    out
}

/// Whether `new` replaces `current` for a leader at `leader_m` (see the module docs).
pub fn decide(
    current: Option<&Route>,
    new: &Route,
    leader_m: Option<P2>,
    grid: &Grid,
    cfg: &HysteresisConfig,
) -> Decision {
    let Some(cur) = current else {
        return Decision::Replace(Reason::First);
    };
    if cur.status != new.status || cur.robot_id != new.robot_id || cur.goal != new.goal {
        return Decision::Replace(Reason::Changed);
    }
    if cur.status != PlanStatus::Ok {
        // Same waiting status (or AT_GOAL with the same goal): nothing new to follow.
        return Decision::Keep;
    }
    let Some(p) = leader_m.or_else(|| cur.waypoints_m.first().copied()) else {
        return Decision::Replace(Reason::Changed);
    };
    let Some((d, s0)) = polyline::closest(&cur.waypoints_m, p) else {
        return Decision::Replace(Reason::Changed);
    };
    if d > cfg.off_path_tolerance_m {
        return Decision::Replace(Reason::OffPath);
    }
    if blocked_from(grid, &cur.waypoints_m, s0) {
        return Decision::Replace(Reason::Blocked);
    }
    let remaining = length_m(&cur.waypoints_m) - s0;
    if new.cost_m < remaining * (1.0 - cfg.min_gain_fraction) - cfg.min_gain_m {
        return Decision::Replace(Reason::Shorter);
    }
    Decision::Keep
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::circle::Circle;

    fn cfg() -> HysteresisConfig {
        HysteresisConfig {
            min_gain_fraction: 0.05,
            min_gain_m: 0.3,
            off_path_tolerance_m: 0.5,
        }
    }

    fn route(wps: Vec<P2>) -> Route {
        Route {
            status: PlanStatus::Ok,
            robot_id: 0,
            goal: Some(([19.5, 5.5, -1.0], 0.3)),
            cost_m: length_m(&wps),
            waypoints_m: wps,
            expansions: 0,
        }
    }

    #[test]
    fn marginal_gain_keeps_and_a_block_replaces() {
        let mut grid = Grid::with_size(20, 11, 1.0).unwrap();
        let north = route(vec![[0.5, 5.5], [9.5, 8.5], [19.5, 5.5]]);
        let south = route(vec![[0.5, 5.5], [9.5, 2.5], [19.5, 5.5]]);
        // Same length on the other side: kept.
        let c = cfg();
        assert_eq!(
            decide(Some(&north), &south, Some([0.5, 5.5]), &grid, &c),
            Decision::Keep
        );
        // 0.2 m shorter out of ~19.9 m: still kept.
        let mut shorter = south.clone();
        shorter.cost_m -= 0.2;
        assert_eq!(
            decide(Some(&north), &shorter, Some([0.5, 5.5]), &grid, &c),
            Decision::Keep
        );
        // A pillar on the north route: replaced, whatever the lengths.
        grid.upsert_circle(
            1,
            Circle {
                x_m: 9.5,
                y_m: 8.5,
                radius_m: 0.6,
            },
        )
        .unwrap();
        assert_eq!(
            decide(Some(&north), &south, Some([0.5, 5.5]), &grid, &c),
            Decision::Replace(Reason::Blocked)
        );
        // A block behind the leader does not count.
        assert_eq!(
            decide(Some(&north), &south, Some([15.0, 7.0]), &grid, &c),
            Decision::Keep
        );
        assert!(is_flip(&north.waypoints_m, &south.waypoints_m, 0.5, 0.25));
    }

    #[test]
    fn status_goal_robot_and_off_path_replace() {
        let grid = Grid::with_size(20, 11, 1.0).unwrap();
        let a = route(vec![[0.5, 5.5], [19.5, 5.5]]);
        let c = cfg();
        assert_eq!(
            decide(None, &a, None, &grid, &c),
            Decision::Replace(Reason::First)
        );
        let mut b = a.clone();
        b.status = PlanStatus::NoPath;
        b.waypoints_m.clear();
        assert_eq!(
            decide(Some(&a), &b, Some([0.5, 5.5]), &grid, &c),
            Decision::Replace(Reason::Changed)
        );
        assert_eq!(
            decide(Some(&b), &b.clone(), Some([0.5, 5.5]), &grid, &c),
            Decision::Keep
        );
        let mut g = a.clone();
        g.goal = Some(([3.0, 3.0, -1.0], 0.3));
        assert_eq!(
            decide(Some(&a), &g, Some([0.5, 5.5]), &grid, &c),
            Decision::Replace(Reason::Changed)
        );
        let mut r = a.clone();
        r.robot_id = 1;
        assert_eq!(
            decide(Some(&a), &r, Some([0.5, 5.5]), &grid, &c),
            Decision::Replace(Reason::Changed)
        );
        assert_eq!(
            decide(Some(&a), &a.clone(), Some([5.0, 6.5]), &grid, &c),
            Decision::Replace(Reason::OffPath)
        );
    }

    #[test]
    fn shortcut_rejoining_is_not_a_flip() {
        // The leader 0.6 m off a path along x replans and rejoins it: the old route from the
        // leader's projection on and the new one stay within 0.5 m of each other.
        let a = [[0.0, 0.0], [10.0, 0.0]];
        let b = [[2.0, 0.6], [2.5, 0.0], [10.0, 0.0]];
        let old = remaining_part(&a, [2.0, 0.6]);
        assert_eq!(old, vec![[2.0, 0.0], [10.0, 0.0]]);
        assert!(!is_flip(&old, &b, 0.5, 0.1));
        // Without clipping the part behind the leader it would count.
        assert!(is_flip(&a, &b, 0.5, 0.1));
        assert_eq!(
            remaining_part(&a, [4.0, 1.0]),
            vec![[4.0, 0.0], [10.0, 0.0]]
        );
        assert!(remaining_part(&[], [0.0, 0.0]).is_empty());
    }
}
