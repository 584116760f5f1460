//! Generates the liblcm bindings and builds the raw-C benchmark baseline.
//!
//! liblcm is linked directly with `-llcm` (Debian's `pkg-config lcm` needs glib's `.pc` files,
//! which are not always installed).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // build script: a failure stops the build with its message

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=wrapper.h");
    println!("cargo:rerun-if-changed=csrc/cbench.c");
    println!("cargo:rustc-link-lib=dylib=lcm");

    let out_dir = match env::var("OUT_DIR") {
        Ok(d) => PathBuf::from(d),
        Err(e) => {
            println!("cargo:warning=OUT_DIR not set: {e}");
            std::process::exit(1);
        }
    };

    let bindings = bindgen::Builder::default()
        .header("wrapper.h")
        .allowlist_function("lcm_.*")
        .allowlist_type("lcm_.*")
        .allowlist_var("LCM_.*")
        .derive_debug(true)
        .layout_tests(false)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()))
        .generate();
    let bindings = match bindings {
        Ok(b) => b,
        Err(e) => {
            println!(
                "cargo:warning=bindgen failed on <lcm/lcm.h> ({e}); install liblcm-dev and libclang-dev"
            );
            std::process::exit(1);
        }
    };
    if let Err(e) = bindings.write_to_file(out_dir.join("lcm_bindings.rs")) {
        println!("cargo:warning=writing bindings failed: {e}");
        std::process::exit(1);
    }

    // Raw liblcm publisher/subscriber used as the baseline in benches/bus.rs. Only the bench
    // references its symbols, so the linker drops it from every other binary.
    cc::Build::new()
        .file("csrc/cbench.c")
        .opt_level(2)
        .warnings(true)
        .compile("shoal_bus_cbench");
}
