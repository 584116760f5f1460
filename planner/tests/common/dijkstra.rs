//! Plain Dijkstra on a boolean occupancy array with f64 costs (1 and sqrt(2)), no corner
//! cutting, written independently of the planner crate's grid and searches.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Shortest path length in cells from `start` to `goal` (cell ids `y * width + x`), `None`
/// if unreachable. `blocked[i]` marks blocked cells.
pub fn shortest(
    blocked: &[bool],
    width: usize,
    height: usize,
    start: usize,
    goal: usize,
) -> Option<f64> {
    let n = width * height;
    if start >= n || goal >= n || blocked[start] || blocked[goal] {
        return None;
    }
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    let mut heap = BinaryHeap::new();
    dist[start] = 0.0;
    heap.push(Item(0.0, start));
    let open = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < height
            && !blocked[y as usize * width + x as usize]
    };
    while let Some(Item(d, u)) = heap.pop() {
        if done[u] {
            continue;
        }
        done[u] = true;
        if u == goal {
            return Some(d);
        }
        let (ux, uy) = ((u % width) as i64, (u / width) as i64);
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if (dx, dy) == (0, 0) || !open(ux + dx, uy + dy) {
                    continue;
                }
                let step = if dx != 0 && dy != 0 {
                    if !open(ux + dx, uy) || !open(ux, uy + dy) {
                        continue;
                    }
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                let v = (uy + dy) as usize * width + (ux + dx) as usize;
                let nd = d + step;
                if nd < dist[v] {
                    dist[v] = nd;
                    heap.push(Item(nd, v));
                }
            }
        }
    }
    None
}
