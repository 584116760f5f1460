//! Scenario tests of the incremental behaviour: changes off the path, NO_PATH and back,
//! goal changes, blocked start/goal, and route following on tie-heavy open grids.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use planner::astar::AStar;
use planner::cost::{octile, DIAG, ORTHO};
use planner::dstar::DStarLite;
use planner::graph::Graph;
use planner::grid::Grid;
use planner::grid_planner::{GridPlanner, PlanStatus};

fn planner(w: u32, h: u32, start: (u32, u32), goal: (u32, u32)) -> GridPlanner {
    let g = Grid::with_size(w, h, 1.0).unwrap();
    let mut p = GridPlanner::new(g);
    let (s, t) = (
        p.grid().index(start.0, start.1),
        p.grid().index(goal.0, goal.1),
    );
    p.set_start(Some(s));
    p.set_goal(Some(t));
    p
}

fn wall(p: &mut GridPlanner, x: u32, y: u32, blocked: bool) {
    let id = p.grid().index(x, y);
    p.grid_mut().set_wall(id, blocked);
}

/// Fig. 2 of the paper: a change that does not touch the current search's relevant part
/// leaves the path as it was and costs (almost) no expansions, while A* repeats everything.
#[test]
fn change_off_the_path_keeps_path_and_costs_few_expansions() {
    let mut p = planner(40, 30, (2, 15), (37, 15));
    // A wall with a gap forces a detour through (20, 25).
    for y in 0..30 {
        if y != 25 {
            wall(&mut p, 20, y, true);
        }
    }
    let first = p.plan().unwrap();
    assert_eq!(first.status, PlanStatus::Ok);
    let initial_expansions = first.expansions;
    assert!(
        initial_expansions > 100,
        "initial search expanded {initial_expansions}"
    );

    // Far from the path: behind the goal, in the top corner.
    wall(&mut p, 39, 0, true);
    let far = p.plan().unwrap();
    assert_eq!(far.cells, first.cells);
    assert_eq!(
        far.expansions, 0,
        "a change far off the path expanded cells"
    );

    // Right next to the path but not on it, on the goal side of the wall.
    let beside = first
        .cells
        .iter()
        .map(|&c| p.grid().cell(c))
        .find(|&(x, _)| x == 30)
        .unwrap();
    let off = p.grid().index(beside.0, beside.1.saturating_sub(3));
    assert!(!first.cells.contains(&off));
    p.grid_mut().set_wall(off, true);
    let near = p.plan().unwrap();
    assert_eq!(near.cost, first.cost);
    assert_eq!(near.cells, first.cells);
    assert!(
        near.expansions <= 5,
        "a change beside the path expanded {} cells",
        near.expansions
    );

    let mut a = AStar::new();
    let start = p.start().unwrap();
    assert_eq!(
        a.search(p.grid(), start, p.goal().unwrap()).unwrap().cost,
        near.cost
    );
    assert!(
        a.expansions() > 20 * near.expansions.max(1),
        "A* expanded only {}",
        a.expansions()
    );
}

#[test]
fn no_path_then_path_reappears() {
    let mut p = planner(20, 10, (1, 5), (18, 5));
    for y in 0..10 {
        wall(&mut p, 10, y, true);
    }
    let blocked = p.plan().unwrap();
    assert_eq!(blocked.status, PlanStatus::NoPath);
    assert!(blocked.cells.is_empty());
    assert!(blocked.expansions > 0);
    // Again without changes: nothing left to expand, still NO_PATH.
    let again = p.plan().unwrap();
    assert_eq!((again.status, again.expansions), (PlanStatus::NoPath, 0));
    // The robot moves while there is no path; the map is kept.
    p.set_start(Some(p.grid().index(3, 2)));
    assert_eq!(p.plan().unwrap().status, PlanStatus::NoPath);
    // Open one cell at the bottom: a path through it reappears.
    wall(&mut p, 10, 0, false);
    let open = p.plan().unwrap();
    assert_eq!(open.status, PlanStatus::Ok);
    assert!(open.cells.contains(&p.grid().index(10, 0)));
    let a = AStar::new()
        .search(p.grid(), p.start().unwrap(), p.goal().unwrap())
        .unwrap();
    assert_eq!(open.cost, a.cost);
    // And closes again.
    wall(&mut p, 10, 0, true);
    assert_eq!(p.plan().unwrap().status, PlanStatus::NoPath);
}

#[test]
fn goal_change_reinitializes() {
    let mut p = planner(30, 30, (0, 0), (29, 29));
    for x in 5..25 {
        wall(&mut p, x, 15, true);
    }
    let first = p.plan().unwrap();
    assert_eq!(first.status, PlanStatus::Ok);
    p.set_start(Some(first.cells[5]));
    let new_goal = p.grid().index(29, 0);
    p.set_goal(Some(new_goal));
    let second = p.plan().unwrap();
    assert_eq!(second.status, PlanStatus::Ok);
    assert_eq!(second.cells.last(), Some(&new_goal));
    assert_eq!(second.cells.first(), Some(&first.cells[5]));
    let a = AStar::new()
        .search(p.grid(), first.cells[5], new_goal)
        .unwrap();
    assert_eq!(second.cost, a.cost);
    assert_eq!(p.dstar().unwrap().km(), 0, "km not reset with the goal");
    // Setting the same goal again does not restart the search.
    p.set_goal(Some(new_goal));
    assert_eq!(p.plan().unwrap().expansions, 0);
}

