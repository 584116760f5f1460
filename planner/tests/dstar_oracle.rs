//! Property tests: after every change and every replan, D* Lite's path is valid and as
//! short as A*'s (exact fixed-point cost) and as an independent f64 Dijkstra's (1e-9 rel).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use planner::astar::{AStar, TieBreak};
use planner::graph::NodeId;
use planner::grid::{Grid, GridConfig};
use planner::grid_planner::{GridPlanner, Plan, PlanStatus};
use planner::inflation::Circle;
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Op {
    /// Toggle a batch of cells' wall bits.
    Toggle(Vec<(u8, u8)>),
    /// Move the robot k cells along its current path.
    Step(u8),
    /// Put the robot on an arbitrary cell.
    Jump(u8, u8),
    /// New goal.
    Goal(u8, u8),
    /// Add or move a circular obstacle (id, centre in tenths of a cell, radius in tenths).
    Circle(u8, u16, u16, u8),
    RemoveCircle(u8),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => prop::collection::vec((any::<u8>(), any::<u8>()), 1..6).prop_map(Op::Toggle),
        4 => (1u8..5).prop_map(Op::Step),
        1 => (any::<u8>(), any::<u8>()).prop_map(|(x, y)| Op::Jump(x, y)),
        1 => (any::<u8>(), any::<u8>()).prop_map(|(x, y)| Op::Goal(x, y)),
        2 => (0u8..4, any::<u16>(), any::<u16>(), 0u8..25).prop_map(|(i, x, y, r)| Op::Circle(i, x, y, r)),
        1 => (0u8..4).prop_map(Op::RemoveCircle),
    ]
}

/// Checks one plan against A* and Dijkstra on the planner's current grid.
fn check(p: &GridPlanner, plan: &Plan, astar: &mut AStar) -> Result<(), TestCaseError> {
    let g = p.grid();
    let (start, goal) = (p.start().unwrap(), p.goal().unwrap());
    let expected = if start == goal {
        PlanStatus::AtGoal
    } else if !g.is_free(goal) {
        PlanStatus::GoalBlocked
    } else if !g.is_free(start) {
        PlanStatus::StartBlocked
    } else if astar.search(g, start, goal).is_none() {
        PlanStatus::NoPath
    } else {
        PlanStatus::Ok
    };
    prop_assert_eq!(plan.status, expected);
    let blocked: Vec<bool> = (0..g.num_cells() as NodeId)
        .map(|c| !g.is_free(c))
        .collect();
    let dij = common::dijkstra::shortest(
        &blocked,
        g.width() as usize,
        g.height() as usize,
        start as usize,
        goal as usize,
    );
    match plan.status {
        PlanStatus::Ok => {
            let a = astar.search(g, start, goal).unwrap();
            prop_assert_eq!(plan.cost, a.cost, "D* Lite cost differs from A*");
            let a2 = AStar::with_tie_break(TieBreak::SmallerG)
                .search(g, start, goal)
                .unwrap();
            prop_assert_eq!(a2.cost, a.cost, "A* tie-breaks disagree");
            let len =
                common::check_path(g, &plan.cells, start, goal).map_err(TestCaseError::fail)?;
            prop_assert!((len - plan.length_cells).abs() < 1e-12);
            let d = dij.unwrap();
            prop_assert!(
                common::rel_diff(len, d) <= 1e-9,
                "D* Lite {} vs Dijkstra {}",
                len,
                d
            );
        }
        PlanStatus::NoPath => prop_assert!(dij.is_none()),
        _ => {}
    }
    Ok(())
}

fn run(
    w: u32,
    h: u32,
    walls: Vec<bool>,
    s: (u8, u8),
    gl: (u8, u8),
    ops: Vec<Op>,
) -> Result<(), TestCaseError> {
    let cfg = GridConfig {
        x_min_m: 0.0,
        x_max_m: f64::from(w),
        y_min_m: 0.0,
        y_max_m: f64::from(h),
        resolution_m: 1.0,
        robot_radius_m: 0.3,
        safety_margin_m: 0.1,
    };
    let mut grid = Grid::new(&cfg).unwrap();
    for (i, &b) in walls.iter().take(grid.num_cells()).enumerate() {
        grid.set_wall(i as NodeId, b);
    }
    let at = |grid: &Grid, (x, y): (u8, u8)| grid.index(u32::from(x) % w, u32::from(y) % h);
    let mut p = GridPlanner::new(grid);
    let (s, gl) = (at(p.grid(), s), at(p.grid(), gl));
    p.set_start(Some(s));
    p.set_goal(Some(gl));
    let mut astar = AStar::new();
    let mut plan = p.plan().unwrap();
    check(&p, &plan, &mut astar)?;
    for op in ops {
        match op {
            Op::Toggle(cells) => {
                for c in cells {
                    let id = at(p.grid(), c);
                    let wall = p.grid().is_wall(id);
                    p.grid_mut().set_wall(id, !wall);
                }
            }
            Op::Step(k) => {
                if plan.status == PlanStatus::Ok {
                    let i = usize::from(k).min(plan.cells.len() - 1);
                    p.set_start(Some(plan.cells[i]));
                }
            }
            Op::Jump(x, y) => {
                let id = at(p.grid(), (x, y));
                p.set_start(Some(id));
            }
            Op::Goal(x, y) => {
                let id = at(p.grid(), (x, y));
                p.set_goal(Some(id));
            }
            Op::Circle(id, x, y, r) => {
                let c = Circle {
                    x_m: f64::from(x % (w as u16 * 10)) / 10.0,
                    y_m: f64::from(y % (h as u16 * 10)) / 10.0,
                    radius_m: f64::from(r) / 10.0,
                };
                p.grid_mut().upsert_circle(u64::from(id), c).unwrap();
            }
            Op::RemoveCircle(id) => {
                p.grid_mut().remove_circle(u64::from(id));
            }
        }
        plan = p.plan().unwrap();
        check(&p, &plan, &mut astar)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn dstar_matches_astar_and_dijkstra_after_every_change(
        w in 3u32..22,
        h in 3u32..22,
        density in 0.0f64..0.45,
        seed in any::<u64>(),
        s in (any::<u8>(), any::<u8>()),
        gl in (any::<u8>(), any::<u8>()),
        ops in prop::collection::vec(op(), 1..40),
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let walls: Vec<bool> = (0..w * h).map(|_| rng.gen_bool(density)).collect();
        run(w, h, walls, s, gl, ops)?;
    }

    /// Open grids (no walls at first): every first key component ties along whole fronts.
    #[test]
    fn tie_heavy_open_grids(
        w in 10u32..40,
        h in 10u32..40,
        s in (any::<u8>(), any::<u8>()),
        gl in (any::<u8>(), any::<u8>()),
        ops in prop::collection::vec(prop_oneof![3 => (1u8..4).prop_map(Op::Step), 1 => prop::collection::vec((any::<u8>(), any::<u8>()), 1..3).prop_map(Op::Toggle)], 1..30),
    ) {
        run(w, h, vec![false; (w * h) as usize], s, gl, ops)?;
    }
}
