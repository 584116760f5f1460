//! Bad input during a whole mission (`shoal run scenarios/three-robots.toml`, lockstep, with
//! `--inject`): garbage, wrong-fingerprint and truncated packets on every channel the modules
//! subscribe to, NaN/±inf values, bad obstacle radii, id mismatches, bad utimes, duplicated
//! and out-of-order messages. Each run must still succeed (team at the goal, no collision) and
//! `counters.json` must account for every injected message exactly. Also: a truncated
//! `.lcmlog` in `shoal log info` and the replay backend, and scenarios `shoal run` must refuse.
//!
//! Fixtures: `tests/fixtures/bad-input/` (built by `bad_input/fixture.rs`, see there).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

#[path = "bad_input/fixture.rs"]
mod fixture;
#[path = "bad_input/forged_streams.rs"]
mod forged_streams;
#[path = "bad_input/future_stamps.rs"]
mod future_stamps;
#[path = "bad_input/second_source.rs"]
mod second_source;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use bus::eventlog::{LogEvent, LogReader};
use lcm_types::channels::{OBSTACLE, OBSTACLES, POSE, SETPOINT};
use lcm_types::shoal::{ObstacleList, ObstacleReport, Setpoint};
use lcm_types::Message;
use serde_json::Value;
use shoal_tests::shoal_bin::shoal_bin;

/// Counters that only ever move on bad input (everything else counts normal work).
const ERROR_COUNTERS: &[&str] = &[
    "decode_errors",
    "invalid_values",
    "id_mismatches",
    "bad_utimes",
    "clock_resyncs",
    "stale_messages",
    "unknown_channels",
    "foreign_sources",
    "setpoint_decode_errors",
    "setpoint_rejected_wrong_robot",
    "setpoint_rejected_unknown_mode",
    "setpoint_rejected_non_finite",
    "setpoint_rejected_out_of_bounds",
    "setpoint_rejected_speed",
    "setpoint_rejected_max_speed",
    "setpoint_rejected_out_of_order",
    "setpoint_rejected_ahead_of_clock",
    "clock_decode_errors",
    "clock_backwards",
    "clock_jumps",
    "formation_decode_errors",
    "formation_invalid",
    "formation_stale",
    "formation_bad_utimes",
    "formation_foreign_sources",
    "imu_ahead_of_clock",
    "bus_auth_rejected",
    "obstacle_ahead_of_clock",
    "pose_decode_errors",
    "pose_invalid",
    "pose_stale",
    "pose_bad_utimes",
    "obstacle_list_decode_errors",
    "obstacle_list_invalid",
    "obstacle_list_stale",
    "obstacle_list_bad_utimes",
    "actuator_guard_trips",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bad-input")
}

fn scenario() -> PathBuf {
    root().join("scenarios/three-robots.toml")
}

/// One finished `shoal run`.
struct Run {
    dir: tempfile::TempDir,
    summary: Value,
    counters: Value,
}

impl Run {
    fn log(&self) -> Vec<LogEvent> {
        let (events, stats) = LogReader::read_all(self.dir.path().join("run.lcmlog")).unwrap();
        assert!(stats.is_clean());
        events
    }

    /// (module, counter) -> value, error counters only.
    fn errors(&self) -> BTreeMap<(String, String), u64> {
        let mut out = BTreeMap::new();
        let mut add = |module: &str, v: &Value| {
            for (k, x) in v.as_object().unwrap() {
                if ERROR_COUNTERS.contains(&k.as_str()) {
                    out.insert((module.to_string(), k.clone()), x.as_u64().unwrap());
                }
            }
        };
        add("planner", &self.counters["planner"]);
        add("formation", &self.counters["formation"]);
        for (id, v) in self.counters["robots"].as_object().unwrap() {
            add(&format!("robot-{id}"), v);
        }
        out
    }

    /// Module name -> the concrete channels it subscribes to, for this run's robots.
    fn modules(&self) -> Vec<(String, Vec<String>)> {
        let ids: Vec<i32> = self.counters["robots"]
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.parse().unwrap())
            .collect();
        self.counters["subscriptions"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(name, regexes)| {
                let mut chans = Vec::new();
                for r in regexes.as_array().unwrap() {
                    chans.extend(expand(r.as_str().unwrap(), &ids));
                }
                (name.clone(), chans)
            })
            .collect()
    }

    fn assert_success(&self, what: &str) {
        let s = &self.summary;
        assert_eq!(s["success"], Value::Bool(true), "{what}: {s:#}");
        assert_eq!(s["end_reason"], "mission complete", "{what}");
        assert_eq!(s["collisions"]["total"], 0, "{what}: collided");
    }
}

