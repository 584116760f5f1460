//! Running a mission: [`runner`] is the deterministic lockstep loop of `shoal run`;
//! [`schedule`] what the simulator publishes after each step, shared with the multi-process
//! `shoal sim`; [`transport`] the run's bus (`memq://` in manual dispatch, or `udpm://` with `ttl=0`);
//! [`run_info`] the `SHOAL_RUN` message that opens every log; [`rundir`] run directories
//! (refused when not empty, replaced whole with `--force`, locked, never through a symlink).

pub mod run_info;
pub mod rundir;
pub mod runner;
pub mod schedule;
pub mod transport;
