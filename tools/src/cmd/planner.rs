//! `shoal planner`: the planner node on a live bus.
//!
//! The node's logic takes time only from message utimes; this command opens the bus, loads
//! the TOML configuration and runs the node on its own thread (`bus::node::spawn_node`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args as ClapArgs;
use planner::config::PlannerConfig;
use planner::node::PlannerNode;

/// Run the planner node (D* Lite path, leader setpoints) on a live bus.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// LCM URL of the bus.
    #[arg(long, default_value = "udpm://239.255.76.67:7667?ttl=0")]
    pub lcm_url: String,
    /// Allow a udpm ttl above 0 (traffic leaving this host; see docs/security.md).
    #[arg(long)]
    pub allow_network: bool,
    /// Sign everything published and drop unsigned, badly signed and replayed packets: a key
    /// file of at least 16 bytes, mode 600 (docs/security.md). Default: the scenario's
    /// `[security] auth_key_file`, if any.
    // channel-literal: an environment variable, not a channel
    #[arg(long, env = "SHOAL_AUTH_KEY_FILE")]
    pub auth_key: Option<std::path::PathBuf>,
    /// Planner configuration (TOML, see docs/planner.md).
    #[arg(
        long,
        required_unless_present = "scenario",
        conflicts_with = "scenario"
    )]
    pub config: Option<PathBuf>,
    /// Configure the planner (map, inflation, speeds, first leader) from this mission
    /// scenario, as `shoal run` does.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Stop after this many seconds, 0 ..= 1e9 (0: right after starting; default: until
    /// SIGINT/SIGTERM/SIGHUP).
    #[arg(long, value_parser = super::num::parse_seconds_or_zero)]
    pub duration_s: Option<f64>,
    /// When stopped, write what the node handled, dropped and rejected here (JSON).
    #[arg(long)]
    pub stats_out: Option<PathBuf>,
}

/// Configures the planner node from `--config` or the scenario and runs it until a signal or
/// `--duration-s` ([`crate::node_run::run_node`]); a signal is a normal end (`Ok`). Errors
/// without either option, on a bad configuration, or a bus that does not open.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut auth_key = args.auth_key.clone();
    let cfg = match (&args.config, &args.scenario) {
        (Some(p), _) => {
            PlannerConfig::from_file(p).with_context(|| format!("loading {}", p.display()))?
        }
        (None, Some(p)) => {
            let s = mission::scenario::Scenario::from_file(p)?;
            auth_key = s.auth_key_file(auth_key.as_deref()).map(Into::into);
            mission::scenario::setup::planner_config(&s)
        }
        (None, None) => anyhow::bail!("give --config or --scenario"),
    };
    let deadline = match args.duration_s {
        Some(s) if s.is_finite() && s >= 0.0 => Some(Instant::now() + Duration::from_secs_f64(s)),
        Some(_) => anyhow::bail!("--duration-s must be a non-negative number"),
        None => None,
    };
    let node = PlannerNode::new(cfg).context("configuring the planner node")?;
    let lcm = Arc::new(crate::net::open_lcm(
        &args.lcm_url,
        args.allow_network,
        auth_key.as_deref(),
    )?);
    crate::node_run::run_node(lcm, Box::new(node), deadline, args.stats_out.as_deref())?;
    Ok(())
}
