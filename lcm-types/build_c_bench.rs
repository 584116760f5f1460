//! Build-time half of the codec benchmark (`benches/codec.rs`), included by `build.rs`.
//!
//! With the `c-bench` feature on, runs `lcm-gen -c --c-no-pubsub` over `lcm/shoal/*.lcm` into
//! `$OUT_DIR/lcm_c` and compiles the generated C, plus the shim in `benches/c/shim.c`, into two
//! static libraries linked into the bench. The shim gives the bench encode/decode entry points
//! that work on C structs built once up front, so the bench times only the codec. Without the
//! feature it does nothing, so dependents (which use `default-features = false`) never need
//! lcm-gen or a C compiler.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // build script: a failure stops the build with its message

/// Entry point called from `build.rs`.
pub fn build() {
    #[cfg(feature = "c-bench")]
    imp::build();
}

#[cfg(feature = "c-bench")]
mod imp {
    use std::path::{Path, PathBuf};
    use std::process::Command;

    const HELP: &str = "the `c-bench` feature (on by default for lcm-types itself) needs lcm-gen \
         and the liblcm headers: run scripts/setup.sh, or build with --no-default-features";

    pub fn build() {
        let manifest = PathBuf::from(
            std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
        );
        let out =
            PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join("lcm_c");
        let schema_dir = manifest.join("lcm/shoal");
        let shim = manifest.join("benches/c/shim.c");
        println!("cargo:rerun-if-changed=build_c_bench.rs");
        println!("cargo:rerun-if-changed={}", shim.display());
        println!("cargo:rerun-if-changed={}", schema_dir.display());
        println!("cargo:rerun-if-env-changed=LCM_GEN");

        let mut schemas: Vec<PathBuf> = std::fs::read_dir(&schema_dir)
            .unwrap_or_else(|e| panic!("cannot list {}: {e}", schema_dir.display()))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
            .collect();
        schemas.sort();
        for s in &schemas {
            println!("cargo:rerun-if-changed={}", s.display());
        }

        if out.exists() {
            std::fs::remove_dir_all(&out)
                .unwrap_or_else(|e| panic!("cannot clear {}: {e}", out.display()));
        }
        std::fs::create_dir_all(&out)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", out.display()));
        let lcm_gen = std::env::var_os("LCM_GEN").unwrap_or_else(|| "lcm-gen".into());
        let status = Command::new(&lcm_gen)
            .args(["-c", "--c-no-pubsub", "--c-cpath"])
            .arg(&out)
            .arg("--c-hpath")
            .arg(&out)
            .args(&schemas)
            .status()
            .unwrap_or_else(|e| {
                panic!("cannot run {}: {e}; {HELP}", Path::new(&lcm_gen).display())
            });
        assert!(status.success(), "lcm-gen -c failed ({status}); {HELP}");
        assert!(
            Path::new("/usr/include/lcm/lcm_coretypes.h").is_file(),
            "lcm/lcm_coretypes.h not found; {HELP}"
        );

        let mut generated: Vec<PathBuf> = std::fs::read_dir(&out)
            .unwrap_or_else(|e| panic!("cannot list {}: {e}", out.display()))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "c"))
            .collect();
        generated.sort();

        // lcm-gen's own code: compiled as emitted, its warnings are not ours to fix.
        cc::Build::new()
            .files(&generated)
            .include(&out)
            .warnings(false)
            .compile("shoal_lcm_c");
        cc::Build::new()
            .file(&shim)
            .include(&out)
            .warnings(true)
            .warnings_into_errors(true)
            .compile("shoal_lcm_c_shim");
    }
}
