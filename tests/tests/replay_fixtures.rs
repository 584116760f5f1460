//! Replay regression tests: the recorded runs in `tests/fixtures/replay/` must be reproduced
//! exactly by `shoal replay --module planner`, `--module formation` and `--resim`; a flipped
//! byte in one module's output is found, named and blamed on the right module; damaged logs
//! and logs without `SHOAL_RUN` get clear errors.
//!
//! The fixtures follow the modules' behaviour: when planner, formation, driver or sim behaviour
//! changes on purpose, regenerate them with `scripts/regen-fixtures.sh` (and review the diff).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::{Path, PathBuf};
use std::process::Command;

use bus::eventlog::{LogEvent, LogReader, LogWriter, EVENT_HEADER_LEN};
use lcm_types::channels;
use lcm_types::shoal::FormationState;
use lcm_types::Message;
use shoal_tests::shoal_bin::shoal_bin;

const REGEN: &str = "the recorded fixture no longer matches: if planner, formation, driver or \
sim behaviour changed on purpose, regenerate it with scripts/regen-fixtures.sh and review the \
change (tests/README.md)";

const FIXTURES: [&str; 2] = ["tank-short", "three-robots-segment"];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/replay")
        .join(format!("{name}.lcmlog"))
}

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn replay(log: &Path, args: &[&str]) -> Outcome {
    let out = Command::new(shoal_bin())
        .arg("replay")
        .arg(log)
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .expect("running shoal replay");
    Outcome {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `(messages, channels)` of an "identical: N messages on K channels" line.
fn identical(o: &Outcome, what: &str) -> (usize, usize) {
    assert_eq!(
        o.code,
        Some(0),
        "{what}: {REGEN}\nstdout:\n{}\nstderr:\n{}",
        o.stdout,
        o.stderr
    );
    let words: Vec<&str> = o.stdout.split_whitespace().collect();
    assert_eq!(words.first(), Some(&"identical:"), "{what}: {}", o.stdout);
    let n = words.get(1).and_then(|w| w.parse().ok()).expect("count");
    let k = words.get(4).and_then(|w| w.parse().ok()).expect("channels");
    (n, k)
}

fn events(path: &Path) -> Vec<LogEvent> {
    let (events, stats) = LogReader::read_all(path).unwrap();
    assert!(stats.is_clean(), "{} is damaged: {stats:?}", path.display());
    events
}

/// File offset of the data of event `index` (the fixtures are clean: events back to back).
/// `shoal run SCENARIO --out OUT --no-plot` plus `extra`; panics with its stderr on failure.
fn shoal_run(scenario: &Path, out: &Path, extra: &[&std::ffi::OsStr]) {
    let run = Command::new(shoal_bin())
        .arg("run")
        .arg(scenario)
        .args(extra)
        .arg("--out")
        .arg(out)
        .arg("--no-plot")
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// `evs` written to `path` as lcm-logger records a keyed bus: every event carries its
/// sender's trailer, signed with `key`.
fn write_signed(evs: &[LogEvent], key: &[u8], path: &Path) {
    let mut signer = bus::auth::Signer::new(bus::auth::AuthKey::from_bytes(key).unwrap(), 4);
    let mut w = LogWriter::create(path).unwrap();
    for (k, e) in evs.iter().enumerate() {
        let t = u64::try_from(k).unwrap() + 1;
        w.write_event(e.utime, &e.channel, &signer.sign(&e.channel, &e.data, t))
            .unwrap();
    }
}

fn data_offset(events: &[LogEvent], index: usize) -> usize {
    let before: usize = events[..index].iter().map(LogEvent::encoded_len).sum();
    before + EVENT_HEADER_LEN + events[index].channel.len()
}

/// A copy of `src` with one byte of event `index`'s data flipped.
fn with_flipped_byte(src: &Path, index: usize, byte: usize, dir: &Path) -> PathBuf {
    let evs = events(src);
    let mut bytes = std::fs::read(src).unwrap();
    assert!(byte < evs[index].data.len());
    bytes[data_offset(&evs, index) + byte] ^= 0x01;
    let out = dir.join("flipped.lcmlog");
    std::fs::write(&out, bytes).unwrap();
    // The flip changed that event's data and nothing else.
    let after = events(&out);
    assert_eq!(after.len(), evs.len());
    let changed: Vec<usize> = (0..evs.len()).filter(|&i| after[i] != evs[i]).collect();
    assert_eq!(changed, vec![index]);
    out
}

#[test]
fn every_fixture_replays_identically() {
    for name in FIXTURES {
        let log = fixture(name);
        let (p, pk) = identical(&replay(&log, &["--module", "planner"]), name);
        assert!(
            p > 50 && pk >= 3,
            "{name}: planner compared {p} messages on {pk} channels"
        );
        let (f, fk) = identical(&replay(&log, &["--module", "formation"]), name);
        let (n, _) = identical(&replay(&log, &["--resim"]), name);
        assert_eq!(n, events(&log).len(), "{name}: every event compared");
        if name == "tank-short" {
            assert_eq!((f, fk), (0, 0), "no formation node in the tank");
        } else {
            // SHOAL_FORMATION and the three robots' setpoints.
            assert!(
                f > 100 && fk == 4,
                "{name}: formation {f} messages on {fk} channels"
            );
        }
    }
}

#[test]
fn the_three_robot_fixture_holds_the_line_switch_and_the_leader_change() {
    let evs = events(&fixture("three-robots-segment"));
    assert_eq!(evs[0].channel, channels::RUN.name(), "run info comes first");
    let states: Vec<FormationState> = evs
        .iter()
        .filter(|e| e.channel == channels::FORMATION.name())
        .map(|e| FormationState::decode(&e.data).unwrap())
        .collect();
    assert!(states.iter().any(|s| s.mode == FormationState::MODE_V));
    let line_leaders: Vec<i32> = states
        .iter()
        .filter(|s| s.mode == FormationState::MODE_LINE)
        .map(|s| s.leader_id)
        .collect();
    assert_eq!(line_leaders.first(), Some(&0), "robot 0 leads the line");
    assert!(
        line_leaders.iter().any(|&l| l > 0),
        "the leader fault hands the line to another robot"
    );
    assert!(states.iter().any(|s| s.fault_flags.iter().any(|&f| f != 0)));
}

/// Index of the first event on `channel` after `after` matching `pred`.
fn find(evs: &[LogEvent], after: usize, channel: &str, pred: impl Fn(&LogEvent) -> bool) -> usize {
    (after..evs.len())
        .find(|&i| evs[i].channel == channel && pred(&evs[i]))
        .unwrap_or_else(|| panic!("no {channel} after event {after}"))
}

#[test]
fn a_flipped_byte_in_a_planner_output_is_found_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let src = fixture("three-robots-segment");
    let evs = events(&src);
    // The 5th path; byte 26 is inside cost_m (fingerprint 8, utime 8, robot 4, status 1,
    // plan_seq 4).
    let paths: Vec<usize> = (0..evs.len())
        .filter(|&i| evs[i].channel == channels::PATH.name())
        .collect();
    let index = paths[4];
    let log = with_flipped_byte(&src, index, 26, dir.path());
    let o = replay(&log, &["--module", "planner"]);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    assert!(
        o.stdout.starts_with("different: planner output "),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout
            .contains(&format!("is recorded event {index} (eventnum {index},")),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout
            .contains(&format!("{}): different content", channels::PATH.name())),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout.contains("field:    cost_m: recorded "),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout.contains("first difference at byte 26"),
        "{}",
        o.stdout
    );
    assert!(o.stdout.contains("regen-fixtures.sh"), "{}", o.stdout);
    // The re-run sees it too, at the same event.
    let o = replay(&log, &["--resim"]);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    assert!(
        o.stdout.starts_with(&format!("different: event {index} ")),
        "{}",
        o.stdout
    );
}

#[test]
fn setpoints_are_blamed_on_the_module_that_owns_them() {
    let dir = tempfile::tempdir().unwrap();
    let src = fixture("three-robots-segment");
    let evs = events(&src);
    // The line's new leader after the fault: the planner commands it, the formation node the
    // others.
    let change = find(&evs, 0, channels::FORMATION.name(), |e| {
        let s = FormationState::decode(&e.data).unwrap();
        s.mode == FormationState::MODE_LINE && s.leader_id > 0
    });
    let leader = FormationState::decode(&evs[change].data).unwrap().leader_id;
    let cases = [
        (channels::SETPOINT.name(leader), "planner", "formation"),
        (channels::SETPOINT.name(0), "formation", "planner"),
    ];
    for (channel, owner, other) in cases {
        // Two more formation states on, so the planner has seen the change.
        let later = find(&evs, change + 1, channels::FORMATION.name(), |_| true);
        let later = find(&evs, later + 1, channels::FORMATION.name(), |_| true);
        let index = find(&evs, later, &channel, |_| true);
        // Byte 22: inside position_in_world_m[0] (fingerprint 8, utime 8, robot 4, mode 1).
        let log = with_flipped_byte(&src, index, 22, dir.path());
        let o = replay(&log, &["--module", owner]);
        assert_eq!(o.code, Some(1), "{channel}: {}\n{}", o.stdout, o.stderr);
        assert!(
            o.stdout.contains(&format!("is recorded event {index} ")),
            "{channel}: {}",
            o.stdout
        );
        assert!(
            o.stdout.contains("field:    position_in_world_m[0]"),
            "{}",
            o.stdout
        );
        // The other module neither reads setpoints nor owns this one.
        identical(&replay(&log, &["--module", other]), &channel);
    }
}

#[test]
fn damaged_logs_get_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(fixture("tank-short")).unwrap();
    let cut = dir.path().join("cut.lcmlog");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    for args in [&["--module", "planner"][..], &["--resim"][..]] {
        let o = replay(&cut, args);
        assert_eq!(o.code, Some(2), "{}\n{}", o.stdout, o.stderr);
        assert!(
            o.stderr.contains("is damaged: the last event is cut off"),
            "{}",
            o.stderr
        );
        assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    }
    let missing = replay(&dir.path().join("nope.lcmlog"), &["--resim"]);
    assert_eq!(missing.code, Some(2), "{}", missing.stderr);
    assert!(missing.stderr.contains("nope.lcmlog"), "{}", missing.stderr);
}

#[test]
fn a_log_without_run_info_needs_the_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let evs = events(&fixture("tank-short"));
    let old = dir.path().join("old.lcmlog");
    let mut w = LogWriter::create(&old).unwrap();
    for e in evs.iter().filter(|e| e.channel != channels::RUN.name()) {
        w.write_event(e.utime, &e.channel, &e.data).unwrap();
    }
    w.finish().unwrap();
    let o = replay(&old, &["--module", "planner"]);
    assert_eq!(o.code, Some(2), "{}\n{}", o.stdout, o.stderr);
    assert!(o.stderr.contains("--scenario FILE.toml"), "{}", o.stderr);
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/replay/tank-short.toml");
    let scenario = scenario.to_str().unwrap();
    identical(
        &replay(&old, &["--module", "planner", "--scenario", scenario]),
        "old log, planner",
    );
    let (n, _) = identical(
        &replay(&old, &["--resim", "--scenario", scenario]),
        "old log",
    );
    assert_eq!(n, evs.len() - 1);
}

