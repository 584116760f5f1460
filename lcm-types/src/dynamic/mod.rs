//! The dynamic codec: LCM bytes <-> JSON for any type known from schema text at run time.
//!
//! JSON mapping: a struct is an object with its members in schema order, arrays are JSON
//! arrays (nested for multi-dimensional ones, byte arrays as numbers 0-255), integers are
//! numbers (the full `int64_t` range), `boolean` is `true`/`false`, strings are strings, and
//! `float`/`double` are numbers except the non-finite `"NaN"`, `"Infinity"`, `"-Infinity"`.
//!
//! ```
//! use lcm_types::dynamic::TypeRegistry;
//! use serde_json::json;
//!
//! let reg = TypeRegistry::shoal();
//! let goal = json!({"utime": 5, "position_in_world_m": [1.0, 2.0, -0.5], "tolerance_m": 0.25});
//! let bytes = reg.encode("shoal.goal_t", &goal).unwrap();
//! let (name, back) = reg.decode(&bytes).unwrap();
//! assert_eq!(name, "shoal.goal_t");
//! assert_eq!(back, goal);
//!
//! let err = reg.encode("shoal.goal_t", &json!({"utime": "soon"})).unwrap_err();
//! assert_eq!(err.to_string(), "utime: expected an integer, found \"soon\"");
//! ```

mod decode;
mod encode;
mod layout;

use crate::codegen::{self, StructDef, TypeSet};
use crate::runtime::{peek_fingerprint, Reader, Writer};
use crate::DecodeError;
use layout::Layout;
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A schema file [`TypeRegistry::add_dir_lenient`] left out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedFile {
    /// The schema file, as found under the directory given.
    pub path: PathBuf,
    /// Why, as the parser or resolver put it (names the file, line and column where it can).
    pub reason: String,
}

/// Errors of the dynamic codec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A schema did not parse or resolve (`file:line:col: error: ...`).
    #[error(transparent)]
    Schema(#[from] codegen::Error),
    /// No type of that name is registered.
    #[error("unknown type `{0}`")]
    UnknownType(String),
    /// No registered type has this fingerprint.
    #[error("no known type has fingerprint {0:#018x}")]
    UnknownFingerprint(u64),
    /// The bytes are not a valid encoding (same variants as generated decoders).
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The JSON does not fit the type; `path` is like `robots[2].heading_rad`.
    #[error("{path}: {message}")]
    Encode {
        /// Where in the value, e.g. `robots[2].heading_rad`; `(top level)` for the value itself.
        path: String,
        /// What does not fit, e.g. `expected an integer, found "soon"`.
        message: String,
    },
}

/// Result of the dynamic codec's functions.
pub type Result<T> = std::result::Result<T, Error>;

/// Known types with precompiled layouts, found by name or fingerprint.
#[derive(Debug, Clone, Default)]
pub struct TypeRegistry {
    types: TypeSet,
    layouts: Vec<Layout>,
    by_name: HashMap<String, usize>,
    by_fingerprint: HashMap<u64, usize>,
}

