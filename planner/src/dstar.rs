//! D* Lite (Koenig & Likhachev, "D* Lite", AAAI 2002, optimized version of Fig. 4).
//!
//! D* Lite searches backwards from the goal, so after the graph changes it repairs only
//! the part of the previous search that the change affects. The caller drives the robot:
//!
//! 1. [`DStarLite::new`] then [`DStarLite::compute_shortest_path`] for the first plan;
//! 2. whenever the robot moves, [`DStarLite::set_start`];
//! 3. whenever edge costs change, change the graph, then pass the changed directed edges
//!    with their *old* costs to [`DStarLite::update_edges`] (it adds `h(s_last, s_start)`
//!    to `km` once per batch, before any vertex update), then call `compute_shortest_path`
//!    again (it also syncs `km` if the robot moved, so it may be called after any move);
//! 4. [`DStarLite::path`] extracts the path by greedy descent on `c + g`.
//!
//! Costs are exact integers, so key ties are decided soundly.
//!
//! # Keys
//!
//! The key of an inconsistent vertex `s` is `[k1, rank]` with
//! `k1 = min(g(s), rhs(s)) + h(s_last, s) + km` and `rank = 0` if `s` is underconsistent
//! (`g < rhs`), `1` if it is overconsistent, packed into one `u64` as `2 k1 + rank` (exact
//! while `k1 < 2^63`; grid keys stay below `2^48`). `ComputeShortestPath` runs while the
//! smallest key is below `[k1(s_start), 1]` or `rhs(s_start) > g(s_start)`.
//!
//! The paper's second component is `min(g, rhs)` instead of the rank. The rank is enough
//! for the paper's guarantees (a popped overconsistent vertex gets its true distance; at
//! termination `rhs(s_start)` and the `g` along the greedy descent are exact):
//!
//! - if a popped overconsistent `u` had `rhs(u) > g*(u)`, its optimal path would hold an
//!   inconsistent vertex with a *strictly* smaller `k1` (consistency of `h`), so ties play
//!   no part;
//! - if it had `rhs(u) < g*(u)`, following the `rhs`-argmins from `u` (each with `g < g*`)
//!   ends at an underconsistent vertex `x` with `k1(x) <= k1(u)`: popped first because
//!   underconsistent vertices come first on equal `k1`. The same two arguments, with the
//!   start in place of `u`, give the termination rule.
//!
//! The rank orders fewer ties than `min(g, rhs)` (which expands, at equal `k1`, every
//! overconsistent vertex nearer the goal first, like A* breaking ties towards smaller `g`),
//! and the queue never reads vertex state to compare keys. `h` is measured from `s_last`,
//! the start when `km` was last updated: `h(s_last, .)` is consistent, and equal to
//! `h(s_start, .)` once `km` is synced.
//!
//! ```
//! use planner::dstar::DStarLite;
//! use planner::grid::Grid;
//!
//! // A 5 x 3 grid with a wall in column 2, open at the top row.
//! let mut grid = Grid::with_size(5, 3, 1.0).unwrap();
//! for y in 0..2 {
//!     grid.set_wall(grid.index(2, y), true);
//! }
//! grid.take_changes();
//! let (start, goal) = (grid.index(0, 0), grid.index(4, 0));
//! let mut dstar = DStarLite::new(&grid, start, goal);
//! dstar.compute_shortest_path(&grid);
//! let path = dstar.path(&grid).unwrap().unwrap();
//! assert_eq!(path.nodes.first(), Some(&start));
//! assert_eq!(path.nodes.last(), Some(&goal));
//!
//! // Close the gap: no path any more.
//! grid.set_wall(grid.index(2, 2), true);
//! let cells = grid.take_changes();
//! let changes = grid.edge_changes(&cells);
//! dstar.update_edges(&grid, &changes);
//! dstar.compute_shortest_path(&grid);
//! assert!(dstar.path(&grid).unwrap().is_none());
//! ```

use crate::cost::{add, Cost, INF};
use crate::graph::{EdgeChange, Graph, NodeId};
use crate::heap::KeyHeap;
use crate::{Error, Result};

/// A path found by a search: the vertices from start to goal and the sum of edge costs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SearchPath {
    pub nodes: Vec<NodeId>,
    pub cost: Cost,
}

