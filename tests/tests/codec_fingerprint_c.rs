//! Fingerprints: lcm-types (parser, generated `FINGERPRINT` constants, dynamic registry) against
//! the C and Python code that `lcm-gen` 1.3.1 emits for the same schemas.
//!
//! The C side: `lcm-gen -c` into a temp dir, a generated `main.c` that prints
//! `<type> <hash>` for every type using the emitted `__<pkg>_<type>_get_hash()` functions,
//! compiled with gcc against liblcm's headers and run. The Python side:
//! `_get_packed_fingerprint()` of the `lcm-gen --python` classes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod codec_support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use codec_support::{type_names, PyPeer, TestSet};
use lcm_types::codegen::TypeSet;
use shoal_tests::peers;

/// The C identifier lcm-gen uses for an LCM type: dots become underscores.
fn c_ident(type_name: &str) -> String {
    type_name.replace('.', "_")
}

/// The hash getter each header declares, by C identifier: 1.3.1 emits
/// `int64_t __<ident>_get_hash(void);`, later versions also a public `<ident>_get_hash`.
fn declared_hash_fns(dir: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(dir).expect("generated C dir") {
        let path = entry.expect("dir entry").path();
        if path.extension().is_none_or(|x| x != "h") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("read header");
        for line in text.lines() {
            let line = line.trim();
            let Some(rest) = line.strip_prefix("int64_t ") else {
                continue;
            };
            let Some(func) = rest.strip_suffix("_get_hash(void);") else {
                continue;
            };
            let func = func.trim();
            let ident = func.strip_prefix("__").unwrap_or(func).to_string();
            // Prefer the public getter when both exist.
            let name = format!("{func}_get_hash");
            out.entry(ident)
                .and_modify(|f: &mut String| {
                    if !func.starts_with("__") {
                        *f = name.clone();
                    }
                })
                .or_insert(name);
        }
    }
    out
}

/// Types whose lcm-gen 1.3.1 C output does not compile, with the reason. Their fingerprints
/// are still checked against lcm-gen's Python; the test fails if this list goes stale.
const C_UNCOMPILABLE: &[(&str, &str)] = &[
    (
        "tricky.keywords_t",
        "a member named `struct`, which is a C keyword",
    ),
    (
        "tricky.tree_a_t",
        "mutual recursion: tree_a_t.h and tree_b_t.h include each other",
    ),
    (
        "tricky.tree_b_t",
        "mutual recursion: tree_a_t.h and tree_b_t.h include each other",
    ),
];

