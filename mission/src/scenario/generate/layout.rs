//! The mission's layout: the team and its shape, where it starts and heads, where the goal
//! is, the map or tank around them.

use formation::geometry::Shape;
use nalgebra::Vector2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{round_to, uniform, Family};

/// Robots' hull radius of the generated missions: the 0.4 m SUR.
pub const ROBOT_RADIUS_M: f64 = 0.2;
/// Spacing of the line the formation switches to among obstacles (the formation's default).
pub const LINE_SPACING_M: f64 = 1.0;
/// The virtual leader starts on this cell centre of the 0.1 m grid (where the first path
/// starts), m.
pub const START_M: [f64; 2] = [0.05, 0.05];
/// Planner cell size of the generated missions, m.
pub const CELL_SIZE_M: f64 = 0.1;

/// The open-water shape as drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeDraw {
    /// A single robot: no formation.
    Single,
    /// The paper's triangle (three robots).
    PaperTriangle,
    /// A V of the whole team.
    V {
        /// Angle between each arm and the backward axis, rad (drawn from 0.45..0.8).
        arm_angle_rad: f64,
        /// Distance between neighbours along an arm, m (drawn from 1.0..1.5).
        spacing_m: f64,
    },
    /// A line of the whole team along the heading.
    Line {
        /// Distance between neighbours, m (drawn from 1.0..1.5).
        spacing_m: f64,
    },
}

impl ShapeDraw {
    /// The formation crate's shape for a team of `n` (none for a single robot).
    pub fn shape(&self, n: usize) -> Option<Shape> {
        match *self {
            ShapeDraw::Single => None,
            ShapeDraw::PaperTriangle => Some(Shape::PaperTriangle),
            ShapeDraw::V {
                arm_angle_rad,
                spacing_m,
            } => Some(Shape::V {
                count: n,
                arm_angle_rad,
                spacing_m,
            }),
            ShapeDraw::Line { spacing_m } => Some(Shape::Line {
                count: n,
                spacing_m,
            }),
        }
    }
}

/// The drawn layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Number of robots, 1..=6.
    pub team: usize,
    /// The open-water shape ([`ShapeDraw::Single`] for one robot, the paper's triangle for
    /// three).
    pub shape: ShapeDraw,
    /// Straight-line distance from start to goal, m.
    pub length_m: f64,
    /// Direction from start to goal, rad.
    pub goal_direction_rad: f64,
    /// The team's heading at the start (any, independent of the goal direction), rad.
    pub start_heading_rad: f64,
    /// The virtual leader's start (the single robot's start), m.
    pub start_m: [f64; 2],
    /// The goal, `length_m` from the start along `goal_direction_rad`, world frame, m.
    pub goal_m: [f64; 2],
    /// Each robot's start, by id (rank order), m.
    pub robot_starts_m: Vec<[f64; 2]>,
    /// How far the team reaches from the virtual leader at the start (largest slot
    /// distance plus the hull radius), m.
    pub team_reach_m: f64,
    /// Water kept free of pillars before the field, along the track from the start, m (the
    /// team's reach plus 1.5..3 m).
    pub open_before_m: f64,
    /// Water kept free of pillars after the field, along the track up to the goal, m (room
    /// for the team's arrival plus 1.5..3 m).
    pub open_after_m: f64,
    /// Tank walls around the mission (else open water).
    pub tank: bool,
    /// Free water between the mission's bounding box and the map edge (or the tank walls), m.
    pub edge_margin_m: f64,
    /// Lower corner (x, y) of the map (`world.min_m`), whole metres.
    pub map_min_m: [f64; 2],
    /// Upper corner (x, y) of the map (`world.max_m`), whole metres.
    pub map_max_m: [f64; 2],
    /// The mission's depth below the surface (`goal.depth_m`), m (1.0..2.5).
    pub depth_m: f64,
    /// Depth of the floor (`world.water_depth_m`): the mission's depth plus 1.5..4 m.
    pub water_depth_m: f64,
}

impl Layout {
    /// Unit vector from start to goal.
    pub fn track(&self) -> Vector2<f64> {
        Vector2::new(self.goal_direction_rad.cos(), self.goal_direction_rad.sin())
    }

    /// A point at `along_m` along the track and `lateral_m` to its left, m.
    pub fn at(&self, along_m: f64, lateral_m: f64) -> Vector2<f64> {
        let t = self.track();
        let n = Vector2::new(-t.y, t.x);
        Vector2::from(self.start_m) + t * along_m + n * lateral_m
    }
}

/// The open water kept before the field: the team's reach plus 1.5-3 m.
fn draw_open_before(rng: &mut ChaCha8Rng, reach_m: f64) -> f64 {
    uniform(rng, reach_m + 1.5, reach_m + 3.0, 2)
}

/// The open water kept after the field: room for the team's arrival (the line behind the
/// leader, or the shape's reach) plus 1.5-3 m.
fn draw_open_after(rng: &mut ChaCha8Rng, team: usize, reach_m: f64) -> f64 {
    let arrival = reach_m.max((team.saturating_sub(1)) as f64 * LINE_SPACING_M + ROBOT_RADIUS_M);
    uniform(rng, arrival + 1.5, arrival + 3.0, 2)
}

