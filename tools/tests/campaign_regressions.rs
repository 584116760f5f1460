//! Campaign seeds that once went wrong, re-run as they are (`shoal eval` on the campaign
//! scenario, one seed). Deterministic per seed; if planner, formation or sim behaviour
//! changes on purpose, check the seed still shows what its test names (RELIABILITY.md).

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn eval_seed(scenario: &str, seed: u32) -> Value {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/campaign")
        .join(scenario);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .arg("eval")
        .arg(&src)
        .args([
            "--seeds",
            "1",
            "--first-seed",
            &seed.to_string(),
            "--jobs",
            "1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "shoal eval failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let p = out.join(format!("summaries/seed-{seed}.json"));
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

/// follower-fault seed 26: robot 1 stops at 60.4 s against a pillar. Its setpoint (a detour
/// point beside the pillar) then stood still while its slot moved on, and a monitor watching
/// the setpoint excused it for the rest of the run: 77 s undetected, robot 2 left 11 m short
/// of the goal behind it, and the run counted as a success. The monitor now watches the slot.
#[test]
fn follower_fault_seed_26_the_stopped_middle_follower_is_detected() {
    let s = eval_seed("follower-fault.toml", 26);
    let f = &s["faults"][0];
    assert_eq!(f["robot"], 1);
    let injected = f["injected_s"].as_f64().unwrap();
    assert!(
        (60.0..61.0).contains(&injected),
        "fault drawn at {injected} s"
    );
    let detected = f["detected_s"].as_f64();
    assert!(
        detected.is_some_and(|d| d > injected + 5.0 && d < injected + 40.0),
        "detected at {detected:?}"
    );
    let robots = s["robots"].as_array().unwrap();
    assert_eq!(robots[1]["final_role"], "faulty");
    // Robot 2 re-linked behind robot 0 and arrived.
    let d2 = robots[2]["final_distance_to_goal_m"].as_f64().unwrap();
    assert!(d2 < 2.0, "robot 2 ends {d2} m from the goal");
    assert_eq!(s["success"], true);
}
