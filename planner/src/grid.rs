//! The occupancy grid: bounds, resolution, cell <-> world conversion, blocked cells,
//! 8-connected moves without corner cutting, and exact change tracking.
//!
//! A cell is blocked when it is a wall (a blocked cell of a map file) or when its centre is
//! covered by at least one inflated circular obstacle (see [`crate::inflation`]). Every
//! change of a cell's blocked state is journalled; [`Grid::take_changes`] returns the cells
//! whose state differs from the last call, and [`Grid::edge_changes`] turns them into the
//! changed directed edges (with old costs) that [`DStarLite::update_edges`] needs.
//!
//! [`DStarLite::update_edges`]: crate::dstar::DStarLite::update_edges

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::circle::Circle;
use crate::cost::{octile, Cost, DIAG, INF, ORTHO};
use crate::graph::{EdgeChange, Graph, NodeId};
use crate::{Error, Result};

/// Most cells a grid may have (keeps ids in `u32` and memory bounded).
pub const MAX_CELLS: u64 = 1 << 26;

/// Grid geometry and inflation parameters (a TOML table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Lower world x bound, m: column 0 starts here.
    pub x_min_m: f64,
    /// Upper world x bound, m (> `x_min_m`); the width is rounded up to whole cells, so the
    /// last column may reach past it.
    pub x_max_m: f64,
    /// Lower world y bound, m: row 0 starts here.
    pub y_min_m: f64,
    /// Upper world y bound, m (> `y_min_m`), rounded up to whole cells like `x_max_m`.
    pub y_max_m: f64,
    /// Cell size, m.
    pub resolution_m: f64,
    /// Radius of the robot, added to every obstacle radius, m.
    #[serde(default)]
    pub robot_radius_m: f64,
    /// Extra clearance added to every obstacle radius, m.
    #[serde(default)]
    pub safety_margin_m: f64,
}

impl GridConfig {
    /// Checks that every value is finite and sensible; returns (width, height) in cells.
    pub fn validate(&self) -> Result<(u32, u32)> {
        let vals = [
            self.x_min_m,
            self.x_max_m,
            self.y_min_m,
            self.y_max_m,
            self.resolution_m,
            self.robot_radius_m,
            self.safety_margin_m,
        ];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidConfig("grid values must be finite".into()));
        }
        if self.resolution_m <= 0.0 {
            return Err(Error::InvalidConfig("resolution_m must be > 0".into()));
        }
        if self.x_max_m <= self.x_min_m || self.y_max_m <= self.y_min_m {
            return Err(Error::InvalidConfig("bounds must have max > min".into()));
        }
        if self.robot_radius_m < 0.0 || self.safety_margin_m < 0.0 {
            return Err(Error::InvalidConfig(
                "robot_radius_m and safety_margin_m must be >= 0".into(),
            ));
        }
        // The epsilon keeps an exact multiple (20 m / 0.1 m) from gaining a cell to rounding.
        let w = ((self.x_max_m - self.x_min_m) / self.resolution_m - 1e-9)
            .ceil()
            .max(1.0);
        let h = ((self.y_max_m - self.y_min_m) / self.resolution_m - 1e-9)
            .ceil()
            .max(1.0);
        if w * h > MAX_CELLS as f64 {
            return Err(Error::InvalidConfig(format!(
                "grid of {w} x {h} cells is too large (max {MAX_CELLS} cells)"
            )));
        }
        Ok((w as u32, h as u32))
    }
}

/// A cell as (column, row).
pub type Cell = (u32, u32);

/// One cell whose blocked state changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct CellChange {
    /// The cell's id.
    pub cell: NodeId,
    /// The new state.
    pub blocked: bool,
}

const WALL: u32 = 1 << 31;

