//! What a run says about safety: how close robots with propulsion came to pillars and to each
//! other (from `SHOAL_TRUTH`), and how often the drivers' safety layers stepped in (their
//! `safety_*` counters in each robot's last `SHOAL_STATUS_<id>`). A robot whose propulsion
//! has stopped cannot avoid anything; its contacts are not the safety layer's to prevent, but a
//! powered robot that runs into it is.

use std::collections::BTreeMap;

use lcm_types::shoal::{RobotStatus, SimTruth};
use serde::{Deserialize, Serialize};

/// The counters of `robot_status_t` summed here (hal's safety layer).
pub const SAFETY_COUNTERS: [&str; 4] = [
    "safety_obstacle_limited",
    "safety_teammate_limited",
    "safety_boxed_in",
    "safety_monitor_stops",
];

/// The run's safety figures (`summary.json` `safety`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetySummary {
    /// Smallest hull-to-pillar gap of a robot with propulsion, m (negative: contact).
    pub min_powered_obstacle_clearance_m: Option<f64>,
    /// Smallest hull-to-hull gap of a pair with at least one robot with propulsion, m.
    pub min_powered_robot_separation_m: Option<f64>,
    /// Control ticks, summed over all robots, where a driver's safety layer changed the
    /// velocity for a pillar (`safety_obstacle_limited`).
    pub obstacle_limited_ticks: u64,
    /// Control ticks, summed over all robots, where it changed the velocity for a teammate
    /// (`safety_teammate_limited`).
    pub teammate_limited_ticks: u64,
    /// Control ticks, summed over all robots, where it found no velocity meeting every
    /// barrier (`safety_boxed_in`; not counted in [`Self::interventions`]).
    pub boxed_in_ticks: u64,
    /// Control ticks, summed over all robots, where the collision monitor stopped an approach
    /// (`safety_monitor_stops`).
    pub monitor_stop_ticks: u64,
}

impl SafetySummary {
    /// Ticks where the safety layer changed anything.
    pub fn interventions(&self) -> u64 {
        self.obstacle_limited_ticks + self.teammate_limited_ticks + self.monitor_stop_ticks
    }
}

fn min_opt(a: Option<f64>, b: f64) -> Option<f64> {
    Some(a.map_or(b, |a| a.min(b)))
}

/// Accumulates a run's [`SafetySummary`] from its messages.
#[derive(Debug, Clone, Default)]
pub struct SafetyMeasures {
    min_obstacle: Option<f64>,
    min_robot: Option<f64>,
    /// The safety counters of each robot's latest status.
    counters: BTreeMap<i32, [u64; 4]>,
}

impl SafetyMeasures {
    /// A truth sample; `radius_m` is the team's hull radius.
    pub fn on_truth(&mut self, m: &SimTruth, radius_m: f64) {
        let xy = |p: &[f64; 3]| nalgebra::Vector2::new(p[0], p[1]);
        for r in m.robots.iter().filter(|r| !r.propulsion_failed) {
            for o in &m.obstacles {
                let gap = (xy(&r.position_in_world_m)
                    - nalgebra::Vector2::from(o.position_in_world_m))
                .norm()
                    - o.radius_m
                    - radius_m;
                self.min_obstacle = min_opt(self.min_obstacle, gap);
            }
        }
        for (i, a) in m.robots.iter().enumerate() {
            for b in m.robots.iter().skip(i + 1) {
                if a.propulsion_failed && b.propulsion_failed {
                    continue;
                }
                let gap = (xy(&a.position_in_world_m) - xy(&b.position_in_world_m)).norm()
                    - 2.0 * radius_m;
                self.min_robot = min_opt(self.min_robot, gap);
            }
        }
    }

    /// A robot's status (its counters are cumulative: the latest one counts).
    pub fn on_status(&mut self, m: &RobotStatus) {
        let mut c = [0u64; 4];
        for (name, value) in m.counter_names.iter().zip(&m.counter_values) {
            if let Some(k) = SAFETY_COUNTERS.iter().position(|n| n == name) {
                c[k] = u64::try_from(*value).unwrap_or(0);
            }
        }
        self.counters.insert(m.robot_id, c);
    }

    /// The figures so far: the smallest gaps seen, and the safety counters of each robot's
    /// latest status, summed.
    pub fn summary(&self) -> SafetySummary {
        let sum = |k: usize| self.counters.values().map(|c| c[k]).sum();
        SafetySummary {
            min_powered_obstacle_clearance_m: self.min_obstacle,
            min_powered_robot_separation_m: self.min_robot,
            obstacle_limited_ticks: sum(0),
            teammate_limited_ticks: sum(1),
            boxed_in_ticks: sum(2),
            monitor_stop_ticks: sum(3),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::shoal::{ObstacleReport, RobotTruth};

    fn robot(id: i32, x: f64, failed: bool) -> RobotTruth {
        RobotTruth {
            robot_id: id,
            position_in_world_m: [x, 0.0, -1.0],
            propulsion_failed: failed,
            ..RobotTruth::default()
        }
    }

    #[test]
    fn dead_robots_do_not_count_but_a_powered_one_meeting_them_does() {
        let mut m = SafetyMeasures::default();
        let truth = SimTruth {
            num_robots: 3,
            // Robot 0 (dead) touches the pillar; robot 1 (powered) is 0.3 m from it and 0.1 m
            // from robot 2 (dead).
            robots: vec![
                robot(0, 0.7, true),
                robot(1, 2.0, false),
                robot(2, 2.5, true),
            ],
            num_obstacles: 1,
            obstacles: vec![ObstacleReport {
                position_in_world_m: [0.0, 0.0],
                radius_m: 0.5,
                ..ObstacleReport::default()
            }],
            ..SimTruth::default()
        };
        m.on_truth(&truth, 0.2);
        let s = m.summary();
        assert!((s.min_powered_obstacle_clearance_m.unwrap() - 1.3).abs() < 1e-12);
        assert!((s.min_powered_robot_separation_m.unwrap() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn the_latest_status_of_each_robot_is_summed() {
        let mut m = SafetyMeasures::default();
        let status = |id, v: i64| RobotStatus {
            robot_id: id,
            num_counters: 2,
            counter_names: vec!["control_ticks".into(), "safety_obstacle_limited".into()],
            counter_values: vec![1000, v],
            ..RobotStatus::default()
        };
        m.on_status(&status(0, 5));
        m.on_status(&status(0, 7));
        m.on_status(&status(1, 3));
        assert_eq!(m.summary().obstacle_limited_ticks, 10);
        assert_eq!(m.summary().interventions(), 10);
    }
}
