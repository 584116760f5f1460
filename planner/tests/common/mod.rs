//! Test helpers: an independent Dijkstra (f64 costs, its own neighbour rules) and a path
//! validity checker. Neither shares code with the planner's search or grid graph.
#![allow(dead_code)]

pub mod dijkstra;

use planner::graph::NodeId;
use planner::grid::Grid;

/// Checks that `cells` is a legal path from `start` to `goal` on `grid`: every cell free,
/// consecutive cells 8-neighbours, no diagonal cutting a blocked corner. Returns the exact
/// length in cells or a description of the first violation.
pub fn check_path(
    grid: &Grid,
    cells: &[NodeId],
    start: NodeId,
    goal: NodeId,
) -> Result<f64, String> {
    if cells.first() != Some(&start) {
        return Err(format!("path starts at {:?}, not {start}", cells.first()));
    }
    if cells.last() != Some(&goal) {
        return Err(format!("path ends at {:?}, not {goal}", cells.last()));
    }
    let w = grid.width();
    let free = |x: u32, y: u32| grid.is_free(y * w + x);
    let mut len = 0.0;
    for (i, &c) in cells.iter().enumerate() {
        let (x, y) = (c % w, c / w);
        if !free(x, y) {
            return Err(format!("cell {i} ({x},{y}) is blocked"));
        }
        if i == 0 {
            continue;
        }
        let p = cells[i - 1];
        let (px, py) = (p % w, p / w);
        let (dx, dy) = (x.abs_diff(px), y.abs_diff(py));
        match (dx, dy) {
            (0, 1) | (1, 0) => len += 1.0,
            (1, 1) => {
                if !free(px, y) || !free(x, py) {
                    return Err(format!("step {i} ({px},{py})->({x},{y}) cuts a corner"));
                }
                len += std::f64::consts::SQRT_2;
            }
            _ => return Err(format!("step {i} ({px},{py})->({x},{y}) is not a move")),
        }
    }
    Ok(len)
}

/// Relative difference, 0 when both are 0.
pub fn rel_diff(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}
