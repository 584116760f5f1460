//! `shoal lcm-gen`: generate Rust code for users' own LCM schemas.
//!
//! ```text
//! shoal lcm-gen --rust -o src/msgs schemas/
//! ```
//!
//! writes one `.rs` file per package (`a.rs`, `a/b.rs` for `a.b`) and a `mod.rs` that lists
//! them; include it with `mod msgs;`. The generated code uses `lcm_types` as its runtime.
//! shoal's own schemas are known, so user schemas may reference `shoal.pose_t` (it becomes
//! `::lcm_types::shoal::Pose`), but they are only generated when given on the command line.

use anyhow::{bail, Context};
use lcm_types::codegen::{self, EmitOptions, StructDef, TypeSet};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Generate Rust code from LCM schemas.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Generate Rust (the only language so far; required so others can be added).
    #[arg(long)]
    pub rust: bool,
    /// Output directory (created if missing).
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// Path of the runtime crate in the generated code.
    #[arg(long, default_value = "::lcm_types", value_name = "PATH")]
    pub runtime: String,
    /// Schema files, or directories searched recursively for `*.lcm`.
    #[arg(required = true, value_name = "FILES")]
    pub files: Vec<PathBuf>,
}

/// Parses the given schemas (with shoal's own for `shoal.*` references), writes one `.rs` file
/// per package and a `mod.rs` under `--out`, and prints each path written. Errors without
/// `--rust`, when no struct is found, and on a schema that does not parse or resolve.
pub fn run(a: Args) -> anyhow::Result<()> {
    if !a.rust {
        bail!("choose the output language: --rust");
    }
    let user = parse_inputs(&a.files)?;
    if user.is_empty() {
        bail!("no structs found in the given schemas");
    }
    let packages: BTreeSet<String> = user.iter().map(|s| s.package.clone()).collect();
    let types = with_shoal(user).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut opts = EmitOptions {
        runtime: a.runtime.clone(),
        packages: Some(packages.iter().cloned().collect()),
        extern_packages: Vec::new(),
    };
    if !packages.contains("shoal") {
        opts.extern_packages
            .push(("shoal".to_string(), format!("{}::shoal", a.runtime)));
    }
    let files = codegen::emit_files(&types, &opts).map_err(|e| anyhow::anyhow!("{e}"))?;
    for (rel, text) in &files {
        let path = a.out.join(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        crate::outln!("{}", path.display());
    }
    Ok(())
}

/// Parses every schema named on the command line (directories recursively).
fn parse_inputs(inputs: &[PathBuf]) -> anyhow::Result<Vec<StructDef>> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            files.extend(codegen::find_schema_files(p).map_err(|e| anyhow::anyhow!("{e}"))?);
        } else {
            files.push(p.clone());
        }
    }
    let mut out = Vec::new();
    for f in &files {
        out.extend(codegen::parse_file(f).map_err(|e| anyhow::anyhow!("{e}"))?);
    }
    Ok(out)
}

/// Resolves the user's structs together with shoal's embedded schemas (those the user did
/// not give again), so references to `shoal.*` types resolve.
fn with_shoal(user: Vec<StructDef>) -> codegen::Result<TypeSet> {
    let given: BTreeSet<String> = user.iter().map(StructDef::full_name).collect();
    let mut all = user;
    for (name, text) in lcm_types::SHOAL_SCHEMAS {
        let embedded =
            codegen::parse_str(&Path::new("shoal").join(name).display().to_string(), text)?;
        all.extend(
            embedded
                .into_iter()
                .filter(|s| !given.contains(&s.full_name())),
        );
    }
    TypeSet::new(all)
}
