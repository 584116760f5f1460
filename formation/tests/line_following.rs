//! Breadcrumb following vs heading-only following on a curved leader track.
//!
//! A leader drives a path with a 90-degree arc and a sharp 90-degree corner; a chain of three
//! point followers keeps 1 m spacing. With breadcrumbs (target = the point 1 m behind the
//! predecessor along its recorded track) the chain stays on the leader's path; aiming 1 m
//! behind the predecessor along its *heading* cuts the corners, worse down the chain.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use formation::breadcrumbs::Trail;
use formation::geometry::HeadingEstimator;
use formation::polyline::{advance_along, closest_point, move_toward};
use nalgebra::Vector2;

const DT: f64 = 0.05;
const LEADER_SPEED: f64 = 0.2;
const FOLLOWER_SPEED: f64 = 0.4;
const SPACING: f64 = 1.0;

fn leader_path() -> Vec<Vector2<f64>> {
    let mut p = vec![Vector2::new(-4.0, 0.0), Vector2::new(5.0, 0.0)];
    // Quarter circle of radius 2 m, centre (5, 2), from (5, 0) to (7, 2).
    for k in 1..=30 {
        let a = -std::f64::consts::FRAC_PI_2 + k as f64 / 30.0 * std::f64::consts::FRAC_PI_2;
        p.push(Vector2::new(5.0 + 2.0 * a.cos(), 2.0 + 2.0 * a.sin()));
    }
    // North, then a sharp left corner, then west.
    p.push(Vector2::new(7.0, 7.0));
    p.push(Vector2::new(0.0, 7.0));
    p
}

#[derive(Clone, Copy, PartialEq)]
enum Follow {
    Breadcrumbs,
    HeadingOnly,
}

/// Max cross-track error (distance to the leader's path) of each follower over the run.
fn run(mode: Follow) -> Vec<f64> {
    let path = leader_path();
    let mut pos: Vec<Vector2<f64>> = (0..4)
        .map(|k| Vector2::new(-(k as f64) * SPACING, 0.0))
        .collect();
    let mut trails: Vec<Trail> = (0..4).map(|_| Trail::new(0.05, 30.0)).collect();
    let mut headings: Vec<HeadingEstimator> =
        (0..4).map(|_| HeadingEstimator::new(0.05, 0.0)).collect();
    // Everyone has already driven the first straight.
    for (k, t) in trails.iter_mut().enumerate() {
        t.seed([Vector2::new(-4.0, 0.0), Vector2::new(-(k as f64), 0.0)]);
        headings[k].update(Vector2::new(-(k as f64) - 1.0, 0.0));
        headings[k].update(pos[k]);
    }
    let mut max_ct = vec![0.0f64; 3];
    let steps = (95.0 / DT) as usize;
    for _ in 0..steps {
        pos[0] = advance_along(&path, &pos[0], LEADER_SPEED * DT);
        for i in 1..4 {
            let pred = pos[i - 1];
            let target = match mode {
                Follow::Breadcrumbs => trails[i - 1].point_behind(&pred, SPACING).unwrap_or(pos[i]),
                Follow::HeadingOnly => {
                    let h = headings[i - 1].heading_rad();
                    pred - Vector2::new(h.cos(), h.sin()) * SPACING
                }
            };
            pos[i] = move_toward(&pos[i], &target, FOLLOWER_SPEED * DT);
        }
        for k in 0..4 {
            trails[k].record(pos[k]);
            headings[k].update(pos[k]);
        }
        for i in 1..4 {
            let ct = closest_point(&path, &pos[i]).unwrap().distance_m;
            max_ct[i - 1] = max_ct[i - 1].max(ct);
        }
    }
    // The leader really went round both turns.
    assert!(pos[0].y > 6.9 && pos[0].x < 4.0, "leader at {:?}", pos[0]);
    max_ct
}

#[test]
fn breadcrumbs_stay_on_the_track_heading_only_cuts_corners() {
    let crumbs = run(Follow::Breadcrumbs);
    let heading = run(Follow::HeadingOnly);
    for i in 0..3 {
        println!(
            "follower {}: max cross-track breadcrumbs {:.3} m, heading-only {:.3} m",
            i + 1,
            crumbs[i],
            heading[i]
        );
    }
    // Breadcrumb followers stay within a few centimetres (crumb spacing, chords of the arc).
    for (i, c) in crumbs.iter().enumerate() {
        assert!(
            *c < 0.05,
            "breadcrumb follower {} off track by {c} m",
            i + 1
        );
    }
    // Heading-only followers cut the sharp corner by a large fraction of the spacing.
    assert!(
        heading[0] > 0.3,
        "heading-only follower 1 only {} m off",
        heading[0]
    );
    assert!(heading[2] > 5.0 * crumbs[2]);
}
