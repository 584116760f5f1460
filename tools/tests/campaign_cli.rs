//! The fault-injection campaign machinery end to end, cheaply: `shoal eval` on a shortened
//! copy of `scenarios/campaign/leader-fault.toml` (50 s of sim, the leader's propulsion
//! stopping at a time drawn in 8..15 s, in V mode, where the virtual leader leads and robot 0
//! holds the first slot) for two seeds. Checks that the drawn fault times are in range and
//! differ per seed, that the fault is detected and the robot taken out of the ranks (a
//! follower fault in V), and that the aggregate fields in `eval.json` and `eval.md` agree with
//! the per-seed summaries. Also re-runs campaign seeds that once went wrong.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn read_json(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

/// `shoal eval SCENARIO --seeds N --first-seed F --jobs J --out OUT`; panics if it fails.
fn shoal_eval(scenario: &Path, seeds: u32, first_seed: u32, jobs: u32, out: &Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .arg("eval")
        .arg(scenario)
        .args([
            "--seeds",
            &seeds.to_string(),
            "--first-seed",
            &first_seed.to_string(),
        ])
        .args(["--jobs", &jobs.to_string(), "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "shoal eval failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn eval_of_a_campaign_scenario_detects_the_drawn_faults_and_aggregates_them() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/campaign/leader-fault.toml");
    let text = std::fs::read_to_string(&src).unwrap();
    let short = text
        .replacen("duration_s = 300.0", "duration_s = 50.0", 1)
        .replacen(
            "at_s = { min = 40.0, max = 120.0 }",
            "at_s = { min = 8.0, max = 15.0 }",
            1,
        );
    assert_ne!(short, text);
    assert!(short.contains("min = 8.0") && short.contains("duration_s = 50.0"));
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("leader-fault-short.toml");
    std::fs::write(&scenario, short).unwrap();
    let out = dir.path().join("eval");
    shoal_eval(&scenario, 2, 3, 2, &out);

    let e = read_json(&out.join("eval.json"));
    assert_eq!(e["runs"], 2);
    let mut injected = Vec::new();
    let (mut detected, mut taken_out, mut latencies) = (0, 0, Vec::new());
    for seed in [3, 4] {
        let s = read_json(&out.join(format!("summaries/seed-{seed}.json")));
        assert_eq!(s["seed"], seed);
        let faults = s["faults"].as_array().unwrap();
        assert_eq!(faults.len(), 1);
        let f = &faults[0];
        assert_eq!(f["robot"], 0);
        let t = f["injected_s"].as_f64().unwrap();
        assert!(
            (8.0..=15.0).contains(&t),
            "seed {seed}: fault drawn at {t} s"
        );
        injected.push(t);
        if let Some(l) = f["latency_s"].as_f64() {
            detected += 1;
            latencies.push(l);
            // The drivers' propulsion watch: seconds, not the displacement test's T + glide.
            assert!(l > 0.0 && l < 5.0, "seed {seed}: latency {l}");
        }
        assert_eq!(s["formation"]["final_mode"], "V");
        if s["robots"][0]["final_role"] == "faulty" {
            taken_out += 1;
        }
    }
    assert_ne!(injected[0], injected[1], "each seed draws its own time");
    assert_eq!(
        detected, 2,
        "the leader fault is detected for both seeds: {e:#}"
    );
    assert_eq!(
        taken_out, 2,
        "robot 0 leaves the ranks for both seeds: {e:#}"
    );

    // The aggregate agrees with the summaries.
    assert_eq!(e["faults_injected"], 2);
    assert_eq!(e["faults_detected"], detected);
    assert_eq!(e["fault_detection_rate"], 1.0);
    assert_eq!(e["leader_faults"], 0);
    assert_eq!(e["follower_faults"], 2);
    assert_eq!(e["followers_taken_out"], taken_out);
    assert_eq!(e["fault_runs"], 2);
    assert_eq!(e["healthy_taken_out"], 0);
    let l = &e["detection_latency_s"];
    assert_eq!(l["n"], 2);
    let (lo, hi) = (
        latencies.iter().copied().fold(f64::INFINITY, f64::min),
        latencies.iter().copied().fold(0.0, f64::max),
    );
    assert_eq!(l["min"].as_f64().unwrap(), lo);
    assert_eq!(l["max"].as_f64().unwrap(), hi);
    for k in ["median", "p90"] {
        let v = l[k].as_f64().unwrap();
        assert!((lo..=hi).contains(&v), "{k} = {v}");
    }
    // 50 s is too short to reach the goal: nothing succeeds, so nothing recovers.
    assert_eq!(e["successes"], 0);
    assert_eq!(e["recovered_runs"], 0);
    assert_eq!(e["failures"].as_array().unwrap().len(), 2);

    // eval.md: the campaign table's header and this row.
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    let lines: Vec<&str> = md.lines().collect();
    assert_eq!(lines.len(), 3, "{md}");
    assert!(
        lines[2].starts_with("| leader-fault | 2 | 0/2 (0%) |"),
        "{md}"
    );
    assert!(lines[2].contains("| 2/2 (100%) |"), "{md}");
    assert_eq!(lines[0].matches('|').count(), lines[2].matches('|').count());
}

/// A campaign seed that once went wrong, re-run as it is: follower-fault seed 26. Robot 1
/// stops at 60.4 s against a pillar. Its setpoint (a detour point beside the pillar) then
/// stood still while its slot moved on, and a monitor watching the setpoint excused it for
/// the rest of the run: 77 s undetected, robot 2 left 11 m short of the goal behind it, and
/// the run counted as a success. The monitor then watched the slot (RELIABILITY.md); now the
/// robot's own propulsion watch reports it within seconds, against a pillar or not. The run
/// is deterministic; if planner, formation or sim behaviour changes on purpose, check that
/// the seed still shows the case.
#[test]
fn follower_fault_seed_26_the_stopped_middle_follower_is_detected() {
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/campaign/follower-fault.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    shoal_eval(&src, 1, 26, 1, &out);
    let s = read_json(&out.join("summaries/seed-26.json"));
    let f = &s["faults"][0];
    assert_eq!(f["robot"], 1);
    let injected = f["injected_s"].as_f64().unwrap();
    assert!(
        (60.0..61.0).contains(&injected),
        "fault drawn at {injected} s"
    );
    let detected = f["detected_s"].as_f64();
    assert!(
        detected.is_some_and(|d| d > injected && d < injected + 5.0),
        "detected at {detected:?}"
    );
    let robots = s["robots"].as_array().unwrap();
    assert_eq!(robots[1]["final_role"], "faulty");
    // Robot 2 re-linked behind robot 0 and arrived.
    let d2 = robots[2]["final_distance_to_goal_m"].as_f64().unwrap();
    assert!(d2 < 2.0, "robot 2 ends {d2} m from the goal");
    assert_eq!(s["success"], true);
}

/// Follower-fault seeds 1, 27 and 35, once failed, re-run as they are: a dead follower stops
/// beside a pillar, and the follower behind it, steered round the first disk on the way only,
/// aimed into the gap that the pillar shut and stayed there (2-10 m short of the goal). The
/// formation's route round every static disk (`formation::route`, RELIABILITY.md "A route round
/// several disks") takes it round the open side. The runs are deterministic.
#[test]
fn follower_fault_seeds_1_27_35_the_follower_behind_a_dead_one_beside_a_pillar_arrives() {
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/campaign/follower-fault.toml");
    let dir = tempfile::tempdir().unwrap();
    for seed in [1, 27, 35] {
        let out = dir.path().join(format!("eval-{seed}"));
        shoal_eval(&src, 1, seed, 1, &out);
        let s = read_json(&out.join(format!("summaries/seed-{seed}.json")));
        let robots = s["robots"].as_array().unwrap();
        let d2 = robots[2]["final_distance_to_goal_m"].as_f64().unwrap();
        assert_eq!(
            s["success"], true,
            "follower-fault seed {seed}: robot 2 ends {d2} m from the goal"
        );
        assert_eq!(s["faults"][0]["robot"], 1, "seed {seed}: the dead robot");
    }
}
