//! Breadcrumb trails for line following.
//!
//! In line mode each follower tracks its predecessor's *recorded track* rather than the
//! predecessor's current heading: its target is the point at arc length `d` behind the
//! predecessor along the trail of positions the predecessor left behind. A chain of followers
//! therefore stays on the leader's (obstacle-free) path around corners, where a follower that
//! aims `d` behind the predecessor along its heading would cut the corner.

use std::collections::VecDeque;

use nalgebra::{RealField, Vector2};

/// The point at arc length `arc_m` behind `head_m` along a trail given newest crumb first.
///
/// The trail is the polyline `head_m, crumbs[0], crumbs[1], ...`. Returns `None` when the
/// trail is shorter than `arc_m` (the follower should then wait rather than guess).
///
/// ```
/// use formation::breadcrumbs::point_behind;
/// use nalgebra::Vector2;
/// // The predecessor came up the y axis and turned east: crumbs newest first.
/// let crumbs = [Vector2::new(0.0_f64, 2.0), Vector2::new(0.0, 0.0)];
/// let head = Vector2::new(1.0, 2.0);
/// let p = point_behind(&head, crumbs, 1.5).unwrap();
/// assert!((p - Vector2::new(0.0, 1.5)).norm() < 1e-12); // around the corner, not across it
/// assert!(point_behind(&head, crumbs, 5.0).is_none());
/// ```
pub fn point_behind<T, I>(
    head_m: &Vector2<T>,
    crumbs_newest_first: I,
    arc_m: T,
) -> Option<Vector2<T>>
where
    T: RealField + Copy,
    I: IntoIterator<Item = Vector2<T>>,
{
    if arc_m <= T::zero() {
        return Some(*head_m);
    }
    let mut prev = *head_m;
    let mut acc = T::zero();
    for c in crumbs_newest_first {
        let seg = (c - prev).norm();
        if seg > T::zero() && acc + seg >= arc_m {
            return Some(prev + (c - prev) * ((arc_m - acc) / seg));
        }
        acc += seg;
        prev = c;
    }
    None
}

/// Where a point lies relative to a trail: how far behind the head along it, and how far off it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrailProjection {
    /// Arc length from the head back to the closest trail point, m.
    pub arc_behind_head_m: f64,
    /// Distance from the point to the trail, m.
    pub cross_track_m: f64,
}

/// A robot's recorded track, sampled by distance and bounded in length.
#[derive(Debug, Clone)]
pub struct Trail {
    /// Oldest crumb first.
    crumbs: VecDeque<Vector2<f64>>,
    spacing_m: f64,
    max_length_m: f64,
    /// Length of the polyline through the crumbs (not counting the head), m.
    length_m: f64,
}

impl Trail {
    /// An empty trail that drops a crumb every `spacing_m` and keeps about `max_length_m` of track.
    /// Non-finite or non-positive parameters are replaced by 0.05 m and 50 m.
    pub fn new(spacing_m: f64, max_length_m: f64) -> Self {
        let spacing_m = if spacing_m.is_finite() && spacing_m > 0.0 {
            spacing_m
        } else {
            0.05
        };
        let max_length_m = if max_length_m.is_finite() && max_length_m > spacing_m {
            max_length_m
        } else {
            50.0_f64.max(2.0 * spacing_m)
        };
        Trail {
            crumbs: VecDeque::new(),
            spacing_m,
            max_length_m,
            length_m: 0.0,
        }
    }

    /// Record the robot at `position_m`: drops a crumb once it is `spacing_m` from the newest one.
    /// Non-finite positions are ignored.
    pub fn record(&mut self, position_m: Vector2<f64>) {
        if !(position_m.x.is_finite() && position_m.y.is_finite()) {
            return;
        }
        match self.crumbs.back() {
            None => self.crumbs.push_back(position_m),
            Some(last) => {
                let d = (position_m - last).norm();
                if d >= self.spacing_m {
                    self.crumbs.push_back(position_m);
                    self.length_m += d;
                }
            }
        }
        self.prune();
    }

