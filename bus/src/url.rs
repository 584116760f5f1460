//! Parsing and checking LCM provider URLs before liblcm sees them.
//!
//! liblcm only warns (on stderr) about unknown options and silently falls back on bad values; we
//! reject them instead, and we make the multicast TTL explicit: a `udpm://` URL without `ttl`
//! gets `ttl=0`, so packets never leave the host unless the caller asks for it.

use std::fmt;
use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::str::FromStr;

use crate::error::{Error, Result};

/// liblcm's default multicast group.
pub const DEFAULT_UDPM_ADDR: Ipv4Addr = Ipv4Addr::new(239, 255, 76, 67);
/// liblcm's default multicast port.
pub const DEFAULT_UDPM_PORT: u16 = 7667;

/// How a `file://` provider opens its log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileMode {
    /// Play the log back as incoming messages (`mode=r`, the default).
    Read,
    /// Write every published message to a new log (`mode=w`).
    Write,
    /// Append published messages to a log (`mode=a`).
    Append,
}

impl FileMode {
    fn as_str(self) -> &'static str {
        match self {
            FileMode::Read => "r",
            FileMode::Write => "w",
            FileMode::Append => "a",
        }
    }
}

/// A validated LCM provider URL.
///
/// ```
/// use bus::LcmUrl;
/// let u: LcmUrl = "udpm://239.255.76.67:7667".parse().unwrap();
/// assert_eq!(u.to_string(), "udpm://239.255.76.67:7667?ttl=0");
/// assert!("udpm://10.0.0.1:7667".parse::<LcmUrl>().is_err()); // not multicast
/// assert_eq!("memq://".parse::<LcmUrl>().unwrap(), LcmUrl::Memq);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub enum LcmUrl {
    /// UDP multicast.
    Udpm {
        /// The multicast group (224.0.0.0/4).
        addr: Ipv4Addr,
        /// The UDP port.
        port: u16,
        /// Multicast TTL: 0 keeps every packet on this machine.
        ttl: u8,
        /// The socket's receive buffer, bytes (`recv_buf_size=`), if set.
        recv_buf_size: Option<u32>,
    },
    /// In-process queue private to one `Lcm`.
    Memq,
    /// An event log file.
    File {
        /// The event log.
        path: PathBuf,
        /// Read (play back) or write (record).
        mode: FileMode,
        /// Playback speed factor (read mode); `<= 0` plays as fast as possible.
        speed: Option<f64>,
        /// Start playback at this utime (read mode).
        start_timestamp: Option<i64>,
    },
}

impl LcmUrl {
    /// The provider name (`udpm`, `memq`, `file`).
    pub fn provider(&self) -> &'static str {
        match self {
            LcmUrl::Udpm { .. } => "udpm",
            LcmUrl::Memq => "memq",
            LcmUrl::File { .. } => "file",
        }
    }

    /// True for `file://` in read mode: the instance ends when the log does.
    pub fn is_log_playback(&self) -> bool {
        matches!(
            self,
            LcmUrl::File {
                mode: FileMode::Read,
                ..
            }
        )
    }
}

fn invalid(url: &str, reason: impl Into<String>) -> Error {
    Error::InvalidUrl {
        url: url.to_owned(),
        reason: reason.into(),
    }
}

/// Splits `a=1&b=2` into pairs, rejecting empty keys and repeats.
fn parse_options<'a>(url: &str, query: Option<&'a str>) -> Result<Vec<(&'a str, &'a str)>> {
    let mut out: Vec<(&str, &str)> = Vec::new();
    let Some(query) = query else {
        return Ok(out);
    };
    for part in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = part.split_once('=').unwrap_or((part, ""));
        if k.is_empty() {
            return Err(invalid(url, format!("option `{part}` has no name")));
        }
        if out.iter().any(|(seen, _)| *seen == k) {
            return Err(invalid(url, format!("option `{k}` given twice")));
        }
        out.push((k, v));
    }
    Ok(out)
}

fn parse_udpm(url: &str, network: &str, options: &[(&str, &str)]) -> Result<LcmUrl> {
    let (addr_text, port_text) = match network.split_once(':') {
        Some((a, p)) => (a, Some(p)),
        None => (network, None),
    };
    let addr = if addr_text.is_empty() {
        DEFAULT_UDPM_ADDR
    } else {
        Ipv4Addr::from_str(addr_text)
            .map_err(|_| invalid(url, format!("`{addr_text}` is not an IPv4 address")))?
    };
    if !addr.is_multicast() {
        return Err(invalid(
            url,
            format!("{addr} is not a multicast address (224.0.0.0/4)"),
        ));
    }
    let port = match port_text {
        None | Some("") => DEFAULT_UDPM_PORT,
        Some(p) => p
            .parse::<u16>()
            .map_err(|_| invalid(url, format!("port `{p}` is not 0..=65535")))?,
    };
    let mut ttl = 0u8;
    let mut recv_buf_size = None;
    for &(k, v) in options {
        match k {
            "ttl" => {
                ttl = v
                    .parse::<u8>()
                    .map_err(|_| invalid(url, format!("ttl `{v}` is not 0..=255")))?;
            }
            "recv_buf_size" => {
                recv_buf_size =
                    Some(v.parse::<u32>().ok().filter(|n| *n > 0).ok_or_else(|| {
                        invalid(
                            url,
                            format!("recv_buf_size `{v}` is not a positive integer"),
                        )
                    })?);
            }
            other => {
                return Err(invalid(
                    url,
                    format!("unknown udpm option `{other}` (known: ttl, recv_buf_size)"),
                ))
            }
        }
    }
    Ok(LcmUrl::Udpm {
        addr,
        port,
        ttl,
        recv_buf_size,
    })
}

