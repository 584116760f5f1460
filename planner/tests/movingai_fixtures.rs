//! The Moving AI fixtures: generated maps (seeded generator, optimal lengths from A* and
//! cross-checked with Dijkstra) and hand-drawn maps with golden path drawings.
//! Set `UPDATE_GOLDEN=1` to rewrite the `.golden` files after an intended change.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use std::path::{Path, PathBuf};

use planner::graph::NodeId;
use planner::grid::Grid;
use planner::grid_planner::{GridPlanner, PlanStatus};
use planner::movingai::{self, MovingAiMap, Problem};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn plan(grid: &Grid, p: &Problem) -> (PlanStatus, Vec<NodeId>, f64) {
    let mut gp = GridPlanner::new(grid.clone());
    gp.set_start(Some(grid.index(p.start.0, p.start.1)));
    gp.set_goal(Some(grid.index(p.goal.0, p.goal.1)));
    let plan = gp.plan().unwrap();
    (plan.status, plan.cells, plan.length_cells)
}

fn check_scen(map_name: &str) -> usize {
    let dir = fixtures();
    let map = movingai::load_map(&dir.join(map_name)).unwrap();
    let scen = movingai::load_scen(&dir.join(format!("{map_name}.scen"))).unwrap();
    assert!(!scen.is_empty());
    let grid = map.to_grid().unwrap();
    for p in &scen {
        assert_eq!(
            (p.width, p.height),
            (map.width, map.height),
            "{map_name}:{}",
            p.line
        );
        let (status, cells, len) = plan(&grid, p);
        assert_eq!(status, PlanStatus::Ok, "{map_name}:{}", p.line);
        let (s, g) = (
            grid.index(p.start.0, p.start.1),
            grid.index(p.goal.0, p.goal.1),
        );
        let checked = common::check_path(&grid, &cells, s, g).unwrap();
        assert!((checked - len).abs() < 1e-12);
        assert!(
            common::rel_diff(len, p.optimal) <= 1e-4,
            "{map_name}:{}: {len} vs optimal {}",
            p.line,
            p.optimal
        );
        let d = common::dijkstra::shortest(
            &map.cells,
            map.width as usize,
            map.height as usize,
            s as usize,
            g as usize,
        )
        .unwrap();
        assert!(
            common::rel_diff(len, d) <= 1e-9,
            "{map_name}:{}: {len} vs Dijkstra {d}",
            p.line
        );
    }
    scen.len()
}

#[test]
fn generated_fixtures_match_their_optimal_lengths() {
    assert_eq!(check_scen("random64-20.map"), 40);
    assert_eq!(check_scen("rooms64.map"), 40);
}

#[test]
fn hand_drawn_fixtures_match_their_optimal_lengths() {
    for m in ["gap.map", "trap.map", "maze.map", "open.map", "terrain.map"] {
        assert!(check_scen(m) >= 2, "{m}");
    }
}

/// Hand-checked values: the trap detour must not cut the corner at (3, 2) (that would give
/// 12 + 2 sqrt 2 - 1 = 12.83); the open grid is pure octile distance.
#[test]
fn hand_checked_lengths() {
    let dir = fixtures();
    let trap = movingai::load_scen(&dir.join("trap.map.scen")).unwrap();
    assert!((trap[0].optimal - (12.0 + std::f64::consts::SQRT_2)).abs() < 1e-8);
    let gap = movingai::load_scen(&dir.join("gap.map.scen")).unwrap();
    assert!((gap[0].optimal - (2.0 + 4.0 * std::f64::consts::SQRT_2)).abs() < 1e-8);
    let open = movingai::load_scen(&dir.join("open.map.scen")).unwrap();
    assert!((open[0].optimal - (10.0 + 9.0 * std::f64::consts::SQRT_2)).abs() < 1e-8);
}

fn draw(map: &MovingAiMap, cells: &[NodeId], p: &Problem) -> String {
    let w = map.width as usize;
    let mut rows: Vec<Vec<char>> = map
        .cells
        .chunks(w)
        .map(|r| r.iter().map(|&b| if b { '@' } else { '.' }).collect())
        .collect();
    for &c in cells {
        rows[c as usize / w][c as usize % w] = '*';
    }
    rows[p.start.1 as usize][p.start.0 as usize] = 'S';
    rows[p.goal.1 as usize][p.goal.0 as usize] = 'G';
    rows.into_iter()
        .map(|r| r.into_iter().collect::<String>() + "\n")
        .collect()
}

#[test]
fn golden_paths_on_hand_drawn_maps() {
    let dir = fixtures();
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    for m in ["gap.map", "trap.map", "maze.map", "open.map", "terrain.map"] {
        let map = movingai::load_map(&dir.join(m)).unwrap();
        let grid = map.to_grid().unwrap();
        let scen = movingai::load_scen(&dir.join(format!("{m}.scen"))).unwrap();
        let mut text = String::new();
        for p in &scen {
            let (_, cells, len) = plan(&grid, p);
            text += &format!("# {:?} -> {:?} length {len:.8}\n", p.start, p.goal);
            text += &draw(&map, &cells, p);
            text += "\n";
        }
        let golden = dir.join(format!("{m}.golden"));
        if update {
            std::fs::write(&golden, &text).unwrap();
        }
        let want = std::fs::read_to_string(&golden)
            .unwrap_or_else(|e| panic!("{}: {e}", golden.display()));
        assert_eq!(text, want, "{m}: path differs from {}", golden.display());
    }
}

/// Without the gap the diagonal wall is closed: only corner cutting could cross it.
#[test]
fn closed_diagonal_wall_has_no_path() {
    let dir = fixtures();
    let map = movingai::load_map(&dir.join("gap.map")).unwrap();
    let mut grid = map.to_grid().unwrap();
    grid.set_wall(grid.index(3, 2), true);
    grid.take_changes();
    let scen = movingai::load_scen(&dir.join("gap.map.scen")).unwrap();
    let (status, cells, _) = plan(&grid, &scen[0]);
    assert_eq!(status, PlanStatus::NoPath);
    assert!(cells.is_empty());
}

#[test]
fn malformed_fixtures_report_file_and_line() {
    let dir = fixtures();
    let e = movingai::load_map(&dir.join("bad_row.map"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad_row.map:6:") && e.contains("row 1 has 3 characters"),
        "{e}"
    );
    let e = movingai::load_scen(&dir.join("bad_fields.scen"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad_fields.scen:3:") && e.contains("9 tab-separated fields"),
        "{e}"
    );
    let e = movingai::load_map(&dir.join("missing.map"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.map"), "{e}");
}
