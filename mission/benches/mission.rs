//! The three-robots mission end to end in lockstep (`shoal run`'s runner: sim, three drivers,
//! planner, formation, the in-process bus and the log), against the world alone stepped over the
//! same simulated time in the same run, and each module's share: the planner and the formation
//! node replayed on their recorded inputs from that run's log (`shoal replay --module`).
//! Run with: `cargo bench -p mission --bench mission` (about 2 minutes).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::Criterion;
use mission::replay::modules::{self, Module};
use mission::run::runner::{self, RunOptions};
use mission::scenario::setup;
use mission::scenario::Scenario;

fn scenario() -> Scenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/three-robots.toml");
    Scenario::from_file(&p).unwrap_or_else(|e| panic!("{e:#}"))
}

fn run_once(s: &Scenario, dir: &Path) -> runner::RunOutput {
    let mut opts = RunOptions::new(dir);
    opts.plot = false;
    opts.force = true;
    runner::run(s, &opts).unwrap_or_else(|e| panic!("{e:#}"))
}

fn bench(c: &mut Criterion) {
    let s = scenario();
    let tmp = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let first = run_once(&s, &tmp.path().join("first"));
    let sim_s = first.summary.sim_time_s;
    let steps = {
        let w = sim_backend::World::new(setup::sim_config(&s, s.seed))
            .unwrap_or_else(|e| panic!("{e}"));
        (sim_s / w.config().dt_s()).round() as u64
    };
    let events = modules::read_log(&first.log_path).unwrap_or_else(|e| panic!("{e:#}"));
    let source = modules::run_source(&events, None, None).unwrap_or_else(|e| panic!("{e:#}"));

    let mut g = c.benchmark_group("mission_three_robots");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("world_alone", |b| {
        b.iter(|| {
            let mut w = sim_backend::World::new(setup::sim_config(&s, s.seed))
                .unwrap_or_else(|e| panic!("{e}"));
            for _ in 0..steps {
                w.step();
            }
            std::hint::black_box(w.utime())
        })
    });
    g.bench_function("lockstep_run", |b| {
        b.iter(|| run_once(&s, &tmp.path().join("bench")).summary.success)
    });
    for module in [Module::Planner, Module::Formation] {
        g.bench_function(format!("replay_{}", module.name()), |b| {
            b.iter(|| modules::replay_module(module, &source, &events).is_ok())
        });
    }
    g.finish();

    // One more timed pass of each, printed as the ratios BENCHMARKS.md reports.
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64()
    };
    let run_s = time(&mut || {
        run_once(&s, &tmp.path().join("ratio"));
    });
    let world_s = time(&mut || {
        let mut w = sim_backend::World::new(setup::sim_config(&s, s.seed))
            .unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..steps {
            w.step();
        }
    });
    let planner_s = time(&mut || {
        let _ = modules::replay_module(Module::Planner, &source, &events);
    });
    let formation_s = time(&mut || {
        let _ = modules::replay_module(Module::Formation, &source, &events);
    });
    println!(
        "three-robots: {sim_s:.1} s of sim; run {:.0}x real time, world alone {:.0}x; \
         shares of the run: world {:.0} %, planner {:.0} %, formation {:.0} %",
        sim_s / run_s,
        sim_s / world_s,
        100.0 * world_s / run_s,
        100.0 * planner_s / run_s,
        100.0 * formation_s / run_s
    );
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
}
