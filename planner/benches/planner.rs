//! `cargo bench -p planner`: initial plans (D* Lite vs A* vs the `pathfinding` crate) and
//! navigation in unknown terrain (D* Lite vs A* from scratch at every change) on 512 x 512
//! seeded maps. After the criterion runs a summary with ratios, ns per expansion and bytes
//! per cell is printed (means over every timed criterion iteration). Times are thread CPU
//! time (`CLOCK_THREAD_CPUTIME_ID`), so other processes on a shared machine inflate them
//! much less than wall time.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::cell::Cell;
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, SamplingMode};
use planner::astar::{AStar, TieBreak};
use planner::cost::Cost;
use planner::dstar::DStarLite;
use planner::graph::{Graph, NodeId};
use planner::grid::Grid;
use planner::mapgen;
use planner::movingai::MovingAiMap;
use planner::nav::{
    self, AStarReplanner, BoundedDStar, DStarReplanner, NavStats, PlanTimer, RecordExpansions,
};

const SIZE: u32 = 512;
const PROBLEMS: usize = 12;

/// (total time, iterations) per benchmark id, from every criterion iteration.
static TIMES: Mutex<BTreeMap<String, (Duration, u64)>> = Mutex::new(BTreeMap::new());

fn record(id: &str, d: Duration, iters: u64) {
    if let Ok(mut t) = TIMES.lock() {
        let e = t.entry(id.to_string()).or_insert((Duration::ZERO, 0));
        e.0 += d;
        e.1 += iters;
    }
}

fn mean_ns(id: &str) -> f64 {
    TIMES
        .lock()
        .ok()
        .and_then(|t| {
            t.get(id)
                .map(|&(d, n)| d.as_nanos() as f64 / n.max(1) as f64)
        })
        .unwrap_or(f64::NAN)
}

fn maps() -> Vec<(&'static str, MovingAiMap)> {
    vec![
        ("random10", mapgen::random_map(SIZE, SIZE, 0.10, 10)),
        ("random20", mapgen::random_map(SIZE, SIZE, 0.20, 20)),
        ("random30", mapgen::random_map(SIZE, SIZE, 0.30, 30)),
        ("rooms32", mapgen::room_map(SIZE, SIZE, 31, 4, 0.1, 32)),
    ]
}

/// Long problems: the generated problems with the largest optimal lengths.
fn problems(map: &MovingAiMap, seed: u64) -> Vec<(NodeId, NodeId)> {
    let mut ps = mapgen::problems(map, "bench", PROBLEMS * 4, seed).unwrap_or_default();
    ps.sort_by(|a, b| b.optimal.total_cmp(&a.optimal));
    ps.truncate(PROBLEMS);
    ps.iter()
        .map(|p| {
            (
                p.start.1 * map.width + p.start.0,
                p.goal.1 * map.width + p.goal.0,
            )
        })
        .collect()
}

/// Largest D* Lite allocation seen (bytes), for the bytes-per-cell report.
static PEAK_BYTES: Mutex<usize> = Mutex::new(0);

fn note_bytes(d: &DStarLite) {
    if let Ok(mut p) = PEAK_BYTES.lock() {
        *p = (*p).max(d.allocated_bytes());
    }
}

fn dstar_solve(g: &Grid, ps: &[(NodeId, NodeId)]) -> (Cost, u64) {
    let (mut total, mut exp) = (0, 0);
    for &(s, t) in ps {
        let mut d = DStarLite::new(g, s, t);
        exp += d.compute_shortest_path(g);
        note_bytes(&d);
        total += d.path(g).ok().flatten().map_or(0, |p| p.cost);
    }
    (total, exp)
}

fn astar_solve(a: &mut AStar, g: &Grid, ps: &[(NodeId, NodeId)]) -> (Cost, u64) {
    let (mut total, mut exp) = (0, 0);
    for &(s, t) in ps {
        total += a.search(g, s, t).map_or(0, |p| p.cost);
        exp += a.expansions();
    }
    (total, exp)
}

fn pathfinding_solve(g: &Grid, ps: &[(NodeId, NodeId)]) -> (Cost, u64) {
    let (mut total, exp) = (0, Cell::new(0u64));
    for &(s, t) in ps {
        let r = pathfinding::directed::astar::astar(
            &s,
            |&u| {
                exp.set(exp.get() + 1);
                let mut v: [(NodeId, Cost); 8] = [(0, 0); 8];
                let mut n = 0;
                g.for_each_successor(u, |x, c| {
                    v[n] = (x, c);
                    n += 1;
                });
                v.into_iter().take(n)
            },
            |&u| g.heuristic(u, t),
            |&u| u == t,
        );
        total += r.map_or(0, |(_, c)| c);
    }
    (total, exp.get())
}