/// The occupancy grid. Cell ids are `y * width + x`.
#[derive(Debug, Clone)]
pub struct Grid {
    width: u32,
    height: u32,
    x_min_m: f64,
    y_min_m: f64,
    resolution_m: f64,
    inflation_m: f64,
    /// ceil(2^64 / width) for division by the width without a divide instruction.
    div_m: u64,
    /// Bit 31: wall; bits 0..31: number of inflated circles covering the centre.
    state: Vec<u32>,
    pub(crate) circles: BTreeMap<u64, Circle>,
    /// (cell, blocked before) for each cell whose state changed since the last take.
    journal: Vec<(NodeId, bool)>,
}

impl Grid {
    /// An empty grid for a configuration.
    pub fn new(config: &GridConfig) -> Result<Self> {
        let (w, h) = config.validate()?;
        Ok(Self::build(
            w,
            h,
            config.x_min_m,
            config.y_min_m,
            config.resolution_m,
            config.robot_radius_m + config.safety_margin_m,
        ))
    }

    /// An empty `width` x `height` grid with its corner at the origin and no inflation
    /// (used for map files, where cell (x, y) is column x, row y).
    pub fn with_size(width: u32, height: u32, resolution_m: f64) -> Result<Self> {
        if width == 0 || height == 0 || u64::from(width) * u64::from(height) > MAX_CELLS {
            return Err(Error::InvalidConfig(format!(
                "bad grid size {width} x {height}"
            )));
        }
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(Error::InvalidConfig("resolution_m must be > 0".into()));
        }
        Ok(Self::build(width, height, 0.0, 0.0, resolution_m, 0.0))
    }

    fn build(
        width: u32,
        height: u32,
        x_min_m: f64,
        y_min_m: f64,
        resolution_m: f64,
        inflation_m: f64,
    ) -> Self {
        Self {
            width,
            height,
            x_min_m,
            y_min_m,
            resolution_m,
            inflation_m,
            div_m: (u64::MAX / u64::from(width.max(1))).wrapping_add(1),
            state: vec![0; width as usize * height as usize],
            circles: BTreeMap::new(),
            journal: Vec::new(),
        }
    }

    /// Number of columns (cells along world x).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Number of rows (cells along world y).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Side of a (square) cell, m.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// Robot radius plus safety margin, added to every circle's radius.
    pub fn inflation_m(&self) -> f64 {
        self.inflation_m
    }

    pub(crate) fn origin_m(&self) -> (f64, f64) {
        (self.x_min_m, self.y_min_m)
    }

    /// Cell id of (x, y). The caller keeps x < width and y < height.
    #[inline]
    pub fn index(&self, x: u32, y: u32) -> NodeId {
        y * self.width + x
    }

    /// (x, y) of a cell id.
    #[inline]
    pub fn cell(&self, id: NodeId) -> Cell {
        let y = self.div_width(id);
        (id - y * self.width, y)
    }

    /// `id / width` by multiplication (Lemire, Kaser & Kurz, "Faster remainder by direct
    /// computation", 2019: exact for every 32-bit dividend and divisor).
    #[inline]
    fn div_width(&self, id: NodeId) -> u32 {
        if self.width == 1 {
            return id;
        }
        ((u128::from(self.div_m) * u128::from(id)) >> 64) as u32
    }

    /// Whether `id` is a cell of this grid.
    pub fn contains(&self, id: NodeId) -> bool {
        (id as usize) < self.state.len()
    }

    /// Centre of a cell in the world frame, m.
    pub fn center_m(&self, id: NodeId) -> (f64, f64) {
        let (x, y) = self.cell(id);
        (
            self.x_min_m + (f64::from(x) + 0.5) * self.resolution_m,
            self.y_min_m + (f64::from(y) + 0.5) * self.resolution_m,
        )
    }

    /// The cell containing a world point, `None` outside the bounds or for NaN.
    pub fn cell_at(&self, x_m: f64, y_m: f64) -> Option<NodeId> {
        let fx = ((x_m - self.x_min_m) / self.resolution_m).floor();
        let fy = ((y_m - self.y_min_m) / self.resolution_m).floor();
        if !(fx >= 0.0 && fy >= 0.0 && fx < f64::from(self.width) && fy < f64::from(self.height)) {
            return None;
        }
        Some(self.index(fx as u32, fy as u32))
    }

    /// Whether a cell can be entered (false outside the grid).
    #[inline]
    pub fn is_free(&self, id: NodeId) -> bool {
        self.state.get(id as usize) == Some(&0)
    }

    /// Whether a cell is a wall.
    pub fn is_wall(&self, id: NodeId) -> bool {
        self.state.get(id as usize).is_some_and(|s| s & WALL != 0)
    }

    /// Number of cells.
    pub fn num_cells(&self) -> usize {
        self.state.len()
    }

    /// Number of blocked cells.
    pub fn num_blocked(&self) -> usize {
        self.state.iter().filter(|&&s| s != 0).count()
    }

    /// Marks a cell as wall (map obstacle) or clears its wall bit. Out-of-range ids are ignored.
    pub fn set_wall(&mut self, id: NodeId, wall: bool) {
        let Some(&s) = self.state.get(id as usize) else {
            return;
        };
        let new = if wall { s | WALL } else { s & !WALL };
        self.write_state(id, new);
    }

    /// Writes a cell's state, journalling a change of its blocked status.
    #[inline]
    pub(crate) fn write_state(&mut self, id: NodeId, new: u32) {
        if let Some(s) = self.state.get_mut(id as usize) {
            let was_blocked = *s != 0;
            *s = new;
            if was_blocked != (new != 0) {
                self.journal.push((id, was_blocked));
            }
        }
    }

    #[inline]
    pub(crate) fn raw_state(&self, id: NodeId) -> u32 {
        self.state.get(id as usize).copied().unwrap_or(0)
    }

    /// The cells whose blocked state differs from the previous call (or from creation),
    /// sorted by id. Cells that changed and changed back are not reported.
    pub fn take_changes(&mut self) -> Vec<CellChange> {
        let mut j = std::mem::take(&mut self.journal);
        j.sort_by_key(|&(id, _)| id); // stable: the first entry per cell holds the oldest state
        j.dedup_by_key(|&mut (id, _)| id);
        j.into_iter()
            .filter_map(|(id, was)| {
                let now = !self.is_free(id);
                (now != was).then_some(CellChange {
                    cell: id,
                    blocked: now,
                })
            })
            .collect()
    }

    /// Number of cells whose blocked state differs from the last `take_changes`, without
    /// taking them.
    pub fn pending_change_count(&self) -> usize {
        let mut j = self.journal.clone();
        j.sort_by_key(|&(id, _)| id);
        j.dedup_by_key(|&mut (id, _)| id);
        j.iter()
            .filter(|&&(id, was)| self.is_free(id) == was)
            .count()
    }

    /// Whether changes are waiting in the journal (they may cancel out).
    pub fn has_pending_changes(&self) -> bool {
        !self.journal.is_empty()
    }

    /// Cost of the move `u -> v` under a given free-cell predicate: ORTHO or DIAG between
    /// 8-neighbours when both are free and, for a diagonal, both cells beside it are free.
    #[inline]
    fn edge_cost_with(&self, u: NodeId, v: NodeId, free: impl Fn(NodeId) -> bool) -> Cost {
        let (n, w) = (self.state.len() as u64, self.width);
        if u64::from(u) >= n || u64::from(v) >= n || u == v {
            return INF;
        }
        let ((ux, uy), (vx, vy)) = (self.cell(u), self.cell(v));
        if ux.abs_diff(vx) > 1 || uy.abs_diff(vy) > 1 || !free(u) || !free(v) {
            return INF;
        }
        if ux == vx || uy == vy {
            return ORTHO;
        }
        let a = uy * w + vx;
        let b = vy * w + ux;
        if free(a) && free(b) {
            DIAG
        } else {
            INF
        }
    }

    /// The directed edges whose cost changed because of `changes` (as returned by
    /// [`take_changes`](Self::take_changes) on the current state), with their old costs.
    /// Covers each changed cell's own edges and the diagonals that pass its corners.
    pub fn edge_changes(&self, changes: &[CellChange]) -> Vec<EdgeChange> {
        let changed = |id: NodeId| changes.binary_search_by_key(&id, |c| c.cell).is_ok();
        let old_free = |id: NodeId| self.contains(id) && (self.is_free(id) != changed(id));
        let (w, h) = (self.width as i64, self.height as i64);
        let at =
            |x: i64, y: i64| (x >= 0 && y >= 0 && x < w && y < h).then(|| (y * w + x) as NodeId);
        let mut pairs: Vec<(NodeId, NodeId)> = Vec::with_capacity(changes.len() * 12);
        for ch in changes {
            let (cx, cy) = self.cell(ch.cell);
            let (cx, cy) = (i64::from(cx), i64::from(cy));
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(n) = at(cx + dx, cy + dy) {
                        if n != ch.cell {
                            pairs.push((ch.cell.min(n), ch.cell.max(n)));
                        }
                    }
                }
            }
            // Diagonals between orthogonal neighbours pass this cell's corner.
            let orth = [
                at(cx + 1, cy),
                at(cx, cy + 1),
                at(cx - 1, cy),
                at(cx, cy - 1),
            ];
            for i in 0..4 {
                if let (Some(a), Some(b)) = (orth[i], orth[(i + 1) % 4]) {
                    pairs.push((a.min(b), a.max(b)));
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut out = Vec::with_capacity(pairs.len() * 2);
        for (a, b) in pairs {
            let old = self.edge_cost_with(a, b, old_free);
            let new = self.edge_cost_with(a, b, |id| self.is_free(id));
            if old != new {
                out.push(EdgeChange {
                    from: a,
                    to: b,
                    old_cost: old,
                });
                out.push(EdgeChange {
                    from: b,
                    to: a,
                    old_cost: old,
                });
            }
        }
        out
    }

    /// Whether `a` and `b` are 8-neighbours joined by a legal move (no corner cutting).
    pub fn is_move(&self, a: NodeId, b: NodeId) -> bool {
        self.cost(a, b) != INF
    }

    /// Bytes of grid state per cell (the occupancy word).
    pub const BYTES_PER_CELL: usize = std::mem::size_of::<u32>();
}

