//! The `shoal` command-line tool as a library: every subcommand ([`cmd`]), the mission runner
//! ([`mission`]: scenario schema and loader, lockstep runner, analysis, plot, eval, replay),
//! backend URLs ([`backend`]) and the firmware emulator ([`firmware`]). The binary
//! (`src/main.rs`) is only the clap front end; the library exists so that the fuzz targets in
//! `fuzz/` can reach the scenario loader.

pub mod backend;
pub mod cmd;
pub mod firmware;
pub mod mission;
pub mod node_run;
pub mod spyjar;
pub mod types;