/// Every concrete channel any module subscribes to, sorted, once each.
fn all_channels(modules: &[(String, Vec<String>)]) -> Vec<String> {
    let mut channels: Vec<String> = modules.iter().flat_map(|(_, c)| c.clone()).collect();
    channels.sort();
    channels.dedup();
    channels
}

/// The channels a subscription regex matches for robot ids `ids`: a literal channel, or a
/// prefix of capitals and `_` followed by a pattern over the robot id (`PREFIX[0-9]+`, or the
/// drivers' "every id but mine"), matched in full with a real regex engine against
/// `PREFIX<id>` for each id. Anything else fails the test (extend this, and the fixture).
fn expand(regex: &str, ids: &[i32]) -> Vec<String> {
    let literal = regex
        .chars()
        .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_');
    if literal {
        return vec![regex.to_string()];
    }
    let prefix: String = regex
        .chars()
        .take_while(|c| c.is_ascii_uppercase() || *c == '_')
        .collect();
    assert!(
        prefix.ends_with('_'),
        "unsupported subscription regex {regex}"
    );
    let re = regex::Regex::new(&format!("^(?:{regex})$")).unwrap();
    let chans: Vec<String> = ids
        .iter()
        .map(|i| format!("{prefix}{i}"))
        .filter(|c| re.is_match(c))
        .collect();
    assert!(
        !chans.is_empty() || ids.len() <= 1,
        "{regex} matches no robot channel"
    );
    chans
}

fn shoal(args: &[&str]) -> Output {
    Command::new(shoal_bin())
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .expect("shoal runs")
}

fn run_mission(inject: Option<&Path>) -> Run {
    run_mission_with(inject, &[])
}

/// [`run_mission`] with extra `shoal run` arguments.
fn run_mission_with(inject: Option<&Path>, extra: &[&str]) -> Run {
    run_scenario_with(&scenario(), inject, extra)
}

/// `shoal run SCENARIO` with `--inject` and extra arguments.
fn run_scenario_with(scenario: &Path, inject: Option<&Path>, extra: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().to_str().unwrap().to_string();
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        &out_dir,
        "--no-plot",
    ];
    let inject_s;
    if let Some(p) = inject {
        inject_s = p.to_str().unwrap().to_string();
        args.extend(["--inject", &inject_s]);
    }
    args.extend_from_slice(extra);
    let out = shoal(&args);
    assert!(
        out.status.success(),
        "shoal run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |name: &str| -> Value {
        serde_json::from_slice(&std::fs::read(dir.path().join(name)).unwrap()).unwrap()
    };
    Run {
        summary: read("summary.json"),
        counters: read("counters.json"),
        dir,
    }
}

/// The clean run every injected run is compared with.
fn baseline() -> &'static Run {
    static B: OnceLock<Run> = OnceLock::new();
    B.get_or_init(|| {
        let r = run_mission(None);
        r.assert_success("clean run");
        assert_eq!(r.counters["injected"], 0);
        let errors: Vec<_> = r.errors().into_iter().filter(|(_, v)| *v != 0).collect();
        assert!(errors.is_empty(), "a clean run counted errors: {errors:?}");
        r
    })
}

/// Compares a committed fixture with what the builder makes (or writes it, with
/// `SHOAL_WRITE_FIXTURES=1`).
fn check_fixture(name: &str, bytes: &[u8]) -> PathBuf {
    let p = fixtures().join(name);
    // channel-literal: an environment variable, not a channel
    if std::env::var_os("SHOAL_WRITE_FIXTURES").is_some() {
        std::fs::create_dir_all(fixtures()).unwrap();
        std::fs::write(&p, bytes).unwrap();
    }
    let committed = std::fs::read(&p).unwrap_or_default();
    assert!(
        committed == bytes,
        "{} is not what bad_input/fixture.rs builds: rewrite it with \
         SHOAL_WRITE_FIXTURES=1 cargo test -p shoal-tests --test bad_input",
        p.display()
    );
    p
}

/// Expected (module, counter) -> count for injected messages.
fn expected_from(
    injected: &[fixture::Injected],
    modules: &[(String, Vec<String>)],
) -> BTreeMap<(String, String), u64> {
    let mut want = BTreeMap::new();
    for ev in injected {
        if ev.undecodable {
            for (m, chans) in modules {
                if chans.contains(&ev.channel) {
                    let c = fixture::decode_error_counter(m, &ev.channel);
                    *want.entry((m.clone(), c.to_string())).or_insert(0) += 1;
                }
            }
        }
        for (m, c) in &ev.bumps {
            *want.entry((m.clone(), c.to_string())).or_insert(0) += 1;
        }
    }
    want
}