impl TypeRegistry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// A registry of shoal's own schemas ([`crate::SHOAL_SCHEMAS`]).
    #[allow(
        clippy::expect_used,
        reason = "the embedded schemas are checked at build time: build.rs generated code from these texts"
    )]
    pub fn shoal() -> Self {
        let mut r = Self::new();
        // build.rs generated code from these very texts, so they parse and resolve.
        r.add_sources(crate::SHOAL_SCHEMAS)
            .expect("embedded shoal schemas are valid (checked by build.rs)");
        r
    }

    /// Adds the types of one schema text. Types it references must be known already or
    /// defined in the same text. On error the registry is unchanged.
    pub fn add_source(&mut self, file_name: &str, text: &str) -> Result<()> {
        self.add_structs(codegen::parse_str(file_name, text)?)
    }

    /// Adds several schema texts at once (they may reference each other).
    pub fn add_sources(&mut self, sources: &[(&str, &str)]) -> Result<()> {
        let mut all = Vec::new();
        for (name, text) in sources {
            all.extend(codegen::parse_str(name, text)?);
        }
        self.add_structs(all)
    }

    /// Adds every `*.lcm` file under `dir` (recursively).
    pub fn add_dir(&mut self, dir: impl AsRef<Path>) -> Result<()> {
        let mut all = Vec::new();
        for f in codegen::find_schema_files(dir)? {
            all.extend(codegen::parse_file(&f)?);
        }
        self.add_structs(all)
    }

    /// Adds every `*.lcm` file under `dir` that parses and resolves, and returns the files it
    /// left out with the reason: a file that does not parse (or uses what shoal does not
    /// support), or one that needs a type only a left-out file defines. One bad schema in a
    /// directory of good ones leaves the rest usable. An unreadable `dir` is an error.
    pub fn add_dir_lenient(&mut self, dir: impl AsRef<Path>) -> Result<Vec<SkippedFile>> {
        let mut skipped = Vec::new();
        let mut parsed = Vec::new();
        for f in codegen::find_schema_files(dir)? {
            match codegen::parse_file(&f) {
                Ok(structs) => parsed.push((f, structs)),
                Err(e) => skipped.push(SkippedFile {
                    path: f,
                    reason: e.to_string(),
                }),
            }
        }
        let all: Vec<StructDef> = parsed.iter().flat_map(|(_, s)| s.clone()).collect();
        if self.add_structs(all).is_ok() {
            return Ok(skipped);
        }
        // Some file does not resolve: take files one by one while any more resolve with what
        // was taken (a fixed point, so their order does not matter).
        let mut accepted: Vec<StructDef> = Vec::new();
        let mut pending = parsed;
        loop {
            let before = pending.len();
            let mut still = Vec::new();
            for (f, structs) in pending {
                let mut trial = accepted.clone();
                trial.extend(structs.iter().cloned());
                if self.types.with(trial).is_ok() {
                    accepted.extend(structs);
                } else {
                    still.push((f, structs));
                }
            }
            pending = still;
            if pending.is_empty() || pending.len() == before {
                break;
            }
        }
        for (f, structs) in pending {
            let mut trial = accepted.clone();
            trial.extend(structs);
            let reason = match self.types.with(trial) {
                Err(e) => e.to_string(),
                Ok(_) => "resolves only together with a file that was left out".into(),
            };
            skipped.push(SkippedFile { path: f, reason });
        }
        self.add_structs(accepted)?;
        skipped.sort_by(|a, b| a.path.cmp(&b.path));
        Ok(skipped)
    }

    /// Adds parsed structs.
    pub fn add_structs(&mut self, structs: Vec<StructDef>) -> Result<()> {
        let types = self.types.with(structs)?;
        let layouts = layout::compile(&types);
        let by_name = layouts
            .iter()
            .enumerate()
            .map(|(i, l)| (l.type_name.to_string(), i))
            .collect();
        let by_fingerprint = layouts
            .iter()
            .enumerate()
            .map(|(i, l)| (l.fingerprint, i))
            .collect();
        *self = Self {
            types,
            layouts,
            by_name,
            by_fingerprint,
        };
        Ok(())
    }

    /// The resolved schemas.
    pub fn types(&self) -> &TypeSet {
        &self.types
    }

    /// Names of all types, in the order they were added.
    pub fn type_names(&self) -> Vec<&str> {
        self.layouts.iter().map(|l| l.type_name).collect()
    }

    /// The schema of a type, e.g. `by_name("shoal.pose_t")`.
    pub fn by_name(&self, name: &str) -> Option<&StructDef> {
        self.types.get(name)
    }

    /// The schema of the type with this fingerprint.
    pub fn by_fingerprint(&self, fingerprint: u64) -> Option<&StructDef> {
        self.by_fingerprint
            .get(&fingerprint)
            .and_then(|&i| self.types.structs().get(i))
    }

    /// Decodes a top-level message, finding its type by fingerprint.
    pub fn decode(&self, bytes: &[u8]) -> Result<(String, Value)> {
        let fp = peek_fingerprint(bytes).ok_or(DecodeError::Truncated {
            offset: 0,
            needed: 8,
            available: bytes.len(),
        })?;
        let &i = self
            .by_fingerprint
            .get(&fp)
            .ok_or(Error::UnknownFingerprint(fp))?;
        let v = self.decode_index(i, bytes)?;
        Ok((self.layouts[i].type_name.to_string(), v))
    }

    /// Decodes a top-level message of a given type (the fingerprint must match).
    pub fn decode_as(&self, type_name: &str, bytes: &[u8]) -> Result<Value> {
        let &i = self
            .by_name
            .get(type_name)
            .ok_or_else(|| Error::UnknownType(type_name.to_string()))?;
        self.decode_index(i, bytes)
    }

    fn decode_index(&self, i: usize, bytes: &[u8]) -> Result<Value> {
        let l = &self.layouts[i];
        let mut r = Reader::new(bytes);
        let found = r.get_u64()?;
        if found != l.fingerprint {
            return Err(DecodeError::WrongFingerprint {
                type_name: l.type_name,
                expected: l.fingerprint,
                found,
            }
            .into());
        }
        let v = decode::Decoder::new(&self.layouts).decode_struct(i, &mut r)?;
        if r.remaining() != 0 {
            return Err(DecodeError::TrailingBytes {
                type_name: l.type_name,
                extra: r.remaining(),
            }
            .into());
        }
        Ok(v)
    }

    /// Encodes JSON as a top-level message of `type_name` (fingerprint then body).
    pub fn encode(&self, type_name: &str, value: &Value) -> Result<Vec<u8>> {
        let &i = self
            .by_name
            .get(type_name)
            .ok_or_else(|| Error::UnknownType(type_name.to_string()))?;
        let mut w = Writer::with_capacity(64);
        w.put_u64(self.layouts[i].fingerprint);
        encode::Encoder {
            layouts: &self.layouts,
        }
        .encode_struct(i, value, &mut w, &mut Vec::new(), 0)?;
        Ok(w.into_bytes())
    }
}

#[cfg(test)]
mod tests;
