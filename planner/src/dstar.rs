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
//! The key of an inconsistent vertex `s` is `[k1, rank, near]` with
//! `k1 = min(g(s), rhs(s)) + h(s_last, s) + km`, `rank = 0` if `s` is underconsistent
//! (`g < rhs`) and `1` if it is overconsistent, and `near` = `h(s_last, s)` rounded down to
//! 15 bits, packed into one `u64` as `(k1 + bias) << 16 | rank << 15 | near` (`bias` keeps the
//! queue's per-facet offsets non-negative; exact while `k1 + bias < 2^48`, which holds for
//! grids of up to `2^26` cells and `km < 2^46`; `km` beyond that restarts the search, and a key
//! that would not fit makes [`DStarLite::path`] an error instead of a wrong answer).
//! `ComputeShortestPath` runs while the smallest key is below `[k1(s_start), 1, 0]` or
//! `rhs(s_start) > g(s_start)`.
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
//! Any order among keys equal in `[k1, rank]` is therefore sound; `near` picks the vertex
//! nearest the robot (largest `g`), as A* breaking ties towards larger `g` does, so the
//! search reaches the start without expanding the whole set of equal-cost cells.
//!
//! # Queue
//!
//! The heuristic is the largest of a few potentials ([`Potentials`]: 8 for the octile
//! distance), so on facet `i`, `h(s_last, s) = p_i(s) - p_i(s_last)` moves by the same
//! amount for every vertex when the robot moves. The queue ([`KeyHeap`]) keeps one heap per
//! facet, each entry in the heap of the facet that attained its `h` when it was keyed, and
//! stores `min(g, rhs) + p_i(s)`; adding the heap's offset `km + bias - p_i(s_last)` gives
//! the key. That sum is exact while the facet stays the largest and a lower bound of the
//! key otherwise (the paper's stale keys after `km` grew), so a popped entry whose true key
//! is larger is re-keyed into the heap of its new facet, as in Fig. 4. Storing one snapshot
//! of the key instead (`km` and `s_last` of the time it was queued) makes it stale after
//! every move off the direction of a vertex, and in the navigation benchmark a replan then
//! re-keys about 2.5 entries per expansion; per facet, only vertices whose sector changed
//! are re-keyed.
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
use crate::graph::{EdgeChange, Graph, NodeId, Potentials};
use crate::heap::{KeyHeap, MAX_HEAPS};
use crate::{Error, Result};

/// A path found by a search: the vertices from start to goal and the sum of edge costs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SearchPath {
    /// Vertices from start to goal, both included (one vertex when they are the same).
    pub nodes: Vec<NodeId>,
    /// Sum of the edge costs along `nodes` (on a grid, fixed point:
    /// [`ORTHO`](crate::cost::ORTHO) per orthogonal step).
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
    /// Per facet: `km + bias - p_i(s_last)`, added to the stored keys of its heap.
    offsets: [Cost; MAX_HEAPS],
    /// Per facet: `p_i(s_last)`.
    last_potential: [Cost; MAX_HEAPS],
    /// The graph's potential bound: keeps offsets non-negative.
    bias: Cost,
    /// `near = h >> near_shift` fits 15 bits.
    near_shift: u32,
    start: NodeId,
    goal: NodeId,
    last: NodeId,
    km: Cost,
    /// `km` above this restarts the search (keeps keys below 2^48).
    km_limit: Cost,
    /// A key did not fit its 48 bits: the order may be wrong, `path` reports it.
    key_overflow: bool,
    expansions_total: u64,
    rekeys_total: u64,
}

/// Keys are exact below this (48 bits above the rank and `near`).
const KEY_LIMIT: Cost = 1 << 48;

/// Default `km_limit`.
const KM_LIMIT: Cost = 1 << 46;

impl DStarLite {
    /// Initializes a search from `start` to `goal` (Initialize() of the paper). Ids outside
    /// the graph are accepted but never found; callers should validate them.
    pub fn new<G: Potentials>(graph: &G, start: NodeId, goal: NodeId) -> Self {
        let n = graph.num_nodes();
        let bias = graph.potential_bound();
        let mut s = Self {
            gr: vec![[0, 0]; n],
            heap: KeyHeap::new(n, graph.facet_count()),
            offsets: [0; MAX_HEAPS],
            last_potential: [0; MAX_HEAPS],
            bias,
            near_shift: (Cost::BITS - bias.leading_zeros()).saturating_sub(15),
            start,
            goal,
            last: start,
            km: 0,
            km_limit: KM_LIMIT,
            key_overflow: false,
            expansions_total: 0,
            rekeys_total: 0,
        };
        s.init(graph);
        s
    }

    /// Initialize() again for the current start and goal, keeping the allocations.
    fn restart<G: Potentials>(&mut self, graph: &G) {
        self.gr.fill([0, 0]);
        self.heap.clear();
        self.init(graph);
    }

