//! The `shoal` command-line tool as a library: every subcommand ([`cmd`]) over the `mission`
//! crate (scenarios, runs, measurement, replay, eval, plots) and the firmware emulator
//! ([`firmware`]). The binary (`src/main.rs`) is only the clap front end.
// The subcommands' doc comments are also their `--help` text, which names placeholders the
// way clap and every CLI do (`runs/<scenario-name>-seed<N>`); rustdoc would take them for HTML.
#![allow(rustdoc::invalid_html_tags)]

/// `println!` that returns the error (`?`) instead of panicking, e.g. on a closed pipe
/// (`shoal log info --json LOG | head -c 10`); `main` ends quietly on a broken pipe.
#[macro_export]
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*)?
    }};
}

/// `print!` that returns the error instead of panicking (see [`outln!`]).
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($t)*)?
    }};
}

pub mod cmd;
pub mod firmware;
pub mod interrupt;
pub mod net;
pub mod node_run;
pub mod spyjar;
pub mod term;
pub mod types;
