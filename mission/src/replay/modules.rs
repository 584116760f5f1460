//! Replay testing (`shoal replay`): a module rebuilt from a run log's scenario, fed the
//! recorded messages it subscribes to, must publish exactly what the log says it published.
//!
//! - [`read_log`]: the whole log, or a clear error if it is damaged (cut off, garbage inside);
//! - [`run_source`]: the scenario and seed, from `SHOAL_RUN` or `--scenario` / `--seed`;
//! - [`owners`]: which module published each recorded event (the attribution rule below);
//! - [`replay_module`]: the comparison, first difference or "identical".
//!
//! ## Who published what
//! `SHOAL_PATH` and `SHOAL_OBSTACLES` are the planner's, `SHOAL_FORMATION` the formation
//! node's. `SHOAL_SETPOINT_<id>` has two publishers: the planner commands the line leader, the
//! formation node every other robot (and every robot while the leader is virtual, `-1`). Both
//! take the leader from `SHOAL_FORMATION`: the formation node publishes its state and then
//! its setpoints in one outbox, and the planner's outputs are logged before the formation
//! state that follows the one it last read (the runner delivers, then runs the planner before
//! the formation node). So a recorded `SHOAL_SETPOINT_<id>` is the **formation node's if the
//! last decodable `SHOAL_FORMATION` before it names another leader, else the planner's**
//! (including every setpoint before the first formation state, when only the planner may
//! command). The rule looks at the log only, never at the replay, and gives every setpoint to
//! exactly one module: a setpoint that one replay does not reproduce, or that it produces
//! without the log having it for that module, is reported, so a misattribution can only show
//! up as a difference, never hide one.

use std::collections::BTreeSet;
use std::path::Path;

use crate::Context;
use bus::eventlog::{LogEvent, LogReader};
use bus::node::{Node, Outbox};
use bus::ChannelMatcher;
use formation::node::FormationNode;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, RunInfo, SimClock};
use lcm_types::Message;
use planner::node::PlannerNode;

use crate::run::run_info::{self, RUN_CHANNEL};
use crate::scenario::setup;
use crate::scenario::Scenario;

/// Printed with every difference: fixtures follow the modules' behaviour.
pub const REGEN_HINT: &str = "if planner, formation or sim behaviour changed on purpose, \
regenerate the recorded fixtures with scripts/regen-fixtures.sh and review the change";

/// A module that can be replayed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Module {
    /// The planner node (`planner::node::PlannerNode`).
    Planner,
    /// The formation node (`formation::node::FormationNode`).
    Formation,
}

impl Module {
    /// The module's name, as on the command line (`--module planner`).
    pub fn name(self) -> &'static str {
        match self {
            Module::Planner => "planner",
            Module::Formation => "formation",
        }
    }
}

/// Reads a whole log; a damaged one (cut-off tail, garbage between events) is an error that
/// says what was found, since a comparison of part of a run proves nothing.
pub fn read_log(path: &Path) -> crate::Result<Vec<LogEvent>> {
    let (events, stats) =
        LogReader::read_all(path).with_context(|| format!("reading {}", path.display()))?;
    if !stats.is_clean() {
        let mut what = Vec::new();
        if stats.truncated_tail_bytes > 0 {
            what.push(format!(
                "the last event is cut off ({} bytes of it at the end: truncated file?)",
                stats.truncated_tail_bytes
            ));
        }
        if stats.skipped_bytes > 0 {
            what.push(format!(
                "{} bytes of garbage between events ({} resyncs)",
                stats.skipped_bytes, stats.resyncs
            ));
        }
        fail!(
            Log,
            "{} is damaged: {}; {} whole events read. Replay compares whole run logs only",
            path.display(),
            what.join(", "),
            stats.events
        );
    }
    if events.is_empty() {
        fail!(Log, "{} holds no events", path.display());
    }
    Ok(events)
}

