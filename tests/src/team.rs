//! A mission's processes in a test: `shoal planner`, `shoal formation` and one `shoal robot`
//! per robot on a udpm bus, each killed and reaped if the test fails anywhere, each with its
//! stderr in a file for failure messages, and `shoal sim` to run the scenario.
//!
//! ```no_run
//! # let dir = std::path::Path::new("/tmp");
//! # let url = shoal_tests::netns::TEST_UDPM_URL;
//! let scenario = shoal_tests::peers::workspace_root().join("scenarios/three-robots.toml");
//! let team = shoal_tests::team::Team::start_modules(dir, url, &scenario, &[0, 1, 2]);
//! // ... shoal sim ... then:
//! team.stop();
//! ```

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use crate::child::{interrupt_and_wait, wait_or_kill, KillOnDrop};
use crate::shoal_bin::shoal_bin;

/// Named `shoal` processes.
#[derive(Default)]
pub struct Team {
    procs: Vec<(String, KillOnDrop, PathBuf)>,
}

impl Team {
    /// No processes yet; add them with [`Team::spawn`].
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts `shoal ARGS` as `name`, its stderr in `dir/<name>.stderr`.
    pub fn spawn(&mut self, name: &str, dir: &Path, args: &[&str]) {
        let err = dir.join(format!("{name}.stderr"));
        let child = spawn_shoal(name, args, &err);
        self.procs
            .push((name.to_string(), KillOnDrop::new(child), err));
    }

    /// The planner, the formation node and a `sim://link` robot per id in `robot_ids`, on
    /// `url`, configured from `scenario`; each writes `dir/<name>.stats.json` when stopped.
    /// Start them before `shoal sim` (it waits for the robots' links).
    pub fn start_modules(dir: &Path, url: &str, scenario: &Path, robot_ids: &[i32]) -> Self {
        let scen = scenario.to_str().unwrap();
        let mut team = Self::new();
        for name in ["planner", "formation"] {
            let stats = Self::stats_path_in(dir, name);
            team.spawn(
                name,
                dir,
                &[
                    name,
                    "--lcm-url",
                    url,
                    "--scenario",
                    scen,
                    "--stats-out",
                    stats.to_str().unwrap(),
                ],
            );
        }
        for id in robot_ids {
            let name = format!("robot{id}");
            let backend = format!("sim://link?robot={id}");
            let stats = Self::stats_path_in(dir, &name);
            team.spawn(
                &name,
                dir,
                &[
                    "robot",
                    "--id",
                    &id.to_string(),
                    "--backend",
                    &backend,
                    "--clock",
                    "bus",
                    "--lcm-url",
                    url,
                    "--scenario",
                    scen,
                    "--stats-out",
                    stats.to_str().unwrap(),
                ],
            );
        }
        team
    }

    /// Runs `shoal sim SCENARIO --lcm-url URL --seed SEED --speed SPEED --out DIR/sim
    /// --no-plot EXTRA...` to its end (killed after `limit`, a hang guard) and asserts it
    /// succeeded, with its stderr and the team's in the failure message. Returns the run
    /// directory (`run.lcmlog`, `summary.json`).
    #[allow(clippy::too_many_arguments)]
    pub fn run_sim(
        &self,
        dir: &Path,
        url: &str,
        scenario: &Path,
        seed: u64,
        speed: f64,
        extra: &[&str],
        limit: Duration,
    ) -> PathBuf {
        let sim_dir = dir.join("sim");
        let sim_err = dir.join("sim.stderr");
        let mut args = vec!["sim", scenario.to_str().unwrap(), "--lcm-url", url];
        let (seed, speed) = (seed.to_string(), speed.to_string());
        args.extend(["--seed", &seed, "--speed", &speed]);
        args.extend(["--out", sim_dir.to_str().unwrap(), "--no-plot"]);
        args.extend_from_slice(extra);
        let sim = spawn_shoal("shoal sim", &args, &sim_err);
        let out = wait_or_kill(sim, limit).unwrap();
        assert!(
            out.status.success(),
            "shoal sim failed ({}):\n{}\n{}",
            out.status,
            std::fs::read_to_string(&sim_err).unwrap_or_default(),
            self.logs()
        );
        sim_dir
    }

    /// Where [`Team::start_modules`] has process `name` write its statistics.
    pub fn stats_path_in(dir: &Path, name: &str) -> PathBuf {
        dir.join(format!("{name}.stats.json"))
    }

    /// Process names, in start order.
    pub fn names(&self) -> Vec<String> {
        self.procs.iter().map(|(n, _, _)| n.clone()).collect()
    }

    /// Every process's stderr tail, for failure messages.
    pub fn logs(&self) -> String {
        self.procs
            .iter()
            .map(|(n, _, p)| {
                let t = std::fs::read_to_string(p).unwrap_or_default();
                let tail: Vec<&str> = t.lines().rev().take(15).collect();
                format!(
                    "--- {n}\n{}",
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Interrupts every process (as Ctrl-C would) and waits for it; panics if one does not
    /// exit successfully.
    pub fn stop(self) {
        for (name, guard, err) in self.procs {
            let child: Child = guard.into_inner();
            match interrupt_and_wait(child, Duration::from_secs(10)) {
                Ok(out) => assert!(
                    out.status.success(),
                    "{name} exited with {}: {}",
                    out.status,
                    std::fs::read_to_string(&err).unwrap_or_default()
                ),
                Err(e) => panic!("stopping {name}: {e}"),
            }
        }
    }
}

/// `shoal ARGS` with `RUST_LOG=warn`, no stdin or stdout, stderr into `err`.
fn spawn_shoal(name: &str, args: &[&str], err: &Path) -> Child {
    Command::new(shoal_bin())
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(err).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {name}: {e}"))
}
