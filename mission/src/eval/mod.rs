//! `shoal eval SCENARIO --seeds N [--jobs J]`: runs seeds `first..first+N` of one scenario
//! (each its own lockstep run on its own `memq://` bus), keeps every run's summary and
//! aggregates them into `eval.json`. `shoal eval --generated N` does the same over generated
//! missions ([`crate::scenario::generate`], one per seed), with a breakdown by family and, for every
//! failing seed, the command that reproduces it.

pub mod markdown;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::Context;
use serde::{Deserialize, Serialize};

use crate::measure::recovery::{self, Role};
use crate::measure::summary::Summary;
use crate::run::runner::{self, RunOptions};
use crate::scenario::generate::{self, Family};
use crate::scenario::Scenario;

/// How to evaluate.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The first seed: runs are seeds `first_seed..first_seed + seeds`.
    pub first_seed: u64,
    /// How many seeds to run.
    pub seeds: u64,
    /// Runs at once, one thread each (0 counts as 1).
    pub jobs: usize,
    /// `eval.json` and `summaries/seed-<N>.json` go here.
    pub out_dir: PathBuf,
    /// Keep each run's directory (log, plot) under `runs/seed-<N>/`.
    pub keep_runs: bool,
    /// Draw a progress bar (only when stderr is a terminal).
    pub progress: bool,
    /// Set to stop early (SIGINT): no new seed starts, the runs under way end as interrupted and
    /// the report is marked partial.
    pub stop: Arc<AtomicBool>,
}

/// Order statistics of a sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Finite values in the sample (the others are left out of every figure).
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// Sorted value at rank `round(0.5 (n - 1))` (nearest rank, no interpolation).
    pub median: f64,
    /// Sorted value at rank `round(0.9 (n - 1))`.
    pub p90: f64,
    /// Sorted value at rank `round(0.95 (n - 1))`.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Stats {
    /// Statistics of the finite values of `v` (all zero when there are none).
    pub fn of(v: &[f64]) -> Self {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if s.is_empty() {
            return Self::default();
        }
        s.sort_by(f64::total_cmp);
        let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
        Self {
            n: s.len(),
            mean: s.iter().sum::<f64>() / s.len() as f64,
            min: s[0],
            median: q(0.5),
            p90: q(0.9),
            p95: q(0.95),
            max: s[s.len() - 1],
        }
    }
}

/// A run that did not succeed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The run's seed.
    pub seed: u64,
    /// Why: what the summary missed (`not complete (...)`, `N collisions`, `robot K not at its
    /// place ...`), or for [`EvalReport::errors`] the run's error or `interrupted`.
    pub reason: String,
    /// Generated missions: the seed's family.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<String>,
    /// Generated missions: the command that reproduces the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reproduce: Option<String>,
}

/// Where an evaluation's runs come from.
#[derive(Debug, Clone, Copy)]
pub enum Missions<'a> {
    /// One scenario, run at every seed.
    Scenario(&'a Scenario),
    /// A generated mission per seed (`shoal gen --seed K`), of one family or of the mix.
    Generated {
        /// The family of every mission; `None`: each seed's family drawn from the default mix
        /// ([`Family::MIX`]).
        family: Option<Family>,
    },
}

impl Missions<'_> {
    /// The name of the evaluation (`scenario` in `eval.json`).
    pub fn name(&self) -> String {
        match self {
            Missions::Scenario(s) => s.name.clone(),
            Missions::Generated { family: None } => "generated".into(),
            Missions::Generated { family: Some(f) } => format!("generated-{f}"),
        }
    }

    /// The command that reproduces the run of `seed` (generated missions).
    pub fn reproduce(&self, seed: u64) -> Option<String> {
        match self {
            Missions::Scenario(_) => None,
            Missions::Generated { family } => {
                let fam = family.map(|f| format!(" --family {f}")).unwrap_or_default();
                Some(format!(
                    "shoal gen --seed {seed}{fam} --out gen-{seed}.toml && shoal run gen-{seed}.toml"
                ))
            }
        }
    }
}

