//! Network safety: a shoal command keeps its LCM traffic on this host unless told otherwise.
//!
//! A `udpm://` URL with `ttl` above 0 lets multicast leave the host (and LCM has no
//! authentication: any host that hears it can publish back). Every command that opens a bus
//! goes through [`open_lcm`], which refuses such a URL unless the user passed
//! `--allow-network`. `shoal run` and `shoal sim` never allow it (a simulation has no business
//! on a network). See `docs/security.md`.

use std::path::Path;

use anyhow::{bail, Context};
use bus::auth::AuthKey;
use bus::{Lcm, LcmUrl};

/// Refuses `url` if it is `udpm://` with a ttl above 0 and `allow_network` is false.
pub fn check_url(url: &str, allow_network: bool) -> anyhow::Result<()> {
    let parsed: LcmUrl = url.parse().with_context(|| format!("LCM URL {url}"))?;
    if let LcmUrl::Udpm { ttl, .. } = parsed {
        if ttl > 0 && !allow_network {
            bail!(
                "--lcm-url {url}: ttl={ttl} lets LCM traffic leave this host; shoal refuses a \
                 udpm ttl above 0 unless --allow-network is given (docs/security.md)"
            );
        }
    }
    Ok(())
}

/// Opens the bus at `url` after [`check_url`]. With `auth_key` (a key file, see
/// [`bus::auth`]) everything published is signed and unsigned, badly signed and replayed
/// packets are dropped and counted on every subscription.
pub fn open_lcm(url: &str, allow_network: bool, auth_key: Option<&Path>) -> anyhow::Result<Lcm> {
    check_url(url, allow_network)?;
    let mut builder = Lcm::builder(url);
    if let Some(path) = auth_key {
        let key = AuthKey::from_file(path)?;
        builder = builder.auth(key, process_token());
        tracing::info!(key_file = %path.display(), "bus traffic signed and verified");
    }
    builder
        .build()
        .with_context(|| format!("opening LCM bus {url}"))
}

/// An id for this process: its pid mixed with the clock, so two processes (also on two hosts)
/// are unlikely to share one. It is the bus sender id (two senders with one id would read each
/// other's packets as replays) and `shoal formation`'s source id.
pub fn process_token() -> u32 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    std::process::id().rotate_left(16) ^ nanos
}

#[cfg(test)]
mod tests {
    use super::check_url;

    #[test]
    fn ttl_above_zero_needs_allow_network() {
        for url in [
            "udpm://239.255.76.67:7667?ttl=0",
            "udpm://239.255.76.67:7667",
            "memq://",
        ] {
            check_url(url, false).unwrap();
        }
        let e = check_url("udpm://239.255.76.67:7667?ttl=5", false).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("ttl=5") && msg.contains("--allow-network"),
            "{msg}"
        );
        check_url("udpm://239.255.76.67:7667?ttl=5", true).unwrap();
        assert!(check_url("nonsense://x", true).is_err());
    }
}