/// CPU time of the calling thread: other processes on a shared machine do not inflate it.
fn thread_cpu() -> Duration {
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

/// Sums thread CPU time between `begin` and `end`, and counts the intervals.
#[derive(Default)]
struct Timer {
    start: Option<Duration>,
    total: Duration,
    intervals: u64,
}
impl PlanTimer for Timer {
    fn begin(&mut self) {
        self.start = Some(thread_cpu());
    }
    fn end(&mut self) {
        if let Some(s) = self.start.take() {
            self.total += thread_cpu().saturating_sub(s);
            self.intervals += 1;
        }
    }
}

impl Timer {
    /// The timed total less the timer's own cost (`overhead` per interval).
    fn net(&self, overhead: Duration) -> Duration {
        self.total
            .saturating_sub(overhead.mul_f64(self.intervals as f64))
    }
}

/// What one empty `begin`/`end` pair adds to a timed total: reading the thread CPU clock is
/// a system call (about 0.3 us here), and the navigation loop times every step apart, so
/// D* Lite's small replans would otherwise carry a large share of clock reads.
fn timer_overhead() -> Duration {
    const N: u32 = 50_000;
    let mut t = Timer::default();
    for _ in 0..N {
        t.begin();
        t.end();
    }
    t.total / N
}

/// Start and goal near opposite corners, walls cleared around them.
fn nav_setup(map: &MovingAiMap) -> (Grid, NodeId, NodeId) {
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
    (g, s, t)
}

const NAV_KINDS: [&str; 3] = ["dstar", "astar", "astar_small_g"];

fn run_nav(kind: &str, g: &Grid, s: NodeId, t: NodeId, r: u32, timer: &mut Timer) -> NavStats {
    let res = match kind {
        "dstar" => {
            let mut rp = DStarReplanner::default();
            let res = nav::navigate(g, s, t, r, &mut rp, timer);
            if let Some(d) = rp.dstar() {
                note_bytes(d);
            }
            res
        }
        "astar" => nav::navigate(g, s, t, r, &mut AStarReplanner::default(), timer),
        _ => nav::navigate(
            g,
            s,
            t,
            r,
            &mut AStarReplanner::with_tie_break(TieBreak::SmallerG),
            timer,
        ),
    };
    res.expect("navigation")
}

/// Expansions per replan: first, median, 90th percentile, largest, and the share of all
/// expansions made by the largest 10 % of replans.
#[derive(Default, Clone, Copy)]
struct Dist {
    first: u64,
    p50: u64,
    p90: u64,
    max: u64,
    top10_share: f64,
}

fn dist(mut v: Vec<u64>) -> Dist {
    let Some(&first) = v.first() else {
        return Dist::default();
    };
    let total: u64 = v.iter().sum();
    v.sort_unstable();
    let n = v.len();
    let top: u64 = v[n - n.div_ceil(10)..].iter().sum();
    Dist {
        first,
        p50: v[n / 2],
        p90: v[n * 9 / 10],
        max: v[n - 1],
        top10_share: top as f64 / total.max(1) as f64,
    }
}

struct InitialRow {
    map: &'static str,
    exp: [u64; 3],
}

struct NavRow {
    map: &'static str,
    radius: u32,
    replans: u64,
    steps: u64,
    exp: [u64; 3],
    /// D* Lite queue entries popped with a stale key and re-inserted (not expansions).
    rekeys: u64,
    /// Expansions per replan, D* Lite and A*.
    dist: [Dist; 2],
    /// Sum over D* Lite's replans of the cells it had to expand (`nav::BoundedDStar`).
    bound: u64,
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let maps = maps();
    let mut initial_rows = Vec::new();
    let mut nav_rows = Vec::new();

    // Initial plans.
    for (name, map) in &maps {
        let g = map.to_grid().expect("grid");
        let ps = problems(map, 99);
        let mut a = AStar::new();
        let d = dstar_solve(&g, &ps);
        let ar = astar_solve(&mut a, &g, &ps);
        let pf = pathfinding_solve(&g, &ps);
        assert_eq!(d.0, ar.0, "{name}: D* Lite and A* disagree");
        assert_eq!(pf.0, ar.0, "{name}: pathfinding and A* disagree");
        initial_rows.push(InitialRow {
            map: name,
            exp: [d.1, ar.1, pf.1],
        });
        let mut grp = c.benchmark_group(format!("initial/{name}"));
        grp.sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2));
        grp.sampling_mode(SamplingMode::Flat);
        for method in ["dstar", "astar", "pathfinding"] {
            let id = format!("initial/{name}/{method}");
            grp.bench_function(BenchmarkId::from_parameter(method), |b| {
                b.iter_custom(|iters| {
                    let t0 = thread_cpu();
                    for _ in 0..iters {
                        let r = match method {
                            "dstar" => dstar_solve(&g, &ps),
                            "astar" => astar_solve(&mut a, &g, &ps),
                            _ => pathfinding_solve(&g, &ps),
                        };
                        std::hint::black_box(r);
                    }
                    let dt = thread_cpu().saturating_sub(t0);
                    record(&id, dt, iters);
                    dt
                })
            });
        }
        grp.finish();
    }

    // Navigation in unknown terrain.
    let overhead = timer_overhead();
    for (name, map) in &maps {
        let (g, s, t) = nav_setup(map);
        for r in [1u32, 3, 7] {
            let mut tm = Timer::default();
            let ds = run_nav("dstar", &g, s, t, r, &mut tm);
            let asx = run_nav("astar", &g, s, t, r, &mut tm);
            let asg = run_nav("astar_small_g", &g, s, t, r, &mut tm);
            assert!(
                ds.reached && asx.reached && asg.reached,
                "{name} r={r}: goal not reached"
            );
            let mut rp = RecordExpansions::new(DStarReplanner::default());
            nav::navigate(&g, s, t, r, &mut rp, &mut tm).expect("navigation");
            let rekeys = rp.inner.dstar().map_or(0, |d| d.rekeys_total());
            let mut ra = RecordExpansions::new(AStarReplanner::default());
            nav::navigate(&g, s, t, r, &mut ra, &mut tm).expect("navigation");
            let mut bd = BoundedDStar::default();
            let bs = nav::navigate(&g, s, t, r, &mut bd, &mut tm).expect("navigation");
            assert_eq!(
                bs.expansions, ds.expansions,
                "{name} r={r}: D* Lite not deterministic"
            );
            assert_eq!(
                bd.below_bound, 0,
                "{name} r={r}: a replan expanded less than its bound"
            );
            nav_rows.push(NavRow {
                map: name,
                radius: r,
                replans: ds.replans,
                steps: ds.steps,
                exp: [ds.expansions, asx.expansions, asg.expansions],
                rekeys,
                dist: [dist(rp.expansions), dist(ra.expansions)],
                bound: bd.bound,
            });
            let mut grp = c.benchmark_group(format!("navigate/{name}/r{r}"));
            grp.sample_size(10)
                .warm_up_time(Duration::from_millis(200))
                .measurement_time(Duration::from_secs(2));
            grp.sampling_mode(SamplingMode::Flat);
            for kind in NAV_KINDS {
                let id = format!("navigate/{name}/r{r}/{kind}");
                grp.bench_function(BenchmarkId::from_parameter(kind), |b| {
                    b.iter_custom(|iters| {
                        let mut tm = Timer::default();
                        for _ in 0..iters {
                            std::hint::black_box(run_nav(kind, &g, s, t, r, &mut tm));
                        }
                        record(&id, tm.net(overhead), iters);
                        record(&format!("{id}/raw"), tm.total, iters);
                        tm.total
                    })
                });
            }
            grp.finish();
        }
    }
    c.final_summary();
    summary(&initial_rows, &nav_rows, overhead);
}

