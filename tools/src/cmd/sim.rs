//! `shoal sim SCENARIO.toml`: the mission's simulator as its own process, shared by robot
//! processes (`shoal robot --backend sim://link?robot=N --clock bus`) on a udpm bus.
//!
//! The world is built exactly as `shoal run` builds it (`mission::scenario::setup`). Per step, paced at
//! `--speed` x real time (`sim_backend::Pacer`, the only wall-clock use besides the start-up
//! wait and the summary's timing):
//! 1. the actuator commands received since the last step are applied (`LinkHost`), and a
//!    robot whose commands stopped has its thrust zeroed;
//! 2. the world steps;
//! 3. each robot's new sensor data (`SHOAL_SIM_IMU_<id>`, `SHOAL_SIM_OBSTACLE_<id>`), then
//!    the simulator's messages of the lockstep run, from the same schedule
//!    (`mission::run::schedule`: `SHOAL_CLOCK`, any `SHOAL_COLLISION`, `SHOAL_TRUTH` at its
//!    rate, `SHOAL_GOAL` from `goal.at_s`, then at 1 Hz);
//! 4. everything heard on the bus goes to the mission recorder (and with `--out` to
//!    `run.lcmlog`), stamped with the sim time of the last `SHOAL_CLOCK` heard before it.
//!
//! Before the first step it publishes `SHOAL_CLOCK` at t = 0 (every 100 ms) until every
//! robot's link has sent a command, so robots started in any order all see the whole run.
//! It ends as `shoal run` does (the mission complete plus `run.end_after_goal_s`, and the
//! team at its places or `run.arrival_timeout_s` passed), at `run.duration_s`, or on Ctrl-C,
//! and then writes `summary.json` (+ plot) with the mission recorder. It does not step while a
//! module is behind its clock (`sim_lag`).
//!
//! `--analyze LOG` instead analyses a log recorded on the bus by anyone (lcm-logger) the same
//! way, sim time again from its `SHOAL_CLOCK`s.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context};
use bus::eventlog::{LogReader, LogWriter};
use bus::{Lcm, LcmUrl, Subscription};
use clap::Args as ClapArgs;
use lcm_types::channels;
use lcm_types::shoal::SimClock;
use lcm_types::Message;
use sim_backend::link_host::{command_regex, LinkHost};
use sim_backend::{messages, World};

use mission::measure::analysis::Recorder;
use mission::measure::summary::{Summary, Timing};
use mission::run::runner::{check_lcm_url, write_json};
use mission::run::schedule::Schedule;
use mission::scenario::setup;
use mission::scenario::Scenario;

/// Run a scenario's simulator for robot processes on a udpm bus (multi-process missions).
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Scenario file (see docs/mission.md).
    pub scenario: PathBuf,
    /// The bus: udpm://ADDR:PORT?ttl=0 only.
    #[arg(long, default_value = "udpm://239.255.76.67:7667?ttl=0")]
    pub lcm_url: String,
    /// Sign everything published and drop unsigned, badly signed and replayed packets: a key
    /// file of at least 16 bytes, mode 600 (docs/security.md). Default: the scenario's
    /// `[security] auth_key_file`, if any.
    // channel-literal: an environment variable, not a channel
    #[arg(long, env = "SHOAL_AUTH_KEY_FILE")]
    pub auth_key: Option<std::path::PathBuf>,
    /// Seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Sim time per wall time (1 = real time).
    #[arg(long, default_value_t = 1.0, value_parser = super::num::parse_speed)]
    pub speed: f64,
    /// Write run.lcmlog (everything heard on the bus), summary.json and the plot here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip plot.svg / plot.png.
    #[arg(long)]
    pub no_plot: bool,
    /// When the run ends, write the link host's counters (commands applied, bad packets,
    /// rejected, out of order, timeouts) and the recorder's drops here (JSON).
    #[arg(long)]
    pub stats_out: Option<PathBuf>,
    /// Wall seconds to wait for every robot's link before giving up.
    #[arg(long, default_value_t = 60.0, value_parser = super::num::parse_seconds)]
    pub wait_s: f64,
    /// A robot whose commands stop for this long (sim time) gets zero thrust, ms.
    #[arg(long, default_value_t = 500, value_parser = super::num::parse_millis)]
    pub command_timeout_ms: i64,
    /// Do not run: analyse LOG (e.g. lcm-logger's recording of a run) and write
    /// summary.json into --out.
    #[arg(long, value_name = "LOG", requires = "out")]
    pub analyze: Option<PathBuf>,
}

