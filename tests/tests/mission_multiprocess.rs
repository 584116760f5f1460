//! A multi-process mission: `shoal sim` + one `shoal robot --backend sim://link?robot=N
//! --clock bus` per robot + `shoal planner` + `shoal formation` + Debian's `lcm-logger`, each
//! its own process on udpm `ttl=0` in a private network namespace (`shoal_tests::netns`),
//! run `scenarios/three-robots.toml` at [`SPEED`] x real time. The outcome must match the
//! in-process lockstep `shoal run` of the same scenario and seed within tolerance;
//! lcm-logger's recording must read cleanly, carry every channel of the run and give the same
//! goal / collision / fault outcome as the sim's own summary; and replaying it with
//! `lcm-logplayer` must reach a subscriber byte for byte.
//!
//! The multi-process run is not deterministic (processes run concurrently, commands reach the
//! sim a step or two late), so the tolerances below come from measurements. Measured on the
//! shared 2-core VM (debug build, other builds running, speed 5, seed 1), eight multi-process
//! runs against the lockstep run (mission time 151.00 s, V RMS 0.064 m, line spacing RMS
//! 0.086 m, leader change at 114.0 s):
//!
//! | mission time s | V RMS m | line RMS m | leader change s |
//! |---|---|---|---|
//! | 151.44 | 0.071 | 0.097 | 114.2 |
//! | 153.10 | 0.064 | 0.094 | 113.4 |
//! | 151.70 | 0.066 | 0.102 | 114.2 |
//! | 151.70 | 0.066 | 0.087 | 113.7 |
//! | 150.80 | 0.064 | 0.097 | 113.6 |
//! | 152.04 | 0.063 | 0.092 | 114.6 |
//! | 150.70 | 0.064 | 0.095 | 113.5 |
//! | 150.64 | 0.065 | 0.089 | 113.4 |
//!
//! i.e. mission time -0.4..+2.1 s, formation RMS up to +0.016 m, leader change within 0.6 s.
//! The whole test takes 50-75 s of wall time (the lockstep reference ~20 s, the 157 s
//! mission at 5x ~32 s, analysis and replay).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus::eventlog::LogReader;
use bus::Lcm;
use lcm_types::channels::{
    CLOCK, FORMATION, GOAL, OBSTACLES, PATH, POSE, SETPOINT, SIM_IMU, SIM_SERVO, SIM_THRUST,
    STATUS, THRUST, TRUTH,
};
use serde_json::Value;
use shoal_tests::child::wait_or_kill;
use shoal_tests::logger::{self, LcmLogger};
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::peers::workspace_root;
use shoal_tests::shoal_bin::shoal_bin;
use shoal_tests::team::Team;

/// Sim time per wall time: the 157 s mission takes about 32 s.
const SPEED: f64 = 5.0;
const SEED: u64 = 1;
/// Mission time may differ from the lockstep run's by this much, s (measured: 2.1 s at most).
const MISSION_TIME_TOL_S: f64 = 5.0;
/// Formation error RMS (V and line) may exceed the lockstep run's by this much, m
/// (measured: 0.016 m at most).
const FORMATION_RMS_TOL_M: f64 = 0.05;
/// The leader change may come this much later or earlier than in the lockstep run, s. The
/// motion fault is declared once the gliding dead leader has stayed within the stall ball for
/// the stall time (5 s); across processes its glide starts from a slightly different state
/// (udpm delivery timing reaches every driver's safety layer through the teammates' poses),
/// so the declaration can shift by up to that stall time (measured 0.6 s before the safety
/// layer, 4.3 s with it).
const LEADER_CHANGE_TOL_S: f64 = 5.0;
/// lcm-logger's copy of the run can miss a message that shoal's own log has (udpm is lossy):
/// a detection seen in its analysis may come one formation tick (0.1 s) or one status period
/// (0.2 s) later, so detection times are compared to within this, s.
const LOGGER_DETECTION_TOL_S: f64 = 0.5;
/// Longest wall time the sim may take before it is killed (a hang, not an assertion).
const SIM_LIMIT: Duration = Duration::from_secs(400);

fn scenario() -> PathBuf {
    workspace_root().join("scenarios/three-robots.toml")
}

fn summary(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

fn f(v: &Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("{path} missing in {v}"))
}

/// Per robot id: (goal reached, expected).
fn goals(v: &Value) -> Vec<(i64, bool, bool)> {
    v["robots"]
        .as_array()
        .expect("robots")
        .iter()
        .map(|r| {
            (
                r["id"].as_i64().unwrap(),
                r["goal_reached"].as_bool().unwrap(),
                r["expected"].as_bool().unwrap(),
            )
        })
        .collect()
}