#[test]
fn a_run_with_injected_traffic_resims_with_the_same_injection() {
    let dir = tempfile::tempdir().unwrap();
    let inject = dir.path().join("inject.lcmlog");
    let mut w = LogWriter::create(&inject).unwrap();
    w.write_event(2_000_000, &channels::POSE.name(0), b"not a pose")
        .unwrap();
    w.write_event(3_000_000, channels::GOAL.name(), b"nor a goal")
        .unwrap();
    w.finish().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/replay/tank-short.toml");
    let run_dir = dir.path().join("run");
    shoal_run(
        &scenario,
        &run_dir,
        &["--inject".as_ref(), inject.as_os_str()],
    );
    let log = run_dir.join("run.lcmlog");
    let evs = events(&log);
    let injected = find(&evs, 0, &channels::POSE.name(0), |e| {
        e.data == b"not a pose"
    });
    // The planner reads the garbage, counts it and publishes the same as without it.
    identical(
        &replay(&log, &["--module", "planner"]),
        "injected run, planner",
    );
    let o = replay(&log, &["--resim"]);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    assert!(
        o.stdout
            .starts_with(&format!("different: event {injected} ")),
        "{}",
        o.stdout
    );
    let inject = inject.to_str().unwrap();
    let (n, _) = identical(
        &replay(&log, &["--resim", "--inject", inject]),
        "injected run, resim",
    );
    assert_eq!(n, evs.len());
}

