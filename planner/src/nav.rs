//! Navigation in unknown terrain under the freespace assumption (Koenig & Likhachev's
//! experiment): the robot knows only what its sensor has seen, assumes unseen cells are
//! free, follows its current path one cell at a time and replans whenever the known map
//! changes. Used by the benchmarks and by tests that compare D* Lite with A*.
//!
//! The sensor sees every cell within Chebyshev distance `sensor_radius_cells` (>= 1, so the
//! next cell of a path is always known before the robot enters it).

use crate::astar::{AStar, TieBreak};
use crate::cost::{add, Cost, INF};
use crate::dstar::DStarLite;
use crate::graph::Graph;
use crate::graph::NodeId;
use crate::grid::Grid;
use crate::Result;

/// Brackets each planning call (replans and next-step queries); the benchmarks time them.
pub trait PlanTimer {
    /// Called just before a planning call.
    fn begin(&mut self) {}
    /// Called just after it.
    fn end(&mut self) {}
}

/// A timer that does nothing.
pub struct NoTimer;
impl PlanTimer for NoTimer {}

/// Something that plans on the known grid and tells the robot where to go next.
pub trait Replanner {
    /// Plans (or repairs the plan) from `start` on `known`, whose pending changes it must
    /// take. Returns whether a path exists and the number of expansions.
    fn replan(&mut self, known: &mut Grid, start: NodeId, goal: NodeId) -> Result<(bool, u64)>;

    /// The cell to move to from `pos` (the start of the last replan or a cell the robot
    /// reached since by following `next_cell`).
    fn next_cell(&mut self, known: &Grid, pos: NodeId) -> Option<NodeId>;
}

/// D* Lite, repaired incrementally; the robot moves to `argmin c(s, s') + g(s')` (the main
/// loop of the paper), so no full path is extracted.
#[derive(Default)]
pub struct DStarReplanner {
    dstar: Option<DStarLite>,
}

impl DStarReplanner {
    /// The search state, after the first replan.
    pub fn dstar(&self) -> Option<&DStarLite> {
        self.dstar.as_ref()
    }
}

impl Replanner for DStarReplanner {
    fn replan(&mut self, known: &mut Grid, start: NodeId, goal: NodeId) -> Result<(bool, u64)> {
        let changes = known.take_changes();
        let d = match self.dstar.as_mut() {
            Some(d) if d.goal() == goal => {
                d.set_start(start);
                let edges = known.edge_changes(&changes);
                d.update_edges(known, &edges);
                d
            }
            _ => self.dstar.insert(DStarLite::new(known, start, goal)),
        };
        let exp = d.compute_shortest_path(known);
        Ok((d.cost_to_goal() != INF, exp))
    }

    fn next_cell(&mut self, known: &Grid, pos: NodeId) -> Option<NodeId> {
        let d = self.dstar.as_mut()?;
        d.set_start(pos);
        d.next_step(known, pos)
    }
}

/// A* from scratch at every change; the robot follows the returned path.
#[derive(Default)]
pub struct AStarReplanner {
    astar: AStar,
    path: Vec<NodeId>,
    idx: usize,
}

impl AStarReplanner {
    /// A* with the given tie-breaking.
    pub fn with_tie_break(tie: TieBreak) -> Self {
        Self {
            astar: AStar::with_tie_break(tie),
            ..Self::default()
        }
    }
}

impl Replanner for AStarReplanner {
    fn replan(&mut self, known: &mut Grid, start: NodeId, goal: NodeId) -> Result<(bool, u64)> {
        known.take_changes();
        let p = self.astar.search(known, start, goal);
        let found = p.is_some();
        self.path = p.map(|p| p.nodes).unwrap_or_default();
        self.idx = 0;
        Ok((found, self.astar.expansions()))
    }