/// Sim time of a bus stream: the `utime` of the last plausible `SHOAL_CLOCK` before each
/// message. A tick that jumps (a forged `SHOAL_CLOCK` stamped +1 h) or goes backwards is
/// counted and ignored ([`bus::stamp::TickGuard`]), so it cannot stretch the run.
#[derive(Debug, Clone)]
pub struct SimTime {
    guard: bus::stamp::TickGuard,
    /// Ticks ignored.
    pub rejected_ticks: u64,
}

impl Default for SimTime {
    fn default() -> Self {
        Self {
            guard: bus::stamp::TickGuard::new(
                driver::node::MAX_CLOCK_STEP_US,
                bus::stamp::DEFAULT_RESYNC_AFTER,
            ),
            rejected_ticks: 0,
        }
    }
}

impl SimTime {
    /// The sim time to record `channel`'s message at.
    pub fn stamp(&mut self, channel: &str, data: &[u8]) -> i64 {
        if channels::CLOCK.is(channel) {
            if let Ok(c) = SimClock::decode(data) {
                if !self.guard.observe(c.utime).is_accepted() {
                    self.rejected_ticks += 1;
                }
            }
        }
        self.guard.last_utime().unwrap_or(0)
    }
}

/// Runs the world for the robot processes (see the module docs) and prints the summary; with
/// `--out` also writes `run.lcmlog`, `summary.json` and the plot there; with `--analyze LOG`
/// only summarises that log. Errors on a bad scenario, a URL other than `udpm://...?ttl=0`, a
/// robot whose backend is not `sim:`, and robots that do not link within `--wait-s`; a signal
/// returns [`crate::interrupt::Interrupted`] (after the summary when the run had started).
pub fn run(args: Args) -> anyhow::Result<()> {
    let scenario = Scenario::from_file(&args.scenario)?;
    setup::check(&scenario)?;
    let seed = args.seed.unwrap_or(scenario.seed);
    if let Some(log) = &args.analyze {
        let out = args.out.as_deref().context("--analyze needs --out")?;
        let summary = analyze(&scenario, seed, log, out, !args.no_plot)?;
        crate::outln!("{}", summary.table());
        return Ok(());
    }
    ensure!(
        matches!(args.lcm_url.parse::<LcmUrl>(), Ok(LcmUrl::Udpm { .. })),
        "--lcm-url {}: shoal sim needs udpm://ADDR:PORT?ttl=0 (robots run in other processes)",
        args.lcm_url
    );
    check_lcm_url(&args.lcm_url)?;
    ensure!(
        args.wait_s.is_finite() && args.wait_s > 0.0,
        "--wait-s must be positive"
    );
    for r in &scenario.robots {
        ensure!(
            r.backend.starts_with("sim:"),
            "robot {} has backend {}: in a multi-process run the sim simulates every robot",
            r.id,
            r.backend
        );
    }
    let stop = crate::interrupt::stop_flag()?;
    let mut sim = LiveSim::new(&scenario, seed, &args)?;
    let started = Instant::now();
    let linked = sim.wait_for_robots(Duration::from_secs_f64(args.wait_s), &stop)?;
    if stop.load(Ordering::Relaxed) {
        return Err(crate::interrupt::Interrupted(format!(
            "before the run started (linked: {:?})",
            sim.host.linked_ids()
        ))
        .into());
    }
    if !linked {
        bail!(
            "robots {:?} did not link within {} s (linked: {:?}); start `shoal robot --backend sim://link?robot=N --clock bus` for each",
            sim.ids,
            args.wait_s,
            sim.host.linked_ids()
        );
    }
    tracing::info!(speed = args.speed, "every robot linked: running");
    let end_reason = sim.run(args.speed, &stop)?;
    sim.grace(Duration::from_millis(200));
    let wall_s = started.elapsed().as_secs_f64();
    let sim_s = sim.world.utime() as f64 * 1e-6;
    let host = sim.host.stats();
    let recorder_drops = sim.all.stats().dropped;
    let lag = sim.lag.stats();
    let bus = sim.lcm.stats().total();
    tracing::info!(?host, recorder_drops, ?lag, "sim stopped");
    if let Some(path) = &args.stats_out {
        let report = serde_json::json!({
            "node": "sim",
            "commands_applied": host.commands_applied,
            "bad_packets": host.bad_packets,
            "rejected": host.rejected,
            "out_of_order": host.out_of_order,
            "ahead_of_clock": host.ahead_of_clock,
            "timeouts": host.timeouts,
            "imu_samples_sent": host.imu_samples_sent,
            "imu_errors": host.imu_errors,
            "obstacle_reports_sent": host.obstacle_reports_sent,
            "recorder_drops": recorder_drops,
            "held_for_modules": {
                "steps": lag.held_steps,
                "wall_s": lag.held_wall_s,
                "gave_up": lag.gave_up,
            },
            "bus_rejected": {
                "unsigned": bus.unsigned,
                "bad_signature": bus.bad_signature,
                "replayed": bus.replayed,
            },
        });
        crate::node_run::write_report(path, &report)?;
    }
    let mut summary = sim.recorder.summary(seed, end_reason);
    summary.timing = Some(Timing {
        wall_s,
        sim_over_wall: if wall_s > 0.0 {
            sim_s / wall_s
        } else {
            f64::INFINITY
        },
    });
    if let Some(dir) = &args.out {
        if let Some(mut log) = sim.log.take() {
            log.flush()?;
        }
        write_outputs(&scenario, &sim.recorder, &summary, dir, !args.no_plot)?;
    }
    crate::outln!("{}", summary.table());
    if let Some(dir) = &args.out {
        crate::outln!("run:     {}", dir.display());
    }
    if end_reason == "interrupted" {
        return Err(crate::interrupt::Interrupted(format!(
            "the summary covers the first {sim_s:.1} s"
        ))
        .into());
    }
    Ok(())
}

