//! Black-box tests of `shoal run` and `shoal eval`: scenario errors, determinism, the paper's
//! scenarios succeeding, the summary agreeing with the log, Ctrl-C keeping the log.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus::eventlog::LogReader;
use lcm_types::channels;
use lcm_types::shoal::{Collision, FormationState, SimTruth};
use lcm_types::Message;
use serde_json::Value;

fn shoal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
}

fn scenario_text(name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `text` with the `[run]` duration replaced.
fn with_duration(text: &str, seconds: f64) -> String {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("duration_s"))
        .expect("scenario has run.duration_s");
    text.replacen(line, &format!("duration_s = {seconds:?}"), 1)
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn run(scenario: &Path, out: &Path, extra: &[&str]) -> Output {
    shoal()
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("shoal runs")
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "shoal failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn without_timing(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn scenario_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let tank = scenario_text("tank.toml");
    let cases = [
        // Unknown key.
        (
            tank.replace("heading_rad = 1.5708", "heading_rad = 1.5708\nspeed = 2.0"),
            vec!["robots[0]", "unknown field `speed`"],
        ),
        // Missing field.
        (
            tank.replace("cell_size_m = 0.05", ""),
            vec!["world", "missing field `cell_size_m`"],
        ),
        // Start inside an inflated obstacle.
        (
            tank.replace("start_m = [0.6, 0.25]", "start_m = [0.45, 0.85]"),
            vec!["robots[0].start_m", "inside obstacle 1"],
        ),
        // Goal outside the map.
        (
            tank.replace("position_m = [0.25, 2.25]", "position_m = [0.25, 3.3]"),
            vec!["goal.position_m", "outside the map"],
        ),
        // Non-positive duration.
        (
            with_duration(&tank, 0.0),
            vec!["run.duration_s", "positive"],
        ),
        // A single robot with an id other than 0.
        (
            tank.replace("[[robots]]\nid = 0", "[[robots]]\nid = 1"),
            vec!["robots[0].id", "the only robot must have id 0, got 1"],
        ),
        // Duplicate robot ids.
        (
            format!("{tank}\n[[robots]]\nid = 0\nstart_m = [1.0, 0.3]\n"),
            vec!["robots[1].id", "duplicate robot id 0"],
        ),
        // A negative seed, in user terms (not "expected u64").
        (
            tank.replace("seed = 1", "seed = -1"),
            vec!["seed", "expected a whole number >= 0", "(line 9)"],
        ),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        assert_ne!(text, &tank, "case {i} changes nothing in the tank scenario");
        let p = write(dir.path(), &format!("bad{i}.toml"), text);
        let o = run(&p, &dir.path().join(format!("out{i}")), &[]);
        assert!(!o.status.success(), "case {i} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        for n in needles {
            assert!(err.contains(n), "case {i}: {n:?} not in {err}");
        }
        assert!(
            err.contains(&format!("bad{i}.toml")),
            "case {i}: file not named: {err}"
        );
        assert!(
            !dir.path()
                .join(format!("out{i}"))
                .join("run.lcmlog")
                .exists(),
            "no run for a bad scenario"
        );
    }
}

#[test]
fn same_seed_gives_a_byte_identical_log_and_another_seed_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "short.toml",
        &with_duration(&scenario_text("tank.toml"), 6.0),
    );
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    for (out, seed) in [(&a, "5"), (&b, "5"), (&c, "6")] {
        ok(&run(&p, out, &["--seed", seed, "--no-plot"]));
    }
    let log = |d: &Path| std::fs::read(d.join("run.lcmlog")).unwrap();
    assert!(log(&a).len() > 100_000, "a real log");
    assert!(
        log(&a) == log(&b),
        "same scenario and seed: byte-identical logs"
    );
    assert!(log(&a) != log(&c), "another seed: another log");
    assert_eq!(without_timing(summary(&a)), without_timing(summary(&b)));
    assert_eq!(summary(&c)["seed"], 6);
}

/// Checks the summary against an independent reading of the log.
fn check_summary_against_log(dir: &Path, s: &Value) {
    let (events, stats) = LogReader::read_all(dir.join("run.lcmlog")).unwrap();
    assert!(stats.is_clean(), "{stats:?}");
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    for e in &events {
        *counts.entry(e.channel.clone()).or_default() += 1;
    }
    let logged: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(s["messages"].clone()).unwrap();
    assert_eq!(counts, logged, "message counts per channel");
    // Event numbers count up from 0; times never go back.
    assert!(events
        .iter()
        .enumerate()
        .all(|(i, e)| e.eventnum == i as i64));
    assert!(events.windows(2).all(|w| w[0].utime <= w[1].utime));
    let collisions = events
        .iter()
        .filter(|e| e.channel == channels::COLLISION.name())
        .filter(|e| Collision::decode(&e.data).is_ok())
        .count();
    assert_eq!(s["collisions"]["total"], collisions as u64);
    let last_truth = events
        .iter()
        .rev()
        .find(|e| e.channel == channels::TRUTH.name())
        .map(|e| SimTruth::decode(&e.data).unwrap())
        .unwrap();
    for r in s["robots"].as_array().unwrap() {
        let id = r["id"].as_i64().unwrap() as i32;
        let t = last_truth.robots.iter().find(|x| x.robot_id == id).unwrap();
        let p = r["final_position_m"].as_array().unwrap();
        assert!((p[0].as_f64().unwrap() - t.position_in_world_m[0]).abs() < 1e-9);
        assert!((p[1].as_f64().unwrap() - t.position_in_world_m[1]).abs() < 1e-9);
    }
    let sim_time = s["sim_time_s"].as_f64().unwrap();
    let last = events.last().unwrap().utime as f64 * 1e-6;
    assert!((sim_time - last).abs() < 1e-6, "{sim_time} vs {last}");
    // Mode switches and leader changes as in SHOAL_FORMATION.
    let states: Vec<FormationState> = events
        .iter()
        .filter(|e| e.channel == channels::FORMATION.name())
        .filter_map(|e| FormationState::decode(&e.data).ok())
        .collect();
    if let Some(f) = s["formation"].as_object() {
        let switches = states.windows(2).filter(|w| w[0].mode != w[1].mode).count();
        assert_eq!(f["mode_switches"].as_array().unwrap().len(), switches);
        let changes = states
            .windows(2)
            .filter(|w| {
                w[0].leader_id >= 0 && w[1].leader_id >= 0 && w[0].leader_id != w[1].leader_id
            })
            .count();
        assert_eq!(f["leader_changes"].as_array().unwrap().len(), changes);
    } else {
        assert!(states.is_empty(), "no formation node, no SHOAL_FORMATION");
    }
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(w >= 400 && h >= 300, "{w}x{h}");
}

