//! Validation of a [`Scenario`]: every impossible value is an error naming its key path.

use crate::scenario::{FaultKindSpec, Scenario, WorldKind, MAX_GRID_CELLS};

fn positive(path: &str, v: f64) -> crate::Result<()> {
    if !(v.is_finite() && v > 0.0) {
        fail!(Scenario, "{path}: must be a positive number, got {v}");
    }
    Ok(())
}

fn non_negative(path: &str, v: f64) -> crate::Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        fail!(Scenario, "{path}: must be a non-negative number, got {v}");
    }
    Ok(())
}

fn finite2(path: &str, v: &[f64; 2]) -> crate::Result<()> {
    if v.iter().any(|x| !x.is_finite()) {
        fail!(Scenario, "{path}: must be finite, got {v:?}");
    }
    Ok(())
}

impl Scenario {
    /// Checks every value; each error names its key path.
    pub fn validate(&self) -> crate::Result<()> {
        let r = &self.run;
        positive("run.duration_s", r.duration_s)?;
        positive("run.step_s", r.step_s)?;
        if !(1e-4..=0.1).contains(&r.step_s) {
            fail!(
                Scenario,
                "run.step_s: must be in [0.0001, 0.1] s, got {}",
                r.step_s
            );
        }
        positive("run.truth_rate_hz", r.truth_rate_hz)?;
        non_negative("run.end_after_goal_s", r.end_after_goal_s)?;
        non_negative("run.arrival_timeout_s", r.arrival_timeout_s)?;

        let w = &self.world;
        finite2("world.min_m", &w.min_m)?;
        finite2("world.max_m", &w.max_m)?;
        for axis in 0..2 {
            if w.max_m[axis] <= w.min_m[axis] {
                fail!(
                    Scenario,
                    "world.max_m: must exceed world.min_m on every axis, got {:?} .. {:?}",
                    w.min_m,
                    w.max_m
                );
            }
        }
        positive("world.cell_size_m", w.cell_size_m)?;
        positive("world.water_depth_m", w.water_depth_m)?;
        non_negative("world.wall_clearance_m", w.wall_clearance_m)?;

        let m = &self.robot;
        positive("robot.radius_m", m.radius_m)?;
        if m.radius_m > 5.0 {
            fail!(
                Scenario,
                "robot.radius_m: {} m is not a small robot (at most 5 m)",
                m.radius_m
            );
        }
        positive("robot.setpoint_timeout_s", m.setpoint_timeout_s)?;
        if let Some(g) = m.position_gain_1_s {
            positive("robot.position_gain_1_s", g)?;
        }
        if let Some(g) = m.velocity_gain_1_s {
            positive("robot.velocity_gain_1_s", g)?;
        }
        if w.water_depth_m < 2.0 * m.radius_m {
            fail!(
                Scenario,
                "world.water_depth_m: {} m is shallower than a robot ({} m)",
                w.water_depth_m,
                2.0 * m.radius_m
            );
        }

        let (map_min, map_max) = self.map_bounds();
        if map_max[0] <= map_min[0] || map_max[1] <= map_min[1] {
            fail!(
                Scenario,
                "world: the tank leaves no room for a robot of radius {} m",
                m.radius_m
            );
        }
        let cells = ((map_max[0] - map_min[0]) / w.cell_size_m).ceil()
            * ((map_max[1] - map_min[1]) / w.cell_size_m).ceil();
        if cells > MAX_GRID_CELLS {
            fail!(
                Scenario,
                "world.cell_size_m: {} m gives {cells} cells (at most {MAX_GRID_CELLS})",
                w.cell_size_m
            );
        }

        let p = &self.planner;
        if let Some(rr) = p.robot_radius_m {
            non_negative("planner.robot_radius_m", rr)?;
        }
        non_negative("planner.safety_margin_m", p.safety_margin_m)?;
        for (name, v) in [
            ("planner.lookahead_m", p.lookahead_m),
            ("planner.off_path_tolerance_m", p.off_path_tolerance_m),
            ("planner.max_speed_m_s", p.max_speed_m_s),
            ("planner.path_repeat_s", p.path_repeat_s),
            ("planner.setpoint_period_s", p.setpoint_period_s),
        ] {
            if let Some(v) = v {
                positive(name, v)?;
            }
        }
        if let Some(v) = p.faulty_robot_radius_m {
            non_negative("planner.faulty_robot_radius_m", v)?;
        }

        self.validate_obstacles()?;
        self.validate_robots(map_min, map_max)?;
        self.validate_goal(map_min, map_max)?;
        self.validate_faults()?;

        if let Some(f) = &self.formation {
            f.validate()
                .map_err(|e| crate::Error::Scenario(format!("formation: {e}")))?;
            for (i, id) in f.robot_ids.iter().enumerate() {
                if self.robot_index(*id).is_none() {
                    fail!(
                        Scenario,
                        "formation.robot_ids[{i}]: no robot with id {id} in [[robots]]"
                    );
                }
            }
        } else if self.robots.len() > 1 {
            fail!(
                Scenario,
                "formation: required with more than one robot ([formation] table missing)"
            );
        }
        self.sensing
            .validate()
            .map_err(|e| crate::Error::Scenario(format!("sensing: {e}")))?;
        self.current
            .validate()
            .map_err(|e| crate::Error::Scenario(format!("current: {e}")))?;
        self.imu
            .validate()
            .map_err(|e| crate::Error::Scenario(format!("imu: {e}")))?;
        Ok(())
    }

