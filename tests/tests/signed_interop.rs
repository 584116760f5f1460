//! Signed traffic (`--auth-key`, `bus::auth`) against the real LCM ecosystem: Python `lcm`
//! decodes what `shoal pub --auth-key` sends (LCM decoders ignore the trailer), lcm-logger
//! records it with the trailer intact (every logged packet verifies), lcm-logplayer plays it
//! back still verifiable, and a keyed receiver drops
//! and counts unsigned and forged packets while taking the signed ones.
//!
//! Every udpm test runs in its own private network namespace (`shoal_tests::netns`), ttl=0.
//! Nothing waits for every packet of a lossy transport: the tests wait for *some* packets of
//! each kind.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::io::BufRead;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus::auth::{AuthKey, Verifier, TRAILER_LEN};
use bus::Lcm;
use lcm_types::channels;
use lcm_types::shoal::Goal;
use lcm_types::Message;
use serde_json::{json, Value};
use shoal_tests::logger::LcmLogger;
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::peers;
use shoal_tests::shoal_bin::shoal_bin;

const WAIT: Duration = Duration::from_secs(20);
const KEY: &[u8] = b"shoal test key: not a secret, 0123456789";

fn key_file(dir: &Path) -> PathBuf {
    let p = dir.join("team.key");
    std::fs::write(&p, KEY).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

#[test]
fn signed_shoal_pub_decodes_in_python_and_lcm_logger_keeps_the_signature() {
    netns::run_isolated(
        "signed_shoal_pub_decodes_in_python_and_lcm_logger_keeps_the_signature",
        || {
            let dir = peers::scratch_dir("signed").unwrap();
            let key = key_file(dir.path());
            let types = peers::scratch_dir("pytypes").unwrap();
            peers::lcm_gen_python(&peers::shoal_schemas().unwrap(), types.path()).unwrap();
            let log = dir.path().join("signed.lcmlog");
            let logger = LcmLogger::start(TEST_UDPM_URL, &log).unwrap();
            let mut py = Command::new(peers::venv_python().unwrap())
                .arg(peers::py_script("lcm_peer.py"))
                .args(["sub", channels::GOAL.name(), "shoal.goal_t", "2", "20"])
                .env("PYTHONPATH", types.path())
                .env("LCM_DEFAULT_URL", TEST_UDPM_URL)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let mut out = std::io::BufReader::new(py.stdout.take().unwrap());
            let mut line = String::new();
            out.read_line(&mut line).unwrap();
            assert_eq!(line.trim(), "ready", "python peer did not start");
            let goal =
                json!({"utime": 5, "position_in_world_m": [1.5, 2.0, -1.0], "tolerance_m": 0.25});
            let mut publisher = Command::new(shoal_bin())
                .args([
                    "pub",
                    channels::GOAL.name(),
                    "shoal.goal_t",
                    &goal.to_string(),
                ])
                .args(["--rate", "50", "--count", "1000", "--auth-key"])
                .arg(&key)
                .env("LCM_DEFAULT_URL", TEST_UDPM_URL)
                .stdin(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            assert!(py.wait().unwrap().success(), "python got two messages");
            for _ in 0..2 {
                let mut line = String::new();
                out.read_line(&mut line).unwrap();
                let v: Value = serde_json::from_str(&line).unwrap();
                assert_eq!(v["message"], goal);
            }
            logger.wait_for(5, WAIT);
            let _ = publisher.kill();
            let _ = publisher.wait();
            let events = logger.stop().unwrap();
            let goals: Vec<_> = events
                .iter()
                .filter(|e| e.channel == channels::GOAL.name())
                .collect();
            assert!(goals.len() >= 5, "{} goals logged", goals.len());
            let mut v = Verifier::new(AuthKey::from_bytes(KEY).unwrap());
            let plain = Goal {
                utime: 5,
                position_in_world_m: [1.5, 2.0, -1.0],
                tolerance_m: 0.25,
            }
            .encode()
            .unwrap();
            for e in goals {
                assert_eq!(e.data.len(), plain.len() + TRAILER_LEN);
                assert_eq!(v.verify(channels::GOAL.name(), &e.data), Ok(&plain[..]));
            }

            // lcm-logplayer plays the recording back with the signatures intact: a keyed
            // receiver takes the goals (they verify) and counts nothing as forged.
            let receiver = Lcm::builder(TEST_UDPM_URL)
                .auth(AuthKey::from_bytes(KEY).unwrap(), 1)
                .build()
                .unwrap();
            let sub = receiver
                .subscribe::<Goal>(channels::GOAL.name(), 10_000)
                .unwrap();
            let mut player = Command::new("lcm-logplayer")
                .arg(format!("--lcm-url={TEST_UDPM_URL}"))
                .arg("--speed=5")
                .arg(&log)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("lcm-logplayer (package liblcm-bin) runs");
            let got = sub.recv_timeout(WAIT).expect("a played-back goal");
            let _ = player.kill();
            let _ = player.wait();
            assert_eq!(got.msg.encode().unwrap(), plain);
            let c = receiver.stats().channel(channels::GOAL.name());
            assert_eq!((c.unsigned, c.bad_signature), (0, 0), "{c:?}");
        },
    );
}

#[test]
fn a_keyed_receiver_drops_unsigned_and_forged_packets() {
    netns::run_isolated("a_keyed_receiver_drops_unsigned_and_forged_packets", || {
        let key = AuthKey::from_bytes(KEY).unwrap();
        let forged_key = AuthKey::from_bytes(b"another key, 0123456789abcdef").unwrap();
        let receiver = Lcm::builder(TEST_UDPM_URL)
            .auth(key.clone(), 1)
            .build()
            .unwrap();
        let goals = receiver
            .subscribe::<Goal>(channels::GOAL.name(), 10_000)
            .unwrap();
        let team = Lcm::builder(TEST_UDPM_URL).auth(key, 2).build().unwrap();
        let forger = Lcm::builder(TEST_UDPM_URL)
            .auth(forged_key, 2)
            .build()
            .unwrap();
        let plain = Lcm::new(TEST_UDPM_URL).unwrap();
        let goal = |x: f64| Goal {
            utime: 1,
            position_in_world_m: [x, 0.0, -1.0],
            tolerance_m: 0.5,
        };
        let start = Instant::now();
        let mut taken = Vec::new();
        loop {
            team.publish(channels::GOAL.name(), &goal(1.0)).unwrap();
            forger.publish(channels::GOAL.name(), &goal(1e6)).unwrap();
            plain.publish(channels::GOAL.name(), &goal(-1e6)).unwrap();
            std::thread::sleep(Duration::from_millis(5));
            taken.extend(goals.try_iter().map(|m| m.msg.position_in_world_m[0]));
            let c = receiver.stats().channel(channels::GOAL.name());
            if !taken.is_empty() && c.unsigned > 0 && c.bad_signature > 0 {
                break;
            }
            assert!(start.elapsed() < WAIT, "no packet of each kind: {c:?}");
        }
        assert!(taken.iter().all(|x| *x == 1.0), "{taken:?}");
        assert_eq!(
            receiver
                .stats()
                .channel(channels::GOAL.name())
                .wrong_fingerprint,
            0
        );
    });
}
