//! Dynamics against closed-form solutions of the drag ODEs.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use driver::allocation::Allocator;
use hal::geometry::Geometry;
use nalgebra::Vector3;
use sim_backend::current::CurrentConfig;
use sim_backend::dynamics::{Dynamics, RigidState, Wrench};
use sim_backend::imu_model::ImuConfig;
use sim_backend::{Bounds, SimConfig, SurParams, World};

const DT: f64 = 0.01;

/// v(t) from rest under constant force F: m dv/dt = F - k v^2 - b v.
fn spin_up(m: f64, k: f64, b: f64, f: f64, t: f64) -> f64 {
    let disc = (b * b + 4.0 * k * f).sqrt();
    let v1 = (-b + disc) / (2.0 * k);
    let v2 = (-b - disc) / (2.0 * k);
    let lambda = k * (v1 - v2) / m;
    let r = (v1 / v2) * (-lambda * t).exp();
    (v1 - r * v2) / (1.0 - r)
}

/// v(t) coasting from v0: m dv/dt = -k v^2 - b v.
fn coast(m: f64, k: f64, b: f64, v0: f64, t: f64) -> f64 {
    let u = (1.0 / v0 + k / b) * (b * t / m).exp() - k / b;
    1.0 / u
}

fn push_x(f: f64) -> Wrench {
    Wrench {
        force_in_body_n: Vector3::new(f, 0.0, 0.0),
        torque_z_n_m: 0.0,
    }
}

#[test]
fn spin_up_and_terminal_speed_match_closed_form() {
    let p = SurParams::default();
    let d = Dynamics::new(&p);
    let (m, k, b) = (
        p.effective_mass_kg(),
        p.quadratic_drag_kg_m(),
        p.linear_drag_n_s_m,
    );
    for f in [0.5, 4.0, 16.0] {
        let mut s = RigidState::default();
        let mut worst: f64 = 0.0;
        // 200 s: at least 30 time constants 1 / lambda even for the weakest push.
        for i in 1..=20_000 {
            s = d.step_rk4(&s, &push_x(f), &Vector3::zeros(), DT);
            let exact = spin_up(m, k, b, f, i as f64 * DT);
            worst = worst.max((s.velocity_in_world_m_s.x - exact).abs());
        }
        assert!(worst < 1e-8, "F={f}: worst velocity error {worst}");
        let vt = p.terminal_speed_m_s(f);
        assert!((s.velocity_in_world_m_s.x - vt).abs() < 1e-6 * vt, "F={f}");
        // The balance itself: F = 1/2 rho Cd A v^2 + b v.
        let drag = 0.5 * 1000.0 * 0.47 * std::f64::consts::PI * 0.04 * vt * vt + b * vt;
        assert!((drag - f).abs() < 1e-9);
        assert!(s.velocity_in_world_m_s.y.abs() < 1e-15 && s.yaw_rate_rad_s == 0.0);
    }
}

#[test]
fn coast_down_matches_closed_form() {
    let p = SurParams::default();
    let d = Dynamics::new(&p);
    let (m, k, b) = (
        p.effective_mass_kg(),
        p.quadratic_drag_kg_m(),
        p.linear_drag_n_s_m,
    );
    let v0 = 0.5;
    let mut s = RigidState {
        velocity_in_world_m_s: Vector3::new(0.0, v0, 0.0),
        ..RigidState::default()
    };
    let mut x_exact = 0.0;
    let mut prev = v0;
    for i in 1..=3000 {
        s = d.step_rk4(&s, &Wrench::default(), &Vector3::zeros(), DT);
        let t = i as f64 * DT;
        let exact = coast(m, k, b, v0, t);
        assert!((s.velocity_in_world_m_s.y - exact).abs() < 1e-9, "t={t}");
        x_exact += 0.5 * (prev + exact) * DT;
        prev = exact;
    }
    // Distance coasted (trapezoid of the exact velocity) agrees to the trapezoid's error.
    assert!((s.position_in_world_m.y - x_exact).abs() < 1e-5);
    assert!(s.velocity_in_world_m_s.y > 0.0 && s.velocity_in_world_m_s.y < 0.1);
}

#[test]
fn vertical_motion_has_the_same_drag() {
    let p = SurParams::default();
    let d = Dynamics::new(&p);
    let w = Wrench {
        force_in_body_n: Vector3::new(0.0, 0.0, -2.0),
        torque_z_n_m: 0.0,
    };
    let mut s = RigidState::default();
    for _ in 0..6000 {
        s = d.step_rk4(&s, &w, &Vector3::zeros(), DT);
    }
    assert!((s.velocity_in_world_m_s.z - p.terminal_speed_m_s(-2.0)).abs() < 1e-8);
}