#[test]
fn a_log_recorded_from_a_signed_bus_replays_with_and_without_the_key() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let team_key: &[u8] = b"the team key of this replay test, 0123";
    let signed = dir.path().join("signed.lcmlog");
    let evs = events(&fixture("tank-short"));
    write_signed(&evs, team_key, &signed);
    let key_file = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        p
    };
    let team = key_file("team.key", team_key);
    let other = key_file("other.key", b"somebody else's key, 0123456789");

    let plain = identical(
        &replay(&fixture("tank-short"), &["--module", "planner"]),
        "plain",
    );
    // Without the key: the trailers are set aside unchecked, and said so.
    let o = replay(&signed, &["--module", "planner"]);
    assert_eq!(identical(&o, "signed, no key"), plain);
    let note = format!("{} signed events: signatures removed unchecked", evs.len());
    assert!(o.stderr.contains(&note), "{}", o.stderr);
    // With the key: every event verified, none dropped.
    let o = replay(
        &signed,
        &["--module", "planner", "--auth-key", team.to_str().unwrap()],
    );
    assert_eq!(identical(&o, "signed, team key"), plain);
    assert!(o.stderr.contains("0 dropped"), "{}", o.stderr);
    // With another key nothing is vouched for: every event is dropped, and the log is refused.
    let o = replay(
        &signed,
        &["--module", "planner", "--auth-key", other.to_str().unwrap()],
    );
    assert_eq!(o.code, Some(2), "{}\n{}", o.stdout, o.stderr);
    assert!(
        o.stderr.contains(&format!("{} dropped", evs.len())),
        "{}",
        o.stderr
    );
}