/// One family's share of a generated evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilyReport {
    /// The family's name ([`Family::name`]).
    pub family: String,
    /// The figures of this family's runs alone (its `total_wall_s`: their wall times summed).
    pub report: EvalReport,
}

/// The aggregate written to `eval.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// The scenario's name, `generated` or `generated-<family>` ([`Missions::name`]); in
    /// [`FamilyReport::report`], the family's name.
    pub scenario: String,
    /// Interrupted (SIGINT/SIGTERM/SIGHUP): the figures cover only the runs that finished.
    #[serde(default)]
    pub partial: bool,
    /// Seeds asked for but not run to their end (interrupted or never started).
    #[serde(default)]
    pub seeds_not_run: usize,
    /// The first seed of the evaluation.
    pub first_seed: u64,
    /// Runs that finished (no error, not interrupted): the figures cover these only.
    pub runs: usize,
    /// Runs at once ([`EvalOptions::jobs`]).
    pub jobs: usize,
    /// Runs whose summary says `success`.
    pub successes: usize,
    /// `successes / runs` (0 without runs).
    pub success_rate: f64,
    /// Runs with at least one collision, powered or not.
    pub runs_with_collisions: usize,
    /// Runs where a robot with propulsion hit something (these runs fail).
    pub runs_with_powered_collisions: usize,
    /// Collisions summed over runs.
    pub collisions_total: u64,
    /// Of those, collisions of a robot whose propulsion had failed (they do not fail a run).
    pub collisions_unpowered: u64,
    /// Per run: planned path length over the optimal one (runs where both are known).
    pub planned_over_optimal: Stats,
    /// Per run with samples: RMS distance of the leader to its plan, m.
    pub tracking_rms_m: Stats,
    /// Per run: the smallest hull-to-pillar gap of any robot, m.
    pub min_obstacle_clearance_m: Stats,
    /// Per run: the smallest hull-to-pillar gap of a robot with propulsion, m.
    #[serde(default)]
    pub min_powered_obstacle_clearance_m: Stats,
    /// Per run: the smallest hull-to-hull gap of a pair with at least one robot with
    /// propulsion, m.
    #[serde(default)]
    pub min_powered_robot_separation_m: Stats,
    /// Per run: control ticks where a driver's safety layer changed the velocity (all robots).
    #[serde(default)]
    pub safety_interventions: Stats,
    /// Per run: plans published per simulated second.
    #[serde(default)]
    pub plans_per_s: Stats,
    /// Per run: the planner's path flips (replacements straying far from the previous route).
    #[serde(default)]
    pub path_flips: Stats,
    /// Per run with V-mode samples: RMS distance of the healthy robots to their ideal slots, m.
    pub formation_v_rms_m: Stats,
    /// Per run with V-mode samples: the largest distance to an ideal slot, m.
    pub formation_v_max_m: Stats,
    /// Per run with line-mode samples: RMS spacing error of the settled followers, m.
    pub line_spacing_rms_m: Stats,
    /// Per run with line-mode samples: the largest spacing error magnitude, m.
    pub line_spacing_max_m: Stats,
    /// Faults summed over runs.
    pub faults_injected: usize,
    /// Of those, faults some signal detected.
    pub faults_detected: usize,
    /// `faults_detected / faults_injected` (0 without faults).
    pub fault_detection_rate: f64,
    /// Injection to first detection of every detected fault, s.
    pub detection_latency_s: Stats,
    /// Runs with at least one injected fault.
    pub fault_runs: usize,
    /// Fault runs that recovered (see [`crate::measure::recovery`]: success, and each fault detected
    /// and handled as promised for its kind and the role of its robot).
    pub recovered_runs: usize,
    /// recovered_runs / fault_runs.
    pub recovery_rate: f64,
    /// Faults on the robot leading at injection ([`Role::Leader`]).
    pub leader_faults: usize,
    /// Of those, the faults whose leader was replaced (a leader change away from it).
    pub leaders_replaced: usize,
    /// Faults on a follower ([`Role::Follower`]).
    pub follower_faults: usize,
    /// Of those, the faults whose robot the formation took out (final role `faulty`).
    pub followers_taken_out: usize,
    /// Robots without an injected fault that the formation took out (false motion faults),
    /// summed over runs.
    pub healthy_taken_out: usize,
    /// Runs where the formation took out at least one robot without an injected fault.
    pub runs_with_healthy_taken_out: usize,
    /// Per run with a formation: changes from one real leader to another.
    pub leader_changes: Stats,
    /// Per complete run: first `SHOAL_GOAL` to completion, s.
    pub mission_time_s: Stats,
    /// Per run: wall time of the step loop, s.
    pub wall_s_per_run: Stats,
    /// Per run: sim seconds per wall second.
    pub sim_over_wall: Stats,
    /// Wall time of the whole evaluation, s.
    pub total_wall_s: f64,
    /// Finished runs that did not succeed, in seed order.
    pub failures: Vec<Failure>,
    /// Runs that errored or were interrupted (not in the numbers above).
    pub errors: Vec<Failure>,
    /// Generated missions: the same figures per family (by family name).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub by_family: Vec<FamilyReport>,
}

