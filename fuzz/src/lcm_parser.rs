//! `lcm_parser`: schema text through the whole code generator, and the dynamic codec over
//! the types it defines.
//!
//! Input: schema text, optionally followed by a NUL byte and bytes to decode. Oracles:
//! - errors carry the file name and a position inside the text;
//! - a parsed set resolves the same way whatever the order of its structs (same
//!   fingerprints, sizes and recursion flags), and its fingerprints equal a naive,
//!   unmemoised implementation of lcm-gen's algorithm (`/work/shared/notes/lcm-facts.md`);
//! - the Rust emitter returns code or an error for every resolved set;
//! - the dynamic codec decodes the tail bytes as each type within an allocation bound, and
//!   whatever it decodes encodes back to the same bytes and JSON.

use crate::alloc::{assert_bounded, peak_during};
use lcm_types::codegen::{
    self, base_hash, emit_files, emit_rust, EmitOptions, StructDef, TypeRef, TypeSet,
};
use lcm_types::dynamic::TypeRegistry;
use std::collections::HashMap;
use std::sync::OnceLock;

const FILE: &str = "fuzz.lcm";

/// Dynamic decoding of a fuzzed schema may create up to `ZERO_SIZE_ELEMENTS` (65 536)
/// values from no input and a few JSON values per input byte; this bounds both.
const DYN_PER_BYTE: usize = 512;
const DYN_SLACK: usize = 32 << 20;

fn shoal_types() -> &'static TypeSet {
    static TS: OnceLock<TypeSet> = OnceLock::new();
    TS.get_or_init(|| {
        TypeSet::from_sources(lcm_types::SHOAL_SCHEMAS).expect("shoal's schemas resolve")
    })
}

pub fn run(data: &[u8]) {
    let (text, tail) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let text = String::from_utf8_lossy(text);
    let structs = match codegen::parse_str(FILE, &text) {
        Ok(s) => s,
        Err(e) => return check_error(&e, &text),
    };
    // The shoal types are known to `shoal spy`'s registry, so user schemas may use them.
    if let Err(e) = shoal_types().with(structs.clone()) {
        check_error_in_set(&e, &text);
    }
    let ts = match TypeSet::new(structs.clone()) {
        Ok(ts) => ts,
        Err(e) => return check_error(&e, &text),
    };
    check_typeset(&ts, &structs);
    for opts in [EmitOptions::default(), EmitOptions::in_crate()] {
        let one = emit_rust(&ts, &opts);
        let files = emit_files(&ts, &opts);
        assert_eq!(one.is_ok(), files.is_ok(), "emit_rust and emit_files agree");
        if let Ok(code) = one {
            assert!(
                code.starts_with(codegen::HEADER),
                "emitted code starts with the header"
            );
        }
    }
    check_dynamic(structs, tail);
}

/// An error names the file and a position inside the text (line 0: the whole file).
fn check_error(e: &codegen::Error, text: &str) {
    assert_eq!(e.file, FILE, "error names the file: {e}");
    assert!(!e.message.is_empty(), "error has a message");
    let lines = text.split('\n').count() as u32;
    assert!(
        e.line <= lines,
        "error line {} past the {lines} lines: {e}",
        e.line
    );
    if e.line > 0 {
        assert!(e.col >= 1, "columns are 1-based: {e}");
    }
    let _ = e.to_string();
}

/// Errors from a set that also holds shoal's types may point into shoal's own files.
fn check_error_in_set(e: &codegen::Error, text: &str) {
    if e.file == FILE {
        check_error(e, text);
    } else {
        assert!(!e.message.is_empty(), "error has a message");
    }
}

fn check_typeset(ts: &TypeSet, structs: &[StructDef]) {
    let mut reversed = structs.to_vec();
    reversed.reverse();
    let rev = TypeSet::new(reversed).expect("the same structs resolve in any order");
    for s in structs {
        let name = s.full_name();
        let info = ts.info(&name).expect("every struct has info");
        assert_eq!(
            rev.info(&name),
            Some(info),
            "{name}: info depends on struct order"
        );
        assert_eq!(ts.get(&name).map(StructDef::full_name), Some(name.clone()));
    }
    // The naive recursion is exponential on some graphs; it runs while a call budget lasts.
    let by_name: HashMap<String, &StructDef> = structs.iter().map(|s| (s.full_name(), s)).collect();
    for s in structs {
        let mut budget = 20_000u32;
        if let Some(fp) = naive_fingerprint(s, &by_name, &mut Vec::new(), &mut budget) {
            assert_eq!(
                ts.fingerprint(&s.full_name()),
                Some(fp),
                "{}: fingerprint differs from the naive algorithm",
                s.full_name()
            );
        }
    }
}

/// lcm-gen's `fingerprint(T, path)`: 0 if T is on the path, else the base hash plus the
/// fingerprints of every struct member (with T on the path), rotated left by one.
fn naive_fingerprint(
    s: &StructDef,
    by_name: &HashMap<String, &StructDef>,
    path: &mut Vec<String>,
    budget: &mut u32,
) -> Option<u64> {
    *budget = budget.checked_sub(1)?;
    let name = s.full_name();
    if path.contains(&name) {
        return Some(0);
    }
    let mut h = base_hash(s);
    path.push(name);
    for m in &s.members {
        if let TypeRef::Struct(t) = &m.ty {
            let Some(inner) = by_name.get(t) else {
                continue;
            };
            let Some(f) = naive_fingerprint(inner, by_name, path, budget) else {
                path.pop();
                return None;
            };
            h = h.wrapping_add(f);
        }
    }
    path.pop();
    Some(h.rotate_left(1))
}

fn check_dynamic(structs: Vec<StructDef>, tail: &[u8]) {
    let mut reg = TypeRegistry::new();
    if reg.add_structs(structs).is_err() {
        return;
    }
    let names: Vec<String> = reg.type_names().iter().map(|s| s.to_string()).collect();
    // Types sharing a fingerprint (identical layouts under different names) decode as one.
    for name in names.iter().take(8) {
        let Some(fp) = reg.types().fingerprint(name) else {
            continue;
        };
        let mut bytes = fp.to_be_bytes().to_vec();
        bytes.extend_from_slice(tail);
        let (res, peak) = peak_during(|| reg.decode_as(name, &bytes));
        assert_bounded(name, peak, bytes.len(), DYN_PER_BYTE, DYN_SLACK);
        let Ok(json) = res else {
            continue;
        };
        let again = reg
            .encode(name, &json)
            .unwrap_or_else(|e| panic!("{name}: decoded JSON does not encode: {e}"));
        let back = reg
            .decode_as(name, &again)
            .unwrap_or_else(|e| panic!("{name}: re-encoded bytes do not decode: {e}"));
        assert_eq!(back, json, "{name}: JSON changed through encode and decode");
        assert_eq!(
            again.len(),
            bytes.len(),
            "{name}: re-encoded length differs"
        );
    }
}