/// What a run was made from.
#[derive(Debug, Clone)]
pub struct RunSource {
    /// The scenario: `--scenario` if given, else the one `SHOAL_RUN` carries.
    pub scenario: Scenario,
    /// The run's seed: `--seed`, else `SHOAL_RUN`'s, else `SHOAL_CLOCK`'s, else the
    /// scenario's.
    pub seed: u64,
    /// Where the scenario came from (for messages).
    pub origin: String,
    /// Whether the log has a `SHOAL_RUN` message.
    pub has_run_info: bool,
}

/// The scenario and seed of a log: `--scenario` / `--seed` if given, else the log's
/// `SHOAL_RUN` (the seed also from `SHOAL_CLOCK` of logs without one).
pub fn run_source(
    events: &[LogEvent],
    scenario_file: Option<&Path>,
    seed: Option<u64>,
) -> crate::Result<RunSource> {
    let runs: Vec<usize> = events
        .iter()
        .enumerate()
        .filter(|(_, e)| e.channel == RUN_CHANNEL)
        .map(|(i, _)| i)
        .collect();
    let info = match runs.as_slice() {
        [] => None,
        [0] => Some(
            RunInfo::decode(&events[0].data)
                .with_context(|| format!("{RUN_CHANNEL} (event 0) does not decode"))?,
        ),
        [i] => fail!(
            Log,
            "{RUN_CHANNEL} is event {i}, not the first: not a log of one `shoal run`"
        ),
        more => fail!(
            Log,
            "{} {RUN_CHANNEL} messages (events {:?}): not a log of one `shoal run`",
            more.len(),
            more
        ),
    };
    let (scenario, origin) = match (scenario_file, &info) {
        (Some(f), _) => (Scenario::from_file(f)?, f.display().to_string()),
        (None, Some(i)) => (
            run_info::scenario_of(i)?,
            format!("{RUN_CHANNEL} of the log"),
        ),
        (None, None) => fail!(
            Log,
            "the log has no {RUN_CHANNEL} message (written before runs logged it, or not by \
             `shoal run`): give the scenario with --scenario FILE.toml"
        ),
    };
    let clock_seed = || {
        events
            .iter()
            .find(|e| lcm_types::channels::CLOCK.is(&e.channel))
            .and_then(|e| SimClock::decode(&e.data).ok())
            .map(|c| c.seed as u64)
    };
    let seed = seed
        .or_else(|| info.as_ref().map(run_info::seed_of))
        .or_else(clock_seed)
        .unwrap_or(scenario.seed);
    Ok(RunSource {
        scenario,
        seed,
        origin,
        has_run_info: info.is_some(),
    })
}

/// Robot id of a `SHOAL_SETPOINT_<id>` channel.
fn setpoint_id(channel: &str) -> Option<i32> {
    lcm_types::channels::SETPOINT.robot_id(channel)
}

/// The module that published each event (see the module docs), `None` for everything else.
pub fn owners(events: &[LogEvent]) -> Vec<Option<Module>> {
    let mut leader: Option<i32> = None;
    events
        .iter()
        .map(|e| {
            let c = e.channel.as_str();
            if channels::PATH.is(c) || channels::OBSTACLES.is(c) {
                Some(Module::Planner)
            } else if channels::FORMATION.is(c) {
                if let Ok(f) = FormationState::decode(&e.data) {
                    leader = Some(f.leader_id);
                }
                Some(Module::Formation)
            } else if let Some(id) = setpoint_id(c) {
                match leader {
                    Some(l) if l != id => Some(Module::Formation),
                    _ => Some(Module::Planner),
                }
            } else {
                None
            }
        })
        .collect()
}

/// A message the replayed module published.
#[derive(Debug, Clone)]
pub struct Replayed {
    /// Channel it was published on.
    pub channel: String,
    /// The encoded message.
    pub data: Vec<u8>,
    /// Index of the recorded input whose handling produced it.
    pub trigger: usize,
}

