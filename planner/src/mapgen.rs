//! Seeded map and problem generators (ChaCha8): random-obstacle maps, room maps, and
//! start/goal problems with optimal lengths from A*.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::astar::AStar;
use crate::grid_planner::path_length_cells;
use crate::movingai::{MovingAiMap, Problem};
use crate::Result;

/// A map where each cell is blocked independently with probability `density`.
pub fn random_map(width: u32, height: u32, density: f64, seed: u64) -> MovingAiMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = width as usize * height as usize;
    let cells = (0..n)
        .map(|_| rng.gen_bool(density.clamp(0.0, 1.0)))
        .collect();
    MovingAiMap {
        width,
        height,
        cells,
    }
}

/// A room map: square rooms of `room` cells separated by 1-cell walls; each wall segment
/// between two rooms gets a door of `door` cells at a random offset, and each segment is
/// then knocked out entirely with probability `open`.
pub fn room_map(
    width: u32,
    height: u32,
    room: u32,
    door: u32,
    open: f64,
    seed: u64,
) -> MovingAiMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (width as usize, height as usize);
    let pitch = room.max(1) as usize + 1;
    let mut cells = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            if x % pitch == room as usize || y % pitch == room as usize {
                cells[y * w + x] = true;
            }
        }
    }
    let door = (door.max(1) as usize).min(room.max(1) as usize);
    let room = room.max(1) as usize;
    // Vertical walls (x = wall column) between rooms side by side, then horizontal ones.
    for vertical in [true, false] {
        let (along, across) = if vertical { (h, w) } else { (w, h) };
        let mut wall = room;
        while wall < across {
            let mut seg = 0;
            while seg < along {
                let len = room.min(along - seg);
                let knock_all = rng.gen_bool(open.clamp(0.0, 1.0));
                let d = door.min(len);
                let off = if len > d {
                    rng.gen_range(0..=len - d)
                } else {
                    0
                };
                let range = if knock_all { 0..len } else { off..off + d };
                for t in range {
                    let (x, y) = if vertical {
                        (wall, seg + t)
                    } else {
                        (seg + t, wall)
                    };
                    cells[y * w + x] = false;
                }
                seg += pitch;
            }
            wall += pitch;
        }
    }
    MovingAiMap {
        width,
        height,
        cells,
    }
}

/// `count` problems with distinct random free start and goal cells joined by a path, in
/// buckets of 4 by `optimal / 4`. Gives up after `count * 50` tries.
pub fn problems(
    map: &MovingAiMap,
    map_name: &str,
    count: usize,
    seed: u64,
) -> Result<Vec<Problem>> {
    let grid = map.to_grid()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut astar = AStar::new();
    let mut out = Vec::with_capacity(count);
    let free: Vec<u32> = (0..grid.num_cells() as u32)
        .filter(|&c| grid.is_free(c))
        .collect();
    if free.len() < 2 {
        return Ok(out);
    }
    let mut tries = 0;
    while out.len() < count && tries < count * 50 {
        tries += 1;
        let s = free[rng.gen_range(0..free.len())];
        let g = free[rng.gen_range(0..free.len())];
        if s == g {
            continue;
        }
        if let Some(p) = astar.search(&grid, s, g) {
            let optimal = path_length_cells(&grid, &p.nodes);
            out.push(Problem {
                line: out.len() + 2,
                bucket: (optimal / 4.0) as u32,
                map: map_name.to_string(),
                width: map.width,
                height: map.height,
                start: grid.cell(s),
                goal: grid.cell(g),
                optimal,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_map_is_seeded_and_dense_as_asked() {
        let a = random_map(100, 100, 0.2, 1);
        assert_eq!(a, random_map(100, 100, 0.2, 1));
        assert_ne!(a, random_map(100, 100, 0.2, 2));
        let frac = a.cells.iter().filter(|&&b| b).count() as f64 / 10_000.0;
        assert!((frac - 0.2).abs() < 0.02, "{frac}");
    }

    #[test]
    fn room_map_has_walls_and_doors() {
        let m = room_map(31, 31, 7, 2, 0.0, 3);
        // Wall column 7: blocked except for one door of 2 cells per room segment.
        let open_in_wall = (0..31).filter(|&y| !m.blocked(7, y)).count();
        assert_eq!(open_in_wall, 4 * 2);
        // Room interiors are free.
        assert!(!m.blocked(3, 3) && !m.blocked(10, 10));
        // All rooms connected: a path corner to corner exists.
        let g = m.to_grid().unwrap();
        assert!(AStar::new()
            .search(&g, g.index(0, 0), g.index(30, 30))
            .is_some());
    }

    #[test]
    fn problems_are_solvable_and_seeded() {
        let m = random_map(40, 40, 0.25, 5);
        let p = problems(&m, "r.map", 20, 9).unwrap();
        assert_eq!(p.len(), 20);
        assert_eq!(p, problems(&m, "r.map", 20, 9).unwrap());
        for q in &p {
            assert!(!m.blocked(q.start.0, q.start.1) && !m.blocked(q.goal.0, q.goal.1));
            assert!(q.optimal > 0.0);
        }
    }
}
