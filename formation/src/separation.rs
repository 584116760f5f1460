//! Keeping robots apart: every target the formation hands out passes through these filters.
//!
//! - [`limit_to_clearance`] shortens the straight move from a robot to its target so that it
//!   never comes within `min_separation_m` of another robot's *current* position. A robot that
//!   is already too close may only move away.
//! - [`detour_around`] steers around *static* disks (stopped/faulty robots, reported obstacles)
//!   by aiming at a tangent point, so a follower does not wait forever behind a dead robot that
//!   sits on its predecessor's track.

use nalgebra::Vector2;

/// The farthest point on the segment `from_m` -> `to_m` that keeps at least `min_separation_m`
/// from every point of `others_m`.
///
/// ```
/// use formation::separation::limit_to_clearance;
/// use nalgebra::Vector2;
/// let me = Vector2::new(0.0, 0.0);
/// let other = Vector2::new(2.0, 0.0);
/// let t = limit_to_clearance(&me, &Vector2::new(4.0, 0.0), [other], 0.5);
/// assert!((t - Vector2::new(1.5, 0.0)).norm() < 1e-6); // stops 0.5 m short of the other robot
/// // A target that does not pass near anyone is unchanged.
/// let t = limit_to_clearance(&me, &Vector2::new(0.0, 3.0), [other], 0.5);
/// assert_eq!(t, Vector2::new(0.0, 3.0));
/// ```
pub fn limit_to_clearance<I>(
    from_m: &Vector2<f64>,
    to_m: &Vector2<f64>,
    others_m: I,
    min_separation_m: f64,
) -> Vector2<f64>
where
    I: IntoIterator<Item = Vector2<f64>>,
{
    let v = to_m - from_m;
    let a = v.norm_squared();
    if a.is_nan() || a <= 0.0 || min_separation_m.is_nan() || min_separation_m <= 0.0 {
        return *to_m;
    }
    let s2 = min_separation_m * min_separation_m;
    let mut t_max: f64 = 1.0;
    for q in others_m {
        if !(q.x.is_finite() && q.y.is_finite()) {
            continue;
        }
        let w = from_m - q;
        let b = 2.0 * v.dot(&w);
        let c = w.norm_squared() - s2;
        if c < 0.0 {
            // Already too close: only moves that do not approach q are allowed.
            if b < 0.0 {
                t_max = 0.0;
            }
            continue;
        }
        if b >= 0.0 {
            continue; // moving away from q (or tangentially)
        }
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            continue; // the line misses the disk
        }
        let t_enter = (-b - disc.sqrt()) / (2.0 * a);
        if t_enter < t_max {
            t_max = t_enter.max(0.0);
        }
    }
    if t_max >= 1.0 {
        *to_m
    } else {
        // A hair short of the boundary so rounding never puts the point inside.
        from_m + v * (t_max * (1.0 - 1e-9))
    }
}

/// A static disk to steer around.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disk {
    /// Centre, world frame, m.
    pub center_m: Vector2<f64>,
    /// Radius to keep clear of (already including any clearance), m.
    pub radius_m: f64,
}

