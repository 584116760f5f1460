//! The lockstep mission runner: one process, one bus, a fixed order per sim step.
//!
//! First, `SHOAL_RUN` ([`crate::run::run_info`]) is published once: the first message of the log.
//! Per step `k` (sim time `t`):
//! 1. the world steps (`World::step`);
//! 2. the runner publishes the simulator's messages in [`super::schedule`]'s order:
//!    `SHOAL_CLOCK`, any `SHOAL_COLLISION`, `SHOAL_TRUTH` (at its rate) and `SHOAL_GOAL` (from
//!    `goal.at_s`, then at 1 Hz);
//! 3. each robot driver steps at `t` (by id) and its outbox is published;
//! 4. rounds until the bus is quiet: collect everything delivered (memq: `Lcm::drain`) — each
//!    message is written to `run.lcmlog` at `t`, fed to the recorder and queued for every node
//!    whose regexes match it — then the planner, the formation node and the drivers (by id)
//!    handle their queues in that order, each outbox published right after its node.
//!
//! With [`RunOptions::inject`], the events of an `.lcmlog` are published into the bus at the
//! first step at or after their utime, before the runner's own step traffic, and delivered
//! and logged like everything else (deterministic bad-input tests). `counters.json` records
//! what every module counted and rejected ([`crate::measure::counters`]).
//!
//! Nothing here reads the wall clock except `--realtime` pacing (after a step) and the wall
//! time reported in the summary, so the same scenario and seed give a byte-identical log.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use bus::eventlog::{LogEvent, LogWriter};
use bus::node::{Node, Outbox};
use bus::ChannelMatcher;
use driver::node::{DriverNode, TimeSource};
use driver::RobotDriver;
use formation::node::FormationNode;
use hal::backend::{boxed, DynBackend};
use lcm_types::Message;
use planner::node::PlannerNode;
use sim_backend::{SharedWorld, SimRobot, World};

use crate::measure::analysis::Recorder;
use crate::measure::counters::{self, RunCounters};
use crate::measure::summary::{Summary, Timing};
use crate::run::run_info;
use crate::run::rundir::RunDir;
use crate::run::schedule::Schedule;
use crate::run::transport::Transport;
use crate::scenario::setup;
use crate::scenario::Scenario;
use crate::Context;

/// Rounds of delivery per step before the runner gives up (a message loop between nodes).
const MAX_ROUNDS: usize = 64;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Run directory (created; refused if it holds anything, see [`crate::run::rundir`]).
    pub out_dir: PathBuf,
    /// Replace a non-empty `out_dir` whole (written into a temporary sibling, renamed at the end).
    pub force: bool,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// `memq://` or `udpm://...?ttl=0`.
    pub lcm_url: String,
    /// Pace sim time to the wall clock.
    pub realtime: bool,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Write plot.svg / plot.png.
    pub plot: bool,
    /// Set to end the run early (Ctrl-C); the log and summary are still written.
    pub stop: Arc<AtomicBool>,
    /// Extra bus traffic: each event is published at the first step at or after its utime
    /// (events of equal utime in file order), before that step's own traffic.
    pub inject: Vec<LogEvent>,
    /// With a team key: injected events are external traffic and must be signed with it
    /// ([`bus::auth`]); unsigned, badly signed and replayed ones are dropped and counted in
    /// `counters.json` (`inject_rejected`). The modules' own traffic stays in-process; with a
    /// `udpm://` `lcm_url` the copy published on the bus is signed with it.
    pub auth: Option<bus::auth::AuthKey>,
}

impl RunOptions {
    /// Defaults: memq, no pacing, no progress bar, with plot.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            force: false,
            seed: None,
            lcm_url: "memq://".into(),
            realtime: false,
            progress: false,
            plot: true,
            stop: Arc::new(AtomicBool::new(false)),
            inject: Vec::new(),
            auth: None,
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The run's summary, as written to `summary.json` (with timing and planner counts).
    pub summary: Summary,
    /// The run directory, in its final place ([`RunOptions::out_dir`]).
    pub dir: PathBuf,
    /// `run.lcmlog` in [`Self::dir`].
    pub log_path: PathBuf,
    /// `summary.json` in [`Self::dir`].
    pub summary_path: PathBuf,
    /// `counters.json` (see [`crate::measure::counters`]).
    pub counters_path: PathBuf,
    /// `plot.svg`; `None` without [`RunOptions::plot`].
    pub plot_svg: Option<PathBuf>,
    /// `plot.png`; `None` without [`RunOptions::plot`], without the `png` feature, or when
    /// rasterising failed (a warning is logged).
    pub plot_png: Option<PathBuf>,
}

