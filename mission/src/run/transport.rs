//! The mission's bus: publish, then collect what was delivered, in publish order.
//!
//! - `memq://` (default): a real liblcm instance in manual dispatch mode with one `.*`
//!   subscription; [`Transport::collect`] dispatches (`Lcm::drain`) and takes every delivered
//!   message. Nothing else can publish on it, so delivery is deterministic.
//! - `udpm://...?ttl=0`: every message is also published on the multicast bus (for lcm-spy,
//!   `shoal spy`, lcm-logger), but delivery inside the run stays in-process, in publish order:
//!   multicast loop-back timing never enters the lockstep. Only `ttl=0` is accepted. With a
//!   team key ([`Transport::open_keyed`]) what goes out is signed (`bus::auth`), so keyed
//!   listeners take it and nobody else's packets look like the run's.

use crate::Context;
use bus::{Lcm, LcmUrl, Subscription};

/// Capacity of the recorder's subscription, messages per collect.
const QUEUE_CAPACITY: usize = 1 << 20;

/// See the module docs.
pub enum Transport {
    /// `memq://`: delivery is liblcm's own, dispatched by [`Transport::collect`].
    Memq {
        /// The bus, in manual dispatch mode.
        lcm: Lcm,
        /// One `.*` subscription that takes every message delivered on `lcm`.
        sub: Subscription<Vec<u8>>,
    },
    /// `udpm://...?ttl=0`: published on the multicast bus, delivered from a local copy.
    Udpm {
        /// The multicast bus (manual dispatch, signing with the team key if one is given);
        /// only published on, never read.
        lcm: Lcm,
        /// Every message published since the last collect, (channel, bytes) in publish order.
        local: Vec<(String, Vec<u8>)>,
    },
}

impl Transport {
    /// Opens `url` (`memq://` or `udpm://...`).
    pub fn open(url: &str) -> crate::Result<Self> {
        Self::open_keyed(url, None)
    }

    /// [`Transport::open`], signing what a `udpm://` transport publishes with `key` (the
    /// in-process `memq://` bus has no outside to guard).
    pub fn open_keyed(url: &str, key: Option<bus::auth::AuthKey>) -> crate::Result<Self> {
        let parsed: LcmUrl = url.parse().with_context(|| format!("LCM URL {url}"))?;
        match parsed {
            LcmUrl::Memq => {
                let lcm = Lcm::new_manual(url).context("opening memq:// bus")?;
                let sub = lcm.subscribe_raw(".*", QUEUE_CAPACITY)?;
                Ok(Transport::Memq { lcm, sub })
            }
            LcmUrl::Udpm { ttl, .. } => {
                if ttl != 0 {
                    fail!(
                        Run,
                        "--lcm-url {url}: only ttl=0 is allowed (traffic must stay on this host)"
                    );
                }
                let mut builder = Lcm::builder(&parsed.to_string()).manual();
                if let Some(key) = key {
                    // One sender per run; the id only has to differ from the listeners'.
                    builder = builder.auth(key, std::process::id());
                }
                let lcm = builder
                    .build()
                    .with_context(|| format!("opening LCM bus {parsed}"))?;
                Ok(Transport::Udpm {
                    lcm,
                    local: Vec::new(),
                })
            }
            LcmUrl::File { .. } => fail!(
                Run,
                "--lcm-url {url}: use memq:// or udpm://...?ttl=0 (the run writes its own log)"
            ),
        }
    }

    /// Publishes one message.
    pub fn publish(&mut self, channel: &str, data: &[u8]) -> crate::Result<()> {
        match self {
            Transport::Memq { lcm, .. } => lcm.publish_raw(channel, data)?,
            Transport::Udpm { lcm, local } => {
                lcm.publish_raw(channel, data)
                    .with_context(|| format!("publishing {channel} on udpm"))?;
                local.push((channel.to_owned(), data.to_vec()));
            }
        }
        Ok(())
    }

    /// Appends everything delivered since the last call to `out`, in publish order.
    pub fn collect(&mut self, out: &mut Vec<(String, Vec<u8>)>) -> crate::Result<()> {
        match self {
            Transport::Memq { lcm, sub } => {
                lcm.drain()?;
                out.extend(sub.try_iter().map(|m| (m.channel, m.msg)));
                let dropped = sub.stats().dropped;
                if dropped > 0 {
                    fail!(
                        Run,
                        "memq bus dropped {dropped} messages (queue of {QUEUE_CAPACITY} full)"
                    );
                }
            }
            Transport::Udpm { local, .. } => out.append(local),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memq_delivers_in_publish_order() {
        let mut t = Transport::open("memq://").unwrap();
        for i in 0..100u8 {
            t.publish(if i % 2 == 0 { "A" } else { "B_1" }, &[i])
                .unwrap();
        }
        let mut out = Vec::new();
        t.collect(&mut out).unwrap();
        assert_eq!(out.len(), 100);
        assert!(out.iter().enumerate().all(|(i, (_, d))| d[0] as usize == i));
        out.clear();
        t.collect(&mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn udpm_needs_ttl_zero_and_file_is_refused() {
        let e = Transport::open("udpm://239.255.76.67:7667?ttl=1")
            .err()
            .unwrap();
        assert!(e.to_string().contains("ttl=0"), "{e}");
        assert!(Transport::open("file:///tmp/x.lcmlog?mode=w").is_err());
    }
}
