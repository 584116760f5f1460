//! A minimal world description for `shoal plan --scenario FILE.toml` (schema in
//! `docs/planner.md`): grid bounds and inflation, start, goal and circular obstacles.
//!
//! ```
//! use planner::world::World;
//! let w = World::from_toml_str("w.toml", r#"
//!     start_m = [-4.0, 0.0]
//!     goal_m = [4.0, 0.0]
//!     [grid]
//!     x_min_m = -5.0
//!     x_max_m = 5.0
//!     y_min_m = -5.0
//!     y_max_m = 5.0
//!     resolution_m = 0.5
//!     robot_radius_m = 0.2
//!     [[obstacles]]
//!     position_m = [0.0, 0.0]
//!     radius_m = 1.0
//! "#).unwrap();
//! let (planner, plan) = w.plan().unwrap();
//! assert_eq!(plan.status.name(), "OK");
//! assert!(plan.length_cells > 16.0);
//! # let _ = planner;
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::circle::Circle;
use crate::grid::{Grid, GridConfig};
use crate::grid_planner::{GridPlanner, Plan, PlanStatus};
use crate::{Error, Result};

/// One circular obstacle of a world file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldObstacle {
    /// Optional id (defaults to the position in the list).
    #[serde(default)]
    pub id: Option<u64>,
    /// Centre (x, y) in the world frame, m.
    pub position_m: [f64; 2],
    /// Radius before inflation, m (finite, >= 0).
    pub radius_m: f64,
}

/// A world file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Grid bounds, resolution and inflation (the `[grid]` table).
    pub grid: GridConfig,
    /// Start (x, y) in the world frame, m.
    pub start_m: [f64; 2],
    /// Goal (x, y) in the world frame, m; outside the grid, the plan is GOAL_BLOCKED.
    pub goal_m: [f64; 2],
    /// The obstacles (`[[obstacles]]`), none by default.
    #[serde(default)]
    pub obstacles: Vec<WorldObstacle>,
}

impl World {
    /// Parses TOML text; `file` names the source in errors.
    pub fn from_toml_str(file: &str, text: &str) -> Result<Self> {
        let w: World = toml::from_str(text).map_err(|e| Error::World {
            file: file.into(),
            message: e.to_string(),
        })?;
        w.grid.validate().map_err(|e| Error::World {
            file: file.into(),
            message: e.to_string(),
        })?;
        for (i, o) in w.obstacles.iter().enumerate() {
            let c = Circle {
                x_m: o.position_m[0],
                y_m: o.position_m[1],
                radius_m: o.radius_m,
            };
            c.validate().map_err(|e| Error::World {
                file: file.into(),
                message: format!("obstacle {i}: {e}"),
            })?;
        }
        if !w.start_m.iter().chain(&w.goal_m).all(|v| v.is_finite()) {
            return Err(Error::World {
                file: file.into(),
                message: "start_m and goal_m must be finite".into(),
            });
        }
        Ok(w)
    }

    /// Loads a world file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            file: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&path.display().to_string(), &text)
    }

    /// Builds the grid with every obstacle inflated.
    pub fn grid(&self) -> Result<Grid> {
        let mut g = Grid::new(&self.grid)?;
        for (i, o) in self.obstacles.iter().enumerate() {
            let id = o.id.unwrap_or(i as u64);
            g.upsert_circle(
                id,
                Circle {
                    x_m: o.position_m[0],
                    y_m: o.position_m[1],
                    radius_m: o.radius_m,
                },
            )?;
        }
        Ok(g)
    }

    /// Plans from start to goal; returns the planner (for waypoints) and the plan.
    pub fn plan(&self) -> Result<(GridPlanner, Plan)> {
        let grid = self.grid()?;
        let start = grid.cell_at(self.start_m[0], self.start_m[1]);
        let goal = grid.cell_at(self.goal_m[0], self.goal_m[1]);
        let mut p = GridPlanner::new(grid);
        p.set_start(start);
        p.set_goal(goal);
        let mut plan = p.plan()?;
        if goal.is_none() {
            // The goal lies outside the grid.
            plan.status = PlanStatus::GoalBlocked;
        }
        Ok((p, plan))
    }
}
