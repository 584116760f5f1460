//! A grid plus D* Lite: start/goal handling, statuses and path extraction.
//!
//! Obstacle and wall edits go straight to the grid ([`GridPlanner::grid_mut`]); the next
//! [`GridPlanner::plan`] picks up the journalled cell changes, turns them into edge changes
//! and repairs the search. Changing the goal re-initializes the search.
//!
//! ```
//! use planner::grid::Grid;
//! use planner::grid_planner::{GridPlanner, PlanStatus};
//!
//! let grid = Grid::with_size(10, 10, 1.0).unwrap();
//! let mut p = GridPlanner::new(grid);
//! p.set_start(Some(p.grid().index(0, 0)));
//! p.set_goal(Some(p.grid().index(9, 0)));
//! let plan = p.plan().unwrap();
//! assert_eq!(plan.status, PlanStatus::Ok);
//! assert_eq!(plan.length_cells, 9.0);
//! ```

use crate::cost::{self, Cost, INF, ORTHO};
use crate::dstar::DStarLite;
use crate::graph::{Graph, NodeId};
use crate::grid::Grid;
use crate::Result;

/// Outcome of a plan; the values match `shoal.path_t`'s status constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(i8)]
pub enum PlanStatus {
    /// A path from the start to the goal.
    Ok = 0,
    /// Start and goal are free but not connected.
    NoPath = 1,
    /// No start (outside the grid), or the start cell is blocked.
    StartBlocked = 2,
    /// The goal cell is blocked (a wall or an inflated obstacle).
    GoalBlocked = 3,
    /// The start is the goal cell.
    AtGoal = 4,
    /// No goal is set.
    NoGoal = 5,
}

impl PlanStatus {
    /// The `path_t` status constant.
    pub fn code(self) -> i8 {
        self as i8
    }

    /// Upper-case name as in `path_t`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "OK",
            Self::NoPath => "NO_PATH",
            Self::StartBlocked => "START_BLOCKED",
            Self::GoalBlocked => "GOAL_BLOCKED",
            Self::AtGoal => "AT_GOAL",
            Self::NoGoal => "NO_GOAL",
        }
    }
}

/// A plan: status, cells from start to goal (empty unless OK or AT_GOAL) and costs.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// What the search found.
    pub status: PlanStatus,
    /// Cell ids from start to goal, both included; empty unless OK or AT_GOAL (one cell).
    pub cells: Vec<NodeId>,
    /// Fixed-point cost (see [`crate::cost`]); INF without a path.
    pub cost: Cost,
    /// Exact length in cells (orthogonal steps + sqrt(2) x diagonal steps).
    pub length_cells: f64,
    /// Vertices expanded for this plan.
    pub expansions: u64,
}

impl Plan {
    fn empty(status: PlanStatus) -> Self {
        Self {
            status,
            cells: Vec::new(),
            cost: INF,
            length_cells: 0.0,
            expansions: 0,
        }
    }
}

/// Exact length in cells of a cell path.
pub fn path_length_cells(grid: &Grid, cells: &[NodeId]) -> f64 {
    let (mut ortho, mut diag) = (0u64, 0u64);
    for w in cells.windows(2) {
        let ((ax, ay), (bx, by)) = (grid.cell(w[0]), grid.cell(w[1]));
        if ax != bx && ay != by {
            diag += 1;
        } else {
            ortho += 1;
        }
    }
    cost::steps_length(ortho, diag)
}

/// A grid with an incremental D* Lite search on it.
#[derive(Debug, Clone)]
pub struct GridPlanner {
    grid: Grid,
    dstar: Option<DStarLite>,
    start: Option<NodeId>,
    goal: Option<NodeId>,
    goal_changed: bool,
}

impl GridPlanner {
    /// A planner on `grid` with no start, no goal and no search yet.
    pub fn new(grid: Grid) -> Self {
        Self {
            grid,
            dstar: None,
            start: None,
            goal: None,
            goal_changed: true,
        }
    }

    /// The grid planned on.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Mutable grid; edits are picked up by the next [`plan`](Self::plan).
    pub fn grid_mut(&mut self) -> &mut Grid {
        &mut self.grid
    }

    /// The robot's cell (`None`: outside the grid).
    pub fn set_start(&mut self, start: Option<NodeId>) {
        self.start = start.filter(|&s| self.grid.contains(s));
    }

    /// The start cell, `None` if unset or outside the grid.
    pub fn start(&self) -> Option<NodeId> {
        self.start
    }

    /// The goal cell (`None`: no goal). A different goal re-initializes the search.
    pub fn set_goal(&mut self, goal: Option<NodeId>) {
        let goal = goal.filter(|&g| self.grid.contains(g));
        if goal != self.goal {
            self.goal = goal;
            self.goal_changed = true;
        }
    }

    /// The goal cell, `None` if unset or outside the grid.
    pub fn goal(&self) -> Option<NodeId> {
        self.goal
    }

    /// The D* Lite state, once a search has run.
    pub fn dstar(&self) -> Option<&DStarLite> {
        self.dstar.as_ref()
    }

