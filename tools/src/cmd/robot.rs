//! `shoal robot`: one robot's driver node on a live bus.
//!
//! The driver logic never reads a clock; this command is the edge where a clock is injected:
//! `--clock wall` (default) paces a loop with the wall clock and steps the driver with its
//! time, `--clock bus` steps the driver at every `SHOAL_CLOCK` message (a simulator's clock).
//! With the wall clock, hardware runs in host time (µs since the epoch) while a backend with
//! its own time origin (a fresh simulated world at 0, a replay log at its first sample) runs
//! in wall time elapsed since start, offset to that origin.

use anyhow::Context;
use bus::node::{Node, Outbox};
use bus::{Clock, Lcm, SystemClock};
use clap::{Args as ClapArgs, ValueEnum};
use driver::node::{DriverNode, TimeSource};
use driver::{DriverConfig, RobotDriver};
use mission::backend;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `--clock`: where the driver's time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// The host's wall clock, paced at --step-hz.
    Wall,
    /// `SHOAL_CLOCK` messages on the bus.
    Bus,
}

/// Run one robot's driver node on a live bus.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Robot id: channels are SHOAL_*_<ID>.
    #[arg(long)]
    pub id: i32,
    /// Backend URL: sim://?robot=N[&advance=self], sim://link?robot=N (a robot of `shoal sim`,
    /// needs --clock bus), serial:///dev/ttyUSB0?baud=115200, replay://FILE.lcmlog?robot=N.
    #[arg(long)]
    pub backend: String,
    /// LCM URL of the bus.
    #[arg(long, default_value = "udpm://239.255.76.67:7667?ttl=0")]
    pub lcm_url: String,
    /// Allow a udpm ttl above 0 (traffic leaving this host; see docs/security.md).
    #[arg(long)]
    pub allow_network: bool,
    /// Sign everything published and drop unsigned, badly signed and replayed packets: a key
    /// file of at least 16 bytes, mode 600 (docs/security.md). Default: the scenario's
    /// `[security] auth_key_file`, if any.
    // channel-literal: an environment variable, not a channel
    #[arg(long, env = "SHOAL_AUTH_KEY_FILE")]
    pub auth_key: Option<std::path::PathBuf>,
    /// Time source of the driver.
    #[arg(long, value_enum, default_value_t = ClockArg::Wall)]
    pub clock: ClockArg,
    /// Loop rate with --clock wall, Hz (the controller runs at 50 Hz within it).
    #[arg(long, default_value_t = 100.0, value_parser = super::num::parse_rate)]
    pub step_hz: f64,
    /// Failsafe timeout: thrusters to zero without a fresh setpoint for this long, ms
    /// (default 300, or the scenario's).
    #[arg(long)]
    pub setpoint_timeout_ms: Option<i64>,
    /// Configure the driver (gains, mass, timeouts) from this mission scenario, as `shoal run`
    /// does for robot --id.
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
    /// Stop after this many seconds, 0 ..= 1e9 (0: right after starting; default: until
    /// SIGINT/SIGTERM/SIGHUP).
    #[arg(long, value_parser = super::num::parse_seconds_or_zero)]
    pub duration_s: Option<f64>,
    /// When stopped (`--clock bus`), write what the driver handled, dropped and rejected
    /// here (JSON).
    #[arg(long)]
    pub stats_out: Option<std::path::PathBuf>,
}