    /// Replace the trail with `points_oldest_first` (e.g. a seed segment at a mode switch).
    pub fn seed<I: IntoIterator<Item = Vector2<f64>>>(&mut self, points_oldest_first: I) {
        self.crumbs.clear();
        self.length_m = 0.0;
        for p in points_oldest_first {
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            if let Some(last) = self.crumbs.back() {
                let d = (p - last).norm();
                if d <= 0.0 {
                    continue;
                }
                self.length_m += d;
            }
            self.crumbs.push_back(p);
        }
        self.prune();
    }

    /// Forget the trail.
    pub fn clear(&mut self) {
        self.crumbs.clear();
        self.length_m = 0.0;
    }

    /// Number of crumbs.
    pub fn len(&self) -> usize {
        self.crumbs.len()
    }

    /// True when no crumb has been recorded.
    pub fn is_empty(&self) -> bool {
        self.crumbs.is_empty()
    }

    /// Length of the track from `head_m` back to the oldest crumb, m.
    pub fn length_from(&self, head_m: &Vector2<f64>) -> f64 {
        match self.crumbs.back() {
            None => 0.0,
            Some(last) => (head_m - last).norm() + self.length_m,
        }
    }

    /// The point `arc_m` behind `head_m` along the trail ([`point_behind`]).
    pub fn point_behind(&self, head_m: &Vector2<f64>, arc_m: f64) -> Option<Vector2<f64>> {
        point_behind(head_m, self.crumbs.iter().rev().copied(), arc_m)
    }

    /// The trail as a polyline from `head_m` back to the oldest crumb.
    pub fn polyline_from(&self, head_m: &Vector2<f64>) -> Vec<Vector2<f64>> {
        let mut v = Vec::with_capacity(self.crumbs.len() + 1);
        v.push(*head_m);
        v.extend(self.crumbs.iter().rev().copied());
        v
    }

    /// Project `point_m` on the trail that ends at `head_m`; `None` for an empty trail.
    pub fn project(
        &self,
        head_m: &Vector2<f64>,
        point_m: &Vector2<f64>,
    ) -> Option<TrailProjection> {
        if self.crumbs.is_empty() {
            return None;
        }
        let poly = self.polyline_from(head_m);
        let c = crate::polyline::closest_point(&poly, point_m)?;
        Some(TrailProjection {
            arc_behind_head_m: c.arc_m,
            cross_track_m: c.distance_m,
        })
    }

    fn prune(&mut self) {
        while self.crumbs.len() > 2 && self.length_m > self.max_length_m {
            let (Some(a), Some(b)) = (self.crumbs.front().copied(), self.crumbs.get(1).copied())
            else {
                break;
            };
            let first = (b - a).norm();
            if self.length_m - first < self.max_length_m {
                break;
            }
            self.crumbs.pop_front();
            self.length_m -= first;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_by_distance_and_stays_bounded() {
        let mut t = Trail::new(0.1, 2.0);
        for k in 0..1000 {
            t.record(Vector2::new(k as f64 * 0.01, 0.0));
        }
        // About one crumb per 0.1 m, at most ~2 m of track kept.
        assert!(t.len() <= 22, "{}", t.len());
        let head = Vector2::new(9.99, 0.0);
        assert!(t.length_from(&head) >= 2.0 && t.length_from(&head) <= 2.3);
        let p = t.point_behind(&head, 1.0).unwrap();
        assert!((p - Vector2::new(8.99, 0.0)).norm() < 1e-9);
        assert!(t.point_behind(&head, 3.0).is_none());
    }

    #[test]
    fn ignores_nan_and_duplicates() {
        let mut t = Trail::new(0.1, 10.0);
        t.record(Vector2::new(f64::NAN, 0.0));
        assert!(t.is_empty());
        t.seed([
            Vector2::new(0.0, 0.0),
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
        ]);
        assert_eq!(t.len(), 2);
        let pr = t
            .project(&Vector2::new(2.0, 0.0), &Vector2::new(0.5, 0.3))
            .unwrap();
        assert!((pr.arc_behind_head_m - 1.5).abs() < 1e-12);
        assert!((pr.cross_track_m - 0.3).abs() < 1e-12);
    }
}