/// D* Lite planner state for one goal. Per vertex: `g` and `rhs` (`u64` each) and a heap
/// position (`u32`); the queue adds 12 bytes (packed key and vertex) per queued vertex.
#[derive(Debug, Clone)]
pub struct DStarLite {
    /// `[!g, !rhs]` per vertex, interleaved for locality. Values are stored complemented
    /// so that INF is 0 and a fresh array is zeroed memory (allocated lazily by the OS).
    gr: Vec<[Cost; 2]>,
    heap: KeyHeap,
    start: NodeId,
    goal: NodeId,
    last: NodeId,
    km: Cost,
    expansions_total: u64,
    rekeys_total: u64,
}

impl DStarLite {
    /// Initializes a search from `start` to `goal` (Initialize() of the paper). Ids outside
    /// the graph are accepted but never found; callers should validate them.
    pub fn new<G: Graph>(graph: &G, start: NodeId, goal: NodeId) -> Self {
        let n = graph.num_nodes();
        let mut s = Self {
            gr: vec![[0, 0]; n],
            heap: KeyHeap::new(n),
            start,
            goal,
            last: start,
            km: 0,
            expansions_total: 0,
            rekeys_total: 0,
        };
        s.init_goal(graph);
        s
    }

    fn init_goal<G: Graph>(&mut self, graph: &G) {
        if let Some(v) = self.gr.get_mut(self.goal as usize) {
            v[1] = !0;
            let h = graph.heuristic(self.last, self.goal);
            self.heap.upsert(self.goal, pack(add(h, self.km), true));
        }
    }

    /// Changes the goal: all search state is reset (Initialize() again), keeping the
    /// allocations. The next `compute_shortest_path` searches from scratch.
    pub fn set_goal<G: Graph>(&mut self, graph: &G, goal: NodeId) {
        if self.gr.len() != graph.num_nodes() {
            *self = Self::new(graph, self.start, goal);
            return;
        }
        self.gr.fill([0, 0]);
        self.heap.clear();
        self.goal = goal;
        self.km = 0;
        self.last = self.start;
        self.init_goal(graph);
    }

    /// Moves the robot to `start`. `km` is updated by the next `update_edges`.
    pub fn set_start(&mut self, start: NodeId) {
        self.start = start;
    }

    /// The current start vertex.
    pub fn start(&self) -> NodeId {
        self.start
    }

    /// The goal vertex.
    pub fn goal(&self) -> NodeId {
        self.goal
    }

    /// The key modifier `km` (sum of heuristic distances moved between change batches).
    pub fn km(&self) -> Cost {
        self.km
    }

    /// `g` of a vertex (INF if unknown).
    #[inline]
    pub fn g(&self, s: NodeId) -> Cost {
        self.gr.get(s as usize).map_or(INF, |v| !v[0])
    }

    /// `rhs` of a vertex (INF if unknown).
    #[inline]
    pub fn rhs(&self, s: NodeId) -> Cost {
        self.gr.get(s as usize).map_or(INF, |v| !v[1])
    }

    /// `[g, rhs]` of a vertex.
    #[inline]
    fn g_rhs(&self, s: NodeId) -> [Cost; 2] {
        self.gr
            .get(s as usize)
            .map_or([INF, INF], |v| [!v[0], !v[1]])
    }

    /// Cost of a shortest path from the start after `compute_shortest_path` (INF: none).
    pub fn cost_to_goal(&self) -> Cost {
        self.rhs(self.start)
    }

    /// Vertices expanded since this planner was created.
    pub fn expansions_total(&self) -> u64 {
        self.expansions_total
    }

    /// Queue entries re-keyed (popped with a stale key and re-inserted) since creation.
    pub fn rekeys_total(&self) -> u64 {
        self.rekeys_total
    }

    /// Number of vertices in the queue.
    pub fn queue_len(&self) -> usize {
        self.heap.len()
    }

    /// Planner state per vertex, bytes (`g`, `rhs`, heap position), excluding the queue.
    pub const STATE_BYTES_PER_NODE: usize =
        std::mem::size_of::<[Cost; 2]>() + std::mem::size_of::<u32>();

    /// Worst-case planner bytes per vertex: state plus one queue entry for every vertex.
    pub const MAX_BYTES_PER_NODE: usize = Self::STATE_BYTES_PER_NODE + KeyHeap::ENTRY_BYTES;