#[test]
fn yaw_spin_down_matches_closed_form() {
    let p = SurParams::default();
    let d = Dynamics::new(&p);
    let (i, kr, br) = (
        p.effective_yaw_inertia_kg_m2(),
        p.yaw_quadratic_drag_n_m_s2,
        p.yaw_linear_drag_n_m_s,
    );
    let r0 = 2.0;
    let mut s = RigidState {
        yaw_rate_rad_s: r0,
        ..RigidState::default()
    };
    let mut unwrapped = 0.0;
    for n in 1..=4000 {
        let before = s.heading_rad;
        s = d.step_rk4(&s, &Wrench::default(), &Vector3::zeros(), DT);
        unwrapped += sim_backend::dynamics::wrap_angle_rad(s.heading_rad - before);
        let exact = coast(i, kr, br, r0, n as f64 * DT);
        assert!((s.yaw_rate_rad_s - exact).abs() < 1e-9);
    }
    // Total turn: integral of the exact rate, ln form: (I/k) ln(1 + k r0 (1 - e^{-bt/I}) / b).
    let t = 40.0;
    let total = (i / kr) * (1.0 + kr * r0 * (1.0 - (-br * t / i).exp()) / br).ln();
    assert!((unwrapped - total).abs() < 1e-6, "{unwrapped} vs {total}");
}

#[test]
fn yaw_terminal_rate_under_constant_torque() {
    let p = SurParams::default();
    let d = Dynamics::new(&p);
    let tau = 0.1;
    let w = Wrench {
        force_in_body_n: Vector3::zeros(),
        torque_z_n_m: tau,
    };
    let mut s = RigidState::default();
    for _ in 0..10_000 {
        s = d.step_rk4(&s, &w, &Vector3::zeros(), DT);
    }
    let (kr, br) = (p.yaw_quadratic_drag_n_m_s2, p.yaw_linear_drag_n_m_s);
    let r = (-br + (br * br + 4.0 * kr * tau).sqrt()) / (2.0 * kr);
    assert!((s.yaw_rate_rad_s - r).abs() < 1e-8);
}

fn calm_world() -> World {
    let cfg = SimConfig {
        bounds: Bounds::OpenWater,
        water_depth_m: None,
        current: CurrentConfig::still(),
        imu: ImuConfig::perfect(),
        ..SimConfig::default()
    }
    .with_grid_robots(1, 1.0);
    World::new(cfg).unwrap()
}

#[test]
fn world_thrusters_reach_terminal_speed() {
    let mut w = calm_world();
    // Four thrusters pointing forward, 1 N each: 4 N along body x.
    w.set_thrust_command(0, [1.0; 4]).unwrap();
    w.set_servo_command(0, [0.0; 8]).unwrap();
    w.run_until(90_000_000);
    let s = w.truth().robots[0].state;
    let vt = w.config().params.terminal_speed_m_s(4.0);
    assert!(
        (s.velocity_in_world_m_s.x - vt).abs() < 1e-6,
        "{} vs {vt}",
        s.velocity_in_world_m_s.x
    );
    assert!(s.velocity_in_world_m_s.y.abs() < 1e-9 && s.yaw_rate_rad_s.abs() < 1e-9);
}

#[test]
fn world_allocated_yaw_torque_spins_at_the_closed_form_rate() {
    let mut w = calm_world();
    let mut alloc = Allocator::new(Geometry::default()).unwrap();
    let tau = 0.2;
    let out = alloc
        .allocate_settled(&driver::allocation::Wrench::new(Vector3::zeros(), tau))
        .unwrap();
    w.set_thrust_command(0, out.thrust_n).unwrap();
    w.set_servo_command(0, out.angle_rad).unwrap();
    w.run_until(60_000_000);
    let s = w.truth().robots[0].state;
    let p = &w.config().params;
    let (kr, br) = (p.yaw_quadratic_drag_n_m_s2, p.yaw_linear_drag_n_m_s);
    let r = (-br + (br * br + 4.0 * kr * tau).sqrt()) / (2.0 * kr);
    assert!(
        (s.yaw_rate_rad_s - r).abs() < 1e-6,
        "{} vs {r}",
        s.yaw_rate_rad_s
    );
    assert!(
        s.velocity_in_world_m_s.norm() < 1e-9,
        "pure torque does not translate"
    );
}

#[test]
fn thruster_lag_delays_the_response() {
    let mut w = calm_world();
    w.set_thrust_command(0, [1.0; 4]).unwrap();
    w.step();
    // After one 10 ms step with a 0.1 s lag only ~10 % of the thrust acts.
    let a = w.robot(0).unwrap().actuators.thrust_n[0];
    assert!((a - (1.0 - (-0.1f64).exp())).abs() < 1e-12);
}
