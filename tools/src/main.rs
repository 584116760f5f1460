//! `shoal`: the command-line front end of the shoal runtime.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

use shoal_tools::cmd;
use shoal_tools::interrupt::{Interrupted, EXIT_INTERRUPTED};

#[derive(Parser)]
#[command(
    name = "shoal",
    version,
    about = "Runtime and tools for teams of small spherical underwater robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate Rust code from LCM schemas.
    LcmGen(cmd::lcm_gen::Args),
    /// Monitor LCM traffic in the terminal (or start lcm-spy with --gui).
    Spy(cmd::spy::Args),
    /// Print decoded messages on matching channels as JSON lines.
    Echo(cmd::echo::Args),
    /// Publish a message given as JSON.
    Pub(cmd::publish::Args),
    /// Inspect .lcmlog event logs.
    Log(cmd::log::Args),
    /// Run a mission scenario (TOML) and write its log, summary and plot.
    Run(cmd::run::Args),
    /// Run a scenario over many seeds and aggregate the results (eval.json).
    Eval(cmd::eval::Args),
    /// Write a generated mission scenario, drawn from a seed (docs/generate.md).
    Gen(cmd::gen::Args),
    /// Run a scenario's simulator for robot processes on a udpm bus (multi-process missions).
    Sim(cmd::sim::Args),
    /// Run one robot's driver node on a live bus.
    Robot(cmd::robot::Args),
    /// Run the formation node (V/triangle, line, fault handling) on a live bus.
    Formation(cmd::formation::Args),
    /// Plan with D* Lite: Moving AI benchmark problems or a world TOML.
    Plan(cmd::plan::Args),
    /// Run the planner node (D* Lite path, leader setpoints) on a live bus.
    Planner(cmd::planner::Args),
    /// Replay a module against a run log, or re-run the mission, and report any difference.
    Replay(cmd::replay::Args),
    /// Emulate robots' onboard controllers on pseudo-terminals (serial:// without hardware).
    FirmwareEmu(cmd::firmware_emu::Args),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::LcmGen(a) => cmd::lcm_gen::run(a),
        Command::Spy(a) => cmd::spy::run(a),
        Command::Echo(a) => cmd::echo::run(a),
        Command::Pub(a) => cmd::publish::run(a),
        Command::Log(a) => cmd::log::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Robot(a) => cmd::robot::run(a),
        Command::Formation(a) => cmd::formation::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Gen(a) => cmd::gen::run(a),
        Command::Plan(a) => cmd::plan::run(a),
        Command::Planner(a) => cmd::planner::run(a),
        Command::FirmwareEmu(a) => cmd::firmware_emu::run(a),
        Command::Replay(a) => cmd::replay::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // stdout closed under us (`shoal log info --json LOG | head -c 10`): a quiet end.
        Err(e) if broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<Interrupted>() {
            // Stopped by SIGINT/SIGTERM/SIGHUP after writing what it had: 130, never 0.
            Some(i) => {
                eprintln!("{i}");
                ExitCode::from(EXIT_INTERRUPTED)
            }
            None => {
                eprintln!("Error: {e:?}");
                ExitCode::FAILURE
            }
        },
    }
}

/// Whether `e` comes from writing to a closed pipe.
fn broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
