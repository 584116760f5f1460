//! The `shoal` bus tools against the real LCM ecosystem: Python `lcm` publishers and subscribers
//! with `lcm-gen --python` types, Debian's `lcm-logger` and `lcm-logplayer`, Python's `EventLog`,
//! and lcm-spy's Java type database with the jar `shoal spy --gui` builds.
//!
//! Every udpm test runs in its own private network namespace (`shoal_tests::netns`), ttl=0.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::eventlog::{LogReader, LogWriter};
use bus::Lcm;
use lcm_types::channels;
use lcm_types::shoal::{FormationState, Goal, ObstacleList, ObstacleReport, Pose};
use lcm_types::Message;
use serde_json::{json, Value};
use shoal_tests::logger::LcmLogger;
use shoal_tests::netns::{self, TEST_UDPM_URL};
use shoal_tests::peers::{self, TempDir};
use shoal_tests::shoal_bin::shoal_bin;

const WAIT: Duration = Duration::from_secs(20);

/// Python types for shoal's schemas (and `extra` schema files) in a fresh directory.
fn python_types(extra: &[PathBuf]) -> TempDir {
    let dir = peers::scratch_dir("pytypes").unwrap();
    let mut schemas = peers::shoal_schemas().unwrap();
    schemas.extend_from_slice(extra);
    peers::lcm_gen_python(&schemas, dir.path()).unwrap();
    dir
}

