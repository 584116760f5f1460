//! `shoal firmware-emu`: robots' onboard controllers on pseudo-terminals, the simulator's
//! physics behind them, so `serial://` can be run end to end without hardware.
//!
//! Prints one line per robot on stdout — its device path (`/dev/pts/N`, or the stable
//! symlink with `--link-dir`), followed by the obstacle port's path with `--obstacle-port`;
//! or the whole `serial://` URL with `--print url` — then runs until killed or
//! `--duration-s`. The robots' clock (and the world's time) starts at 0 when the emulator
//! starts and runs in real time; bytes are paced to `--baud` (a pty itself ignores baud).

use crate::firmware::{schedule, spawn_robots, Exposure};
use anyhow::{bail, Context};
use clap::{Args as ClapArgs, ValueEnum};
use firmware_emu::emulator::{EmulatorConfig, UnplugMode};
use firmware_emu::firmware::FirmwareConfig;
use firmware_emu::wire::WireFaults;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `--print`: what is printed per robot once its emulator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Print {
    /// The device path (and obstacle path).
    Path,
    /// The `serial://` URL to give `--backend` or a scenario's `backend`.
    Url,
}

/// `--fault-direction`: which bytes the injected byte faults hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Direction {
    /// Bytes in both directions are damaged.
    Both,
    /// Only bytes from the robot to the host are damaged.
    ToHost,
    /// Only bytes from the host to the robot are damaged.
    ToRobot,
}

/// `--unplug-mode`: how an unplug looks from the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UnplugArg {
    /// Close the pty (the host reads EOF) and open a new one after the time.
    Close,
    /// Stop reading and writing for the time, without a hang-up.
    Silent,
}

/// Emulate robots' onboard controllers on pseudo-terminals (serial:// without hardware).
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Baud rate the robots run at (the host must use the same one).
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Emulate this robot of the world (ignored with --team).
    #[arg(long, default_value_t = 0)]
    pub robot_id: usize,
    /// Emulate every robot of the world, one pty each, in id order.
    #[arg(long)]
    pub team: bool,
    /// The world from a mission scenario (its robots, obstacles, current, faults).
    #[arg(long, conflicts_with = "sim")]
    pub scenario: Option<PathBuf>,
    /// The world as a sim:// URL (e.g. `sim://world.toml`, `sim://?robots=3&seed=7`).
    #[arg(long, default_value = "sim://")]
    pub sim: String,
    /// Seed of the world (scenario) and of the injected faults.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Keep stable symlinks DIR/ttySUR<id> (and DIR/rfcommSUR<id>) to the ptys; they follow
    /// a replugged robot to its new pty, like /dev/serial/by-id.
    #[arg(long)]
    pub link_dir: Option<PathBuf>,
    /// A second pty per robot carrying its obstacle reports (the Bluetooth RFCOMM link).
    #[arg(long)]
    pub obstacle_port: bool,
    /// What to print per robot.
    #[arg(long, value_enum, default_value_t = Print::Path)]
    pub print: Print,
    /// Probability per byte of one flipped bit.
    #[arg(long, default_value_t = 0.0, value_parser = super::num::parse_probability)]
    pub bit_flip_rate: f64,
    /// Probability per byte of losing it.
    #[arg(long, default_value_t = 0.0, value_parser = super::num::parse_probability)]
    pub drop_rate: f64,
    /// Probability per byte of sending it twice.
    #[arg(long, default_value_t = 0.0, value_parser = super::num::parse_probability)]
    pub dup_rate: f64,
    /// Which direction the byte faults hit.
    #[arg(long, value_enum, default_value_t = Direction::Both)]
    pub fault_direction: Direction,
    /// Pause the robots' output: AT:FOR seconds of robot time (repeatable).
    #[arg(long)]
    pub stall: Vec<String>,
    /// Unplug the robots: AT:FOR seconds of robot time (repeatable).
    #[arg(long)]
    pub unplug: Vec<String>,
    /// How an unplug looks from the host.
    #[arg(long, value_enum, default_value_t = UnplugArg::Close)]
    pub unplug_mode: UnplugArg,
    /// Watchdog when the host asks for none, ms (a host asks for 300 by default).
    #[arg(long, default_value_t = 300)]
    pub watchdog_ms: u16,
    /// Do not pace bytes to the baud rate (pty speed).
    #[arg(long)]
    pub no_pace: bool,
    /// Log each robot's counters to stderr this often, s (0: only at exit).
    #[arg(long, default_value_t = 0.0, value_parser = super::num::parse_seconds_or_zero)]
    pub status_every_s: f64,
    /// Stop after this many seconds (default: until killed).
    #[arg(long, value_parser = super::num::parse_seconds_or_zero)]
    pub duration_s: Option<f64>,
    /// At exit (Ctrl-C / SIGINT or --duration-s), write the world's ground truth here as JSON
    /// (robot positions, for comparing a run over serial with one on sim://).
    #[arg(long)]
    pub truth_out: Option<PathBuf>,
}

fn world_config(args: &Args) -> anyhow::Result<sim_backend::SimConfig> {
    let mut cfg = match &args.scenario {
        Some(path) => {
            let s = mission::scenario::Scenario::from_file(path)?;
            mission::scenario::setup::check(&s)?;
            let seed = args.seed.unwrap_or(s.seed);
            mission::scenario::setup::sim_config(&s, seed)
        }
        None => sim_backend::SimUrl::parse(&args.sim)
            .and_then(|u| u.load_config())
            .with_context(|| format!("--sim {}", args.sim))?,
    };
    if let (Some(seed), None) = (args.seed, &args.scenario) {
        cfg.seed = seed;
    }
    Ok(cfg)
}