/// The default run directory: `runs/<name>-seed<N>`.
pub fn default_out_dir(s: &Scenario, seed: u64) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-seed{seed}", s.name))
}

struct Routed<N> {
    matcher: ChannelMatcher,
    queue: Vec<(String, Vec<u8>)>,
    node: N,
}

impl<N: Node> Routed<N> {
    fn new(node: N) -> crate::Result<Self> {
        Ok(Self {
            matcher: ChannelMatcher::new(&node.subscriptions())
                .with_context(|| format!("subscriptions of node {}", node.name()))?,
            queue: Vec::new(),
            node,
        })
    }

    fn offer(&mut self, channel: &str, data: &[u8]) {
        if self.matcher.matches(channel) {
            self.queue.push((channel.to_owned(), data.to_vec()));
        }
    }

    fn handle(&mut self, out: &mut Outbox) {
        for (c, d) in std::mem::take(&mut self.queue) {
            self.node.on_message(&c, &d, out);
        }
    }
}

struct Mission {
    transport: Transport,
    log: LogWriter,
    recorder: Recorder,
    world: SharedWorld,
    planner: Routed<PlannerNode>,
    formation: Option<Routed<FormationNode>>,
    drivers: Vec<Routed<DriverNode<DynBackend>>>,
    out: Outbox,
    inbox: Vec<(String, Vec<u8>)>,
    /// What the simulator publishes after each step, and a buffer for it.
    schedule: Schedule,
    due: Vec<(&'static str, Vec<u8>)>,
    /// Events still to inject, latest first (popped from the back).
    inject: Vec<LogEvent>,
    injected: u64,
    /// Checks injected events when the run has a key.
    inject_verifier: Option<bus::auth::Verifier>,
    inject_rejected: crate::measure::counters::AuthRejects,
}

impl Mission {
    fn publish_out(&mut self) -> crate::Result<()> {
        for (c, d) in self.out.drain() {
            self.transport.publish(&c, &d)?;
        }
        Ok(())
    }

    fn publish<T: Message>(&mut self, channel: &str, msg: &T) -> crate::Result<()> {
        let bytes = msg
            .encode()
            .with_context(|| format!("encoding {channel}"))?;
        self.transport.publish(channel, &bytes)
    }

    /// The simulator's messages for the step the world has just made ([`Schedule`]).
    fn sim_phase(&mut self) -> crate::Result<()> {
        self.due.clear();
        self.schedule
            .after_step(&mut *sim_backend::lock(&self.world)?, &mut self.due)?;
        for (c, d) in &self.due {
            self.transport.publish(c, d)?;
        }
        Ok(())
    }

    /// Publishes every injected event due at `utime`.
    fn inject_phase(&mut self, utime: i64) -> crate::Result<()> {
        while self.inject.last().is_some_and(|e| e.utime <= utime) {
            let Some(e) = self.inject.pop() else { break };
            let data = match self
                .inject_verifier
                .as_mut()
                .map(|v| v.verify(&e.channel, &e.data))
            {
                None => &e.data[..],
                Some(Ok(payload)) => payload,
                Some(Err(r)) => {
                    self.inject_rejected.count(r);
                    continue;
                }
            };
            self.transport
                .publish(&e.channel, data)
                .with_context(|| format!("injecting event {} on {}", e.eventnum, e.channel))?;
            self.injected += 1;
        }
        Ok(())
    }

