//! The paper's triangle: expected targets for headings in all four quadrants (hand-computed),
//! and geometry invariants checked with proptest.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};

use formation::geometry::{
    formation_targets, slots_from_positions, wrap_angle, HeadingEstimator, Shape, Slot,
};
use nalgebra::Vector2;
use proptest::prelude::*;

const H: f64 = 0.353_553_390_593_273_8; // 0.5 * sqrt(2)/2
                                        // Written out by hand on purpose: the expected values must not come from the code under test.
#[allow(clippy::approx_constant)]
const R: f64 = 1.414_213_562_373_095_1; // sqrt(2)

fn assert_close(got: &[Vector2<f64>], want: &[(f64, f64)]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g.x - w.0).abs() < 1e-9 && (g.y - w.1).abs() < 1e-9,
            "got ({}, {}), want {:?}",
            g.x,
            g.y,
            w
        );
    }
}

/// The virtual leader moves from `prev` to `now`; its heading comes from those two positions.
fn targets_after_move(prev: (f64, f64), now: (f64, f64)) -> Vec<Vector2<f64>> {
    let mut h = HeadingEstimator::new(0.05, 0.0);
    h.update(Vector2::new(prev.0, prev.1));
    let alpha = h.update(Vector2::new(now.0, now.1));
    formation_targets(
        &Vector2::new(now.0, now.1),
        &Shape::PaperTriangle.slots().unwrap(),
        alpha,
    )
}

#[test]
fn paper_slots() {
    let s = Shape::PaperTriangle.slots().unwrap();
    assert_eq!(
        s[0],
        Slot {
            distance_m: 0.5,
            angle_rad: 0.0
        }
    );
    assert!(
        (s[1].distance_m - SQRT_2).abs() < 1e-15
            && (s[1].angle_rad - 3.0 * FRAC_PI_4).abs() < 1e-15
    );
    assert!(
        (s[2].distance_m - SQRT_2).abs() < 1e-15
            && (s[2].angle_rad - 5.0 * FRAC_PI_4).abs() < 1e-15
    );
}

#[test]
fn quadrant_1_heading_northeast() {
    // VL moved from (1, 2) to (2, 3): alpha = pi/4.
    // F1 = VL + 0.5 (cos pi/4, sin pi/4); F2 at angle pi; F3 at angle 3pi/2.
    let t = targets_after_move((1.0, 2.0), (2.0, 3.0));
    assert_close(&t, &[(2.0 + H, 3.0 + H), (2.0 - R, 3.0), (2.0, 3.0 - R)]);
}

#[test]
fn quadrant_2_heading_northwest() {
    // alpha = 3pi/4: F2 at angle 3pi/2 (south of VL), F3 at angle 2pi (east).
    let t = targets_after_move((3.0, 2.0), (2.0, 3.0));
    assert_close(&t, &[(2.0 - H, 3.0 + H), (2.0, 3.0 - R), (2.0 + R, 3.0)]);
}

#[test]
fn quadrant_3_heading_southwest() {
    // alpha = -3pi/4: F2 at angle 0 (east), F3 at angle pi/2 (north).
    let t = targets_after_move((3.0, 4.0), (2.0, 3.0));
    assert_close(&t, &[(2.0 - H, 3.0 - H), (2.0 + R, 3.0), (2.0, 3.0 + R)]);
}

#[test]
fn quadrant_4_heading_southeast() {
    // alpha = -pi/4: F2 at angle pi/2 (north), F3 at angle pi (west).
    let t = targets_after_move((1.0, 4.0), (2.0, 3.0));
    assert_close(&t, &[(2.0 + H, 3.0 - H), (2.0, 3.0 + R), (2.0 - R, 3.0)]);
}

#[test]
fn axis_headings() {
    // East: the figure of the paper.
    let t = targets_after_move((0.0, 0.0), (1.0, 0.0));
    assert_close(&t, &[(1.5, 0.0), (0.0, 1.0), (0.0, -1.0)]);
    // North.
    let t = targets_after_move((0.0, -1.0), (0.0, 0.0));
    assert_close(&t, &[(0.0, 0.5), (-1.0, -1.0), (1.0, -1.0)]);
}

