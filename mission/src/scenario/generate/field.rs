//! The pillar field between start and goal, obstacles that appear during the run, and the
//! passability check (the planner itself, on the grid the run will use).
//!
//! The field is a rectangle along the track, from `open_before_m` to `length - open_after_m`,
//! `width_m` across. Pillars (radius 0.2-1.0 m, uniform) are dropped uniformly at random
//! without overlapping one another until they cover the drawn density (fraction of the
//! rectangle's area). A field the planner cannot cross from every robot's start to the goal,
//! with the mission's inflation (robot radius plus safety margin), is drawn again; after six
//! blocked draws the density is lowered by 15 % and the count starts over. So the densest
//! fields leave a single-file passage and nothing wider.

use nalgebra::Vector2;
use planner::grid::{Grid, GridConfig};
use planner::grid_planner::{GridPlanner, PlanStatus};
use planner::inflation::Circle;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::layout::Layout;
use super::{round_to, uniform};
use crate::scenario::setup;
use crate::scenario::Scenario;

/// Pillar radii, m.
pub const PILLAR_RADIUS_M: (f64, f64) = (0.2, 1.0);
/// Mean of r² for radii uniform in [`PILLAR_RADIUS_M`], m².
const MEAN_R2_M2: f64 = (1.0 - 0.008) / (3.0 * 0.8);
/// Density range: fraction of the field's area covered by pillars.
pub const DENSITY: (f64, f64) = (0.03, 0.25);
/// Blocked draws at one density before it is lowered.
const DRAWS_PER_DENSITY: usize = 6;
/// Densities tried before the field is left empty (0.85^30 of the draw: effectively none).
const MAX_DENSITY_STEPS: usize = 30;
/// Smallest water gap between two pillars, m (they may nearly touch and close a gap).
const MIN_PILLAR_GAP_M: f64 = 0.05;
/// Share of missions with obstacles that appear during the run.
pub const APPEARING_SHARE: f64 = 0.3;
/// The fastest any robot moves by default (the formation's follower speed limit), m/s: an
/// obstacle appears before any robot could be within 1.5 m of it.
const FASTEST_M_S: f64 = 0.4;

/// One obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Pillar {
    /// Obstacle id (`obstacles[].id`); a drawn field numbers its pillars 1, 2, ... in drawing
    /// order and the appearing obstacles after them.
    pub id: i32,
    /// Centre (x, y), world frame, m (drawn ones rounded to cm).
    pub position_m: [f64; 2],
    /// Radius, m.
    pub radius_m: f64,
    /// Sim time it appears, s (0: there from the start).
    pub appear_at_s: f64,
}

impl Pillar {
    fn circle(&self) -> Circle {
        Circle {
            x_m: self.position_m[0],
            y_m: self.position_m[1],
            radius_m: self.radius_m,
        }
    }

    fn clear_of(&self, others: &[Pillar], gap_m: f64) -> bool {
        others.iter().all(|o| {
            let d = (Vector2::from(self.position_m) - Vector2::from(o.position_m)).norm();
            d >= self.radius_m + o.radius_m + gap_m
        })
    }
}

/// The drawn field.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Field {
    /// Across-track width of the field, m.
    pub width_m: f64,
    /// Density as first drawn, within [`DENSITY`].
    pub density_drawn: f64,
    /// Density of the field kept (lowered by 15 % after every six blocked draws).
    pub density: f64,
    /// Fields drawn and found blocked before this one.
    pub blocked_draws: usize,
    /// Pillars there from the start.
    pub pillars: Vec<Pillar>,
    /// Obstacles that appear during the run.
    pub appearing: Vec<Pillar>,
    /// Appearing obstacles drawn and dropped because they closed every passage.
    pub appearing_dropped: usize,
}

