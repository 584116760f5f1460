//! Property tests of navigation in unknown terrain (many small change batches, the start
//! moving between them): after every D* Lite replan its cost equals a fresh A*'s on the
//! known map, every cell below the bar (`g*(s) + h(s_start, s) < g*(s_start)`, from a fresh
//! backward A*) has its true `g`, the replan expanded at least every such cell whose `g` was
//! wrong before it (the bound `nav::BoundedDStar` sums), every move lies on a shortest
//! known path, and the robot reaches the goal exactly when the true map connects start and
//! goal.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use planner::astar::AStar;
use planner::cost::INF;
use planner::graph::{Graph, NodeId};
use planner::grid::Grid;
use planner::mapgen;
use planner::nav::{self, DStarReplanner, NoTimer, Replanner};

use proptest::prelude::*;

/// D* Lite, checked against A* at every call.
#[derive(Default)]
struct Checked {
    inner: DStarReplanner,
    astar: AStar,
    backward: AStar,
    failure: Option<String>,
}

impl Checked {
    fn fail(&mut self, msg: String) {
        self.failure.get_or_insert(msg);
    }
}

impl Replanner for Checked {
    fn replan(
        &mut self,
        known: &mut Grid,
        start: NodeId,
        goal: NodeId,
    ) -> planner::Result<(bool, u64)> {
        // Cells below the bar on the known map, with their true distance to the goal and
        // D* Lite's `g` before the replan.
        let below: Vec<_> = nav::cells_below_bar(known, &mut self.backward, start, goal)
            .into_iter()
            .map(|(s, g_star)| (s, g_star, self.inner.dstar().map_or(INF, |d| d.g(s))))
            .collect();
        let r = self.inner.replan(known, start, goal)?;
        let must = below.iter().filter(|&&(_, g, before)| g != before).count() as u64;
        if r.1 < must {
            self.fail(format!(
                "replan at {start}: {} expansions, but {must} cells below the bar had a wrong g",
                r.1
            ));
        }
        for &(s, g_star, _) in &below {
            let g = self.inner.dstar().map_or(INF, |d| d.g(s));
            if g != g_star {
                self.fail(format!(
                    "replan at {start}: g({s}) = {g} below the bar, true {g_star}"
                ));
            }
        }
        let d = self.inner.dstar().map_or(INF, |d| d.cost_to_goal());
        let a = self
            .astar
            .search(known, start, goal)
            .map_or(INF, |p| p.cost);
        if d != a {
            self.fail(format!("replan at {start}: D* Lite cost {d}, A* {a}"));
        }
        if r.0 != (a != INF) {
            self.fail(format!("replan at {start}: found {} but A* cost {a}", r.0));
        }
        Ok(r)
    }

    fn next_cell(&mut self, known: &Grid, pos: NodeId) -> Option<NodeId> {
        let next = self.inner.next_cell(known, pos)?;
        let goal = self.inner.dstar().map(|d| d.goal())?;
        let here = self.astar.search(known, pos, goal).map_or(INF, |p| p.cost);
        let there = self.astar.search(known, next, goal).map_or(INF, |p| p.cost);
        let step = known.cost(pos, next);
        if step == INF || step.saturating_add(there) != here {
            self.fail(format!(
                "move {pos} -> {next} is not on a shortest path: {step} + {there} != {here}"
            ));
        }
        Some(next)
    }
}

fn run(
    w: u32,
    h: u32,
    density: f64,
    rooms: bool,
    seed: u64,
    r: u32,
) -> std::result::Result<(), TestCaseError> {
    let map = if rooms {
        mapgen::room_map(w, h, 5, 2, 0.2, seed)
    } else {
        mapgen::random_map(w, h, density, seed)
    };
    let mut truth = map.to_grid().unwrap();
    let (s, g) = (truth.index(0, 0), truth.index(w - 1, h - 1));
    truth.set_wall(s, false);
    truth.set_wall(g, false);
    truth.take_changes();
    let reachable = AStar::new().search(&truth, s, g).is_some();
    let mut rp = Checked::default();
    let stats = nav::navigate(&truth, s, g, r, &mut rp, &mut NoTimer).unwrap();
    if let Some(f) = rp.failure {
        return Err(TestCaseError::fail(f));
    }
    prop_assert_eq!(stats.reached, reachable);
    if let (Some(d), true) = (rp.inner.dstar(), stats.reached) {
        prop_assert!(d.expansions_total() > 0);
        prop_assert_eq!(stats.trajectory.last().copied(), Some(g));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn dstar_navigation_matches_astar_at_every_step(
        w in 4u32..40,
        h in 4u32..40,
        density in 0.0f64..0.4,
        rooms in any::<bool>(),
        seed in any::<u64>(),
        r in 1u32..5,
    ) {
        run(w, h, density, rooms, seed, r)?;
    }
}

/// Larger maps, fixed seeds: long runs with many km updates.
#[test]
fn long_navigation_runs_match_astar() {
    for (i, density) in [0.1, 0.2, 0.3].into_iter().enumerate() {
        for r in [1, 3, 7] {
            run(96, 96, density, false, 100 + i as u64, r).unwrap();
        }
    }
    for r in [1, 3] {
        run(96, 96, 0.0, true, 7, r).unwrap();
    }
}