impl Graph for Grid {
    fn num_nodes(&self) -> usize {
        self.state.len()
    }

    #[inline]
    fn for_each_successor<F: FnMut(NodeId, Cost)>(&self, u: NodeId, mut f: F) {
        let ui = u as usize;
        let st = &self.state;
        if st.get(ui) != Some(&0) {
            return;
        }
        let w = self.width as usize;
        let (x, y) = self.cell(u);
        let (x, y) = (x as usize, y as usize);
        let free = |i: usize| st.get(i) == Some(&0);
        let e = x + 1 < w && free(ui + 1);
        let wst = x > 0 && free(ui - 1);
        let n = y + 1 < self.height as usize && free(ui + w);
        let s = y > 0 && free(ui - w);
        if e {
            f(u + 1, ORTHO);
        }
        if n {
            f(u + w as u32, ORTHO);
        }
        if wst {
            f(u - 1, ORTHO);
        }
        if s {
            f(u - w as u32, ORTHO);
        }
        if n && e && free(ui + w + 1) {
            f(u + w as u32 + 1, DIAG);
        }
        if n && wst && free(ui + w - 1) {
            f(u + w as u32 - 1, DIAG);
        }
        if s && wst && free(ui - w - 1) {
            f(u - w as u32 - 1, DIAG);
        }
        if s && e && free(ui - w + 1) {
            f(u - w as u32 + 1, DIAG);
        }
    }

