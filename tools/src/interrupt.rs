//! Ending on a signal: SIGINT, SIGTERM and SIGHUP all set one stop flag (the `ctrlc` crate
//! with its `termination` feature); a command that stopped early on it, after writing what it
//! had, returns [`Interrupted`] and the binary exits with [`EXIT_INTERRUPTED`] (128 + SIGINT,
//! the shell's convention), never 0.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;

/// The exit status of an interrupted command.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A command ended early by a signal; the message says what was written.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// A flag set by SIGINT, SIGTERM or SIGHUP (installed once per process).
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the SIGINT/SIGTERM/SIGHUP handler")?;
    Ok(stop)
}
