//! Channel names and decoded strings from a log never reach the terminal raw: `shoal log
//! info` and `shoal log dump` escape control characters (the JSON outputs stay the same
//! JSON values).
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

const EVIL_CHANNEL: &str = "EVIL\x1b[2J\x1b]0;owned\x07\u{9b}31m\u{202e}";
const EVIL_TEXT: &str = "hi\x1b[31m\u{7f}\u{85}\u{2066}there";

fn raw_controls(s: &str) -> Vec<char> {
    s.chars()
        .filter(|&c| (c.is_control() && c != '\n') || ('\u{202a}'..='\u{2069}').contains(&c))
        .collect()
}

#[test]
fn log_info_and_dump_escape_control_characters() {
    let dir = tempfile::tempdir().unwrap();
    let types = dir.path().join("types");
    std::fs::create_dir(&types).unwrap();
    let schema = "package evil;\nstruct note_t { string text; }\n";
    std::fs::write(types.join("note.lcm"), schema).unwrap();
    let mut reg = TypeRegistry::new();
    reg.add_source("note.lcm", schema).unwrap();
    let msg = reg
        .encode("evil.note_t", &json!({ "text": EVIL_TEXT }))
        .unwrap();
    let log = dir.path().join("evil.lcmlog");
    let mut w = LogWriter::create(&log).unwrap();
    w.write_event(1, EVIL_CHANNEL, &msg).unwrap();
    w.write_event(2, EVIL_CHANNEL, b"not a message").unwrap();
    w.finish().unwrap();
    let (log_s, types_s) = (log.to_str().unwrap(), types.to_str().unwrap());

    let o = shoal(&["log", "info", log_s]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(raw_controls(&text), [], "{text:?}");
    assert!(
        text.contains("EVIL\\x1b[2J\\x1b]0;owned\\x07\\u{9b}31m\\u{202e}"),
        "{text}"
    );

    let o = shoal(&["log", "info", "--json", log_s]);
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(raw_controls(&text), [], "{text:?}");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        v["channels"][0]["channel"], EVIL_CHANNEL,
        "the same JSON value"
    );

    let o = shoal(&["log", "dump", "--types", types_s, log_s]);
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(raw_controls(&text), [], "{text:?}");
    let first: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(first["channel"], EVIL_CHANNEL);
    assert_eq!(first["message"]["text"], EVIL_TEXT);
}