    #[inline]
    fn for_each_predecessor<F: FnMut(NodeId, Cost)>(&self, v: NodeId, f: F) {
        self.for_each_successor(v, f);
    }

    fn cost(&self, u: NodeId, v: NodeId) -> Cost {
        self.edge_cost_with(u, v, |id| self.is_free(id))
    }

    #[inline]
    fn heuristic(&self, a: NodeId, b: NodeId) -> Cost {
        octile(self.cell(a), self.cell(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> GridConfig {
        GridConfig {
            x_min_m: -2.0,
            x_max_m: 2.0,
            y_min_m: -1.0,
            y_max_m: 1.0,
            resolution_m: 0.5,
            robot_radius_m: 0.1,
            safety_margin_m: 0.05,
        }
    }

    #[test]
    fn cell_world_round_trip() {
        let g = Grid::new(&cfg()).unwrap();
        assert_eq!((g.width(), g.height()), (8, 4));
        for id in 0..g.num_cells() as NodeId {
            let (x, y) = g.center_m(id);
            assert_eq!(g.cell_at(x, y), Some(id));
        }
        assert_eq!(g.center_m(0), (-1.75, -0.75));
        assert_eq!(g.cell_at(2.0, 0.0), None);
        assert_eq!(g.cell_at(f64::NAN, 0.0), None);
        assert_eq!(g.cell_at(-2.0, -1.0), Some(0));
    }

    #[test]
    fn fast_division_is_exact() {
        for w in [1u32, 2, 3, 7, 100, 511, 512, 513, 4095, 65_537] {
            let g = Grid::with_size(w, 1, 1.0).unwrap();
            for id in
                (0..2_000_000u32)
                    .step_by(997)
                    .chain([u32::MAX, u32::MAX - 1, w - 1, w, w + 1])
            {
                assert_eq!(g.div_width(id), id / w, "{id} / {w}");
            }
        }
    }

    #[test]
    fn bad_configs_rejected() {
        let mut c = cfg();
        c.resolution_m = 0.0;
        assert!(Grid::new(&c).is_err());
        let mut c = cfg();
        c.x_max_m = f64::NAN;
        assert!(Grid::new(&c).is_err());
        let mut c = cfg();
        c.x_max_m = c.x_min_m;
        assert!(Grid::new(&c).is_err());
        let mut c = cfg();
        c.robot_radius_m = -1.0;
        assert!(Grid::new(&c).is_err());
        let mut c = cfg();
        c.resolution_m = 1e-6;
        assert!(Grid::new(&c).is_err());
    }

    #[test]
    fn no_corner_cutting() {
        let mut g = Grid::with_size(3, 3, 1.0).unwrap();
        let (a, b) = (g.index(0, 0), g.index(1, 1));
        assert_eq!(g.cost(a, b), DIAG);
        g.set_wall(g.index(1, 0), true);
        assert_eq!(g.cost(a, b), INF);
        assert_eq!(g.cost(a, g.index(0, 1)), ORTHO);
        let mut succ = vec![];
        g.for_each_successor(a, |v, c| succ.push((v, c)));
        assert_eq!(succ, vec![(g.index(0, 1), ORTHO)]);
    }

    #[test]
    fn journal_reports_net_changes() {
        let mut g = Grid::with_size(4, 4, 1.0).unwrap();
        g.set_wall(5, true);
        g.set_wall(6, true);
        g.set_wall(6, false);
        g.set_wall(5, true);
        assert_eq!(g.pending_change_count(), 1);
        let ch = g.take_changes();
        assert_eq!(
            ch,
            vec![CellChange {
                cell: 5,
                blocked: true
            }]
        );
        assert_eq!(g.pending_change_count(), 0);
        assert!(g.take_changes().is_empty());
    }

    #[test]
    fn edge_changes_include_corner_diagonals() {
        let mut g = Grid::with_size(3, 3, 1.0).unwrap();
        let c = g.index(1, 1);
        g.set_wall(c, true);
        let ch = g.take_changes();
        let e = g.edge_changes(&ch);
        // 8 edges of the centre plus the 4 diagonals around it, both directions each.
        assert_eq!(e.len(), 2 * 12);
        let diag = (g.index(1, 0), g.index(0, 1));
        assert!(e
            .iter()
            .any(|x| (x.from, x.to) == diag && x.old_cost == DIAG));
        // Old costs are the costs before the change.
        for x in &e {
            assert_ne!(x.old_cost, INF);
            assert_eq!(g.cost(x.from, x.to), INF);
        }
    }
}
