//! Message types known to the bus tools: shoal's own schemas plus users' `--types DIR`s, decoded
//! with the dynamic codec.

use std::path::PathBuf;

use anyhow::{Context, Result};
use lcm_types::dynamic::TypeRegistry;
use serde_json::{json, Value};

/// `--types DIR` (repeatable): more `.lcm` schemas, added to shoal's own.
///
/// A directory is loaded leniently: a schema file that does not parse, uses what shoal does not
/// support, or needs a type only such a file defines is left out, and each one is named on
/// stderr with the reason, so one bad file (lcm's own `test/types` has a const-sized array)
/// does not make a whole directory unusable. `--strict-types` makes any such file an error.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TypesArgs {
    /// Directory of extra `.lcm` schemas (searched recursively); may be repeated.
    #[arg(long = "types", value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Refuse a --types directory with any schema file that cannot be loaded.
    #[arg(long)]
    pub strict_types: bool,
}

impl TypesArgs {
    /// shoal's registry plus every `--types` directory.
    pub fn registry(&self) -> Result<TypeRegistry> {
        let mut reg = TypeRegistry::shoal();
        for d in &self.dirs {
            let skipped = reg
                .add_dir_lenient(d)
                .with_context(|| format!("loading schemas from --types {}", d.display()))?;
            if self.strict_types && !skipped.is_empty() {
                let list: Vec<String> = skipped
                    .iter()
                    .map(|s| format!("{}: {}", s.path.display(), s.reason))
                    .collect();
                anyhow::bail!(
                    "--types {} (--strict-types): {} schema file(s) cannot be loaded:\n  {}",
                    d.display(),
                    skipped.len(),
                    list.join("\n  ")
                );
            }
            for s in &skipped {
                eprintln!(
                    "warning: --types {}: skipped {}: {}",
                    d.display(),
                    crate::term::text(&s.path.display().to_string()),
                    s.reason
                );
            }
        }
        Ok(reg)
    }
}

/// The default LCM URL: `$LCM_DEFAULT_URL`, else liblcm's own default with `ttl=0`.
pub const DEFAULT_LCM_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// `--lcm-url URL`.
#[derive(clap::Args, Debug, Clone)]
pub struct UrlArgs {
    /// LCM provider URL (udpm://, memq://, file://). A udpm URL without a ttl gets ttl=0.
    #[arg(long, env = "LCM_DEFAULT_URL", default_value = DEFAULT_LCM_URL)]
    pub lcm_url: String,
    /// Allow a udpm ttl above 0 (traffic leaving this host; see docs/security.md).
    #[arg(long)]
    pub allow_network: bool,
    /// Sign everything published and drop unsigned, badly signed and replayed packets: a key
    /// file of at least 16 bytes, mode 600 (docs/security.md).
    // channel-literal: an environment variable, not a channel
    #[arg(long, env = "SHOAL_AUTH_KEY_FILE")]
    pub auth_key: Option<std::path::PathBuf>,
}

/// Decodes one packet into `(type name, JSON)`, or `(None, {"error": ..})` when it cannot.
///
/// A packet that carries a signature trailer ([`bus::auth`]) decodes like its payload (LCM
/// decoders ignore trailing bytes; shoal's are strict, so the trailer is recognised by its magic
/// and set aside): without the key, the tools show signed traffic but cannot vouch for it.
pub fn decode_packet(reg: &TypeRegistry, data: &[u8]) -> (Option<String>, Value) {
    match reg.decode(data) {
        Ok((ty, v)) => (Some(ty), v),
        Err(e) => match bus::auth::signed_payload(data).map(|p| reg.decode(p)) {
            Some(Ok((ty, v))) => (Some(ty), v),
            _ => (None, json!({ "error": e.to_string(), "bytes": data.len() })),
        },
    }
}

/// One JSON line as printed by `shoal echo` and `shoal log dump`.
pub fn event_json(utime: i64, channel: &str, ty: Option<&str>, message: Value) -> Value {
    json!({ "utime": utime, "channel": channel, "type": ty, "message": message })
}

#[cfg(test)]
mod tests {
    use super::decode_packet;
    use lcm_types::channels;
    use lcm_types::dynamic::TypeRegistry;
    use lcm_types::shoal::Goal;
    use lcm_types::Message;

    #[test]
    fn signed_packets_decode_like_their_payload() {
        let reg = TypeRegistry::shoal();
        let plain = Goal {
            utime: 3,
            ..Default::default()
        }
        .encode()
        .unwrap();
        let key = bus::auth::AuthKey::from_bytes(&[1; 32]).unwrap();
        let signed = bus::auth::Signer::new(key, 1).sign(channels::GOAL.name(), &plain, 1);
        assert_eq!(decode_packet(&reg, &signed), decode_packet(&reg, &plain));
        assert_eq!(
            decode_packet(&reg, &plain).0.as_deref(),
            Some("shoal.goal_t")
        );
        // Other trailing bytes are still an error.
        let mut junk = plain.clone();
        junk.extend_from_slice(&[0; 32]);
        assert_eq!(decode_packet(&reg, &junk).0, None);
    }
}