fn failure_reason(s: &Summary) -> String {
    let mut r = Vec::new();
    if !s.complete {
        r.push(format!("not complete ({})", s.end_reason));
    }
    let powered = s.collisions.total - s.collisions.unpowered;
    if powered > 0 {
        r.push(format!("{powered} collisions"));
    }
    for x in s.robots.iter().filter(|x| x.expected && !x.goal_reached) {
        r.push(format!(
            "robot {} not at its place ({:.2} m from the goal)",
            x.id, x.final_distance_to_goal_m
        ));
    }
    r.join("; ")
}

/// Aggregates summaries (in seed order); `first_leader` is the scenario's first leader.
pub fn aggregate(
    scenario: &str,
    first_leader: i32,
    opts: &EvalOptions,
    runs: &[(u64, Summary)],
    errors: Vec<Failure>,
    total_wall_s: f64,
) -> EvalReport {
    let col = |f: &dyn Fn(&Summary) -> Option<f64>| -> Vec<f64> {
        runs.iter().filter_map(|(_, s)| f(s)).collect()
    };
    let successes = runs.iter().filter(|(_, s)| s.success).count();
    let faults: Vec<_> = runs.iter().flat_map(|(_, s)| s.faults.iter()).collect();
    let detected = faults.iter().filter(|f| f.detected_s.is_some()).count();
    let recovery: Vec<bool> = runs
        .iter()
        .filter_map(|(_, s)| recovery::recovered(s, first_leader))
        .collect();
    let recovered = recovery.iter().filter(|r| **r).count();
    let outcomes: Vec<_> = runs
        .iter()
        .flat_map(|(_, s)| {
            s.faults
                .iter()
                .map(|f| recovery::outcome(s, first_leader, f))
        })
        .collect();
    let of_role = |role: Role| outcomes.iter().filter(move |o| o.role == role);
    let rate = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let form = |f: &dyn Fn(&crate::measure::summary::FormationSummary) -> Option<f64>| {
        col(&|s| s.formation.as_ref().and_then(f))
    };
    EvalReport {
        scenario: scenario.to_string(),
        partial: false,
        seeds_not_run: 0,
        first_seed: opts.first_seed,
        runs: runs.len(),
        jobs: opts.jobs,
        successes,
        success_rate: rate(successes, runs.len()),
        runs_with_collisions: runs.iter().filter(|(_, s)| s.collisions.total > 0).count(),
        runs_with_powered_collisions: runs
            .iter()
            .filter(|(_, s)| s.collisions.total > s.collisions.unpowered)
            .count(),
        collisions_total: runs.iter().map(|(_, s)| s.collisions.total).sum(),
        collisions_unpowered: runs.iter().map(|(_, s)| s.collisions.unpowered).sum(),
        planned_over_optimal: Stats::of(&col(&|s| s.path.planned_over_optimal)),
        tracking_rms_m: Stats::of(&col(&|s| {
            (s.tracking_error.samples > 0).then_some(s.tracking_error.rms_m)
        })),
        min_obstacle_clearance_m: Stats::of(&col(&|s| s.min_obstacle_clearance_m)),
        min_powered_obstacle_clearance_m: Stats::of(&col(&|s| {
            s.safety.min_powered_obstacle_clearance_m
        })),
        min_powered_robot_separation_m: Stats::of(&col(&|s| {
            s.safety.min_powered_robot_separation_m
        })),
        safety_interventions: Stats::of(&col(&|s| Some(s.safety.interventions() as f64))),
        plans_per_s: Stats::of(&col(&|s| s.plans_per_s)),
        path_flips: Stats::of(&col(&|s| s.planner.map(|p| p.path_flips as f64))),
        formation_v_rms_m: Stats::of(&form(&|f| {
            (f.v_error.samples > 0).then_some(f.v_error.rms_m)
        })),
        formation_v_max_m: Stats::of(&form(&|f| {
            (f.v_error.samples > 0).then_some(f.v_error.max_m)
        })),
        line_spacing_rms_m: Stats::of(&form(&|f| {
            (f.line_spacing_error.samples > 0).then_some(f.line_spacing_error.rms_m)
        })),
        line_spacing_max_m: Stats::of(&form(&|f| {
            (f.line_spacing_error.samples > 0).then_some(f.line_spacing_error.max_m)
        })),
        faults_injected: faults.len(),
        faults_detected: detected,
        fault_detection_rate: rate(detected, faults.len()),
        detection_latency_s: Stats::of(
            &faults
                .iter()
                .filter_map(|f| f.latency_s)
                .collect::<Vec<_>>(),
        ),
        fault_runs: recovery.len(),
        recovered_runs: recovered,
        recovery_rate: rate(recovered, recovery.len()),
        leader_faults: of_role(Role::Leader).count(),
        leaders_replaced: of_role(Role::Leader).filter(|o| o.leader_replaced).count(),
        follower_faults: of_role(Role::Follower).count(),
        followers_taken_out: of_role(Role::Follower).filter(|o| o.taken_out).count(),
        healthy_taken_out: runs
            .iter()
            .map(|(_, s)| recovery::healthy_taken_out(s).len())
            .sum(),
        runs_with_healthy_taken_out: runs
            .iter()
            .filter(|(_, s)| !recovery::healthy_taken_out(s).is_empty())
            .count(),
        leader_changes: Stats::of(&form(&|f| Some(f.leader_changes.len() as f64))),
        mission_time_s: Stats::of(&col(&|s| s.mission_time_s)),
        wall_s_per_run: Stats::of(&col(&|s| s.timing.map(|t| t.wall_s))),
        sim_over_wall: Stats::of(&col(&|s| s.timing.map(|t| t.sim_over_wall))),
        total_wall_s,
        failures: runs
            .iter()
            .filter(|(_, s)| !s.success)
            .map(|(seed, s)| Failure {
                seed: *seed,
                reason: failure_reason(s),
                family: None,
                reproduce: None,
            })
            .collect(),
        errors,
        by_family: Vec::new(),
    }
}

