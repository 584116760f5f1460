//! One module per subcommand of `shoal`, each with its clap `Args` and the `run` that `main`
//! calls; the doc comments of the `Args` fields are the subcommand's `--help` text (its
//! summary line is the `Command` variant's in `main.rs`). Plus [`num`], the checked parsers of
//! every numeric flag, and [`sim_lag`], the back-pressure of `shoal sim`.

pub mod echo;
pub mod eval;
pub mod firmware_emu;
pub mod formation;
pub mod gen;
pub mod lcm_gen;
pub mod log;
pub mod num;
pub mod plan;
pub mod planner;
pub mod publish;
pub mod replay;
pub mod robot;
pub mod run;
pub mod sim;
pub mod sim_lag;
pub mod spy;
