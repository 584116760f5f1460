//! The way round several static disks at once: the first waypoint of the shortest path from a
//! robot to its target that keeps out of every disk.
//!
//! [`crate::separation::detour_around`] steers round the *first* disk on the way, on the side
//! that deviates least; when a second disk shuts that side (a dead follower beside a pillar, on
//! the predecessor's track), it keeps aiming into the gap and the follower stays pinned there
//! (follower-fault seeds 1 and 35). [`route_around`] searches a visibility graph instead: the
//! robot, the target, and [`POINTS_PER_DISK`] points on a circle just outside each disk near the
//! way ([`RING_MARGIN`] of its radius), joined wherever the straight segment between two of them
//! enters no disk; Dijkstra's shortest path gives the waypoint. A robot already inside a disk,
//! and a target no path reaches, are left to `detour_around` (it slides a robot out along the
//! disk and is what the formation did before).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Vector2;

use crate::separation::{detour_around, Disk};

/// Waypoints on each disk's ring.
pub const POINTS_PER_DISK: usize = 12;
/// The ring's radius over the disk's: far enough out that the chords between neighbouring
/// points stay outside the disk (`cos(pi / 12) * 1.06 > 1`).
pub const RING_MARGIN: f64 = 1.06;
/// Disks farther than this from the straight way (beyond their radius) are not considered, m.
pub const CORRIDOR_M: f64 = 3.0;

/// Whether the segment `a` -> `b` enters `d` (comes closer to its centre than its radius).
fn blocks(a: &Vector2<f64>, b: &Vector2<f64>, d: &Disk) -> bool {
    let (q, _) = crate::polyline::closest_on_segment(a, b, &d.center_m);
    (q - d.center_m).norm() < d.radius_m * (1.0 - 1e-9)
}

fn usable(d: &Disk) -> bool {
    d.radius_m > 0.0
        && d.radius_m.is_finite()
        && d.center_m.x.is_finite()
        && d.center_m.y.is_finite()
}

