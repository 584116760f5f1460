//! `shoal run SCENARIO.toml`: a whole mission on the sim backend, in one process, lockstep.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args as ClapArgs;

use crate::interrupt::Interrupted;
use mission::run::runner::{self, RunOptions};
use mission::scenario::Scenario;

/// Run a mission scenario (TOML) and write its log, summary and plot.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Scenario file (see docs/mission.md).
    pub scenario: PathBuf,
    /// Run directory (default: runs/<scenario-name>-seed<N>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace a non-empty run directory whole (the new run is written beside it and renamed
    /// into place at the end); without it a non-empty --out is refused.
    #[arg(long)]
    pub force: bool,
    /// Seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Bus: memq:// (default, in-process) or udpm://ADDR:PORT?ttl=0 to make the run visible to
    /// lcm-spy, `shoal spy` and lcm-logger.
    #[arg(long, default_value = "memq://")]
    pub lcm_url: String,
    /// Pace sim time to the wall clock.
    #[arg(long)]
    pub realtime: bool,
    /// Skip plot.svg / plot.png.
    #[arg(long)]
    pub no_plot: bool,
    /// Extra traffic for testing: every event of this .lcmlog is published into the run's bus
    /// at the first step at or after its utime (sim µs), before that step's own messages, and
    /// logged like everything else. The file must hold whole events only.
    #[arg(long, value_name = "FILE.lcmlog")]
    pub inject: Option<PathBuf>,
    /// The team key (a file of at least 16 bytes, mode 600; docs/security.md): `--inject`
    /// traffic is external and is dropped and counted unless signed with it. Default: the
    /// scenario's `[security] auth_key_file`, if any.
    // channel-literal: an environment variable, not a channel
    #[arg(long, env = "SHOAL_AUTH_KEY_FILE")]
    pub auth_key: Option<PathBuf>,
}

/// The events of an `--inject` log; a log with garbage or a cut-off tail is refused.
fn read_inject(path: &std::path::Path) -> anyhow::Result<Vec<bus::eventlog::LogEvent>> {
    let (events, stats) = bus::eventlog::LogReader::read_all(path)
        .with_context(|| format!("--inject {}", path.display()))?;
    if !stats.is_clean() {
        anyhow::bail!(
            "--inject {}: not a clean log ({} garbage bytes skipped, {} bytes of a cut-off \
             event at the end)",
            path.display(),
            stats.skipped_bytes,
            stats.truncated_tail_bytes
        );
    }
    Ok(events)
}

/// Runs the scenario ([`mission::run::runner::run`]), prints the summary table and the paths
/// of the run's files. The mission's outcome is in `summary.json`, not in the result: errors
/// are a bad scenario, `--lcm-url`, `--inject` log or key, a refused run directory and I/O; a
/// run stopped by a signal returns [`Interrupted`] after writing what it had.
pub fn run(args: Args) -> anyhow::Result<()> {
    let scenario = Scenario::from_file(&args.scenario)?;
    runner::check_lcm_url(&args.lcm_url)?;
    let inject = match &args.inject {
        Some(p) => read_inject(p)?,
        None => Vec::new(),
    };
    let seed = args.seed.unwrap_or(scenario.seed);
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| runner::default_out_dir(&scenario, seed));
    let mut opts = RunOptions::new(out_dir);
    opts.seed = Some(seed);
    opts.force = args.force;
    opts.lcm_url = args.lcm_url.clone();
    opts.realtime = args.realtime;
    opts.progress = true;
    opts.plot = !args.no_plot;
    opts.inject = inject;
    opts.auth = match scenario.auth_key_file(args.auth_key.as_deref()) {
        Some(p) => Some(bus::auth::AuthKey::from_file(p)?),
        None => None,
    };
    opts.stop = crate::interrupt::stop_flag()?;
    let out = runner::run(&scenario, &opts)?;
    crate::outln!("{}", out.summary.table());
    crate::outln!("run:     {}", out.dir.display());
    crate::outln!("log:     {}", out.log_path.display());
    crate::outln!("summary: {}", out.summary_path.display());
    crate::outln!("counters: {}", out.counters_path.display());
    if let Some(p) = &out.plot_svg {
        crate::outln!("plot:    {}", p.display());
    }
    if let Some(p) = &out.plot_png {
        crate::outln!("plot:    {}", p.display());
    }
    if out.summary.end_reason == "interrupted" {
        return Err(Interrupted(format!(
            "the log and summary cover the first {:.1} s",
            out.summary.sim_time_s
        ))
        .into());
    }
    Ok(())
}
