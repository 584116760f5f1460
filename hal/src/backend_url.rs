//! Backend URLs: which backend drives a robot.
//!
//! - `sim://[TARGET][?key=value&...]` — the simulator; `TARGET` and the query are passed
//!   to sim-backend unchanged (e.g. `sim://?robot=0`, `sim://scenarios/tank.toml?robot=1`).
//! - `serial:///dev/ttyUSB0?baud=115200[&obstacles=/dev/rfcomm0]` — hardware over a serial
//!   line, the obstacle link on an optional second device (default baud 115200).
//! - `replay://FILE.lcmlog?robot=N` — play robot `N`'s recorded IMU and obstacle reports;
//!   `FILE` is relative to the working directory unless it starts with `/`
//!   (`replay:///abs/run.lcmlog?robot=0`).
//!
//! Percent-escapes (`%20`) are decoded in paths and values.
//!
//! ```
//! use hal::backend_url::BackendUrl;
//! let url: BackendUrl = "serial:///dev/ttyUSB0?baud=57600&obstacles=/dev/rfcomm0".parse().unwrap();
//! assert_eq!(url.scheme(), "serial");
//! let url: BackendUrl = "replay://logs/run.lcmlog?robot=2".parse().unwrap();
//! assert_eq!(url, BackendUrl::Replay { path: "logs/run.lcmlog".into(), robot_id: 2 });
//! assert!("replay://run.lcmlog".parse::<BackendUrl>().is_err()); // robot= is required
//! ```

use crate::error::{Error, Result};
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

/// Default baud rate of `serial://`.
pub const DEFAULT_BAUD: u32 = 115_200;

/// A parsed backend URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BackendUrl {
    /// The simulator. `target` is what follows `sim://` up to `?`; `query` its parameters
    /// in order, both interpreted by sim-backend.
    Sim {
        /// What follows `sim://` up to `?` (a scenario file, `link`, or empty).
        target: String,
        /// The query's `key=value` pairs, in order, percent-decoded.
        query: Vec<(String, String)>,
    },
    /// Hardware over a serial line.
    Serial {
        /// The controller's serial device (`/dev/ttyUSB0`).
        device: PathBuf,
        /// Its baud rate (default 115200).
        baud: u32,
        /// The obstacle link's device, when it is a separate port (`/dev/rfcomm0`).
        obstacles: Option<PathBuf>,
    },
    /// A recorded log of one robot.
    Replay {
        /// The `.lcmlog` file.
        path: PathBuf,
        /// Whose recorded samples to play.
        robot_id: i32,
    },
}

impl BackendUrl {
    /// Parses a backend URL; see the module docs for the forms.
    pub fn parse(url: &str) -> Result<Self> {
        let bad = |reason: &str| Error::BadUrl {
            url: url.to_string(),
            reason: reason.to_string(),
        };
        let (scheme, rest) = url
            .split_once("://")
            .ok_or_else(|| bad("expected SCHEME://..., schemes: sim, serial, replay"))?;
        let (body, query) = match rest.split_once('?') {
            Some((b, q)) => (b, parse_query(q).map_err(|r| bad(&r))?),
            None => (rest, Vec::new()),
        };
        let body = percent_decode(body).map_err(|r| bad(&r))?;
        match scheme {
            "sim" => Ok(BackendUrl::Sim {
                target: body,
                query,
            }),
            "serial" => {
                if !body.starts_with('/') || body.len() < 2 {
                    return Err(bad(
                        "serial needs an absolute device path: serial:///dev/ttyUSB0",
                    ));
                }
                let mut baud = DEFAULT_BAUD;
                let mut obstacles = None;
                for (k, v) in query {
                    match k.as_str() {
                        "baud" => {
                            baud = v
                                .parse::<u32>()
                                .ok()
                                .filter(|b| (300..=4_000_000).contains(b))
                                .ok_or_else(|| {
                                    bad(&format!("baud `{v}` is not a number in 300..=4000000"))
                                })?;
                        }
                        "obstacles" => {
                            if !v.starts_with('/') {
                                return Err(bad("obstacles= needs an absolute device path"));
                            }
                            obstacles = Some(PathBuf::from(v));
                        }
                        other => {
                            return Err(bad(&format!(
                                "unknown serial parameter `{other}` (known: baud, obstacles)"
                            )))
                        }
                    }
                }
                Ok(BackendUrl::Serial {
                    device: PathBuf::from(body),
                    baud,
                    obstacles,
                })
            }
            "replay" => {
                if body.is_empty() {
                    return Err(bad("replay needs a log file: replay://FILE.lcmlog?robot=N"));
                }
                let mut robot_id = None;
                for (k, v) in query {
                    match k.as_str() {
                        "robot" => {
                            robot_id = Some(v.parse::<i32>().ok().filter(|r| *r >= 0).ok_or_else(
                                || bad(&format!("robot `{v}` is not a non-negative integer")),
                            )?);
                        }
                        other => {
                            return Err(bad(&format!(
                                "unknown replay parameter `{other}` (known: robot)"
                            )))
                        }
                    }
                }
                let robot_id =
                    robot_id.ok_or_else(|| bad("replay needs the robot to play: ?robot=N"))?;
                Ok(BackendUrl::Replay {
                    path: PathBuf::from(body),
                    robot_id,
                })
            }
            other => Err(bad(&format!(
                "unknown scheme `{other}` (known: sim, serial, replay)"
            ))),
        }
    }

