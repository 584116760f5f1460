//! The safety layer's rules, each shown acting and not acting, on a kinematic robot that
//! takes the filtered velocity at once (the barrier holds for that robot exactly).

use super::*;

const DT_S: f64 = 0.02;

fn layer() -> SafetyLayer {
    SafetyLayer::new(0, SafetyConfig::default())
}

/// A robot at rest at `p`, its estimate good to `std_m`.
fn at(p: Vector2<f64>, std_m: f64) -> OwnState {
    OwnState {
        position_m: p,
        velocity_m_s: Vector2::zeros(),
        position_std_m: std_m,
    }
}

/// A robot at `p` moving at `v` (the kinematic robot of these tests takes its velocity at
/// once), its estimate exact.
fn moving(p: Vector2<f64>, v: Vector2<f64>) -> OwnState {
    OwnState {
        position_m: p,
        velocity_m_s: v,
        position_std_m: 0.0,
    }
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
        let got = s.filter(0, &at(p, 0.0), wish);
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
    let (mut p, mut v) = (Vector2::zeros(), Vector2::zeros());
    let mut min_gap = f64::INFINITY;
    for _ in 0..5000 {
        v = xy(s.filter(0, &moving(p, v), v3(0.3, 0.0)));
        p += v * DT_S;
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
    let v = s.filter(0, &at(Vector2::zeros(), 0.0), v3(0.0, 0.0));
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
    let v = weak.filter(0, &at(Vector2::zeros(), 0.0), v3(0.3, 0.2));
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
        a.observe_teammate(1, t, pb, vb, 0.0);
        b.observe_teammate(0, t, pa, va, 0.0);
        va = xy(a.filter(t, &moving(pa, va), v3(0.25, 0.0)));
        vb = xy(b.filter(t, &moving(pb, vb), v3(-0.25, 0.0)));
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
        s.observe_teammate(1, pose_utime, Vector2::new(1.0, 0.0), Vector2::zeros(), 0.0);
        if faulty {
            s.set_faulty([1]);
        }
        s.filter(2_000_000, &at(Vector2::zeros(), 0.0), wish).x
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
    s.observe_teammate(1, 0, Vector2::new(1.0, 0.0), Vector2::new(0.2, 0.0), 0.0);
    let v = s.filter(0, &at(Vector2::zeros(), 0.0), wish).x;
    assert!((v - (0.2 + 0.25 / 1.5)).abs() < 1e-9, "{v}");
}

#[test]
fn a_teammate_closing_in_does_not_push_a_stopped_robot_unless_it_is_faulty() {
    // Robot 0 holds at its goal; robot 1 comes up from behind (west) at 0.3 m/s, 0.5 m of
    // water between the hulls. The cooperating one runs the same rule and slows itself, so
    // robot 0 is left where it is; a faulty one will not, so robot 0 gives way.
    let at_rest = |faulty: bool| {
        let mut s = layer();
        s.observe_teammate(1, 0, Vector2::new(-0.9, 0.0), Vector2::new(0.3, 0.0), 0.0);
        if faulty {
            s.set_faulty([1]);
        }
        s.filter(0, &at(Vector2::zeros(), 0.0), v3(0.0, 0.0))
    };
    assert_eq!(at_rest(false), v3(0.0, 0.0));
    let v = at_rest(true);
    // It closes at 0.3 m/s, braking that takes 0.3² / (2 · 0.15) = 0.3 m of the 0.4 m beyond
    // the margin, and the rest allows 0.1 / 1.5: robot 0 would have to give way at 0.23 m/s,
    // and does so at the escape cap.
    let cap = SafetyConfig::default().max_escape_m_s;
    assert!(cap < 0.3 - 0.1 / 1.5);
    assert!(
        (v.x - cap).abs() < 1e-9,
        "a faulty teammate is avoided: {v}"
    );
    // And the follower is the one held back: it may close at only half the allowed rate.
    let mut follower = SafetyLayer::new(1, SafetyConfig::default());
    follower.observe_teammate(0, 0, Vector2::zeros(), Vector2::zeros(), 0.0);
    let v = follower.filter(0, &at(Vector2::new(-0.9, 0.0), 0.0), v3(0.3, 0.0));
    assert!((v.x - 0.5 * 0.4 / 1.5).abs() < 1e-9, "{v}");
}

#[test]
fn a_line_closing_on_a_stopped_leader_keeps_the_margin_and_leaves_it_in_place() {
    // Kinematic leader at rest, follower driving at it at 0.3 m/s: the pair's gap stays
    // outside the margin and the leader never moves.
    let mut lead = SafetyLayer::new(0, SafetyConfig::default());
    let mut follow = SafetyLayer::new(1, SafetyConfig::default());
    let (pl, mut pf) = (Vector2::zeros(), Vector2::new(-2.0, 0.0));
    let mut vf = Vector2::zeros();
    let mut min_gap = f64::INFINITY;
    for k in 0..3000 {
        let t = k * 20_000;
        lead.observe_teammate(1, t, pf, vf, 0.0);
        follow.observe_teammate(0, t, pl, Vector2::zeros(), 0.0);
        assert_eq!(
            lead.filter(t, &at(pl, 0.0), v3(0.0, 0.0)),
            v3(0.0, 0.0),
            "step {k}"
        );
        vf = xy(follow.filter(t, &moving(pf, vf), v3(0.3, 0.0)));
        pf += vf * DT_S;
        min_gap = min_gap.min((pl - pf).norm() - 0.4);
    }
    let margin = SafetyConfig::default().teammate_margin_m;
    assert!(
        min_gap >= margin - 1e-3 && min_gap < margin + 0.01,
        "{min_gap}"
    );
}

#[test]
fn the_margin_grows_with_the_position_uncertainty() {
    // Driven at a pillar, the robot stops `uncertainty_sigmas` deviations further out.
    let c = Vector2::new(3.0, 0.0);
    let stop_gap = |std_m: f64| {
        let mut s = layer();
        s.observe_obstacle(1, c, 0.5, 0);
        let (mut p, mut v) = (Vector2::zeros(), Vector2::zeros());
        for _ in 0..5000 {
            let own = OwnState {
                velocity_m_s: v,
                ..at(p, std_m)
            };
            v = xy(s.filter(0, &own, v3(0.3, 0.0)));
            p += v * DT_S;
        }
        pillar_gap(p, c, 0.5)
    };
    let cfg = SafetyConfig::default();
    let sure = stop_gap(0.0);
    let unsure = stop_gap(0.02);
    assert!(
        (unsure - sure - cfg.uncertainty_sigmas * 0.02).abs() < 2e-3,
        "{sure} {unsure}"
    );
    // A lost estimate (infinite or NaN deviation) adds the cap, no more.
    for lost in [f64::INFINITY, f64::NAN, -1.0] {
        let g = stop_gap(lost);
        assert!(
            (g - sure - cfg.max_uncertainty_m).abs() < 2e-3,
            "{lost}: {g}"
        );
    }
    // Between teammates both deviations count: 3 cm and 4 cm make 5 cm.
    let pair_gap = |std_other: f64| {
        let mut s = layer();
        s.observe_teammate(1, 0, Vector2::new(3.0, 0.0), Vector2::zeros(), std_other);
        let (mut p, mut v) = (Vector2::zeros(), Vector2::zeros());
        for _ in 0..5000 {
            let own = OwnState {
                velocity_m_s: v,
                ..at(p, 0.03)
            };
            v = xy(s.filter(0, &own, v3(0.3, 0.0)));
            p += v * DT_S;
        }
        3.0 - p.x - 0.4
    };
    let g = pair_gap(0.04);
    let want = cfg.teammate_margin_m + cfg.uncertainty_sigmas * 0.05;
    assert!((g - want).abs() < 2e-3, "{g} vs {want}");
    // A teammate's negative deviation is not a pose.
    let mut s = layer();
    s.observe_teammate(1, 0, Vector2::new(0.5, 0.0), Vector2::zeros(), -0.1);
    assert_eq!(
        s.filter(0, &at(Vector2::zeros(), 0.0), v3(0.3, 0.0)),
        v3(0.3, 0.0)
    );
}

#[test]
fn a_fast_approach_is_braked_early_a_pass_beside_is_not() {
    // 0.5 m of water to a pillar dead ahead.
    let ahead = |velocity: Vector2<f64>, wish: Vector3<f64>| {
        let mut s = layer();
        s.observe_obstacle(1, Vector2::new(1.2, 0.0), 0.5, 0);
        s.filter(0, &moving(Vector2::zeros(), velocity), wish)
    };
    // At rest the robot may still close in; at 0.4 m/s toward it the braking distance
    // (0.53 m at 0.15 m/s²) uses up the gap: no approach at all.
    assert!(ahead(Vector2::zeros(), v3(0.4, 0.0)).x > 0.2);
    assert!(ahead(Vector2::new(0.4, 0.0), v3(0.4, 0.0)).x <= 0.0);
    // Moving beside it (north) at 0.4 m/s: nothing to brake, nothing changed.
    let wish = v3(0.0, 0.4);
    assert_eq!(ahead(Vector2::new(0.0, 0.4), wish), wish);
}

/// Closest hull gap of a robot with inertia driven at a pillar at 0.4 m/s from 3 m: a
/// velocity loop of 4 1/s whose acceleration is limited to 0.15 m/s² and which takes 0.3 s to
/// respond (a saturated SUR whose servos slew round to brake).
fn inertial_min_gap(cfg: SafetyConfig) -> f64 {
    let (accel, delay) = (0.15, 15);
    let mut s = SafetyLayer::new(0, cfg);
    let c = Vector2::new(3.8, 0.0);
    s.observe_obstacle(1, c, 0.5, 0);
    let (mut p, mut v) = (Vector2::zeros(), Vector2::new(0.4, 0.0));
    let mut min_gap = f64::INFINITY;
    let mut queue = std::collections::VecDeque::from(vec![v; delay + 1]);
    for _ in 0..3000 {
        queue.push_back(xy(s.filter(0, &moving(p, v), v3(0.4, 0.0))));
        let want = queue.pop_front().unwrap_or(v);
        let mut a = (want - v) * 4.0;
        if a.norm() > accel {
            a *= accel / a.norm();
        }
        v += a * DT_S;
        p += v * DT_S;
        min_gap = min_gap.min(pillar_gap(p, c, 0.5));
    }
    min_gap
}

#[test]
fn a_robot_with_inertia_stops_outside_the_margin_because_it_brakes_in_time() {
    let cfg = SafetyConfig::default();
    let gap = inertial_min_gap(cfg.clone());
    assert!(gap >= cfg.obstacle_margin_m - 5e-3, "gap {gap}");
    // Counted on to brake a thousand times harder, the layer leaves it too late.
    let late = inertial_min_gap(SafetyConfig {
        braking_decel_m_s2: 150.0,
        ..cfg.clone()
    });
    assert!(late < cfg.obstacle_margin_m - 0.02, "gap {late}");
}

#[test]
fn a_tanks_walls_are_kept_off_like_pillars() {
    let walls = SafetyLayer::new(
        0,
        SafetyConfig {
            walls_m: Some(([0.0, 0.0], [1.5, 2.5])),
            ..SafetyConfig::default()
        },
    );
    // Driven west at the x = 0 wall from the middle of the tank: it stops outside the margin.
    let mut s = walls.clone();
    let (mut p, mut v) = (Vector2::new(0.75, 1.25), Vector2::zeros());
    for _ in 0..5000 {
        v = xy(s.filter(0, &moving(p, v), v3(-0.1, 0.0)));
        p += v * DT_S;
    }
    let gap = p.x - SafetyConfig::default().hull_radius_m;
    let margin = SafetyConfig::default().obstacle_margin_m;
    assert!(gap >= margin - 1e-3 && gap < margin + 0.01, "gap {gap}");
    assert!(s.counters().obstacle_limited > 0);
    // Along the wall, or in open water (no walls): untouched.
    let mut s = walls.clone();
    let along = v3(0.0, 0.1);
    assert_eq!(s.filter(0, &at(Vector2::new(0.3, 1.25), 0.0), along), along);
    let mut open = layer();
    let west = v3(-0.1, 0.0);
    assert_eq!(
        open.filter(0, &at(Vector2::new(0.3, 1.25), 0.0), west),
        west
    );
    // Corners that do not make a tank are a configuration error.
    let bad = SafetyConfig {
        walls_m: Some(([1.0, 0.0], [0.5, 2.0])),
        ..SafetyConfig::default()
    };
    assert!(bad.validate().is_err());
}

#[test]
fn far_neighbours_and_a_disabled_layer_change_nothing() {
    let mut s = layer();
    s.observe_obstacle(1, Vector2::new(10.0, 0.0), 0.5, 0);
    s.observe_teammate(1, 0, Vector2::new(0.0, 8.0), Vector2::zeros(), 0.0);
    let wish = v3(0.3, 0.1);
    assert_eq!(s.filter(0, &at(Vector2::zeros(), 0.0), wish), wish);
    let mut off = SafetyLayer::new(
        0,
        SafetyConfig {
            enabled: false,
            ..SafetyConfig::default()
        },
    );
    off.observe_obstacle(1, Vector2::new(0.6, 0.0), 0.5, 0);
    assert_eq!(off.filter(0, &at(Vector2::zeros(), 0.0), wish), wish);
    assert_eq!(s.counters(), SafetyCounters::default());
}

#[test]
fn boxed_in_between_two_pillars_is_counted_and_does_the_least_harm() {
    let mut s = layer();
    // 0.01 m of water on both sides: each margin demands backing away from the other.
    s.observe_obstacle(1, Vector2::new(0.71, 0.0), 0.5, 0);
    s.observe_obstacle(2, Vector2::new(-0.71, 0.0), 0.5, 0);
    let v = s.filter(0, &at(Vector2::zeros(), 0.0), v3(0.3, 0.0));
    assert_eq!(s.counters().boxed_in, 1);
    assert!(v.x.abs() < 1e-9, "{v}");
}

#[test]
fn bad_inputs_are_ignored_and_own_pose_is_not_a_teammate() {
    let mut s = layer();
    s.observe_obstacle(1, Vector2::new(f64::NAN, 0.0), 0.5, 0);
    s.observe_obstacle(2, Vector2::new(0.8, 0.0), -1.0, 0);
    s.observe_teammate(0, 0, Vector2::new(0.5, 0.0), Vector2::zeros(), 0.0);
    s.observe_teammate(
        1,
        0,
        Vector2::new(0.5, f64::INFINITY),
        Vector2::zeros(),
        0.0,
    );
    let wish = v3(0.3, 0.0);
    assert_eq!(s.filter(0, &at(Vector2::zeros(), 0.0), wish), wish);
    // An older pose never replaces a newer one.
    s.observe_teammate(1, 10, Vector2::new(5.0, 0.0), Vector2::zeros(), 0.0);
    s.observe_teammate(1, 5, Vector2::new(0.6, 0.0), Vector2::zeros(), 0.0);
    assert_eq!(s.filter(10, &at(Vector2::zeros(), 0.0), wish), wish);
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
