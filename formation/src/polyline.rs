//! Small polyline helpers: length, closest point, point at an arc length, advancing along a path.

use nalgebra::{RealField, Vector2};

/// The closest point of a polyline to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoint<T = f64> {
    /// The closest point itself.
    pub point_m: Vector2<T>,
    /// Distance from the query point to it, m.
    pub distance_m: T,
    /// Arc length from the polyline's first vertex to it, m.
    pub arc_m: T,
    /// Index of the segment (`points[segment]` to `points[segment + 1]`) it lies on.
    pub segment: usize,
}

/// The point of segment `a`-`b` closest to `p`, and its parameter in `[0, 1]`.
///
/// ```
/// use formation::polyline::closest_on_segment;
/// use nalgebra::Vector2;
/// let (q, t) = closest_on_segment(&Vector2::new(0.0_f64, 0.0), &Vector2::new(2.0, 0.0), &Vector2::new(0.5, 1.0));
/// assert_eq!(q, Vector2::new(0.5, 0.0));
/// assert!((t - 0.25).abs() < 1e-12);
/// ```
pub fn closest_on_segment<T: RealField + Copy>(
    a: &Vector2<T>,
    b: &Vector2<T>,
    p: &Vector2<T>,
) -> (Vector2<T>, T) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 <= T::zero() {
        return (*a, T::zero());
    }
    let mut t = (p - a).dot(&ab) / len2;
    if t < T::zero() {
        t = T::zero();
    } else if t > T::one() {
        t = T::one();
    }
    (a + ab * t, t)
}

/// Total length of a polyline, m (0 for fewer than two points).
///
/// ```
/// use formation::polyline::length;
/// use nalgebra::Vector2;
/// let l = length(&[Vector2::new(0.0_f64, 0.0), Vector2::new(3.0, 0.0), Vector2::new(3.0, 4.0)]);
/// assert!((l - 7.0).abs() < 1e-12);
/// ```
pub fn length<T: RealField + Copy>(points: &[Vector2<T>]) -> T {
    points
        .windows(2)
        .fold(T::zero(), |acc, w| acc + (w[1] - w[0]).norm())
}

/// The closest point of the polyline `points` to `p`; `None` for an empty polyline.
///
/// ```
/// use formation::polyline::closest_point;
/// use nalgebra::Vector2;
/// let path = [Vector2::new(0.0_f64, 0.0), Vector2::new(2.0, 0.0), Vector2::new(2.0, 2.0)];
/// let c = closest_point(&path, &Vector2::new(3.0, 1.0)).unwrap();
/// assert!((c.distance_m - 1.0).abs() < 1e-12);
/// assert!((c.arc_m - 3.0).abs() < 1e-12);
/// assert_eq!(c.segment, 1);
/// ```
pub fn closest_point<T: RealField + Copy>(
    points: &[Vector2<T>],
    p: &Vector2<T>,
) -> Option<ClosestPoint<T>> {
    let first = points.first()?;
    let mut best = ClosestPoint {
        point_m: *first,
        distance_m: (p - first).norm(),
        arc_m: T::zero(),
        segment: 0,
    };
    let mut arc = T::zero();
    for (i, w) in points.windows(2).enumerate() {
        let (q, t) = closest_on_segment(&w[0], &w[1], p);
        let seg_len = (w[1] - w[0]).norm();
        let d = (p - q).norm();
        if d < best.distance_m {
            best = ClosestPoint {
                point_m: q,
                distance_m: d,
                arc_m: arc + seg_len * t,
                segment: i,
            };
        }
        arc += seg_len;
    }
    Some(best)
}

/// The point at arc length `arc_m` from the first vertex, clamped to the ends.
///
/// ```
/// use formation::polyline::point_at_arc;
/// use nalgebra::Vector2;
/// let path = [Vector2::new(0.0_f64, 0.0), Vector2::new(2.0, 0.0), Vector2::new(2.0, 2.0)];
/// assert_eq!(point_at_arc(&path, 3.0).unwrap(), Vector2::new(2.0, 1.0));
/// assert_eq!(point_at_arc(&path, 99.0).unwrap(), Vector2::new(2.0, 2.0));
/// ```
pub fn point_at_arc<T: RealField + Copy>(points: &[Vector2<T>], arc_m: T) -> Option<Vector2<T>> {
    let first = points.first()?;
    if arc_m <= T::zero() {
        return Some(*first);
    }
    let mut acc = T::zero();
    for w in points.windows(2) {
        let seg = (w[1] - w[0]).norm();
        if acc + seg >= arc_m && seg > T::zero() {
            return Some(w[0] + (w[1] - w[0]) * ((arc_m - acc) / seg));
        }
        acc += seg;
    }
    points.last().copied()
}

