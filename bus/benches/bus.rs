//! bus vs raw liblcm: publish-to-receive latency and throughput, 100 B and 100 kB messages,
//! over `memq://` and `udpm://` loopback.
//!
//! The baseline is `csrc/cbench.c`, liblcm called directly from C in this same process, whose
//! handler counts messages in place. Compared against it, all on the measuring thread (bus's
//! manual mode) unless noted:
//! - bus callback: `subscribe_callback`, also in place (the like-for-like wrapper cost);
//! - bus queue: `subscribe_raw`, which must copy the payload out of liblcm's buffer into the
//!   bounded queue (what any consumer that keeps messages pays);
//! - bus queue with the dispatch thread: adds a thread hand-off per message.
//!
//! udpm must only run inside a private network namespace, so the binary re-executes itself
//! under `unshare -n` (loopback with multicast and a 224.0.0.0/4 route) unless it already runs
//! in one. Run with: `cargo bench -p bus --bench bus` (see bus/BENCH.md).
//!
//! Besides criterion's estimates, each configuration's latency distribution (p50/p99) is
//! measured with interleaved C/Rust samples and printed, and written to
//! `target/criterion/bus_report.md`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::ffi::CString;
use std::os::raw::{c_char, c_int, c_uint};
use std::time::{Duration, Instant};

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use bus::{CallbackSubscription, HandleStatus, Lcm, Subscription};
use criterion::{BenchmarkId, Criterion, Throughput};

// channel-literal: an environment variable, not a channel
const MARKER: &str = "SHOAL_NETNS";
const SETUP: &str =
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo";
const HANDLE_TIMEOUT: Duration = Duration::from_millis(500);

#[repr(C)]
struct CBenchRaw {
    _opaque: [u8; 0],
}

extern "C" {
    fn cbench_new(url: *const c_char, channel_regex: *const c_char) -> *mut CBenchRaw;
    fn cbench_publish(
        b: *mut CBenchRaw,
        channel: *const c_char,
        data: *const u8,
        len: c_uint,
    ) -> c_int;
    fn cbench_handle_timeout(b: *mut CBenchRaw, timeout_ms: c_int) -> c_int;
    fn cbench_received(b: *const CBenchRaw) -> u64;
    fn cbench_free(b: *mut CBenchRaw);
}

/// The raw C publisher/subscriber pair (one liblcm instance, manual dispatch).
struct CBench {
    ptr: *mut CBenchRaw,
    channel: CString,
}

impl CBench {
    fn new(url: &str, channel: &str) -> Self {
        let url_c = CString::new(url).unwrap();
        let ch = CString::new(channel).unwrap();
        // SAFETY: valid C strings; the returned handle is freed in Drop.
        let ptr = unsafe { cbench_new(url_c.as_ptr(), ch.as_ptr()) };
        assert!(!ptr.is_null(), "cbench_new({url}) failed");
        Self { ptr, channel: ch }
    }
    fn publish(&self, data: &[u8]) {
        // SAFETY: live handle, valid channel and buffer.
        let r = unsafe {
            cbench_publish(
                self.ptr,
                self.channel.as_ptr(),
                data.as_ptr(),
                data.len() as c_uint,
            )
        };
        assert_eq!(r, 0, "cbench_publish failed");
    }
    fn received(&self) -> u64 {
        // SAFETY: live handle.
        unsafe { cbench_received(self.ptr) }
    }
    /// Dispatches until `target` messages have been received in total; false on a timeout (lost
    /// packet).
    fn wait_for(&self, target: u64) -> bool {
        while self.received() < target {
            // SAFETY: live handle; called from one thread only.
            let r = unsafe { cbench_handle_timeout(self.ptr, HANDLE_TIMEOUT.as_millis() as c_int) };
            if r <= 0 {
                return false;
            }
        }
        true
    }
}

impl Drop for CBench {
    fn drop(&mut self) {
        // SAFETY: created by cbench_new, freed once.
        unsafe { cbench_free(self.ptr) }
    }
}