#[derive(PartialEq)]
struct Visit(f64, usize);
impl Eq for Visit {}
impl Ord for Visit {
    fn cmp(&self, other: &Self) -> Ordering {
        // A min-heap on cost, ties by index (deterministic).
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}
impl PartialOrd for Visit {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The next waypoint from `from_m` toward `to_m` round `disks` (see the module docs): `to_m`
/// when the straight way is clear, else the first corner of the shortest path outside every
/// disk.
///
/// ```
/// use formation::route::route_around;
/// use formation::separation::Disk;
/// use nalgebra::Vector2;
/// // A dead robot just right of the way (passed on the left alone) and a pillar touching it
/// // on the left: that gap is shut, so the way goes round the right of the dead robot.
/// let dead = Disk { center_m: Vector2::new(2.0, -0.1), radius_m: 0.6 };
/// let pillar = Disk { center_m: Vector2::new(2.0, 1.0), radius_m: 0.6 };
/// let from = Vector2::new(0.0, 0.0);
/// let w = route_around(&from, &Vector2::new(4.0, 0.0), &[dead, pillar]);
/// assert!(w.y < 0.0, "{w}");
/// ```
pub fn route_around(from_m: &Vector2<f64>, to_m: &Vector2<f64>, disks: &[Disk]) -> Vector2<f64> {
    let len = (to_m - from_m).norm();
    if !(len.is_finite() && len > 0.0) {
        return *to_m;
    }
    // A target inside a disk cannot be reached (the clearance filter's case); a robot inside
    // one slides out along it (detour_around).
    let near: Vec<Disk> = disks
        .iter()
        .filter(|d| usable(d) && (to_m - d.center_m).norm() >= d.radius_m)
        .filter(|d| {
            let (q, _) = crate::polyline::closest_on_segment(from_m, to_m, &d.center_m);
            (q - d.center_m).norm() <= d.radius_m + CORRIDOR_M
        })
        .copied()
        .collect();
    if near
        .iter()
        .any(|d| (from_m - d.center_m).norm() < d.radius_m)
    {
        return detour_around(from_m, to_m, &near);
    }
    let clear = |a: &Vector2<f64>, b: &Vector2<f64>| !near.iter().any(|d| blocks(a, b, d));
    if clear(from_m, to_m) {
        return *to_m;
    }
    // Nodes: 0 the robot, 1 the target, then the ring points outside every disk.
    let mut nodes = vec![*from_m, *to_m];
    for d in &near {
        for k in 0..POINTS_PER_DISK {
            let a = std::f64::consts::TAU * k as f64 / POINTS_PER_DISK as f64;
            let p = d.center_m + Vector2::new(a.cos(), a.sin()) * d.radius_m * RING_MARGIN;
            if !near.iter().any(|o| (p - o.center_m).norm() < o.radius_m) {
                nodes.push(p);
            }
        }
    }
    let n = nodes.len();
    let mut cost = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    let mut heap = BinaryHeap::new();
    cost[0] = 0.0;
    heap.push(Visit(0.0, 0));
    while let Some(Visit(c, i)) = heap.pop() {
        if done[i] {
            continue;
        }
        done[i] = true;
        if i == 1 {
            break;
        }
        for j in 0..n {
            if done[j] || !clear(&nodes[i], &nodes[j]) {
                continue;
            }
            let cj = c + (nodes[j] - nodes[i]).norm();
            if cj < cost[j] {
                cost[j] = cj;
                prev[j] = i;
                heap.push(Visit(cj, j));
            }
        }
    }
    if prev[1] == usize::MAX {
        return detour_around(from_m, to_m, &near);
    }
    // Walk back to the node after the robot.
    let mut at = 1;
    while prev[at] != 0 {
        at = prev[at];
    }
    nodes[at]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn disk(x: f64, y: f64, r: f64) -> Disk {
        Disk {
            center_m: Vector2::new(x, y),
            radius_m: r,
        }
    }

    #[test]
    fn a_clear_way_is_the_target_and_a_single_disk_is_passed_on_the_near_side() {
        let from = Vector2::new(0.0, 0.0);
        let to = Vector2::new(4.0, 0.0);
        assert_eq!(route_around(&from, &to, &[disk(2.0, 3.0, 0.5)]), to);
        let w = route_around(&from, &to, &[disk(2.0, 0.1, 0.5)]);
        assert!(w.y < 0.0, "{w}");
        assert!(!blocks(&from, &w, &disk(2.0, 0.1, 0.5)));
    }

    #[test]
    fn a_gap_shut_by_a_second_disk_is_not_aimed_at() {
        // detour_around aims into the shut gap (left of the dead robot, into the pillar).
        let from = Vector2::new(0.0, 0.0);
        let to = Vector2::new(4.0, 0.0);
        let dead = disk(2.0, -0.1, 0.6);
        let pillar = disk(2.0, 1.0, 0.6);
        let old = detour_around(&from, &to, &[dead, pillar]);
        assert!(
            old.y > 0.0,
            "the first-disk detour goes toward the pillar: {old}"
        );
        let w = route_around(&from, &to, &[dead, pillar]);
        assert!(w.y < 0.0, "{w}");
        assert!(!blocks(&from, &w, &dead) && !blocks(&from, &w, &pillar));
    }

    #[test]
    fn a_target_enclosed_or_a_robot_inside_a_disk_falls_back_to_the_detour() {
        let from = Vector2::new(0.0, 0.0);
        let to = Vector2::new(4.0, 0.0);
        let ring: Vec<Disk> = (0..16)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 16.0;
                disk(4.0 + 1.5 * a.cos(), 1.5 * a.sin(), 0.5)
            })
            .collect();
        assert_eq!(
            route_around(&from, &to, &ring),
            detour_around(&from, &to, &ring)
        );
        let around_me = [disk(0.1, 0.0, 0.5), disk(2.0, 0.0, 0.5)];
        assert_eq!(
            route_around(&from, &to, &around_me),
            detour_around(&from, &to, &around_me)
        );
    }

    proptest! {
        /// From outside every disk, the way to the waypoint enters none of them (the oracle is
        /// the segment test itself).
        #[test]
        fn the_waypoint_is_reachable_in_a_straight_line(
            tx in -6.0..6.0f64, ty in -6.0..6.0f64,
            d in prop::collection::vec((-5.0..5.0f64, -5.0..5.0f64, 0.2..1.2f64), 0..6),
        ) {
            let from = Vector2::new(-6.0, 0.0);
            let to = Vector2::new(tx, ty);
            let disks: Vec<Disk> = d.iter().map(|&(x, y, r)| disk(x, y, r)).collect();
            prop_assume!(disks.iter().all(|d| (from - d.center_m).norm() > d.radius_m));
            let w = route_around(&from, &to, &disks);
            // A waypoint of the graph (not the fallback to detour_around) is reachable.
            if w == to || w != detour_around(&from, &to, &disks) {
                for d in &disks {
                    if (to - d.center_m).norm() >= d.radius_m {
                        prop_assert!(!blocks(&from, &w, d), "{w} through {d:?}");
                    }
                }
            }
        }
    }
}