fn stats_row(name: &str, s: &Stats, unit: &str) -> String {
    if s.n == 0 {
        return format!("  {name:<30} -\n");
    }
    format!(
        "  {name:<30} mean {:.3}{unit}, median {:.3}{unit}, p90 {:.3}{unit}, p95 {:.3}{unit}, min {:.3}{unit}, max {:.3}{unit} (n={})\n",
        s.mean, s.median, s.p90, s.p95, s.min, s.max, s.n
    )
}

fn pct(a: usize, b: usize) -> String {
    if b == 0 {
        "-".into()
    } else {
        format!("{a}/{b} ({:.0}%)", 100.0 * a as f64 / b as f64)
    }
}

impl EvalReport {
    /// Header of the campaign table (`eval.md`, `scripts/campaign.sh`).
    pub fn markdown_header() -> String {
        "| scenario | N | success | runs with powered collisions (unpowered hits) | faults detected | \
         detection latency s (min / median / p90 / max) | recovery | leaders replaced | \
         followers taken out | healthy robots taken out (runs) | mission time s (median) | wall s |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|"
            .into()
    }

    /// This evaluation as one row of [`Self::markdown_header`]'s table.
    pub fn markdown_row(&self) -> String {
        let (scenario, n) = if self.partial {
            (
                format!("{} (PARTIAL: interrupted)", self.scenario),
                format!("{} of {}", self.runs, self.runs + self.seeds_not_run),
            )
        } else {
            (self.scenario.clone(), self.runs.to_string())
        };
        let l = &self.detection_latency_s;
        let latency = if l.n == 0 {
            "-".into()
        } else {
            format!(
                "{:.1} / {:.1} / {:.1} / {:.1}",
                l.min, l.median, l.p90, l.max
            )
        };
        let mission = if self.mission_time_s.n == 0 {
            "-".into()
        } else {
            format!("{:.1}", self.mission_time_s.median)
        };
        format!(
            "| {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} | {} ({}) | {} | {:.0} |",
            scenario,
            n,
            pct(self.successes, self.runs),
            self.runs_with_powered_collisions,
            self.collisions_unpowered,
            pct(self.faults_detected, self.faults_injected),
            latency,
            pct(self.recovered_runs, self.fault_runs),
            pct(self.leaders_replaced, self.leader_faults),
            pct(self.followers_taken_out, self.follower_faults),
            self.healthy_taken_out,
            self.runs_with_healthy_taken_out,
            mission,
            self.total_wall_s
        )
    }

