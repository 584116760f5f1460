//! `shoal eval SCENARIO --seeds N [--jobs J]`: many seeds of one scenario, aggregated.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;
use clap::Args as ClapArgs;

use crate::mission::eval::{self, EvalOptions};
use crate::mission::scenario::Scenario;

#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Scenario file (see docs/mission.md).
    pub scenario: PathBuf,
    /// Number of seeds to run.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// First seed (default: the scenario's); runs first..first+N.
    #[arg(long)]
    pub first_seed: Option<u64>,
    /// Runs in parallel (default: the number of CPUs).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory for eval.json and the per-seed summaries (default: runs/<name>-eval).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep every run's log and plot under OUT/runs/seed-N/.
    #[arg(long)]
    pub keep_runs: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scenario = Scenario::from_file(&args.scenario)?;
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1");
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    anyhow::ensure!((1..=256).contains(&jobs), "--jobs must be in 1..=256");
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-eval", scenario.name)));
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    let opts = EvalOptions {
        first_seed: args.first_seed.unwrap_or(scenario.seed),
        seeds: args.seeds,
        jobs,
        out_dir: out_dir.clone(),
        keep_runs: args.keep_runs,
        progress: true,
        stop,
    };
    let report = eval::evaluate(&scenario, &opts)?;
    println!("{}", report.table());
    println!("eval:      {}", out_dir.join("eval.json").display());
    println!("summaries: {}", out_dir.join("summaries").display());
    Ok(())
}
