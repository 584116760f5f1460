//! The single-packet attacks of issue 17 on a real multi-process bus: `shoal sim` + three
//! `shoal robot --backend sim://link --clock bus` + `shoal planner` + `shoal formation` on udpm
//! `ttl=0` in a private network namespace, running `scenarios/three-robots.toml`, while an
//! attacker process on the same bus (no key, like any local user) copies real traffic and sends
//! it back forged, one packet per channel per volley:
//!
//! - every channel it hears, restamped 2^62 µs (far future: setpoints, teammates' poses,
//!   statuses, paths, obstacle reports and lists, formation states, the sim link's commands
//!   and samples);
//! - `SHOAL_CLOCK` one hour ahead (before `bus::stamp` it froze every `--clock bus` driver);
//! - a goal at (1e6, 1e6) (it displaced the real one);
//! - a formation state from a second source naming another leader with the other robots
//!   faulty.
//!
//! The mission must succeed as without the attacker, each module must have counted what it
//! refused (`--stats-out`), and the sim's summary (the judge) must not have believed the
//! forgeries either. Before this test the forged `SHOAL_SIM_IMU_<id>` sample became the
//! robots' pose time (every real sample after it "stale") and a forged clock held back the sim
//! link's stream: the team froze 35 s into the mission. udpm is lossy, so the attacker sends [`VOLLEYS`] volleys and the
//! test asks for at least one counted rejection of each kind, never for all of them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use bus::Lcm;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, Goal, SimClock};
use lcm_types::Message;
use serde_json::Value;
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::peers::workspace_root;
use shoal_tests::team::Team;

const SPEED: f64 = 5.0;
const SEED: u64 = 1;
const SIM_LIMIT: Duration = Duration::from_secs(400);
/// Volleys, one every [`VOLLEY_EVERY_US`] of sim time from 20 s on.
const VOLLEYS: i64 = 5;
const VOLLEY_EVERY_US: i64 = 15_000_000;

fn read_json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// `data` with its `utime` (the first field of every shoal message) replaced.
fn restamped(data: &[u8], utime: i64) -> Vec<u8> {
    let mut out = data.to_vec();
    out[8..16].copy_from_slice(&utime.to_be_bytes());
    out
}

/// One volley: forged copies of the latest message on every channel heard.
fn volley(latest: &BTreeMap<String, Vec<u8>>, now_us: i64) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for (channel, data) in latest {
        if data.len() < 16 {
            continue;
        }
        out.push((channel.clone(), restamped(data, 1 << 62)));
        if channel == channels::CLOCK.name() {
            if let Ok(mut c) = SimClock::decode(data) {
                c.utime += 3_600_000_000;
                out.push((channel.clone(), c.encode().unwrap()));
            }
        }
        if channel == channels::GOAL.name() {
            if let Ok(mut g) = Goal::decode(data) {
                g.utime = now_us;
                g.position_in_world_m = [1e6, 1e6, -1.0];
                out.push((channel.clone(), g.encode().unwrap()));
            }
        }
        if channel == channels::FORMATION.name() {
            if let Ok(mut f) = FormationState::decode(data) {
                f.source_id = f.source_id.wrapping_add(1);
                f.ranks.reverse();
                f.leader_id = f.ranks.first().copied().unwrap_or(-1);
                f.fault_flags = (0..f.ranks.len())
                    .map(|i| i32::from(i != 0) * FormationState::FAULT_MOTION)
                    .collect();
                out.push((channel.clone(), f.encode().unwrap()));
            }
        }
    }
    out
}

/// Listens to the whole bus and sends [`VOLLEYS`] volleys; returns how many packets it sent
/// per channel.
fn attacker(stop: &AtomicBool) -> BTreeMap<String, u64> {
    let lcm = Lcm::new(TEST_UDPM_URL).unwrap();
    let all = lcm.subscribe_raw(".*", 1 << 20).unwrap();
    let mut latest: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    let mut sent: BTreeMap<String, u64> = BTreeMap::new();
    let mut ours: HashSet<Vec<u8>> = HashSet::new();
    let mut now_us = 0i64;
    let mut next_volley_us = 20_000_000i64;
    let mut volleys = 0;
    while !stop.load(Ordering::Relaxed) && volleys < VOLLEYS {
        let Ok(m) = all.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        // Our own packets come back (multicast loopback): only real traffic is copied.
        if ours.contains(&m.msg) {
            continue;
        }
        if m.channel == channels::CLOCK.name() {
            if let Ok(c) = SimClock::decode(&m.msg) {
                now_us = now_us.max(c.utime);
            }
        }
        latest.insert(m.channel.clone(), m.msg);
        if now_us >= next_volley_us {
            for (channel, data) in volley(&latest, now_us) {
                lcm.publish_raw(&channel, &data).unwrap();
                ours.insert(data);
                *sent.entry(channel).or_default() += 1;
            }
            volleys += 1;
            next_volley_us += VOLLEY_EVERY_US;
        }
    }
    assert_eq!(volleys, VOLLEYS, "the mission ended before every volley");
    sent
}

