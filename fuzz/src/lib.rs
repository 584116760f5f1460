//! The checks behind shoal's fuzz targets (`fuzz_targets/*.rs` are one-line wrappers).
//!
//! Each module has a `run(data: &[u8])` that feeds `data` to one input path of shoal and
//! panics when an oracle fails (libFuzzer reports the panic as a crash). The same functions
//! replay the committed corpus and every regression artifact in `tests/replay.rs`, so the
//! findings stay fixed on a stable toolchain without libFuzzer.

pub mod alloc;
pub mod dynamic_codec;
pub mod generated_decode;
pub mod lcm_parser;
pub mod lcmlog_reader;
pub mod scenario_toml;
pub mod serial_frame;

/// A target's check: feeds one input, panics when an oracle fails.
pub type Check = fn(&[u8]);

/// Every target, by name (the directory names under `corpus/` and `regressions/`).
pub const TARGETS: &[(&str, Check)] = &[
    ("lcm_parser", lcm_parser::run),
    ("generated_decode", generated_decode::run),
    ("dynamic_codec", dynamic_codec::run),
    ("lcmlog_reader", lcmlog_reader::run),
    ("serial_frame", serial_frame::run),
    ("scenario_toml", scenario_toml::run),
];