    /// One whole step at `utime` (the world has already been stepped to it).
    fn step(&mut self, utime: i64) -> crate::Result<()> {
        self.inject_phase(utime)?;
        self.sim_phase()?;
        for d in &mut self.drivers {
            d.node.step(utime, &mut self.out);
            for (c, data) in self.out.drain() {
                self.transport.publish(&c, &data)?;
            }
        }
        for round in 0.. {
            if round >= MAX_ROUNDS {
                fail!(
                    Run,
                    "messages still flowing after {MAX_ROUNDS} rounds at t = {utime} µs"
                );
            }
            self.inbox.clear();
            self.transport.collect(&mut self.inbox)?;
            if self.inbox.is_empty() {
                break;
            }
            for (c, d) in &self.inbox {
                self.log.write_event(utime, c, d)?;
                self.recorder.observe(utime, c, d);
                self.planner.offer(c, d);
                if let Some(f) = &mut self.formation {
                    f.offer(c, d);
                }
                for dr in &mut self.drivers {
                    dr.offer(c, d);
                }
            }
            self.planner.handle(&mut self.out);
            self.publish_out()?;
            if let Some(f) = &mut self.formation {
                f.handle(&mut self.out);
                self.publish_out()?;
            }
            for i in 0..self.drivers.len() {
                if let Some(d) = self.drivers.get_mut(i) {
                    d.handle(&mut self.out);
                }
                self.publish_out()?;
            }
        }
        Ok(())
    }
}

fn open_backends(s: &Scenario, world: &SharedWorld) -> crate::Result<Vec<DynBackend>> {
    s.robots_by_id()
        .iter()
        .enumerate()
        .map(|(index, r)| {
            if r.backend.starts_with("sim:") {
                Ok(boxed(SimRobot::new(world.clone(), index)?))
            } else {
                crate::backend::open(&r.backend)
                    .with_context(|| format!("robot {} backend {}", r.id, r.backend))
            }
        })
        .collect()
}

/// Runs `scenario` and writes the log, summary and plot into `opts.out_dir`.
pub fn run(scenario: &Scenario, opts: &RunOptions) -> crate::Result<RunOutput> {
    let seed = opts.seed.unwrap_or(scenario.seed);
    // Fault times and targets drawn for this seed; everything below sees the drawn values.
    let resolved = scenario.for_seed(seed);
    let scenario = &resolved;
    setup::check(scenario)?;
    let dir = RunDir::create(&opts.out_dir, opts.force)?;
    let log_path = dir.target().join("run.lcmlog");
    let world = sim_backend::shared(
        World::new(setup::sim_config(scenario, seed)).context("building the world")?,
    );
    let backends = open_backends(scenario, &world)?;
    let mut drivers = Vec::new();
    for (b, r) in backends.into_iter().zip(scenario.robots_by_id()) {
        let driver = RobotDriver::new(b, setup::driver_config(scenario, r.id))
            .with_context(|| format!("robot {} driver", r.id))?;
        drivers.push(Routed::new(DriverNode::new(driver, TimeSource::External))?);
    }
    let planner =
        Routed::new(PlannerNode::new(setup::planner_config(scenario)).context("planner node")?)?;
    let formation = match setup::formation_config(scenario) {
        Some(f) => Some(Routed::new(
            FormationNode::new(f).context("formation node")?,
        )?),
        None => None,
    };
    let mut inject = opts.inject.clone();
    inject.sort_by_key(|e| e.utime);
    inject.reverse();
    let mut m = Mission {
        transport: Transport::open_keyed(&opts.lcm_url, opts.auth.clone())?,
        log: LogWriter::from_file(dir.create_file("run.lcmlog")?, &log_path),
        recorder: Recorder::new(scenario),
        world,
        planner,
        formation,
        drivers,
        out: Outbox::new(),
        inbox: Vec::new(),
        schedule: Schedule::new(scenario),
        due: Vec::new(),
        inject,
        injected: 0,
        inject_verifier: opts.auth.clone().map(bus::auth::Verifier::new),
        inject_rejected: Default::default(),
    };

    let duration_us = (scenario.run.duration_s * 1e6).round() as i64;
    let linger_us = (scenario.run.end_after_goal_s * 1e6).round() as i64;
    let arrival_us = (scenario.run.arrival_timeout_s * 1e6).round() as i64;
    let bar = progress_bar(opts.progress, duration_us);
    let mut pacer = if opts.realtime {
        Some(sim_backend::Pacer::new(1.0)?)
    } else {
        None
    };
    let started = Instant::now();
    let mut utime = 0;
    // SHOAL_RUN first: the log alone rebuilds this run (`shoal replay`).
    m.publish(run_info::RUN_CHANNEL, &run_info::message(scenario, seed)?)?;
    let mut result = m.step(utime);
    let end_reason = loop {
        if let Err(e) = result {
            let _ = m.log.flush();
            return Err(e.context(format!("run stopped at t = {:.2} s", utime as f64 * 1e-6)));
        }
        if opts.stop.load(Ordering::Relaxed) {
            break "interrupted";
        }
        if m.recorder.run_over(utime, linger_us, arrival_us) {
            break "mission complete";
        }
        if utime >= duration_us {
            break "duration reached";
        }
        utime = {
            let mut w = sim_backend::lock(&m.world)?;
            w.step();
            w.utime()
        };
        result = m.step(utime);
        if let Some(p) = &mut pacer {
            p.pace(utime);
        }
        if let Some(b) = &bar {
            if utime % 100_000 == 0 {
                b.set_position(u64::try_from(utime / 100_000).unwrap_or(0));
            }
        }
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let wall_s = started.elapsed().as_secs_f64();
    m.log.flush()?;
    drop(m.log);
    let mut summary = m.recorder.summary(seed, end_reason);
    summary.timing = Some(Timing {
        wall_s,
        sim_over_wall: if wall_s > 0.0 {
            utime as f64 * 1e-6 / wall_s
        } else {
            f64::INFINITY
        },
    });
    let planner_counts = m.planner.node.named_counters();
    let count = |name: &str| {
        planner_counts
            .iter()
            .find(|(n, _)| n == name)
            .map_or(0, |(_, v)| *v)
    };
    summary.planner = Some(crate::measure::summary::PlannerCounts {
        paths_replaced: count("paths_replaced"),
        paths_kept: count("paths_kept"),
        path_flips: count("path_flips"),
    });
    let summary_path = dir.write("summary.json", &json_bytes(&summary)?)?;
    let run_counters = RunCounters {
        injected: m.injected,
        inject_rejected: m.inject_rejected,
        planner: counters::planner(&m.planner.node),
        formation: m.formation.as_ref().map(|f| counters::formation(&f.node)),
        robots: m
            .drivers
            .iter()
            .map(|d| (d.node.driver().robot_id(), counters::driver(&d.node, utime)))
            .collect(),
        subscriptions: std::iter::once(counters::subscriptions(&m.planner.node))
            .chain(m.formation.iter().map(|f| counters::subscriptions(&f.node)))
            .chain(m.drivers.iter().map(|d| counters::subscriptions(&d.node)))
            .collect(),
    };
    let counters_path = dir.write("counters.json", &json_bytes(&run_counters)?)?;
    let (mut plot_svg, mut plot_png) = (None, None);
    if opts.plot {
        let svg = crate::plot::render_svg(scenario, &m.recorder.plot_data(), &summary);
        plot_svg = Some(dir.write("plot.svg", svg.as_bytes())?);
        match crate::plot::rasterize_png(&svg) {
            Ok(png) => plot_png = Some(dir.write("plot.png", &png)?),
            Err(e) => tracing::warn!(error = %e, "plot.png not written"),
        }
    }
    let dir = dir.finish()?;
    Ok(RunOutput {
        summary,
        dir,
        log_path,
        summary_path,
        counters_path,
        plot_svg,
        plot_png,
    })
}

/// Pretty JSON and a newline.
fn json_bytes<T: serde::Serialize>(value: &T) -> crate::Result<Vec<u8>> {
    let mut text = serde_json::to_vec_pretty(value)?;
    text.push(b'\n');
    Ok(text)
}

/// Writes pretty JSON to `path` (created or truncated; never through a symlink).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> crate::Result<()> {
    crate::run::rundir::write_file(path, &json_bytes(value)?)
}

fn progress_bar(enabled: bool, duration_us: i64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(u64::try_from(duration_us / 100_000).unwrap_or(0)),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} sim {pos:>5}/{len} x0.1 s [{bar:40}] {elapsed_precise} (ends early when the mission completes)") {
        bar.set_style(style.progress_chars("=> "));
    }
    Some(bar)
}

