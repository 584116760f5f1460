//! The mission runner: `shoal run SCENARIO.toml` and `shoal eval`.
//!
//! - [`scenario`]: the TOML schema; [`validate`]: its checks; [`draw`]: seeded fault draws;
//! - [`setup`]: sim, driver, planner and formation configurations from a scenario;
//! - [`transport`]: the bus (`memq://` in manual dispatch, or `udpm://` with `ttl=0`);
//! - [`runner`]: the deterministic lockstep loop; [`rundir`]: run directories (refused when
//!   not empty, replaced whole with `--force`, locked, never through a symlink);
//! - [`analysis`] and [`summary`]: metrics from the logged messages; [`counters`]: what the
//!   modules counted and rejected (`counters.json`);
//! - [`plot`]: `plot.svg` / `plot.png`; [`eval`]: many seeds, aggregated;
//!   [`generate`]: missions drawn from a seed (`shoal gen`, `shoal eval --generated`).
//! - [`run_info`]: `SHOAL_RUN`; [`replay`], [`replay_report`], [`resim`]: `shoal replay`.

pub mod analysis;
pub mod counters;
pub mod draw;
pub mod eval;
pub mod eval_markdown;
pub mod generate;
pub mod intake;
pub mod plot;
pub mod recovery;
pub mod replay;
pub mod replay_report;
pub mod report;
pub mod resim;
pub mod run_info;
pub mod rundir;
pub mod runner;
pub mod safety_measures;
pub mod scenario;
pub mod setup;
pub mod signed_log;
pub mod summary;
pub mod transport;
pub mod validate;
