//! `shoal replay LOG --resim`: the whole mission run again from the log's scenario and seed
//! (into a temporary directory), its log compared with the recorded one event by event:
//! same utime, channel and bytes at every position, same number of events.
//!
//! A log without `SHOAL_RUN` (given `--scenario`) is compared with the re-run's events other
//! than `SHOAL_RUN`.
//!
//! `SHOAL_RUN` does not record traffic injected with `shoal run --inject FILE`: a re-run of
//! such a run needs the same file again (`shoal replay --resim --inject FILE`).

use std::collections::BTreeSet;

use crate::Context;
use bus::eventlog::LogEvent;
use lcm_types::dynamic::TypeRegistry;

use crate::replay::modules::{read_log, RunSource, REGEN_HINT};
use crate::replay::report::compare_lines;
use crate::run::run_info::RUN_CHANNEL;
use crate::run::runner::{self, RunOptions};

/// Result of a re-run.
#[derive(Debug, Clone, PartialEq)]
pub enum ResimVerdict {
    /// Every event equal.
    Identical {
        /// Events compared (the recorded log's length).
        events: usize,
        /// Distinct channels among them.
        channels: usize,
    },
    /// The first position where the logs differ (an event may be missing on one side).
    Different {
        /// Position of the first differing event in both logs (0-based).
        index: usize,
        /// The recorded event there; `None` past the recorded log's end.
        recorded: Option<LogEvent>,
        /// The re-run's event there; `None` past the re-run log's end.
        rerun: Option<LogEvent>,
        /// Events in the recorded log.
        recorded_events: usize,
        /// Events in the re-run log.
        rerun_events: usize,
    },
}

/// Compares two logs event by event (utime, channel, data; event numbers are positions).
pub fn compare_events(recorded: &[LogEvent], rerun: &[LogEvent]) -> ResimVerdict {
    let same = |a: &LogEvent, b: &LogEvent| {
        a.utime == b.utime && a.channel == b.channel && a.data == b.data
    };
    let n = recorded.len().max(rerun.len());
    for i in 0..n {
        let (a, b) = (recorded.get(i), rerun.get(i));
        if !matches!((a, b), (Some(a), Some(b)) if same(a, b)) {
            return ResimVerdict::Different {
                index: i,
                recorded: a.cloned(),
                rerun: b.cloned(),
                recorded_events: recorded.len(),
                rerun_events: rerun.len(),
            };
        }
    }
    let channels: BTreeSet<&str> = recorded.iter().map(|e| e.channel.as_str()).collect();
    ResimVerdict::Identical {
        events: recorded.len(),
        channels: channels.len(),
    }
}

/// Runs `source` again (with `inject` published into it, as `shoal run --inject` did) and
/// compares its log with `recorded`.
pub fn resim(
    source: &RunSource,
    recorded: &[LogEvent],
    inject: Vec<LogEvent>,
    auth: Option<bus::auth::AuthKey>,
) -> crate::Result<ResimVerdict> {
    let tmp = tempfile::Builder::new()
        .prefix("shoal-resim-")
        .tempdir()
        .context("creating a temporary run directory")?;
    let mut opts = RunOptions::new(tmp.path().join("run"));
    opts.seed = Some(source.seed);
    opts.plot = false;
    opts.inject = inject;
    opts.auth = auth;
    let out = runner::run(&source.scenario, &opts).context("re-running the mission")?;
    let mut rerun = read_log(&out.log_path).context("reading the re-run's log")?;
    if !source.has_run_info {
        rerun.retain(|e| e.channel != RUN_CHANNEL);
    }
    Ok(compare_events(recorded, &rerun))
}

fn describe(e: &LogEvent) -> String {
    format!(
        "eventnum {}, utime {:.6} s, {}",
        e.eventnum,
        e.utime as f64 * 1e-6,
        e.channel
    )
}

/// The report of a re-run's first difference.
pub fn render_difference(reg: &TypeRegistry, v: &ResimVerdict) -> String {
    let ResimVerdict::Different {
        index,
        recorded,
        rerun,
        recorded_events,
        rerun_events,
    } = v
    else {
        return String::new();
    };
    let mut out = format!("different: event {index} of the re-run differs from the recorded log\n");
    for (name, e) in [("recorded", recorded), ("re-run", rerun)] {
        let text = e
            .as_ref()
            .map_or_else(|| "(the log ends before this event)".into(), describe);
        out.push_str(&format!("  {:<9} {text}\n", format!("{name}:")));
    }
    if recorded_events != rerun_events {
        out.push_str(&format!(
            "  events:   recorded {recorded_events}, re-run {rerun_events}\n"
        ));
    }
    if let (Some(a), Some(b)) = (recorded, rerun) {
        if a.utime != b.utime {
            out.push_str(&format!(
                "  utime:    recorded {}, re-run {}\n",
                a.utime, b.utime
            ));
        }
        if a.channel != b.channel {
            out.push_str(&format!(
                "  channel:  recorded {}, re-run {}\n",
                a.channel, b.channel
            ));
        }
    }
    for l in compare_lines(
        reg,
        "recorded",
        recorded.as_ref().map(|e| e.data.as_slice()),
        "re-run",
        rerun.as_ref().map(|e| e.data.as_slice()),
    ) {
        out.push_str("  ");
        out.push_str(&l);
        out.push('\n');
    }
    out.push_str(&format!("  ({REGEN_HINT})\n"));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(utime: i64, channel: &str, data: &[u8]) -> LogEvent {
        LogEvent {
            eventnum: 0,
            utime,
            channel: channel.into(),
            data: data.to_vec(),
        }
    }

    #[test]
    fn the_first_differing_position_is_reported() {
        let a = vec![ev(0, "A", b"1"), ev(0, "B", b"2"), ev(10, "A", b"3")];
        assert_eq!(
            compare_events(&a, &a),
            ResimVerdict::Identical {
                events: 3,
                channels: 2
            }
        );
        for (i, b) in [
            vec![ev(0, "A", b"1"), ev(0, "B", b"x"), ev(10, "A", b"3")],
            vec![ev(0, "A", b"1"), ev(1, "B", b"2"), ev(10, "A", b"3")],
            vec![ev(0, "A", b"1"), ev(0, "C", b"2"), ev(10, "A", b"3")],
        ]
        .iter()
        .enumerate()
        {
            let ResimVerdict::Different { index, .. } = compare_events(&a, b) else {
                panic!("case {i} compared equal");
            };
            assert_eq!(index, 1, "case {i}");
        }
        let short = &a[..2];
        let v = compare_events(&a, short);
        assert!(
            matches!(
                &v,
                ResimVerdict::Different {
                    index: 2,
                    rerun: None,
                    rerun_events: 2,
                    ..
                }
            ),
            "{v:?}"
        );
        let text = render_difference(&TypeRegistry::shoal(), &v);
        assert!(text.contains("the log ends before this event"), "{text}");
        assert!(text.contains("recorded 3, re-run 2"), "{text}");
    }
}