/// The simulator process's state.
/// How often `shoal sim` says which robots it still waits for.
const WAIT_REPORT_EVERY: Duration = Duration::from_secs(5);

struct LiveSim {
    lcm: Arc<Lcm>,
    world: World,
    ids: Vec<i32>,
    host: LinkHost,
    cmds: Subscription<Vec<u8>>,
    all: Subscription<Vec<u8>>,
    time: SimTime,
    recorder: Recorder,
    log: Option<LogWriter>,
    schedule: Schedule,
    duration_us: i64,
    linger_us: i64,
    arrival_us: i64,
    publish_errors: u64,
    lag: super::sim_lag::ModuleLag,
}

impl LiveSim {
    fn new(s: &Scenario, seed: u64, args: &Args) -> anyhow::Result<Self> {
        let world = World::new(setup::sim_config(s, seed)).context("building the world")?;
        let ids: Vec<i32> = s.robots_by_id().iter().map(|r| r.id).collect();
        let lag = super::sim_lag::ModuleLag::new(&ids);
        let host = LinkHost::new(ids.clone(), args.command_timeout_ms.saturating_mul(1000))?;
        let lcm = Arc::new(crate::net::open_lcm(
            &args.lcm_url,
            false,
            s.auth_key_file(args.auth_key.as_deref()),
        )?);
        let cmds = lcm.subscribe_raw(&command_regex(), 1 << 16)?;
        let all = lcm.subscribe_raw(".*", 1 << 20)?;
        let log = match &args.out {
            Some(dir) => {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating run directory {}", dir.display()))?;
                Some(LogWriter::create(dir.join("run.lcmlog"))?)
            }
            None => None,
        };
        Ok(Self {
            lcm,
            world,
            ids,
            host,
            cmds,
            all,
            time: SimTime::default(),
            recorder: Recorder::new(s),
            log,
            schedule: Schedule::new(s),
            duration_us: (s.run.duration_s * 1e6).round() as i64,
            linger_us: (s.run.end_after_goal_s * 1e6).round() as i64,
            arrival_us: (s.run.arrival_timeout_s * 1e6).round() as i64,
            publish_errors: 0,
            lag,
        })
    }

    fn publish_raw(&mut self, channel: &str, data: &[u8]) {
        if let Err(e) = self.lcm.publish_raw(channel, data) {
            self.publish_errors += 1;
            tracing::warn!(channel, error = %e, "publish failed");
        }
    }

