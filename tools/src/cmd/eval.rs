//! `shoal eval SCENARIO --seeds N [--jobs J]`: many seeds of one scenario, aggregated;
//! `shoal eval --generated N [--family NAME]`: N generated missions, aggregated by family.

use clap::Args as ClapArgs;
use std::path::PathBuf;

use mission::eval::{self, EvalOptions, Missions};
use mission::run::rundir::RunDir;
use mission::scenario::generate::Family;
use mission::scenario::Scenario;

/// Run a scenario over many seeds and aggregate the results (eval.json).
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Scenario file (see docs/mission.md); not with --generated.
    #[arg(required_unless_present = "generated", conflicts_with = "generated")]
    pub scenario: Option<PathBuf>,
    /// Number of seeds to run (of the scenario).
    #[arg(long, default_value_t = 10, value_parser = super::num::parse_runs)]
    pub seeds: u64,
    /// Run N generated missions instead (`shoal gen --seed K` for K = first..first+N).
    #[arg(long, value_name = "N", value_parser = super::num::parse_runs)]
    pub generated: Option<u64>,
    /// With --generated: one family alone (default: the documented mix).
    #[arg(long, requires = "generated", value_parser = super::gen::parse_family)]
    pub family: Option<Family>,
    /// First seed (default: the scenario's, or 1 for generated missions); runs first..first+N.
    #[arg(long)]
    pub first_seed: Option<u64>,
    /// Runs in parallel (default: the number of CPUs).
    #[arg(long, value_parser = super::num::parse_jobs)]
    pub jobs: Option<usize>,
    /// Output directory for eval.json and the per-seed summaries (default: runs/<name>-eval;
    /// generated missions also write scenarios/seed-K.toml there).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace a non-empty output directory whole (written beside it, renamed into place at
    /// the end); without it a non-empty --out is refused.
    #[arg(long)]
    pub force: bool,
    /// Keep every run's log and plot under OUT/runs/seed-N/.
    #[arg(long)]
    pub keep_runs: bool,
}

/// Runs the evaluation into `--out` (refused when not empty, unless `--force`), prints the
/// table (and with `--generated` the families and the command that reproduces each failing
/// seed) and where `eval.json` and the summaries are. Errors on a bad scenario or run directory
/// and on impossible seed ranges; returns [`crate::interrupt::Interrupted`] when a signal cut
/// the evaluation short (`eval.json` then says partial).
pub fn run(args: Args) -> anyhow::Result<()> {
    let scenario = match &args.scenario {
        Some(path) => Some(Scenario::from_file(path)?),
        None => None,
    };
    let (missions, seeds, first_seed) = match (&scenario, args.generated) {
        (Some(s), _) => (Missions::Scenario(s), args.seeds, s.seed),
        (None, Some(n)) => (
            Missions::Generated {
                family: args.family,
            },
            n,
            1,
        ),
        (None, None) => anyhow::bail!("give a scenario file or --generated N"),
    };
    anyhow::ensure!(
        seeds > 0,
        "the number of runs (--seeds or --generated) must be at least 1"
    );
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map_or(1, usize::from)
            .min(256)
    });
    anyhow::ensure!((1..=256).contains(&jobs), "--jobs must be in 1..=256");
    let first_seed = args.first_seed.unwrap_or(first_seed);
    anyhow::ensure!(
        first_seed.checked_add(seeds).is_some(),
        "--first-seed {first_seed} + {seeds} runs: the last seed would pass {}",
        u64::MAX
    );
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-eval", missions.name())));
    // Refused when not empty (unless --force), locked, and with --force written beside the old
    // directory: an eval's summaries/ never mixes with an earlier eval's.
    let dir = RunDir::create(&out_dir, args.force)?;
    let stop = crate::interrupt::stop_flag()?;
    let opts = EvalOptions {
        first_seed,
        seeds,
        jobs,
        out_dir: dir.path().to_path_buf(),
        keep_runs: args.keep_runs,
        progress: true,
        stop,
    };
    let report = eval::evaluate_missions(missions, &opts)?;
    let out_dir = dir.finish()?;
    crate::outln!("{}", report.table());
    if !report.by_family.is_empty() {
        crate::outln!("{}", report.family_table());
        for f in report.failures.iter().chain(&report.errors) {
            if let Some(cmd) = &f.reproduce {
                crate::outln!(
                    "  seed {} ({}): {cmd}",
                    f.seed,
                    f.family.as_deref().unwrap_or("-")
                );
            }
        }
    }
    crate::outln!("eval:      {}", out_dir.join("eval.json").display());
    crate::outln!("summaries: {}", out_dir.join("summaries").display());
    if report.partial {
        return Err(crate::interrupt::Interrupted(format!(
            "partial evaluation: {} of {} seeds not run, eval.json says partial",
            report.seeds_not_run, seeds
        ))
        .into());
    }
    Ok(())
}
