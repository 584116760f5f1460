//! The velocity closest to a desired one that satisfies a set of half-plane constraints
//! `n · v <= b` in the horizontal plane: the small quadratic program at the heart of the
//! safety layer (one constraint per obstacle or teammate in range).
//!
//! The optimum of `min |v - u|²` over an intersection of half-planes is `u` itself, the
//! projection of `u` onto one constraint's line, or the intersection of two lines; with a few
//! dozen constraints it is cheapest and exact to try those candidates in order of distance
//! and keep the first feasible one ([`closest_feasible`]). When the constraints cannot all
//! hold (boxed in), [`least_violating`] picks the candidate with the smallest worst violation.
//!
//! ```
//! use driver::safety::barrier::{closest_feasible, HalfPlane};
//! use nalgebra::Vector2;
//! // Do not move east faster than 0.1 m/s; wanted: 0.3 m/s east and 0.1 m/s north.
//! let c = [HalfPlane::new(Vector2::new(1.0, 0.0), 0.1)];
//! let v = closest_feasible(Vector2::new(0.3, 0.1), &c).unwrap();
//! assert!((v - Vector2::new(0.1, 0.1)).norm() < 1e-12);
//! ```

use nalgebra::Vector2;

/// Tolerance of the feasibility test, m/s.
const EPS: f64 = 1e-9;

/// `normal · v <= bound`, with a unit `normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// Unit direction (horizontal, world frame) along which the velocity is bounded; for a
    /// neighbour it points from the robot towards it. Zero only for a degenerate constraint.
    pub normal: Vector2<f64>,
    /// Largest allowed velocity component along `normal`, m/s; negative demands moving
    /// against `normal` (backing out) at least that fast.
    pub bound_m_s: f64,
}

impl HalfPlane {
    /// The constraint `normal · v <= bound_m_s`; `normal` is normalised (a zero normal gives
    /// the constraint `0 <= bound`).
    pub fn new(normal: Vector2<f64>, bound_m_s: f64) -> Self {
        let n = normal.norm();
        let normal = if n > 0.0 { normal / n } else { normal };
        Self { normal, bound_m_s }
    }

    /// How far `v` is past the line, m/s (zero or negative: satisfied).
    pub fn violation(&self, v: Vector2<f64>) -> f64 {
        self.normal.dot(&v) - self.bound_m_s
    }

    fn project(&self, u: Vector2<f64>) -> Vector2<f64> {
        let over = self.violation(u);
        if over > 0.0 {
            u - self.normal * over
        } else {
            u
        }
    }
}

/// The intersection of the two constraints' lines, if they are not parallel.
fn corner(a: &HalfPlane, b: &HalfPlane) -> Option<Vector2<f64>> {
    let det = a.normal.x * b.normal.y - a.normal.y * b.normal.x;
    if det.abs() < 1e-12 {
        return None;
    }
    Some(Vector2::new(
        (a.bound_m_s * b.normal.y - b.bound_m_s * a.normal.y) / det,
        (a.normal.x * b.bound_m_s - b.normal.x * a.bound_m_s) / det,
    ))
}

/// Every candidate optimum: `u`, its projection onto each line, each pair's corner.
fn candidates(u: Vector2<f64>, cs: &[HalfPlane]) -> Vec<Vector2<f64>> {
    let mut v = Vec::with_capacity(1 + cs.len() + cs.len() * cs.len().saturating_sub(1) / 2);
    v.push(u);
    v.extend(cs.iter().map(|c| c.project(u)));
    for (i, a) in cs.iter().enumerate() {
        for b in &cs[i + 1..] {
            v.extend(corner(a, b));
        }
    }
    v
}

fn worst_violation(v: Vector2<f64>, cs: &[HalfPlane]) -> f64 {
    cs.iter().map(|c| c.violation(v)).fold(0.0, f64::max)
}

/// The velocity closest to `u` that satisfies every constraint, or `None` when no velocity
/// does.
pub fn closest_feasible(u: Vector2<f64>, cs: &[HalfPlane]) -> Option<Vector2<f64>> {
    candidates(u, cs)
        .into_iter()
        .filter(|v| worst_violation(*v, cs) <= EPS)
        .min_by(|a, b| (a - u).norm_squared().total_cmp(&(b - u).norm_squared()))
}

