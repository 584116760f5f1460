//! `shoal plan`: solve Moving AI benchmark problems (`--map FILE.map --scen FILE.scen`) or
//! plan once in a world TOML (`--scenario FILE.toml`, schema in docs/planner.md) with D* Lite.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args as ClapArgs;
use planner::grid_planner::{GridPlanner, PlanStatus};
use planner::movingai;
use planner::world::World;
use serde_json::json;

/// Relative tolerance on Moving AI optimal lengths (old files carry 5-6 significant digits).
const TOLERANCE: f64 = 1e-4;

/// Plan with D* Lite: Moving AI benchmark problems or a world TOML.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Moving AI map (`type octile`).
    #[arg(long, requires = "scen", conflicts_with = "scenario")]
    pub map: Option<PathBuf>,
    /// Moving AI scenario file (`version 1`) for --map.
    #[arg(long, requires = "map")]
    pub scen: Option<PathBuf>,
    /// A world TOML (bounds, resolution, robot radius, margin, start, goal, obstacles).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// One JSON object per problem line instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Writes one line to stdout; `Ok(false)` once the reader has gone (broken pipe).
fn emit(line: &str) -> anyhow::Result<bool> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}") {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e.into()),
    }
}

/// Solves every problem of `--scen` on `--map` (a table or JSON lines on stdout, totals on
/// stderr) and errors if any length misses the optimal one (relative tolerance 1e-4); or plans
/// once in the `--scenario` world and prints the status, length and waypoints (world frame, m).
/// Errors on any other combination of options and on files that do not load.
pub fn run(args: Args) -> anyhow::Result<()> {
    match (&args.map, &args.scen, &args.scenario) {
        (Some(m), Some(s), None) => run_scen(m, s, args.json),
        (None, None, Some(w)) => run_world(w, args.json),
        _ => anyhow::bail!("give either --map FILE.map --scen FILE.scen, or --scenario FILE.toml"),
    }
}

fn run_scen(map_path: &Path, scen_path: &Path, as_json: bool) -> anyhow::Result<()> {
    let map = movingai::load_map(map_path)?;
    let problems = movingai::load_scen(scen_path)?;
    let grid = map.to_grid().context("building the grid")?;
    let mut gp = GridPlanner::new(grid);
    let (mut matched, mut total_exp, mut total_us) = (0usize, 0u64, 0u128);
    if !as_json {
        emit(&format!(
            "{:>5} {:>11} {:>11} {:>8} {:>12} {:>12} {:>10} {:>9}",
            "index", "start", "goal", "status", "length", "optimal", "expansions", "micros"
        ))?;
    }
    for (index, p) in problems.iter().enumerate() {
        if (p.width, p.height) != (map.width, map.height) {
            anyhow::bail!(
                "{}:{}: problem is for a {}x{} map, {} is {}x{}",
                scen_path.display(),
                p.line,
                p.width,
                p.height,
                map_path.display(),
                map.width,
                map.height
            );
        }
        let start = gp.grid().index(p.start.0, p.start.1);
        let goal = gp.grid().index(p.goal.0, p.goal.1);
        gp.set_start(Some(start));
        // A fresh search per problem (clearing the goal first forces a re-initialization
        // even when consecutive problems share a goal).
        gp.set_goal(None);
        gp.set_goal(Some(goal));
        let t0 = Instant::now();
        let plan = gp.plan()?;
        let micros = t0.elapsed().as_micros();
        let length = plan.length_cells;
        let ok = plan.status == PlanStatus::Ok
            && (length - p.optimal).abs() <= TOLERANCE * p.optimal.max(1.0)
            || plan.status == PlanStatus::AtGoal && p.optimal == 0.0;
        matched += usize::from(ok);
        total_exp += plan.expansions;
        total_us += micros;
        if as_json {
            let line = json!({
                "index": index,
                "line": p.line,
                "start": [p.start.0, p.start.1],
                "goal": [p.goal.0, p.goal.1],
                "status": plan.status.name(),
                "length": length,
                "optimal": p.optimal,
                "match": ok,
                "expansions": plan.expansions,
                "micros": micros as u64,
            });
            if !emit(&line.to_string())? {
                return Ok(());
            }
        } else if !emit(&format!(
            "{index:>5} {:>11} {:>11} {:>8} {length:>12.6} {:>12.6} {:>10} {micros:>9}{}",
            format!("{},{}", p.start.0, p.start.1),
            format!("{},{}", p.goal.0, p.goal.1),
            plan.status.name(),
            p.optimal,
            plan.expansions,
            if ok { "" } else { "  MISMATCH" }
        ))? {
            return Ok(());
        }
    }
    let n = problems.len();
    eprintln!("{matched}/{n} problems match the optimal length (tolerance {TOLERANCE:e} relative); {total_exp} expansions, {total_us} us");
    if matched != n {
        anyhow::bail!("{} of {n} problems do not match", n - matched);
    }
    Ok(())
}

fn run_world(path: &Path, as_json: bool) -> anyhow::Result<()> {
    let world = World::load(path)?;
    let t0 = Instant::now();
    let (gp, plan) = world.plan()?;
    let micros = t0.elapsed().as_micros() as u64;
    let res = gp.grid().resolution_m();
    let waypoints: Vec<[f64; 2]> = plan
        .cells
        .iter()
        .map(|&c| gp.grid().center_m(c).into())
        .collect();
    if as_json {
        let v = json!({
            "status": plan.status.name(),
            "length_m": plan.length_cells * res,
            "expansions": plan.expansions,
            "micros": micros,
            "blocked_cells": gp.grid().num_blocked(),
            "waypoints_in_world_m": waypoints,
        });
        emit(&v.to_string())?;
    } else {
        emit(&format!(
            "status {}  length {:.3} m  {} waypoints  {} expansions  {} us  ({}x{} cells, {} blocked)",
            plan.status.name(),
            plan.length_cells * res,
            waypoints.len(),
            plan.expansions,
            micros,
            gp.grid().width(),
            gp.grid().height(),
            gp.grid().num_blocked()
        ))?;
        for w in &waypoints {
            if !emit(&format!("{:.3} {:.3}", w[0], w[1]))? {
                break;
            }
        }
    }
    Ok(())
}
