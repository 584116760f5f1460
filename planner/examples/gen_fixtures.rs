//! Regenerates the `.map` / `.scen` fixtures in `tests/fixtures/`:
//! `cargo run -p planner --example gen_fixtures -- planner/tests/fixtures`
//!
//! Generated maps come from the seeded generators; hand-drawn maps are read from the
//! directory. Optimal lengths come from the crate's A* and are cross-checked against an
//! independent f64 Dijkstra; the program refuses to write a file when the two disagree.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

#[path = "../tests/common/dijkstra.rs"]
mod dijkstra;

use std::path::Path;

use planner::astar::AStar;
use planner::grid_planner::path_length_cells;
use planner::mapgen;
use planner::movingai::{self, MovingAiMap, Problem};

/// A start and a goal cell, (x, y) each.
type Pair = ((u32, u32), (u32, u32));

fn check(map: &MovingAiMap, problems: &[Problem]) -> Result<(), String> {
    for p in problems {
        let w = map.width as usize;
        let (s, g) = (
            p.start.1 as usize * w + p.start.0 as usize,
            p.goal.1 as usize * w + p.goal.0 as usize,
        );
        let d = dijkstra::shortest(&map.cells, w, map.height as usize, s, g)
            .ok_or_else(|| format!("{}: Dijkstra finds no path for {:?}", p.map, p))?;
        if (d - p.optimal).abs() > 1e-9 * d.max(1.0) {
            return Err(format!(
                "{}: A* {} vs Dijkstra {d} for {:?} -> {:?}",
                p.map, p.optimal, p.start, p.goal
            ));
        }
    }
    Ok(())
}

fn solve(map: &MovingAiMap, name: &str, pairs: &[Pair]) -> Result<Vec<Problem>, String> {
    let grid = map.to_grid().map_err(|e| e.to_string())?;
    let mut astar = AStar::new();
    let mut out = Vec::new();
    for &(s, g) in pairs {
        let p = astar
            .search(&grid, grid.index(s.0, s.1), grid.index(g.0, g.1))
            .ok_or_else(|| format!("{name}: no path {s:?} -> {g:?}"))?;
        out.push(Problem {
            line: out.len() + 2,
            bucket: 0,
            map: name.to_string(),
            width: map.width,
            height: map.height,
            start: s,
            goal: g,
            optimal: path_length_cells(&grid, &p.nodes),
        });
    }
    Ok(out)
}

fn write_scen(dir: &Path, name: &str, problems: &[Problem]) -> Result<(), String> {
    let path = dir.join(name.replace(".map", ".map.scen"));
    std::fs::write(&path, movingai::scen_to_text(problems))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {} ({} problems)", path.display(), problems.len());
    Ok(())
}

fn run(dir: &Path) -> Result<(), String> {
    let generated = [
        ("random64-20.map", mapgen::random_map(64, 64, 0.20, 6420)),
        ("rooms64.map", mapgen::room_map(64, 64, 15, 2, 0.0, 6415)),
    ];
    for (name, map) in &generated {
        let problems = mapgen::problems(map, name, 40, 1).map_err(|e| e.to_string())?;
        check(map, &problems)?;
        let path = dir.join(name);
        std::fs::write(&path, map.to_text()).map_err(|e| format!("{}: {e}", path.display()))?;
        write_scen(dir, name, &problems)?;
    }
    let hand: [(&str, &[Pair]); 5] = [
        (
            "gap.map",
            &[((0, 0), (5, 5)), ((5, 5), (0, 0)), ((0, 4), (4, 0))],
        ),
        (
            "trap.map",
            &[((2, 4), (10, 4)), ((10, 4), (2, 4)), ((5, 4), (11, 8))],
        ),
        (
            "maze.map",
            &[((0, 0), (14, 8)), ((14, 0), (0, 8)), ((6, 4), (12, 6))],
        ),
        (
            "open.map",
            &[((0, 0), (19, 9)), ((19, 0), (0, 9)), ((3, 5), (15, 5))],
        ),
        ("terrain.map", &[((0, 0), (2, 4)), ((6, 0), (0, 4))]),
    ];
    for (name, pairs) in hand {
        let map = movingai::load_map(&dir.join(name)).map_err(|e| e.to_string())?;
        let problems = solve(&map, name, pairs)?;
        check(&map, &problems)?;
        write_scen(dir, name, &problems)?;
    }
    Ok(())
}

fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "planner/tests/fixtures".into());
    if let Err(e) = run(Path::new(&dir)) {
        eprintln!("gen_fixtures: {e}");
        std::process::exit(1);
    }
}