/// bus in manual mode: same thread publishes and dispatches.
struct RustManual {
    lcm: Lcm,
    sub: Subscription<Vec<u8>>,
    channel: &'static str,
}

impl RustManual {
    fn new(url: &str, channel: &'static str) -> Self {
        let lcm = Lcm::new_manual(url).unwrap();
        let sub = lcm.subscribe_raw(channel, 1 << 16).unwrap();
        Self { lcm, sub, channel }
    }
    fn publish(&self, data: &[u8]) {
        self.lcm.publish_raw(self.channel, data).unwrap();
    }
    /// Dispatches and takes `n` messages; false on a timeout.
    fn take(&self, n: usize) -> bool {
        let mut got = 0;
        while got < n {
            while self.sub.try_recv().is_ok() {
                got += 1;
            }
            if got >= n {
                break;
            }
            match self.lcm.handle_timeout(HANDLE_TIMEOUT).unwrap() {
                HandleStatus::Handled => {}
                _ => return false,
            }
        }
        true
    }
}

/// bus callback subscription in manual mode: like the C handler, it counts in place.
struct RustCallback {
    lcm: Lcm,
    _sub: CallbackSubscription,
    received: Arc<AtomicU64>,
    channel: &'static str,
}

impl RustCallback {
    fn new(url: &str, channel: &'static str) -> Self {
        let lcm = Lcm::new_manual(url).unwrap();
        let received = Arc::new(AtomicU64::new(0));
        let bytes = Arc::new(AtomicU64::new(0));
        let (r, b) = (Arc::clone(&received), Arc::clone(&bytes));
        let sub = lcm
            .subscribe_callback(channel, move |p| {
                r.fetch_add(1, Ordering::Relaxed);
                b.fetch_add(p.data.len() as u64, Ordering::Relaxed);
            })
            .unwrap();
        Self {
            lcm,
            _sub: sub,
            received,
            channel,
        }
    }
    fn publish(&self, data: &[u8]) {
        self.lcm.publish_raw(self.channel, data).unwrap();
    }
    fn received(&self) -> u64 {
        self.received.load(Ordering::Relaxed)
    }
    fn wait_for(&self, target: u64) -> bool {
        while self.received() < target {
            match self.lcm.handle_timeout(HANDLE_TIMEOUT).unwrap() {
                HandleStatus::Handled => {}
                _ => return false,
            }
        }
        true
    }
}

/// bus with its dispatch thread: the measuring thread publishes and blocks on the queue.
struct RustThreaded {
    lcm: Lcm,
    sub: Subscription<Vec<u8>>,
    channel: &'static str,
}

impl RustThreaded {
    fn new(url: &str, channel: &'static str) -> Self {
        let lcm = Lcm::builder(url)
            .dispatch_timeout(Duration::from_millis(50))
            .build()
            .unwrap();
        let sub = lcm.subscribe_raw(channel, 1 << 16).unwrap();
        Self { lcm, sub, channel }
    }
    fn publish(&self, data: &[u8]) {
        self.lcm.publish_raw(self.channel, data).unwrap();
    }
    fn take(&self, n: usize) -> bool {
        (0..n).all(|_| self.sub.recv_timeout(HANDLE_TIMEOUT).is_ok())
    }
}

/// One transport's four implementations. Each uses its own udpm port so the kernel never
/// delivers one's traffic to another's socket.
struct Trio {
    c: CBench,
    callback: RustCallback,
    rust: RustManual,
    threaded: RustThreaded,
}

