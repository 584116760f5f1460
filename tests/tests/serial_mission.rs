//! The whole `three-robots.toml` mission with every robot on `serial://`: three firmware
//! emulators (one pty each, the scenario's world behind them) and `shoal run --realtime`
//! with the robots' backends changed to the emulators' URLs — nothing else changes. The
//! outcome is compared with the same scenario on `sim://`.
//!
//! The run is real time (about 2.5 minutes): the robots' physics lives in the emulator and
//! moves with the wall clock. The runner's own world only carries the sim clock there (its
//! robots are never commanded), so the robots' true end positions come from the emulator
//! (`--truth-out`), and the runner's summary judges these robots from their own estimates
//! (`SHOAL_POSE_<id>`) and says so (`robots[].position_source`): the README's serial recipe
//! ends in SUCCESS.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use shoal_tests::shoal_bin::shoal_bin;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn scenario_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/three-robots.toml")
}

fn read_json(p: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

fn run_mission(scenario: &Path, out: &Path, realtime: bool) -> serde_json::Value {
    let mut cmd = Command::new(shoal_bin());
    cmd.arg("run")
        .arg(scenario)
        .arg("--no-plot")
        .arg("--out")
        .arg(out);
    if realtime {
        cmd.arg("--realtime");
    }
    let res = cmd.output().expect("shoal run");
    assert!(
        res.status.success(),
        "shoal run failed: {}",
        String::from_utf8_lossy(&res.stderr)
    );
    read_json(&out.join("summary.json"))
}

/// The scenario text with `backend = URL` added to each `[[robots]]` entry.
fn with_backends(text: &str, urls: &[String]) -> String {
    let mut out = String::new();
    let mut section = "";
    for line in text.lines() {
        if line.starts_with('[') {
            section = line.trim();
        }
        out.push_str(line);
        out.push('\n');
        if section == "[[robots]]" {
            if let Some(id) = line
                .strip_prefix("id = ")
                .and_then(|v| v.trim().parse::<usize>().ok())
            {
                out.push_str(&format!("backend = \"{}\"\n", urls[id]));
            }
        }
    }
    out
}

fn xy(v: &serde_json::Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn three_robot_mission_over_serial_matches_sim() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = scenario_path();
    let sim = run_mission(&scenario, &dir.path().join("sim"), false);
    assert_eq!(sim["complete"], true);

    let truth_path = dir.path().join("truth.json");
    let mut emu = Command::new(shoal_bin())
        .arg("firmware-emu")
        .arg("--scenario")
        .arg(&scenario)
        .args(["--team", "--baud", "921600", "--print", "url", "--link-dir"])
        .arg(dir.path().join("dev"))
        .arg("--truth-out")
        .arg(&truth_path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the emulators");
    let mut lines = BufReader::new(emu.stdout.take().unwrap()).lines();
    let urls: Vec<String> = (0..3)
        .map(|_| lines.next().expect("a URL per robot").unwrap())
        .collect();
    assert!(urls.iter().all(|u| u.starts_with("serial://")), "{urls:?}");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let serial_scenario = dir.path().join("three-robots-serial.toml");
    std::fs::write(&serial_scenario, with_backends(&text, &urls)).unwrap();

    let serial = run_mission(&serial_scenario, &dir.path().join("serial"), true);
    // Stop the emulators the way Ctrl-C does: they write the world's truth and exit.
    let _ = Command::new("kill")
        .arg("-INT")
        .arg(emu.id().to_string())
        .status();
    let _ = emu.wait();
    let truth = read_json(&truth_path);

    // Completion and mission time (formation DONE: the leader at the goal). The runner's own
    // world holds idle copies of these robots, so the judge takes their positions from their
    // own estimates, says so, and calls the mission a success as the sim run does.
    assert_eq!(serial["complete"], true, "{serial}");
    assert_eq!(serial["success"], true, "{serial}");
    assert_eq!(sim["success"], true, "{sim}");
    for r in serial["robots"].as_array().unwrap() {
        assert_eq!(
            r["position_source"], "robot's own estimate (SHOAL_POSE)",
            "{r}"
        );
    }
    for r in sim["robots"].as_array().unwrap() {
        assert_eq!(r["position_source"], "simulated truth", "{r}");
    }
    // The followers arrived by their own estimates too, close to where the emulator's world
    // has them (checked against that truth below).
    for id in [1usize, 2] {
        assert_eq!(serial["robots"][id]["goal_reached"], true, "{serial}");
    }
    let t_sim = sim["mission_time_s"].as_f64().unwrap();
    let t_serial = serial["mission_time_s"].as_f64().unwrap();
    eprintln!("mission time: serial {t_serial:.1} s, sim {t_sim:.1} s");
    assert!(
        (t_serial - t_sim).abs() < 0.15 * t_sim,
        "mission time {t_serial:.1} s over serial vs {t_sim:.1} s on sim"
    );
    assert_eq!(
        serial["formation"]["final_mode"],
        sim["formation"]["final_mode"]
    );

    // Where the robots really ended: the emulator's world vs the sim run's truth.
    let goal = [20.0, 0.0];
    let sim_robots = sim["robots"].as_array().unwrap();
    let robots = truth["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 3);
    for (id, tol) in [(1usize, 0.6), (2, 0.8)] {
        let got = xy(&robots[id]["position_in_world_m"]);
        let want = xy(&sim_robots[id]["final_position_m"]);
        eprintln!(
            "robot {id}: serial {got:?}, sim {want:?}, gap {:.3} m",
            dist(got, want)
        );
        assert!(
            dist(got, goal) < 1.5,
            "robot {id} ended at {got:?}, far from the goal"
        );
        // Which side of the leader a follower settles on depends on timing (a real-time run
        // is not deterministic: once robot 2 ended mirrored, 1.2 m from the sim run's spot and
        // as close to the goal): compare how far from the goal each ended, not where.
        let (d_got, d_want) = (dist(got, goal), dist(want, goal));
        assert!(
            (d_got - d_want).abs() < tol,
            "robot {id} ended {d_got:.2} m from the goal over serial ({got:?}), {d_want:.2} m on \
             sim ({want:?})"
        );
    }
    // The leader's propulsion failed in both worlds (the scenario's fault, in the emulator),
    // and in both the leader's own driver saw it: the propulsion watch runs on the serial host
    // from the IMU samples the robot sends, as it does on sim://.
    assert_eq!(robots[0]["propulsion_failed"], true);
    for (name, run) in [("sim", &sim), ("serial", &serial)] {
        let f = &run["faults"][0];
        assert_eq!(f["kind"], "propulsion_stop", "{name}: {f}");
        assert_eq!(f["detected_by"], "driver: propulsion", "{name}: {f}");
        let latency = f["latency_s"].as_f64().unwrap_or(f64::INFINITY);
        assert!(latency < 5.0, "{name}: detected {latency} s after the stop");
    }
}