    fn validate_obstacles(&self) -> crate::Result<()> {
        for (i, o) in self.obstacles.iter().enumerate() {
            let at = format!("obstacles[{i}]");
            finite2(&format!("{at}.position_m"), &o.position_m)?;
            positive(&format!("{at}.radius_m"), o.radius_m)?;
            non_negative(&format!("{at}.appear_at_s"), o.appear_at_s)?;
            if let Some(v) = o.vanish_at_s {
                if !(v.is_finite() && v > o.appear_at_s) {
                    fail!(
                        Scenario,
                        "{at}.vanish_at_s: must be after appear_at_s ({}), got {v}",
                        o.appear_at_s
                    );
                }
            }
            if let Some(j) = self.obstacles[..i].iter().position(|p| p.id == o.id) {
                fail!(
                    Scenario,
                    "{at}.id: duplicate obstacle id {} (also obstacles[{j}].id)",
                    o.id
                );
            }
        }
        Ok(())
    }

    fn validate_robots(&self, map_min: [f64; 2], map_max: [f64; 2]) -> crate::Result<()> {
        if self.robots.is_empty() {
            fail!(
                Scenario,
                "robots: at least one [[robots]] entry is required"
            );
        }
        let n = self.robots.len();
        let inflation = self.inflation_m();
        for (i, r) in self.robots.iter().enumerate() {
            let at = format!("robots[{i}]");
            if let Some(j) = self.robots[..i].iter().position(|p| p.id == r.id) {
                fail!(
                    Scenario,
                    "{at}.id: duplicate robot id {} (also robots[{j}].id)",
                    r.id
                );
            }
            if r.id < 0 || r.id as usize >= n {
                if n == 1 {
                    fail!(
                        Scenario,
                        "{at}.id: the only robot must have id 0, got {}",
                        r.id
                    );
                }
                fail!(Scenario,
                    "{at}.id: robot ids must be 0 to {} (one per robot: the scenario has {n}), got {}",
                    n - 1,
                    r.id
                );
            }
            finite2(&format!("{at}.start_m"), &r.start_m)?;
            if !r.heading_rad.is_finite() {
                fail!(Scenario, "{at}.heading_rad: must be finite");
            }
            let [x, y] = r.start_m;
            let eps = 1e-9;
            if x < map_min[0] - eps
                || x > map_max[0] + eps
                || y < map_min[1] - eps
                || y > map_max[1] + eps
            {
                fail!(
                    Scenario,
                    "{at}.start_m: ({x}, {y}) is outside the map [{}, {}] x [{}, {}]{}",
                    map_min[0],
                    map_max[0],
                    map_min[1],
                    map_max[1],
                    if self.world.kind == WorldKind::Tank {
                        " (the tank shrunk by the robot radius)"
                    } else {
                        ""
                    }
                );
            }
            for o in self.obstacles.iter().filter(|o| o.appear_at_s <= 0.0) {
                let d = (x - o.position_m[0]).hypot(y - o.position_m[1]);
                if d < o.radius_m + inflation {
                    fail!(Scenario,
                        "{at}.start_m: ({x}, {y}) is inside obstacle {} inflated by robot radius + safety margin \
                         (distance {d:.3} m < {:.3} m)",
                        o.id,
                        o.radius_m + inflation
                    );
                }
            }
            for (j, q) in self.robots[..i].iter().enumerate() {
                let d = (x - q.start_m[0]).hypot(y - q.start_m[1]);
                if d < 2.0 * self.robot.radius_m {
                    fail!(
                        Scenario,
                        "{at}.start_m: overlaps robots[{j}] (distance {d:.3} m < {:.3} m)",
                        2.0 * self.robot.radius_m
                    );
                }
            }
            let scheme = r.backend.split("://").next().unwrap_or("");
            if !r.backend.contains("://") || !["sim", "serial", "replay"].contains(&scheme) {
                fail!(
                    Scenario,
                    "{at}.backend: {:?} is not a sim://, serial:// or replay:// URL",
                    r.backend
                );
            }
        }
        Ok(())
    }

