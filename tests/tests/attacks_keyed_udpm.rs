//! Continuous forged streams on a keyed multi-process bus (issue 17's target): the team key is
//! named once in the scenario (`[security] auth_key_file`), so `shoal sim`, the planner, the
//! formation node and the three `shoal robot` processes all sign and verify. For 30 s of sim
//! time an attacker without the key answers every real setpoint, goal and obstacle report with
//! a forged copy (4 m off) unsigned, the same signed with another key, and the real signed
//! packet sent again (a replay). The mission must succeed, nothing forged may reach the sim's
//! log, every process must have dropped and counted each kind, and `shoal spy` without the key
//! must still show the signed traffic.
//!
//! Its own test binary: two multi-process missions at 5x real time side by side would starve
//! each other on a 2-core machine (cargo runs a binary's tests in parallel).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::collections::HashSet;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use bus::Lcm;
use lcm_types::channels;
use lcm_types::shoal::SimClock;
use lcm_types::Message;
use serde_json::Value;
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::peers::workspace_root;
use shoal_tests::team::Team;

/// Sim time per wall time. Lower than the unkeyed tests' 5x: the attacker triples the
/// traffic every process reads on a 2-core machine, and at 5x a 300 ms setpoint timeout is only
/// 60 ms of wall time: 2 of 6 runs at 5x failed under that load (a collision between
/// teammates, healthy robots taken out); 2 of 2 at 2x passed.
const SPEED: f64 = 2.0;
const SEED: u64 = 1;
const SIM_LIMIT: Duration = Duration::from_secs(400);

fn read_json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// From 20 s to 50 s of sim time, every real setpoint, goal and obstacle report heard is
/// answered with a forged copy unsigned, the same signed with another key, and the real
/// signed packet sent again (a replay). Returns the packets sent of each kind.
fn stream_attacker(stop: &AtomicBool) -> ([u64; 3], Value) {
    use bus::auth::{signed_payload, AuthKey, Signer};
    let lcm = Lcm::new(TEST_UDPM_URL).unwrap();
    let all = lcm.subscribe_raw(".*", 1 << 20).unwrap();
    let mut wrong = Signer::new(
        AuthKey::from_bytes(b"not the team key, 0123456789").unwrap(),
        77,
    );
    let mut ours: HashSet<Vec<u8>> = HashSet::new();
    let mut now_us = 0i64;
    let mut sent = [0u64; 3];
    let mut spy = None;
    while !stop.load(Ordering::Relaxed) && now_us <= 50_000_000 {
        let Ok(m) = all.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        if ours.contains(&m.msg) {
            continue;
        }
        // The team's traffic is signed: the attacker reads it all the same.
        let Some(payload) = signed_payload(&m.msg) else {
            continue;
        };
        if m.channel == channels::CLOCK.name() {
            if let Ok(c) = SimClock::decode(payload) {
                now_us = now_us.max(c.utime);
            }
        }
        if now_us < 20_000_000 {
            continue;
        }
        if spy.is_none() {
            // The signed traffic as an operator sees it: `shoal spy` without the key.
            spy = Some(
                std::process::Command::new(shoal_tests::shoal_bin::shoal_bin())
                    .args(["spy", "--once", "2", "--json", "--lcm-url", TEST_UDPM_URL])
                    .stdout(std::process::Stdio::piped())
                    .stderr(std::process::Stdio::null())
                    .spawn()
                    .unwrap(),
            );
        }
        let Some(forged) = shoal_tests::forge::forged_copy(&m.channel, payload) else {
            continue;
        };
        let t = u64::try_from(now_us).unwrap();
        let packets = [
            forged.clone(),
            wrong.sign(&m.channel, &forged, t),
            m.msg.clone(),
        ];
        for (k, p) in packets.into_iter().enumerate() {
            lcm.publish_raw(&m.channel, &p).unwrap();
            ours.insert(p);
            sent[k] += 1;
        }
    }
    let out = spy
        .expect("the attack window was reached")
        .wait_with_output()
        .unwrap();
    assert!(out.status.success(), "shoal spy failed");
    (sent, serde_json::from_slice(&out.stdout).unwrap())
}

