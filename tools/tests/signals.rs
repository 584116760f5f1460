//! Black-box tests of signals: SIGINT, SIGTERM and SIGHUP end `shoal run` and `shoal eval`
//! alike (the log whole, a summary saying `interrupted`, an eval marked partial), exit 130.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn shoal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
}

/// The tank scenario with its run lengthened to `duration_s`.
fn tank(dir: &Path, duration_s: f64) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tank.toml");
    let text = std::fs::read_to_string(p).unwrap();
    assert!(text.contains("duration_s = 120.0"));
    let out = dir.join("tank.toml");
    std::fs::write(
        &out,
        text.replace(
            "duration_s = 120.0",
            &format!("duration_s = {duration_s:?}"),
        ),
    )
    .unwrap();
    out
}

/// Waits (up to a generous bound) until `ready()` holds; fails the test if it never does.
fn wait_until(what: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{what} never happened"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn signal(child: &Child, sig: &str) -> bool {
    Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap()
        .success()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn int_term_and_hup_end_a_run_with_a_whole_log_and_a_summary() {
    for sig in ["INT", "TERM", "HUP"] {
        let dir = tempfile::tempdir().unwrap();
        let s = tank(dir.path(), 120.0);
        let out = dir.path().join("r");
        let child = shoal()
            .arg("run")
            .arg(&s)
            .arg("--out")
            .arg(&out)
            .args(["--realtime", "--no-plot"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let log = out.join("run.lcmlog");
        // Under way: the log has more than its first buffer's worth of events.
        wait_until("the run starting", || {
            std::fs::metadata(&log).map_or(0, |m| m.len()) > 20_000
        });
        assert!(signal(&child, sig));
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "SIG{sig}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
        let summary = read_json(&out.join("summary.json"));
        assert_eq!(summary["end_reason"], "interrupted", "SIG{sig}");
        let sim_time = summary["sim_time_s"].as_f64().unwrap();
        assert!(sim_time > 0.0 && sim_time < 120.0, "{sim_time}");
        let (events, stats) = bus::eventlog::LogReader::read_all(&log).unwrap();
        assert!(
            stats.is_clean(),
            "SIG{sig}: the last event is whole: {stats:?}"
        );
        assert!(events.len() > 100);
        assert!(!out.join(".shoal.lock").exists(), "lock released");
    }
}

#[test]
fn a_terminated_eval_is_marked_partial_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    // Short runs, far more seeds than can finish before the signal.
    let s = tank(dir.path(), 2.0);
    let out = dir.path().join("e");
    let child = shoal()
        .arg("eval")
        .arg(&s)
        .args([
            "--seeds",
            "1000",
            "--first-seed",
            "1",
            "--jobs",
            "1",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let summaries = out.join("summaries");
    wait_until("two runs finishing", || {
        std::fs::read_dir(&summaries).map_or(0, |d| d.count()) >= 2
    });
    assert!(signal(&child, "TERM"));
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let e = read_json(&out.join("eval.json"));
    assert_eq!(e["partial"], true, "{e:#}");
    let runs = e["runs"].as_u64().unwrap();
    let not_run = e["seeds_not_run"].as_u64().unwrap();
    assert!(runs >= 2, "{e:#}");
    assert_eq!(runs + not_run, 1000, "{e:#}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("PARTIAL (interrupted)"), "{stdout}");
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    let row = md.lines().nth(2).unwrap();
    assert!(row.contains("(PARTIAL: interrupted)"), "{row}");
    assert!(row.contains(&format!("| {runs} of 1000 |")), "{row}");
}