    fn validate_goal(&self, map_min: [f64; 2], map_max: [f64; 2]) -> crate::Result<()> {
        let g = &self.goal;
        finite2("goal.position_m", &g.position_m)?;
        let [x, y] = g.position_m;
        if x < map_min[0] || x > map_max[0] || y < map_min[1] || y > map_max[1] {
            fail!(
                Scenario,
                "goal.position_m: ({x}, {y}) is outside the map [{}, {}] x [{}, {}]",
                map_min[0],
                map_max[0],
                map_min[1],
                map_max[1]
            );
        }
        positive("goal.tolerance_m", g.tolerance_m)?;
        non_negative("goal.at_s", g.at_s)?;
        if g.at_s >= self.run.duration_s {
            fail!(
                Scenario,
                "goal.at_s: {} s is not before run.duration_s ({} s)",
                g.at_s,
                self.run.duration_s
            );
        }
        positive("goal.depth_m", g.depth_m)?;
        let r = self.robot.radius_m;
        if g.depth_m < r || g.depth_m > self.world.water_depth_m - r {
            fail!(
                Scenario,
                "goal.depth_m: {} m does not fit a robot of radius {r} m in {} m of water",
                g.depth_m,
                self.world.water_depth_m
            );
        }
        let inflation = self.inflation_m();
        for o in &self.obstacles {
            let d = (x - o.position_m[0]).hypot(y - o.position_m[1]);
            if d < o.radius_m + inflation && o.vanish_at_s.is_none() {
                fail!(Scenario,
                    "goal.position_m: ({x}, {y}) is inside obstacle {} inflated by robot radius + safety margin \
                     (distance {d:.3} m < {:.3} m)",
                    o.id,
                    o.radius_m + inflation
                );
            }
        }
        Ok(())
    }