fn summary(initial: &[InitialRow], navs: &[NavRow], overhead: Duration) {
    println!("\n## planner benchmark summary ({SIZE}x{SIZE} maps, {PROBLEMS} problems per map)\n");
    println!("### initial plan (time per problem; expansions per problem; ns per expansion)\n");
    println!("| map | D* Lite | A* | pathfinding astar | D*/A* time | D*/A* expansions | ns/exp D* | ns/exp A* | ns/exp pathfinding |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let p = PROBLEMS as f64;
    for r in initial {
        let t: Vec<f64> = ["dstar", "astar", "pathfinding"]
            .iter()
            .map(|m| mean_ns(&format!("initial/{}/{m}", r.map)))
            .collect();
        println!(
            "| {} | {:.2} ms / {} | {:.2} ms / {} | {:.2} ms / {} | {:.2}x | {:.2}x | {:.0} | {:.0} | {:.0} |",
            r.map,
            t[0] / p / 1e6,
            r.exp[0] / PROBLEMS as u64,
            t[1] / p / 1e6,
            r.exp[1] / PROBLEMS as u64,
            t[2] / p / 1e6,
            r.exp[2] / PROBLEMS as u64,
            t[0] / t[1],
            r.exp[0] as f64 / r.exp[1] as f64,
            t[0] / r.exp[0] as f64,
            t[1] / r.exp[1] as f64,
            t[2] / r.exp[2] as f64,
        );
    }
    println!("\n### navigation in unknown terrain (freespace assumption; replanning time and expansions per run)\n");
    println!("A* = A* from scratch at every change, ties to larger g; A*sg = same with ties to smaller g (the order of the second key component in the paper's D* Lite). Bound = cells D* Lite had to expand (sum over its replans of the cells below the bar whose g was wrong; nav::BoundedDStar). Times less the timer's own cost, {} ns per timed step.\n", overhead.as_nanos());
    println!("| map | r | steps | replans | D* Lite | D* re-keys | bound | A* | A*sg | A*/D* time | A*/D* exp | A*/bound exp | A*sg/D* time | A*sg/D* exp | ns/exp D* | ns/exp A* |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut sums = [0.0f64; 3];
    let mut raw = [0.0f64; 3];
    let mut exps = [0u64; 3];
    let mut bound = 0u64;
    for r in navs {
        let t: Vec<f64> = NAV_KINDS
            .iter()
            .map(|k| mean_ns(&format!("navigate/{}/r{}/{k}", r.map, r.radius)))
            .collect();
        for (i, k) in NAV_KINDS.iter().enumerate() {
            sums[i] += t[i];
            raw[i] += mean_ns(&format!("navigate/{}/r{}/{k}/raw", r.map, r.radius));
            exps[i] += r.exp[i];
        }
        bound += r.bound;
        println!(
            "| {} | {} | {} | {} | {:.2} ms / {} | {} | {} | {:.2} ms / {} | {:.2} ms / {} | {:.1}x | {:.1}x | {:.1}x | {:.1}x | {:.1}x | {:.0} | {:.0} |",
            r.map,
            r.radius,
            r.steps,
            r.replans,
            t[0] / 1e6,
            r.exp[0],
            r.rekeys,
            r.bound,
            t[1] / 1e6,
            r.exp[1],
            t[2] / 1e6,
            r.exp[2],
            t[1] / t[0],
            r.exp[1] as f64 / r.exp[0] as f64,
            r.exp[1] as f64 / r.bound.max(1) as f64,
            t[2] / t[0],
            r.exp[2] as f64 / r.exp[0] as f64,
            t[0] / r.exp[0] as f64,
            t[1] / r.exp[1] as f64,
        );
    }
    println!(
        "\nAll navigation runs together: A*/D* Lite time {:.1}x, expansions {:.1}x; A*sg/D* Lite time {:.1}x, expansions {:.1}x.",
        sums[1] / sums[0],
        exps[1] as f64 / exps[0] as f64,
        sums[2] / sums[0],
        exps[2] as f64 / exps[0] as f64
    );
    println!(
        "Bound: D* Lite expanded {:.2}x its bound; A* expanded {:.1}x the bound (the most any goal-rooted search could gain on these trajectories), A*sg {:.1}x.",
        exps[0] as f64 / bound.max(1) as f64,
        exps[1] as f64 / bound.max(1) as f64,
        exps[2] as f64 / bound.max(1) as f64
    );
    println!(
        "Without subtracting the timer's cost: A*/D* Lite time {:.1}x, A*sg/D* Lite {:.1}x; D* Lite {:.0} ns per expansion overall ({:.0} net).",
        raw[1] / raw[0],
        raw[2] / raw[0],
        raw[0] / exps[0] as f64,
        sums[0] / exps[0] as f64
    );
    println!("\n### expansions per replan (first replan, median, 90th percentile, largest; share of all expansions in the largest 10 % of replans)\n");
    println!("| map | r | D* first | D* p50 | D* p90 | D* max | D* top-10% share | A* first | A* p50 | A* p90 | A* max | A* top-10% share |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in navs {
        let [d, a] = r.dist;
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.0}% | {} | {} | {} | {} | {:.0}% |",
            r.map,
            r.radius,
            d.first,
            d.p50,
            d.p90,
            d.max,
            100.0 * d.top10_share,
            a.first,
            a.p50,
            a.p90,
            a.max,
            100.0 * a.top10_share
        );
    }
    let cells = f64::from(SIZE) * f64::from(SIZE);
    let peak = PEAK_BYTES.lock().map(|p| *p).unwrap_or(0);
    println!(
        "\nMeasured: largest D* Lite allocation {} bytes = {:.2} bytes per cell (arrays plus queue capacity).",
        peak,
        peak as f64 / cells
    );
    println!(
        "D* Lite state: {} bytes per cell (g, rhs: u64; heap position: u32) + {} bytes per queued cell (packed key, vertex) = at most {} bytes per cell.",
        DStarLite::STATE_BYTES_PER_NODE,
        planner::heap::KeyHeap::ENTRY_BYTES,
        DStarLite::MAX_BYTES_PER_NODE
    );
}
