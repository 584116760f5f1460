//! Single packets stamped in the future on every channel a module subscribes to (issue 17):
//! utime 2^62, +5 min and +30 s. Before `bus::stamp`, one such packet became the stream's
//! high-water mark and every later real message looked "out of order" (a frozen robot, a
//! planner or formation treating all traffic as stale). Now each is one counted rejection
//! and the mission still succeeds.

use std::collections::BTreeMap;

use lcm_types::channels::{CLOCK, OBSTACLES, POSE, SETPOINT};

use super::{all_channels, baseline, fixture, nonzero, run_mission};

/// (when injected, how far ahead of that time the copy is stamped), µs. `None`: 2^62.
const ATTACKS: [(i64, Option<i64>); 3] = [
    (60_000_000, None),
    (70_000_000, Some(300_000_000)),
    (80_000_000, Some(30_000_000)),
];

/// The counter a far-future message on `channel` raises in `module`.
fn ahead_counter(module: &str, channel: &str) -> &'static str {
    if !module.starts_with("robot-") {
        return "bad_utimes";
    }
    if channel.starts_with(SETPOINT.prefix()) {
        "setpoint_rejected_ahead_of_clock"
    } else if channel.starts_with(POSE.prefix()) {
        "pose_bad_utimes"
    } else if channel == OBSTACLES.name() {
        "obstacle_list_bad_utimes"
    } else if channel == CLOCK.name() {
        "clock_jumps"
    } else {
        "formation_bad_utimes"
    }
}

/// `data` with its `utime` (the first field of every shoal message, after the 8-byte
/// fingerprint) replaced.
fn restamped(data: &[u8], utime: i64) -> Vec<u8> {
    let mut out = data.to_vec();
    out[8..16].copy_from_slice(&utime.to_be_bytes());
    out
}

#[test]
fn one_future_stamped_packet_per_channel_is_one_counted_rejection() {
    let base = baseline();
    let modules = base.modules();
    let log = base.log();
    let channels = all_channels(&modules);
    assert!(channels.len() >= 16, "{channels:?}");
    let mut events = Vec::new();
    let mut want = BTreeMap::new();
    for (at_us, ahead_us) in ATTACKS {
        let stamp = ahead_us.map_or(1i64 << 62, |a| at_us + a);
        for c in &channels {
            let orig = log
                .iter()
                .rfind(|e| &e.channel == c && e.utime <= at_us)
                .unwrap_or_else(|| panic!("no {c} message before {at_us} µs"));
            events.push((at_us, c.clone(), restamped(&orig.data, stamp)));
            for (m, chans) in &modules {
                if chans.contains(c) {
                    let k = (m.clone(), ahead_counter(m, c).to_string());
                    *want.entry(k).or_insert(0u64) += 1;
                }
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("future.lcmlog");
    std::fs::write(&path, fixture::lcmlog_bytes(&events)).unwrap();

    let run = run_mission(Some(&path));
    run.assert_success("run with future-stamped packets");
    assert_eq!(run.counters["injected"], events.len() as u64);
    assert_eq!(nonzero(run.errors()), nonzero(want));
    // The run ended on its own time: no module's clock was carried off.
    let duration_s = run.summary["mission_time_s"].as_f64().unwrap();
    let clean_s = base.summary["mission_time_s"].as_f64().unwrap();
    assert!(
        (duration_s - clean_s).abs() < 5.0,
        "{duration_s} s vs {clean_s} s"
    );
}
