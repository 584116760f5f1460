//! shoal missions as a library: what `shoal run`, `shoal sim`, `shoal eval`, `shoal gen` and
//! `shoal replay` do, without the command line (the `tools` crate is the thin CLI over it).
//!
//! - [`scenario`]: the TOML schema and its loader, validation, seeded fault draws, the module
//!   configurations a scenario sets up, and generated missions;
//! - [`run`]: the deterministic lockstep run, its publication schedule (shared with the
//!   multi-process simulator), the transport, `SHOAL_RUN` and run directories;
//! - [`measure`]: the recorder that judges a run from its messages, the summary, recovery
//!   metrics and the modules' counters;
//! - [`replay`]: a module replayed against a log, the mission re-run, and the difference;
//! - [`eval`]: many seeds or generated missions, aggregated;
//! - [`plot`]: `plot.svg` / `plot.png`; [`backend`]: backend URLs to opened backends.
//!
//! Every fallible function returns [`Result`] with this crate's [`Error`].

/// Returns `Err(Error::$kind(format!(...)))`: `fail!(Scenario, "{key}: must be positive")`.
macro_rules! fail {
    ($kind:ident, $($arg:tt)+) => {
        return Err($crate::Error::$kind(format!($($arg)+)))
    };
}

/// [`fail!`] unless `cond` holds.
macro_rules! ensure {
    ($cond:expr, $kind:ident, $($arg:tt)+) => {
        if !$cond {
            fail!($kind, $($arg)+);
        }
    };
}

pub mod backend;
mod error;
pub mod eval;
pub mod measure;
pub mod plot;
pub mod replay;
pub mod run;
pub mod scenario;

pub use error::{Context, Error, Result};

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
