//! `shoal replay LOG --module planner|formation` and `shoal replay LOG --resim`: replay
//! testing against a run log (see docs/mission.md, "Replay testing").
//!
//! Exit status: 0 identical, 1 different (the first difference is printed), 2 error (damaged
//! log, no scenario, ...).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args as ClapArgs;
use lcm_types::dynamic::TypeRegistry;

use crate::mission::replay::{self, Module, Verdict};
use crate::mission::{replay_report, resim};

#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Run log (`run.lcmlog` of `shoal run`).
    pub log: PathBuf,
    /// Replay this module against the log: fed the recorded messages it subscribes to, it must
    /// publish exactly what the log says it published.
    #[arg(
        long,
        value_enum,
        required_unless_present = "resim",
        conflicts_with = "resim"
    )]
    pub module: Option<Module>,
    /// Re-run the whole mission from the log's scenario and seed and compare the logs event by
    /// event.
    #[arg(long)]
    pub resim: bool,
    /// Scenario file: needed for logs without SHOAL_RUN; overrides the log's otherwise.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// Seed (default: the log's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// With --resim: the `--inject` log the recorded run was made with (not recorded in
    /// SHOAL_RUN).
    #[arg(long, value_name = "FILE.lcmlog", requires = "resim")]
    pub inject: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match check(&args) {
        Ok(true) => Ok(()),
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2)
        }
    }
}

/// True if identical.
fn check(args: &Args) -> anyhow::Result<bool> {
    let events = replay::read_log(&args.log)?;
    let source = replay::run_source(&events, args.scenario.as_deref(), args.seed)?;
    let what = replay::describe(&args.log, &source);
    let reg = TypeRegistry::shoal();
    if args.resim {
        let inject = match &args.inject {
            Some(p) => replay::read_log(p).with_context(|| format!("--inject {}", p.display()))?,
            None => Vec::new(),
        };
        let v = resim::resim(&source, &events, inject)?;
        return Ok(match v {
            resim::ResimVerdict::Identical { events, channels } => {
                crate::outln!(
                    "identical: {events} events on {channels} channels (re-run of {what})"
                );
                true
            }
            _ => {
                crate::out!("{}", resim::render_difference(&reg, &v));
                false
            }
        });
    }
    let module = args.module.unwrap_or(Module::Planner);
    Ok(match replay::replay_module(module, &source, &events)? {
        Verdict::Identical(a) => {
            let note = a.note.map(|n| format!("; {n}")).unwrap_or_default();
            crate::outln!(
                "identical: {} messages on {} channels ({} replay: {} recorded inputs from {what}{note})",
                a.messages,
                a.channels.len(),
                module.name(),
                a.inputs
            );
            true
        }
        Verdict::Different(d) => {
            crate::out!("{}", replay_report::module_difference(&reg, &events, &d));
            false
        }
    })
}