impl Trio {
    fn new(transport: &str) -> Self {
        let url = |port: u16| match transport {
            "memq" => "memq://".to_string(),
            _ => format!("udpm://239.255.76.67:{port}?ttl=0"),
        };
        Self {
            c: CBench::new(&url(7701), "BENCH_C"),
            callback: RustCallback::new(&url(7704), "BENCH_CB"),
            rust: RustManual::new(&url(7702), "BENCH_R"),
            threaded: RustThreaded::new(&url(7703), "BENCH_T"),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Imp {
    C,
    Callback,
    Rust,
    Threaded,
}

const ALL: [Imp; 4] = [Imp::C, Imp::Callback, Imp::Rust, Imp::Threaded];

impl Imp {
    fn label(self) -> &'static str {
        match self {
            Imp::C => "raw C liblcm",
            Imp::Callback => "bus callback (manual)",
            Imp::Rust => "bus queue (manual)",
            Imp::Threaded => "bus queue (dispatch thread)",
        }
    }
}

/// One publish → receive round trip; `None` if the message was lost.
fn round_trip(t: &Trio, imp: Imp, data: &[u8]) -> Option<Duration> {
    let start = Instant::now();
    let ok = match imp {
        Imp::C => {
            let target = t.c.received() + 1;
            t.c.publish(data);
            t.c.wait_for(target)
        }
        Imp::Callback => {
            let target = t.callback.received() + 1;
            t.callback.publish(data);
            t.callback.wait_for(target)
        }
        Imp::Rust => {
            t.rust.publish(data);
            t.rust.take(1)
        }
        Imp::Threaded => {
            t.threaded.publish(data);
            t.threaded.take(1)
        }
    };
    ok.then(|| start.elapsed())
}

/// `k` messages published back to back, then all received.
fn batch(t: &Trio, imp: Imp, data: &[u8], k: usize) -> Option<Duration> {
    let start = Instant::now();
    let ok = match imp {
        Imp::C => {
            let target = t.c.received() + k as u64;
            (0..k).for_each(|_| t.c.publish(data));
            t.c.wait_for(target)
        }
        Imp::Callback => {
            let target = t.callback.received() + k as u64;
            (0..k).for_each(|_| t.callback.publish(data));
            t.callback.wait_for(target)
        }
        Imp::Rust => {
            (0..k).for_each(|_| t.rust.publish(data));
            t.rust.take(k)
        }
        Imp::Threaded => {
            (0..k).for_each(|_| t.threaded.publish(data));
            t.threaded.take(k)
        }
    };
    ok.then(|| start.elapsed())
}

/// Messages per throughput batch: kernel buffers on loopback hold one 100 kB udpm message.
fn batch_len(transport: &str, size: usize) -> usize {
    match (transport, size > 1000) {
        (_, false) => 100,
        ("memq", true) => 10,
        (_, true) => 1,
    }
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

struct Summary {
    p50: Duration,
    p99: Duration,
    mean: Duration,
    lost: usize,
}

fn summarize(mut v: Vec<Duration>, lost: usize) -> Summary {
    v.sort();
    let mean = v.iter().sum::<Duration>() / v.len().max(1) as u32;
    Summary {
        p50: percentile(&v, 0.5),
        p99: percentile(&v, 0.99),
        mean,
        lost,
    }
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

/// Interleaved latency and throughput samples for one transport and size (all implementations
/// in turn, so machine noise hits them alike).
fn histogram_report(transport: &str, size: usize, samples: usize, out: &mut String) {
    let t = Trio::new(transport);
    let data = vec![0xA5u8; size];
    let imps = ALL;
    for imp in imps {
        for _ in 0..samples / 10 + 1 {
            round_trip(&t, imp, &data);
        }
    }
    let mut lat: Vec<Vec<Duration>> = vec![Vec::new(); ALL.len()];
    let mut lost = [0usize; ALL.len()];
    // Rotate which implementation goes first each round so none always follows the same one.
    let order = |round: usize| (0..imps.len()).map(move |j| (round + j) % imps.len());
    for round in 0..samples {
        for i in order(round) {
            match round_trip(&t, imps[i], &data) {
                Some(d) => lat[i].push(d),
                None => lost[i] += 1,
            }
        }
    }
    let k = batch_len(transport, size);
    let rounds = (samples / k).clamp(20, 400);
    let mut thr: Vec<Vec<Duration>> = vec![Vec::new(); ALL.len()];
    for round in 0..rounds {
        for i in order(round) {
            match batch(&t, imps[i], &data, k) {
                Some(d) => thr[i].push(d),
                None => lost[i] += k,
            }
        }
    }
    let sums: Vec<Summary> = lat
        .into_iter()
        .zip(lost)
        .map(|(v, l)| summarize(v, l))
        .collect();
    let rates: Vec<f64> = thr
        .iter()
        .map(|v| {
            let mut v = v.clone();
            v.sort();
            let med = percentile(&v, 0.5);
            k as f64 / med.as_secs_f64()
        })
        .collect();
    for (i, imp) in imps.iter().enumerate() {
        let s = &sums[i];
        let vs_c = |x: f64, c: f64| format!("{:+.1}%", (x / c - 1.0) * 100.0);
        out.push_str(&format!(
            "| {transport} | {size} B | {} | {:.2} ({}) | {:.2} ({}) | {:.2} | {:.0} ({}) | {:.1} | {} |\n",
            imp.label(),
            us(s.p50),
            vs_c(us(s.p50), us(sums[0].p50)),
            us(s.p99),
            vs_c(us(s.p99), us(sums[0].p99)),
            us(s.mean),
            rates[i],
            vs_c(rates[i], rates[0]),
            rates[i] * size as f64 / 1e6,
            s.lost,
        ));
    }
}

fn criterion_benches(c: &mut Criterion) {
    for transport in ["memq", "udpm"] {
        let t = Trio::new(transport);
        for size in [100usize, 100_000] {
            let data = vec![0x5Au8; size];
            let mut g = c.benchmark_group(format!("latency/{transport}/{size}B"));
            g.sample_size(30)
                .measurement_time(Duration::from_secs(3))
                .warm_up_time(Duration::from_secs(1));
            for imp in ALL {
                g.bench_function(BenchmarkId::from_parameter(imp.label()), |b| {
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| round_trip(&t, imp, &data).unwrap_or(HANDLE_TIMEOUT))
                            .sum()
                    })
                });
            }
            g.finish();

            let k = batch_len(transport, size);
            let mut g = c.benchmark_group(format!("throughput/{transport}/{size}B"));
            g.sample_size(20)
                .measurement_time(Duration::from_secs(3))
                .warm_up_time(Duration::from_secs(1))
                .throughput(Throughput::Bytes((k * size) as u64));
            for imp in ALL {
                g.bench_function(BenchmarkId::from_parameter(imp.label()), |b| {
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| batch(&t, imp, &data, k).unwrap_or(HANDLE_TIMEOUT))
                            .sum()
                    })
                });
            }
            g.finish();
        }
    }
}

