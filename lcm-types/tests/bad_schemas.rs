//! Every schema in `tests/fixtures/bad/` fails with the `file:line:col` message in its `.err`.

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
