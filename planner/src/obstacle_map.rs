//! The planner node's view of the reported obstacles: per-source ordering, fusion
//! ([`crate::fusion`]) and the fused list published on `SHOAL_OBSTACLES`.

use std::collections::BTreeMap;

use lcm_types::shoal::{ObstacleList, ObstacleReport};

use crate::circle::Circle;
use crate::fusion::{CircleFusion, FusionConfig, Update};

/// What one (validated) report did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Observed {
    /// Older than the latest report of the same robot about the same obstacle: ignored.
    Stale,
    /// Beyond the fusion gate and not confirmed: ignored.
    Outlier,
    /// Fused (or a confirmed move): the obstacle's estimate now.
    Estimate(Circle),
}

/// Reports of every robot, fused per obstacle id.
#[derive(Debug, Clone)]
pub struct ObstacleMap {
    fusion: CircleFusion<i32>,
    /// The robot whose report was fused last, by obstacle id.
    last_reporter: BTreeMap<i32, i32>,
    /// Latest accepted report utime by (reporting robot, obstacle id).
    report_utimes: BTreeMap<(i32, i32), i64>,
}

impl ObstacleMap {
    /// An empty map fusing with `cfg`.
    pub fn new(cfg: FusionConfig) -> Self {
        Self {
            fusion: CircleFusion::new(cfg),
            last_reporter: BTreeMap::new(),
            report_utimes: BTreeMap::new(),
        }
    }

    /// Takes a report whose values the caller has validated.
    pub fn observe(&mut self, m: &ObstacleReport) -> Observed {
        let source = (m.robot_id, m.obstacle_id);
        if self
            .report_utimes
            .get(&source)
            .is_some_and(|&t| m.utime < t)
        {
            return Observed::Stale;
        }
        self.report_utimes.insert(source, m.utime);
        let update = self
            .fusion
            .observe(m.obstacle_id, m.position_in_world_m, m.radius_m, m.utime);
        if update == Update::Outlier {
            return Observed::Outlier;
        }
        self.last_reporter.insert(m.obstacle_id, m.robot_id);
        match self.fusion.get(&m.obstacle_id) {
            Some(e) => Observed::Estimate(Circle {
                x_m: e.position_m[0],
                y_m: e.position_m[1],
                radius_m: e.radius_m,
            }),
            None => Observed::Outlier,
        }
    }

    /// The fused estimates as `obstacle_list_t` (each with the utime of its newest fused
    /// report and the robot that sent it).
    pub fn list(&self, utime: i64) -> ObstacleList {
        let obstacles: Vec<ObstacleReport> = self
            .fusion
            .iter()
            .map(|(&id, e)| ObstacleReport {
                utime: e.utime,
                robot_id: self.last_reporter.get(&id).copied().unwrap_or(-1),
                obstacle_id: id,
                position_in_world_m: e.position_m,
                radius_m: e.radius_m,
            })
            .collect();
        ObstacleList {
            utime,
            num_obstacles: i32::try_from(obstacles.len()).unwrap_or(i32::MAX),
            obstacles,
        }
    }
}