    fn publish<T: Message>(&mut self, channel: &str, msg: &T) -> anyhow::Result<()> {
        let bytes = msg
            .encode()
            .with_context(|| format!("encoding {channel}"))?;
        self.publish_raw(channel, &bytes);
        Ok(())
    }

    /// Sensor data, then the simulator's messages ([`Schedule`]) for the world's current step.
    fn publish_step(&mut self) -> anyhow::Result<()> {
        for (c, d) in self.host.sensor_messages(&mut self.world) {
            self.publish_raw(&c, &d);
        }
        let mut due = Vec::new();
        self.schedule.after_step(&mut self.world, &mut due)?;
        for (c, d) in &due {
            self.publish_raw(c, d);
        }
        Ok(())
    }

    /// Everything heard since the last call: commands to the world, all to the recorder/log.
    fn receive(&mut self) -> anyhow::Result<()> {
        for m in self.cmds.try_iter() {
            self.host.on_command(&mut self.world, &m.channel, &m.msg);
        }
        let now = Instant::now();
        for m in self.all.try_iter() {
            self.lag.observe(&m.channel, &m.msg, now);
            let t = self.time.stamp(&m.channel, &m.msg);
            if let Some(log) = &mut self.log {
                log.write_event(t, &m.channel, &m.msg)?;
            }
            self.recorder.observe(t, &m.channel, &m.msg);
        }
        Ok(())
    }

    /// Publishes step 0, then its clock every 100 ms until every robot has linked.
    /// Waits for every robot's first command, saying on stderr what it waits for (at the
    /// start and every [`WAIT_REPORT_EVERY`]), so a missing `shoal robot` is no silent hang.
    fn wait_for_robots(&mut self, limit: Duration, stop: &AtomicBool) -> anyhow::Result<bool> {
        let start = Instant::now();
        self.publish_step()?;
        let clock = messages::clock_msg(&self.world);
        eprintln!(
            "shoal sim: waiting up to {} s for robots {:?} to link (`shoal robot --id N \
             --backend sim://link?robot=N --clock bus` for each)",
            limit.as_secs_f64(),
            self.ids
        );
        let mut next_report = WAIT_REPORT_EVERY;
        while start.elapsed() < limit && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
            self.receive()?;
            if self.host.all_linked() {
                eprintln!(
                    "shoal sim: every robot linked after {:.1} s: running",
                    start.elapsed().as_secs_f64()
                );
                return Ok(true);
            }
            if start.elapsed() >= next_report {
                let linked = self.host.linked_ids();
                let missing: Vec<i32> = self
                    .ids
                    .iter()
                    .copied()
                    .filter(|i| !linked.contains(i))
                    .collect();
                eprintln!(
                    "shoal sim: still waiting after {:.0} s: linked {linked:?}, missing {missing:?}",
                    start.elapsed().as_secs_f64()
                );
                next_report += WAIT_REPORT_EVERY;
            }
            self.publish(channels::CLOCK.name(), &clock)?;
        }
        Ok(false)
    }

    fn run(&mut self, speed: f64, stop: &AtomicBool) -> anyhow::Result<&'static str> {
        let mut pacer = sim_backend::Pacer::new(speed).context("--speed")?;
        pacer.pace(self.world.utime());
        loop {
            self.receive()?;
            let utime = self.world.utime();
            if stop.load(Ordering::Relaxed) {
                return Ok("interrupted");
            }
            if self
                .recorder
                .run_over(utime, self.linger_us, self.arrival_us)
            {
                return Ok("mission complete");
            }
            if utime >= self.duration_us {
                return Ok("duration reached");
            }
            self.wait_for_modules(stop)?;
            self.host.enforce_timeouts(&mut self.world);
            self.world.step();
            self.publish_step()?;
            pacer.pace(self.world.utime());
        }
    }

    /// Holds the clock while a live module is behind it (`sim_lag`), at most `MAX_WAIT`.
    fn wait_for_modules(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        let utime = self.world.utime();
        let Some(channel) = self.lag.lagging(utime, Instant::now()) else {
            return Ok(());
        };
        let start = Instant::now();
        let mut caught_up = false;
        while start.elapsed() < super::sim_lag::MAX_WAIT && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_micros(500));
            self.receive()?;
            if self.lag.lagging(utime, Instant::now()).as_deref() != Some(channel.as_str()) {
                caught_up = true;
                break;
            }
        }
        if !caught_up {
            tracing::warn!(
                channel,
                "a module stays behind the sim clock: no longer waiting for it"
            );
        }
        self.lag.waited(&channel, start.elapsed(), caught_up);
        Ok(())
    }

    /// Keeps recording for `d` so the answers to the last step are in the log.
    fn grace(&mut self, d: Duration) {
        let until = Instant::now() + d;
        while Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
            if let Err(e) = self.receive() {
                tracing::warn!(error = %e, "recording after the run");
                return;
            }
        }
    }
}

