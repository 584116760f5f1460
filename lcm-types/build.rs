//! Generates the shoal message types (and the test corpus) from the `.lcm` schemas.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // build script: a failure stops the build with its message

#[allow(dead_code, unused_imports)]
#[path = "src/codegen/mod.rs"]
mod codegen;

#[path = "build_c_bench.rs"]
mod c_bench;

use std::path::{Path, PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=lcm/shoal");
    println!("cargo:rerun-if-changed=src/codegen");
    println!("cargo:rerun-if-changed=tests/fixtures/lcm");
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = generate(&manifest, &out) {
        // A schema error fails the build with its file:line:col message.
        eprintln!("{e}");
        std::process::exit(1);
    }
    c_bench::build();
}

fn generate(manifest: &Path, out: &Path) -> Result<(), String> {
    let shoal_dir = manifest.join("lcm/shoal");
    let shoal_files = codegen::find_schema_files(&shoal_dir).map_err(|e| e.to_string())?;
    let shoal = codegen::TypeSet::from_files(&shoal_files).map_err(|e| e.to_string())?;
    let opts = codegen::EmitOptions {
        packages: Some(vec!["shoal".to_string()]),
        ..codegen::EmitOptions::in_crate()
    };
    let code = codegen::emit_rust(&shoal, &opts).map_err(|e| e.to_string())?;
    write(&out.join("shoal.rs"), &code)?;

    let mut schemas = String::from(
        "/// The shoal schemas embedded at build time: `(file name, text)`.\n\
         pub const SHOAL_SCHEMAS: &[(&str, &str)] = &[\n",
    );
    for f in &shoal_files {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        schemas.push_str(&format!(
            "    ({name:?}, include_str!({:?})),\n",
            f.display().to_string()
        ));
    }
    schemas.push_str("];\n");
    write(&out.join("schemas.rs"), &schemas)?;

    // The test corpus (tricky schemas), which may reference shoal's types.
    let corpus_files = codegen::find_schema_files(manifest.join("tests/fixtures/lcm"))
        .map_err(|e| e.to_string())?;
    let mut corpus_structs = Vec::new();
    for f in &corpus_files {
        corpus_structs.extend(codegen::parse_file(f).map_err(|e| e.to_string())?);
    }
    let packages: Vec<String> = corpus_structs
        .iter()
        .map(|s| s.package.clone())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let corpus = shoal.with(corpus_structs).map_err(|e| e.to_string())?;
    let opts = codegen::EmitOptions {
        packages: Some(packages),
        extern_packages: vec![("shoal".to_string(), "crate::shoal".to_string())],
        ..codegen::EmitOptions::in_crate()
    };
    let code = codegen::emit_rust(&corpus, &opts).map_err(|e| e.to_string())?;
    write(&out.join("corpus.rs"), &code)
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    // Leave the file alone when unchanged so dependents are not rebuilt.
    if std::fs::read_to_string(path).ok().as_deref() == Some(text) {
        return Ok(());
    }
    std::fs::write(path, text).map_err(|e| format!("{}: error: cannot write: {e}", path.display()))
}
