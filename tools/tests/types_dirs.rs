//! `--types DIR` with one bad schema among good ones: the good types decode, each skipped file
//! is named on stderr with its reason; `--strict-types` refuses the directory instead.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::process::{Command, Output};

use bus::eventlog::LogWriter;
use lcm_types::dynamic::TypeRegistry;
use serde_json::{json, Value};

fn shoal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(args)
        .output()
        .unwrap()
}

const GOOD: &str = "package lab;\nstruct thing_t { int32_t n; }\n";

#[test]
fn one_bad_schema_leaves_the_directory_usable() {
    let dir = tempfile::tempdir().unwrap();
    let types = dir.path().join("types");
    std::fs::create_dir(&types).unwrap();
    std::fs::write(types.join("thing.lcm"), GOOD).unwrap();
    // Not shoal-supported / not LCM: a syntax error on line 2.
    std::fs::write(
        types.join("bad.lcm"),
        "package lab;\nstruct bad_t { int32_t }\n",
    )
    .unwrap();
    let mut reg = TypeRegistry::new();
    reg.add_source("thing.lcm", GOOD).unwrap();
    let msg = reg.encode("lab.thing_t", &json!({ "n": 7 })).unwrap();
    let log = dir.path().join("t.lcmlog");
    let mut w = LogWriter::create(&log).unwrap();
    w.write_event(1, "LAB_THING", &msg).unwrap();
    w.finish().unwrap();
    let (log, types) = (log.to_str().unwrap(), types.to_str().unwrap());

    let out = shoal(&["log", "info", "--json", "--types", types, log]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("skipped") && err.contains("bad.lcm:2:"),
        "the skipped file and where: {err}"
    );
    assert!(!err.contains("thing.lcm"), "{err}");
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        info.to_string().contains("lab.thing_t"),
        "the good type decodes: {info}"
    );

    let out = shoal(&["log", "info", "--strict-types", "--types", types, log]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("--strict-types") && err.contains("bad.lcm"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
