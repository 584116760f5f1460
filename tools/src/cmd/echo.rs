//! `shoal echo CHANNEL_REGEX`: print decoded messages as JSON lines.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::Result;

use crate::types::{decode_packet, event_json, TypesArgs, UrlArgs};

/// Print decoded messages on matching channels as JSON lines.
#[derive(clap::Args)]
pub struct Args {
    /// Channel regex (anchored, like LCM subscriptions), e.g. `SHOAL_POSE_.*`.
    channel: String,
    /// Exit after this many messages.
    #[arg(long)]
    count: Option<u64>,
    /// Exit after this many seconds (with an error if `--count` was not reached).
    #[arg(long, value_name = "SECS", value_parser = super::num::parse_seconds)]
    timeout: Option<f64>,
    #[command(flatten)]
    url: UrlArgs,
    #[command(flatten)]
    types: TypesArgs,
}

/// Prints every message on the matching channels as one JSON line (receive utime, channel,
/// type, message; undecodable ones as an error object) until `--count` messages or
/// `--timeout`, else until killed. Errors when the bus or the subscription does not open, and
/// when the timeout passes before `--count` messages; a closed stdout ends it quietly.
pub fn run(a: Args) -> Result<()> {
    let reg = a.types.registry()?;
    let lcm = crate::net::open_lcm(
        &a.url.lcm_url,
        a.url.allow_network,
        a.url.auth_key.as_deref(),
    )?;
    let sub = lcm.subscribe_raw(&a.channel, 10_000)?;
    let deadline = a
        .timeout
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    let mut seen = 0u64;
    let mut out = std::io::stdout().lock();
    while a.count.is_none_or(|n| seen < n) {
        let wait = match deadline {
            Some(d) => match d.checked_duration_since(Instant::now()) {
                Some(left) => left.min(Duration::from_millis(200)),
                None => break,
            },
            None => Duration::from_millis(200),
        };
        let Ok(rx) = sub.recv_timeout(wait) else {
            continue;
        };
        let (ty, msg) = decode_packet(&reg, &rx.msg);
        let line = crate::term::json(&event_json(rx.recv_utime, &rx.channel, ty.as_deref(), msg));
        if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
            return Ok(());
        }
        seen += 1;
    }
    if let Some(n) = a.count {
        if seen < n {
            anyhow::bail!("timed out after {seen} of {n} messages on {}", a.channel);
        }
    }
    Ok(())
}