/// Starts one emulator per robot on a shared world, prints each robot's device path (or URL),
/// then runs until a signal or `--duration-s` and logs each robot's counters on stderr; with
/// `--truth-out` writes the world's final ground truth. Errors on a non-standard `--baud`, bad
/// fault rates or schedules, a `--robot-id` the world lacks, and a world or pty that cannot be
/// made.
pub fn run(args: Args) -> anyhow::Result<()> {
    if serial_protocol::port::baud_rate(args.baud).is_none() {
        bail!(
            "--baud {} is not a standard rate (e.g. 115200, 921600)",
            args.baud
        );
    }
    let faults = WireFaults {
        bit_flip_rate: args.bit_flip_rate,
        drop_rate: args.drop_rate,
        dup_rate: args.dup_rate,
    };
    faults.validate().map_err(anyhow::Error::msg)?;
    let mode = match args.unplug_mode {
        UnplugArg::Close => UnplugMode::Close,
        UnplugArg::Silent => UnplugMode::Silent,
    };
    let timed = schedule::build(&args.stall, &args.unplug, mode).map_err(anyhow::Error::msg)?;
    let cfg = world_config(&args)?;
    let seed = args.seed.unwrap_or(cfg.seed);
    let robots: Vec<usize> = if args.team {
        (0..cfg.robots.len()).collect()
    } else {
        if args.robot_id >= cfg.robots.len() {
            bail!(
                "--robot-id {} but the world has {} robot(s)",
                args.robot_id,
                cfg.robots.len()
            );
        }
        vec![args.robot_id]
    };
    let world = sim_backend::shared(sim_backend::World::new(cfg).context("building the world")?);
    let mut emu = EmulatorConfig::new(args.baud);
    emu.pace = !args.no_pace;
    emu.seed = seed;
    emu.schedule = timed;
    if matches!(args.fault_direction, Direction::Both | Direction::ToHost) {
        emu.faults_to_host = faults;
    }
    if matches!(args.fault_direction, Direction::Both | Direction::ToRobot) {
        emu.faults_to_robot = faults;
    }
    let mut firmware = FirmwareConfig::controller(0);
    firmware.default_watchdog_ms = args.watchdog_ms;
    let exposure = Exposure {
        obstacle_port: args.obstacle_port,
        link_dir: args.link_dir.clone(),
    };
    let running = spawn_robots(&world, &robots, &emu, &firmware, &exposure)?;
    {
        let mut out = std::io::stdout().lock();
        for r in &running {
            match args.print {
                Print::Url => writeln!(out, "{}", r.url(args.baud))?,
                Print::Path => match &r.obstacles {
                    Some(o) => writeln!(out, "{} {}", r.device.display(), o.display())?,
                    None => writeln!(out, "{}", r.device.display())?,
                },
            }
        }
        out.flush()?;
    }
    tracing::info!(
        robots = running.len(),
        baud = args.baud,
        "firmware emulator running"
    );
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    ctrlc::set_handler(move || s2.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    let deadline = match args.duration_s {
        Some(s) if s.is_finite() && s >= 0.0 => Some(Instant::now() + Duration::from_secs_f64(s)),
        Some(_) => bail!("--duration-s must be a non-negative number"),
        None => None,
    };
    let every = (args.status_every_s > 0.0).then(|| Duration::from_secs_f64(args.status_every_s));
    let mut next_status = every.map(|e| Instant::now() + e);
    while !stop.load(Ordering::Relaxed) && deadline.is_none_or(|d| Instant::now() < d) {
        std::thread::sleep(Duration::from_millis(50));
        if let (Some(at), Some(e)) = (next_status, every) {
            if Instant::now() >= at {
                for r in &running {
                    log_status(r);
                }
                next_status = Some(at + e);
            }
        }
    }
    for r in &running {
        log_status(r);
    }
    drop(running); // stops the robots' threads: the world stands still from here
    if let Some(path) = &args.truth_out {
        write_truth(&world, path)?;
    }
    Ok(())
}

fn write_truth(world: &sim_backend::SharedWorld, path: &std::path::Path) -> anyhow::Result<()> {
    let t = sim_backend::lock(world)?.truth();
    let robots: Vec<serde_json::Value> = t
        .robots
        .iter()
        .map(|r| {
            let p = r.state.position_in_world_m;
            serde_json::json!({
                "id": r.id,
                "position_in_world_m": [p.x, p.y, p.z],
                "heading_rad": r.state.heading_rad,
                "propulsion_failed": r.propulsion_failed,
            })
        })
        .collect();
    let doc = serde_json::json!({ "utime": t.utime, "robots": robots });
    std::fs::write(path, serde_json::to_string_pretty(&doc)? + "\n")
        .with_context(|| format!("writing {}", path.display()))
}

fn log_status(r: &crate::firmware::RunningRobot) {
    let s = r.emulator.status();
    let fw = s.firmware.first().copied().unwrap_or_default();
    eprintln!(
        "robot {}: frames_ok {} crc_errors {} framing_errors {} acks {} nacks {} watchdog_trips {} sessions {} \
         | injected: bits {} dropped {} duplicated {} stalls {} unplugs {} replugs {} baud_mismatch_bytes {}",
        r.id,
        fw.frames_ok,
        fw.crc_errors,
        fw.framing_errors,
        fw.acks_sent,
        fw.nacks_sent,
        fw.watchdog_trips,
        fw.sessions,
        s.faults_to_host.bits_flipped + s.faults_to_robot.bits_flipped,
        s.faults_to_host.bytes_dropped + s.faults_to_robot.bytes_dropped,
        s.faults_to_host.bytes_duplicated + s.faults_to_robot.bytes_duplicated,
        s.stalls,
        s.unplugs,
        s.replugs,
        s.baud_mismatch_bytes,
    );
}
