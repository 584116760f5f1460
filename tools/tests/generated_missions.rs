//! A fixed set of 20 generated missions (seeds 1..20 of the default mix, `docs/generate.md`)
//! run through `shoal eval --generated`, with a success floor.
//!
//! The floor only goes up: when a change makes more of these missions succeed, raise
//! [`SUCCESS_FLOOR`] to what the code now reaches; never lower it. A seed that regresses
//! becomes its own test before it is fixed.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::process::Command;

use serde_json::Value;

/// Successes out of the 20 (seeds 1..20). History: 0 when the generator landed (defaults
/// only); 18 with the drivers' safety layer and acoustic position fixes every 5 s as the
/// simulator's default; 19 with the drivers' propulsion watch (no healthy robot taken out);
/// 20 with the formation's route round every static disk (seed 14).
const SUCCESS_FLOOR: u64 = 20;
const MISSIONS: u64 = 20;

#[test]
fn twenty_generated_missions_hold_the_success_floor() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args([
            "eval",
            "--generated",
            &MISSIONS.to_string(),
            "--first-seed",
            "1",
        ])
        .args(["--jobs", "2", "--out"])
        .arg(&out)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "shoal eval --generated failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    assert_eq!(e["scenario"], "generated");
    assert_eq!(e["errors"].as_array().unwrap().len(), 0, "{}", e["errors"]);
    assert_eq!(e["runs"], MISSIONS);
    let successes = e["successes"].as_u64().unwrap();

    // The breakdown by family adds up to the whole, and every failing seed says how to
    // reproduce it.
    let families = e["by_family"].as_array().unwrap();
    assert!(
        families.len() >= 2,
        "20 seeds of the mix draw several families"
    );
    let runs: u64 = families
        .iter()
        .map(|f| f["report"]["runs"].as_u64().unwrap())
        .sum();
    let ok: u64 = families
        .iter()
        .map(|f| f["report"]["successes"].as_u64().unwrap())
        .sum();
    assert_eq!((runs, ok), (MISSIONS, successes));
    let failures = e["failures"].as_array().unwrap();
    assert_eq!(failures.len() as u64, MISSIONS - successes);
    for f in failures {
        let seed = f["seed"].as_u64().unwrap();
        let cmd = f["reproduce"].as_str().unwrap();
        assert_eq!(
            cmd,
            format!("shoal gen --seed {seed} --out gen-{seed}.toml && shoal run gen-{seed}.toml")
        );
        assert!(f["family"].as_str().is_some());
    }
    for seed in 1..=MISSIONS {
        assert!(out.join(format!("scenarios/seed-{seed}.toml")).is_file());
        assert!(out.join(format!("summaries/seed-{seed}.json")).is_file());
    }
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    assert!(md.contains("| **all** | 20 |"), "{md}");

    assert!(
        successes >= SUCCESS_FLOOR,
        "{successes}/{MISSIONS} generated missions succeed, below the floor of {SUCCESS_FLOOR}; \
         failing seeds: {}",
        failures
            .iter()
            .map(|f| format!("{} ({})", f["seed"], f["reason"]))
            .collect::<Vec<_>>()
            .join("; ")
    );
}

/// Generated missions that failed for a reason since fixed in a mechanism, each for the whole
/// family (RELIABILITY.md, "After braking, uncertainty, arrival and rank priority"): they must
/// keep succeeding.
const REGRESSION_SEEDS: [(u64, &str); 5] = [
    (
        30,
        "a saturated follower braked too late for a pillar (safety layer: braking)",
    ),
    (
        76,
        "robots bunched at the start waited on each other for good (formation: rank priority)",
    ),
    (
        82,
        "a long line was judged 3 s after its leader arrived (run end: arrival timeout)",
    ),
    (
        185,
        "the leader's 5 cm estimate error used up the pillar margin (safety layer: uncertainty)",
    ),
    (
        237,
        "a follower closing in pushed the leader past its goal (safety layer: no push)",
    ),
];

fn run_generated(seed: u64, dir: &std::path::Path) -> Value {
    let scen = dir.join(format!("gen-{seed}.toml"));
    let shoal = env!("CARGO_BIN_EXE_shoal");
    let o = Command::new(shoal)
        .args(["gen", "--seed", &seed.to_string(), "--out"])
        .arg(&scen)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join(format!("run-{seed}"));
    let o = Command::new(shoal)
        .arg("run")
        .arg(&scen)
        .arg("--out")
        .arg(&out)
        .arg("--no-plot")
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn regression_seeds_succeed() {
    let dir = tempfile::tempdir().unwrap();
    let results: Vec<(u64, &str, Value)> = std::thread::scope(|s| {
        let handles: Vec<_> = REGRESSION_SEEDS
            .chunks(3)
            .map(|chunk| {
                let d = dir.path();
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(seed, why)| (seed, why, run_generated(seed, d)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    for (seed, why, s) in results {
        assert_eq!(
            s["success"],
            Value::Bool(true),
            "generated mission {seed} ({why}) fails again: {s}"
        );
    }
}
