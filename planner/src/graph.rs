//! The graph interface the search algorithms run on.

use crate::cost::Cost;

/// A dense vertex index in `0..Graph::num_nodes()`.
pub type NodeId = u32;

/// A directed graph with non-negative integer edge costs and a consistent heuristic.
///
/// Only finite-cost edges are enumerated; an edge that is absent has cost
/// [`INF`](crate::cost::INF). Both algorithms in this crate rely on these rules:
///
/// - `cost(u, v)` equals the cost passed to the callback of `for_each_successor(u, ..)` for
///   `v`, and `INF` when `v` is not enumerated;
/// - `for_each_predecessor(v, ..)` enumerates exactly the `u` with a finite `cost(u, v)`;
/// - `heuristic(a, b) <= cost(a, x) + heuristic(x, b)` (consistency) and `heuristic(a, a) == 0`;
/// - the enumeration order is deterministic (it decides ties).
pub trait Graph {
    /// Number of vertices; ids are `0..num_nodes()`.
    fn num_nodes(&self) -> usize;

    /// Calls `f(v, cost)` for every edge `u -> v` of finite cost.
    fn for_each_successor<F: FnMut(NodeId, Cost)>(&self, u: NodeId, f: F);

    /// Calls `f(u, cost)` for every edge `u -> v` of finite cost.
    fn for_each_predecessor<F: FnMut(NodeId, Cost)>(&self, v: NodeId, f: F);

    /// Cost of the edge `u -> v`, [`INF`](crate::cost::INF) if there is none.
    fn cost(&self, u: NodeId, v: NodeId) -> Cost;

    /// A consistent lower bound on the cost from `a` to `b`.
    fn heuristic(&self, a: NodeId, b: NodeId) -> Cost;
}

/// A directed edge whose cost changed; `old_cost` is its cost before the change
/// (the graph already holds the new one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct EdgeChange {
    /// The vertex the edge leaves.
    pub from: NodeId,
    /// The vertex the edge enters.
    pub to: NodeId,
    /// Cost before the change; [`INF`](crate::cost::INF) if the edge did not exist.
    pub old_cost: Cost,
}

/// A heuristic that is the largest of a few *potentials*, one per facet of its unit ball:
/// `heuristic(a, b) == max over i of potential(i, b) - potential(i, a)`, attained at
/// `i = facet(a, b)`. Polyhedral distances have this form (octile: 8 facets; Manhattan: 4;
/// no heuristic: 1 facet with potential 0).
///
/// D* Lite uses it to keep its queue keys exact while the robot moves: within one facet
/// `h(s_start, s)` changes by the same amount for every vertex (see [`crate::dstar`],
/// "Queue").
pub trait Potentials: Graph {
    /// Number of facets, `1..=8`.
    fn facet_count(&self) -> usize;

    /// The facet attaining `heuristic(a, b)`, in `0..facet_count()`.
    fn facet(&self, a: NodeId, b: NodeId) -> usize;

    /// Potential `i` of vertex `s`, in `0..=potential_bound()`.
    fn potential(&self, i: usize, s: NodeId) -> Cost;

    /// An upper bound of every potential.
    fn potential_bound(&self) -> Cost;
}
