//! Circular obstacles inflated by the robot radius and a safety margin.
//!
//! A cell is blocked while its centre lies within `radius + robot_radius + safety_margin`
//! of an obstacle's centre (distance <= inflated radius). Each cell counts the circles that
//! cover it, so adding, moving and removing overlapping obstacles is exact and the grid
//! journal reports precisely the cells whose blocked state changed.

pub use crate::circle::Circle;
use crate::grid::Grid;
use crate::Result;

impl Grid {
    /// Adds obstacle `id`, or moves/resizes it if it exists. Invalid circles are rejected
    /// and leave the grid unchanged.
    pub fn upsert_circle(&mut self, id: u64, circle: Circle) -> Result<()> {
        circle.validate()?;
        if self.circles.get(&id) == Some(&circle) {
            return Ok(());
        }
        if let Some(old) = self.circles.remove(&id) {
            self.cover(&old, false);
        }
        self.cover(&circle, true);
        self.circles.insert(id, circle);
        Ok(())
    }

    /// Removes obstacle `id`; returns whether it existed.
    pub fn remove_circle(&mut self, id: u64) -> bool {
        match self.circles.remove(&id) {
            Some(old) => {
                self.cover(&old, false);
                true
            }
            None => false,
        }
    }

    /// The obstacle with this id.
    pub fn circle(&self, id: u64) -> Option<&Circle> {
        self.circles.get(&id)
    }

    /// All obstacles, by id.
    pub fn circles(&self) -> impl Iterator<Item = (u64, &Circle)> {
        self.circles.iter().map(|(&k, v)| (k, v))
    }

    /// The ids of the cells whose centres a circle covers once inflated.
    pub fn covered_cells(&self, c: &Circle) -> Vec<u32> {
        let mut out = Vec::new();
        self.for_each_covered(c, |id| out.push(id));
        out
    }

    fn for_each_covered(&self, c: &Circle, mut f: impl FnMut(u32)) {
        let r = c.radius_m + self.inflation_m();
        let res = self.resolution_m();
        let (x0, y0) = self.origin_m();
        // Cell i's centre is x0 + (i + 0.5) res; candidates have |centre - cx| <= r.
        let lo = |cv: f64, o: f64| ((cv - r - o) / res - 0.5).ceil();
        let hi = |cv: f64, o: f64| ((cv + r - o) / res - 0.5).floor();
        let (w, h) = (f64::from(self.width()), f64::from(self.height()));
        let (ix0, ix1) = (lo(c.x_m, x0).max(0.0), hi(c.x_m, x0).min(w - 1.0));
        let (iy0, iy1) = (lo(c.y_m, y0).max(0.0), hi(c.y_m, y0).min(h - 1.0));
        if !(ix0 <= ix1 && iy0 <= iy1) {
            return;
        }
        let r2 = r * r;
        for iy in iy0 as u32..=iy1 as u32 {
            let cy = y0 + (f64::from(iy) + 0.5) * res - c.y_m;
            for ix in ix0 as u32..=ix1 as u32 {
                let cx = x0 + (f64::from(ix) + 0.5) * res - c.x_m;
                if cx * cx + cy * cy <= r2 {
                    f(self.index(ix, iy));
                }
            }
        }
    }

