//! The numbers of a run ([`Recorder::summary`]) and what its plot draws
//! ([`Recorder::plot_data`]), from what the [`Recorder`] observed.

use lcm_types::shoal::{FormationState, Path};

use crate::measure::analysis::{dist, mode_name, polyline_length, PlanRecord, PlotData, Recorder};
use crate::measure::summary::{FaultSummary, FormationSummary, PathSummary, RobotSummary, Summary};

/// One robot as the summary judges it ([`Recorder::summary`]).
struct Judged {
    pos: [f64; 2],
    role: String,
    expected: bool,
    final_d: f64,
    reached: bool,
}

impl Recorder {
    /// A* on the final known map from the first plan's start to the goal, m.
    fn optimal_m(&self) -> Option<f64> {
        let start = self
            .plot
            .plans
            .iter()
            .find(|p| p.status == Path::OK)?
            .waypoints_m
            .first()
            .copied()?;
        let cfg = crate::scenario::setup::planner_config(&self.scenario).grid;
        let mut grid = planner::grid::Grid::new(&cfg).ok()?;
        for (id, x, y, r) in self.known_obstacles() {
            let c = planner::inflation::Circle {
                x_m: x,
                y_m: y,
                radius_m: r,
            };
            let _ = grid.upsert_circle(u64::from(id as u32), c);
        }
        let goal = self.scenario.goal.position_m;
        let (s, g) = (
            grid.cell_at(start[0], start[1])?,
            grid.cell_at(goal[0], goal[1])?,
        );
        let path = planner::astar::AStar::new().search(&grid, s, g)?;
        let mut pts: Vec<[f64; 2]> = path
            .nodes
            .iter()
            .map(|&c| grid.center_m(c).into())
            .collect();
        if let Some(last) = pts.last_mut() {
            *last = goal;
        }
        Some(polyline_length(&pts))
    }