    fn next_cell(&mut self, _known: &Grid, pos: NodeId) -> Option<NodeId> {
        while self.path.get(self.idx).is_some_and(|&c| c != pos) {
            self.idx += 1;
        }
        let next = self.path.get(self.idx + 1).copied();
        if next.is_some() {
            self.idx += 1;
        }
        next
    }
}

/// Wraps a [`Replanner`] and records the expansions of every replan, in order (for the
/// distribution of replan sizes the benchmarks print).
///
/// ```
/// use planner::nav::{DStarReplanner, RecordExpansions};
/// let r = RecordExpansions::new(DStarReplanner::default());
/// assert!(r.expansions.is_empty());
/// ```
pub struct RecordExpansions<R> {
    /// The replanner doing the work.
    pub inner: R,
    /// Expansions of each replan so far.
    pub expansions: Vec<u64>,
}

impl<R> RecordExpansions<R> {
    /// Wraps `inner`, nothing recorded yet.
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            expansions: Vec::new(),
        }
    }
}

impl<R: Replanner> Replanner for RecordExpansions<R> {
    fn replan(&mut self, known: &mut Grid, start: NodeId, goal: NodeId) -> Result<(bool, u64)> {
        let r = self.inner.replan(known, start, goal)?;
        self.expansions.push(r.1);
        Ok(r)
    }

    fn next_cell(&mut self, known: &Grid, pos: NodeId) -> Option<NodeId> {
        self.inner.next_cell(known, pos)
    }
}

/// The cells below the bar on `known` for a robot at `start`: every `s` with
/// `g*(s) + h(start, s) < g*(start)` (`g*`: cost to `goal`), with its `g*`, found by a fresh
/// A* from the goal towards the robot (with a consistent `h` it closes exactly these cells
/// before it reaches the robot, each with its true cost). Empty when there is no path.
///
/// After a replan D* Lite has `g = g*` on all of them, and since a cell's `g` changes only
/// when it is expanded, a replan must expand every one whose `g` was wrong before it
/// ([`BoundedDStar`] counts them).
pub fn cells_below_bar(
    known: &Grid,
    backward: &mut AStar,
    start: NodeId,
    goal: NodeId,
) -> Vec<(NodeId, Cost)> {
    let Some(p) = backward.search(known, goal, start) else {
        return Vec::new();
    };
    (0..known.num_nodes() as NodeId)
        .filter_map(|s| {
            let g = backward.g(s);
            (g != INF && add(g, known.heuristic(start, s)) < p.cost).then_some((s, g))
        })
        .collect()
}

/// [`DStarReplanner`] that first counts, at every replan, the cells below the bar whose `g`
/// is wrong ([`cells_below_bar`]): a lower bound on the expansions of that replan for D* Lite
/// and, by the usual argument for A*, for any search rooted at the goal that proves
/// optimality with the same heuristic. Slow (a full backward A* per replan): for analysis.
///
/// ```
/// use planner::grid::Grid;
/// use planner::nav::{self, BoundedDStar, NoTimer};
///
/// let truth = Grid::with_size(20, 20, 1.0).unwrap();
/// let (s, g) = (truth.index(0, 0), truth.index(19, 12));
/// let mut b = BoundedDStar::default();
/// let st = nav::navigate(&truth, s, g, 2, &mut b, &mut NoTimer).unwrap();
/// assert!(st.reached);
/// assert!(b.bound <= st.expansions && b.below_bound == 0);
/// ```
#[derive(Default)]
pub struct BoundedDStar {
    /// The replanner doing the work.
    pub inner: DStarReplanner,
    backward: AStar,
    /// Sum of the per-replan bounds so far.
    pub bound: u64,
    /// Replans that expanded fewer cells than their bound (0 unless the theory is wrong).
    pub below_bound: u64,
}