/// When no velocity meets every constraint (boxed in): relax every bound by the smallest
/// common slack that makes them feasible (found by bisection, to 0.1 mm/s) and take the
/// velocity closest to `u` there: the least worst violation, the best a boxed-in robot can do.
pub fn least_violating(u: Vector2<f64>, cs: &[HalfPlane]) -> Vector2<f64> {
    let relaxed = |t: f64| -> Vec<HalfPlane> {
        cs.iter()
            .map(|c| HalfPlane {
                normal: c.normal,
                bound_m_s: c.bound_m_s + t,
            })
            .collect()
    };
    // Slack at which u itself is feasible: an upper bound.
    let (mut lo, mut hi) = (0.0, worst_violation(u, cs));
    let mut best = u;
    while hi - lo > 1e-4 {
        let mid = 0.5 * (lo + hi);
        match closest_feasible(u, &relaxed(mid)) {
            Some(v) => {
                best = v;
                hi = mid;
            }
            None => lo = mid,
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn hp(x: f64, y: f64, b: f64) -> HalfPlane {
        HalfPlane::new(Vector2::new(x, y), b)
    }

    #[test]
    fn a_feasible_wish_is_kept_and_a_corner_is_found() {
        let cs = [hp(1.0, 0.0, 0.2), hp(0.0, 1.0, 0.2)];
        let u = Vector2::new(0.1, 0.1);
        assert_eq!(closest_feasible(u, &cs), Some(u));
        let v = closest_feasible(Vector2::new(1.0, 1.0), &cs).unwrap();
        assert!((v - Vector2::new(0.2, 0.2)).norm() < 1e-12);
    }

    #[test]
    fn contradictory_constraints_have_no_feasible_point_but_a_least_bad_one() {
        // v.x <= -0.1 and v.x >= 0.1.
        let cs = [hp(1.0, 0.0, -0.1), hp(-1.0, 0.0, -0.1)];
        assert_eq!(closest_feasible(Vector2::new(0.3, 0.0), &cs), None);
        let v = least_violating(Vector2::new(0.3, 0.0), &cs);
        // The best compromise is v.x = 0, 0.1 m/s past each bound.
        assert!((worst_violation(v, &cs) - 0.1).abs() < 1e-3, "{v}");
        assert!(v.x.abs() < 1e-3, "{v}");
    }

    /// Brute force on a fine grid of velocities: the oracle for the exact optimum.
    fn brute(u: Vector2<f64>, cs: &[HalfPlane]) -> Option<f64> {
        let mut best: Option<f64> = None;
        let n = 400;
        for i in 0..=n {
            for j in 0..=n {
                let v = Vector2::new(
                    -1.0 + 2.0 * f64::from(i) / f64::from(n),
                    -1.0 + 2.0 * f64::from(j) / f64::from(n),
                );
                if worst_violation(v, cs) <= 0.0 {
                    let d = (v - u).norm();
                    best = Some(best.map_or(d, |b: f64| b.min(d)));
                }
            }
        }
        best
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn matches_a_brute_force_search(
            ux in -0.5..0.5f64, uy in -0.5..0.5f64,
            planes in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -0.2..0.4f64), 1..5),
        ) {
            let u = Vector2::new(ux, uy);
            let cs: Vec<HalfPlane> = planes
                .iter()
                .filter(|(x, y, _)| x.abs() + y.abs() > 0.1)
                .map(|&(x, y, b)| hp(x, y, b))
                .collect();
            let exact = closest_feasible(u, &cs);
            let grid = brute(u, &cs);
            if let Some(v) = exact {
                prop_assert!(worst_violation(v, &cs) <= 1e-9);
                // No feasible grid velocity is closer to the wish than the exact optimum.
                if let Some(g) = grid {
                    let d = (v - u).norm();
                    prop_assert!(d <= g + 1e-9, "exact {d} worse than grid {g}");
                }
            } else {
                // Infeasible, or feasible only outside the searched box: the grid finds none
                // inside it.
                prop_assert!(grid.is_none());
            }
        }
    }
}
