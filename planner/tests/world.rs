//! The world TOML of `shoal plan --scenario`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;

use planner::grid_planner::PlanStatus;
use planner::world::World;

fn fixture() -> World {
    World::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/world.toml")).unwrap()
}

#[test]
fn fixture_world_plans_around_its_obstacles() {
    let w = fixture();
    assert_eq!(w.obstacles.len(), 2);
    let (gp, plan) = w.plan().unwrap();
    assert_eq!(plan.status, PlanStatus::Ok);
    let g = gp.grid();
    assert_eq!((g.width(), g.height()), (80, 40));
    // Straight line is 16.1 m; the 2 m obstacle in the middle forces a detour.
    let len_m = plan.length_cells * g.resolution_m();
    assert!(len_m > 16.5 && len_m < 20.0, "{len_m}");
    let inflated = [(0.0, 0.0, 2.0 + 0.25), (4.0, -2.5, 1.0 + 0.25)];
    for &c in &plan.cells {
        let (x, y) = g.center_m(c);
        for (ox, oy, r) in inflated {
            assert!(
                (x - ox).hypot(y - oy) > r,
                "cell centre ({x}, {y}) within an inflated obstacle"
            );
        }
    }
    assert_eq!(
        g.cell_at(w.start_m[0], w.start_m[1]),
        plan.cells.first().copied()
    );
    assert_eq!(
        g.cell_at(w.goal_m[0], w.goal_m[1]),
        plan.cells.last().copied()
    );
}

#[test]
fn bad_worlds_are_rejected_with_the_file_name() {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/world.toml"),
    )
    .unwrap();
    for (what, text) in [
        (
            "negative radius",
            base.replace("radius_m = 1.0", "radius_m = -1.0"),
        ),
        (
            "NaN start",
            base.replace("start_m = [-8.0, -1.0]", "start_m = [nan, -1.0]"),
        ),
        (
            "zero resolution",
            base.replace("resolution_m = 0.25", "resolution_m = 0.0"),
        ),
        ("unknown key", base.replace("[grid]", "colour = 3\n[grid]")),
        ("missing goal", base.replace("goal_m = [8.0, 1.0]", "")),
    ] {
        let e = World::from_toml_str("bad.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml"), "{what}: {e}");
    }
}

#[test]
fn start_inside_an_obstacle_is_start_blocked() {
    let mut w = fixture();
    w.start_m = [0.5, 0.5];
    assert_eq!(w.plan().unwrap().1.status, PlanStatus::StartBlocked);
    w.start_m = [-8.0, -1.0];
    w.goal_m = [4.0, -2.5];
    assert_eq!(w.plan().unwrap().1.status, PlanStatus::GoalBlocked);
    w.goal_m = [40.0, 0.0];
    assert_eq!(
        w.plan().unwrap().1.status,
        PlanStatus::GoalBlocked,
        "goal outside the grid"
    );
}
