//! Backend URL -> boxed backend: the only place that knows every backend.

use crate::Context;
use hal::backend::{boxed, DynBackend};
use hal::backend_url::BackendUrl;

/// An opened backend and where its time starts.
pub struct Opened {
    /// The backend, boxed and type-erased, ready for a driver.
    pub backend: DynBackend,
    /// The backend's own time origin, µs: `Some(0)` for a fresh simulated world, the first
    /// logged sample for a replay; `None` when the backend lives in host time (hardware).
    pub time_origin_utime: Option<i64>,
}

/// Opens the backend a URL names (`sim://`, `serial://`, `replay://`).
///
/// `serial://` connects and handshakes here (`serial_backend::open`), failing clearly when the
/// robot is not there.
pub fn open(url: &str) -> crate::Result<DynBackend> {
    Ok(open_with_origin(url)?.backend)
}

/// Like [`open`], also telling where the backend's time starts.
pub fn open_with_origin(url: &str) -> crate::Result<Opened> {
    let parsed = BackendUrl::parse(url)?;
    match &parsed {
        BackendUrl::Sim { .. } => {
            let sim = sim_backend::SimUrl::parse(url)
                .with_context(|| format!("parsing sim backend URL {url}"))?;
            let robot = sim
                .open()
                .with_context(|| format!("opening sim backend {url}"))?;
            Ok(Opened {
                backend: boxed(robot),
                time_origin_utime: Some(0),
            })
        }
        BackendUrl::Serial {
            device,
            baud,
            obstacles,
        } => Ok(Opened {
            backend: serial_backend::open(device, *baud, obstacles.as_deref())?,
            time_origin_utime: None,
        }),
        BackendUrl::Replay { path, robot_id } => {
            let replay = driver::replay::ReplayBackend::open(path, *robot_id)?;
            let stats = replay.stats();
            ensure!(
                stats.imu_samples > 0,
                Log,
                "{url}: the log holds no IMU samples for robot {robot_id} (channel \
                 SHOAL_IMU_{robot_id}; {stats}): a driver on it would sit idle for the whole run"
            );
            tracing::info!(url, %stats, "replay log loaded");
            let origin = replay.time_span().map_or(0, |(first, _)| first);
            Ok(Opened {
                backend: boxed(replay),
                time_origin_utime: Some(origin),
            })
        }
    }
}

/// Like [`open_with_origin`], for a process that has a bus: `sim://link?robot=N` (a robot of
/// `shoal sim` in another process) is opened on `lcm`; every other URL as without one.
pub fn open_on_bus(url: &str, lcm: &std::sync::Arc<bus::Lcm>) -> crate::Result<Opened> {
    if let Ok(sim) = sim_backend::SimUrl::parse(url) {
        if sim.link {
            let link = sim
                .open_link(lcm.clone())
                .with_context(|| format!("opening sim link {url}"))?;
            return Ok(Opened {
                backend: boxed(link),
                time_origin_utime: Some(0),
            });
        }
    }
    open_with_origin(url)
}

/// True for `sim://link` URLs (the backend needs the bus clock).
pub fn is_sim_link(url: &str) -> bool {
    sim_backend::SimUrl::parse(url).is_ok_and(|u| u.link)
}

/// The robot id a backend URL implies, if it names one (`replay://...?robot=N`,
/// `sim://?robot=N`).
pub fn implied_robot_id(url: &str) -> Option<i32> {
    match BackendUrl::parse(url).ok()? {
        BackendUrl::Replay { robot_id, .. } => Some(robot_id),
        BackendUrl::Sim { query, .. } => query
            .iter()
            .find(|(k, _)| k == "robot")
            .and_then(|(_, v)| v.parse().ok()),
        BackendUrl::Serial { .. } => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_fails_clearly_at_open() {
        let err = open("serial:///dev/shoal-no-such-tty?baud=115200")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("/dev/shoal-no-such-tty does not exist"),
            "{err}"
        );
    }

    #[test]
    fn a_replay_log_without_the_robots_imu_is_refused_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("other.lcmlog");
        let mut w = bus::eventlog::LogWriter::create(&path).unwrap();
        w.write_event(0, lcm_types::channels::GOAL.name(), b"not this robot's")
            .unwrap();
        drop(w);
        let err = open(&format!("replay://{}?robot=2", path.display()))
            .err()
            .map(|e| e.report())
            .unwrap_or_default();
        assert!(err.contains("no IMU samples for robot 2"), "{err}");
        assert!(
            err.contains(&lcm_types::channels::IMU.name(2)) && err.contains("sit idle"),
            "{err}"
        );
        assert!(!err.contains("ReplayStats"), "{err}");
    }

    #[test]
    fn bad_urls_and_missing_logs_are_errors() {
        assert!(open("tcp://x").is_err());
        let err = open("replay:///nonexistent/x.lcmlog?robot=0")
            .err()
            .map(|e| e.to_string());
        assert!(err.unwrap_or_default().contains("/nonexistent/x.lcmlog"));
    }

    #[test]
    fn sim_opens() {
        let b = open("sim://?robot=0").unwrap();
        assert_eq!(hal::Backend::scheme(&b), "sim");
    }

    #[test]
    fn robot_id_from_url() {
        assert_eq!(implied_robot_id("replay://x.lcmlog?robot=3"), Some(3));
        assert_eq!(implied_robot_id("sim://?robot=2"), Some(2));
        assert_eq!(implied_robot_id("serial:///dev/ttyUSB0"), None);
    }
}