#[test]
fn statuses_for_degenerate_inputs() {
    let mut p = planner(10, 10, (3, 3), (3, 3));
    let at = p.plan().unwrap();
    assert_eq!(
        (at.status, at.cost, at.cells.len()),
        (PlanStatus::AtGoal, 0, 1)
    );

    p.set_goal(None);
    assert_eq!(p.plan().unwrap().status, PlanStatus::NoGoal);

    p.set_goal(Some(p.grid().index(8, 8)));
    wall(&mut p, 3, 3, true);
    assert_eq!(p.plan().unwrap().status, PlanStatus::StartBlocked);
    wall(&mut p, 3, 3, false);
    wall(&mut p, 8, 8, true);
    assert_eq!(p.plan().unwrap().status, PlanStatus::GoalBlocked);
    wall(&mut p, 8, 8, false);
    let ok = p.plan().unwrap();
    assert_eq!(ok.status, PlanStatus::Ok);
    assert_eq!(ok.cost, 5 * DIAG);

    p.set_start(None);
    assert_eq!(p.plan().unwrap().status, PlanStatus::StartBlocked);
    p.set_start(Some(10_000));
    assert_eq!(p.plan().unwrap().status, PlanStatus::StartBlocked);
}

/// The float-tie pitfall: on open grids many keys tie on k1. Walking the extracted path
/// one cell at a time and replanning after every step (with occasional changes) must
/// reach the goal in exactly the optimal number of steps, without loops.
#[test]
fn robot_follows_optimal_route_on_open_grid_with_ties() {
    for (start, goal) in [
        ((0, 0), (63, 40)),
        ((63, 0), (0, 63)),
        ((10, 50), (50, 10)),
        ((0, 31), (63, 31)),
    ] {
        let g = Grid::with_size(64, 64, 1.0).unwrap();
        let (s, t) = (g.index(start.0, start.1), g.index(goal.0, goal.1));
        let mut d = DStarLite::new(&g, s, t);
        d.compute_shortest_path(&g);
        assert_eq!(d.cost_to_goal(), octile(start, goal));
        let mut pos = s;
        let mut steps = 0;
        while pos != t {
            let path = d.path(&g).unwrap().unwrap();
            assert_eq!(
                path.cost,
                g.heuristic(pos, t),
                "non-optimal on the open grid"
            );
            pos = path.nodes[1];
            d.set_start(pos);
            d.compute_shortest_path(&g);
            steps += 1;
            assert!(steps <= 64, "robot loops");
        }
        let (dx, dy) = (start.0.abs_diff(goal.0), start.1.abs_diff(goal.1));
        assert_eq!(steps, dx.max(dy));
    }
}

/// A tie-heavy open grid where cells are blocked right in front of the robot as it walks:
/// every replan matches A* and the robot arrives.
#[test]
fn open_grid_with_obstacles_appearing_ahead() {
    let mut g = Grid::with_size(50, 50, 1.0).unwrap();
    let (s, t) = (g.index(0, 0), g.index(49, 49));
    let mut d = DStarLite::new(&g, s, t);
    d.compute_shortest_path(&g);
    let mut astar = AStar::new();
    let mut pos = s;
    let (mut steps, mut iter) = (0, 0);
    while pos != t {
        iter += 1;
        let path = d.path(&g).unwrap().unwrap();
        assert_eq!(path.cost, astar.search(&g, pos, t).unwrap().cost);
        common::check_path(&g, &path.nodes, pos, t).unwrap();
        // Block the cell two steps ahead every third step (never the goal).
        if iter % 3 == 0 && path.nodes.len() > 3 {
            g.set_wall(path.nodes[2], true);
            let cells = g.take_changes();
            let edges = g.edge_changes(&cells);
            d.update_edges(&g, &edges);
            d.compute_shortest_path(&g);
            continue;
        }
        pos = path.nodes[1];
        d.set_start(pos);
        steps += 1;
        assert!(steps < 500);
    }
    assert!(g.num_blocked() > 10);
    let _ = ORTHO;
}

/// At most 32 bytes of planner state per cell: measured on allocations after searches.
#[test]
fn planner_state_fits_32_bytes_per_cell() {
    let map = planner::mapgen::random_map(100, 100, 0.25, 3);
    let g = map.to_grid().unwrap();
    let free: Vec<u32> = (0..g.num_cells() as u32)
        .filter(|&c| g.is_free(c))
        .collect();
    let mut d = DStarLite::new(&g, free[0], free[free.len() - 1]);
    d.compute_shortest_path(&g);
    let cells = g.num_cells();
    assert!(
        d.allocated_bytes() <= 32 * cells,
        "{} bytes for {cells} cells",
        d.allocated_bytes()
    );
    assert_eq!(DStarLite::MAX_BYTES_PER_NODE, 32);
}
