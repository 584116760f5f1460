//! Every schema in `tests/fixtures/bad/` fails with the `file:line:col` message in its `.err`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use lcm_types::codegen::{emit_rust, parse_str, EmitOptions, TypeSet};
use std::path::Path;

/// Parse, resolve and emit: the first error, as printed.
fn first_error(file_name: &str, text: &str) -> Option<String> {
    let structs = match parse_str(file_name, text) {
        Ok(s) => s,
        Err(e) => return Some(e.to_string()),
    };
    let ts = match TypeSet::new(structs) {
        Ok(ts) => ts,
        Err(e) => return Some(e.to_string()),
    };
    emit_rust(&ts, &EmitOptions::default())
        .err()
        .map(|e| e.to_string())
}

#[test]
fn bad_fixtures_fail_with_their_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "lcm") {
            continue;
        }
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        let text = std::fs::read_to_string(&path).unwrap();
        let want = std::fs::read_to_string(path.with_extension("err")).unwrap();
        assert_eq!(
            first_error(&name, &text).as_deref(),
            Some(want.trim_end()),
            "{name}"
        );
        n += 1;
    }
    assert!(n >= 15, "only {n} bad fixtures");
}

#[test]
fn good_corpus_has_no_errors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = lcm_types::codegen::find_schema_files(root.join("lcm/shoal")).unwrap();
    files.extend(lcm_types::codegen::find_schema_files(root.join("tests/fixtures/lcm")).unwrap());
    let ts = TypeSet::from_files(&files).unwrap();
    assert!(emit_rust(&ts, &EmitOptions::default()).is_ok());
}

#[test]
fn error_type_exposes_location() {
    let e = parse_str("x.lcm", "package p;\nstruct s_t { int8_t a[0]; }").unwrap_err();
    assert_eq!((e.file.as_str(), e.line, e.col), ("x.lcm", 2, 23));
    assert_eq!(e.message, "array size must be > 0, found 0");
    let e = lcm_types::codegen::parse_file("/no/such/file.lcm").unwrap_err();
    assert_eq!(e.line, 0);
    assert!(
        e.to_string()
            .starts_with("/no/such/file.lcm: error: cannot read schema"),
        "{e}"
    );
}

#[test]
fn references_to_packages_neither_emitted_nor_extern_are_errors() {
    let ts = TypeSet::from_sources(&[
        ("a.lcm", "package a; struct x_t { int8_t v; }"),
        ("b.lcm", "package b;\nstruct y_t {\n  a.x_t x;\n}"),
    ])
    .unwrap();
    let only_b = EmitOptions {
        packages: Some(vec!["b".into()]),
        ..EmitOptions::default()
    };
    assert_eq!(
        emit_rust(&ts, &only_b).unwrap_err().to_string(),
        "b.lcm:3:3: error: type `a.x_t` is in package a, which is neither generated nor known"
    );
    let with_extern = EmitOptions {
        extern_packages: vec![("a".into(), "::other::a".into())],
        ..only_b.clone()
    };
    assert!(emit_rust(&ts, &with_extern)
        .unwrap()
        .contains("pub x: ::other::a::X,"));
    let missing = EmitOptions {
        packages: Some(vec!["c".into()]),
        ..EmitOptions::default()
    };
    assert!(emit_rust(&ts, &missing)
        .unwrap_err()
        .to_string()
        .contains("no types in this package"));
}