/// Draws the layout of a mission of `family`.
pub fn draw(rng: &mut ChaCha8Rng, family: Family) -> Layout {
    let team = rng.gen_range(family.min_team()..=6usize);
    let shape = match team {
        1 => ShapeDraw::Single,
        3 => ShapeDraw::PaperTriangle,
        _ if rng.gen_bool(0.75) => ShapeDraw::V {
            arm_angle_rad: uniform(rng, 0.45, 0.8, 3),
            spacing_m: uniform(rng, 1.0, 1.5, 2),
        },
        _ => ShapeDraw::Line {
            spacing_m: uniform(rng, 1.0, 1.5, 2),
        },
    };
    let start_heading_rad = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI, 3);
    let goal_direction_rad = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI, 3);
    let slots = shape
        .shape(team)
        .and_then(|s| s.slots().ok())
        .unwrap_or_default();
    let start = Vector2::from(START_M);
    let robot_starts_m: Vec<[f64; 2]> = if slots.is_empty() {
        vec![START_M]
    } else {
        slots
            .iter()
            .map(|slot| {
                let a = slot.angle_rad + start_heading_rad;
                let p = start + Vector2::new(a.cos(), a.sin()) * slot.distance_m;
                [round_to(p.x, 3), round_to(p.y, 3)]
            })
            .collect()
    };
    let team_reach_m = slots.iter().map(|s| s.distance_m).fold(0.0, f64::max) + ROBOT_RADIUS_M;
    let open_before_m = draw_open_before(rng, team_reach_m);
    let open_after_m = draw_open_after(rng, team, team_reach_m);
    // At least 2 m of pillar field between the open stretches.
    let shortest = (open_before_m + open_after_m + 2.0).max(10.0);
    let length_m = uniform(rng, shortest, shortest.max(40.0), 2);
    let goal = start + Vector2::new(goal_direction_rad.cos(), goal_direction_rad.sin()) * length_m;
    let goal_m = [round_to(goal.x, 2), round_to(goal.y, 2)];
    let tank = rng.gen_bool(0.25);
    let edge_margin_m = uniform(rng, team_reach_m + 2.0, team_reach_m + 5.0, 1);
    // The bounding box of start and goal, grown by the margin, on whole metres.
    let lo = |a: f64, b: f64| (a.min(b) - edge_margin_m).floor();
    let hi = |a: f64, b: f64| (a.max(b) + edge_margin_m).ceil();
    let map_min_m = [lo(START_M[0], goal_m[0]), lo(START_M[1], goal_m[1])];
    let map_max_m = [hi(START_M[0], goal_m[0]), hi(START_M[1], goal_m[1])];
    let depth_m = uniform(rng, 1.0, 2.5, 1);
    let water_depth_m = round_to(depth_m + uniform(rng, 1.5, 4.0, 1), 1);
    Layout {
        team,
        shape,
        length_m,
        goal_direction_rad,
        start_heading_rad,
        start_m: START_M,
        goal_m,
        robot_starts_m,
        team_reach_m,
        open_before_m,
        open_after_m,
        tank,
        edge_margin_m,
        map_min_m,
        map_max_m,
        depth_m,
        water_depth_m,
    }
}

#[cfg(test)]
mod tests {
    use super::super::{stream, STREAM_LAYOUT};
    use super::*;

    #[test]
    fn layouts_cover_the_documented_ranges() {
        let mut teams = [0usize; 7];
        for seed in 0..2000 {
            let l = draw(&mut stream(seed, STREAM_LAYOUT), Family::NoFault);
            teams[l.team] += 1;
            assert!((1..=6).contains(&l.team));
            assert_eq!(l.robot_starts_m.len(), l.team);
            assert!((10.0..=40.0).contains(&l.length_m), "{}", l.length_m);
            assert!(l.open_before_m + l.open_after_m + 2.0 <= l.length_m + 1e-9);
            let d = ((l.goal_m[0] - l.start_m[0]).powi(2) + (l.goal_m[1] - l.start_m[1]).powi(2))
                .sqrt();
            assert!((d - l.length_m).abs() < 0.01);
            for p in &l.robot_starts_m {
                assert!(p[0] > l.map_min_m[0] + 1.0 && p[0] < l.map_max_m[0] - 1.0);
                assert!(p[1] > l.map_min_m[1] + 1.0 && p[1] < l.map_max_m[1] - 1.0);
            }
            match (l.team, &l.shape) {
                (1, ShapeDraw::Single) | (3, ShapeDraw::PaperTriangle) => {}
                (1 | 3, s) => panic!("team {} got {s:?}", l.team),
                (_, ShapeDraw::V { .. } | ShapeDraw::Line { .. }) => {}
                (_, s) => panic!("team {} got {s:?}", l.team),
            }
        }
        assert!(teams[1..].iter().all(|&c| c > 250), "{teams:?}");
    }

    #[test]
    fn families_with_propulsion_stops_get_teams_that_can_take_over() {
        for seed in 0..300 {
            for f in [Family::LeaderStop, Family::FollowerStop, Family::TwoFaults] {
                let l = draw(&mut stream(seed, STREAM_LAYOUT), f);
                assert!(l.team >= f.min_team(), "{f}: team {}", l.team);
            }
        }
    }
}
