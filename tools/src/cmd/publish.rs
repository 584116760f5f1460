//! `shoal pub CHANNEL TYPE JSON`: encode a message from JSON with the dynamic codec and publish it.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use crate::types::{TypesArgs, UrlArgs};

/// Publish a message given as JSON.
#[derive(clap::Args)]
pub struct Args {
    /// Channel to publish on.
    channel: String,
    /// LCM type, e.g. `shoal.goal_t`.
    #[arg(value_name = "TYPE")]
    type_name: String,
    /// The message as JSON (every field; floats may be "NaN", "Infinity", "-Infinity").
    json: String,
    /// Publish repeatedly at this rate, Hz.
    #[arg(long, value_name = "HZ", value_parser = super::num::parse_rate)]
    rate: Option<f64>,
    /// Number of messages to publish (default 1, or unlimited with --rate).
    #[arg(long)]
    count: Option<u64>,
    #[command(flatten)]
    url: UrlArgs,
    #[command(flatten)]
    types: TypesArgs,
}

/// Encodes the JSON message as `TYPE` and publishes it `--count` times (default once, or
/// forever with `--rate`), paced against the start time at `--rate`. Errors on invalid JSON, a
/// type or field the registry cannot encode, or a bus that does not open.
pub fn run(a: Args) -> Result<()> {
    let reg = a.types.registry()?;
    let value: serde_json::Value =
        serde_json::from_str(&a.json).context("the message argument is not valid JSON")?;
    let data = reg
        .encode(&a.type_name, &value)
        .with_context(|| format!("encoding {} from JSON", a.type_name))?;
    let period = match a.rate {
        Some(hz) if hz.is_finite() && hz > 0.0 => Some(Duration::from_secs_f64(1.0 / hz)),
        Some(hz) => bail!("--rate must be a positive number of Hz, got {hz}"),
        None => None,
    };
    let count = a
        .count
        .unwrap_or(if period.is_some() { u64::MAX } else { 1 });
    let lcm = crate::net::open_lcm(
        &a.url.lcm_url,
        a.url.allow_network,
        a.url.auth_key.as_deref(),
    )?;
    let start = Instant::now();
    for i in 0..count {
        lcm.publish_raw(&a.channel, &data)?;
        if i + 1 < count {
            if let Some(p) = period {
                // Pace against the start time so the rate does not drift.
                let due = start + p.saturating_mul(u32::try_from(i + 1).unwrap_or(u32::MAX));
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
        }
    }
    Ok(())
}