/// The first place where replay and log disagree.
#[derive(Debug, Clone)]
pub struct Difference {
    /// The module replayed.
    pub module: Module,
    /// What is wrong, in words.
    pub what: String,
    /// The recorded output compared (index into the log), if there is one.
    pub recorded: Option<usize>,
    /// The replayed output compared, if there is one.
    pub replayed: Option<Replayed>,
    /// Position among the module's outputs (0-based).
    pub output_index: usize,
    /// How many outputs the log gives the module ([`owners`]).
    pub recorded_outputs: usize,
}

/// What agreed.
#[derive(Debug, Clone, Default)]
pub struct Agreement {
    /// Outputs compared.
    pub messages: usize,
    /// Their channels.
    pub channels: BTreeSet<String>,
    /// Recorded messages fed to the module.
    pub inputs: usize,
    /// Why nothing was compared, if so.
    pub note: Option<String>,
}

/// Result of a module replay.
#[derive(Debug, Clone)]
pub enum Verdict {
    /// The replay published exactly the module's recorded outputs (none at all when the
    /// scenario has no such node: see [`Agreement::note`]).
    Identical(Agreement),
    /// It did not: the first disagreement.
    Different(Box<Difference>),
}

fn build(module: Module, s: &Scenario) -> crate::Result<Option<Box<dyn Node>>> {
    Ok(match module {
        Module::Planner => Some(Box::new(
            PlannerNode::new(setup::planner_config(s)).context("building the planner node")?,
        )),
        Module::Formation => match setup::formation_config(s) {
            Some(f) => Some(Box::new(
                FormationNode::new(f).context("building the formation node")?,
            )),
            None => None,
        },
    })
}

/// Replays `module` of the run `source` against the recorded `events`.
///
/// Every recorded event the module subscribes to is handed to a fresh module in log order
/// (nodes take time from the messages' utimes). Its outputs, in order, must equal the
/// recorded events [`owners`] gives it: same channel and bytes, logged after the input that
/// produced them and in the same sim step (the lockstep runner delivers a node's outbox in
/// the step that filled it).
pub fn replay_module(
    module: Module,
    source: &RunSource,
    events: &[LogEvent],
) -> crate::Result<Verdict> {
    let expected: Vec<usize> = owners(events)
        .iter()
        .enumerate()
        .filter(|(_, o)| **o == Some(module))
        .map(|(i, _)| i)
        .collect();
    let mut agreement = Agreement::default();
    let Some(mut node) = build(module, &source.scenario)? else {
        if let Some(&first) = expected.first() {
            return Ok(Verdict::Different(Box::new(Difference {
                module,
                what: format!(
                    "the scenario has no {} node, but the log holds its messages",
                    module.name()
                ),
                recorded: Some(first),
                replayed: None,
                output_index: 0,
                recorded_outputs: expected.len(),
            })));
        }
        agreement.note = Some(format!(
            "the scenario has no {} node and the log holds none of its messages",
            module.name()
        ));
        return Ok(Verdict::Identical(agreement));
    };
    let matcher = ChannelMatcher::new(&node.subscriptions())
        .with_context(|| format!("subscriptions of the {} node", module.name()))?;
    let differ = |what: String, recorded, replayed, k| {
        Verdict::Different(Box::new(Difference {
            module,
            what,
            recorded,
            replayed,
            output_index: k,
            recorded_outputs: expected.len(),
        }))
    };
    let mut out = Outbox::new();
    let mut k = 0;
    for (i, ev) in events.iter().enumerate() {
        if !matcher.matches(&ev.channel) {
            continue;
        }
        agreement.inputs += 1;
        node.on_message(&ev.channel, &ev.data, &mut out);
        for (channel, data) in out.drain() {
            let rep = Replayed {
                channel,
                data,
                trigger: i,
            };
            let Some(&j) = expected.get(k) else {
                let what = format!(
                    "the replay publishes more: the log holds {} {} messages",
                    expected.len(),
                    module.name()
                );
                return Ok(differ(what, None, Some(rep), k));
            };
            let rec = &events[j];
            let what = if rec.channel != rep.channel {
                Some("different channel".to_string())
            } else if rec.data != rep.data {
                Some("different content".to_string())
            } else if j <= i {
                Some(format!(
                    "logged before the input that produces it in the replay (event {i})"
                ))
            } else if rec.utime != ev.utime {
                Some(format!(
                    "logged at utime {}, but its input (event {i}) at {}: not the same sim step",
                    rec.utime, ev.utime
                ))
            } else {
                None
            };
            if let Some(what) = what {
                return Ok(differ(what, Some(j), Some(rep), k));
            }
            agreement.messages += 1;
            agreement.channels.insert(rep.channel);
            k += 1;
        }
    }
    if let Some(&j) = expected.get(k) {
        let what = format!(
            "the replay publishes only {k} of the log's {} {} messages",
            expected.len(),
            module.name()
        );
        return Ok(differ(what, Some(j), None, k));
    }
    Ok(Verdict::Identical(agreement))
}

