//! `shoal log info FILE` and `shoal log dump FILE`: read `.lcmlog` event logs (lcm-logger's format).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use bus::eventlog::LogReader;
use regex::Regex;
use serde_json::json;

use crate::term;
use crate::types::{decode_packet, event_json, TypesArgs};

/// Inspect .lcmlog event logs.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Channels, message counts, types and time span of a log.
    Info {
        file: PathBuf,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        types: TypesArgs,
    },
    /// Every event as a JSON line: utime, channel, type, message.
    Dump {
        file: PathBuf,
        /// Only channels matching this regex (anchored, like LCM subscriptions).
        #[arg(long, value_name = "REGEX")]
        channel: Option<String>,
        #[command(flatten)]
        types: TypesArgs,
    },
}

#[derive(Default)]
struct ChannelInfo {
    count: u64,
    bytes: u64,
    types: BTreeMap<String, u64>,
    undecodable: u64,
    first_utime: i64,
    last_utime: i64,
}

/// Runs `log info` (per channel: count, bytes, types, undecodable, first and last utime, and
/// the bytes skipped or cut off) or `log dump` (every event as a JSON line). Errors when the
/// log cannot be read or the channel regex is invalid.
pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Info { file, json, types } => info(file, json, types),
        What::Dump {
            file,
            channel,
            types,
        } => dump(file, channel, types),
    }
}

fn anchored(re: &str) -> Result<Regex> {
    Regex::new(&format!("^(?:{re})$")).with_context(|| format!("bad channel regex {re:?}"))
}

fn info(file: PathBuf, as_json: bool, types: TypesArgs) -> Result<()> {
    let reg = types.registry()?;
    let mut reader = LogReader::open(&file)?;
    let mut channels: BTreeMap<String, ChannelInfo> = BTreeMap::new();
    let (mut first, mut last, mut total) = (i64::MAX, i64::MIN, 0u64);
    for ev in reader.by_ref() {
        let ev = ev?;
        total += 1;
        first = first.min(ev.utime);
        last = last.max(ev.utime);
        let c = channels
            .entry(ev.channel.clone())
            .or_insert_with(|| ChannelInfo {
                first_utime: ev.utime,
                ..Default::default()
            });
        c.count += 1;
        c.bytes += ev.data.len() as u64;
        c.last_utime = ev.utime;
        match decode_packet(&reg, &ev.data) {
            (Some(ty), _) => *c.types.entry(ty).or_default() += 1,
            (None, _) => c.undecodable += 1,
        }
    }
    let stats = reader.stats();
    let span_s = if total > 0 {
        (last - first) as f64 / 1e6
    } else {
        0.0
    };
    if as_json {
        let chans: Vec<_> = channels
            .iter()
            .map(|(name, c)| {
                json!({
                    "channel": name, "count": c.count, "bytes": c.bytes,
                    "types": c.types, "undecodable": c.undecodable,
                    "first_utime": c.first_utime, "last_utime": c.last_utime,
                })
            })
            .collect();
        let v = json!({
            "file": file.display().to_string(),
            "events": total,
            "first_utime": (total > 0).then_some(first),
            "last_utime": (total > 0).then_some(last),
            "span_s": span_s,
            "skipped_bytes": stats.skipped_bytes,
            "resyncs": stats.resyncs,
            "truncated_tail_bytes": stats.truncated_tail_bytes,
            "channels": chans,
        });
        crate::outln!("{}", term::json_pretty(&v));
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "file:     {}", term::text(&file.display().to_string()))?;
    writeln!(out, "events:   {total}")?;
    if total > 0 {
        writeln!(out, "span:     {span_s:.3} s (utime {first} .. {last})")?;
    }
    if !stats.is_clean() {
        writeln!(
            out,
            "damage:   {} bytes skipped in {} resyncs, {} bytes of truncated tail",
            stats.skipped_bytes, stats.resyncs, stats.truncated_tail_bytes
        )?;
    }
    writeln!(out)?;
    // Channel names come from the log: escaped, so a name cannot drive the terminal.
    let w = channels
        .keys()
        .map(|k| term::text(k).chars().count())
        .max()
        .unwrap_or(7)
        .max(7);
    writeln!(
        out,
        "{:<w$}  {:>8}  {:>10}  {:>8}  type",
        "channel", "count", "bytes", "rate Hz"
    )?;
    for (name, c) in &channels {
        let dur = (c.last_utime - c.first_utime) as f64 / 1e6;
        let hz = if dur > 0.0 && c.count > 1 {
            (c.count - 1) as f64 / dur
        } else {
            0.0
        };
        let name = term::text(name);
        let mut ty: Vec<String> = c.types.keys().map(|t| term::text(t).into_owned()).collect();
        if c.undecodable > 0 {
            ty.push(format!("({} undecodable)", c.undecodable));
        }
        writeln!(
            out,
            "{name:<w$}  {:>8}  {:>10}  {hz:>8.2}  {}",
            c.count,
            c.bytes,
            ty.join(", ")
        )?;
    }
    Ok(())
}

fn dump(file: PathBuf, channel: Option<String>, types: TypesArgs) -> Result<()> {
    let reg = types.registry()?;
    let filter = channel.as_deref().map(anchored).transpose()?;
    let mut reader = LogReader::open(&file)?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for ev in reader.by_ref() {
        let ev = ev?;
        if filter.as_ref().is_some_and(|re| !re.is_match(&ev.channel)) {
            continue;
        }
        let (ty, msg) = decode_packet(&reg, &ev.data);
        let line = term::json(&event_json(ev.utime, &ev.channel, ty.as_deref(), msg));
        if writeln!(out, "{line}").is_err() {
            // Reader went away (e.g. `| head`): stop quietly.
            return Ok(());
        }
    }
    out.flush().ok();
    let stats = reader.stats();
    if !stats.is_clean() {
        eprintln!(
            "shoal log dump: {}: {} bytes skipped in {} resyncs, {} bytes of truncated tail",
            file.display(),
            stats.skipped_bytes,
            stats.resyncs,
            stats.truncated_tail_bytes
        );
    }
    Ok(())
}
