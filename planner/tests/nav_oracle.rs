//! Property tests of navigation in unknown terrain (many small change batches, the start
//! moving between them): after every D* Lite replan its cost equals a fresh A*'s on the
//! known map, every move it makes lies on a shortest known path, and the robot reaches the
//! goal exactly when the true map connects start and goal.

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
        let r = self.inner.replan(known, start, goal)?;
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
