//! Every shoal command that opens a bus refuses a udpm ttl above 0 unless `--allow-network`
//! is given (`shoal run` and `shoal sim` never allow it). Nothing here opens a socket: each
//! command must fail before it touches the network, with an error that names the fix.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;
use std::process::Command;

use lcm_types::channels;
use shoal_tests::shoal_bin::shoal_bin;

const OFF_HOST: &str = "udpm://239.255.76.67:7667?ttl=5";
const GOAL: &str = r#"{"utime": 0, "position_in_world_m": [1.0, 2.0, -1.0], "tolerance_m": 0.5}"#;

#[test]
fn every_command_refuses_a_ttl_above_zero() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = root.join("scenarios/three-robots.toml");
    let scenario = scenario.to_str().unwrap();
    let out = tempfile::tempdir().unwrap();
    let out = out.path().to_str().unwrap();
    let commands: Vec<(Vec<&str>, &str)> = vec![
        (vec!["planner", "--scenario", scenario], "--allow-network"),
        (vec!["formation", "--scenario", scenario], "--allow-network"),
        (
            vec!["robot", "--id", "0", "--backend", "sim://"],
            "--allow-network",
        ),
        (vec!["echo", channels::GOAL.name()], "--allow-network"),
        (
            vec!["pub", channels::GOAL.name(), "shoal.goal_t", GOAL],
            "--allow-network",
        ),
        (vec!["spy"], "--allow-network"),
        (vec!["spy", "--gui"], "--allow-network"),
        (
            vec!["run", scenario, "--out", out, "--no-plot"],
            "only ttl=0",
        ),
        (vec!["sim", scenario], "only ttl=0"),
    ];
    for (args, hint) in commands {
        let o = Command::new(shoal_bin())
            .args(&args)
            .args(["--lcm-url", OFF_HOST])
            .env("RUST_BACKTRACE", "0")
            .env_remove("DISPLAY")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "shoal {args:?} accepted ttl=5");
        assert!(
            err.contains("ttl=5") && err.contains(hint),
            "shoal {args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}
