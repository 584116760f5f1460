//! `shoal run --lcm-url udpm://...?ttl=0`: the lockstep run is visible on the multicast bus —
//! Debian's `lcm-logger` records the messages of the run's own `run.lcmlog`, in the same order:
//! all of them, or all but the datagrams the kernel counted as dropped (udpm is lossy; a test
//! may not require it to deliver everything). Runs in a private network namespace (`shoal_tests::netns`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use lcm_types::channels::{CLOCK, GOAL, IMU, PATH, POSE, SETPOINT, STATUS, TRUTH};
use shoal_tests::logger::{self, LcmLogger};
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::shoal_bin::shoal_bin;

const WAIT: Duration = Duration::from_secs(60);

fn short_tank(dir: &Path, seconds: f64) -> std::path::PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tank.toml");
    let text = std::fs::read_to_string(src).unwrap();
    let text = text.replacen(
        "duration_s = 120.0",
        &format!("duration_s = {seconds:?}"),
        1,
    );
    let p = dir.join("tank-short.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn real_events(log: &Path) -> Vec<(String, Vec<u8>)> {
    logger::real_events(log)
        .into_iter()
        .map(|e| (e.channel, e.data))
        .collect()
}

#[test]
fn lcm_logger_sees_the_whole_run() {
    netns::run_isolated("lcm_logger_sees_the_whole_run", || {
        let dir = tempfile::tempdir().unwrap();
        let scenario = short_tank(dir.path(), 4.0);
        let logger_log = dir.path().join("logger.lcmlog");
        let logger = LcmLogger::start(TEST_UDPM_URL, &logger_log).unwrap();
        let drops_before = netns::udp_receive_drops();
        let out_dir = dir.path().join("run");
        // Paced to the wall clock so the receiver keeps up (about 400 messages per second).
        let out = Command::new(shoal_bin())
            .arg("run")
            .arg(&scenario)
            .arg("--out")
            .arg(&out_dir)
            .arg("--lcm-url")
            .arg(TEST_UDPM_URL)
            .arg("--realtime")
            .arg("--no-plot")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let ours = real_events(&out_dir.join("run.lcmlog"));
        assert!(ours.len() > 1000, "{} events", ours.len());
        // lcm-logger writes an event when the next one arrives: `wait_for` keeps nudging it.
        logger.wait_for(ours.len(), WAIT);
        logger.stop().unwrap();
        let theirs = real_events(&logger_log);
        // udpm may lose datagrams: only a shortfall the kernel counted is accepted, and what
        // arrived must be the run's messages in the run's order.
        let dropped = usize::try_from(netns::udp_receive_drops() - drops_before).unwrap();
        let mut rest = ours.iter();
        assert!(
            theirs.iter().all(|e| rest.any(|o| o == e)),
            "lcm-logger's events are not the run's, in order"
        );
        if ours.len() - theirs.len() > dropped {
            let first_diff = theirs.iter().zip(&ours).position(|(a, b)| a != b);
            let count = |v: &[(String, Vec<u8>)], c: &str| v.iter().filter(|e| e.0 == c).count();
            let report: Vec<String> = [CLOCK.name(), TRUTH.name(), &IMU.name(0), &STATUS.name(0)]
                .iter()
                .map(|c| format!("{c}: {} of {}", count(&theirs, c), count(&ours, c)))
                .collect();
            panic!(
                "lcm-logger saw {} of {} messages, the kernel dropped {dropped} (first difference \
                 at {first_diff:?}); {report:?}",
                theirs.len(),
                ours.len()
            );
        }
        if theirs.len() == ours.len() {
            assert!(theirs == ours, "same channels, bytes and order");
        } else {
            println!("the kernel dropped {dropped} datagrams; lcm-logger has the rest, in order");
        }
        let channels: std::collections::BTreeSet<&str> =
            ours.iter().map(|e| e.0.as_str()).collect();
        for c in [
            CLOCK.name(),
            TRUTH.name(),
            &POSE.name(0),
            PATH.name(),
            &SETPOINT.name(0),
            GOAL.name(),
        ] {
            assert!(channels.contains(c), "{c} missing from {channels:?}");
        }
    });
}

#[test]
fn a_udpm_url_that_could_leave_the_host_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = short_tank(dir.path(), 2.0);
    let out = Command::new(shoal_bin())
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path().join("run"))
        .arg("--lcm-url")
        .arg("udpm://239.255.76.67:7667?ttl=1")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("ttl=0"), "{err}");
    assert!(!dir.path().join("run").join("run.lcmlog").exists());
}

#[test]
fn shoal_sim_says_which_robots_it_waits_for() {
    netns::run_isolated("shoal_sim_says_which_robots_it_waits_for", || {
        let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/three-robots.toml");
        let out = Command::new(shoal_bin())
            .arg("sim")
            .arg(&scenario)
            .args(["--lcm-url", TEST_UDPM_URL, "--wait-s", "0.5"])
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        // No robot runs: it says what it waits for at once, then what never linked.
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("waiting up to 0.5 s for robots [0, 1, 2] to link"),
            "{err}"
        );
        assert!(err.contains("sim://link?robot=N"), "{err}");
        assert!(err.contains("did not link within 0.5 s"), "{err}");
    });
}

#[test]
fn with_a_key_the_runs_udpm_copy_is_signed() {
    netns::run_isolated("with_a_key_the_runs_udpm_copy_is_signed", || {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let scenario = short_tank(dir.path(), 2.0);
        let team_key: &[u8] = b"the team key of the udpm run test, 0123";
        let key = dir.path().join("team.key");
        std::fs::write(&key, team_key).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
        let logger_log = dir.path().join("logger.lcmlog");
        let logger = LcmLogger::start(TEST_UDPM_URL, &logger_log).unwrap();
        let out_dir = dir.path().join("run");
        let out = Command::new(shoal_bin())
            .arg("run")
            .arg(&scenario)
            .arg("--out")
            .arg(&out_dir)
            .args([
                "--lcm-url",
                TEST_UDPM_URL,
                "--realtime",
                "--no-plot",
                "--auth-key",
            ])
            .arg(&key)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let ours = real_events(&out_dir.join("run.lcmlog"));
        logger.wait_for(ours.len(), WAIT);
        logger.stop().unwrap();
        let theirs = real_events(&logger_log);
        assert!(theirs.len() > 100, "{} events", theirs.len());
        // Every packet on the bus is signed with the team key and carries one of the run's
        // own messages (the run's log holds the payloads), in order.
        let mut v = bus::auth::Verifier::new(bus::auth::AuthKey::from_bytes(team_key).unwrap());
        let mut rest = ours.iter();
        for (channel, packet) in &theirs {
            let payload = v.verify(channel, packet).expect("signed with the team key");
            assert!(
                rest.any(|(c, d)| c == channel && d == payload),
                "{channel}: not the run's next message"
            );
        }
    });
}
