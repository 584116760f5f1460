//! Locating the `shoal` binary built by the same `cargo test` run.
//!
//! Integration tests in this crate cannot use `CARGO_BIN_EXE_shoal` (the binary belongs to the
//! `tools` package), so they find it next to their own executable: `target/<profile>/deps/<test>`
//! → `target/<profile>/shoal`. `scripts/test.sh` builds it (`cargo build --workspace --bins`)
//! before the tests run.

use std::path::PathBuf;

/// Path of the `shoal` binary; panics with how to build it when missing (tests only).
pub fn shoal_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("test binary lives in target/<profile>/deps");
    let bin = profile_dir.join("shoal");
    assert!(
        bin.is_file(),
        "{} not found: build it first with `cargo build -p tools --bin shoal` (scripts/test.sh does)",
        bin.display()
    );
    bin
}