/// The part of the polyline between arc lengths `from_arc_m` and `to_arc_m` (clamped).
///
/// ```
/// use formation::polyline::sub_polyline;
/// use nalgebra::Vector2;
/// let path = [Vector2::new(0.0_f64, 0.0), Vector2::new(2.0, 0.0), Vector2::new(2.0, 2.0)];
/// let s = sub_polyline(&path, 1.0, 3.0);
/// assert_eq!(s, vec![Vector2::new(1.0, 0.0), Vector2::new(2.0, 0.0), Vector2::new(2.0, 1.0)]);
/// ```
pub fn sub_polyline<T: RealField + Copy>(
    points: &[Vector2<T>],
    from_arc_m: T,
    to_arc_m: T,
) -> Vec<Vector2<T>> {
    let Some(start) = point_at_arc(points, from_arc_m) else {
        return Vec::new();
    };
    let mut out = vec![start];
    let mut acc = T::zero();
    for w in points.windows(2) {
        acc += (w[1] - w[0]).norm();
        if acc > from_arc_m && acc < to_arc_m {
            out.push(w[1]);
        }
    }
    if let Some(end) = point_at_arc(points, to_arc_m) {
        if out.last() != Some(&end) {
            out.push(end);
        }
    }
    out
}

/// Move `position_m` by at most `step_m` toward the point `step_m` further along `points`
/// than `position_m`'s closest point: a carrot on the path that pulls an off-path point back on.
///
/// ```
/// use formation::polyline::advance_along;
/// use nalgebra::Vector2;
/// let path = [Vector2::new(0.0_f64, 0.0), Vector2::new(10.0, 0.0)];
/// let p = advance_along(&path, &Vector2::new(1.0, 0.0), 0.5);
/// assert!((p - Vector2::new(1.5, 0.0)).norm() < 1e-12);
/// ```
pub fn advance_along<T: RealField + Copy>(
    points: &[Vector2<T>],
    position_m: &Vector2<T>,
    step_m: T,
) -> Vector2<T> {
    let Some(c) = closest_point(points, position_m) else {
        return *position_m;
    };
    let Some(aim) = point_at_arc(points, c.arc_m + step_m) else {
        return *position_m;
    };
    move_toward(position_m, &aim, step_m)
}

/// Move from `from` toward `to` by at most `step_m`.
///
/// ```
/// use formation::polyline::move_toward;
/// use nalgebra::Vector2;
/// let p = move_toward(&Vector2::new(0.0_f64, 0.0), &Vector2::new(3.0, 4.0), 1.0);
/// assert!((p - Vector2::new(0.6, 0.8)).norm() < 1e-12);
/// ```
pub fn move_toward<T: RealField + Copy>(
    from: &Vector2<T>,
    to: &Vector2<T>,
    step_m: T,
) -> Vector2<T> {
    let d = to - from;
    let n = d.norm();
    if n <= step_m || n <= T::zero() {
        *to
    } else {
        from + d * (step_m / n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_polylines() {
        let empty: [Vector2<f64>; 0] = [];
        assert!(closest_point(&empty, &Vector2::zeros()).is_none());
        assert!(point_at_arc(&empty, 1.0).is_none());
        let one = [Vector2::new(1.0, 1.0)];
        let c = closest_point(&one, &Vector2::zeros()).unwrap();
        assert!((c.distance_m - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(point_at_arc(&one, 5.0).unwrap(), one[0]);
        // Repeated vertices (zero-length segments) are harmless.
        let rep = [
            Vector2::new(0.0, 0.0),
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
        ];
        assert_eq!(point_at_arc(&rep, 0.5).unwrap(), Vector2::new(0.5, 0.0));
        assert_eq!(length(&rep), 1.0);
    }

    #[test]
    fn advance_pulls_back_onto_path() {
        let path = [Vector2::new(0.0, 0.0), Vector2::new(10.0, 0.0)];
        let mut p: Vector2<f64> = Vector2::new(0.0, 2.0);
        for _ in 0..100 {
            p = advance_along(&path, &p, 0.1);
        }
        assert!(p.y.abs() < 1e-9);
        assert!(p.x > 5.0);
    }
}
