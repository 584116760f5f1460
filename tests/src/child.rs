//! Child processes in tests: interrupt like a user would, and never leave orphans.
//!
//! ```no_run
//! let sleeper = std::process::Command::new("sleep").arg("60").spawn().unwrap();
//! let guard = shoal_tests::child::KillOnDrop::new(sleeper); // killed when the test panics
//! let out = shoal_tests::child::interrupt_and_wait(guard.into_inner(), std::time::Duration::from_secs(5));
//! ```

use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

use crate::peers::{PeerError, Result};

/// A child that is killed and reaped when dropped (e.g. when an assertion fails).
pub struct KillOnDrop(Option<Child>);

impl KillOnDrop {
    /// Guards `child`: from now on dropping the guard kills and reaps it.
    pub fn new(child: Child) -> Self {
        Self(Some(child))
    }

    /// The child, no longer guarded.
    pub fn into_inner(mut self) -> Child {
        // `new` always stores a child and this is the only place that takes it.
        self.0
            .take()
            .unwrap_or_else(|| unreachable!("KillOnDrop holds its child"))
    }

    /// The guarded child.
    pub fn get_mut(&mut self) -> &mut Child {
        self.0
            .as_mut()
            .unwrap_or_else(|| unreachable!("KillOnDrop holds its child"))
    }
}

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Sends SIGINT, waits up to `limit` for the child to exit, kills it otherwise, and returns
/// its output (piped stdout/stderr are read; others are empty).
pub fn interrupt_and_wait(child: Child, limit: Duration) -> Result<Output> {
    // If kill fails the child has already exited: it is collected all the same.
    Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status()
        .map_err(|e| PeerError::from(format!("running kill -INT: {e}")))?;
    wait_or_kill(child, limit)
}

/// Waits up to `limit` for the child to exit on its own, kills it otherwise; returns its output.
pub fn wait_or_kill(mut child: Child, limit: Duration) -> Result<Output> {
    let start = Instant::now();
    while child
        .try_wait()
        .map_err(|e| PeerError::from(format!("waiting for child: {e}")))?
        .is_none()
        && start.elapsed() < limit
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    child
        .wait_with_output()
        .map_err(|e| PeerError::from(format!("collecting child output: {e}")))
}