    /// The human-readable table.
    pub fn table(&self) -> String {
        let mut t = String::new();
        if self.partial {
            t += &format!(
                "  PARTIAL (interrupted): {} of {} seeds not run; the figures cover {} runs\n",
                self.seeds_not_run,
                self.runs + self.seeds_not_run,
                self.runs
            );
        }
        t += &format!(
            "  {:<30} {} seeds {}..{} ({} jobs)\n",
            "scenario",
            self.scenario,
            self.first_seed,
            self.first_seed + self.runs as u64 + self.errors.len() as u64 - 1,
            self.jobs
        );
        t += &format!(
            "  {:<30} {}/{} = {:.1}%{}\n",
            "success",
            self.successes,
            self.runs,
            100.0 * self.success_rate,
            if self.partial {
                format!(" (PARTIAL: {} seeds not run)", self.seeds_not_run)
            } else {
                String::new()
            }
        );
        t += &format!(
            "  {:<30} {} in {} runs (unpowered {}; runs with a powered collision {})\n",
            "collisions",
            self.collisions_total,
            self.runs_with_collisions,
            self.collisions_unpowered,
            self.runs_with_powered_collisions
        );
        t += &stats_row("planned / optimal path", &self.planned_over_optimal, "");
        t += &stats_row("tracking error RMS", &self.tracking_rms_m, " m");
        t += &stats_row(
            "min obstacle clearance",
            &self.min_obstacle_clearance_m,
            " m",
        );
        t += &stats_row(
            "min powered obstacle clearance",
            &self.min_powered_obstacle_clearance_m,
            " m",
        );
        t += &stats_row(
            "min powered robot separation",
            &self.min_powered_robot_separation_m,
            " m",
        );
        t += &stats_row(
            "safety interventions (ticks)",
            &self.safety_interventions,
            "",
        );
        t += &stats_row("plans per second", &self.plans_per_s, "");
        t += &stats_row("path flips", &self.path_flips, "");
        t += &stats_row("formation V error RMS", &self.formation_v_rms_m, " m");
        t += &stats_row("line spacing error RMS", &self.line_spacing_rms_m, " m");
        t += &format!(
            "  {:<30} {}/{} = {:.1}%\n",
            "faults detected",
            self.faults_detected,
            self.faults_injected,
            100.0 * self.fault_detection_rate
        );
        t += &stats_row("detection latency", &self.detection_latency_s, " s");
        t += &format!(
            "  {:<30} {}/{} = {:.1}% (leaders replaced {}/{}, followers taken out {}/{})\n",
            "recovery (fault runs)",
            self.recovered_runs,
            self.fault_runs,
            100.0 * self.recovery_rate,
            self.leaders_replaced,
            self.leader_faults,
            self.followers_taken_out,
            self.follower_faults
        );
        t += &format!(
            "  {:<30} {} in {} runs\n",
            "healthy robots taken out", self.healthy_taken_out, self.runs_with_healthy_taken_out
        );
        t += &stats_row("leader changes", &self.leader_changes, "");
        t += &stats_row("mission time", &self.mission_time_s, " s");
        t += &stats_row("wall time per run", &self.wall_s_per_run, " s");
        t += &stats_row("sim time / wall time", &self.sim_over_wall, "x");
        t += &format!("  {:<30} {:.1} s\n", "total wall time", self.total_wall_s);
        for f in &self.failures {
            t += &format!("  failed seed {:<18} {}\n", f.seed, f.reason);
        }
        for e in &self.errors {
            t += &format!("  error seed {:<19} {}\n", e.seed, e.reason);
        }
        t
    }
}