fn python_peer(types: &Path, args: &[&str]) -> Child {
    Command::new(peers::venv_python().unwrap())
        .arg(peers::py_script("lcm_peer.py"))
        .args(args)
        .env("PYTHONPATH", types)
        .env("LCM_DEFAULT_URL", TEST_UDPM_URL)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn shoal(args: &[&str]) -> Command {
    let mut c = Command::new(shoal_bin());
    c.args(args)
        .env("LCM_DEFAULT_URL", TEST_UDPM_URL)
        .stdin(Stdio::null());
    c
}

/// Waits for a child, killing it after `limit`; returns (success, stdout, stderr).
fn finish(mut child: Child, limit: Duration) -> (bool, String, String) {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() && start.elapsed() < limit {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn read_ready(child: &mut Child) -> BufReader<std::process::ChildStdout> {
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "ready", "python peer did not start");
    out
}

fn sample_pose() -> Pose {
    Pose {
        utime: 1_700_000_123_456,
        robot_id: 7,
        position_in_world_m: [1.25, -3.5, -0.75],
        velocity_in_world_m_s: [0.125, 1e-9, -2.5e3],
        heading_rad: -2.356_194_490_192_345,
        yaw_rate_rad_s: 0.1,
        position_std_m: 0.03,
    }
}

#[test]
fn python_subscriber_decodes_rust_publisher() {
    netns::run_isolated("python_subscriber_decodes_rust_publisher", || {
        let types = python_types(&[]);
        let mut py = python_peer(
            types.path(),
            &["sub", &channels::POSE.name(7), "shoal.pose_t", "1", "20"],
        );
        let mut out = read_ready(&mut py);
        let lcm = Lcm::new(TEST_UDPM_URL).unwrap();
        let pose = sample_pose();
        let start = Instant::now();
        // Publish until the subscriber has what it wants (it may join a little late).
        while py.try_wait().unwrap().is_none() && start.elapsed() < WAIT {
            lcm.publish(&channels::POSE.name(7), &pose).unwrap();
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let v: Value = serde_json::from_str(&line).expect("python printed a JSON line");
        assert_eq!(v["channel"], channels::POSE.name(7));
        let m = &v["message"];
        assert_eq!(m["utime"], json!(pose.utime));
        assert_eq!(m["robot_id"], json!(pose.robot_id));
        assert_eq!(m["position_in_world_m"], json!(pose.position_in_world_m));
        assert_eq!(
            m["velocity_in_world_m_s"],
            json!(pose.velocity_in_world_m_s)
        );
        assert_eq!(m["heading_rad"], json!(pose.heading_rad));
        assert_eq!(m["yaw_rate_rad_s"], json!(pose.yaw_rate_rad_s));
        assert_eq!(m["position_std_m"], json!(pose.position_std_m));
        assert!(py.wait().unwrap().success());
    });
}

const MYLAB_SCHEMA: &str = "package mylab;\n\n/// A user's own type.\nstruct thing_t\n{\n    int64_t utime;\n    int16_t n;\n    string names[n];\n    boolean ok;\n}\n";

#[test]
fn shoal_echo_prints_what_python_publishes() {
    netns::run_isolated("shoal_echo_prints_what_python_publishes", || {
        let user = peers::scratch_dir("usertypes").unwrap();
        std::fs::create_dir_all(user.path().join("mylab")).unwrap();
        let schema = user.path().join("mylab/thing_t.lcm");
        std::fs::write(&schema, MYLAB_SCHEMA).unwrap();
        let types = python_types(std::slice::from_ref(&schema));
        let types_dir = user.path().to_str().unwrap();

        let echo = shoal(&[
            "echo",
            &format!("{}|MYLAB_THING", channels::GOAL.name()),
            "--count",
            "60",
            "--timeout",
            "20",
            "--types",
            types_dir,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
        // Give echo a moment to subscribe; the publishers repeat anyway.
        std::thread::sleep(Duration::from_millis(300));
        let goal =
            json!({"utime": 42, "position_in_world_m": [0.2, 2.3, -0.5], "tolerance_m": 0.1});
        let thing = json!({"utime": -7, "n": 2, "names": ["a", "dé"], "ok": true});
        let p1 = python_peer(
            types.path(),
            &[
                "pub",
                channels::GOAL.name(),
                "shoal.goal_t",
                &goal.to_string(),
                "0.05",
                "15",
            ],
        );
        let p2 = python_peer(
            types.path(),
            &[
                "pub",
                "MYLAB_THING",
                "mylab.thing_t",
                &thing.to_string(),
                "0.05",
                "15",
            ],
        );
        let (ok, stdout, stderr) = finish(echo, WAIT);
        for p in [p1, p2] {
            finish(p, Duration::ZERO);
        }
        assert!(ok, "shoal echo failed: {stderr}");
        let lines: Vec<Value> = stdout
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        // 60 messages at 20 Hz from each publisher: both have been running for a while.
        assert_eq!(lines.len(), 60, "{stdout}");
        let mut saw = (false, false);
        for l in &lines {
            match l["channel"].as_str().unwrap() {
                c if channels::GOAL.is(c) => {
                    assert_eq!(l["type"], "shoal.goal_t");
                    assert_eq!(l["message"], goal);
                    saw.0 = true;
                }
                "MYLAB_THING" => {
                    assert_eq!(l["type"], "mylab.thing_t");
                    assert_eq!(l["message"], thing);
                    saw.1 = true;
                }
                other => panic!("unexpected channel {other}"),
            }
            assert!(l["utime"].as_i64().unwrap() > 0, "receive time stamped");
        }
        assert!(saw.0 && saw.1, "both publishers seen: {stdout}");
    });
}

#[test]
fn python_subscriber_decodes_shoal_pub() {
    netns::run_isolated("python_subscriber_decodes_shoal_pub", || {
        let types = python_types(&[]);
        let mut py = python_peer(
            types.path(),
            &["sub", channels::GOAL.name(), "shoal.goal_t", "2", "20"],
        );
        let mut out = read_ready(&mut py);
        let goal = json!({"utime": 5, "position_in_world_m": [1.5, "NaN", "-Infinity"], "tolerance_m": 0.25});
        let publisher = shoal(&[
            "pub",
            channels::GOAL.name(),
            "shoal.goal_t",
            &goal.to_string(),
            "--rate",
            "50",
            "--count",
            "1000",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
        assert!(py.wait().unwrap().success(), "python got two messages");
        finish(publisher, Duration::ZERO);
        for _ in 0..2 {
            let mut line = String::new();
            out.read_line(&mut line).unwrap();
            let v: Value = serde_json::from_str(&line).unwrap();
            assert_eq!(v["message"], goal);
        }
    });
}

#[test]
fn shoal_pub_rejects_bad_json_clearly() {
    let out = shoal(&[
        "pub",
        "--lcm-url",
        "memq://",
        channels::GOAL.name(),
        "shoal.goal_t",
        r#"{"utime": 1, "position_in_world_m": [1, 2], "tolerance_m": 0.1}"#,
    ])
    .output()
    .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("position_in_world_m"),
        "error names the field: {err}"
    );
}

#[test]
fn lcm_logger_records_rust_traffic_and_shoal_reads_it() {
    netns::run_isolated("lcm_logger_records_rust_traffic_and_shoal_reads_it", || {
        let dir = peers::scratch_dir("logger").unwrap();
        let log = dir.path().join("run.lcmlog");
        let logger = LcmLogger::start(TEST_UDPM_URL, &log).unwrap();
        let lcm = Lcm::new(TEST_UDPM_URL).unwrap();
        for i in 0..100i64 {
            let mut p = sample_pose();
            p.utime = i;
            lcm.publish(&channels::POSE.name(1), &p).unwrap();
            if i % 2 == 0 {
                let g = Goal {
                    utime: i,
                    position_in_world_m: [i as f64, 0.5, 0.0],
                    tolerance_m: 0.1,
                };
                lcm.publish(channels::GOAL.name(), &g).unwrap();
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        // lcm-logger flushes when a later event arrives, so `wait_for` keeps nudging until all
        // 150 are on disk; `stop` ends it the way a user would (SIGINT) so it closes the file.
        logger.wait_for(150, WAIT);
        logger.stop().unwrap();

        let (events, stats) = LogReader::read_all(&log).unwrap();
        let real: Vec<_> = events.iter().filter(|e| e.channel != "WARMUP").collect();
        assert_eq!(real.len(), 150, "every published message logged");
        let poses: Vec<i64> = real
            .iter()
            .filter(|e| e.channel == channels::POSE.name(1))
            .map(|e| Pose::decode(&e.data).unwrap().utime)
            .collect();
        assert_eq!(poses, (0..100).collect::<Vec<_>>());
        let goals = real
            .iter()
            .filter(|e| e.channel == channels::GOAL.name())
            .count();
        assert_eq!(goals, 50);
        // lcm-logger's event numbers count up from 0 with no gaps.
        let nums: Vec<i64> = events.iter().map(|e| e.eventnum).collect();
        assert_eq!(nums, (0..events.len() as i64).collect::<Vec<_>>());
        assert!(
            stats.is_clean(),
            "lcm-logger's file reads cleanly: {stats:?}"
        );

        // shoal log info / dump agree.
        let out = shoal(&["log", "info", "--json", log.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let info: Value = serde_json::from_slice(&out.stdout).unwrap();
        let chans = info["channels"].as_array().unwrap();
        let pose_info = chans
            .iter()
            .find(|c| c["channel"] == channels::POSE.name(1))
            .unwrap();
        assert_eq!(pose_info["count"], 100);
        assert_eq!(pose_info["types"]["shoal.pose_t"], 100);
        let out = shoal(&[
            "log",
            "dump",
            "--channel",
            channels::GOAL.name(),
            log.to_str().unwrap(),
        ])
        .output()
        .unwrap();
        assert!(out.status.success());
        let dumped: Vec<Value> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(dumped.len(), 50);
        assert_eq!(dumped[3]["type"], "shoal.goal_t");
        assert_eq!(dumped[3]["message"]["utime"], 6);
        assert_eq!(
            dumped[3]["message"]["position_in_world_m"],
            json!([6.0, 0.5, 0.0])
        );
    });
}

/// A log written by shoal's writer: 30 events over 3 channels, 10 ms apart.
fn write_sample_log(path: &Path) -> Vec<(i64, String, Vec<u8>)> {
    let mut w = LogWriter::create(path).unwrap();
    let mut expected = Vec::new();
    for i in 0..30i64 {
        let utime = 1_000_000 + i * 10_000;
        let (channel, data) = match i % 3 {
            0 => {
                let mut p = sample_pose();
                p.utime = utime;
                (channels::POSE.name(2), p.encode().unwrap())
            }
            1 => {
                let g = Goal {
                    utime,
                    position_in_world_m: [0.2, 2.3, 0.0],
                    tolerance_m: 0.05,
                };
                (channels::GOAL.name().to_string(), g.encode().unwrap())
            }
            _ => ("RAW_BYTES".to_string(), vec![i as u8; (i as usize) * 7]),
        };
        w.write_event(utime, &channel, &data).unwrap();
        expected.push((utime, channel, data));
    }
    w.finish().unwrap();
    expected
}

#[test]
fn python_eventlog_reads_shoal_log() {
    let dir = peers::scratch_dir("pylog").unwrap();
    let log = dir.path().join("shoal.lcmlog");
    let expected = write_sample_log(&log);
    let out = peers::run(
        Command::new(peers::venv_python().unwrap())
            .arg(peers::py_script("lcm_peer.py"))
            .arg("readlog")
            .arg(&log),
    )
    .unwrap();
    let got: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(got.len(), expected.len());
    for (i, (g, (utime, channel, data))) in got.iter().zip(&expected).enumerate() {
        assert_eq!(g["eventnum"], json!(i));
        assert_eq!(g["utime"], json!(utime));
        assert_eq!(g["channel"], json!(channel));
        let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(g["data"], json!(hex));
    }
}

#[test]
fn lcm_logplayer_replays_shoal_log() {
    netns::run_isolated("lcm_logplayer_replays_shoal_log", || {
        let dir = peers::scratch_dir("logplayer").unwrap();
        let log = dir.path().join("shoal.lcmlog");
        let expected = write_sample_log(&log);
        let lcm = Lcm::new(TEST_UDPM_URL).unwrap();
        let sub = lcm.subscribe_raw(".*", 1000).unwrap();
        let player = Command::new("lcm-logplayer")
            .arg(format!("--lcm-url={TEST_UDPM_URL}"))
            .arg("--speed=10")
            .arg(&log)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("lcm-logplayer (package liblcm-bin) runs");
        let mut got = Vec::new();
        let start = Instant::now();
        while got.len() < expected.len() && start.elapsed() < WAIT {
            if let Ok(rx) = sub.recv_timeout(Duration::from_millis(100)) {
                got.push((rx.channel, rx.msg));
            }
        }
        finish(player, WAIT);
        let want: Vec<(String, Vec<u8>)> = expected.into_iter().map(|(_, c, d)| (c, d)).collect();
        assert_eq!(got, want, "every event replayed, in order, byte for byte");
    });
}

#[test]
fn lcm_spy_type_database_decodes_rust_messages() {
    let dir = peers::scratch_dir("spyjar").unwrap();
    let cache = dir.path().join("cache");
    let print_jar = |extra: &[&str]| -> PathBuf {
        let mut args = vec!["spy", "--gui", "--print-jar"];
        args.extend_from_slice(extra);
        let out = Command::new(shoal_bin())
            .args(&args)
            .env("XDG_CACHE_HOME", &cache)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
    };
    let jar = print_jar(&[]);
    assert!(jar.starts_with(&cache) && jar.is_file());
    let built = std::fs::metadata(&jar).unwrap().modified().unwrap();
    // Same schemas: the cached jar, not rebuilt.
    assert_eq!(print_jar(&[]), jar);
    assert_eq!(std::fs::metadata(&jar).unwrap().modified().unwrap(), built);
    // Extra --types give another jar.
    let user = dir.path().join("user/mylab");
    std::fs::create_dir_all(&user).unwrap();
    std::fs::write(user.join("thing_t.lcm"), MYLAB_SCHEMA).unwrap();
    let jar2 = print_jar(&["--types", dir.path().join("user").to_str().unwrap()]);
    assert_ne!(jar2, jar);

    // The Java check, compiled against lcm.jar.
    let classes = dir.path().join("classes");
    std::fs::create_dir_all(&classes).unwrap();
    let src = peers::workspace_root().join("tests/java/ShoalSpyCheck.java");
    peers::run(
        Command::new(peers::javac().unwrap())
            .args(["-nowarn", "-cp", "/usr/share/java/lcm.jar", "-d"])
            .arg(&classes)
            .arg(&src),
    )
    .unwrap();

    let check = |msg_bytes: Vec<u8>| -> Vec<String> {
        let f = dir.path().join("msg.bin");
        std::fs::write(&f, msg_bytes).unwrap();
        let out = peers::run(
            Command::new(peers::java().unwrap())
                .env("CLASSPATH", &jar)
                .arg("-cp")
                .arg(format!(
                    "/usr/share/java/lcm.jar:/usr/share/java/jchart2d.jar:{}",
                    classes.display()
                ))
                .arg("ShoalSpyCheck")
                .arg(&f),
        )
        .unwrap();
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(str::to_owned)
            .collect()
    };

    let fs = FormationState {
        utime: 123_456,
        source_id: -77,
        shape: FormationState::SHAPE_TRIANGLE,
        mode: FormationState::MODE_LINE,
        leader_id: 2,
        virtual_leader_in_world_m: [1.5, -0.25],
        virtual_leader_heading_rad: 0.5,
        num_robots: 3,
        ranks: vec![2, 0, 1],
        targets_in_world_m: vec![[1.5, 2.0], [0.5, 1.0], [-0.5, 0.0]],
        error_m: vec![0.0, 0.125, 0.25],
        fault_flags: vec![0, FormationState::FAULT_MOTION, 0],
        reason: "leader 0 stopped".into(),
    };
    let lines = check(fs.encode().unwrap());
    // Signed (bus::auth): lcm-spy's decoder ignores the trailer and shows the same message.
    let key = bus::auth::AuthKey::from_bytes(&[7; 32]).unwrap();
    let signed =
        bus::auth::Signer::new(key, 1).sign(channels::FORMATION.name(), &fs.encode().unwrap(), 1);
    assert_eq!(check(signed), lines, "signed formation state in lcm-spy");
    for want in [
        "class=shoal.formation_state_t",
        "utime=123456",
        "source_id=-77",
        "mode=2",
        "leader_id=2",
        "virtual_leader_in_world_m=[1.5, -0.25]",
        "ranks=[2, 0, 1]",
        "targets_in_world_m=[[1.5, 2.0], [0.5, 1.0], [-0.5, 0.0]]",
        "fault_flags=[0, 1, 0]",
        "reason=leader 0 stopped",
    ] {
        assert!(
            lines.iter().any(|l| l == want),
            "missing {want:?} in {lines:?}"
        );
    }

    let list = ObstacleList {
        utime: 9,
        num_obstacles: 2,
        obstacles: vec![
            ObstacleReport {
                utime: 1,
                robot_id: 0,
                obstacle_id: 11,
                position_in_world_m: [0.75, 1.25],
                radius_m: 0.1,
            },
            ObstacleReport {
                utime: 2,
                robot_id: 1,
                obstacle_id: 12,
                position_in_world_m: [-1.0, 2.0],
                radius_m: 0.2,
            },
        ],
    };
    let lines = check(list.encode().unwrap());
    assert!(lines.contains(&"class=shoal.obstacle_list_t".to_string()));
    assert!(
        lines.iter().any(|l| l.starts_with("obstacles=[{")
            && l.contains("obstacle_id=12")
            && l.contains("position_in_world_m=[-1.0, 2.0]")),
        "{lines:?}"
    );
}

#[test]
fn shoal_spy_once_reports_channels_types_and_last_message() {
    netns::run_isolated(
        "shoal_spy_once_reports_channels_types_and_last_message",
        || {
            let types = python_types(&[]);
            let goal =
                json!({"utime": 77, "position_in_world_m": [3.0, 4.0, 0.0], "tolerance_m": 0.5});
            let publisher = python_peer(
                types.path(),
                &[
                    "pub",
                    channels::GOAL.name(),
                    "shoal.goal_t",
                    &goal.to_string(),
                    "0.02",
                    "15",
                ],
            );
            // Garbage on another channel: counted as undecodable, not fatal.
            let lcm = Lcm::new(TEST_UDPM_URL).unwrap();
            let spy = shoal(&["spy", "--once", "1.5", "--json"])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let start = Instant::now();
            let mut spy = Some(spy);
            let mut result = None;
            while start.elapsed() < WAIT {
                lcm.publish_raw("JUNK", &[0xde, 0xad, 0xbe, 0xef, 1, 2, 3, 4, 5])
                    .unwrap();
                std::thread::sleep(Duration::from_millis(50));
                if let Some(s) = spy.as_mut() {
                    if s.try_wait().unwrap().is_some() {
                        result = Some(finish(spy.take().unwrap(), Duration::ZERO));
                        break;
                    }
                }
            }
            finish(publisher, Duration::ZERO);
            let (ok, stdout, stderr) = result.expect("spy finished");
            assert!(ok, "{stderr}");
            let v: Value = serde_json::from_str(stdout.trim()).unwrap();
            let chans = v["channels"].as_array().unwrap();
            let g = chans
                .iter()
                .find(|c| c["channel"] == channels::GOAL.name())
                .unwrap();
            assert_eq!(g["type"], "shoal.goal_t");
            assert!(g["count"].as_u64().unwrap() >= 1);
            assert_eq!(g["last"], goal);
            let j = chans.iter().find(|c| c["channel"] == "JUNK").unwrap();
            assert_eq!(j["type"], Value::Null);
            assert_eq!(j["undecodable"], j["count"]);
        },
    );
}