/// Re-analyses a run's log with the recorder (same numbers as the run's summary, no timing).
#[cfg(test)]
pub fn analyze_log(
    scenario: &Scenario,
    log: &Path,
    seed: u64,
    end_reason: &str,
) -> crate::Result<(Summary, crate::measure::analysis::PlotData)> {
    let mut rec = Recorder::new(scenario);
    let reader = bus::eventlog::LogReader::open(log)?;
    for ev in reader {
        let ev = ev?;
        rec.observe(ev.utime, &ev.channel, &ev.data);
    }
    Ok((rec.summary(seed, end_reason), rec.plot_data()))
}

/// Fails if `url` would break the lockstep (kept separate for the CLI's early check).
pub fn check_lcm_url(url: &str) -> crate::Result<()> {
    Transport::open(url).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::channels;

    const SHORT_TANK: &str = include_str!("../../../scenarios/tank.toml");

    #[test]
    fn summary_is_reproduced_from_the_log() {
        let text = SHORT_TANK.replace("duration_s = 120.0", "duration_s = 8.0");
        let scenario = Scenario::from_toml_str("tank.toml", &text).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut opts = RunOptions::new(dir.path());
        opts.plot = false;
        let out = run(&scenario, &opts).unwrap();
        assert_eq!(out.summary.end_reason, "duration reached");
        assert!(out.summary.timing.is_some());
        let (again, plot) =
            analyze_log(&scenario, &out.log_path, scenario.seed, "duration reached").unwrap();
        let mut expected = out.summary.clone();
        expected.timing = None;
        expected.planner = None;
        assert_eq!(again, expected);
        assert!(plot.trajectories.get(&0).is_some_and(|t| t.len() > 50));
        assert!(!plot.plans.is_empty());
    }

    #[test]
    fn injected_events_are_published_at_their_step_before_its_traffic() {
        let text = SHORT_TANK.replace("duration_s = 120.0", "duration_s = 2.0");
        let scenario = Scenario::from_toml_str("tank.toml", &text).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut opts = RunOptions::new(dir.path());
        opts.plot = false;
        let event = |utime, channel: &str, data: &[u8]| LogEvent {
            eventnum: 0,
            utime,
            channel: channel.into(),
            data: data.to_vec(),
        };
        // Out of file order on purpose; 0.505 s is not a step time (10 ms steps).
        opts.inject = vec![
            event(505_000, &channels::POSE.name(0), b"garbage"),
            event(200_000, channels::GOAL.name(), b"\x01"),
        ];
        let out = run(&scenario, &opts).unwrap();
        let (events, _) = bus::eventlog::LogReader::read_all(&out.log_path).unwrap();
        let at = |channel: &str, data: &[u8]| {
            events
                .iter()
                .position(|e| e.channel == channel && e.data == data)
                .unwrap()
        };
        for (channel, data, step_us) in [
            (channels::GOAL.name().to_string(), &b"\x01"[..], 200_000),
            (channels::POSE.name(0), &b"garbage"[..], 510_000),
        ] {
            let i = at(&channel, data);
            assert_eq!(events[i].utime, step_us);
            // First of its step: the step's clock comes right after it.
            assert!(events[i - 1].utime < step_us);
            assert_eq!(events[i + 1].channel, channels::CLOCK.name());
        }
        let c: RunCounters =
            serde_json::from_slice(&std::fs::read(&out.counters_path).unwrap()).unwrap();
        assert_eq!(c.injected, 2);
        assert_eq!(c.planner.get("decode_errors"), Some(&2));
        assert!(c.subscriptions.contains_key("planner"));
    }

    #[test]
    fn stop_flag_ends_the_run_with_a_summary() {
        let scenario = Scenario::from_toml_str("tank.toml", SHORT_TANK).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut opts = RunOptions::new(dir.path());
        opts.plot = false;
        opts.stop.store(true, Ordering::Relaxed);
        let out = run(&scenario, &opts).unwrap();
        assert_eq!(out.summary.end_reason, "interrupted");
        assert_eq!(out.summary.sim_time_s, 0.0);
        assert!(out.summary_path.exists() && out.log_path.exists());
    }
}
