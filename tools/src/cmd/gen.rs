//! `shoal gen --seed N [--family NAME] [--out FILE.toml]`: one generated mission scenario.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args as ClapArgs;

use mission::scenario::generate::{self, Family};

/// Write a generated mission scenario, drawn from a seed (docs/generate.md).
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Seed: the same seed gives the same file on every machine.
    #[arg(long)]
    pub seed: u64,
    /// One family alone (no-fault, leader-stop, follower-stop, thruster-failure, imu-dropout,
    /// feed-dropout, two-faults); default: drawn from the documented mix (docs/generate.md).
    #[arg(long, value_parser = parse_family)]
    pub family: Option<Family>,
    /// Where to write the scenario (default: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `--family NAME`.
pub fn parse_family(name: &str) -> Result<Family, String> {
    Family::from_name(name).ok_or_else(|| {
        format!(
            "unknown family `{name}`; the families are {}",
            Family::names()
        )
    })
}

/// Generates the mission of `--seed` and writes its TOML to `--out` (with a one-line account on
/// stderr) or to stdout. Errors when the generated scenario does not validate or is not
/// passable (a generator bug), or the file cannot be written.
pub fn run(args: Args) -> anyhow::Result<()> {
    let g = generate::generate(args.seed, args.family)
        .with_context(|| format!("generating the mission of seed {}", args.seed))?;
    match &args.out {
        Some(path) => {
            std::fs::write(path, &g.text).with_context(|| format!("writing {}", path.display()))?;
            eprintln!(
                "{}: family {}, {} robot(s), {:.1} m, {} obstacles, {} fault(s)",
                path.display(),
                g.mission.family,
                g.mission.layout.team,
                g.mission.layout.length_m,
                g.scenario.obstacles.len(),
                g.scenario.faults.len()
            );
        }
        None => crate::out!("{}", g.text),
    }
    Ok(())
}
