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
//! `sim://link?robot=N[&stale_ms=MS]` is robot `N` (its id) of a simulator running in another
//! process (`shoal sim`), reached over the caller's LCM bus ([`SimUrl::open_link`],
//! [`crate::link`]); `stale_ms` is the IMU stale timeout (default 100). A config file named
//! `link` is `sim://./link`.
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
    /// `robot`: the robot's index in the world (default 0); for `sim://link`, its id.
    pub robot: usize,
    /// The config file, from the URL's target or `config=` (none: built-in defaults).
    pub config: Option<PathBuf>,
    /// `seed`: replaces the config's seed.
    pub seed: Option<u64>,
    /// `robots`, 1..=10000: replaces the config's robots by that many on a 1.5 m grid.
    pub num_robots: Option<usize>,
    /// `advance=self`: the backend steps the world itself at each `advance_to`; false
    /// (`external`, the default): a lockstep runner steps it.
    pub self_advancing: bool,
    /// `sim://link`: the world is in another process.
    pub link: bool,
    /// `stale_ms` of a link, ms.
    pub stale_ms: Option<u64>,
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
        if path == "link" {
            out.link = true;
        } else if !path.is_empty() {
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
                "stale_ms" => {
                    let ms: u64 = v.parse().map_err(|_| bad("not a number of ms"))?;
                    if ms == 0 || ms > 3_600_000 {
                        return Err(bad("must be 1..=3600000"));
                    }
                    out.stale_ms = Some(ms);
                }
                _ => return Err(Error::Url(format!("unknown key {k:?} in {url:?}"))),
            }
        }
        if out.link
            && (out.config.is_some()
                || out.seed.is_some()
                || out.num_robots.is_some()
                || out.self_advancing)
        {
            return Err(Error::Url(format!(
                "{url:?}: sim://link takes only robot and stale_ms (the world is in the sim process)"
            )));
        }
        if !out.link && out.stale_ms.is_some() {
            return Err(Error::Url(format!(
                "{url:?}: stale_ms is only for sim://link"
            )));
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
        if self.link {
            return Err(Error::Url(
                "sim://link needs the caller's bus: use SimUrl::open_link".into(),
            ));
        }
        let world = shared(World::new(self.load_config()?)?);
        Ok(SimRobot::new(world, self.robot)?.self_advancing(self.self_advancing))
    }
}

impl SimUrl {
    /// Opens a `sim://link` URL on `lcm` (the robot process's bus).
    pub fn open_link(&self, lcm: std::sync::Arc<bus::Lcm>) -> Result<crate::link::SimLink> {
        if !self.link {
            return Err(Error::Url("not a sim://link URL".into()));
        }
        let robot_id = i32::try_from(self.robot)
            .map_err(|_| Error::Url(format!("robot {} does not fit an int32", self.robot)))?;
        let mut cfg = crate::link::LinkConfig::new(robot_id);
        if let Some(ms) = self.stale_ms {
            cfg.stale_timeout_us = i64::try_from(ms).unwrap_or(i64::MAX / 1000) * 1000;
        }
        crate::link::SimLink::open(lcm, cfg)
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
        let l = SimUrl::parse("sim://link?robot=2&stale_ms=250").unwrap();
        assert!(l.link && l.config.is_none());
        assert_eq!((l.robot, l.stale_ms), (2, Some(250)));
        assert!(l.open().is_err());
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
            "sim://link?robot=1&seed=3",
            "sim://link?advance=self",
            "sim://?stale_ms=100",
            "sim://link?stale_ms=0",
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