#[test]
fn a_signed_log_is_verified_with_the_key_its_own_scenario_names() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let team_key: &[u8] = b"the key the scenario names, 0123456789";
    let key = dir.path().join("team.key");
    std::fs::write(&key, team_key).unwrap();
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    // The tank-short scenario with a team key: its SHOAL_RUN record names the key file.
    let mut toml = std::fs::read_to_string(fixture("tank-short").with_extension("toml")).unwrap();
    toml.push_str("\n[security]\nauth_key_file = \"team.key\"\n");
    let scenario = dir.path().join("keyed.toml");
    std::fs::write(&scenario, toml).unwrap();
    let run_dir = dir.path().join("run");
    shoal_run(&scenario, &run_dir, &[]);
    // As lcm-logger records the keyed bus: every event, SHOAL_RUN too, carries a trailer.
    let signed = dir.path().join("signed.lcmlog");
    let evs = events(&run_dir.join("run.lcmlog"));
    write_signed(&evs, team_key, &signed);
    // No --auth-key: the key comes from the scenario inside the signed SHOAL_RUN, and every
    // event is verified with it (it used to be removed unchecked: the record was unreadable).
    let o = replay(&signed, &["--module", "planner"]);
    identical(&o, "signed, scenario key");
    let note = format!(
        "{} signed events: verified with the key, 0 dropped",
        evs.len()
    );
    assert!(o.stderr.contains(&note), "{}", o.stderr);
}