/// Runs lcm-gen's C for `schemas` and returns the fingerprint of each of `types` whose C
/// compiles.
fn c_fingerprints(schemas: &[PathBuf], types: &[String]) -> BTreeMap<String, u64> {
    let dir = peers::scratch_dir("c-fingerprint").unwrap_or_else(|e| panic!("{e}"));
    peers::lcm_gen_c(schemas, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let declared = declared_hash_fns(dir.path());

    let by_ident: BTreeMap<String, &String> = types.iter().map(|t| (c_ident(t), t)).collect();
    let expected: BTreeSet<&String> = by_ident.keys().collect();
    let found: BTreeSet<&String> = declared.keys().collect();
    assert_eq!(
        found, expected,
        "lcm-gen -c emitted hash getters for a different set of types than lcm-types parsed"
    );

    // Compile each type's .c on its own so one bad file does not hide the others.
    let mut objects = Vec::new();
    let mut compiled = Vec::new();
    let mut failed = BTreeSet::new();
    for (ident, t) in &by_ident {
        let source = dir.path().join(format!("{ident}.c"));
        let obj = dir.path().join(format!("{ident}.o"));
        match peers::compile_c_object(&source, &[dir.path()], &obj) {
            Ok(()) => {
                objects.push(obj);
                compiled.push((*t).clone());
            }
            Err(_) => {
                failed.insert(t.as_str());
            }
        }
    }
    let known: BTreeSet<&str> = C_UNCOMPILABLE
        .iter()
        .map(|(t, _)| *t)
        .filter(|t| types.iter().any(|x| x == t))
        .collect();
    assert_eq!(
        failed, known,
        "the set of types whose lcm-gen C fails to compile changed (update C_UNCOMPILABLE)"
    );

    let mut main_c = String::from("#include <inttypes.h>\n#include <stdio.h>\n");
    for t in &compiled {
        main_c.push_str(&format!("#include \"{}.h\"\n", c_ident(t)));
    }
    main_c.push_str("int main(void)\n{\n");
    for t in &compiled {
        let func = &declared[&c_ident(t)];
        main_c.push_str(&format!(
            "    printf(\"%s %016\" PRIx64 \"\\n\", \"{t}\", (uint64_t){func}());\n"
        ));
    }
    main_c.push_str("    return 0;\n}\n");
    let main_path = dir.path().join("fingerprints_main.c");
    std::fs::write(&main_path, main_c).expect("write main.c");

    let exe = dir.path().join("fingerprints");
    let mut inputs = objects;
    inputs.push(main_path);
    peers::compile_c(&inputs, &[dir.path()], &exe).unwrap_or_else(|e| panic!("{e}"));
    let out = peers::run(&mut Command::new(&exe)).unwrap_or_else(|e| panic!("{e}"));

    let stdout = String::from_utf8(out.stdout).expect("ASCII output");
    let parsed: BTreeMap<String, u64> = stdout
        .lines()
        .map(|line| {
            let (name, hex) = line.split_once(' ').expect("`<type> <hash>` lines");
            let fp = u64::from_str_radix(hex, 16).expect("hex fingerprint");
            (name.to_string(), fp)
        })
        .collect();
    assert_eq!(parsed.len(), compiled.len(), "C printed {stdout}");
    parsed
}

/// Fingerprints lcm-types' parser computes.
fn parser_fingerprints(ts: &TypeSet, names: &[String]) -> BTreeMap<String, u64> {
    names
        .iter()
        .map(|t| (t.clone(), ts.fingerprint(t).expect("type in set")))
        .collect()
}

/// Compares `actual` with the oracle on the oracle's types; `actual` may have more.
fn assert_same_fingerprints(
    oracle: &str,
    expected: &BTreeMap<String, u64>,
    what: &str,
    actual: &BTreeMap<String, u64>,
) {
    let diffs: Vec<String> = expected
        .iter()
        .filter_map(|(t, e)| match actual.get(t) {
            Some(a) if a == e => None,
            Some(a) => Some(format!("{t}: {oracle} {e:#018x}, {what} {a:#018x}")),
            None => Some(format!("{t}: missing from {what}")),
        })
        .collect();
    assert!(
        diffs.is_empty(),
        "{what} fingerprints differ from {oracle}'s:\n{}",
        diffs.join("\n")
    );
}

/// What the dynamic codec puts on the wire and finds by fingerprint, per type.
fn dynamic_fingerprints(set: &TestSet) -> BTreeMap<String, u64> {
    set.names
        .iter()
        .map(|t| {
            // The dynamic decoder must recognise the generated encoding of the default value...
            let bytes = (set.generated(t).default_bytes)();
            let (found, value) = set
                .registry
                .decode(&bytes)
                .unwrap_or_else(|e| panic!("dynamic codec cannot decode a default {t}: {e}"));
            assert_eq!(
                &found, t,
                "dynamic codec found the wrong type by fingerprint"
            );
            // ...and write the same fingerprint when encoding it back.
            let encoded = set
                .registry
                .encode(t, &value)
                .unwrap_or_else(|e| panic!("dynamic codec cannot encode a default {t}: {e}"));
            let head: [u8; 8] = encoded[..8].try_into().expect("8-byte fingerprint");
            (t.clone(), u64::from_be_bytes(head))
        })
        .collect()
}

fn check_set(set: &TestSet) {
    let all = type_names(&set.types);
    let c = c_fingerprints(&set.schemas, &all);
    let mut py = PyPeer::start(&set.schemas, &[&set.types]);
    let python = py.fingerprints(&all).unwrap_or_else(|e| panic!("{e}"));

    // The two lcm-gen back ends agree wherever C compiles, and Python covers every type.
    assert_same_fingerprints("lcm-gen C", &c, "lcm-gen Python", &python);
    assert_eq!(python.len(), all.len());

    let mut c_and_py = python.clone();
    c_and_py.retain(|t, _| set.names.contains(t));
    assert_same_fingerprints(
        "lcm-gen",
        &c_and_py,
        "lcm-types parser",
        &parser_fingerprints(&set.types, &set.names),
    );
    let generated: BTreeMap<String, u64> = set
        .generated
        .iter()
        .map(|g| {
            let bytes = (g.default_bytes)();
            assert_eq!(
                bytes[..8],
                g.fingerprint.to_be_bytes(),
                "{} on the wire",
                g.name
            );
            (g.name.to_string(), g.fingerprint)
        })
        .collect();
    assert_same_fingerprints("lcm-gen", &c_and_py, "generated FINGERPRINT", &generated);
    assert_same_fingerprints(
        "lcm-gen",
        &c_and_py,
        "dynamic codec",
        &dynamic_fingerprints(set),
    );
}

#[test]
fn shoal_fingerprints_match_lcm_gen_c_and_python() {
    let set = TestSet::shoal();
    assert!(set.names.iter().any(|t| t == "shoal.robot_truth_t"));
    check_set(&set);
}

#[test]
fn corpus_fingerprints_match_lcm_gen_c_and_python() {
    check_set(&TestSet::corpus());
}

#[test]
fn c_ident_and_getter_parsing() {
    assert_eq!(c_ident("tricky.sub.leaf_t"), "tricky_sub_leaf_t");
    let dir = peers::scratch_dir("hdr").unwrap();
    std::fs::write(
        dir.path().join("a_b_t.h"),
        "int64_t __a_b_t_get_hash(void);\nint64_t a_b_t_get_hash(void);\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("c_t.h"), "int64_t __c_t_get_hash(void);\n").unwrap();
    let fns = declared_hash_fns(dir.path());
    assert_eq!(fns["a_b_t"], "a_b_t_get_hash");
    assert_eq!(fns["c_t"], "__c_t_get_hash");
}
