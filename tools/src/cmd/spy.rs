//! `shoal spy`: a terminal monitor of LCM traffic (channels, type, rate, bandwidth, drops, last
//! message as JSON), and `shoal spy --gui`, which starts Debian's real lcm-spy with shoal's types.

use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use bus::Lcm;
use serde_json::{json, Value};

use crate::spyjar;
use crate::term::text;
use crate::types::{decode_packet, TypesArgs, UrlArgs};

/// Monitor LCM traffic in the terminal (or start lcm-spy with --gui).
#[derive(clap::Args)]
pub struct Args {
    /// Print one snapshot after SECS seconds (default 2) and exit.
    #[arg(long, value_name = "SECS", num_args = 0..=1, default_missing_value = "2", value_parser = super::num::parse_seconds_or_zero)]
    once: Option<f64>,
    /// With --once: print the snapshot as one JSON object.
    #[arg(long)]
    json: bool,
    /// Only channels matching this regex.
    #[arg(long, default_value = ".*")]
    channel: String,
    /// Start Debian's lcm-spy (Java) with a types jar built from shoal's and --types schemas.
    #[arg(long, conflicts_with_all = ["once", "json"])]
    gui: bool,
    /// With --gui: build (or find) the types jar, print its path and exit.
    #[arg(long, requires = "gui")]
    print_jar: bool,
    #[command(flatten)]
    url: UrlArgs,
    #[command(flatten)]
    types: TypesArgs,
}

/// Rates are computed over this trailing window.
const WINDOW: Duration = Duration::from_secs(2);

struct Chan {
    ty: Option<String>,
    count: u64,
    undecodable: u64,
    recent: VecDeque<(Instant, usize)>,
    last: Value,
}

impl Chan {
    fn rate(&self, now: Instant) -> (f64, f64) {
        let span = self
            .recent
            .front()
            .map(|(t, _)| now.duration_since(*t).as_secs_f64())
            .unwrap_or(0.0)
            .max(WINDOW.as_secs_f64().min(0.5));
        let n = self.recent.len() as f64;
        let bytes: usize = self.recent.iter().map(|(_, b)| b).sum();
        (n / span, bytes as f64 / span)
    }
}

/// Redraws the channel table every second until killed, or prints one snapshot (table or JSON)
/// after `--once` seconds; with `--gui` builds (or finds) the types jar and starts lcm-spy, or
/// prints the jar's path with `--print-jar`. Errors when the bus does not open, and with
/// `--gui` when the jar cannot be built, there is no display, or lcm-spy fails.
pub fn run(a: Args) -> Result<()> {
    if a.gui {
        return gui(&a);
    }
    let reg = a.types.registry()?;
    let lcm = crate::net::open_lcm(
        &a.url.lcm_url,
        a.url.allow_network,
        a.url.auth_key.as_deref(),
    )?;
    let sub = lcm.subscribe_raw(&a.channel, 100_000)?;
    let mut chans: BTreeMap<String, Chan> = BTreeMap::new();
    let start = Instant::now();
    let until = a
        .once
        .map(|s| start + Duration::from_secs_f64(s.clamp(0.0, 86_400.0)));
    let mut next_draw = start + Duration::from_secs(1);
    loop {
        let now = Instant::now();
        if until.is_some_and(|u| now >= u) {
            break;
        }
        let wait = Duration::from_millis(100);
        if let Ok(rx) = sub.recv_timeout(wait) {
            let now = Instant::now();
            let (ty, msg) = decode_packet(&reg, &rx.msg);
            let c = chans.entry(rx.channel.clone()).or_insert_with(|| Chan {
                ty: None,
                count: 0,
                undecodable: 0,
                recent: VecDeque::new(),
                last: Value::Null,
            });
            c.count += 1;
            if ty.is_none() {
                c.undecodable += 1;
            } else {
                c.ty = ty;
            }
            c.last = msg;
            c.recent.push_back((now, rx.msg.len()));
        }
        let now = Instant::now();
        for c in chans.values_mut() {
            while c
                .recent
                .front()
                .is_some_and(|(t, _)| now.duration_since(*t) > WINDOW)
            {
                c.recent.pop_front();
            }
        }
        if until.is_none() && now >= next_draw {
            next_draw = now + Duration::from_secs(1);
            let mut out = std::io::stdout().lock();
            // Clear the screen and home the cursor, then draw.
            write!(out, "\x1b[2J\x1b[H")?;
            draw(&mut out, &chans, &lcm, now, &a.url.lcm_url)?;
            out.flush()?;
        }
    }
    let now = Instant::now();
    let mut out = std::io::stdout().lock();
    if a.json {
        let stats = lcm.stats();
        let list: Vec<Value> = chans
            .iter()
            .map(|(name, c)| {
                let (hz, bps) = c.rate(now);
                let s = stats.channel(name);
                json!({
                    "channel": name, "type": c.ty, "count": c.count, "hz": hz,
                    "bytes_per_s": bps, "dropped": s.dropped, "undecodable": c.undecodable,
                    "last": c.last,
                })
            })
            .collect();
        let v = json!({ "lcm_url": a.url.lcm_url, "seconds": now.duration_since(start).as_secs_f64(), "channels": list });
        writeln!(out, "{}", crate::term::json(&v))?;
    } else {
        draw(&mut out, &chans, &lcm, now, &a.url.lcm_url)?;
    }
    Ok(())
}