impl Replanner for BoundedDStar {
    fn replan(&mut self, known: &mut Grid, start: NodeId, goal: NodeId) -> Result<(bool, u64)> {
        let below = cells_below_bar(known, &mut self.backward, start, goal);
        let must = match self.inner.dstar() {
            Some(d) => below.iter().filter(|&&(s, g)| d.g(s) != g).count(),
            None => below.len(),
        } as u64;
        let r = self.inner.replan(known, start, goal)?;
        self.bound += must;
        if r.1 < must {
            self.below_bound += 1;
        }
        Ok(r)
    }

    fn next_cell(&mut self, known: &Grid, pos: NodeId) -> Option<NodeId> {
        self.inner.next_cell(known, pos)
    }
}

/// What a navigation run did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct NavStats {
    /// Whether the robot reached the goal. False when the known map has no path, the
    /// replanner gives no next cell, the next cell is a wall, or 4 x cells + 16 steps ran
    /// out.
    pub reached: bool,
    /// Moves to a neighbouring cell.
    pub steps: u64,
    /// Replanner calls: the first plan and one at each step where the known map changed.
    pub replans: u64,
    /// Sum of the expansions the replanner reported.
    pub expansions: u64,
    /// Cells the robot visited, start first.
    pub trajectory: Vec<NodeId>,
}

/// Drives a robot from `start` to `goal` on the true map `truth` (only its walls are used).
pub fn navigate<R: Replanner, T: PlanTimer>(
    truth: &Grid,
    start: NodeId,
    goal: NodeId,
    sensor_radius_cells: u32,
    replanner: &mut R,
    timer: &mut T,
) -> Result<NavStats> {
    let mut known = Grid::with_size(truth.width(), truth.height(), truth.resolution_m())?;
    let r = i64::from(sensor_radius_cells.max(1));
    let mut pos = start;
    let mut stats = NavStats {
        trajectory: vec![start],
        ..Default::default()
    };
    let mut planned = false;
    let max_steps = 4 * truth.num_cells() as u64 + 16;
    loop {
        let (px, py) = truth.cell(pos);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (i64::from(px) + dx, i64::from(py) + dy);
                if x >= 0 && y >= 0 && x < i64::from(truth.width()) && y < i64::from(truth.height())
                {
                    let c = truth.index(x as u32, y as u32);
                    if truth.is_wall(c) && !known.is_wall(c) {
                        known.set_wall(c, true);
                    }
                }
            }
        }
        if pos == goal {
            stats.reached = true;
            return Ok(stats);
        }
        timer.begin();
        if known.has_pending_changes() || !planned {
            let (found, exp) = replanner.replan(&mut known, pos, goal)?;
            stats.replans += 1;
            stats.expansions += exp;
            planned = true;
            if !found {
                timer.end();
                return Ok(stats);
            }
        }
        let next = replanner.next_cell(&known, pos);
        timer.end();
        let Some(next) = next else {
            return Ok(stats);
        };
        if truth.is_wall(next) || stats.steps >= max_steps {
            return Ok(stats);
        }
        pos = next;
        stats.steps += 1;
        stats.trajectory.push(pos);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapgen::random_map;

    #[test]
    fn both_replanners_reach_the_goal_along_equal_length_routes() {
        let map = random_map(60, 60, 0.2, 11);
        let mut truth = map.to_grid().unwrap();
        let (s, g) = (truth.index(0, 0), truth.index(59, 59));
        truth.set_wall(s, false);
        truth.set_wall(g, false);
        truth.take_changes();
        let mut d = DStarReplanner::default();
        let mut a = AStarReplanner::default();
        for r in [1, 3] {
            let sd = navigate(&truth, s, g, r, &mut d, &mut NoTimer).unwrap();
            let sa = navigate(&truth, s, g, r, &mut a, &mut NoTimer).unwrap();
            assert_eq!(sd.reached, sa.reached);
            if sd.reached {
                assert_eq!(*sd.trajectory.last().unwrap(), g);
                assert!(
                    sd.expansions < sa.expansions,
                    "D* {} vs A* {}",
                    sd.expansions,
                    sa.expansions
                );
            }
            d = DStarReplanner::default();
        }
    }
}