fn nonzero(m: BTreeMap<(String, String), u64>) -> BTreeMap<(String, String), u64> {
    m.into_iter().filter(|(_, v)| *v != 0).collect()
}

#[test]
fn garbage_and_bad_values_on_every_subscribed_channel() {
    let base = baseline();
    let modules = base.modules();
    let channels = all_channels(&modules);
    // Every module's every input is covered: poses, obstacle reports, statuses and setpoints of
    // each robot, the goal, the formation state, the path, the fused obstacle list.
    assert!(channels.len() >= 16, "{channels:?}");
    let injected = fixture::inject_events(&channels, &modules);
    for c in &channels {
        let on = injected.iter().filter(|e| &e.channel == c).count();
        assert!(on >= 3, "channel {c}: only {on} injected messages");
    }
    let events: Vec<_> = injected
        .iter()
        .map(|e| (e.utime, e.channel.clone(), e.data.clone()))
        .collect();
    let path = check_fixture("inject.lcmlog", &fixture::lcmlog_bytes(&events));

    let run = run_mission(Some(&path));
    run.assert_success("injected run");
    assert_eq!(run.counters["injected"], injected.len() as u64);
    let want = nonzero(expected_from(&injected, &modules));
    assert_eq!(nonzero(run.errors()), want);

    // Every injected message is in the run's log, at its utime, in order.
    let log = run.log();
    let mut it = log.iter();
    for e in &injected {
        assert!(
            it.any(|l| l.utime == e.utime && l.channel == e.channel && l.data == e.data),
            "injected {} at {} not logged in order",
            e.channel,
            e.utime
        );
    }
    // The zero-radius reports are point obstacles in the planner's fused map; the rejected
    // radii never are.
    let last_list = log
        .iter()
        .rev()
        .filter(|l| l.channel == OBSTACLES.name())
        .find_map(|l| ObstacleList::decode(&l.data).ok())
        .expect("the planner published its map");
    let points: Vec<&ObstacleReport> = last_list
        .obstacles
        .iter()
        .filter(|o| o.obstacle_id >= fixture::BASE_OBSTACLE_ID)
        .collect();
    assert_eq!(points.len(), 3, "{:?}", last_list.obstacles);
    for o in points {
        assert_eq!(o.radius_m, 0.0);
        assert_eq!(o.position_in_world_m, fixture::POINT_OBSTACLE_M);
    }
    // No non-finite setpoint was ever published by a module (only the injected ones).
    for l in log
        .iter()
        .filter(|l| l.channel.starts_with(SETPOINT.prefix()))
    {
        if injected.iter().any(|e| e.data == l.data) {
            continue;
        }
        let s = Setpoint::decode(&l.data).unwrap();
        let v = [
            s.position_in_world_m.as_slice(),
            &s.velocity_in_world_m_s,
            &[s.heading_rad, s.max_speed_m_s],
        ]
        .concat();
        assert!(v.iter().all(|x| x.is_finite()), "{} {s:?}", l.channel);
    }
}

/// Sim time whose last message on each channel is copied, µs.
const COPY_FROM_US: i64 = 60_000_000;
/// When the copies are injected again (out of order), µs.
const REPLAY_AT_US: i64 = 70_000_000;

/// Where a message comes from, for ordering: the channel, and for obstacle reports the
/// obstacle id. Returns (source, message utime).
fn source(channel: &str, data: &[u8]) -> (String, i64) {
    if channel.starts_with(OBSTACLE.prefix()) {
        let o = ObstacleReport::decode(data).unwrap();
        return (format!("{channel}/{}", o.obstacle_id), o.utime);
    }
    // Every shoal message starts with `int64_t utime` after the fingerprint.
    let utime = i64::from_be_bytes(data[8..16].try_into().unwrap());
    (channel.to_string(), utime)
}

/// The counter an out-of-order message on `channel` raises in `module`.
fn stale_counter(module: &str, channel: &str) -> &'static str {
    if module.starts_with("robot-") {
        if channel.starts_with(SETPOINT.prefix()) {
            "setpoint_rejected_out_of_order"
        } else if channel.starts_with(POSE.prefix()) {
            "pose_stale"
        } else if channel == OBSTACLES.name() {
            "obstacle_list_stale"
        } else {
            "formation_stale"
        }
    } else {
        "stale_messages"
    }
}

