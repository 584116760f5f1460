//! `shoal gen` as a user meets it: the same seed gives the same file (and the committed copy
//! of seed 1 byte for byte), the file runs, and bad flags are refused with the list of
//! families.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;
use std::process::{Command, Output};

fn shoal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(args)
        .output()
        .unwrap()
}

fn gen_to(seed: u64, extra: &[&str], out: &Path) -> String {
    let seed = seed.to_string();
    let mut args = vec!["gen", "--seed", &seed, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = shoal(&args);
    assert!(
        o.status.success(),
        "shoal gen failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::read_to_string(out).unwrap()
}

#[test]
fn the_same_seed_writes_the_same_file_and_the_committed_copy_of_seed_1() {
    let dir = tempfile::tempdir().unwrap();
    let a = gen_to(1, &[], &dir.path().join("a.toml"));
    let b = gen_to(1, &[], &dir.path().join("b.toml"));
    assert_eq!(a, b);
    let stdout = shoal(&["gen", "--seed", "1"]);
    assert!(stdout.status.success());
    assert_eq!(String::from_utf8(stdout.stdout).unwrap(), a);
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/gen-seed-1.toml");
    let want = std::fs::read_to_string(&committed).unwrap();
    assert!(
        a == want,
        "shoal gen --seed 1 no longer writes {}: a change to the generator changes every \
         generated mission; if that is intended, write the new file there \
         (shoal gen --seed 1 --out {0}) and say so in the commit",
        committed.display()
    );
    let other = gen_to(2, &[], &dir.path().join("c.toml"));
    assert_ne!(a, other);
}

#[test]
fn a_family_flag_is_kept_in_the_file_and_a_bad_one_lists_the_families() {
    let dir = tempfile::tempdir().unwrap();
    let text = gen_to(5, &["--family", "two-faults"], &dir.path().join("f.toml"));
    assert!(text.contains("family two-faults (given with --family)"));
    assert!(text.contains("shoal gen --seed 5 --family two-faults"));
    assert_eq!(text.matches("[[faults]]").count(), 2);

    let o = shoal(&["gen", "--seed", "5", "--family", "meteor"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown family `meteor`"), "{err}");
    assert!(
        err.contains("leader-stop") && err.contains("no-fault"),
        "{err}"
    );
    let o = shoal(&["gen", "--seed", "-3"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_generated_file_runs_as_a_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.toml");
    // A single robot without faults: the cheapest family member to run in a test.
    let mut seed = 1;
    let text = loop {
        let t = gen_to(seed, &["--family", "no-fault"], &path);
        if t.contains("1 robot(s)") {
            break t;
        }
        seed += 1;
        assert!(seed < 200, "no single-robot mission in 200 seeds");
    };
    assert!(text.contains(&format!("name = \"gen-{seed}\"")));
    let out = dir.path().join("run");
    let o = shoal(&[
        "run",
        path.to_str().unwrap(),
        "--no-plot",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["seed"], seed);
    assert_eq!(summary["scenario"], format!("gen-{seed}"));
}
