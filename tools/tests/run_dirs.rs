//! Black-box tests of run directories (`shoal run --out`, `shoal eval --out`): a non-empty
//! directory is refused unless `--force` (then replaced whole), a second writer fails at once,
//! planted symlinks are never followed, and a scenario name cannot leave `runs/`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shoal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
}

/// The tank scenario, 2 s long (a run of a few seconds even in a debug build).
fn short_tank(dir: &Path, name_line: Option<&str>) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tank.toml");
    let mut text = std::fs::read_to_string(p).unwrap();
    assert!(text.contains("duration_s = 120.0"));
    text = text.replace("duration_s = 120.0", "duration_s = 2.0");
    if let Some(n) = name_line {
        assert!(text.contains("name = \"tank\""));
        text = text.replace("name = \"tank\"", n);
    }
    let out = dir.join("short.toml");
    std::fs::write(&out, text).unwrap();
    out
}

fn run(scenario: &Path, out: &Path, extra: &[&str]) -> Output {
    shoal()
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--no-plot")
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "shoal failed: {}", stderr(o));
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_non_empty_out_is_refused_and_force_replaces_it_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let s = short_tank(tmp.path(), None);
    let out = tmp.path().join("r");
    ok(&run(&s, &out, &[]));
    let first_log = std::fs::read(out.join("run.lcmlog")).unwrap();
    assert!(first_log.len() > 1000);
    std::fs::write(out.join("notes.txt"), "mine").unwrap();

    let o = run(&s, &out, &["--seed", "9"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("not empty") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(out.join("run.lcmlog")).unwrap(), first_log);

    ok(&run(&s, &out, &["--seed", "9", "--force"]));
    assert_eq!(
        names(&out),
        ["counters.json", "run.lcmlog", "summary.json"],
        "the old directory is replaced whole (notes.txt gone, no lock file left)"
    );
    assert_ne!(std::fs::read(out.join("run.lcmlog")).unwrap(), first_log);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["seed"], 9);
    assert_eq!(
        names(tmp.path()),
        ["r", "short.toml"],
        "no temporary sibling left"
    );
}

#[test]
fn a_planted_symlink_is_never_followed() {
    let tmp = tempfile::tempdir().unwrap();
    let s = short_tank(tmp.path(), None);
    let victim = tmp.path().join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let out = tmp.path().join("r");
    std::fs::create_dir(&out).unwrap();
    symlink(&victim, out.join("run.lcmlog")).unwrap();
    let o = run(&s, &out, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not empty"), "{}", stderr(&o));
    ok(&run(&s, &out, &["--force"]));
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    let m = std::fs::symlink_metadata(out.join("run.lcmlog")).unwrap();
    assert!(
        m.file_type().is_file(),
        "a new regular file, not the symlink"
    );
}

#[test]
fn a_second_writer_fails_at_once_while_the_directory_is_locked() {
    let tmp = tempfile::tempdir().unwrap();
    let s = short_tank(tmp.path(), None);
    let out = tmp.path().join("r");
    std::fs::create_dir(&out).unwrap();
    // Hold the lock a running shoal would hold.
    let f = std::fs::File::create(out.join(".shoal.lock")).unwrap();
    let lock = nix::fcntl::Flock::lock(f, nix::fcntl::FlockArg::LockExclusiveNonblock).unwrap();
    for extra in [&[][..], &["--force"][..]] {
        let o = run(&s, &out, extra);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("another shoal"), "{}", stderr(&o));
        assert!(!out.join("run.lcmlog").exists());
    }
    let o = shoal()
        .arg("eval")
        .arg(&s)
        .args(["--seeds", "1", "--jobs", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(stderr(&o).contains("another shoal"), "{}", stderr(&o));
    // Released (as when the first process dies): the leftover lock file blocks nothing.
    drop(lock);
    ok(&run(&s, &out, &[]));
    assert!(out.join("run.lcmlog").exists());
}

#[test]
fn scenario_names_cannot_leave_the_runs_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path().join("a/b/c");
    std::fs::create_dir_all(&cwd).unwrap();
    let abs = tmp.path().join("abs");
    for name in [
        "../../../escape".to_string(),
        abs.display().to_string(),
        ".hidden".into(),
        "two words".into(),
        "tab\there".into(),
    ] {
        let s = short_tank(tmp.path(), Some(&format!("name = {name:?}")));
        let o = shoal()
            .arg("run")
            .arg(&s)
            .arg("--no-plot")
            .current_dir(&cwd)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{name:?} accepted");
        let e = stderr(&o);
        assert!(e.contains("short.toml") && e.contains("name:"), "{e}");
        assert!(e.contains("not a safe run directory name"), "{e}");
        let o = shoal()
            .arg("eval")
            .arg(&s)
            .args(["--seeds", "1"])
            .current_dir(&cwd)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "eval: {name:?} accepted");
    }
    assert!(!tmp.path().join("escape-seed1").exists());
    assert!(!tmp.path().join("abs-seed1").exists());
    assert!(!cwd.join("runs").exists(), "nothing created");
    assert_eq!(names(tmp.path()), ["a", "short.toml"]);
}

#[test]
fn eval_into_a_used_out_is_refused_and_force_leaves_no_old_summaries() {
    let tmp = tempfile::tempdir().unwrap();
    let s = short_tank(tmp.path(), None);
    let out = tmp.path().join("e");
    let eval = |seeds: &str, extra: &[&str]| {
        shoal()
            .arg("eval")
            .arg(&s)
            .args([
                "--seeds",
                seeds,
                "--first-seed",
                "1",
                "--jobs",
                "1",
                "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    ok(&eval("2", &[]));
    assert_eq!(
        names(&out.join("summaries")),
        ["seed-1.json", "seed-2.json"]
    );
    let o = eval("1", &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not empty"), "{}", stderr(&o));
    ok(&eval("1", &["--force"]));
    assert_eq!(names(&out.join("summaries")), ["seed-1.json"]);
    let e: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    assert_eq!(e["runs"], 1);
    assert_eq!(names(tmp.path()), ["e", "short.toml"]);
}