#[test]
fn tank_reaches_the_goal_without_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tank.toml");
    let o = run(&scenario, dir.path(), &[]);
    ok(&o);
    let s = summary(dir.path());
    assert_eq!(s["success"], true, "{s:#}");
    assert_eq!(s["end_reason"], "mission complete");
    assert_eq!(s["collisions"]["total"], 0);
    assert_eq!(s["robots"][0]["goal_reached"], true);
    assert!(s["robots"][0]["final_distance_to_goal_m"].as_f64().unwrap() <= 0.08);
    assert!(s["min_obstacle_clearance_m"].as_f64().unwrap() > 0.0);
    let ratio = s["path"]["planned_over_optimal"].as_f64().unwrap();
    assert!((0.9..1.3).contains(&ratio), "{ratio}");
    check_summary_against_log(dir.path(), &s);
    let svg = std::fs::read_to_string(dir.path().join("plot.svg")).unwrap();
    assert!(
        svg.starts_with("<svg")
            && svg.contains("robot 0 trajectory")
            && svg.trim_end().ends_with("</svg>")
    );
    check_png(&dir.path().join("plot.png"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("SUCCESS") && stdout.contains("run.lcmlog"),
        "{stdout}"
    );
}

#[test]
fn three_robots_detect_the_leader_fault_and_still_reach_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/three-robots.toml");
    ok(&run(&scenario, dir.path(), &["--no-plot"]));
    let s = summary(dir.path());
    assert_eq!(s["success"], true, "{s:#}");
    assert_eq!(s["collisions"]["total"], 0);
    let f = &s["formation"];
    let modes: Vec<(String, String)> = f["mode_switches"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["from"].as_str().unwrap().into(),
                m["to"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert!(modes.contains(&("V".into(), "LINE".into())), "{modes:?}");
    assert_eq!(f["final_mode"], "DONE");
    let changes = f["leader_changes"].as_array().unwrap();
    assert_eq!(changes.len(), 1);
    assert_eq!(
        (changes[0]["from"].as_i64(), changes[0]["to"].as_i64()),
        (Some(0), Some(1))
    );
    let fault = &s["faults"][0];
    assert_eq!(fault["kind"], "propulsion_stop");
    let latency = fault["latency_s"]
        .as_f64()
        .expect("the leader fault is detected");
    assert!(latency > 0.0 && latency < 5.0, "{latency}");
    // The faulty robot is not expected; everyone else arrives.
    for r in s["robots"].as_array().unwrap() {
        assert_eq!(r["goal_reached"], r["expected"], "{r}");
    }
    assert!(f["v_error"]["samples"].as_u64().unwrap() > 100);
    assert!(f["line_spacing_error"]["samples"].as_u64().unwrap() > 100);
    check_summary_against_log(dir.path(), &s);
}

#[test]
fn ctrl_c_ends_the_run_cleanly_and_keeps_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/three-robots.toml");
    let child = shoal()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path())
        .arg("--realtime")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the run is under way (the log has data), then interrupt it.
    let log = dir.path().join("run.lcmlog");
    let start = Instant::now();
    while std::fs::metadata(&log).map_or(0, |m| m.len()) < 200_000 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let status = Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(130),
        "an interrupted run exits 130: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(dir.path());
    assert_eq!(s["end_reason"], "interrupted");
    assert_eq!(s["success"], false);
    assert!(s["sim_time_s"].as_f64().unwrap() < 290.0);
    check_summary_against_log(dir.path(), &s);
    assert!(dir.path().join("plot.svg").exists());
}

#[test]
fn eval_aggregates_every_seed() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "tank.toml", &scenario_text("tank.toml"));
    let out = dir.path().join("eval");
    let o = shoal()
        .args(["eval"])
        .arg(&p)
        .args(["--seeds", "3", "--first-seed", "10", "--jobs", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    ok(&o);
    let e: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    assert_eq!(e["runs"], 3);
    assert_eq!(e["first_seed"], 10);
    let mut successes = 0;
    for seed in 10..13 {
        let s: Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("summaries/seed-{seed}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(s["seed"], seed);
        successes += usize::from(s["success"] == true);
    }
    assert_eq!(e["successes"], successes);
    assert_eq!(successes, 3, "the tank succeeds for every seed: {e:#}");
    assert_eq!(e["success_rate"], 1.0);
    assert_eq!(e["planned_over_optimal"]["n"], 3);
    assert!(String::from_utf8_lossy(&o.stdout).contains("success"));
}