    fn validate_faults(&self) -> crate::Result<()> {
        for (i, f) in self.faults.iter().enumerate() {
            let at = format!("faults[{i}]");
            match f.robot.id() {
                Some(id) if self.robot_index(id).is_none() => {
                    fail!(Scenario, "{at}.robot: no robot with id {id} in [[robots]]")
                }
                Some(_) => {}
                None if self.target_candidates(f.robot).is_empty() => fail!(Scenario,
                    "{at}.robot: no follower to draw from (the team has no robot besides its leader)"
                ),
                None => {}
            }
            f.at_s.check(&format!("{at}.at_s"))?;
            if matches!(f.at_s, crate::scenario::draw::TimeSpec::Uniform { .. })
                && f.at_s.max_s() >= self.run.duration_s
            {
                fail!(
                    Scenario,
                    "{at}.at_s.max: {} s is not before run.duration_s ({} s)",
                    f.at_s.max_s(),
                    self.run.duration_s
                );
            }
            if let Some(u) = f.until_s {
                if !(u.is_finite() && u > f.at_s.max_s()) {
                    fail!(
                        Scenario,
                        "{at}.until_s: must be after at_s ({}), got {u}",
                        f.at_s.max_s()
                    );
                }
            }
            if let Some(len) = f.for_s {
                if f.until_s.is_some() {
                    fail!(Scenario, "{at}.for_s: not with until_s (give one of them)");
                }
                len.check(&format!("{at}.for_s"))?;
                if len.min_s() <= 0.0 {
                    fail!(
                        Scenario,
                        "{at}.for_s: must be a positive duration, got {}",
                        len.min_s()
                    );
                }
            }
            match (f.kind, f.thruster) {
                (FaultKindSpec::ThrusterFailure, None) => {
                    fail!(
                        Scenario,
                        "{at}.thruster: required for kind = \"thruster_failure\" (0..3)"
                    )
                }
                (FaultKindSpec::ThrusterFailure, Some(t)) if t >= hal::NUM_THRUSTERS => {
                    fail!(
                        Scenario,
                        "{at}.thruster: must be 0..{}, got {t}",
                        hal::NUM_THRUSTERS - 1
                    )
                }
                (FaultKindSpec::ThrusterFailure, Some(_)) => {}
                (k, Some(_)) => fail!(
                    Scenario,
                    "{at}.thruster: only for kind = \"thruster_failure\", not {:?}",
                    k.name()
                ),
                _ => {}
            }
            if f.silent.is_some() && f.kind != FaultKindSpec::ImuDropout {
                fail!(
                    Scenario,
                    "{at}.silent: only for kind = \"imu_dropout\", not {:?}",
                    f.kind.name()
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {

    use crate::scenario::Scenario;

    pub(crate) const MINIMAL: &str = r#"
        [run]
        duration_s = 30.0
        [world]
        kind = "tank"
        min_m = [0.0, 0.0]
        max_m = [4.0, 6.0]
        cell_size_m = 0.1
        [[robots]]
        id = 0
        start_m = [1.0, 1.0]
        [goal]
        position_m = [3.0, 5.0]
    "#;

    fn err(text: &str) -> String {
        Scenario::from_toml_str("s.toml", text)
            .unwrap_err()
            .report()
    }

    #[test]
    fn minimal_loads_with_defaults() {
        let s = Scenario::from_toml_str("dir/mini.toml", MINIMAL).unwrap();
        assert_eq!(s.name, "mini");
        assert_eq!(s.seed, 1);
        assert_eq!(s.robots[0].backend, "sim://");
        assert_eq!(s.run.step_s, 0.01);
        assert!((s.inflation_m() - 0.3).abs() < 1e-12);
        assert_eq!(s.map_bounds(), ([0.2, 0.2], [3.8, 5.8]));
    }

    #[test]
    fn unknown_key_names_the_table_and_key() {
        let e = err(&MINIMAL.replace("start_m = [1.0, 1.0]", "start_m = [1.0, 1.0]\nstrat = 1"));
        assert!(e.contains("robots[0]"), "{e}");
        assert!(e.contains("unknown field `strat`"), "{e}");
        assert!(e.contains("s.toml"), "{e}");
    }

    #[test]
    fn missing_field_is_named() {
        let e = err(&MINIMAL.replace("cell_size_m = 0.1", ""));
        assert!(
            e.contains("world") && e.contains("missing field `cell_size_m`"),
            "{e}"
        );
    }

    #[test]
    fn impossible_values_name_their_key() {
        let cases = [
            ("duration_s = 30.0", "duration_s = 0.0", "run.duration_s"),
            ("duration_s = 30.0", "duration_s = -5.0", "run.duration_s"),
            (
                "position_m = [3.0, 5.0]",
                "position_m = [3.0, 9.0]",
                "goal.position_m",
            ),
            (
                "start_m = [1.0, 1.0]",
                "start_m = [0.1, 1.0]",
                "robots[0].start_m",
            ),
            (
                "cell_size_m = 0.1",
                "cell_size_m = 0.0",
                "world.cell_size_m",
            ),
        ];
        for (from, to, key) in cases {
            let e = err(&MINIMAL.replace(from, to));
            assert!(e.contains(key), "{to}: {e}");
        }
    }

    #[test]
    fn start_inside_inflated_obstacle() {
        let text =
            format!("{MINIMAL}\n[[obstacles]]\nid = 4\nposition_m = [1.3, 1.0]\nradius_m = 0.1\n");
        let e = err(&text);
        assert!(
            e.contains("robots[0].start_m") && e.contains("inside obstacle 4 inflated"),
            "{e}"
        );
        // An obstacle appearing later is fine at the start.
        let later = text.replace("radius_m = 0.1\n", "radius_m = 0.1\nappear_at_s = 5.0\n");
        assert!(Scenario::from_toml_str("s.toml", &later).is_ok());
    }

    #[test]
    fn duplicate_ids_and_formation_rules() {
        let two = format!("{MINIMAL}\n[[robots]]\nid = 0\nstart_m = [2.0, 1.0]\n");
        let e = err(&two);
        assert!(e.contains("robots[1].id: duplicate robot id 0"), "{e}");
        let two = format!("{MINIMAL}\n[[robots]]\nid = 1\nstart_m = [2.0, 1.0]\n");
        assert!(err(&two).contains("formation: required"));
        let ok = format!("{two}\n[formation]\nline_spacing_m = 1.0\n");
        assert!(Scenario::from_toml_str("s.toml", &ok).is_ok());
    }

    #[test]
    fn fault_keys_are_checked() {
        let f =
            format!("{MINIMAL}\n[[faults]]\nrobot = 0\nkind = \"thruster_failure\"\nat_s = 3.0\n");
        assert!(err(&f).contains("faults[0].thruster"));
        let f =
            format!("{MINIMAL}\n[[faults]]\nrobot = 3\nkind = \"propulsion_stop\"\nat_s = 3.0\n");
        assert!(err(&f).contains("faults[0].robot"));
        let f = format!("{MINIMAL}\n[[faults]]\nrobot = 0\nkind = \"melt\"\nat_s = 3.0\n");
        assert!(err(&f).contains("faults[0].kind"), "{}", err(&f));
    }
}
