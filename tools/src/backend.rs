//! Backend URL -> boxed backend: the only place that knows every backend.

use anyhow::Context;
use hal::backend::{boxed, DynBackend};
use hal::backend_url::BackendUrl;

/// Opens the backend a URL names (`sim://`, `serial://`, `replay://`).
///
/// `serial://` parses but fails here with "serial backend not built yet (issue 8)".
pub fn open(url: &str) -> anyhow::Result<DynBackend> {
    let parsed = BackendUrl::parse(url)?;
    match &parsed {
        BackendUrl::Sim { .. } => {
            let sim = sim_backend::SimUrl::parse(url)
                .with_context(|| format!("parsing sim backend URL {url}"))?;
            let robot = sim
                .open()
                .with_context(|| format!("opening sim backend {url}"))?;
            Ok(boxed(robot))
        }
        BackendUrl::Serial {
            device,
            baud,
            obstacles,
        } => Ok(hal::serial::open(device, *baud, obstacles.as_deref())?),
        BackendUrl::Replay { path, robot_id } => {
            let replay = hal::replay::ReplayBackend::open(path, *robot_id)?;
            let stats = replay.stats();
            tracing::info!(url, ?stats, "replay log loaded");
            Ok(boxed(replay))
        }
    }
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
        let err = open("serial:///dev/ttyUSB0?baud=115200").err().map(|e| e.to_string());
        assert_eq!(
            err.as_deref(),
            Some("serial backend not built yet (issue 8): cannot open /dev/ttyUSB0")
        );
    }

    #[test]
    fn bad_urls_and_missing_logs_are_errors() {
        assert!(open("tcp://x").is_err());
        let err = open("replay:///nonexistent/x.lcmlog?robot=0").err().map(|e| e.to_string());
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