/// Per injected fault: (robot, kind, detected, by).
fn faults(v: &Value) -> Vec<(i64, String, bool, String)> {
    v["faults"]
        .as_array()
        .expect("faults")
        .iter()
        .map(|x| {
            (
                x["robot"].as_i64().unwrap(),
                x["kind"].as_str().unwrap().to_string(),
                !x["detected_s"].is_null(),
                x["detected_by"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect()
}

fn leader_changes(v: &Value) -> Vec<(f64, i64, i64)> {
    v["formation"]["leader_changes"]
        .as_array()
        .expect("leader_changes")
        .iter()
        .map(|c| {
            (
                c["t_s"].as_f64().unwrap(),
                c["from"].as_i64().unwrap(),
                c["to"].as_i64().unwrap(),
            )
        })
        .collect()
}

fn run_shoal(args: &[&str]) -> String {
    let out = Command::new(shoal_bin())
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("shoal {args:?}: {e}"));
    assert!(
        out.status.success(),
        "shoal {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn three_robots_across_processes_match_the_lockstep_run() {
    netns::run_isolated(
        "three_robots_across_processes_match_the_lockstep_run",
        || {
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            let scen = scenario();
            let scen = scen.to_str().unwrap();
            let seed = SEED.to_string();
            let url = TEST_UDPM_URL;

            // The reference: the in-process lockstep run.
            let lockstep_dir = d.join("lockstep");
            run_shoal(&[
                "run",
                scen,
                "--seed",
                &seed,
                "--out",
                lockstep_dir.to_str().unwrap(),
                "--no-plot",
            ]);
            let reference = summary(&lockstep_dir.join("summary.json"));
            assert_eq!(reference["success"], Value::Bool(true), "{reference}");

            // The team: logger, planner, formation, robots; the sim last (it waits for the links).
            let logger_log = d.join("logger.lcmlog");
            let logger = LcmLogger::start(url, &logger_log).unwrap();
            let team = Team::start_modules(d, url, &scenario(), &[0, 1, 2]);
            let sim_dir = team.run_sim(d, url, &scenario(), SEED, SPEED, &[], SIM_LIMIT);
            let logs = team.logs();
            team.stop();
            // lcm-logger writes an event once the next one arrives: nudge it, then stop it.
            let ours = logger::real_events(&sim_dir.join("run.lcmlog"));
            logger.wait_for(ours.len(), Duration::from_secs(5));
            logger.stop().unwrap();

            // The outcome against the lockstep run.
            let mp = summary(&sim_dir.join("summary.json"));
            let ctx = format!("multi-process: {mp}\nlockstep: {reference}\n{logs}");
            assert_eq!(mp["success"], Value::Bool(true), "{ctx}");
            assert_eq!(mp["end_reason"], "mission complete", "{ctx}");
            assert_eq!(goals(&mp), goals(&reference), "{ctx}");
            assert!(
                goals(&mp)
                    .iter()
                    .all(|(_, reached, expected)| reached == expected),
                "{ctx}"
            );
            assert_eq!(f(&mp, "/collisions/total"), 0.0, "{ctx}");
            let fm = faults(&mp);
            assert_eq!(fm, faults(&reference), "{ctx}");
            assert!(fm.iter().all(|x| x.2), "every fault detected: {ctx}");
            let (lm, lr) = (leader_changes(&mp), leader_changes(&reference));
            assert_eq!(lm.len(), 1, "{ctx}");
            assert_eq!((lm[0].1, lm[0].2), (lr[0].1, lr[0].2), "{ctx}");
            assert!((lm[0].0 - lr[0].0).abs() <= LEADER_CHANGE_TOL_S, "{ctx}");
            let dt = f(&mp, "/mission_time_s") - f(&reference, "/mission_time_s");
            assert!(
                dt.abs() <= MISSION_TIME_TOL_S,
                "mission time off by {dt} s: {ctx}"
            );
            for key in [
                "/formation/v_error/rms_m",
                "/formation/line_spacing_error/rms_m",
            ] {
                let (a, b) = (f(&mp, key), f(&reference, key));
                assert!(a <= b + FORMATION_RMS_TOL_M, "{key}: {a} vs {b}: {ctx}");
            }
            let speed = f(&mp, "/timing/sim_over_wall");
            println!(
            "multi-process: mission {:.2} s (lockstep {:.2} s), V RMS {:.3} m ({:.3}), line RMS {:.3} m ({:.3}), leader change {:.1} s ({:.1}), sim/wall {speed:.2}, wall {:.1} s",
            f(&mp, "/mission_time_s"),
            f(&reference, "/mission_time_s"),
            f(&mp, "/formation/v_error/rms_m"),
            f(&reference, "/formation/v_error/rms_m"),
            f(&mp, "/formation/line_spacing_error/rms_m"),
            f(&reference, "/formation/line_spacing_error/rms_m"),
            lm[0].0,
            lr[0].0,
            f(&mp, "/timing/wall_s"),
        );

            // lcm-logger's recording: clean, every channel of the run, the same outcome.
            let (events, stats) = LogReader::read_all(&logger_log).unwrap();
            assert!(stats.is_clean(), "{stats:?}");
            let theirs: BTreeSet<&str> = events
                .iter()
                .map(|e| e.channel.as_str())
                .filter(|c| *c != logger::WARMUP_CHANNEL)
                .collect();
            let channels: BTreeSet<&str> = ours.iter().map(|e| e.channel.as_str()).collect();
            assert!(
                channels.is_subset(&theirs),
                "missing from lcm-logger's log: {:?}",
                channels.difference(&theirs).collect::<Vec<_>>()
            );
            for id in 0..3 {
                for prefix in [
                    SIM_THRUST.prefix(),
                    SIM_SERVO.prefix(),
                    SIM_IMU.prefix(),
                    POSE.prefix(),
                    STATUS.prefix(),
                    SETPOINT.prefix(),
                    THRUST.prefix(),
                ] {
                    let c = format!("{prefix}{id}");
                    assert!(theirs.contains(c.as_str()), "{c} missing from {theirs:?}");
                }
            }
            for c in [
                CLOCK.name(),
                TRUTH.name(),
                GOAL.name(),
                PATH.name(),
                FORMATION.name(),
                OBSTACLES.name(),
            ] {
                assert!(theirs.contains(c), "{c} missing from {theirs:?}");
            }
            let analysis_dir = d.join("analysis");
            run_shoal(&[
                "sim",
                scen,
                "--seed",
                &seed,
                "--analyze",
                logger_log.to_str().unwrap(),
                "--out",
                analysis_dir.to_str().unwrap(),
                "--no-plot",
            ]);
            let an = summary(&analysis_dir.join("summary.json"));
            assert_eq!(an["success"], mp["success"], "{an}");
            assert_eq!(an["complete"], mp["complete"], "{an}");
            assert_eq!(goals(&an), goals(&mp), "{an}");
            assert_eq!(an["collisions"]["total"], mp["collisions"]["total"], "{an}");
            assert_eq!(faults(&an), faults(&mp), "{an}");
            let detected = |s: &Value| -> Vec<(i64, f64)> {
                s["faults"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|f| {
                        (
                            f["robot"].as_i64().unwrap(),
                            f["detected_s"].as_f64().unwrap_or(f64::NAN),
                        )
                    })
                    .collect()
            };
            let (da, dm) = (detected(&an), detected(&mp));
            assert_eq!(da.len(), dm.len(), "{an}");
            for ((ra, ta), (rm, tm)) in da.iter().zip(&dm) {
                assert_eq!(ra, rm, "{an}");
                assert!(
                    (ta - tm).abs() <= LOGGER_DETECTION_TOL_S,
                    "detection of robot {ra} at {ta} s in lcm-logger's log, {tm} s in shoal's: {an}"
                );
            }
            assert_eq!(
                leader_changes(&an)
                    .iter()
                    .map(|c| (c.1, c.2))
                    .collect::<Vec<_>>(),
                vec![(lm[0].1, lm[0].2)]
            );

            // Replay lcm-logger's log into the namespace: a subscriber gets it byte for byte.
            let replayed = &format!("({}|{})", GOAL.name(), FORMATION.name());
            let lcm = Lcm::new(url).unwrap();
            let sub = lcm.subscribe_raw(replayed, 100_000).unwrap();
            let expected: Vec<(String, Vec<u8>)> = events
                .iter()
                .filter(|e| e.channel == GOAL.name() || e.channel == FORMATION.name())
                .map(|e| (e.channel.clone(), e.data.clone()))
                .collect();
            assert!(expected.len() > 1000, "{} events", expected.len());
            let player = Command::new("lcm-logplayer")
                .arg("-s")
                .arg("20")
                .arg("-e")
                .arg(replayed)
                .arg(format!("--lcm-url={url}"))
                .arg(&logger_log)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("lcm-logplayer (package liblcm-bin)");
            let played = wait_or_kill(player, Duration::from_secs(120)).unwrap();
            assert!(
                played.status.success(),
                "lcm-logplayer: {}",
                String::from_utf8_lossy(&played.stderr)
            );
            let mut got = Vec::new();
            let start = Instant::now();
            while got.len() < expected.len() && start.elapsed() < Duration::from_secs(10) {
                if let Ok(m) = sub.recv_timeout(Duration::from_millis(500)) {
                    got.push((m.channel, m.msg));
                }
            }
            assert_eq!(got.len(), expected.len(), "replayed messages received");
            assert!(got == expected, "replayed bytes and order");
        },
    );
}