/// Whether the planner finds a path from every start to the goal around `obstacles` on the
/// grid of `config` (robot radius plus safety margin inflation).
pub fn passable(
    config: &GridConfig,
    starts_m: &[[f64; 2]],
    goal_m: [f64; 2],
    obstacles: &[Pillar],
) -> crate::Result<bool> {
    let mut grid = Grid::new(config)?;
    for (i, o) in obstacles.iter().enumerate() {
        grid.upsert_circle(i as u64, o.circle())?;
    }
    let goal = grid.cell_at(goal_m[0], goal_m[1]);
    let mut p = GridPlanner::new(grid);
    p.set_goal(goal);
    for s in starts_m {
        let start = p.grid().cell_at(s[0], s[1]);
        if start.is_none() || goal.is_none() {
            return Ok(false);
        }
        p.set_start(start);
        if p.plan()?.status != PlanStatus::Ok {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Checks a scenario's passability as the generator promises it: every robot's start to the
/// goal with every obstacle (also those that appear later) in place.
pub fn check_passable(s: &Scenario) -> crate::Result<()> {
    let config = setup::planner_config(s).grid;
    let starts: Vec<[f64; 2]> = s.robots_by_id().iter().map(|r| r.start_m).collect();
    let obstacles: Vec<Pillar> = s
        .obstacles
        .iter()
        .map(|o| Pillar {
            id: o.id,
            position_m: o.position_m,
            radius_m: o.radius_m,
            appear_at_s: o.appear_at_s,
        })
        .collect();
    ensure!(
        passable(&config, &starts, s.goal.position_m, &obstacles)?,
        Scenario,
        "{}: the planner finds no path from every robot's start to the goal",
        s.name
    );
    Ok(())
}

/// Is `p` inside the map with its whole disc?
fn inside(layout: &Layout, p: Vector2<f64>, r: f64) -> bool {
    p.x - r >= layout.map_min_m[0]
        && p.x + r <= layout.map_max_m[0]
        && p.y - r >= layout.map_min_m[1]
        && p.y + r <= layout.map_max_m[1]
}

/// One field at `density`: pillars dropped until they cover it (or no more fit).
fn drop_pillars(rng: &mut ChaCha8Rng, layout: &Layout, width_m: f64, density: f64) -> Vec<Pillar> {
    let from = layout.open_before_m;
    let to = layout.length_m - layout.open_after_m;
    let area = (to - from).max(0.0) * width_m;
    let wanted = (density * area / (std::f64::consts::PI * MEAN_R2_M2)).round() as usize;
    let mut pillars: Vec<Pillar> = Vec::with_capacity(wanted);
    let mut tries = 0;
    while pillars.len() < wanted && tries < 50 * wanted.max(1) {
        tries += 1;
        let r = uniform(rng, PILLAR_RADIUS_M.0, PILLAR_RADIUS_M.1, 2);
        // The whole disc inside the field rectangle.
        let along = rng.gen_range(from + r..=(to - r).max(from + r));
        let lateral =
            rng.gen_range(-width_m / 2.0 + r..=(width_m / 2.0 - r).max(r - width_m / 2.0));
        let p = layout.at(along, lateral);
        let candidate = Pillar {
            id: pillars.len() as i32 + 1,
            position_m: [round_to(p.x, 2), round_to(p.y, 2)],
            radius_m: r,
            appear_at_s: 0.0,
        };
        if inside(layout, Vector2::from(candidate.position_m), r)
            && candidate.clear_of(&pillars, MIN_PILLAR_GAP_M)
        {
            pillars.push(candidate);
        }
    }
    pillars
}

/// Draws the field and the appearing obstacles; `config` is the grid of the run.
pub fn draw(
    layout: &Layout,
    config: &GridConfig,
    rng: &mut ChaCha8Rng,
    appearing_rng: &mut ChaCha8Rng,
) -> crate::Result<Field> {
    let width_m = uniform(
        rng,
        2.0 * layout.team_reach_m + 4.0,
        2.0 * layout.team_reach_m + 10.0,
        1,
    );
    let density_drawn = uniform(rng, DENSITY.0, DENSITY.1, 3);
    let mut density = density_drawn;
    let mut blocked_draws = 0;
    let mut pillars = Vec::new();
    'densities: for _ in 0..MAX_DENSITY_STEPS {
        for _ in 0..DRAWS_PER_DENSITY {
            let field = drop_pillars(rng, layout, width_m, density);
            if passable(config, &layout.robot_starts_m, layout.goal_m, &field)? {
                pillars = field;
                break 'densities;
            }
            blocked_draws += 1;
        }
        density = round_to(density * 0.85, 4);
    }
    let (appearing, appearing_dropped) = draw_appearing(layout, config, appearing_rng, &pillars)?;
    Ok(Field {
        width_m,
        density_drawn,
        density,
        blocked_draws,
        pillars,
        appearing,
        appearing_dropped,
    })
}

/// 1-3 obstacles on or near the straight route (within 1 m of it), radius 0.2-0.6 m, each
/// appearing before any robot could be within 1.5 m of it; one that would close every
/// passage is drawn again (ten times), then dropped.
fn draw_appearing(
    layout: &Layout,
    config: &GridConfig,
    rng: &mut ChaCha8Rng,
    pillars: &[Pillar],
) -> crate::Result<(Vec<Pillar>, usize)> {
    if !rng.gen_bool(APPEARING_SHARE) {
        return Ok((Vec::new(), 0));
    }
    let count = rng.gen_range(1..=3usize);
    let mut all: Vec<Pillar> = pillars.to_vec();
    let mut appearing = Vec::new();
    let mut dropped = 0;
    for _ in 0..count {
        let mut placed = false;
        for _ in 0..10 {
            let r = uniform(rng, 0.2, 0.6, 2);
            let from = layout.team_reach_m + r + 3.0;
            let to = (layout.length_m - layout.open_after_m).max(from);
            let along = uniform(rng, from, to, 2);
            let lateral = uniform(rng, -1.0, 1.0, 2);
            let p = layout.at(along, lateral);
            let latest_s = (along - r - layout.team_reach_m - 1.5) / FASTEST_M_S;
            let candidate = Pillar {
                id: all.len() as i32 + 1,
                position_m: [round_to(p.x, 2), round_to(p.y, 2)],
                radius_m: r,
                appear_at_s: uniform(rng, 1.0, latest_s.max(1.0), 1),
            };
            if !inside(layout, Vector2::from(candidate.position_m), r)
                || !candidate.clear_of(&all, 0.1)
            {
                continue;
            }
            let mut with = all.clone();
            with.push(candidate.clone());
            if passable(config, &layout.robot_starts_m, layout.goal_m, &with)? {
                all.push(candidate.clone());
                appearing.push(candidate);
                placed = true;
                break;
            }
        }
        if !placed {
            dropped += 1;
        }
    }
    Ok((appearing, dropped))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> GridConfig {
        GridConfig {
            x_min_m: 0.0,
            x_max_m: 10.0,
            y_min_m: 0.0,
            y_max_m: 4.0,
            resolution_m: 0.1,
            robot_radius_m: 0.2,
            safety_margin_m: 0.1,
        }
    }

    fn pillar(x: f64, y: f64, r: f64) -> Pillar {
        Pillar {
            id: 1,
            position_m: [x, y],
            radius_m: r,
            appear_at_s: 0.0,
        }
    }

    #[test]
    fn a_wall_of_pillars_blocks_and_a_gap_of_one_file_passes() {
        let (s, g) = ([[1.05, 2.05]], [8.05, 2.05]);
        assert!(passable(&config(), &s, g, &[]).unwrap());
        // Pillars of 0.5 m every 1.0 m across x = 5: touching discs, no way through.
        let wall: Vec<Pillar> = (0..5).map(|k| pillar(5.0, k as f64, 0.5)).collect();
        assert!(!passable(&config(), &s, g, &wall).unwrap());
        // Move them apart to leave one gap of 0.8 m of water: wider than the inflated robot
        // (2 x 0.3 m), so the planner passes.
        let gap: Vec<Pillar> = [0.0, 1.0, 2.8, 3.8]
            .iter()
            .map(|&y| pillar(5.0, y, 0.5))
            .collect();
        assert!(passable(&config(), &s, g, &gap).unwrap());
        // A gap of 0.4 m is narrower than the inflated robot: blocked.
        let narrow: Vec<Pillar> = [0.0, 1.0, 2.4, 3.4]
            .iter()
            .map(|&y| pillar(5.0, y, 0.5))
            .collect();
        assert!(!passable(&config(), &s, g, &narrow).unwrap());
    }

    #[test]
    fn a_start_inside_an_obstacle_is_not_passable() {
        let blocked = [pillar(1.05, 2.05, 0.3)];
        assert!(!passable(&config(), &[[1.05, 2.05]], [8.05, 2.05], &blocked).unwrap());
        assert!(!passable(&config(), &[[1.05, 2.05]], [80.0, 2.05], &[]).unwrap());
    }
}