    /// Initialize() on cleared state: `km = 0`, `s_last = s_start`, the goal queued.
    fn init<G: Potentials>(&mut self, graph: &G) {
        self.km = 0;
        self.last = self.start;
        // More facets than heaps would mix potentials: refuse to answer rather than guess.
        self.key_overflow = graph.facet_count() > MAX_HEAPS;
        self.refresh_offsets(graph);
        if self.goal as usize >= self.gr.len() {
            return;
        }
        self.set_rhs(self.goal, 0);
        self.update_vertex(graph, self.goal);
    }

    /// Changes the goal: all search state is reset (Initialize() again), keeping the
    /// allocations. The next `compute_shortest_path` searches from scratch.
    pub fn set_goal<G: Potentials>(&mut self, graph: &G, goal: NodeId) {
        if self.gr.len() != graph.num_nodes() {
            *self = Self::new(graph, self.start, goal);
            return;
        }
        self.goal = goal;
        self.restart(graph);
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

    /// Whether a key did not fit its 48 bits since the last (re)start, or the graph has
    /// more facets than the queue has heaps ([`MAX_HEAPS`]).
    pub fn key_overflow(&self) -> bool {
        self.key_overflow
    }

    /// For an inconsistent vertex with the given `g` and `rhs`: the facet of its heap, the
    /// key stored there and the packed key itself (see "Keys" and "Queue").
    #[inline]
    fn key<G: Potentials>(
        &mut self,
        graph: &G,
        s: NodeId,
        g: Cost,
        rhs: Cost,
    ) -> (usize, u64, u64) {
        let f = graph.facet(self.last, s).min(MAX_HEAPS - 1);
        let p = graph.potential(f, s);
        let h = p.saturating_sub(self.last_potential[f]);
        let low = (u64::from(g > rhs) << 15) | (h >> self.near_shift).min(0x7fff);
        let m = g.min(rhs);
        let mut k = add(add(add(m, h), self.km), self.bias);
        if k >= KEY_LIMIT {
            self.key_overflow = true;
            k = KEY_LIMIT - 1;
        }
        let stored = k.saturating_sub(self.offsets[f]);
        (f, (stored << 16) | low, (k << 16) | low)
    }

    /// The smallest queued key over all facets: `(vertex, its key)`.
    #[inline]
    fn top(&self) -> Option<(NodeId, u64)> {
        let mut best: Option<(NodeId, u64)> = None;
        for f in 0..self.heap.heap_count() {
            if let Some((u, stored)) = self.heap.top(f) {
                let k = stored.saturating_add(self.offsets[f].min(KEY_LIMIT - 1) << 16);
                if best.is_none_or(|b| k < b.1) {
                    best = Some((u, k));
                }
            }
        }
        best
    }

    /// UpdateVertex(u) of Fig. 4. Must be called right after any change of `g(u)` or `rhs(u)`.
    #[inline]
    fn update_vertex<G: Potentials>(&mut self, graph: &G, u: NodeId) {
        if u as usize >= self.gr.len() {
            return;
        }
        let [g, rhs] = self.g_rhs(u);
        if g != rhs {
            let (f, stored, _) = self.key(graph, u, g, rhs);
            self.heap.upsert(u, f, stored);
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
    /// inequality. Returns true if `km` passed its limit and the search restarted.
    fn sync_start<G: Potentials>(&mut self, graph: &G) -> bool {
        if self.last == self.start {
            return false;
        }
        self.km = add(self.km, graph.heuristic(self.last, self.start));
        self.last = self.start;
        if self.km > self.km_limit {
            self.restart(graph);
            return true;
        }
        self.refresh_offsets(graph);
        false
    }

    /// Recomputes the per-facet offsets for the current `km` and `s_last`.
    fn refresh_offsets<G: Potentials>(&mut self, graph: &G) {
        for f in 0..self.heap.heap_count() {
            let p = graph.potential(f, self.last);
            self.last_potential[f] = p;
            self.offsets[f] = add(self.km, self.bias).saturating_sub(p);
            if self.offsets[f] >= KEY_LIMIT {
                self.key_overflow = true;
            }
        }
    }

    /// ComputeShortestPath() of Fig. 4. Returns the number of vertices expanded.
    ///
    /// If the robot moved since the last batch of changes, `km` is updated first, so this
    /// may be called after any move (the paper calls it only after changes).
    pub fn compute_shortest_path<G: Potentials>(&mut self, graph: &G) -> u64 {
        self.sync_start(graph);
        let mut expanded = 0u64;
        while let Some((u, key_old)) = self.top() {
            let [g_start, rhs_start] = self.g_rhs(self.start);
            let m_start = g_start.min(rhs_start);
            if m_start != INF {
                // The start's key: rank 1, `near` 0 (h(s_last, s_start) = 0 after the sync).
                let k_start = add(add(m_start, self.km), self.bias).min(KEY_LIMIT - 1);
                if key_old >= (k_start << 16) | (1 << 15) && rhs_start <= g_start {
                    break;
                }
            }
            let [g_u, rhs_u] = self.g_rhs(u);
            let (f, stored, key_new) = self.key(graph, u, g_u, rhs_u);
            debug_assert!(
                self.key_overflow || key_old >> 15 <= key_new >> 15,
                "queued key above the true key"
            );
            if key_old >> 15 < key_new >> 15 && !self.key_overflow {
                // Stale: its facet changed since it was keyed. Re-insert with the true key.
                // (After an overflow keys are not exact: expanding in any order still ends.)
                self.rekeys_total += 1;
                self.heap.upsert(u, f, stored);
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
    pub fn update_edges<G: Potentials>(&mut self, graph: &G, changes: &[EdgeChange]) {
        if changes.is_empty() || self.sync_start(graph) {
            return;
        }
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
        if self.key_overflow {
            return Err(Error::Inconsistent("a queue key exceeded 48 bits"));
        }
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

/// Whether some edge enters `u`.
fn has_predecessor<G: Graph>(graph: &G, u: NodeId) -> bool {
    let mut any = false;
    graph.for_each_predecessor(u, |_, _| any = true);
    any
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    /// A line of `n` vertices joined by edges of cost `c`; `h` is exact (2 potentials).
    struct Line {
        n: u32,
        c: Cost,
        /// What `facet_count` claims (2 is the truth).
        facets: usize,
    }

    impl Graph for Line {
        fn num_nodes(&self) -> usize {
            self.n as usize
        }
        fn for_each_successor<F: FnMut(NodeId, Cost)>(&self, u: NodeId, mut f: F) {
            if u > 0 {
                f(u - 1, self.c);
            }
            if u + 1 < self.n {
                f(u + 1, self.c);
            }
        }
        fn for_each_predecessor<F: FnMut(NodeId, Cost)>(&self, v: NodeId, f: F) {
            self.for_each_successor(v, f);
        }
        fn cost(&self, u: NodeId, v: NodeId) -> Cost {
            if u.abs_diff(v) == 1 && u.max(v) < self.n {
                self.c
            } else {
                INF
            }
        }
        fn heuristic(&self, a: NodeId, b: NodeId) -> Cost {
            self.c * Cost::from(a.abs_diff(b))
        }
    }

    impl Potentials for Line {
        fn facet_count(&self) -> usize {
            self.facets
        }
        fn facet(&self, a: NodeId, b: NodeId) -> usize {
            usize::from(b < a)
        }
        fn potential(&self, i: usize, s: NodeId) -> Cost {
            self.c * Cost::from(if i == 0 { s } else { self.n - 1 - s })
        }
        fn potential_bound(&self) -> Cost {
            self.c * Cost::from(self.n)
        }
    }

    #[test]
    fn keys_that_do_not_fit_make_path_an_error() {
        let small = Line {
            n: 8,
            c: 1 << 20,
            facets: 2,
        };
        let mut d = DStarLite::new(&small, 0, 7);
        d.compute_shortest_path(&small);
        assert!(!d.key_overflow());
        assert_eq!(d.path(&small).unwrap().unwrap().cost, 7 << 20);

        let huge = Line {
            n: 8,
            c: 1 << 46,
            facets: 2,
        };
        let mut d = DStarLite::new(&huge, 0, 7);
        d.compute_shortest_path(&huge);
        assert!(d.key_overflow());
        assert!(matches!(d.path(&huge), Err(Error::Inconsistent(_))));

        // More facets than the queue has heaps: an error too, also after a new goal.
        let many = Line {
            n: 8,
            c: 1 << 20,
            facets: MAX_HEAPS + 1,
        };
        let mut d = DStarLite::new(&many, 0, 7);
        d.compute_shortest_path(&many);
        assert!(d.path(&many).is_err());
        d.set_goal(&many, 6);
        d.compute_shortest_path(&many);
        assert!(d.path(&many).is_err());
    }

    /// Past `km_limit` the search restarts from the robot's cell (km back to 0) and its
    /// answers stay exact.
    #[test]
    fn km_past_its_limit_restarts_the_search() {
        let mut grid = Grid::with_size(20, 20, 1.0).unwrap();
        let goal = grid.index(19, 19);
        let mut d = DStarLite::new(&grid, grid.index(0, 0), goal);
        d.km_limit = 3 * crate::cost::DIAG;
        d.compute_shortest_path(&grid);
        let mut restarts = 0;
        for i in 1..10u32 {
            let here = grid.index(i, i);
            d.set_start(here);
            grid.set_wall(grid.index(i + 2, i + 1), true);
            let cells = grid.take_changes();
            let km_before = d.km();
            d.update_edges(&grid, &grid.edge_changes(&cells));
            if d.km() < km_before {
                restarts += 1;
                assert_eq!(d.km(), 0);
            }
            d.compute_shortest_path(&grid);
            let want = crate::astar::AStar::new()
                .search(&grid, here, goal)
                .unwrap()
                .cost;
            assert_eq!(d.cost_to_goal(), want, "step {i}");
            assert!(d.km() <= d.km_limit);
        }
        assert!(restarts >= 2, "{restarts} restarts");
    }
}