    /// Bytes currently allocated for planner state (arrays plus queue).
    pub fn allocated_bytes(&self) -> usize {
        self.gr.capacity() * std::mem::size_of::<[Cost; 2]>() + self.heap.allocated_bytes()
    }

    /// The packed key of an inconsistent vertex with the given `g` and `rhs`.
    #[inline]
    fn key<G: Graph>(&self, graph: &G, s: NodeId, g: Cost, rhs: Cost) -> u64 {
        let k1 = add(add(g.min(rhs), graph.heuristic(self.last, s)), self.km);
        pack(k1, g > rhs)
    }

    /// UpdateVertex(u) of Fig. 4. Must be called right after any change of `g(u)` or `rhs(u)`.
    #[inline]
    fn update_vertex<G: Graph>(&mut self, graph: &G, u: NodeId) {
        if u as usize >= self.gr.len() {
            return;
        }
        let [g, rhs] = self.g_rhs(u);
        if g != rhs {
            let k = self.key(graph, u, g, rhs);
            self.heap.upsert(u, k);
        } else {
            self.heap.remove(u);
        }
    }

    /// `min over s' in Succ(u) of c(u, s') + g(s')`.
    #[inline]
    fn best_successor_value<G: Graph>(&self, graph: &G, u: NodeId) -> Cost {
        let mut best = INF;
        graph.for_each_successor(u, |v, c| {
            let val = add(c, self.g(v));
            if val < best {
                best = val;
            }
        });
        best
    }

    #[inline]
    fn set_rhs(&mut self, s: NodeId, v: Cost) {
        if let Some(e) = self.gr.get_mut(s as usize) {
            e[1] = !v;
        }
    }

    #[inline]
    fn set_g(&mut self, s: NodeId, v: Cost) {
        if let Some(e) = self.gr.get_mut(s as usize) {
            e[0] = !v;
        }
    }

    /// `km += h(s_last, s_start); s_last = s_start` if the robot moved since the last time.
    /// Queued keys stay lower bounds of the true keys because `h` obeys the triangle
    /// inequality.
    fn sync_start<G: Graph>(&mut self, graph: &G) {
        if self.last != self.start {
            self.km = add(self.km, graph.heuristic(self.last, self.start));
            self.last = self.start;
        }
    }

    /// ComputeShortestPath() of Fig. 4. Returns the number of vertices expanded.
    ///
    /// If the robot moved since the last batch of changes, `km` is updated first, so this
    /// may be called after any move (the paper calls it only after changes).
    pub fn compute_shortest_path<G: Graph>(&mut self, graph: &G) -> u64 {
        self.sync_start(graph);
        let h_start = graph.heuristic(self.last, self.start);
        let mut expanded = 0u64;
        while let Some((u, key_old)) = self.heap.top() {
            let [g_start, rhs_start] = self.g_rhs(self.start);
            let k_start = pack(add(add(g_start.min(rhs_start), h_start), self.km), true);
            if key_old >= k_start && rhs_start <= g_start {
                break;
            }
            let [g_u, rhs_u] = self.g_rhs(u);
            let key_new = self.key(graph, u, g_u, rhs_u);
            debug_assert!(key_old <= key_new, "queued key above the true key");
            if key_old < key_new {
                // Stale since km grew: re-insert with the current key.
                self.rekeys_total += 1;
                self.heap.increase_top(key_new);
                continue;
            }
            expanded += 1;
            if g_u > rhs_u {
                // Overconsistent: removed before `g` changes.
                self.heap.remove(u);
                self.set_g(u, rhs_u);
                graph.for_each_predecessor(u, |s, c| {
                    let cand = add(c, rhs_u);
                    if s != self.goal && cand < self.rhs(s) {
                        self.set_rhs(s, cand);
                        self.update_vertex(graph, s);
                    }
                });
            } else {
                // Underconsistent.
                self.set_g(u, INF);
                self.update_vertex(graph, u);
                graph.for_each_predecessor(u, |s, c| {
                    let rhs_s = self.rhs(s);
                    if s != self.goal && rhs_s == add(c, g_u) {
                        let v = self.best_successor_value(graph, s);
                        if v != rhs_s {
                            self.set_rhs(s, v);
                            self.update_vertex(graph, s);
                        }
                    }
                });
            }
        }
        self.expansions_total += expanded;
        expanded
    }