/// Re-runs this binary inside a private network namespace; returns its exit code.
fn reexec_in_namespace() -> i32 {
    let exe = std::env::current_exe().unwrap();
    let status = std::process::Command::new("unshare")
        .args(["-n", "--", "sh", "-c"])
        .arg(format!("{SETUP} && exec \"$@\""))
        .arg("sh")
        .arg(exe)
        .args(std::env::args_os().skip(1))
        .env(MARKER, "1")
        .status();
    match status {
        Ok(s) => s.code().unwrap_or(1),
        Err(e) => {
            eprintln!("bus bench: cannot run unshare -n (needs root and util-linux): {e}");
            1
        }
    }
}

fn main() {
    if std::env::var_os(MARKER).is_none() {
        std::process::exit(reexec_in_namespace());
    }
    let benching = std::env::args().any(|a| a == "--bench");
    // `cargo test --benches` runs this without --bench: a quick smoke run.
    let (small, large) = if benching { (3000, 400) } else { (20, 5) };
    let mut report = String::from(
        "| transport | size | implementation | p50 µs (vs C) | p99 µs (vs C) | mean µs | msgs/s (vs C) | MB/s | lost |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for transport in ["memq", "udpm"] {
        for (size, n) in [(100usize, small), (100_000, large)] {
            histogram_report(transport, size, n, &mut report);
        }
    }
    println!("\n## bus latency/throughput histogram (interleaved samples)\n\n{report}");
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent()?.parent()?.parent().map(|t| t.join("criterion")))
    {
        if std::fs::create_dir_all(&dir).is_ok() {
            let _ = std::fs::write(dir.join("bus_report.md"), &report);
        }
    }
    if !benching {
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    criterion_benches(&mut c);
    c.final_summary();
}
