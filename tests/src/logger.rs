//! Debian's `lcm-logger` as a recording peer in udpm tests.
//!
//! lcm-logger subscribes asynchronously and writes an event only when it has received it, so
//! [`LcmLogger::start`] publishes on [`WARMUP_CHANNEL`] until the log file has data (the logger
//! is then known to be subscribed), and [`LcmLogger::wait_for`] keeps nudging until the
//! expected number of events is on disk. [`LcmLogger::stop`] ends it the way a user would
//! (SIGINT), so it closes the file; dropping a logger that was not stopped kills it.
//!
//! ```no_run
//! # fn main() -> Result<(), shoal_tests::peers::PeerError> {
//! let dir = shoal_tests::peers::scratch_dir("logger")?;
//! let url = shoal_tests::netns::TEST_UDPM_URL;
//! let logger = shoal_tests::logger::LcmLogger::start(url, &dir.path().join("x.lcmlog"))?;
//! // ... publish 10 messages ...
//! logger.wait_for(10, std::time::Duration::from_secs(20));
//! let events = logger.stop()?;
//! # Ok(()) }
//! ```

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::eventlog::{LogEvent, LogReader};
use bus::Lcm;

use crate::child::interrupt_and_wait;
use crate::peers::{PeerError, Result};

/// The channel used to nudge the logger; filtered out of [`real_events`].
pub const WARMUP_CHANNEL: &str = "WARMUP";

/// How long [`LcmLogger::start`] waits for the logger to subscribe.
const START_LIMIT: Duration = Duration::from_secs(60);

/// The readable events of `log` except [`WARMUP_CHANNEL`] (empty if it cannot be opened).
pub fn real_events(log: &Path) -> Vec<LogEvent> {
    LogReader::open(log)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .filter(|e| e.channel != WARMUP_CHANNEL)
                .collect()
        })
        .unwrap_or_default()
}

/// A running `lcm-logger --lcm-url=URL -q -f FILE`.
pub struct LcmLogger {
    child: Option<Child>,
    path: PathBuf,
    nudge: Lcm,
}

impl LcmLogger {
    /// Starts the logger on `url`, writing `path`, and returns once it records.
    pub fn start(url: &str, path: &Path) -> Result<Self> {
        let child = Command::new("lcm-logger")
            .arg(format!("--lcm-url={url}"))
            .arg("-q")
            .arg("-f")
            .arg(path)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| {
                PeerError::from(format!(
                    "lcm-logger (package liblcm-bin) does not start: {e}; run scripts/setup.sh"
                ))
            })?;
        let nudge = Lcm::new(url)
            .map_err(|e| PeerError::from(format!("opening {url} to nudge lcm-logger: {e}")))?;
        let logger = Self {
            child: Some(child),
            path: path.to_path_buf(),
            nudge,
        };
        let start = Instant::now();
        while std::fs::metadata(path).map_or(0, |m| m.len()) == 0 {
            if start.elapsed() > START_LIMIT {
                return Err(PeerError::from(format!(
                    "lcm-logger wrote nothing to {} in {START_LIMIT:?}",
                    path.display()
                )));
            }
            logger.poke();
            std::thread::sleep(Duration::from_millis(50));
        }
        Ok(logger)
    }

    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Publishes one [`WARMUP_CHANNEL`] message (the logger writes an event when it arrives).
    pub fn poke(&self) {
        // A failed nudge only delays the logger's flush; `wait_for` reports the count.
        let _ = self.nudge.publish_raw(WARMUP_CHANNEL, b"warm");
    }

    /// Nudges until at least `n` real events are on disk or `limit` passes; returns how many.
    pub fn wait_for(&self, n: usize, limit: Duration) -> usize {
        let start = Instant::now();
        loop {
            let have = real_events(&self.path).len();
            if have >= n || start.elapsed() > limit {
                return have;
            }
            self.poke();
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Stops the logger with SIGINT (killed if it has not exited after 20 s) and returns the
    /// real events it wrote.
    pub fn stop(mut self) -> Result<Vec<LogEvent>> {
        if let Some(child) = self.child.take() {
            interrupt_and_wait(child, Duration::from_secs(20))?;
        }
        Ok(real_events(&self.path))
    }
}

impl Drop for LcmLogger {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
