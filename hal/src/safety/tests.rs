//! The safety layer's rules, each shown acting and not acting, on a kinematic robot that
//! takes the filtered velocity at once (the barrier holds for that robot exactly).

use super::*;

const DT_S: f64 = 0.02;

fn layer() -> SafetyLayer {
    SafetyLayer::new(0, SafetyConfig::default())
}

fn v3(x: f64, y: f64) -> Vector3<f64> {
    Vector3::new(x, y, 0.0)
}

fn xy(v: Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// Gap between the hull of a robot at `p` and a pillar.
fn pillar_gap(p: Vector2<f64>, c: Vector2<f64>, r: f64) -> f64 {
    (c - p).norm() - r - SafetyConfig::default().hull_radius_m
}

#[test]
fn a_robot_passing_a_pillar_at_the_planners_margin_is_not_slowed() {
    let mut s = layer();
    // Pillar of 0.5 m centred 0.8 m north: 0.1 m of water (the planner's default margin).
    s.observe_obstacle(1, Vector2::new(0.0, 0.8), 0.5, 0);
    for x in [-1.0, -0.3, 0.0, 0.3, 1.0] {
        let p = Vector2::new(x, 0.0);
        let wish = v3(0.3, 0.0);
        // At x = 0 the motion is exactly tangential; before it the robot closes in a little
        // (allowed while the gap exceeds the layer's own 0.05 m margin), after it it leaves.
        let got = s.filter(0, p, wish);
        if x >= 0.0 {
            assert_eq!(got, wish, "slowed at x = {x}");
        }
    }
    assert_eq!(s.counters().monitor_stops, 0);
}

#[test]
fn a_robot_driven_at_a_pillar_stops_outside_the_margin() {
    let mut s = layer();
    let c = Vector2::new(3.0, 0.0);
    s.observe_obstacle(1, c, 0.5, 0);
    let mut p = Vector2::zeros();
    let mut min_gap = f64::INFINITY;
    for _ in 0..5000 {
        let v = s.filter(0, p, v3(0.3, 0.0));
        p += xy(v) * DT_S;
        min_gap = min_gap.min(pillar_gap(p, c, 0.5));
    }
    let margin = SafetyConfig::default().obstacle_margin_m;
    assert!(min_gap >= margin - 1e-3, "gap {min_gap}");
    assert!(min_gap < margin + 0.01, "stopped early, gap {min_gap}");
    assert!(s.counters().obstacle_limited > 0);
}

#[test]
fn a_robot_inside_the_margin_backs_out() {
    let mut s = layer();
    // 0.01 m of water: inside the 0.05 m margin.
    s.observe_obstacle(1, Vector2::new(0.71, 0.0), 0.5, 0);
    let v = s.filter(0, Vector2::zeros(), v3(0.0, 0.0));
    assert!(v.x < 0.0, "{v}");
    assert!(v.norm() <= SafetyConfig::default().max_escape_m_s + 1e-12);
}

#[test]
fn the_collision_monitor_removes_any_approach_within_the_stop_gap() {
    // 0.01 m of water and a wish to push straight in. A barrier without margin and with a
    // very slow time constant still allows a creeping approach; the monitor removes it.
    let cfg = SafetyConfig {
        obstacle_margin_m: 0.0,
        time_constant_s: 1e6,
        ..SafetyConfig::default()
    };
    let mut weak = SafetyLayer::new(0, cfg);
    weak.observe_obstacle(1, Vector2::new(0.71, 0.0), 0.5, 0);
    let v = weak.filter(0, Vector2::zeros(), v3(0.3, 0.2));
    assert!(v.x.abs() < 1e-12, "{v}");
    assert!(v.y > 0.0, "sliding along the pillar is still allowed: {v}");
    assert_eq!(weak.counters().monitor_stops, 1);
}

#[test]
fn two_cooperating_teammates_head_on_keep_the_margin_between_them() {
    let mut a = SafetyLayer::new(0, SafetyConfig::default());
    let mut b = SafetyLayer::new(1, SafetyConfig::default());
    let (mut pa, mut pb) = (Vector2::new(0.0, 0.0), Vector2::new(3.0, 0.05));
    let (mut va, mut vb) = (Vector2::zeros(), Vector2::zeros());
    let mut min_gap = f64::INFINITY;
    for k in 0..4000 {
        let t = k * 20_000;
        a.observe_teammate(1, t, pb, vb);
        b.observe_teammate(0, t, pa, va);
        va = xy(a.filter(t, pa, v3(0.25, 0.0)));
        vb = xy(b.filter(t, pb, v3(-0.25, 0.0)));
        pa += va * DT_S;
        pb += vb * DT_S;
        min_gap = min_gap.min((pb - pa).norm() - 0.4);
    }
    let margin = SafetyConfig::default().teammate_margin_m;
    assert!(min_gap >= margin - 0.01, "hull gap {min_gap}");
    assert!(a.counters().teammate_limited > 0 && b.counters().teammate_limited > 0);
}

#[test]
fn a_faulty_or_stale_teammate_gets_the_full_share() {
    let wish = v3(0.45, 0.0);
    let speed_toward = |faulty: bool, pose_utime: i64| {
        let mut s = layer();
        s.observe_teammate(1, pose_utime, Vector2::new(1.0, 0.0), Vector2::zeros());
        if faulty {
            s.set_faulty([1]);
        }
        s.filter(2_000_000, Vector2::zeros(), wish).x
    };
    let cooperating = speed_toward(false, 2_000_000);
    let faulty = speed_toward(true, 2_000_000);
    let stale = speed_toward(false, 0);
    // Gap 0.6 m, margin 0.1: cooperating may close at 0.5 * 0.5 / 1.5, non-cooperating at
    // 0.5 / 1.5 (it will not move out of the way).
    assert!((cooperating - 0.25 / 1.5).abs() < 1e-9, "{cooperating}");
    assert!((faulty - 0.5 / 1.5).abs() < 1e-9, "{faulty}");
    assert_eq!(faulty, stale);
    // A teammate moving away at 0.2 m/s (fresh pose) lets the robot follow that much faster.
    let mut s = layer();
    s.observe_teammate(1, 0, Vector2::new(1.0, 0.0), Vector2::new(0.2, 0.0));
    let v = s.filter(0, Vector2::zeros(), wish).x;
    assert!((v - (0.2 + 0.25 / 1.5)).abs() < 1e-9, "{v}");
}

#[test]
fn far_neighbours_and_a_disabled_layer_change_nothing() {
    let mut s = layer();
    s.observe_obstacle(1, Vector2::new(10.0, 0.0), 0.5, 0);
    s.observe_teammate(1, 0, Vector2::new(0.0, 8.0), Vector2::zeros());
    let wish = v3(0.3, 0.1);
    assert_eq!(s.filter(0, Vector2::zeros(), wish), wish);
    let mut off = SafetyLayer::new(
        0,
        SafetyConfig {
            enabled: false,
            ..SafetyConfig::default()
        },
    );
    off.observe_obstacle(1, Vector2::new(0.6, 0.0), 0.5, 0);
    assert_eq!(off.filter(0, Vector2::zeros(), wish), wish);
    assert_eq!(s.counters(), SafetyCounters::default());
}

#[test]
fn boxed_in_between_two_pillars_is_counted_and_does_the_least_harm() {
    let mut s = layer();
    // 0.01 m of water on both sides: each margin demands backing away from the other.
    s.observe_obstacle(1, Vector2::new(0.71, 0.0), 0.5, 0);
    s.observe_obstacle(2, Vector2::new(-0.71, 0.0), 0.5, 0);
    let v = s.filter(0, Vector2::zeros(), v3(0.3, 0.0));
    assert_eq!(s.counters().boxed_in, 1);
    assert!(v.x.abs() < 1e-9, "{v}");
}

#[test]
fn bad_inputs_are_ignored_and_own_pose_is_not_a_teammate() {
    let mut s = layer();
    s.observe_obstacle(1, Vector2::new(f64::NAN, 0.0), 0.5, 0);
    s.observe_obstacle(2, Vector2::new(0.8, 0.0), -1.0, 0);
    s.observe_teammate(0, 0, Vector2::new(0.5, 0.0), Vector2::zeros());
    s.observe_teammate(1, 0, Vector2::new(0.5, f64::INFINITY), Vector2::zeros());
    let wish = v3(0.3, 0.0);
    assert_eq!(s.filter(0, Vector2::zeros(), wish), wish);
    // An older pose never replaces a newer one.
    s.observe_teammate(1, 10, Vector2::new(5.0, 0.0), Vector2::zeros());
    s.observe_teammate(1, 5, Vector2::new(0.6, 0.0), Vector2::zeros());
    assert_eq!(s.filter(10, Vector2::zeros(), wish), wish);
}

#[test]
fn the_config_is_validated() {
    assert!(SafetyConfig::default().validate().is_ok());
    let bad = SafetyConfig {
        time_constant_s: 0.0,
        ..SafetyConfig::default()
    };
    assert!(bad.validate().is_err());
    let nan = SafetyConfig {
        obstacle_margin_m: f64::NAN,
        ..SafetyConfig::default()
    };
    assert!(nan.validate().is_err());
}
