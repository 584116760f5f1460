//! `scenario_toml`: every TOML loader: the mission scenario (`shoal run`'s
//! `mission::scenario::Scenario`, with its validation) and what its sections are
//! made of: `sim_backend::SimConfig`, `planner::config::PlannerConfig`,
//! `formation::config::FormationConfig` and `planner::world::World`.
//!
//! Input: a selector byte (which loader: 0xF0-0xFF the mission scenario, else by value mod 4),
//! then TOML text. For the mission scenario: an
//! accepted scenario, resolved for its seed, travels through its `SHOAL_RUN` message and
//! parses back equal, and its assembled configurations validate and build a world, a planner
//! node and a formation node (small worlds only). Oracles: loading returns `Ok` or
//! an error, never panics; an accepted config serialises back to TOML that loads to an equal
//! config; and what the loader feeds is built without panicking — the simulator world
//! (stepped 5 times under a nominal, a far-beyond-limit or a NaN thrust command, its state
//! finite after), the planner node, the formation node, the world's inflated grid and
//! a plan on it (grid and plan only for small grids, so one input stays fast).

use formation::config::FormationConfig;
use planner::config::PlannerConfig;
use planner::world::World;
use sim_backend::SimConfig;

/// Grids up to this many cells are built; plans run up to `PLAN_CELLS`.
const GRID_CELLS: u64 = 1 << 16;
const PLAN_CELLS: u64 = 1 << 12;

pub fn run(data: &[u8]) {
    let Some((&sel, text)) = data.split_first() else {
        return;
    };
    let text = String::from_utf8_lossy(text);
    // 0xF0..=0xFF select the mission scenario; other bytes keep the older corpus's meaning.
    if sel >= 0xF0 {
        return mission_scenario(&text);
    }
    match sel % 4 {
        0 => sim(&text),
        1 => planner_config(&text),
        2 => formation_config(&text),
        _ => world(&text),
    }
}

fn mission_scenario(text: &str) {
    use mission::{run::run_info, scenario::setup, scenario::Scenario};
    let Ok(s) = Scenario::from_toml_str("fuzz.toml", text) else {
        return;
    };
    let resolved = s.for_seed(s.seed);
    let info = run_info::message(&resolved, resolved.seed)
        .unwrap_or_else(|e| panic!("an accepted scenario has no SHOAL_RUN: {}", e.report()));
    let back = run_info::scenario_of(&info).unwrap_or_else(|e| {
        panic!(
            // channel-literal: message prose
            "SHOAL_RUN's scenario does not load: {}\n{}",
            e.report(),
            info.scenario_toml
        )
    });
    assert_eq!(back, resolved, "scenario changed through SHOAL_RUN");
    let planner = setup::planner_config(&resolved);
    if cells(&planner.grid) > GRID_CELLS || resolved.robots.len() > 16 {
        return;
    }
    if setup::check(&resolved).is_err() {
        return;
    }
    let sim = setup::sim_config(&resolved, resolved.seed);
    let mut world = sim_backend::World::new(sim).expect("a checked scenario builds a world");
    world.step();
    planner::node::PlannerNode::new(planner).expect("a checked scenario builds a planner");
    if let Some(f) = setup::formation_config(&resolved) {
        formation::node::FormationNode::new(f).expect("a checked scenario builds a formation");
    }
}

fn sim(text: &str) {
    let Ok(cfg) = SimConfig::from_toml_str(text) else {
        return;
    };
    let again = cfg
        .to_toml_string()
        .unwrap_or_else(|e| panic!("an accepted SimConfig does not serialise: {e}"));
    let back = SimConfig::from_toml_str(&again)
        .unwrap_or_else(|e| panic!("a serialised SimConfig does not load: {e}\n{again}"));
    assert_eq!(back, cfg, "SimConfig changed through TOML:\n{again}");
    if cfg.robots.len() > 64 || cfg.obstacles.len() > 256 {
        return;
    }
    // A command chosen by the seed: nominal, far beyond the limit (saturates), or NaN
    // (rejected); the state must stay finite either way.
    let thrust_n = [0.5, 1e12, -1e12, f64::NAN][(cfg.seed % 4) as usize];
    let n = cfg.robots.len();
    let mut world = sim_backend::World::new(cfg).expect("a validated SimConfig builds a world");
    for i in 0..n {
        let accepted = world.set_thrust_command(i, [thrust_n; 4]).is_ok();
        assert_eq!(
            accepted,
            thrust_n.is_finite(),
            "thrust {thrust_n} accepted: {accepted}"
        );
        let _ = world.set_servo_command(i, [thrust_n; 8]);
    }
    for _ in 0..5 {
        world.step();
    }
    for r in world.truth().robots {
        let s = &r.state;
        let finite = s.position_in_world_m.iter().all(|v| v.is_finite())
            && s.velocity_in_world_m_s.iter().all(|v| v.is_finite())
            && s.heading_rad.is_finite()
            && s.yaw_rate_rad_s.is_finite();
        assert!(
            finite,
            "robot {} state is not finite after 5 steps: {s:?}",
            r.id
        );
    }
}

fn planner_config(text: &str) {
    let Ok(cfg) = PlannerConfig::from_toml_str("fuzz.toml", text) else {
        return;
    };
    let again = toml::to_string(&cfg)
        .unwrap_or_else(|e| panic!("an accepted PlannerConfig does not serialise: {e}"));
    let back = PlannerConfig::from_toml_str("again.toml", &again)
        .unwrap_or_else(|e| panic!("a serialised PlannerConfig does not load: {e}\n{again}"));
    assert_eq!(back, cfg, "PlannerConfig changed through TOML:\n{again}");
    if cells(&cfg.grid) <= GRID_CELLS {
        planner::node::PlannerNode::new(cfg).expect("a validated PlannerConfig builds a node");
    }
}

fn formation_config(text: &str) {
    let Ok(cfg) = FormationConfig::from_toml_str(text) else {
        return;
    };
    let again = toml::to_string(&cfg)
        .unwrap_or_else(|e| panic!("an accepted FormationConfig does not serialise: {e}"));
    let back = FormationConfig::from_toml_str(&again)
        .unwrap_or_else(|e| panic!("a serialised FormationConfig does not load: {e}\n{again}"));
    assert_eq!(back, cfg, "FormationConfig changed through TOML:\n{again}");
    formation::node::FormationNode::new(cfg).expect("a validated FormationConfig builds a node");
}

fn world(text: &str) {
    let Ok(w) = World::from_toml_str("fuzz.toml", text) else {
        return;
    };
    let again =
        toml::to_string(&w).unwrap_or_else(|e| panic!("an accepted World does not serialise: {e}"));
    let back = World::from_toml_str("again.toml", &again)
        .unwrap_or_else(|e| panic!("a serialised World does not load: {e}\n{again}"));
    assert_eq!(back, w, "World changed through TOML:\n{again}");
    let n = cells(&w.grid);
    if n > GRID_CELLS || w.obstacles.len() > 64 {
        return;
    }
    let grid = w.grid().expect("a validated World builds its grid");
    assert_eq!(u64::from(grid.width()) * u64::from(grid.height()), n);
    if n <= PLAN_CELLS {
        let (_planner, plan) = w.plan().expect("a validated World plans");
        let _ = plan.status.name();
    }
}

/// Cells of a validated grid config.
fn cells(g: &planner::grid::GridConfig) -> u64 {
    g.validate()
        .map_or(u64::MAX, |(w, h)| u64::from(w) * u64::from(h))
}
