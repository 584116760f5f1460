//! Load: a multi-process mission (`shoal sim` + 3 `shoal robot` + `shoal planner` +
//! `shoal formation` on udpm ttl=0 in a private network namespace) under a flood of
//! [`RATE_HZ`] packets per second of valid-looking noise on every channel the mission's
//! processes subscribe to (`shoal_tests::flood`: well-formed LCM packets on real shoal channel
//! names whose payloads never decode: wrong fingerprints, truncated bodies, runts).
//!
//! The mission must still succeed (every robot at the goal, no collision, the leader fault
//! detected), and the noise must be accounted for: every process reports (`--stats-out`) the
//! packets it rejected as undecodable and the messages its queue dropped, and no process may
//! count more decode errors than noise was sent on the channels it listens to (the mission's
//! own traffic decodes cleanly: a count above that would be a real message lost as "noise").
//! Packets the kernel drops before a process reads them are invisible to it; the test prints
//! the share each process counted.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use lcm_types::channels;
use serde_json::Value;
use shoal_tests::flood::{mission_channels, Flood};
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::peers::workspace_root;
use shoal_tests::team::Team;

/// Noise packets per second (issue #9: 10k msg/s).
const RATE_HZ: f64 = 10_000.0;
/// Sim time per wall time. Lower than mission_multiprocess's 5x: with every process also
/// reading 10k packets/s on 2 cores, a 300 ms setpoint timeout at 5x is only 60 ms of wall time.
const SPEED: f64 = 3.0;
const SEED: u64 = 1;
const FLOOD_SEED: u64 = 7;
const SIM_LIMIT: Duration = Duration::from_secs(400);

fn read_json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// Whether `channel` matches one of a process's subscription regexes in full (LCM's rule),
/// with a real regex engine.
fn listens(subscriptions: &[Value], channel: &str) -> bool {
    subscriptions.iter().any(|r| {
        let r = r.as_str().expect("regex strings");
        regex::Regex::new(&format!("^(?:{r})$"))
            .unwrap_or_else(|e| panic!("subscription regex {r}: {e}"))
            .is_match(channel)
    })
}

#[test]
fn mission_succeeds_under_a_10k_per_second_noise_flood() {
    netns::run_isolated(
        "mission_succeeds_under_a_10k_per_second_noise_flood",
        || {
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            let scenario = workspace_root().join("scenarios/three-robots.toml");
            let url = TEST_UDPM_URL;
            let ids = [0, 1, 2];

            let team = Team::start_modules(d, url, &scenario, &ids);
            let flood = Flood::start(url, mission_channels(&ids), RATE_HZ, FLOOD_SEED).unwrap();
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
            let report = flood.stop();
            let names = team.names();
            let logs = team.logs();
            team.stop();

            // The mission.
            let summary = read_json(&sim_dir.join("summary.json"));
            let ctx = format!("{summary:#}\nflood: {report:?}\n{logs}");
            assert_eq!(summary["success"], Value::Bool(true), "{ctx}");
            assert_eq!(summary["end_reason"], "mission complete", "{ctx}");
            assert_eq!(summary["collisions"]["total"], 0, "{ctx}");
            let faults = summary["faults"].as_array().expect("faults");
            assert!(!faults.is_empty(), "{ctx}");
            assert!(
                faults.iter().all(|f| !f["detected_s"].is_null()),
                "every fault detected under load: {ctx}"
            );

            println!(
                "mission under load: time {} s, V RMS {} m, line spacing RMS {} m, sim/wall {}",
                summary["mission_time_s"],
                summary["formation"]["v_error"]["rms_m"],
                summary["formation"]["line_spacing_error"]["rms_m"],
                summary["timing"]["sim_over_wall"]
            );

            // The flood really ran at its rate, over every channel.
            let wall_s = report.elapsed.as_secs_f64();
            assert!(report.sent() > 100_000, "{report:?}");
            assert_eq!(report.publish_errors, 0, "{report:?}");
            assert_eq!(
                report.by_channel.len(),
                mission_channels(&ids).len(),
                "{report:?}"
            );
            println!(
                "flood: {} packets in {wall_s:.1} s ({:.0}/s) on {} channels",
                report.sent(),
                report.rate_hz(),
                report.by_channel.len()
            );

            // Every process counted the noise it heard, and never more than was sent to it.
            let sent_on = |pred: &dyn Fn(&str) -> bool| -> u64 {
                report
                    .by_channel
                    .iter()
                    .filter(|(c, _)| pred(c))
                    .map(|(_, n)| n)
                    .sum()
            };
            let check = |what: &str, counted: u64, sent: u64, stats: &Value| {
                println!(
                    "{what}: noise sent to it {sent}, counted as undecodable {counted} ({:.1}%)",
                    100.0 * counted as f64 / sent.max(1) as f64
                );
                assert!(sent > 10_000, "{what} listens to flooded channels");
                assert!(counted > 0, "{what} counted no noise: {stats:#}\n{ctx}");
                assert!(
                counted <= sent,
                "{what} counted {counted} undecodable packets but only {sent} were sent to it: real messages lost? {stats:#}"
            );
            };
            for name in &names {
                let stats = read_json(&Team::stats_path_in(d, name));
                let counters: BTreeMap<String, u64> =
                    serde_json::from_value(stats["counters"].clone()).unwrap();
                let subscriptions = stats["subscriptions"].as_array().unwrap().clone();
                let node_errors: u64 = counters
                    .iter()
                    .filter(|(k, _)| k.ends_with("decode_errors"))
                    .map(|(_, v)| v)
                    .sum();
                println!(
                    "{name}: handled {}, queue drops {}",
                    stats["handled"], stats["dropped"]
                );
                check(
                    name,
                    node_errors,
                    sent_on(&|c| listens(&subscriptions, c)),
                    &stats,
                );
                if let Some(id) = name.strip_prefix("robot") {
                    // The sim link backend has its own subscription: its sensor channels and the clock.
                    let link: Vec<Value> = [
                        channels::CLOCK.name(),
                        channels::SIM_IMU.prefix(),
                        channels::SIM_OBSTACLE.prefix(),
                    ]
                    .iter()
                    .map(|c| {
                        Value::from(if c.ends_with('_') {
                            format!("{c}{id}")
                        } else {
                            c.to_string()
                        })
                    })
                    .collect();
                    check(
                        &format!("{name} sim link"),
                        counters["sim_link_bad_packets"],
                        sent_on(&|c| listens(&link, c)),
                        &stats,
                    );
                }
            }
            let sim = read_json(&sim_stats);
            let sim_sent: u64 = report
                .by_channel
                .iter()
                .filter(|(c, _)| {
                    c.starts_with(channels::SIM_THRUST.prefix())
                        || c.starts_with(channels::SIM_SERVO.prefix())
                })
                .map(|(_, n)| n)
                .sum();
            let bad = sim["bad_packets"].as_u64().unwrap();
            println!("sim: command noise sent {sim_sent}, counted {bad}, {sim}");
            assert!(bad > 0 && bad <= sim_sent, "{sim:#}");
            assert_eq!(sim["rejected"], 0, "no real command refused: {sim:#}");
        },
    );
}