    fn cover(&mut self, c: &Circle, add: bool) {
        let cells = self.covered_cells(c);
        for id in cells {
            let s = self.raw_state(id);
            let count = s & !(1 << 31);
            let wall = s & (1 << 31);
            let count = if add {
                count.saturating_add(1).min((1 << 31) - 1)
            } else {
                count.saturating_sub(1)
            };
            self.write_state(id, wall | count);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{CellChange, GridConfig};

    fn grid() -> Grid {
        Grid::new(&GridConfig {
            x_min_m: 0.0,
            x_max_m: 10.0,
            y_min_m: 0.0,
            y_max_m: 10.0,
            resolution_m: 1.0,
            robot_radius_m: 0.3,
            safety_margin_m: 0.2,
        })
        .unwrap()
    }

    /// Brute force: every cell whose centre is within the inflated radius.
    fn brute(g: &Grid, c: &Circle) -> Vec<u32> {
        let r = c.radius_m + g.inflation_m();
        (0..g.num_cells() as u32)
            .filter(|&id| {
                let (x, y) = g.center_m(id);
                (x - c.x_m).powi(2) + (y - c.y_m).powi(2) <= r * r
            })
            .collect()
    }

    #[test]
    fn covered_matches_brute_force() {
        let g = grid();
        for (x, y, r) in [
            (5.0, 5.0, 1.0),
            (0.0, 0.0, 2.2),
            (9.9, 3.3, 0.0),
            (-3.0, 5.0, 3.4),
            (50.0, 5.0, 1.0),
            (5.5, 5.5, 0.5),
        ] {
            let c = Circle {
                x_m: x,
                y_m: y,
                radius_m: r,
            };
            assert_eq!(g.covered_cells(&c), brute(&g, &c), "circle {c:?}");
        }
    }

    #[test]
    fn add_move_remove_report_exact_changes() {
        let mut g = grid();
        let a = Circle {
            x_m: 5.5,
            y_m: 5.5,
            radius_m: 0.5,
        };
        g.upsert_circle(1, a).unwrap();
        let ch = g.take_changes();
        // Inflated radius 1.0 from a cell centre: the centre cell and its 4 neighbours.
        assert_eq!(ch.len(), 5);
        assert!(ch.iter().all(|c| c.blocked));
        // A second, overlapping obstacle: only newly covered cells change.
        g.upsert_circle(
            2,
            Circle {
                x_m: 6.5,
                y_m: 5.5,
                radius_m: 0.5,
            },
        )
        .unwrap();
        let ch = g.take_changes();
        assert_eq!(ch.len(), 3);
        // Move obstacle 1 by one cell to the left.
        g.upsert_circle(1, Circle { x_m: 4.5, ..a }).unwrap();
        let ch = g.take_changes();
        let freed: Vec<_> = ch.iter().filter(|c| !c.blocked).collect();
        let blocked: Vec<_> = ch.iter().filter(|c| c.blocked).collect();
        // (5,4) and (5,6) were covered by obstacle 1 only; (3,5), (4,4), (4,6) are new.
        assert_eq!(freed.len(), 2);
        assert_eq!(blocked.len(), 3);
        assert!(g.remove_circle(1));
        assert!(g.remove_circle(2));
        assert!(!g.remove_circle(2));
        let ch = g.take_changes();
        assert_eq!(ch.len(), 9);
        assert!(ch.iter().all(|c| !c.blocked));
        assert_eq!(g.num_blocked(), 0);
        assert!(g.take_changes().is_empty());
    }

    #[test]
    fn invalid_circles_rejected() {
        let mut g = grid();
        for c in [
            Circle {
                x_m: f64::NAN,
                y_m: 0.0,
                radius_m: 1.0,
            },
            Circle {
                x_m: 0.0,
                y_m: f64::INFINITY,
                radius_m: 1.0,
            },
            Circle {
                x_m: 0.0,
                y_m: 0.0,
                radius_m: -1.0,
            },
            Circle {
                x_m: 0.0,
                y_m: 0.0,
                radius_m: f64::NAN,
            },
        ] {
            assert!(g.upsert_circle(1, c).is_err());
        }
        assert_eq!(g.num_blocked(), 0);
        assert!(g.circle(1).is_none());
    }

    #[test]
    fn walls_and_circles_overlap() {
        let mut g = grid();
        let id = g.index(5, 5);
        g.set_wall(id, true);
        g.take_changes();
        g.upsert_circle(
            1,
            Circle {
                x_m: 5.5,
                y_m: 5.5,
                radius_m: 0.0,
            },
        )
        .unwrap();
        assert!(g.take_changes().is_empty());
        g.set_wall(id, false);
        assert!(g.take_changes().is_empty());
        g.remove_circle(1);
        assert_eq!(
            g.take_changes(),
            vec![CellChange {
                cell: id,
                blocked: false
            }]
        );
    }
}
