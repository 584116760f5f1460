//! The LCM code generator: schema parser, semantic checks, fingerprints and the Rust emitter.
//!
//! This module depends only on `std` and `thiserror`: `build.rs` compiles it on its own with
//! `#[path = "src/codegen/mod.rs"] mod codegen;`, so everything inside refers to its siblings
//! through `super::` paths.
//!
//! ```
//! use lcm_types::codegen::{emit_rust, EmitOptions, TypeSet};
//!
//! let ts = TypeSet::from_sources(&[(
//!     "demo.lcm",
//!     "package demo; struct ping_t { int64_t utime; int32_t n; double v[n]; }",
//! )])
//! .unwrap();
//! assert_eq!(ts.fingerprint("demo.ping_t").map(|f| f != 0), Some(true));
//! let code = emit_rust(&ts, &EmitOptions::default()).unwrap();
//! assert!(code.contains("pub struct Ping"));
//! ```

pub mod ast;
mod doc;
mod emit_codec;
mod emit_rust;
mod fingerprint;
mod lexer;
mod naming;
mod parser;
mod semantic;
mod typeset;

pub use ast::{ConstDef, ConstValue, Dim, Member, Pos, Primitive, StructDef, TypeRef};
pub use emit_rust::{emit_files, emit_rust, EmitOptions, HEADER};
pub use fingerprint::{base_hash, hash_string_update, hash_update};
pub use naming::{rust_field_name, rust_module_path, rust_type_name};
pub use typeset::{TypeInfo, TypeSet, MAX_TYPE_DEPTH};

use std::fmt;
use std::path::Path;

/// A schema error with its location. `Display` prints `file:line:col: error: message`
/// (or `file: error: message` when the error concerns the whole file, `line == 0`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    /// The schema file as given to the parser (or what the error is about, e.g. `package p`).
    pub file: String,
    /// Line, from 1; 0 when the error concerns the whole file.
    pub line: u32,
    /// Column, from 1, in characters; 0 with `line == 0`.
    pub col: u32,
    /// What is wrong, without the location.
    pub message: String,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: error: {}", self.file, self.message)
        } else {
            write!(
                f,
                "{}:{}:{}: error: {}",
                self.file, self.line, self.col, self.message
            )
        }
    }
}

impl std::error::Error for Error {}

impl Error {
    /// An error at `pos` in `file`.
    pub fn at(file: &str, pos: Pos, message: impl Into<String>) -> Self {
        Self {
            file: file.to_string(),
            line: pos.line,
            col: pos.col,
            message: message.into(),
        }
    }

    /// An error about a whole file (e.g. it cannot be read).
    pub fn file(file: &str, message: impl Into<String>) -> Self {
        Self::at(file, Pos::default(), message)
    }
}

/// Result of the code generator's functions: a schema [`Error`] on failure.
pub type Result<T> = std::result::Result<T, Error>;

/// Parses schema text. `file_name` is only used in error messages and `StructDef::file`.
/// Runs the per-struct checks (names, dimensions, consts); cross-type checks happen in
/// [`TypeSet::new`].
pub fn parse_str(file_name: &str, text: &str) -> Result<Vec<StructDef>> {
    let tokens = lexer::tokenize(file_name, text)?;
    let structs = parser::parse(file_name, tokens)?;
    for s in &structs {
        semantic::check_struct(s)?;
    }
    Ok(structs)
}

/// Reads and parses one schema file.
pub fn parse_file(path: impl AsRef<Path>) -> Result<Vec<StructDef>> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::file(&name, format!("cannot read schema: {e}")))?;
    parse_str(&name, &text)
}

/// All `*.lcm` files under `dir` (recursively), sorted so generation is deterministic.
pub fn find_schema_files(dir: impl AsRef<Path>) -> Result<Vec<std::path::PathBuf>> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
        let name = dir.display().to_string();
        let entries = std::fs::read_dir(dir)
            .map_err(|e| Error::file(&name, format!("cannot read directory: {e}")))?;
        for entry in entries {
            let entry =
                entry.map_err(|e| Error::file(&name, format!("cannot read directory: {e}")))?;
            let path = entry.path();
            if path.is_dir() {
                walk(&path, out)?;
            } else if path.extension().is_some_and(|e| e == "lcm") {
                out.push(path);
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir.as_ref(), &mut out)?;
    out.sort();
    Ok(out)
}