    /// The URL scheme: `sim`, `serial` or `replay`.
    pub fn scheme(&self) -> &'static str {
        match self {
            BackendUrl::Sim { .. } => "sim",
            BackendUrl::Serial { .. } => "serial",
            BackendUrl::Replay { .. } => "replay",
        }
    }
}

impl FromStr for BackendUrl {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::parse(s)
    }
}

impl fmt::Display for BackendUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BackendUrl::Sim { target, query } => {
                write!(f, "sim://{target}")?;
                for (i, (k, v)) in query.iter().enumerate() {
                    write!(f, "{}{k}={v}", if i == 0 { '?' } else { '&' })?;
                }
                Ok(())
            }
            BackendUrl::Serial {
                device,
                baud,
                obstacles,
            } => {
                write!(f, "serial://{}?baud={baud}", device.display())?;
                if let Some(o) = obstacles {
                    write!(f, "&obstacles={}", o.display())?;
                }
                Ok(())
            }
            BackendUrl::Replay { path, robot_id } => {
                write!(f, "replay://{}?robot={robot_id}", path.display())
            }
        }
    }
}

fn parse_query(q: &str) -> std::result::Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    for pair in q.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair
            .split_once('=')
            .ok_or_else(|| format!("query parameter `{pair}` has no `=value`"))?;
        if k.is_empty() {
            return Err(format!("query parameter `{pair}` has an empty name"));
        }
        let k = percent_decode(k)?;
        if out.iter().any(|(seen, _): &(String, String)| *seen == k) {
            return Err(format!("query parameter `{k}` given twice"));
        }
        out.push((k, percent_decode(v)?));
    }
    Ok(out)
}

fn percent_decode(s: &str) -> std::result::Result<String, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while let Some(&b) = bytes.get(i) {
        if b == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent-escape at byte {i} of `{s}`"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("`{s}` decodes to invalid UTF-8"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(url: &str) -> String {
        BackendUrl::parse(url).unwrap_err().to_string()
    }

    #[test]
    fn parses_every_form() {
        assert_eq!(
            BackendUrl::parse("serial:///dev/ttyUSB0").unwrap(),
            BackendUrl::Serial {
                device: "/dev/ttyUSB0".into(),
                baud: 115_200,
                obstacles: None
            }
        );
        assert_eq!(
            BackendUrl::parse("serial:///dev/ttyUSB1?baud=57600&obstacles=/dev/rfcomm0").unwrap(),
            BackendUrl::Serial {
                device: "/dev/ttyUSB1".into(),
                baud: 57_600,
                obstacles: Some("/dev/rfcomm0".into())
            }
        );
        assert_eq!(
            BackendUrl::parse("replay:///tmp/a%20b.lcmlog?robot=0").unwrap(),
            BackendUrl::Replay {
                path: "/tmp/a b.lcmlog".into(),
                robot_id: 0
            }
        );
        assert_eq!(
            BackendUrl::parse("sim://world.toml?robot=3&seed=7").unwrap(),
            BackendUrl::Sim {
                target: "world.toml".into(),
                query: vec![("robot".into(), "3".into()), ("seed".into(), "7".into())]
            }
        );
    }

    #[test]
    fn display_round_trips() {
        for u in [
            "sim://?robot=1",
            "serial:///dev/ttyUSB0?baud=115200&obstacles=/dev/rfcomm0",
            "replay://logs/x.lcmlog?robot=4",
        ] {
            let parsed = BackendUrl::parse(u).unwrap();
            assert_eq!(parsed.to_string(), u);
            assert_eq!(BackendUrl::parse(&parsed.to_string()).unwrap(), parsed);
        }
    }

    #[test]
    fn errors_say_what_is_wrong() {
        assert!(err("/dev/ttyUSB0").contains("SCHEME://"));
        assert!(err("tcp://host").contains("unknown scheme `tcp`"));
        assert!(err("serial://dev/ttyUSB0").contains("absolute device path"));
        assert!(err("serial:///dev/ttyUSB0?baud=fast").contains("baud `fast`"));
        assert!(err("serial:///dev/ttyUSB0?baud=0").contains("baud `0`"));
        assert!(err("serial:///dev/ttyUSB0?parity=odd").contains("unknown serial parameter"));
        assert!(err("serial:///dev/ttyUSB0?baud=9600&baud=9600").contains("given twice"));
        assert!(err("replay://x.lcmlog").contains("?robot=N"));
        assert!(err("replay://x.lcmlog?robot=-1").contains("non-negative"));
        assert!(err("replay://?robot=1").contains("needs a log file"));
        assert!(err("replay://x.lcmlog?robot").contains("no `=value`"));
        assert!(err("replay://x%zz.lcmlog?robot=1").contains("percent-escape"));
    }
}
