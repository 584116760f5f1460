//! The mission crate's one error type.
//!
//! A leaf says what failed: a scenario key that is not valid, a run directory that cannot be
//! used, a log that is not a shoal run's, or an error of the crate underneath (bus, driver, sim,
//! planner, formation, I/O, JSON, TOML). [`Error::Context`] frames around it say what was being
//! done, outermost first, the way `anyhow` chains them: `Display` shows one frame, the
//! [`std::error::Error::source`] chain the rest, and [`Error::report`] the whole chain on one
//! line.

/// Everything that can go wrong in a mission (see the module docs).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A scenario, a generated mission or a value given for one is not valid; the message names
    /// the file and the key path (`s.toml: robots[1].start_m: ...`).
    #[error("{0}")]
    Scenario(String),
    /// A run directory cannot be used: not empty (without `--force`), not a directory, a
    /// symlink, or locked by another run.
    #[error("{0}")]
    RunDir(String),
    /// A log that is damaged, empty, or not the log of one `shoal run` where one is needed.
    #[error("{0}")]
    Log(String),
    /// The run cannot go on: messages still flowing after the round limit, the in-process bus
    /// dropping messages, a bus URL that is refused, a run thread that panicked.
    #[error("{0}")]
    Run(String),
    /// `plot.png` cannot be drawn (or the crate was built without the `png` feature).
    #[error("{0}")]
    Plot(String),
    /// Reading or writing a file or directory.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The bus: opening, subscribing, publishing, event logs, signing.
    #[error(transparent)]
    Bus(#[from] bus::Error),
    /// A backend URL or device.
    #[error(transparent)]
    Hal(#[from] hal::Error),
    /// A robot driver's configuration or backend.
    #[error(transparent)]
    Driver(#[from] driver::Error),
    /// The simulator: its configuration or its world.
    #[error(transparent)]
    Sim(#[from] sim_backend::Error),
    /// A serial robot link.
    #[error(transparent)]
    Serial(#[from] serial_backend::SerialError),
    /// The planner's configuration.
    #[error(transparent)]
    Planner(#[from] planner::Error),
    /// The formation's configuration.
    #[error(transparent)]
    Formation(#[from] formation::Error),
    /// Encoding an LCM message.
    #[error(transparent)]
    Encode(#[from] lcm_types::EncodeError),
    /// Decoding an LCM message.
    #[error(transparent)]
    Decode(#[from] lcm_types::DecodeError),
    /// Writing or reading JSON (`summary.json`, `eval.json`, `counters.json`).
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// Writing a scenario as TOML (`SHOAL_RUN`, `shoal gen`).
    #[error(transparent)]
    TomlWrite(#[from] toml::ser::Error),
    /// What was being done when `source` happened.
    #[error("{context}")]
    Context {
        /// What was being done ("reading scenario s.toml", "robot 2 driver").
        context: String,
        /// Why it failed.
        #[source]
        source: Box<Error>,
    },
}

impl Error {
    /// This error inside a frame that says what was being done.
    pub fn context(self, context: impl Into<String>) -> Self {
        Error::Context {
            context: context.into(),
            source: Box::new(self),
        }
    }

    /// The innermost error: the cause under every [`Error::Context`] frame.
    pub fn root(&self) -> &Error {
        match self {
            Error::Context { source, .. } => source.root(),
            e => e,
        }
    }

    /// The whole chain on one line, outermost first, joined by `": "` (what `anyhow` prints
    /// with `{:#}`).
    pub fn report(&self) -> String {
        let mut out = self.to_string();
        let mut next = std::error::Error::source(self);
        while let Some(e) = next {
            out.push_str(": ");
            out.push_str(&e.to_string());
            next = e.source();
        }
        out
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Adds an [`Error::Context`] frame to a failed result, whatever its error type.
pub trait Context<T> {
    /// Wraps the error in `context`.
    fn context(self, context: impl Into<String>) -> Result<T>;
    /// Wraps the error in the context `f` makes (only called on failure).
    fn with_context<C: Into<String>>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }

    fn with_context<C: Into<String>>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_show_in_the_report_outermost_first_and_the_root_is_the_cause() {
        let e: Result<()> = Err(Error::Scenario("s.toml: run.step_s: too big".into()));
        let e = e
            .context("s.toml")
            .with_context(|| "checking the scenario")
            .unwrap_err();
        assert_eq!(e.to_string(), "checking the scenario");
        assert_eq!(
            e.report(),
            "checking the scenario: s.toml: s.toml: run.step_s: too big"
        );
        assert!(matches!(e.root(), Error::Scenario(m) if m.ends_with("too big")));
    }

    #[test]
    fn an_io_error_keeps_its_kind_under_frames() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = Err::<(), _>(io).context("reading x.toml").unwrap_err();
        assert!(matches!(e.root(), Error::Io(io) if io.kind() == std::io::ErrorKind::NotFound));
        assert_eq!(e.report(), "reading x.toml: no such file");
    }
}