/// Analyses a bus recording of a run (see the module docs).
fn analyze(s: &Scenario, seed: u64, log: &Path, out: &Path, plot: bool) -> anyhow::Result<Summary> {
    let mut rec = Recorder::new(s);
    let mut time = SimTime::default();
    let reader = LogReader::open(log).with_context(|| format!("opening {}", log.display()))?;
    let mut read_error = None;
    for ev in reader {
        match ev {
            Ok(e) => {
                let t = time.stamp(&e.channel, &e.data);
                rec.observe(t, &e.channel, &e.data);
            }
            Err(e) => {
                read_error = Some(e);
                break;
            }
        }
    }
    if let Some(e) = read_error {
        tracing::warn!(error = %e, "log ends in a damaged record: analysed up to it");
    }
    let end = if rec.complete_utime().is_some() {
        "mission complete"
    } else {
        "end of log"
    };
    let summary = rec.summary(seed, end);
    write_outputs(s, &rec, &summary, out, plot)?;
    Ok(summary)
}

fn write_outputs(
    s: &Scenario,
    rec: &Recorder,
    summary: &Summary,
    dir: &Path,
    plot: bool,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_json(&dir.join("summary.json"), summary)?;
    if plot {
        let svg = mission::plot::render_svg(s, &rec.plot_data(), summary);
        let svg_path = dir.join("plot.svg");
        std::fs::write(&svg_path, &svg)
            .with_context(|| format!("writing {}", svg_path.display()))?;
        let png = mission::plot::rasterize_png(&svg)
            .and_then(|bytes| mission::run::rundir::write_file(&dir.join("plot.png"), &bytes));
        if let Err(e) = png {
            tracing::warn!(error = %e, "plot.png not written");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock(utime: i64) -> Vec<u8> {
        SimClock {
            utime,
            step: 0,
            dt_us: 10_000,
            seed: 1,
        }
        .encode()
        .unwrap()
    }

    #[test]
    fn sim_time_is_the_last_clock_before_a_message() {
        let mut t = SimTime::default();
        assert_eq!(t.stamp(&channels::POSE.name(0), b"x"), 0);
        assert_eq!(t.stamp(channels::CLOCK.name(), &clock(20_000)), 20_000);
        assert_eq!(t.stamp(&channels::POSE.name(0), b"x"), 20_000);
        // Garbage and a clock going backwards leave the time alone.
        assert_eq!(t.stamp(channels::CLOCK.name(), b"bad"), 20_000);
        assert_eq!(t.stamp(channels::CLOCK.name(), &clock(10_000)), 20_000);
        assert_eq!(t.stamp(channels::CLOCK.name(), &clock(30_000)), 30_000);
        // A forged tick one hour ahead is ignored.
        assert_eq!(
            t.stamp(channels::CLOCK.name(), &clock(3_600_030_000)),
            30_000
        );
        assert_eq!(t.stamp(channels::CLOCK.name(), &clock(40_000)), 40_000);
        assert_eq!(t.rejected_ticks, 2);
    }

    #[test]
    fn only_udpm_with_ttl_zero() {
        for bad in ["memq://", "udpm://239.255.76.67:7667?ttl=1"] {
            let args = Args {
                scenario: PathBuf::from(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/../scenarios/three-robots.toml"
                )),
                lcm_url: bad.into(),
                auth_key: None,
                seed: None,
                speed: 1.0,
                out: None,
                no_plot: true,
                stats_out: None,
                wait_s: 1.0,
                command_timeout_ms: 500,
                analyze: None,
            };
            assert!(run(args).is_err(), "{bad}");
        }
    }
}
