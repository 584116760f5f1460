//! A* from scratch on the same [`Graph`] and costs as D* Lite: the baseline and test oracle.
//!
//! Forward search from start to goal with a binary heap and lazy deletion; ties on `f`
//! go to the larger `g` (the vertex nearer the goal; [`TieBreak::LargerG`], the default),
//! or to the smaller `g` ([`TieBreak::SmallerG`], the convention of the paper's D* Lite
//! keys, which expands every cell of an open region that lies on some optimal path), then
//! to the smaller id. Buffers are kept between searches and reset lazily with a generation
//! stamp, so a search costs time proportional to what it touches, not to the grid size.
//!
//! ```
//! use planner::astar::AStar;
//! use planner::cost::{DIAG, ORTHO};
//! use planner::grid::Grid;
//!
//! let grid = Grid::with_size(4, 4, 1.0).unwrap();
//! let mut astar = AStar::new();
//! let path = astar.search(&grid, grid.index(0, 0), grid.index(3, 1)).unwrap();
//! assert_eq!(path.cost, 2 * ORTHO + DIAG);
//! ```

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::cost::{add, Cost, INF};
use crate::dstar::SearchPath;
use crate::graph::{Graph, NodeId};

/// How A* orders vertices with equal `f`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TieBreak {
    /// Larger `g` first (deepest first): few expansions on open grids.
    #[default]
    LargerG,
    /// Smaller `g` first, as the second key component of the paper's D* Lite.
    SmallerG,
}

/// Reusable A* search buffers.
#[derive(Debug, Clone, Default)]
pub struct AStar {
    tie: TieBreak,
    g: Vec<Cost>,
    parent: Vec<NodeId>,
    /// Generation in which `g`/`parent` were last written; bit 31 marks "closed".
    stamp: Vec<u32>,
    generation: u32,
    open: BinaryHeap<(Reverse<Cost>, Cost, Reverse<NodeId>)>,
    expansions: u64,
}

const CLOSED: u32 = 1 << 31;

/// Second heap component for a `g` (the heap pops the largest); its own inverse.
#[inline]
fn tie_key(tie: TieBreak, g: Cost) -> Cost {
    match tie {
        TieBreak::LargerG => g,
        TieBreak::SmallerG => INF - g,
    }
}

impl AStar {
    /// Empty buffers; they grow to the graph size on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// A* with the given tie-breaking.
    pub fn with_tie_break(tie: TieBreak) -> Self {
        Self {
            tie,
            ..Self::default()
        }
    }

    /// Vertices expanded by the last search.
    pub fn expansions(&self) -> u64 {
        self.expansions
    }

    fn reset<G: Graph>(&mut self, graph: &G) {
        let n = graph.num_nodes();
        if self.g.len() != n {
            self.g = vec![0; n]; // gated by `stamp`, so zeroed memory will do
            self.parent = vec![0; n];
            self.stamp = vec![0; n];
            self.generation = 0;
        }
        self.generation += 1;
        if self.generation >= CLOSED {
            self.stamp.fill(0);
            self.generation = 1;
        }
        self.open.clear();
        self.expansions = 0;
    }

    #[inline]
    fn g_of(&self, s: NodeId) -> Cost {
        let i = s as usize;
        match self.stamp.get(i) {
            Some(&st) if st & !CLOSED == self.generation => self.g.get(i).copied().unwrap_or(INF),
            _ => INF,
        }
    }

    /// Shortest path from `start` to `goal`, `None` if there is none (or an id is out of range).
    pub fn search<G: Graph>(
        &mut self,
        graph: &G,
        start: NodeId,
        goal: NodeId,
    ) -> Option<SearchPath> {
        self.reset(graph);
        let n = graph.num_nodes();
        if start as usize >= n || goal as usize >= n {
            return None;
        }
        let gen = self.generation;
        let tie = self.tie;
        self.g[start as usize] = 0;
        self.stamp[start as usize] = gen;
        self.open.push((
            Reverse(graph.heuristic(start, goal)),
            tie_key(tie, 0),
            Reverse(start),
        ));
        while let Some((_, key, Reverse(u))) = self.open.pop() {
            let g_u = tie_key(tie, key); // the transform is its own inverse
            let ui = u as usize;
            if self.stamp[ui] & CLOSED != 0 || g_u != self.g[ui] {
                continue;
            }
            self.stamp[ui] |= CLOSED;
            self.expansions += 1;
            if u == goal {
                return Some(self.extract(start, goal, g_u));
            }
            graph.for_each_successor(u, |v, c| {
                let vi = v as usize;
                let st = self.stamp[vi];
                if st & CLOSED != 0 && st & !CLOSED == gen {
                    return;
                }
                let cand = add(g_u, c);
                let old = if st == gen { self.g[vi] } else { INF };
                if cand < old {
                    self.g[vi] = cand;
                    self.parent[vi] = u;
                    self.stamp[vi] = gen;
                    let f = add(cand, graph.heuristic(v, goal));
                    let tk = tie_key(tie, cand);
                    self.open.push((Reverse(f), tk, Reverse(v)));
                }
            });
        }
        None
    }

    fn extract(&self, start: NodeId, goal: NodeId, cost: Cost) -> SearchPath {
        let mut nodes = vec![goal];
        let mut cur = goal;
        while cur != start {
            cur = self.parent[cur as usize];
            nodes.push(cur);
        }
        nodes.reverse();
        SearchPath { nodes, cost }
    }

    /// `g` of a vertex in the last search (INF if not reached).
    pub fn g(&self, s: NodeId) -> Cost {
        self.g_of(s)
    }
}