/// The scenario of `seed` (generated missions are also written to `scenarios/seed-K.toml`).
fn mission_of(
    missions: Missions<'_>,
    opts: &EvalOptions,
    seed: u64,
) -> crate::Result<(Scenario, Option<Family>)> {
    match missions {
        Missions::Scenario(s) => Ok((s.clone(), None)),
        Missions::Generated { family } => {
            let g = generate::generate(seed, family)?;
            let path = opts
                .out_dir
                .join("scenarios")
                .join(format!("seed-{seed}.toml"));
            crate::run::rundir::write_file(&path, g.text.as_bytes())?;
            Ok((g.scenario, Some(g.mission.family)))
        }
    }
}

fn run_one(
    missions: Missions<'_>,
    opts: &EvalOptions,
    seed: u64,
) -> crate::Result<(Summary, Option<Family>, i32)> {
    let (scenario, family) = mission_of(missions, opts, seed)?;
    let keep = opts.out_dir.join("runs").join(format!("seed-{seed}"));
    let tmp;
    let dir: &Path = if opts.keep_runs {
        &keep
    } else {
        tmp = tempfile::Builder::new().prefix("shoal-eval-").tempdir()?;
        tmp.path()
    };
    let mut ro = RunOptions::new(dir);
    ro.seed = Some(seed);
    ro.plot = opts.keep_runs;
    ro.stop = opts.stop.clone();
    let out = runner::run(&scenario, &ro)?;
    runner::write_json(
        &opts
            .out_dir
            .join("summaries")
            .join(format!("seed-{seed}.json")),
        &out.summary,
    )?;
    Ok((out.summary, family, scenario.first_leader()))
}

/// Runs the seeds of one scenario on `opts.jobs` threads and writes `eval.json`.
pub fn evaluate(scenario: &Scenario, opts: &EvalOptions) -> crate::Result<EvalReport> {
    evaluate_missions(Missions::Scenario(scenario), opts)
}

/// One finished run: seed, summary, family (generated), first leader.
type Finished = (u64, Summary, Option<Family>, i32);