/// Opens the backend and runs the driver, stepped by a `--step-hz` loop on the wall clock (in
/// host time, or from the backend's own time origin) or, with `--clock bus`, at every
/// `SHOAL_CLOCK`. It ends at `--duration-s`, else when killed; with `--clock bus` a signal
/// ends it normally (`Ok`, after `--stats-out`). Errors on a bad `--step-hz`, a sim link without `--clock bus`,
/// a scenario without robot `--id`, and a backend or bus that does not open.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(implied) = backend::implied_robot_id(&args.backend) {
        if implied != args.id {
            tracing::warn!(
                id = args.id,
                backend_robot = implied,
                "--id differs from the robot the backend URL names; publishing as --id"
            );
        }
    }
    anyhow::ensure!(
        args.step_hz.is_finite() && args.step_hz > 0.0 && args.step_hz <= 10_000.0,
        "--step-hz must be in (0, 10000]"
    );
    anyhow::ensure!(
        args.clock == ClockArg::Bus || !backend::is_sim_link(&args.backend),
        "--backend {}: a sim link runs on the simulator's time: use --clock bus",
        args.backend
    );
    let mut auth_key = args.auth_key.clone();
    let mut config = match &args.scenario {
        Some(path) => {
            let s = mission::scenario::Scenario::from_file(path)?;
            auth_key = s.auth_key_file(auth_key.as_deref()).map(Into::into);
            anyhow::ensure!(
                s.robots.iter().any(|r| r.id == args.id),
                "{}: no robot with id {}",
                path.display(),
                args.id
            );
            mission::scenario::setup::driver_config(&s, args.id)
        }
        None => DriverConfig::new(args.id),
    };
    if let Some(ms) = args.setpoint_timeout_ms {
        config.setpoint_timeout_us = ms.saturating_mul(1000);
    } else if args.scenario.is_none() {
        config.setpoint_timeout_us = 300_000;
    }
    let lcm = Arc::new(crate::net::open_lcm(
        &args.lcm_url,
        args.allow_network,
        auth_key.as_deref(),
    )?);
    let opened = backend::open_on_bus(&args.backend, &lcm)?;
    let backend = opened.backend;
    let driver = RobotDriver::new(backend, config).context("configuring the robot driver")?;
    let deadline = match args.duration_s {
        Some(s) if s.is_finite() && s >= 0.0 => Some(Instant::now() + Duration::from_secs_f64(s)),
        Some(_) => anyhow::bail!("--duration-s must be a non-negative number"),
        None => None,
    };
    tracing::info!(id = args.id, backend = %args.backend, lcm = %args.lcm_url, clock = ?args.clock, "robot driver running");
    match args.clock {
        ClockArg::Bus => {
            let node = DriverNode::new(driver, TimeSource::BusClock);
            crate::node_run::run_node(
                Arc::clone(&lcm),
                Box::new(node),
                deadline,
                args.stats_out.as_deref(),
            )?;
        }
        ClockArg::Wall => {
            let clock: Box<dyn Clock> = match opened.time_origin_utime {
                Some(origin_utime) => Box::new(ElapsedClock {
                    start: Instant::now(),
                    origin_utime,
                }),
                None => Box::new(SystemClock),
            };
            run_wall_clock(&lcm, driver, clock.as_ref(), args.step_hz, deadline)?;
        }
    }
    Ok(())
}

/// Wall time elapsed since `start`, counted from `origin_utime`.
struct ElapsedClock {
    start: Instant,
    origin_utime: i64,
}

impl Clock for ElapsedClock {
    fn now_utime(&self) -> i64 {
        let us = i64::try_from(self.start.elapsed().as_micros()).unwrap_or(i64::MAX);
        self.origin_utime.saturating_add(us)
    }
}

/// The wall-clock loop: drain setpoints, step the driver at `clock`'s time, publish, sleep.
fn run_wall_clock<B: hal::Backend>(
    lcm: &Lcm,
    driver: RobotDriver<B>,
    clock: &dyn Clock,
    step_hz: f64,
    deadline: Option<Instant>,
) -> anyhow::Result<()> {
    let mut node = DriverNode::new(driver, TimeSource::External);
    let subs = node
        .subscriptions()
        .iter()
        .map(|regex| lcm.subscribe_raw(regex, 256))
        .collect::<Result<Vec<_>, _>>()?;
    let period = Duration::from_secs_f64(1.0 / step_hz);
    let mut out = Outbox::new();
    let mut next = Instant::now();
    let mut publish_errors = 0u64;
    while deadline.is_none_or(|d| Instant::now() < d) {
        let mut stats = bus::SubscriptionStats::default();
        for sub in &subs {
            let s = sub.stats();
            stats.auth_rejected += s.auth_rejected;
            stats.dropped += s.dropped;
        }
        node.on_bus_stats(&stats);
        for sub in &subs {
            for m in sub.try_iter() {
                node.on_message(&m.channel, &m.msg, &mut out);
            }
        }
        node.step(clock.now_utime(), &mut out);
        for (channel, data) in out.drain() {
            if let Err(e) = lcm.publish_raw(&channel, &data) {
                publish_errors += 1;
                tracing::warn!(channel, error = %e, "publish failed");
            }
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now; // overran: do not try to catch up with a burst
        }
    }
    let c = node.driver().counters();
    tracing::info!(
        control_ticks = c.control_ticks,
        setpoints = c.setpoints_accepted,
        failsafe_entries = c.failsafe_entries,
        publish_errors,
        "robot driver stopped"
    );
    Ok(())
}
