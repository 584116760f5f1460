//! Allocation properties: the forward map is the oracle.
#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the servo layout
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use driver::allocation::{Allocator, Wrench};
use hal::geometry::Geometry;
use nalgebra::Vector3;
use proptest::prelude::*;

fn wrench(max_force: f64, max_torque: f64) -> impl Strategy<Value = Wrench> {
    (
        -max_force..max_force,
        -max_force..max_force,
        -max_force..max_force,
        -max_torque..max_torque,
    )
        .prop_map(|(x, y, z, t)| Wrench::new(Vector3::new(x, y, z), t))
}

fn produced(a: &Allocator, thrust: &[f64; 4], angle: &[f64; 8]) -> (Vector3<f64>, Vector3<f64>) {
    a.geometry().forward(thrust, angle)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Within limits, allocation then forward map reproduces the wrench (and no roll/pitch).
    #[test]
    fn reproduces_wrench_within_limits(w in wrench(6.0, 1.0)) {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        let out = a.allocate_settled(&w).unwrap();
        prop_assume!(out.scale == 1.0);
        let (force, torque) = produced(&a, &out.thrust_n, &out.angle_rad);
        prop_assert!((force - w.force_in_body_n).norm() < 1e-9, "{force} vs {:?}", w);
        prop_assert!((torque.z - w.yaw_torque_nm).abs() < 1e-9);
        prop_assert!(torque.x.abs() < 1e-9 && torque.y.abs() < 1e-9);
        for t in out.thrust_n { prop_assert!(t.abs() <= 4.0 + 1e-12); }
        for (i, ang) in out.angle_rad.iter().enumerate() {
            let lim = if i % 2 == 0 { a.geometry().azimuth_limit_rad } else { a.geometry().elevation_limit_rad };
            prop_assert!(ang.abs() <= lim + 1e-12);
        }
    }

    /// Beyond the limits the produced wrench is the request scaled by the reported factor:
    /// parallel to it, and some thruster is exactly at its limit.
    #[test]
    fn saturated_is_parallel(w in wrench(200.0, 40.0)) {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        let out = a.allocate_settled(&w).unwrap();
        prop_assume!(out.saturated());
        let (force, torque) = produced(&a, &out.thrust_n, &out.angle_rad);
        let want = w.scaled(out.scale);
        prop_assert!((force - want.force_in_body_n).norm() < 1e-9);
        prop_assert!((torque.z - want.yaw_torque_nm).abs() < 1e-9);
        // Parallel as a 4-vector: (F, τ) = s (F_req, τ_req) with 0 < s < 1.
        let got = nalgebra::Vector4::new(force.x, force.y, force.z, torque.z);
        let req = nalgebra::Vector4::new(w.force_in_body_n.x, w.force_in_body_n.y, w.force_in_body_n.z, w.yaw_torque_nm);
        let cos = got.dot(&req) / (got.norm() * req.norm());
        prop_assert!(cos > 1.0 - 1e-9, "cos = {cos}");
        prop_assert!(out.scale > 0.0 && out.scale < 1.0);
        let biggest = out.thrust_n.iter().fold(0.0_f64, |m, t| m.max(t.abs()));
        prop_assert!((biggest - 4.0).abs() < 1e-9, "biggest thrust {biggest}");
    }

    /// Over a random sequence of requests, no servo moves faster than its rate limit, angles
    /// stay in range, thrust stays in range, and a thruster never pushes against its share.
    #[test]
    fn rate_limits_respected(seq in prop::collection::vec(wrench(20.0, 3.0), 1..40), dt in 0.005..0.1f64) {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        let g = a.geometry().clone();
        let mut prev = a.angles_rad();
        for w in &seq {
            let out = a.allocate(w, dt).unwrap();
            for i in 0..8 {
                prop_assert!((out.angle_rad[i] - prev[i]).abs() <= g.servo_rate_rad_s * dt + 1e-12);
                let lim = if i % 2 == 0 { g.azimuth_limit_rad } else { g.elevation_limit_rad };
                prop_assert!(out.angle_rad[i].abs() <= lim + 1e-12);
            }
            for t in out.thrust_n { prop_assert!(t.abs() <= g.max_thrust_n + 1e-12); }
            let (forces, _) = a.solve(w).unwrap();
            for k in 0..4 {
                let axis = hal::geometry::thrust_axis(out.angle_rad[2 * k], out.angle_rad[2 * k + 1]);
                prop_assert!((axis * out.thrust_n[k]).dot(&forces[k]) >= -1e-12);
            }
            prev = out.angle_rad;
        }
    }

    /// Holding one request, the rate-limited allocation converges to the settled one.
    #[test]
    fn rate_limited_converges(w in wrench(6.0, 1.0)) {
        let mut a = Allocator::new(Geometry::default()).unwrap();
        let mut last = None;
        // π rad at 4 rad/s and 20 ms per step: at most 40 steps.
        for _ in 0..60 { last = Some(a.allocate(&w, 0.02).unwrap()); }
        let out = last.unwrap();
        prop_assert!(!out.slewing);
        let (force, torque) = produced(&a, &out.thrust_n, &out.angle_rad);
        let want = w.scaled(out.scale);
        prop_assert!((force - want.force_in_body_n).norm() < 1e-9);
        prop_assert!((torque.z - want.yaw_torque_nm).abs() < 1e-9);
    }
}

#[test]
fn small_reversals_do_not_flip_servos() {
    // Forward then backward: reversing thrust is free, turning the servos is not.
    let mut a = Allocator::new(Geometry::default()).unwrap();
    let fwd = a
        .allocate_settled(&Wrench::new(Vector3::new(2.0, 0.0, 0.0), 0.0))
        .unwrap();
    let back = a
        .allocate(&Wrench::new(Vector3::new(-2.0, 0.0, 0.0), 0.0), 0.02)
        .unwrap();
    assert_eq!(fwd.angle_rad, back.angle_rad);
    assert!(
        back.thrust_n.iter().all(|t| (*t + 0.5).abs() < 1e-12),
        "{back:?}"
    );
}
