//! `shoal replay LOG --module planner|formation` and `shoal replay LOG --resim`: replay
//! testing against a run log (see docs/mission.md, "Replay testing").
//!
//! Exit status: 0 identical, 1 different (the first difference is printed), 2 error (damaged
//! log, no scenario, ...).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args as ClapArgs;
use lcm_types::dynamic::TypeRegistry;

use mission::replay::modules::{self, Module, Verdict};
use mission::replay::{report as replay_report, resim};

/// `--module`: the modules [`Module`] can replay, as clap values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModuleArg {
    /// The planner node.
    Planner,
    /// The formation node.
    Formation,
}

impl From<ModuleArg> for Module {
    fn from(m: ModuleArg) -> Self {
        match m {
            ModuleArg::Planner => Module::Planner,
            ModuleArg::Formation => Module::Formation,
        }
    }
}

/// Replay a module against a run log, or re-run the mission, and report any difference.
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
    pub module: Option<ModuleArg>,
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
    /// The team key (default: the scenario's `[security] auth_key_file`). A log recorded from a
    /// signed bus (lcm-logger) is verified with it and what a keyed module would have dropped is
    /// dropped; without a key its signatures are removed unchecked. With --resim the `--inject`
    /// traffic is filtered as `shoal run --auth-key` did.
    // channel-literal: an environment variable, not a channel
    #[arg(long, env = "SHOAL_AUTH_KEY_FILE")]
    pub auth_key: Option<PathBuf>,
}

/// Replays `--module` (default planner) or, with `--resim`, re-runs the mission, and prints
/// `identical: ...` or the first difference. Returns `Ok` when identical; otherwise it exits
/// the process itself: 1 on a difference, 2 on an error (printed: damaged log, no scenario,
/// bad key, ...).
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
    let mut events = modules::read_log(&args.log)?;
    let signed = events
        .iter()
        .any(|e| bus::auth::signed_payload(&e.data).is_some());
    // The scenario names the key file, and on a signed bus its SHOAL_RUN record is signed
    // too: read the scenario from a copy with the trailers removed unchecked. Nothing is
    // replayed from that copy; the key then verifies the events themselves.
    let first = if signed {
        let mut peek = events.clone();
        mission::replay::signed_log::unsign(&mut peek, None);
        modules::run_source(&peek, args.scenario.as_deref(), args.seed)
    } else {
        modules::run_source(&events, args.scenario.as_deref(), args.seed)
    };
    let key_file = match &first {
        Ok(s) => s.scenario.auth_key_file(args.auth_key.as_deref()),
        Err(_) => args.auth_key.as_deref(),
    };
    // The key is read only where it is used: a signed log, or traffic to inject again.
    let key = match key_file {
        Some(p) if signed || (args.resim && args.inject.is_some()) => {
            Some(bus::auth::AuthKey::from_file(p)?)
        }
        _ => None,
    };
    let unsigned = mission::replay::signed_log::unsign(&mut events, key.as_ref());
    if unsigned.signed > 0 {
        let how = if key.is_some() {
            format!(
                "verified with the key, {} dropped as a keyed module would have",
                unsigned.dropped
            )
        } else {
            "signatures removed unchecked (no --auth-key)".to_string()
        };
        eprintln!("note: {} signed events: {how}", unsigned.signed);
    }
    // The log's own scenario record may have been signed: read it from the payloads.
    let source = match first {
        Ok(s) if unsigned.signed == 0 => s,
        _ => modules::run_source(&events, args.scenario.as_deref(), args.seed)?,
    };
    let what = modules::describe(&args.log, &source);
    let reg = TypeRegistry::shoal();
    if args.resim {
        let inject = match &args.inject {
            Some(p) => modules::read_log(p).with_context(|| format!("--inject {}", p.display()))?,
            None => Vec::new(),
        };
        let v = resim::resim(&source, &events, inject, key)?;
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
    let module = args.module.map_or(Module::Planner, Module::from);
    Ok(match modules::replay_module(module, &source, &events)? {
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