    /// Applies a batch of changed directed edges (the graph already holds the new costs).
    /// Adds `h(s_last, s_start)` to `km` once, then updates `rhs` of each edge's source as
    /// in Fig. 4. Both directions of an undirected edge must be listed. A vertex left with
    /// no edge in or out (a newly blocked cell) gets `g = rhs = INF` at once instead of
    /// being queued and expanded: no `rhs` reads its `g` any more.
    pub fn update_edges<G: Graph>(&mut self, graph: &G, changes: &[EdgeChange]) {
        if changes.is_empty() {
            return;
        }
        self.sync_start(graph);
        let mut unreachable = Vec::new();
        for ch in changes {
            let (u, v, c_old) = (ch.from, ch.to, ch.old_cost);
            let c_new = graph.cost(u, v);
            if c_new == c_old || u == self.goal {
                continue;
            }
            let rhs_u = self.rhs(u);
            if c_old > c_new {
                let cand = add(c_new, self.g(v));
                if cand < rhs_u {
                    self.set_rhs(u, cand);
                    self.update_vertex(graph, u);
                }
            } else if rhs_u == add(c_old, self.g(v)) {
                let best = self.best_successor_value(graph, u);
                if best != rhs_u {
                    self.set_rhs(u, best);
                    self.update_vertex(graph, u);
                    if best == INF {
                        unreachable.push(u);
                    }
                }
            }
        }
        // A vertex that no edge enters (a newly blocked cell) is read by no `rhs`, so it is
        // made consistent at once instead of being expanded. Done after the loop: the
        // checks above read the old `g` of each edge's head.
        for u in unreachable {
            if u != self.start && self.rhs(u) == INF && !has_predecessor(graph, u) {
                self.set_g(u, INF);
                self.heap.remove(u);
            }
        }
    }

    /// The successor of `s` minimizing `c(s, s') + g(s')` (first enumerated on ties), the
    /// robot's next cell in the paper's main loop. `None` if every successor has infinite
    /// value.
    pub fn next_step<G: Graph>(&self, graph: &G, s: NodeId) -> Option<NodeId> {
        let mut best: Option<(Cost, NodeId)> = None;
        graph.for_each_successor(s, |v, c| {
            let val = add(c, self.g(v));
            if val != INF && best.is_none_or(|b| val < b.0) {
                best = Some((val, v));
            }
        });
        best.map(|b| b.1)
    }

    /// Extracts the path from the start by greedy descent on `c(s, s') + g(s')`; ties go to
    /// the successor enumerated first. `Ok(None)` when there is no path. Call after
    /// `compute_shortest_path`. Errors only if the search state is inconsistent.
    pub fn path<G: Graph>(&self, graph: &G) -> Result<Option<SearchPath>> {
        if self.cost_to_goal() == INF {
            return Ok(None);
        }
        let mut nodes = vec![self.start];
        let mut cost: Cost = 0;
        let mut cur = self.start;
        let limit = graph.num_nodes();
        while cur != self.goal {
            let mut best: Option<(Cost, NodeId, Cost)> = None;
            graph.for_each_successor(cur, |v, c| {
                let val = add(c, self.g(v));
                if best.is_none_or(|b| val < b.0) {
                    best = Some((val, v, c));
                }
            });
            match best {
                Some((val, v, c)) if val != INF => {
                    cost = add(cost, c);
                    nodes.push(v);
                    cur = v;
                }
                _ => return Err(Error::Inconsistent("path descent reached a dead end")),
            }
            if nodes.len() > limit {
                return Err(Error::Inconsistent("path descent did not reach the goal"));
            }
        }
        Ok(Some(SearchPath { nodes, cost }))
    }
}

/// Packs `[k1, rank]` (rank 1 = overconsistent) into one integer, `2 k1 + rank`;
/// `k1 >= 2^63` saturates.
#[inline]
fn pack(k1: Cost, over: bool) -> u64 {
    (k1.min(u64::MAX >> 1) << 1) | u64::from(over)
}

/// Whether some edge enters `u`.
fn has_predecessor<G: Graph>(graph: &G, u: NodeId) -> bool {
    let mut any = false;
    graph.for_each_predecessor(u, |_, _| any = true);
    any
}