/// Runs the seeds of `missions` on `opts.jobs` threads and writes `eval.json` and `eval.md`.
pub fn evaluate_missions(missions: Missions<'_>, opts: &EvalOptions) -> crate::Result<EvalReport> {
    std::fs::create_dir_all(opts.out_dir.join("summaries"))
        .with_context(|| format!("creating {}", opts.out_dir.display()))?;
    if matches!(missions, Missions::Generated { .. }) {
        std::fs::create_dir_all(opts.out_dir.join("scenarios"))
            .with_context(|| format!("creating {}", opts.out_dir.display()))?;
    }
    let n = usize::try_from(opts.seeds)
        .map_err(|e| crate::Error::Scenario(format!("too many seeds: {e}")))?;
    type Slot = Option<crate::Result<(Summary, Option<Family>, i32)>>;
    let results: Mutex<Vec<Slot>> = Mutex::new((0..n).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let bar = progress(opts.progress, opts.seeds);
    let started = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1) {
            scope.spawn(|| loop {
                if opts.stop.load(Ordering::Relaxed) {
                    return;
                }
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    return;
                }
                let seed = opts.first_seed + i as u64;
                let r = run_one(missions, opts, seed);
                if let Ok(mut g) = results.lock() {
                    if let Some(slot) = g.get_mut(i) {
                        *slot = Some(r);
                    }
                }
                if let Some(b) = &bar {
                    b.inc(1);
                }
            });
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let total_wall_s = started.elapsed().as_secs_f64();
    let results = results
        .into_inner()
        .map_err(|_| crate::Error::Run("a run thread panicked".into()))?;
    let mut runs: Vec<Finished> = Vec::new();
    let mut errors = Vec::new();
    let mut not_run = 0;
    for (i, r) in results.into_iter().enumerate() {
        let seed = opts.first_seed + i as u64;
        let error = |reason: String| Failure {
            seed,
            reason,
            family: None,
            reproduce: missions.reproduce(seed),
        };
        match r {
            Some(Ok((s, fam, leader))) if s.end_reason != "interrupted" => {
                runs.push((seed, s, fam, leader));
            }
            Some(Ok(_)) => {
                not_run += 1;
                errors.push(error("interrupted".into()));
            }
            Some(Err(e)) => errors.push(error(e.report())),
            None => {
                not_run += 1;
                errors.push(error("not run (interrupted)".into()));
            }
        }
    }
    let mut report = report_of(missions, opts, &runs, errors, total_wall_s);
    report.partial = not_run > 0 || opts.stop.load(Ordering::Relaxed);
    report.seeds_not_run = not_run;
    runner::write_json(&opts.out_dir.join("eval.json"), &report)?;
    let md = opts.out_dir.join("eval.md");
    crate::run::rundir::write_file(&md, report.markdown().as_bytes())?;
    Ok(report)
}

/// The report of finished runs: the whole, and for generated missions each family.
fn report_of(
    missions: Missions<'_>,
    opts: &EvalOptions,
    runs: &[Finished],
    errors: Vec<Failure>,
    total_wall_s: f64,
) -> EvalReport {
    let first_leader = match missions {
        Missions::Scenario(s) => s.first_leader(),
        // Generated missions rank robot 0 first.
        Missions::Generated { .. } => runs.first().map_or(0, |r| r.3),
    };
    let label = |runs: &[Finished]| -> Vec<(u64, Summary)> {
        runs.iter().map(|(k, s, _, _)| (*k, s.clone())).collect()
    };
    let annotate = |r: &mut EvalReport, runs: &[Finished]| {
        for f in &mut r.failures {
            f.family = runs
                .iter()
                .find(|x| x.0 == f.seed)
                .and_then(|x| x.2)
                .map(|x| x.name().to_string());
            f.reproduce = missions.reproduce(f.seed);
        }
    };
    let mut report = aggregate(
        &missions.name(),
        first_leader,
        opts,
        &label(runs),
        errors,
        total_wall_s,
    );
    annotate(&mut report, runs);
    if matches!(missions, Missions::Generated { .. }) {
        for (family, _) in Family::MIX {
            let of: Vec<Finished> = runs
                .iter()
                .filter(|r| r.2 == Some(family))
                .cloned()
                .collect();
            if of.is_empty() {
                continue;
            }
            let wall: f64 = of.iter().filter_map(|r| r.1.timing.map(|t| t.wall_s)).sum();
            let mut r = aggregate(
                family.name(),
                first_leader,
                opts,
                &label(&of),
                Vec::new(),
                wall,
            );
            annotate(&mut r, &of);
            report.by_family.push(FamilyReport {
                family: family.name().into(),
                report: r,
            });
        }
    }
    report
}

