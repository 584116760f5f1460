//! The octile heuristic of a [`Grid`] as the largest of 8 potentials ([`Potentials`]).
//!
//! For `b - a = (dx, dy)` the octile distance is `ORTHO |dx| + (DIAG - ORTHO) |dy|` when
//! `|dx| >= |dy|` and `(DIAG - ORTHO) |dx| + ORTHO |dy|` otherwise: a linear function of
//! `(x, y)` on each of 8 sectors (the signs of `dx`, `dy` and which is larger). Facet `i`
//! has bit 0 set for `dx < 0`, bit 1 for `dy < 0` and bit 2 for `|dy| > |dx|`; its potential
//! is `A X + B Y` with `X = x` or `W - 1 - x` (bit 0), `Y = y` or `H - 1 - y` (bit 1) and
//! `(A, B) = (ORTHO, DIAG - ORTHO)` or swapped (bit 2), so every potential is non-negative.
//!
//! ```
//! use planner::graph::{Graph, Potentials};
//! use planner::grid::Grid;
//!
//! let grid = Grid::with_size(8, 8, 1.0).unwrap();
//! let (a, b) = (grid.index(6, 1), grid.index(2, 4));
//! let i = grid.facet(a, b);
//! assert_eq!(grid.potential(i, b) - grid.potential(i, a), grid.heuristic(a, b));
//! ```

use crate::cost::{Cost, DIAG, ORTHO};
use crate::graph::{NodeId, Potentials};
use crate::grid::Grid;

impl Potentials for Grid {
    fn facet_count(&self) -> usize {
        8
    }

    #[inline]
    fn facet(&self, a: NodeId, b: NodeId) -> usize {
        let ((ax, ay), (bx, by)) = (self.cell(a), self.cell(b));
        usize::from(bx < ax)
            | usize::from(by < ay) << 1
            | usize::from(by.abs_diff(ay) > bx.abs_diff(ax)) << 2
    }

    #[inline]
    fn potential(&self, i: usize, s: NodeId) -> Cost {
        let (x, y) = self.cell(s);
        let x = if i & 1 == 0 {
            x
        } else {
            self.width().saturating_sub(1 + x)
        };
        let y = if i & 2 == 0 {
            y
        } else {
            self.height().saturating_sub(1 + y)
        };
        let (a, b) = if i & 4 == 0 {
            (ORTHO, DIAG - ORTHO)
        } else {
            (DIAG - ORTHO, ORTHO)
        };
        a * Cost::from(x) + b * Cost::from(y)
    }

    fn potential_bound(&self) -> Cost {
        ORTHO * (Cost::from(self.width()) + Cost::from(self.height()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Graph;

    /// The law of [`Potentials`], exhaustively on every pair of cells of a 9 x 7 grid.
    #[test]
    fn octile_is_the_largest_potential_difference() {
        let grid = Grid::with_size(9, 7, 1.0).unwrap();
        let n = grid.num_nodes() as NodeId;
        for a in 0..n {
            for b in 0..n {
                let h = grid.heuristic(a, b);
                let f = grid.facet(a, b);
                assert!(f < grid.facet_count());
                let diff = |i: usize| grid.potential(i, b) as i128 - grid.potential(i, a) as i128;
                assert_eq!(
                    diff(f),
                    h as i128,
                    "facet {f} for {:?} -> {:?}",
                    grid.cell(a),
                    grid.cell(b)
                );
                for i in 0..grid.facet_count() {
                    assert!(diff(i) <= h as i128);
                    assert!(grid.potential(i, a) <= grid.potential_bound());
                }
            }
        }
    }
}