#[test]
fn single_packet_attacks_across_processes_are_refused_and_the_mission_succeeds() {
    netns::run_isolated(
        "single_packet_attacks_across_processes_are_refused_and_the_mission_succeeds",
        || {
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            let scenario = workspace_root().join("scenarios/three-robots.toml");
            let url = TEST_UDPM_URL;
            let team = Team::start_modules(d, url, &scenario, &[0, 1, 2]);
            let stop = Arc::new(AtomicBool::new(false));
            let attack = {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || attacker(&stop))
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
            let names = team.names();
            team.stop();
            let sent = attack.join().unwrap();
            println!("attacker sent {sent:?}");
            for c in [
                channels::CLOCK.name(),
                channels::GOAL.name(),
                channels::FORMATION.name(),
                &channels::SETPOINT.name(0),
                &channels::POSE.name(1),
                &channels::SIM_THRUST.name(2),
            ] {
                assert!(sent.contains_key(c), "the attacker never heard {c}");
            }

            let summary = read_json(&sim_dir.join("summary.json"));
            let stats: Vec<String> = names
                .iter()
                .map(|n| {
                    let v = read_json(&Team::stats_path_in(d, n));
                    let nonzero: BTreeMap<&String, &Value> = v["counters"]
                        .as_object()
                        .unwrap()
                        .iter()
                        .filter(|(_, x)| x.as_u64() != Some(0))
                        .collect();
                    format!("{n}: {nonzero:?}")
                })
                .collect();
            let ctx = format!("{summary}\n{}\n{logs}", stats.join("\n"));
            assert_eq!(summary["success"], Value::Bool(true), "{ctx}");
            assert_eq!(summary["end_reason"], "mission complete", "{ctx}");
            assert_eq!(summary["collisions"]["total"], 0, "{ctx}");

            // The judge (shoal sim's summary) was not fooled either.
            let end_s = summary["sim_time_s"].as_f64().unwrap();
            for c in summary["formation"]["leader_changes"].as_array().unwrap() {
                assert!(c["t_s"].as_f64().unwrap() <= end_s, "{c}: {ctx}");
            }
            for f in summary["faults"].as_array().unwrap() {
                assert!(f["detected_s"].as_f64().unwrap() <= end_s, "{f}: {ctx}");
            }
            assert!(
                summary["ignored"]["ahead_of_clock"].as_u64().unwrap() >= 1,
                "{ctx}"
            );
            assert!(
                summary["ignored"]["foreign_formation_source"]
                    .as_u64()
                    .unwrap()
                    >= 1,
                "{ctx}"
            );

            let counter = |name: &str, key: &str| -> u64 {
                let v = read_json(&Team::stats_path_in(d, name));
                v["counters"][key].as_u64().unwrap_or(0)
            };
            let mut refused = BTreeMap::new();
            for id in 0..3 {
                let name = format!("robot{id}");
                for key in [
                    "setpoint_rejected_ahead_of_clock",
                    "clock_jumps",
                    "pose_bad_utimes",
                    "formation_bad_utimes",
                    "formation_foreign_sources",
                    "sim_link_ahead_of_clock",
                ] {
                    refused.insert(format!("{name}.{key}"), counter(&name, key));
                }
            }
            for key in ["bad_utimes", "invalid_values", "foreign_sources"] {
                refused.insert(format!("planner.{key}"), counter("planner", key));
            }
            refused.insert(
                "formation.bad_utimes".into(),
                counter("formation", "bad_utimes"),
            );
            let sim = read_json(&sim_stats);
            refused.insert(
                "sim.ahead_of_clock".into(),
                sim["ahead_of_clock"].as_u64().unwrap_or(0),
            );
            println!("refused: {refused:?}");
            for (k, v) in &refused {
                assert!(
                    *v >= 1,
                    "{k}: nothing refused of {VOLLEYS} volleys: {refused:?}"
                );
            }
            // Every refusal is one of ours: no module refused more than it was sent.
            assert!(refused["planner.invalid_values"] <= sent[channels::GOAL.name()]);
            assert!(refused["planner.foreign_sources"] <= sent[channels::FORMATION.name()]);
        },
    );
}
