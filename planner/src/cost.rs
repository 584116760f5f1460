//! Exact fixed-point path costs and the octile heuristic.
//!
//! Costs are integers so that every comparison between keys is exact: one orthogonal
//! step costs [`ORTHO`] units and one diagonal step costs [`DIAG`] = round(sqrt(2) * ORTHO).
//! With floating-point costs two keys that are equal in exact arithmetic can differ by an
//! ulp, which breaks the tie-break D* Lite relies on (see `docs/planner.md`).
//!
//! The octile heuristic [`octile`] uses the same integers: it is the exact cost of a
//! shortest path in the obstacle-free 8-connected grid, so it is admissible and consistent
//! for any grid that only removes edges from that graph (blocked cells, no corner cutting).

/// A path cost in fixed-point units ([`ORTHO`] units per cell edge).
pub type Cost = u64;

/// Cost of an orthogonal step (one cell).
pub const ORTHO: Cost = 1_000_000;

/// Cost of a diagonal step: round(sqrt(2) * 1e6) = 1_414_214.
pub const DIAG: Cost = 1_414_214;

/// The "no path" cost. Sums saturate at this value.
pub const INF: Cost = Cost::MAX;

/// Saturating cost addition: anything plus [`INF`] is [`INF`].
#[inline]
pub fn add(a: Cost, b: Cost) -> Cost {
    a.saturating_add(b)
}

/// Octile distance between two cells given as (column, row), in cost units.
///
/// ```
/// use planner::cost::{octile, DIAG, ORTHO};
/// assert_eq!(octile((0, 0), (3, 1)), 2 * ORTHO + DIAG);
/// assert_eq!(octile((5, 5), (5, 5)), 0);
/// ```
#[inline]
pub fn octile(a: (u32, u32), b: (u32, u32)) -> Cost {
    let dx = Cost::from(a.0.abs_diff(b.0));
    let dy = Cost::from(a.1.abs_diff(b.1));
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    DIAG * lo + ORTHO * (hi - lo)
}

/// Length in cells of a path made of `ortho` orthogonal and `diag` diagonal steps,
/// in exact floating point (not the rounded fixed-point cost).
#[inline]
pub fn steps_length(ortho: u64, diag: u64) -> f64 {
    ortho as f64 + diag as f64 * std::f64::consts::SQRT_2
}

/// Converts a fixed-point cost to cells (approximate: uses the rounded diagonal).
#[inline]
pub fn to_cells(c: Cost) -> f64 {
    c as f64 / ORTHO as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diag_is_rounded_sqrt2() {
        let exact = std::f64::consts::SQRT_2 * ORTHO as f64;
        assert_eq!(DIAG, exact.round() as Cost);
        const { assert!(DIAG > ORTHO && DIAG < 2 * ORTHO) };
    }

    /// Consistency with rounding: h(a, goal) <= c(a, b) + h(b, goal) for every neighbour b
    /// of a and every goal in a window, checked exhaustively.
    #[test]
    fn octile_is_consistent_exhaustively() {
        for gx in 0..12u32 {
            for gy in 0..12u32 {
                for ax in 1..11u32 {
                    for ay in 1..11u32 {
                        for (dx, dy) in [
                            (-1i64, -1i64),
                            (-1, 0),
                            (-1, 1),
                            (0, -1),
                            (0, 1),
                            (1, -1),
                            (1, 0),
                            (1, 1),
                        ] {
                            let bx = (ax as i64 + dx) as u32;
                            let by = (ay as i64 + dy) as u32;
                            let c = if dx != 0 && dy != 0 { DIAG } else { ORTHO };
                            let ha = octile((ax, ay), (gx, gy));
                            let hb = octile((bx, by), (gx, gy));
                            assert!(
                                ha <= c + hb,
                                "inconsistent at a=({ax},{ay}) b=({bx},{by}) g=({gx},{gy})"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn add_saturates() {
        assert_eq!(add(INF, 5), INF);
        assert_eq!(add(INF - 1, 5), INF);
        assert_eq!(add(2, 3), 5);
    }
}