/// A waypoint that steers the straight move `from_m` -> `to_m` around the first static disk it
/// would cross, via the tangent point on the side that deviates least; `to_m` when the way is clear.
///
/// ```
/// use formation::separation::{detour_around, Disk};
/// use nalgebra::Vector2;
/// let wall = Disk { center_m: Vector2::new(2.0, 0.1), radius_m: 0.5 };
/// let w = detour_around(&Vector2::new(0.0, 0.0), &Vector2::new(4.0, 0.0), &[wall]);
/// assert!(w.y < 0.0); // the disk is slightly left of the way: pass it on the right
/// assert!((w - wall.center_m).norm() >= 0.5 - 1e-9);
/// ```
pub fn detour_around(from_m: &Vector2<f64>, to_m: &Vector2<f64>, disks: &[Disk]) -> Vector2<f64> {
    let v = to_m - from_m;
    let len = v.norm();
    if len.is_nan() || len <= 0.0 {
        return *to_m;
    }
    let u = v / len;
    // The first disk the segment crosses.
    let mut first: Option<(f64, &Disk)> = None;
    for d in disks {
        if !(d.radius_m > 0.0 && d.center_m.x.is_finite() && d.center_m.y.is_finite()) {
            continue;
        }
        let (q, _) = crate::polyline::closest_on_segment(from_m, to_m, &d.center_m);
        if (q - d.center_m).norm() >= d.radius_m {
            continue;
        }
        // A target inside the disk cannot be reached; the clearance filter handles that case.
        if (to_m - d.center_m).norm() < d.radius_m {
            continue;
        }
        let along = (d.center_m - from_m).dot(&u);
        if first.is_none_or(|(a, _)| along < a) {
            first = Some((along, d));
        }
    }
    let Some((_, disk)) = first else {
        return *to_m;
    };
    let rel = from_m - disk.center_m;
    let dist = rel.norm();
    // Side: pass on the side away from the disk centre (left if the centre is to the right).
    let cross = u.x * (disk.center_m.y - from_m.y) - u.y * (disk.center_m.x - from_m.x);
    let side = if cross > 0.0 { -1.0 } else { 1.0 }; // +1 = pass on the left
    let margin = 1.02;
    let r = disk.radius_m * margin;
    if dist <= r {
        // On or inside the (margined) circle: slide along it, tangentially, toward the target.
        let radial = if dist > 0.0 {
            rel / dist
        } else {
            Vector2::new(-u.y, u.x)
        };
        let tangent = Vector2::new(-radial.y, radial.x) * side;
        let tangent = if tangent.dot(&u) < 0.0 {
            -tangent
        } else {
            tangent
        };
        let step = disk.radius_m.min(len);
        return disk.center_m + radial * r + tangent * step;
    }
    // Tangent point from `from_m` on the chosen side, pushed a little past the touch point.
    let beta = (r / dist).acos();
    let base = rel / dist; // from centre toward the robot
    let ang = -side * beta; // rotate toward the passing side
    let (s, c) = ang.sin_cos();
    let dir = Vector2::new(c * base.x - s * base.y, s * base.x + c * base.y);
    let touch = disk.center_m + dir * r;
    let along_tangent = touch - from_m;
    let tl = along_tangent.norm();
    if tl > 0.0 {
        touch + along_tangent / tl * disk.radius_m.min(len)
    } else {
        touch
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clearance_never_violated_on_random_segments() {
        // A deterministic grid of cases instead of randomness.
        for i in 0..20 {
            for j in 0..20 {
                let from = Vector2::new(0.0, 0.0);
                let to = Vector2::new(i as f64 * 0.3 - 3.0, j as f64 * 0.3 - 3.0);
                let others = [Vector2::new(1.0, 0.2), Vector2::new(-1.0, -1.5)];
                let t = limit_to_clearance(&from, &to, others, 0.6);
                // Every point of the shortened segment keeps the clearance.
                for k in 0..=50 {
                    let p = from + (t - from) * (k as f64 / 50.0);
                    for o in &others {
                        assert!((p - o).norm() >= 0.6 - 1e-6, "{p:?} near {o:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn already_close_may_only_retreat() {
        let from = Vector2::new(0.0, 0.0);
        let other = Vector2::new(0.3, 0.0);
        assert_eq!(
            limit_to_clearance(&from, &Vector2::new(1.0, 0.0), [other], 0.5),
            from
        );
        let away = Vector2::new(-1.0, 0.0);
        assert_eq!(limit_to_clearance(&from, &away, [other], 0.5), away);
    }

    #[test]
    fn detour_gets_around_a_disk() {
        // Follow the detour waypoint repeatedly with small steps: the point must reach the
        // target without entering the disk.
        let disk = Disk {
            center_m: Vector2::new(2.0, 0.0),
            radius_m: 0.6,
        };
        let target = Vector2::new(4.0, 0.0);
        let mut p = Vector2::new(0.0, 0.0);
        for _ in 0..400 {
            let w = detour_around(&p, &target, &[disk]);
            p = crate::polyline::move_toward(&p, &w, 0.02);
            assert!((p - disk.center_m).norm() >= 0.6 - 1e-6, "entered at {p:?}");
        }
        assert!((p - target).norm() < 1e-6, "stuck at {p:?}");
    }
}
