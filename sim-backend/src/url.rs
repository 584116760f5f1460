//! `sim://` backend URLs: which robot of which simulated world a driver should drive.
//!
//! Form: `sim://[CONFIG_PATH]?robot=N[&config=PATH][&seed=S][&robots=K][&advance=self|external]`
//! (hal's `BackendUrl` passes target and query through unchanged).
//! - `CONFIG_PATH` or `config`: a [`crate::SimConfig`] TOML file (`sim://scenarios/tank.toml`
//!   is relative, `sim:///abs/tank.toml` absolute; percent-encoding allowed; default:
//!   built-in defaults). Giving both is an error;
//! - `robot`: robot index (default 0);
//! - `seed`: overrides the config's seed;
//! - `robots`: replaces the config's robots by K robots on a 1.5 m grid;
//! - `advance`: `self` makes the backend step the world itself (a single driver, no
//!   runner); `external` (default) leaves stepping to a lockstep runner.
//!
//! ```
//! use sim_backend::SimUrl;
//! let u = SimUrl::parse("sim://?robot=2&seed=9&advance=self").unwrap();
//! assert_eq!((u.robot, u.seed, u.self_advancing), (2, Some(9), true));
//! assert!(SimUrl::parse("serial:///dev/ttyUSB0").is_err());
//! assert!(SimUrl::parse("sim://?robot=-1").is_err());
//! ```

use crate::config::SimConfig;
use crate::error::{Error, Result};
use crate::hal_impl::{shared, SimRobot};
use crate::world::World;
use std::path::PathBuf;

/// A parsed `sim://` URL.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SimUrl {
    pub robot: usize,
    pub config: Option<PathBuf>,
    pub seed: Option<u64>,
    pub num_robots: Option<usize>,
    pub self_advancing: bool,
}

fn percent_decode(s: &str) -> Result<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match bytes.get(i) {
            Some(b'%') => {
                let hex = s
                    .get(i + 1..i + 3)
                    .ok_or_else(|| Error::Url(format!("truncated escape in {s:?}")))?;
                let b = u8::from_str_radix(hex, 16)
                    .map_err(|_| Error::Url(format!("bad escape %{hex} in {s:?}")))?;
                out.push(b);
                i += 3;
            }
            Some(b'+') => {
                out.push(b' ');
                i += 1;
            }
            Some(b) => {
                out.push(*b);
                i += 1;
            }
            None => break,
        }
    }
    String::from_utf8(out).map_err(|_| Error::Url(format!("{s:?} is not UTF-8")))
}

impl SimUrl {
    /// Parses a `sim://` URL. Unknown keys are errors (a typo should not be ignored).
    pub fn parse(url: &str) -> Result<Self> {
        let rest = url
            .strip_prefix("sim://")
            .or_else(|| url.strip_prefix("sim:"))
            .ok_or_else(|| Error::Url(format!("{url:?} is not a sim:// URL")))?;
        let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
        let mut out = SimUrl::default();
        if !path.is_empty() {
            out.config = Some(PathBuf::from(percent_decode(path)?));
        }
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            let v = percent_decode(v)?;
            let bad = |what: &str| Error::Url(format!("{k}={v:?}: {what}"));
            match k {
                "robot" => out.robot = v.parse().map_err(|_| bad("not a robot index"))?,
                "config" => {
                    if v.is_empty() {
                        return Err(bad("empty path"));
                    }
                    if out.config.is_some() {
                        return Err(bad("config given twice (target and key)"));
                    }
                    out.config = Some(PathBuf::from(v));
                }
                "seed" => out.seed = Some(v.parse().map_err(|_| bad("not a u64"))?),
                "robots" => {
                    let n: usize = v.parse().map_err(|_| bad("not a count"))?;
                    if n == 0 || n > 10_000 {
                        return Err(bad("must be 1..=10000"));
                    }
                    out.num_robots = Some(n);
                }
                "advance" => {
                    out.self_advancing = match v.as_str() {
                        "self" => true,
                        "external" => false,
                        _ => return Err(bad("expected self or external")),
                    }
                }
                _ => return Err(Error::Url(format!("unknown key {k:?} in {url:?}"))),
            }
        }
        Ok(out)
    }

    /// The config this URL describes (file or defaults, with overrides applied), validated.
    pub fn load_config(&self) -> Result<SimConfig> {
        let mut cfg = match &self.config {
            Some(p) => SimConfig::from_file(p)?,
            None => SimConfig::default(),
        };
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        if let Some(n) = self.num_robots {
            cfg = cfg.with_grid_robots(n, 1.5);
        }
        cfg.validate()?;
        if self.robot >= cfg.robots.len() {
            return Err(Error::NoSuchRobot(self.robot));
        }
        Ok(cfg)
    }

    /// Builds a fresh world from the URL and returns the robot's backend. For several
    /// drivers sharing one world, build the world once and use [`SimRobot::new`] instead.
    pub fn open(&self) -> Result<SimRobot> {
        let world = shared(World::new(self.load_config()?)?);
        Ok(SimRobot::new(world, self.robot)?.self_advancing(self.self_advancing))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_all_keys() {
        assert_eq!(SimUrl::parse("sim://").unwrap(), SimUrl::default());
        let u =
            SimUrl::parse("sim://?robot=1&config=%2Ftmp%2Fa%20b.toml&robots=5&advance=external")
                .unwrap();
        assert_eq!(u.config, Some(PathBuf::from("/tmp/a b.toml")));
        assert_eq!(u.num_robots, Some(5));
        assert!(!u.self_advancing);
        let t = SimUrl::parse("sim://scenarios/tank.toml?robot=1").unwrap();
        assert_eq!(t.config, Some(PathBuf::from("scenarios/tank.toml")));
        let a = SimUrl::parse("sim:///abs/tank.toml").unwrap();
        assert_eq!(a.config, Some(PathBuf::from("/abs/tank.toml")));
    }

    #[test]
    fn bad_urls_are_errors() {
        for bad in [
            "sim://?robot=x",
            "sim://?robto=1",
            "sim://?config=%zz",
            "sim://?config=%2",
            "sim://?robots=0",
            "sim://?advance=maybe",
            "sim://a.toml?config=b.toml",
            "udpm://239.255.76.67:7667",
        ] {
            assert!(SimUrl::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn open_checks_the_robot_index() {
        assert!(SimUrl::parse("sim://?robot=3").unwrap().open().is_err());
        assert!(SimUrl::parse("sim://?robot=3&robots=4")
            .unwrap()
            .open()
            .is_ok());
        assert!(SimUrl::parse("sim://?config=/nonexistent/x.toml")
            .unwrap()
            .open()
            .is_err());
    }
}