fn parse_file(url: &str, network: &str, options: &[(&str, &str)]) -> Result<LcmUrl> {
    if network.is_empty() {
        return Err(invalid(url, "file:// needs a path"));
    }
    let mut mode = FileMode::Read;
    let mut speed = None;
    let mut start_timestamp = None;
    for &(k, v) in options {
        match k {
            "mode" => {
                mode = match v {
                    "r" => FileMode::Read,
                    "w" => FileMode::Write,
                    "a" => FileMode::Append,
                    _ => return Err(invalid(url, format!("mode `{v}` is not r, w or a"))),
                }
            }
            "speed" => {
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite())
                    .ok_or_else(|| invalid(url, format!("speed `{v}` is not a finite number")))?;
                speed = Some(s);
            }
            "start_timestamp" => {
                start_timestamp = Some(v.parse::<i64>().map_err(|_| {
                    invalid(url, format!("start_timestamp `{v}` is not an integer"))
                })?);
            }
            other => {
                return Err(invalid(
                    url,
                    format!("unknown file option `{other}` (known: mode, speed, start_timestamp)"),
                ))
            }
        }
    }
    Ok(LcmUrl::File {
        path: PathBuf::from(network),
        mode,
        speed,
        start_timestamp,
    })
}

impl FromStr for LcmUrl {
    type Err = Error;

    fn from_str(url: &str) -> Result<Self> {
        if url.contains('\0') {
            return Err(invalid(url, "contains a NUL byte"));
        }
        let (provider, rest) = url
            .split_once("://")
            .ok_or_else(|| invalid(url, "expected provider://network?options"))?;
        let (network, query) = match rest.split_once('?') {
            Some((n, q)) => (n, Some(q)),
            None => (rest, None),
        };
        if query.is_some_and(|q| q.contains('?')) {
            return Err(invalid(url, "more than one `?`"));
        }
        let options = parse_options(url, query)?;
        match provider {
            "udpm" => parse_udpm(url, network, &options),
            "memq" => {
                if !network.is_empty() || !options.is_empty() {
                    return Err(invalid(
                        url,
                        "memq takes no network or options: use `memq://`",
                    ));
                }
                Ok(LcmUrl::Memq)
            }
            "file" => parse_file(url, network, &options),
            other => Err(invalid(
                url,
                format!("provider `{other}` is not supported (udpm, memq, file)"),
            )),
        }
    }
}

impl fmt::Display for LcmUrl {
    /// The canonical form handed to `lcm_create`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LcmUrl::Udpm {
                addr,
                port,
                ttl,
                recv_buf_size,
            } => {
                write!(f, "udpm://{addr}:{port}?ttl={ttl}")?;
                if let Some(n) = recv_buf_size {
                    write!(f, "&recv_buf_size={n}")?;
                }
                Ok(())
            }
            LcmUrl::Memq => f.write_str("memq://"),
            LcmUrl::File {
                path,
                mode,
                speed,
                start_timestamp,
            } => {
                write!(f, "file://{}?mode={}", path.display(), mode.as_str())?;
                if let Some(s) = speed {
                    write!(f, "&speed={s}")?;
                }
                if let Some(t) = start_timestamp {
                    write!(f, "&start_timestamp={t}")?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Result<LcmUrl> {
        s.parse()
    }

    #[test]
    fn udpm_defaults_and_ttl() {
        assert_eq!(
            p("udpm://").unwrap().to_string(),
            "udpm://239.255.76.67:7667?ttl=0"
        );
        assert_eq!(
            p("udpm://239.255.1.2").unwrap().to_string(),
            "udpm://239.255.1.2:7667?ttl=0"
        );
        assert_eq!(
            p("udpm://239.255.1.2:9000?ttl=1&recv_buf_size=2097152")
                .unwrap()
                .to_string(),
            "udpm://239.255.1.2:9000?ttl=1&recv_buf_size=2097152"
        );
    }

    #[test]
    fn udpm_rejects_bad_parts() {
        for bad in [
            "udpm://10.1.2.3:7667",
            "udpm://239.255.76.67:70000",
            "udpm://239.255.76.67:7667?ttl=300",
            "udpm://239.255.76.67:7667?ttl=-1",
            "udpm://239.255.76.67:7667?colour=red",
            "udpm://239.255.76.67:7667?ttl=0&ttl=1",
            "udpm://nonsense:7667",
            "udpm://239.255.76.67:7667?recv_buf_size=0",
        ] {
            assert!(p(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn memq_and_file() {
        assert_eq!(p("memq://").unwrap(), LcmUrl::Memq);
        assert!(p("memq://x").is_err());
        assert!(p("memq://?a=b").is_err());
        let f = p("file:///tmp/x.lcmlog?speed=0&mode=w").unwrap();
        assert_eq!(f.to_string(), "file:///tmp/x.lcmlog?mode=w&speed=0");
        assert!(!f.is_log_playback());
        assert!(p("file:///tmp/x.lcmlog").unwrap().is_log_playback());
        assert!(p("file://").is_err());
        assert!(p("file:///x?mode=q").is_err());
        assert!(p("file:///x?speed=nan").is_err());
    }

    #[test]
    fn other_providers_and_garbage() {
        for bad in [
            "tcpq://localhost:7700",
            "udpm",
            "",
            "memq://\0",
            "udpm://?a?b",
        ] {
            assert!(p(bad).is_err(), "{bad:?} accepted");
        }
    }
}
