//! Small polyline helpers for the planner node (closest point, point at arc length).

/// A 2-D point, m.
pub type P2 = [f64; 2];

fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: P2) -> f64 {
    a[0].hypot(a[1])
}

/// The closest point of `pts` to `p` as (distance, arc length from the start).
/// `None` for an empty polyline.
///
/// ```
/// use planner::polyline::closest;
/// let (d, s) = closest(&[[0.0, 0.0], [4.0, 0.0]], [1.0, 2.0]).unwrap();
/// assert_eq!((d, s), (2.0, 1.0));
/// ```
pub fn closest(pts: &[P2], p: P2) -> Option<(f64, f64)> {
    let first = *pts.first()?;
    let mut best = (norm(sub(p, first)), 0.0);
    let mut arc = 0.0;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = sub(b, a);
        let len = norm(ab);
        if len > 0.0 {
            let t = ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / (len * len);
            let t = t.clamp(0.0, 1.0);
            let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
            let d = norm(sub(p, q));
            if d < best.0 {
                best = (d, arc + t * len);
            }
        }
        arc += len;
    }
    Some(best)
}

/// The point at arc length `s` (clamped to the polyline) and the direction of travel there
/// (radians; that of the last non-empty segment at the end). `None` for an empty polyline.
pub fn point_at(pts: &[P2], s: f64) -> Option<(P2, f64)> {
    let first = *pts.first()?;
    let mut heading = 0.0;
    let mut arc = 0.0;
    let mut have_heading = false;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = sub(b, a);
        let len = norm(ab);
        if len <= 0.0 {
            continue;
        }
        heading = ab[1].atan2(ab[0]);
        have_heading = true;
        if s <= arc + len {
            let t = ((s - arc) / len).clamp(0.0, 1.0);
            return Some(([a[0] + t * ab[0], a[1] + t * ab[1]], heading));
        }
        arc += len;
    }
    let last = *pts.last().unwrap_or(&first);
    Some((last, if have_heading { heading } else { 0.0 }))
}

/// Drops interior points where the direction does not change (exactly collinear steps of a
/// grid path), keeping the first and last point.
pub fn simplify(pts: &[P2]) -> Vec<P2> {
    let mut out: Vec<P2> = Vec::with_capacity(pts.len());
    for &p in pts {
        if out.len() >= 2 {
            let (a, b) = (out[out.len() - 2], out[out.len() - 1]);
            let (d1, d2) = (sub(b, a), sub(p, b));
            let cross = d1[0] * d2[1] - d1[1] * d2[0];
            let dot = d1[0] * d2[0] + d1[1] * d2[1];
            if cross.abs() <= 1e-9 * (norm(d1) * norm(d2)).max(1e-12) && dot > 0.0 {
                out.pop();
            }
        }
        out.push(p);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_at_walks_segments() {
        let pts = [[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]];
        let (p, h) = point_at(&pts, 3.0).unwrap();
        assert_eq!(p, [2.0, 1.0]);
        assert!((h - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let (p, _) = point_at(&pts, 100.0).unwrap();
        assert_eq!(p, [2.0, 3.0]);
        let (p, h) = point_at(&pts, -1.0).unwrap();
        assert_eq!((p, h), ([0.0, 0.0], 0.0));
        assert!(point_at(&[], 1.0).is_none());
        assert_eq!(point_at(&[[1.0, 1.0]], 1.0), Some(([1.0, 1.0], 0.0)));
    }

    #[test]
    fn simplify_keeps_corners() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [3.0, 1.0],
            [4.0, 2.0],
            [4.0, 3.0],
        ];
        assert_eq!(
            simplify(&pts),
            vec![[0.0, 0.0], [2.0, 0.0], [4.0, 2.0], [4.0, 3.0]]
        );
    }

    #[test]
    fn closest_on_corner_path() {
        let pts = [[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]];
        let (d, s) = closest(&pts, [3.0, 2.0]).unwrap();
        assert!((d - 1.0).abs() < 1e-12 && (s - 4.0).abs() < 1e-12);
    }
}