/// Where the recorded log came from, for messages.
pub fn describe(path: &Path, source: &RunSource) -> String {
    format!(
        "{} ({} seed {}, scenario from {})",
        path.display(),
        source.scenario.name,
        source.seed,
        source.origin
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::shoal::Setpoint;

    fn ev(channel: &str, data: Vec<u8>) -> LogEvent {
        LogEvent {
            eventnum: 0,
            utime: 0,
            channel: channel.into(),
            data,
        }
    }

    fn formation(leader_id: i32) -> LogEvent {
        let f = FormationState {
            leader_id,
            ..FormationState::default()
        };
        ev(channels::FORMATION.name(), f.encode().unwrap())
    }

    fn setpoint(id: i32) -> LogEvent {
        let s = Setpoint {
            robot_id: id,
            ..Setpoint::default()
        };
        ev(&channels::SETPOINT.name(id), s.encode().unwrap())
    }

    #[test]
    fn setpoints_follow_the_last_formation_leader() {
        use Module::{Formation as F, Planner as P};
        let log = vec![
            setpoint(0),
            ev(channels::PATH.name(), vec![]),
            formation(-1),
            setpoint(0),
            setpoint(1),
            formation(0),
            setpoint(0),
            setpoint(1),
            ev(channels::FORMATION.name(), b"garbage".to_vec()),
            setpoint(0),
            formation(1),
            setpoint(0),
            setpoint(1),
            ev(&channels::POSE.name(0), vec![]),
            ev(&format!("{}x", channels::SETPOINT.prefix()), vec![]),
        ];
        let o = owners(&log);
        let want = [
            Some(P),
            Some(P),
            Some(F),
            Some(F),
            Some(F),
            Some(F),
            Some(P),
            Some(F),
            Some(F),
            Some(P),
            Some(F),
            Some(F),
            Some(P),
            None,
            None,
        ];
        assert_eq!(o, want);
    }

    #[test]
    fn setpoint_ids() {
        let prefix = channels::SETPOINT.prefix();
        assert_eq!(setpoint_id(&channels::SETPOINT.name(12)), Some(12));
        assert_eq!(setpoint_id(prefix), None);
        assert_eq!(setpoint_id(&format!("{prefix}+1")), None);
        assert_eq!(
            setpoint_id(&format!("{}S", prefix.trim_end_matches('_'))),
            None
        );
    }

    #[test]
    fn a_log_without_run_info_needs_a_scenario() {
        let log = vec![ev(
            channels::CLOCK.name(),
            SimClock::default().encode().unwrap(),
        )];
        let e = run_source(&log, None, None).unwrap_err().to_string();
        assert!(e.contains("--scenario"), "{e}");
        let twice = vec![ev(RUN_CHANNEL, vec![]), ev(RUN_CHANNEL, vec![])];
        let e = run_source(&twice, None, None).unwrap_err().to_string();
        assert!(e.contains("2 SHOAL_RUN messages"), "{e}");
        let bad = vec![ev(RUN_CHANNEL, b"nope".to_vec())];
        let e = run_source(&bad, None, None).unwrap_err().report();
        assert!(e.contains("does not decode"), "{e}");
    }

    /// The first 4 s of the tank, recorded.
    fn short_tank_run() -> (RunSource, Vec<LogEvent>) {
        let text = include_str!("../../../scenarios/tank.toml")
            .replace("duration_s = 120.0", "duration_s = 4.0");
        let scenario = Scenario::from_toml_str("tank.toml", &text).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut opts = crate::run::runner::RunOptions::new(dir.path());
        opts.plot = false;
        let out = crate::run::runner::run(&scenario, &opts).unwrap();
        let events = read_log(&out.log_path).unwrap();
        let source = run_source(&events, None, None).unwrap();
        assert_eq!(source.scenario, scenario.for_seed(scenario.seed));
        assert!(source.has_run_info);
        (source, events)
    }

    fn what(v: Verdict) -> (String, Option<usize>) {
        match v {
            Verdict::Identical(a) => panic!("identical: {a:?}"),
            Verdict::Different(d) => (d.what, d.recorded),
        }
    }

    #[test]
    fn every_kind_of_difference_is_caught() {
        let (source, events) = short_tank_run();
        let replay = |evs: &[LogEvent]| replay_module(Module::Planner, &source, evs).unwrap();
        let Verdict::Identical(a) = replay(&events) else {
            panic!("the recorded run does not replay");
        };
        assert!(a.messages > 10 && a.channels.len() == 3, "{a:?}");
        let outputs: Vec<usize> = (0..events.len())
            .filter(|&i| owners(&events)[i] == Some(Module::Planner))
            .collect();
        let (first, last) = (outputs[0], outputs[outputs.len() - 1]);

        let mut e = events.clone();
        let n = e[first].data.len();
        e[first].data[n - 1] ^= 0x80;
        assert_eq!(what(replay(&e)), ("different content".into(), Some(first)));

        let mut e = events.clone();
        e[first].utime += 10_000;
        let (w, at) = what(replay(&e));
        assert!(
            w.contains("not the same sim step") && at == Some(first),
            "{w}"
        );

        // An output moved before every input (right after SHOAL_RUN).
        let mut e = events.clone();
        let out = e.remove(first);
        e.insert(1, out);
        let (w, at) = what(replay(&e));
        assert!(
            w.contains("logged before the input") && at == Some(1),
            "{w}"
        );

        let mut e = events.clone();
        e.remove(last);
        let (w, at) = what(replay(&e));
        assert!(
            w.contains("the replay publishes more") && at.is_none(),
            "{w}"
        );

        let mut e = events.clone();
        e.push(events[last].clone());
        let (w, at) = what(replay(&e));
        assert!(
            w.contains("publishes only") && at == Some(events.len()),
            "{w}"
        );

        // The tank has no formation node: nothing to compare, unless the log says otherwise.
        let f = replay_module(Module::Formation, &source, &events).unwrap();
        assert!(matches!(f, Verdict::Identical(a) if a.messages == 0 && a.note.is_some()));
        let mut e = events.clone();
        e.push(formation(0));
        let (w, _) = what(replay_module(Module::Formation, &source, &e).unwrap());
        assert!(w.contains("no formation node"), "{w}");
    }

    #[test]
    fn damaged_logs_are_refused_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.lcmlog");
        let mut w = bus::eventlog::LogWriter::create(&path).unwrap();
        for i in 0..3 {
            w.write_event(i, channels::GOAL.name(), &[1, 2, 3, 4])
                .unwrap();
        }
        w.finish().unwrap();
        assert_eq!(read_log(&path).unwrap().len(), 3);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 2]).unwrap();
        let e = read_log(&path).unwrap_err().to_string();
        assert!(e.contains("cut off") && e.contains("2 whole events"), "{e}");
        let mut garbage = bytes[..34].to_vec();
        garbage.extend_from_slice(b"xxxx");
        garbage.extend_from_slice(&bytes[34..]);
        std::fs::write(&path, &garbage).unwrap();
        let e = read_log(&path).unwrap_err().to_string();
        assert!(e.contains("4 bytes of garbage"), "{e}");
        std::fs::write(&path, b"").unwrap();
        assert!(read_log(&path)
            .unwrap_err()
            .to_string()
            .contains("no events"));
    }
}
