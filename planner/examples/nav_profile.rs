//! Profiling helper for navigation in unknown terrain (the scenarios of
//! `cargo bench -p planner`, without criterion), e.g. under `perf record`:
//!
//! ```text
//! cargo run --release -p planner --example nav_profile -- [dstar|astar|astar_sg|all] [reps]
//! cargo run --release -p planner --example nav_profile -- hist
//! ```
//!
//! The first form prints the thread CPU time spent planning per run (what the bench times:
//! replans and next-cell choices, not sensing or map updates), expansions, replans and
//! steps; `hist` prints the distribution of expansions per replan.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::time::Duration;

use planner::astar::TieBreak;
use planner::graph::NodeId;
use planner::grid::Grid;
use planner::mapgen;
use planner::nav::{self, AStarReplanner, DStarReplanner, PlanTimer, RecordExpansions, Replanner};

const SIZE: u32 = 512;

fn cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return Duration::ZERO;
    }
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// Sums thread CPU time spent planning (between `begin` and `end`), as the bench does.
#[derive(Default)]
struct CpuTimer {
    since: Duration,
    total: Duration,
}

impl PlanTimer for CpuTimer {
    fn begin(&mut self) {
        self.since = cpu();
    }
    fn end(&mut self) {
        self.total += cpu().saturating_sub(self.since);
    }
}

thread_local! {
    /// D* Lite re-keys over every run so far.
    static REKEYS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// One navigation run of the planner `kind` from `s` to `t` with sensor radius `r`.
fn run(
    kind: &str,
    g: &Grid,
    s: NodeId,
    t: NodeId,
    r: u32,
    timer: &mut CpuTimer,
) -> (nav::NavStats, Vec<u64>) {
    let mut go = |inner| {
        let mut rp = RecordExpansions::new(inner);
        let st = nav::navigate(g, s, t, r, &mut rp, timer).expect("navigation");
        (st, rp)
    };
    match kind {
        "dstar" => {
            let (st, rp) = go(Planner::DStar(DStarReplanner::default()));
            if let Planner::DStar(d) = &rp.inner {
                let rekeys = d.dstar().map_or(0, |d| d.rekeys_total());
                REKEYS.with(|c| c.set(c.get() + rekeys));
            }
            (st, rp.expansions)
        }
        "astar" => {
            let (st, rp) = go(Planner::AStar(AStarReplanner::default()));
            (st, rp.expansions)
        }
        _ => {
            let tie = TieBreak::SmallerG;
            let (st, rp) = go(Planner::AStar(AStarReplanner::with_tie_break(tie)));
            (st, rp.expansions)
        }
    }
}

/// The planners compared, behind one type so that `run` has one driver.
enum Planner {
    DStar(DStarReplanner),
    AStar(AStarReplanner),
}

impl Replanner for Planner {
    fn replan(
        &mut self,
        known: &mut Grid,
        start: NodeId,
        goal: NodeId,
    ) -> planner::Result<(bool, u64)> {
        match self {
            Planner::DStar(p) => p.replan(known, start, goal),
            Planner::AStar(p) => p.replan(known, start, goal),
        }
    }

    fn next_cell(&mut self, known: &Grid, pos: NodeId) -> Option<NodeId> {
        match self {
            Planner::DStar(p) => p.next_cell(known, pos),
            Planner::AStar(p) => p.next_cell(known, pos),
        }
    }
}

fn describe(mut v: Vec<u64>) -> String {
    let Some(&first) = v.first() else {
        return "no replans".into();
    };
    let total: u64 = v.iter().sum();
    v.sort_unstable();
    let n = v.len();
    let top: u64 = v[n - n.div_ceil(10)..].iter().sum();
    format!(
        "first {first} total {total} replans {n} p50 {} p90 {} max {} top-10% share {:.0}%",
        v[n / 2],
        v[n * 9 / 10],
        v[n - 1],
        100.0 * top as f64 / total.max(1) as f64
    )
}

fn main() {
    let mode = std::env::args().nth(1).unwrap_or_else(|| "all".into());
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let maps = [
        ("random10", mapgen::random_map(SIZE, SIZE, 0.10, 10)),
        ("random20", mapgen::random_map(SIZE, SIZE, 0.20, 20)),
        ("random30", mapgen::random_map(SIZE, SIZE, 0.30, 30)),
        ("rooms32", mapgen::room_map(SIZE, SIZE, 31, 4, 0.1, 32)),
    ];
    let kinds: Vec<&str> = match mode.as_str() {
        "all" | "hist" => vec!["dstar", "astar", "astar_sg"],
        k => vec![k],
    };
    let mut totals = vec![(0.0f64, 0u64); kinds.len()];
    for (name, map) in &maps {
        let mut g = map.to_grid().expect("grid");
        for (cx, cy) in [(8u32, 8u32), (SIZE - 9, SIZE - 9)] {
            for y in cy - 2..=cy + 2 {
                for x in cx - 2..=cx + 2 {
                    g.set_wall(g.index(x, y), false);
                }
            }
        }
        g.take_changes();
        let (s, t) = (g.index(8, 8), g.index(SIZE - 9, SIZE - 9));
        for r in [1u32, 3, 7] {
            println!("{name} r{r}:");
            for (k, kind) in kinds.iter().enumerate() {
                if mode == "hist" {
                    let (_, exps) = run(kind, &g, s, t, r, &mut CpuTimer::default());
                    println!("  {kind:9} {}", describe(exps));
                    continue;
                }
                let mut timer = CpuTimer::default();
                let mut last = None;
                for _ in 0..reps.max(1) {
                    last = Some(run(kind, &g, s, t, r, &mut timer).0);
                }
                let ms = timer.total.as_secs_f64() * 1e3 / reps.max(1) as f64;
                let st = last.expect("one run");
                totals[k].0 += ms;
                totals[k].1 += st.expansions;
                println!(
                    "  {kind:9} {ms:8.2} ms {:8} expansions {:4} replans {:5} steps reached {}",
                    st.expansions, st.replans, st.steps, st.reached
                );
            }
        }
    }
    if mode != "hist" {
        for (kind, (ms, exp)) in kinds.iter().zip(totals) {
            println!("total {kind:9} {ms:8.2} ms {exp:9} expansions");
        }
        if kinds.contains(&"dstar") {
            println!("D* Lite re-keys, all runs: {}", REKEYS.with(|c| c.get()));
        }
    }
}
