//! Black-box: every subcommand's numeric flags refuse hostile values (NaN, infinities, huge,
//! tiny, negative, zero where meaningless) with exit 2 and a message naming the flag, never a
//! panic; and output into a closed pipe ends quietly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::os::fd::OwnedFd;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use lcm_types::channels;

fn shoal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

const NON_FINITE: &[&str] = &["NaN", "nan", "inf", "-inf", "infinity", "1e400"];

/// What each kind of flag must refuse besides [`NON_FINITE`].
const SECONDS: &[&str] = &["1e30", "-1", "0", "1e-330", "x"];
/// Durations where 0 means "right away" (`shoal robot --duration-s 0` opens and stops).
const SECONDS_OR_ZERO: &[&str] = &["1e30", "1e10", "-1", "x"];
const RATE: &[&str] = &["1e30", "1e-300", "-1", "0"];
const PROBABILITY: &[&str] = &["-1", "1.5", "1e30"];
const SPEED: &[&str] = &["1e30", "1e-300", "-1", "0"];
const COUNT: &[&str] = &["0", "-1", "1e30", "18446744073709551615", "1.5"];

#[test]
fn numeric_flags_refuse_hostile_values_with_exit_2() {
    let scen = root().join("scenarios/tank.toml");
    let scen = scen.to_str().unwrap();
    let goal = r#"{"utime": 0, "position_in_world_m": [0.2, 2.3, 0.0], "tolerance_m": 0.1}"#;
    // (command line before the flag, flag, values it must refuse)
    let cases: Vec<(Vec<&str>, &str, &[&str])> = vec![
        (
            vec!["pub", channels::GOAL.name(), "shoal.goal_t", goal],
            "--rate",
            RATE,
        ),
        (vec!["echo", channels::GOAL.name()], "--timeout", SECONDS),
        (vec!["spy"], "--once", SECONDS_OR_ZERO),
        (vec!["robot", "--id", "0"], "--step-hz", RATE),
        (vec!["robot", "--id", "0"], "--duration-s", SECONDS_OR_ZERO),
        (vec!["formation"], "--duration-s", SECONDS_OR_ZERO),
        (vec!["planner"], "--duration-s", SECONDS_OR_ZERO),
        (
            vec!["firmware-emu", "--scenario", scen],
            "--duration-s",
            SECONDS_OR_ZERO,
        ),
        (
            vec!["firmware-emu", "--scenario", scen],
            "--status-every-s",
            SECONDS_OR_ZERO,
        ),
        (
            vec!["firmware-emu", "--scenario", scen],
            "--bit-flip-rate",
            PROBABILITY,
        ),
        (
            vec!["firmware-emu", "--scenario", scen],
            "--drop-rate",
            PROBABILITY,
        ),
        (
            vec!["firmware-emu", "--scenario", scen],
            "--dup-rate",
            PROBABILITY,
        ),
        (vec!["sim", scen], "--wait-s", SECONDS),
        (vec!["sim", scen], "--speed", SPEED),
        (vec!["sim", scen], "--command-timeout-ms", COUNT),
        (vec!["eval", scen], "--seeds", COUNT),
        (vec!["eval", scen], "--jobs", &["0", "257", "-1", "1e30"]),
        (vec!["eval"], "--generated", COUNT),
    ];
    let mut checked = 0;
    for (pre, flag, extra) in &cases {
        for v in NON_FINITE.iter().chain(extra.iter()) {
            let o = shoal()
                .args(pre)
                .arg(format!("{flag}={v}"))
                .stdin(Stdio::null())
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{pre:?} {flag}={v}: exit {:?}\n{err}",
                o.status
            );
            assert!(!err.contains("panicked"), "{pre:?} {flag}={v}: {err}");
            assert!(
                err.contains("invalid value") && err.contains(flag),
                "{pre:?} {flag}={v}: the message names the flag: {err}"
            );
            checked += 1;
        }
    }
    assert!(checked > 150, "{checked}");
}

#[test]
fn seeds_past_the_last_u64_are_an_error_not_a_panic() {
    let scen = root().join("scenarios/tank.toml");
    let dir = tempfile::tempdir().unwrap();
    let o = shoal()
        .arg("eval")
        .arg(&scen)
        .args([
            "--first-seed",
            "18446744073709551615",
            "--seeds",
            "2",
            "--out",
        ])
        .arg(dir.path().join("e"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--first-seed") && !err.contains("panicked"),
        "{err}"
    );
}

/// A pipe whose read end is already closed: every write to it fails with EPIPE.
fn closed_pipe() -> OwnedFd {
    let (read, write) = nix::unistd::pipe().unwrap();
    drop(read);
    write
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    let log = root().join("tests/fixtures/replay/tank-short.lcmlog");
    let log = log.to_str().unwrap();
    for args in [
        vec!["log", "info", "--json", log],
        vec!["log", "info", log],
        vec!["log", "dump", log],
    ] {
        let o = shoal()
            .args(&args)
            .stdout(Stdio::from(closed_pipe()))
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(err.is_empty(), "{args:?}: quiet, got {err}");
    }
}

#[test]
fn a_30000_deep_types_chain_is_an_error_naming_the_file_not_a_stack_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let types = dir.path().join("types");
    std::fs::create_dir(&types).unwrap();
    let mut s = String::from("package deep;\n");
    for i in 0..29_999 {
        s += &format!("struct t{i}_t {{ t{}_t next; }}\n", i + 1);
    }
    s += "struct t29999_t { int32_t x; }\n";
    let schema = types.join("chain.lcm");
    std::fs::write(&schema, s).unwrap();
    let log = root().join("tests/fixtures/replay/tank-short.lcmlog");
    let mut log_info = shoal();
    log_info
        .args(["log", "info", "--types"])
        .arg(&types)
        .arg(&log);
    let mut strict_info = shoal();
    strict_info
        .args(["log", "info", "--strict-types", "--types"])
        .arg(&types)
        .arg(&log);
    let mut lcm_gen = shoal();
    lcm_gen
        .args(["lcm-gen", "--rust", "-o"])
        .arg(dir.path().join("out"))
        .arg(&schema);
    // `--types` leaves a file it cannot load out and names it (the log is still read);
    // `--strict-types` and `lcm-gen` refuse.
    for (mut cmd, code) in [(log_info, 0), (strict_info, 1), (lcm_gen, 1)] {
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{err}");
        assert!(
            err.contains("chain.lcm:2:") && err.contains("types deep"),
            "{err}"
        );
        assert!(
            !err.contains("overflow") && !err.contains("panicked"),
            "{err}"
        );
    }
}
