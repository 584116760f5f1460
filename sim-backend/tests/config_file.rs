//! Config files and sim:// URLs that point at them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use sim_backend::{Bounds, FaultKind, SimConfig, SimUrl};
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

#[test]
fn readme_example_loads() {
    let cfg = SimConfig::from_file(&fixture("tank.toml")).unwrap();
    assert_eq!(cfg.seed, 42);
    assert_eq!(cfg.robots.len(), 1);
    assert_eq!(cfg.obstacles[0].id, 7);
    assert_eq!(cfg.faults[0].fault, FaultKind::PropulsionStop);
    assert!(matches!(cfg.bounds, Bounds::Tank { .. }));
    // Unset fields keep their defaults.
    assert_eq!(cfg.sensing.latency_s, 0.15);
}

#[test]
fn url_with_config_target_opens_that_world() {
    use hal::Backend;
    let url = format!(
        "sim://{}?robot=0&seed=5&advance=self",
        fixture("tank.toml").display()
    );
    let mut robot = SimUrl::parse(&url).unwrap().open().unwrap();
    robot.advance_to(31_000_000).unwrap();
    let w = sim_backend::lock(robot.world()).unwrap();
    assert_eq!(w.seed(), 5);
    assert!(
        w.truth().robots[0].propulsion_failed,
        "the file's fault is scheduled"
    );
    assert_eq!(
        w.truth().obstacles.len(),
        1,
        "the file's obstacle appeared at 20 s"
    );
}

#[test]
fn invalid_files_are_errors_not_panics() {
    let e = SimConfig::from_file(&fixture("bad_fault_robot.toml")).unwrap_err();
    assert!(e.to_string().contains("robot 3"), "{e}");
    assert!(SimConfig::from_file(&fixture("missing.toml")).is_err());
    let url = format!("sim://{}?robot=1", fixture("tank.toml").display());
    assert!(
        SimUrl::parse(&url).unwrap().open().is_err(),
        "the file has one robot"
    );
}