fn progress(enabled: bool, n: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar =
        indicatif::ProgressBar::with_draw_target(Some(n), indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} runs {pos}/{len} [{bar:40}] {elapsed_precise} eta {eta}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    Some(bar)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_order() {
        let s = Stats::of(&[3.0, 1.0, 2.0, f64::NAN, 4.0]);
        assert_eq!((s.n, s.min, s.max, s.median), (4, 1.0, 4.0, 3.0));
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert_eq!(Stats::of(&[]).n, 0);
        let s = Stats::of(&(1..=10).map(f64::from).collect::<Vec<_>>());
        assert_eq!((s.median, s.p90, s.p95), (6.0, 9.0, 10.0));
    }

    #[test]
    fn aggregate_counts_recovery_by_role_and_fills_the_row() {
        let text = include_str!("../../tests/fixtures/summary-leader-fault.json");
        let ok: Summary = serde_json::from_str(text).unwrap();
        let mut lost = ok.clone();
        lost.success = false;
        if let Some(f) = lost.formation.as_mut() {
            f.leader_changes.clear();
        }
        lost.faults[0].detected_s = None;
        lost.faults[0].latency_s = None;
        let opts = EvalOptions {
            first_seed: 1,
            seeds: 2,
            jobs: 1,
            out_dir: PathBuf::new(),
            keep_runs: false,
            progress: false,
            stop: Arc::new(AtomicBool::new(false)),
        };
        let r = aggregate("x", 0, &opts, &[(1, ok), (2, lost)], Vec::new(), 1.0);
        assert_eq!((r.fault_runs, r.recovered_runs), (2, 1));
        assert_eq!((r.leader_faults, r.leaders_replaced), (2, 1));
        assert_eq!((r.follower_faults, r.followers_taken_out), (0, 0));
        assert_eq!((r.faults_injected, r.faults_detected), (2, 1));
        assert_eq!(r.detection_latency_s.n, 1);
        assert_eq!(r.failures.len(), 1);
        assert_eq!(r.failures[0].seed, 2);
        let row = r.markdown_row();
        assert!(row.starts_with("| x | 2 | 1/2 (50%) |"), "{row}");
        assert!(
            row.contains("| 1/2 (50%) | 1/2 (50%) | - | 0 (0) |"),
            "{row}"
        );
        assert_eq!((r.healthy_taken_out, r.runs_with_healthy_taken_out), (0, 0));
        let cols = |t: &str| t.matches('|').count();
        assert_eq!(
            cols(&row),
            cols(EvalReport::markdown_header().lines().next().unwrap())
        );
        // An interrupted evaluation says so in its row and table, never a bare "2/2".
        let mut p = r.clone();
        p.partial = true;
        p.seeds_not_run = 18;
        let row = p.markdown_row();
        assert!(
            row.starts_with("| x (PARTIAL: interrupted) | 2 of 20 |"),
            "{row}"
        );
        assert_eq!(cols(&row), cols(&r.markdown_row()));
        let t = p.table();
        assert!(
            t.contains("PARTIAL (interrupted): 18 of 20 seeds not run"),
            "{t}"
        );
        assert!(t.contains("(PARTIAL: 18 seeds not run)"), "{t}");
        assert!(!r.table().contains("PARTIAL"));
    }
}