fn draw(
    out: &mut impl Write,
    chans: &BTreeMap<String, Chan>,
    lcm: &Lcm,
    now: Instant,
    url: &str,
) -> Result<()> {
    let stats = lcm.stats();
    writeln!(out, "shoal spy on {}: {} channels", text(url), chans.len())?;
    // Channel names and messages come from the bus: escaped, so they cannot drive the terminal.
    let w = chans
        .keys()
        .map(|k| text(k).chars().count())
        .max()
        .unwrap_or(7)
        .max(7);
    writeln!(
        out,
        "{:<w$}  {:<26}  {:>8}  {:>8}  {:>10}  {:>6}  {:>6}",
        "channel", "type", "msgs", "Hz", "kB/s", "drops", "errors"
    )?;
    for (name, c) in chans {
        let (hz, bps) = c.rate(now);
        let shown = text(name);
        writeln!(
            out,
            "{shown:<w$}  {:<26}  {:>8}  {hz:>8.1}  {:>10.2}  {:>6}  {:>6}",
            text(c.ty.as_deref().unwrap_or("?")),
            c.count,
            bps / 1000.0,
            stats.channel(name).dropped,
            c.undecodable
        )?;
    }
    writeln!(out)?;
    for (name, c) in chans {
        let mut s = crate::term::json(&c.last);
        if s.len() > 400 {
            let mut cut = 400;
            while !s.is_char_boundary(cut) {
                cut -= 1;
            }
            s.truncate(cut);
            s.push_str(" ...");
        }
        writeln!(out, "{}: {s}", text(name))?;
    }
    Ok(())
}

fn gui(a: &Args) -> Result<()> {
    crate::net::check_url(&a.url.lcm_url, a.url.allow_network)?;
    let schemas = spyjar::collect_schemas(&a.types.dirs)?;
    let jar = spyjar::build_types_jar(&schemas, &spyjar::default_cache_root())?;
    if jar.built {
        tracing::info!(jar = %jar.path.display(), "built the lcm-spy types jar");
    }
    if a.print_jar {
        crate::outln!("{}", jar.path.display());
        return Ok(());
    }
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        bail!(
            "lcm-spy needs a display (DISPLAY is not set); the types jar is at {}",
            jar.path.display()
        );
    }
    let status = spyjar::lcm_spy_command(&jar.path, Some(&a.url.lcm_url))
        .status()
        .context("starting java for lcm-spy (install default-jre)")?;
    if !status.success() {
        bail!("lcm-spy exited with {status}");
    }
    Ok(())
}