#[test]
fn zero_motion_keeps_last_heading() {
    let mut h = HeadingEstimator::new(0.05, 0.0);
    h.update(Vector2::new(0.0, 0.0));
    h.update(Vector2::new(0.0, 1.0));
    for _ in 0..10 {
        h.update(Vector2::new(0.0, 1.0));
        h.update(Vector2::new(0.01, 1.01)); // jitter below the minimum displacement
    }
    assert!((h.heading_rad() - FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn initial_positions_reproduce_the_paper_triangle() {
    // Robots placed on the paper's triangle around VL = (5, 5) heading east.
    let p = [
        Vector2::new(5.5, 5.0),
        Vector2::new(4.0, 6.0),
        Vector2::new(4.0, 4.0),
    ];
    let s = slots_from_positions(&p, Some(Vector2::new(5.0, 5.0)), 0.0);
    let paper = Shape::PaperTriangle.slots().unwrap();
    for (a, b) in s.iter().zip(&paper) {
        assert!((a.distance_m - b.distance_m).abs() < 1e-12);
        assert!(wrap_angle(a.angle_rad - b.angle_rad).abs() < 1e-12);
    }
}

fn rot(v: Vector2<f64>, phi: f64) -> Vector2<f64> {
    let (s, c) = phi.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

fn point() -> impl Strategy<Value = Vector2<f64>> {
    (-20.0..20.0f64, -20.0..20.0f64).prop_map(|(x, y)| Vector2::new(x, y))
}

proptest! {
    /// Rotating (and translating) every input rotates every target.
    #[test]
    fn rotating_inputs_rotates_targets(
        initial in prop::collection::vec(point(), 1..8),
        vl in point(),
        alpha in -PI..PI,
        phi in -PI..PI,
        shift in point(),
    ) {
        let alpha0 = 0.3;
        let slots = slots_from_positions(&initial, None, alpha0);
        let t = formation_targets(&vl, &slots, alpha);
        let initial_r: Vec<_> = initial.iter().map(|p| rot(*p, phi) + shift).collect();
        let slots_r = slots_from_positions(&initial_r, None, alpha0 + phi);
        let t_r = formation_targets(&(rot(vl, phi) + shift), &slots_r, alpha + phi);
        for (a, b) in t.iter().zip(&t_r) {
            prop_assert!((rot(*a, phi) + shift - b).norm() < 1e-7);
        }
    }

    /// Targets keep the initial shape: re-evaluated at the initial pose they are the initial
    /// positions, and at any pose pairwise distances are preserved (a rigid motion).
    #[test]
    fn targets_are_a_rigid_copy(
        initial in prop::collection::vec(point(), 2..8),
        alpha0 in -PI..PI,
        vl in point(),
        alpha in -PI..PI,
    ) {
        let c = formation::geometry::centroid(&initial).unwrap();
        let slots = slots_from_positions(&initial, None, alpha0);
        let back = formation_targets(&c, &slots, alpha0);
        for (a, b) in back.iter().zip(&initial) {
            prop_assert!((a - b).norm() < 1e-9);
        }
        let t = formation_targets(&vl, &slots, alpha);
        for i in 0..t.len() {
            prop_assert!(((t[i] - vl).norm() - slots[i].distance_m).abs() < 1e-9);
            for j in 0..t.len() {
                let d0 = (initial[i] - initial[j]).norm();
                let d1 = (t[i] - t[j]).norm();
                prop_assert!((d0 - d1).abs() < 1e-9);
            }
        }
    }

    /// Every V keeps its apex ahead and its arms mirror-symmetric at any heading.
    #[test]
    fn v_shape_invariants(count in 1usize..12, arm in 0.1..1.4f64, spacing in 0.5..3.0f64, alpha in -PI..PI) {
        let slots = Shape::V { count, arm_angle_rad: arm, spacing_m: spacing }.slots().unwrap();
        let t = formation_targets(&Vector2::zeros(), &slots, alpha);
        let fwd = Vector2::new(alpha.cos(), alpha.sin());
        for k in 1..count {
            prop_assert!(t[k].dot(&fwd) < t[0].dot(&fwd));
        }
        for k in (1..count.saturating_sub(1)).step_by(2) {
            // Mirror image of k about the heading axis through the apex is k + 1.
            let rel = t[k] - t[0];
            let mirrored = fwd * (2.0 * rel.dot(&fwd)) - rel;
            prop_assert!((t[0] + mirrored - t[k + 1]).norm() < 1e-9);
        }
        // Minimum pairwise distance is at least the spacing times sin(arm) (across the arms).
        for i in 0..count {
            for j in (i + 1)..count {
                prop_assert!((t[i] - t[j]).norm() >= spacing * arm.sin().min(1.0) - 1e-9);
            }
        }
    }
}