    /// Applies pending grid changes and plans from the current start to the goal.
    pub fn plan(&mut self) -> Result<Plan> {
        let changes = self.grid.take_changes();
        if !self.goal_changed {
            if let Some(d) = self.dstar.as_mut() {
                if let Some(s) = self.start {
                    d.set_start(s);
                }
                let edges = self.grid.edge_changes(&changes);
                d.update_edges(&self.grid, &edges);
            }
        }
        let Some(goal) = self.goal else {
            return Ok(Plan::empty(PlanStatus::NoGoal));
        };
        let Some(start) = self.start else {
            return Ok(Plan::empty(PlanStatus::StartBlocked));
        };
        if start == goal {
            return Ok(Plan {
                status: PlanStatus::AtGoal,
                cells: vec![start],
                cost: 0,
                length_cells: 0.0,
                expansions: 0,
            });
        }
        if !self.grid.is_free(goal) {
            return Ok(Plan::empty(PlanStatus::GoalBlocked));
        }
        if !self.grid.is_free(start) {
            return Ok(Plan::empty(PlanStatus::StartBlocked));
        }
        if self.goal_changed || self.dstar.is_none() {
            match self.dstar.as_mut() {
                Some(d) => {
                    d.set_start(start);
                    d.set_goal(&self.grid, goal);
                }
                None => self.dstar = Some(DStarLite::new(&self.grid, start, goal)),
            }
            self.goal_changed = false;
        }
        let Some(d) = self.dstar.as_mut() else {
            return Ok(Plan::empty(PlanStatus::NoPath));
        };
        d.set_start(start);
        let expansions = d.compute_shortest_path(&self.grid);
        match d.path(&self.grid)? {
            None => Ok(Plan {
                expansions,
                ..Plan::empty(PlanStatus::NoPath)
            }),
            Some(p) => {
                let length_cells = path_length_cells(&self.grid, &p.nodes);
                Ok(Plan {
                    status: PlanStatus::Ok,
                    cells: p.nodes,
                    cost: p.cost,
                    length_cells,
                    expansions,
                })
            }
        }
    }

    /// Whether `cells` is still a valid path on the current grid (free cells, legal moves).
    pub fn path_is_clear(&self, cells: &[NodeId]) -> bool {
        cells.iter().all(|&c| self.grid.is_free(c))
            && cells.windows(2).all(|w| self.grid.cost(w[0], w[1]) != INF)
    }

    /// Cost in cells (fixed point converted).
    pub fn cost_cells(cost: Cost) -> f64 {
        cost as f64 / ORTHO as f64
    }
}

/// `s` if free, else the nearest free cell (by centre distance; first in scan order on ties):
/// looked for within `reach_m` first (rounded up to whole cells), then at any distance; `s`
/// only when no cell of the grid is free. A robot pushed into the safety margin, or left deep
/// inside a newly reported obstacle's margin, plans from there (an escape) instead of holding
/// with START_BLOCKED, which would excuse a leader that never moves again.
///
/// ```
/// use planner::grid::Grid;
/// use planner::grid_planner::escape_cell;
/// let mut g = Grid::with_size(20, 20, 0.1).unwrap();
/// for y in 0..20 {
///     for x in 0..15 {
///         g.set_wall(g.index(x, y), true);
///     }
/// }
/// // Ten cells from free water, far beyond a 0.2 m reach: it still escapes, to column 15.
/// let out = escape_cell(&g, g.index(5, 7), 0.2);
/// assert_eq!(g.cell(out), (15, 7));
/// ```
pub fn escape_cell(grid: &Grid, s: NodeId, reach_m: f64) -> NodeId {
    if grid.is_free(s) {
        return s;
    }
    let reach = (reach_m / grid.resolution_m()).ceil().max(1.0) as i64;
    let everywhere = i64::from(grid.width()) + i64::from(grid.height());
    nearest_free(grid, s, reach)
        .or_else(|| nearest_free(grid, s, everywhere))
        .unwrap_or(s)
}

/// The nearest free cell to `s` whose centre is at most `reach` cells away.
fn nearest_free(grid: &Grid, s: NodeId, reach: i64) -> Option<NodeId> {
    let (cx, cy) = grid.cell(s);
    let (w, h) = (i64::from(grid.width()), i64::from(grid.height()));
    let mut best: Option<(i64, NodeId)> = None;
    let (x0, x1) = (
        (i64::from(cx) - reach).max(0),
        (i64::from(cx) + reach).min(w - 1),
    );
    let (y0, y1) = (
        (i64::from(cy) - reach).max(0),
        (i64::from(cy) + reach).min(h - 1),
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x - i64::from(cx), y - i64::from(cy));
            let d2 = dx * dx + dy * dy;
            if d2 > reach * reach {
                continue;
            }
            let id = grid.index(x as u32, y as u32);
            if grid.is_free(id) && best.is_none_or(|(bd, _)| d2 < bd) {
                best = Some((d2, id));
            }
        }
    }
    best.map(|(_, id)| id)
}