#[test]
fn duplicated_and_out_of_order_messages() {
    let base = baseline();
    let modules = base.modules();
    let log = base.log();
    let channels = all_channels(&modules);
    // For each channel, the last message logged at or before COPY_FROM_US: injected again at
    // its own step (a duplicate, right before the original) and at REPLAY_AT_US (ten seconds
    // out of order).
    let mut copies = Vec::new();
    for c in &channels {
        let orig = log
            .iter()
            .rfind(|e| &e.channel == c && e.utime <= COPY_FROM_US)
            .unwrap_or_else(|| panic!("no {c} message before {COPY_FROM_US} µs"));
        copies.push(orig.clone());
    }
    let mut events: Vec<(i64, String, Vec<u8>)> = Vec::new();
    for o in &copies {
        events.push((o.utime, o.channel.clone(), o.data.clone()));
    }
    for o in &copies {
        events.push((REPLAY_AT_US, o.channel.clone(), o.data.clone()));
    }
    events.sort_by_key(|e| e.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("reorder.lcmlog");
    std::fs::write(&path, fixture::lcmlog_bytes(&events)).unwrap();

    let run = run_mission(Some(&path));
    run.assert_success("run with duplicates and old messages");
    assert_eq!(run.counters["injected"], events.len() as u64);
    // A late copy is stale for a module when a newer message from the same source came
    // before it (in this run's own log); duplicates are never errors.
    let run_log = run.log();
    let mut want = BTreeMap::new();
    for o in &copies {
        let (src, utime) = source(&o.channel, &o.data);
        let newer = run_log.iter().any(|e| {
            e.channel == o.channel
                && e.utime < REPLAY_AT_US
                && source(&e.channel, &e.data).0 == src
                && source(&e.channel, &e.data).1 > utime
        });
        if !newer {
            continue;
        }
        for (m, chans) in &modules {
            if chans.contains(&o.channel) {
                let c = stale_counter(m, &o.channel);
                *want.entry((m.clone(), c.to_string())).or_insert(0u64) += 1;
            }
        }
    }
    // Poses, statuses, setpoints, goal, path and formation state are periodic: all of them
    // were superseded.
    assert!(want.values().sum::<u64>() >= 20, "{want:?}");
    assert_eq!(nonzero(run.errors()), want);
}

#[test]
fn truncated_log_in_log_info_and_the_replay_backend() {
    let (bytes, tail) = fixture::truncated_log();
    let path = check_fixture("truncated.lcmlog", &bytes);
    let out = shoal(&["log", "info", "--json", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        info["events"],
        (2 * fixture::TRUNCATED_SAMPLES - 1) as u64,
        "{info:#}"
    );
    assert_eq!(info["truncated_tail_bytes"], tail);
    assert_eq!(info["skipped_bytes"], 0);
    let text = shoal(&["log", "info", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains(&format!("{tail} bytes of truncated tail")),
        "{text}"
    );
    // The replay backend plays the whole samples and reports the cut-off one.
    let replay = driver::replay::ReplayBackend::open(&path, 0).unwrap();
    let s = replay.stats();
    assert_eq!(s.imu_samples, (fixture::TRUNCATED_SAMPLES - 1) as u64);
    assert_eq!(s.truncated_tail_bytes, tail);
    assert_eq!(s.corrupt_events, 0);
    // `--inject` refuses a damaged log instead of injecting part of it.
    let scenario = scenario();
    let out_dir = tempfile::tempdir().unwrap();
    let out = shoal(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out_dir.path().to_str().unwrap(),
        "--inject",
        path.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--inject") && err.contains(&format!("{tail} bytes of a cut-off event")),
        "{err}"
    );
}

#[test]
fn impossible_scenarios_are_refused_with_the_key() {
    for (file, key, what) in [
        (
            "goal-outside-map.toml",
            "goal.position_m",
            "is outside the map",
        ),
        (
            "start-in-obstacle.toml",
            "robots[1].start_m",
            "is inside obstacle 1",
        ),
    ] {
        let p = fixtures().join(file);
        let out_dir = tempfile::tempdir().unwrap();
        let out = shoal(&[
            "run",
            p.to_str().unwrap(),
            "--out",
            out_dir.path().to_str().unwrap(),
        ]);
        assert!(!out.status.success(), "{file} was run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(file) && err.contains(key) && err.contains(what),
            "{file}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            !out_dir.path().join("run.lcmlog").exists(),
            "{file}: a run started"
        );
    }
}