#[test]
fn with_a_scenario_key_forged_streams_across_processes_are_dropped_and_the_mission_succeeds() {
    netns::run_isolated(
        "with_a_scenario_key_forged_streams_across_processes_are_dropped_and_the_mission_succeeds",
        || {
            use std::os::unix::fs::PermissionsExt;
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            // The team key, named once in the scenario: every process signs and verifies.
            let key = d.join("team.key");
            std::fs::write(&key, b"the team's key for the udpm test, 0123456789").unwrap();
            std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
            let text =
                std::fs::read_to_string(workspace_root().join("scenarios/three-robots.toml"))
                    .unwrap();
            let scenario = d.join("three-robots-keyed.toml");
            std::fs::write(
                &scenario,
                format!("{text}\n[security]\nauth_key_file = \"team.key\"\n"),
            )
            .unwrap();
            let url = TEST_UDPM_URL;
            let team = Team::start_modules(d, url, &scenario, &[0, 1, 2]);
            let stop = Arc::new(AtomicBool::new(false));
            let attack = {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || stream_attacker(&stop))
            };
            let sim_stats = d.join("sim.stats.json");
            let sim_dir = team.run_sim(
                d,
                url,
                &scenario,
                SEED,
                SPEED,
                &["--stats-out", sim_stats.to_str().unwrap()],
                SIM_LIMIT,
            );
            stop.store(true, Ordering::Relaxed);
            let logs = team.logs();
            team.stop();
            let (sent, spy) = attack.join().unwrap();
            println!("attacker sent (unsigned, wrong key, replayed): {sent:?}");
            // Signed traffic still shows in shoal spy (lcm-spy: tests/tests/tools_interop.rs).
            let chans = spy["channels"].as_array().unwrap();
            for c in [
                channels::GOAL.name(),
                channels::FORMATION.name(),
                &channels::POSE.name(0),
            ] {
                let ch = chans
                    .iter()
                    .find(|x| x["channel"] == c)
                    .unwrap_or_else(|| panic!("{c}: {spy}"));
                assert!(ch["type"].as_str().unwrap().starts_with("shoal."), "{ch}");
                assert_eq!(ch["undecodable"], 0, "{ch}");
            }
            assert!(sent[0] > 300, "only {sent:?} packets in 30 s of sim time");

            let summary = read_json(&sim_dir.join("summary.json"));
            let ctx = format!("{summary}\n{logs}");
            assert_eq!(summary["success"], Value::Bool(true), "{ctx}");
            assert_eq!(summary["collisions"]["total"], 0, "{ctx}");
            // Nothing forged reached the sim's log: no obstacle id of the forger's.
            let (events, _) =
                bus::eventlog::LogReader::read_all(sim_dir.join("run.lcmlog")).unwrap();
            for e in events
                .iter()
                .filter(|e| e.channel.starts_with(channels::OBSTACLE.prefix()))
            {
                let o = lcm_types::shoal::ObstacleReport::decode(&e.data).unwrap();
                assert!(o.obstacle_id < 1000, "a forged report was logged: {o:?}");
            }
            // Every process dropped and counted each kind (udpm may lose some: at least one).
            for name in ["planner", "formation", "robot0", "robot1", "robot2"] {
                let v = read_json(&Team::stats_path_in(d, name));
                let r = &v["bus_rejected"];
                for kind in ["unsigned", "bad_signature", "replayed"] {
                    let n = r[kind].as_u64().unwrap_or(0);
                    assert!(n >= 1, "{name}: no {kind} packet dropped: {v}");
                }
                let total: u64 = ["unsigned", "bad_signature", "replayed"]
                    .iter()
                    .map(|k| r[*k].as_u64().unwrap_or(0))
                    .sum();
                assert!(total <= sent.iter().sum::<u64>(), "{name}: {v}");
                if name.starts_with("robot") {
                    // ... and a robot shows it in its own status (robot_status_t counters).
                    let in_status = v["counters"]["bus_auth_rejected"].as_u64().unwrap();
                    assert!(in_status >= 1 && in_status <= total, "{name}: {v}");
                }
            }
        },
    );
}