    fn known_obstacles(&self) -> Vec<(i32, f64, f64, f64)> {
        self.known
            .as_ref()
            .map(|k| {
                k.obstacles
                    .iter()
                    .map(|o| {
                        (
                            o.obstacle_id,
                            o.position_in_world_m[0],
                            o.position_in_world_m[1],
                            o.radius_m,
                        )
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Stitched length of the plans as followed, m.
    fn planned_m(&self) -> Option<f64> {
        let ok: Vec<&PlanRecord> = self
            .plot
            .plans
            .iter()
            .filter(|p| p.status == Path::OK && p.waypoints_m.len() >= 2)
            .collect();
        let last = ok.last()?;
        let mut total = 0.0;
        for w in ok.windows(2) {
            let next_start = w[1].waypoints_m[0];
            match planner::polyline::closest(&w[0].waypoints_m, next_start) {
                Some((d, s)) if d < 2.0 => total += s,
                _ => {}
            }
        }
        Some(total + polyline_length(&last.waypoints_m))
    }

    fn role_of(&self, id: i32) -> String {
        let Some(f) = &self.formation else {
            return "leader".into();
        };
        let Some(k) = f.ranks.iter().position(|r| *r == id) else {
            return "idle".into();
        };
        if f.fault_flags.get(k).copied().unwrap_or(0) & FormationState::FAULT_MOTION != 0 {
            "faulty".into()
        } else if f.leader_id == id
            || (f.leader_id < 0 && k == 0 && f.mode == FormationState::MODE_LINE)
        {
            "leader".into()
        } else {
            format!("follower {k}")
        }
    }

    /// How far from the goal robot `id`'s place is when the team is done: its slot distance
    /// (DONE reached in V) or its rank among the healthy robots times the line spacing.
    fn place_offset_m(&self, f: &FormationState, id: i32) -> f64 {
        let healthy: Vec<i32> = f
            .ranks
            .iter()
            .zip(&f.fault_flags)
            .filter(|(_, &fl)| fl & FormationState::FAULT_MOTION == 0)
            .map(|(&r, _)| r)
            .collect();
        let k = healthy
            .iter()
            .position(|r| *r == id)
            .unwrap_or(healthy.len());
        let via_line = self.mode_switches.iter().any(|m| m.to == "LINE");
        match self.slots.as_ref().and_then(|s| s.get(k)) {
            Some(slot) if !via_line => slot.distance_m,
            _ => k as f64 * self.line_spacing_m,
        }
    }

    /// Where robot `id` (the scenario's `spec`) is judged: its position, role, whether it is
    /// expected at the goal, its distance from the goal, and whether it is at its place.
    fn judged(&self, spec: &crate::scenario::RobotSpec) -> Judged {
        let s = &self.scenario;
        let goal = s.goal.position_m;
        let tol = s.goal.tolerance_m;
        let id = spec.id;
        let pos = self.positions.get(&id).copied().unwrap_or(spec.start_m);
        let role = self.role_of(id);
        let expected = role != "faulty" && !self.failed.get(&id).copied().unwrap_or(false);
        let final_d = dist(pos, goal);
        let reached = match (&self.formation, role.as_str()) {
            (None, _) | (Some(_), "leader") => final_d <= tol,
            (Some(f), _) => {
                let at_target = f
                    .ranks
                    .iter()
                    .position(|r| *r == id)
                    .and_then(|k| f.targets_in_world_m.get(k))
                    .is_some_and(|t| dist(pos, *t) <= tol.max(self.target_tolerance_m));
                at_target || final_d <= tol + self.target_tolerance_m + self.place_offset_m(f, id)
            }
        } && self.complete_us.is_some();
        Judged {
            pos,
            role,
            expected,
            final_d,
            reached,
        }
    }

    /// Whether the run is over at `utime`: the mission complete at least `linger_us` ago,
    /// and every robot expected at the goal at its place or `arrival_timeout_us` passed
    /// since completion (docs/mission.md, "When a run ends"). The lockstep run and
    /// `shoal sim` both end by this rule.
    pub fn run_over(&self, utime: i64, linger_us: i64, arrival_timeout_us: i64) -> bool {
        let Some(c) = self.complete_us else {
            return false;
        };
        if utime < c.saturating_add(linger_us) {
            return false;
        }
        utime >= c.saturating_add(arrival_timeout_us.max(linger_us))
            || self
                .scenario
                .robots_by_id()
                .iter()
                .map(|spec| self.judged(spec))
                .all(|j| !j.expected || j.reached)
    }

    /// The summary of everything observed so far.
    pub fn summary(&self, seed: u64, end_reason: &str) -> Summary {
        let s = &self.scenario;
        let mut robots = Vec::new();
        for spec in s.robots_by_id() {
            let id = spec.id;
            let Judged {
                pos,
                role,
                expected,
                final_d,
                reached,
            } = self.judged(spec);
            robots.push(RobotSummary {
                id,
                goal_reached: reached,
                expected,
                final_role: role,
                final_position_m: pos,
                final_distance_to_goal_m: final_d,
                min_distance_to_goal_m: self.min_goal_distance.get(&id).copied().unwrap_or(final_d),
                distance_travelled_m: self.travelled.get(&id).copied().unwrap_or(0.0),
                position_source: self.intake.position_source(id).to_string(),
            });
        }
        let optimal = self.optimal_m();
        let planned = self.planned_m();
        let path = PathSummary {
            optimal_m: optimal,
            planned_m: planned,
            first_plan_m: self
                .plot
                .plans
                .iter()
                .find(|p| p.status == Path::OK)
                .map(|p| p.cost_m),
            executed_m: self.executed_m,
            planned_over_optimal: match (planned, optimal) {
                (Some(p), Some(o)) if o > 0.0 => Some(p / o),
                _ => None,
            },
            plans: self.plot.plans.len() as u64,
            plans_without_path: self.plans_without_path,
        };
        let formation = self.formation.as_ref().map(|f| FormationSummary {
            v_error: self.v_error.stats(),
            line_spacing_error: self.line_error.stats(),
            mode_switches: self.mode_switches.clone(),
            leader_changes: self.leader_changes.clone(),
            final_mode: mode_name(f.mode).into(),
            final_leader: f.leader_id,
        });
        let faults = self
            .faults
            .iter()
            .map(|f| FaultSummary {
                robot: f.robot,
                kind: f.kind.name().into(),
                injected_s: f.injected_us as f64 * 1e-6,
                detected_s: f.detected_us.map(|d| d as f64 * 1e-6),
                latency_s: f.detected_us.map(|d| (d - f.injected_us) as f64 * 1e-6),
                detected_by: f.by.map(str::to_string),
            })
            .collect();
        let complete = self.complete_us.is_some();
        let success = complete
            && self.collisions.total == self.collisions.unpowered
            && robots.iter().filter(|r| r.expected).all(|r| r.goal_reached)
            && robots.iter().any(|r| r.expected);
        Summary {
            scenario: s.name.clone(),
            seed,
            success,
            complete,
            end_reason: end_reason.to_string(),
            sim_time_s: self.last_utime as f64 * 1e-6,
            mission_time_s: match (self.goal_first_us, self.complete_us) {
                (Some(g), Some(c)) => Some((c - g) as f64 * 1e-6),
                _ => None,
            },
            robots,
            path,
            tracking_error: self.tracking.stats(),
            min_obstacle_clearance_m: self.min_clearance,
            min_robot_separation_m: self.min_separation,
            min_wall_clearance_m: self.min_wall,
            collisions: self.collisions.clone(),
            safety: self.safety.summary(),
            plans_per_s: (self.last_utime > 0)
                .then(|| self.plot.plans.len() as f64 / (self.last_utime as f64 * 1e-6)),
            planner: None,
            formation,
            faults,
            messages: self.counts.clone(),
            ignored: self.intake.ignored.clone(),
            timing: None,
        }
    }

    /// What the plot draws.
    pub fn plot_data(&self) -> PlotData {
        let mut p = self.plot.clone();
        p.known_obstacles = self.known_obstacles();
        p
    }
}
