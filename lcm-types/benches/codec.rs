//! Encode/decode speed of the generated Rust code against the C that `lcm-gen -c` emits for the
//! same schemas, compiled into this bench by `build_c_bench.rs` (feature `c-bench`).
//!
//! Run: `cargo bench -p lcm-types --bench codec`. After criterion's own report the bench
//! prints a Markdown table of Rust/C time ratios (below 1 means Rust is faster): a paired
//! ratio (median over many back-to-back Rust and C batches, robust on a loaded machine) next
//! to criterion's estimates from the same run.
//!
//! Both sides hold the same message: the C struct is decoded once from the bytes Rust encoded,
//! before timing, and the bench checks that C re-encodes it to exactly those bytes. The timed
//! C calls then work on that pre-built struct, so no Rust -> C marshalling is measured.
//! Pairs compared like for like:
//! - `encode`: Rust `Message::encode() -> Vec<u8>` vs C `encoded_size` + `malloc` + `encode` +
//!   `free` (what `T_publish` does);
//! - `encode_into`: Rust `Message::encode_into(&mut Vec<u8>)` reusing one buffer vs C encoding
//!   into a caller's buffer (no allocation on either side);
//! - `decode`: Rust `Message::decode` + drop vs C `decode` + `decode_cleanup`.
#![allow(missing_docs)] // criterion_group!/criterion_main! define public, undocumented functions
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::ffi::{c_int, c_void};
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Instant, SystemTime};

use criterion::{criterion_group, Criterion, Throughput};
use lcm_types::shoal::{ObstacleList, ObstacleReport, Path, Pose};
use lcm_types::Message;

/// The C entry points of `benches/c/shim.c` for one type.
struct CCodec {
    from_bytes: unsafe extern "C" fn(*const u8, c_int) -> *mut c_void,
    free: unsafe extern "C" fn(*mut c_void),
    encoded_size: unsafe extern "C" fn(*const c_void) -> c_int,
    encode_into: unsafe extern "C" fn(*const c_void, *mut u8, c_int) -> c_int,
    encode_alloc: unsafe extern "C" fn(*const c_void) -> c_int,
    decode: unsafe extern "C" fn(*const u8, c_int) -> c_int,
}

// Declares the shim's functions for each benchmarked type and a `fn <short>() -> CCodec`.
macro_rules! declare_c {
    ($($short:ident: $from:ident, $free:ident, $size:ident, $into:ident, $alloc:ident, $dec:ident;)*) => {
        extern "C" {
            $(
                fn $from(buf: *const u8, len: c_int) -> *mut c_void;
                fn $free(msg: *mut c_void);
                fn $size(msg: *const c_void) -> c_int;
                fn $into(msg: *const c_void, buf: *mut u8, maxlen: c_int) -> c_int;
                fn $alloc(msg: *const c_void) -> c_int;
                fn $dec(buf: *const u8, len: c_int) -> c_int;
            )*
        }
        mod c {
            $(
                pub fn $short() -> super::CCodec {
                    super::CCodec {
                        from_bytes: super::$from,
                        free: super::$free,
                        encoded_size: super::$size,
                        encode_into: super::$into,
                        encode_alloc: super::$alloc,
                        decode: super::$dec,
                    }
                }
            )*
        }
    };
}

declare_c! {
    pose: shoal_cbench_pose_from_bytes, shoal_cbench_pose_free, shoal_cbench_pose_encoded_size,
        shoal_cbench_pose_encode_into, shoal_cbench_pose_encode_alloc, shoal_cbench_pose_decode;
    obstacle_list: shoal_cbench_obstacle_list_from_bytes, shoal_cbench_obstacle_list_free,
        shoal_cbench_obstacle_list_encoded_size, shoal_cbench_obstacle_list_encode_into,
        shoal_cbench_obstacle_list_encode_alloc, shoal_cbench_obstacle_list_decode;
    path: shoal_cbench_path_from_bytes, shoal_cbench_path_free, shoal_cbench_path_encoded_size,
        shoal_cbench_path_encode_into, shoal_cbench_path_encode_alloc, shoal_cbench_path_decode;
}

/// A C struct built once from bytes, freed on drop.
struct CMsg<'a> {
    codec: &'a CCodec,
    ptr: *mut c_void,
}

impl<'a> CMsg<'a> {
    fn from_bytes(codec: &'a CCodec, bytes: &[u8]) -> Self {
        let len = c_int::try_from(bytes.len()).expect("message fits an int");
        // SAFETY: the shim reads `len` bytes from `bytes` and returns a heap struct or NULL.
        let ptr = unsafe { (codec.from_bytes)(bytes.as_ptr(), len) };
        assert!(!ptr.is_null(), "C could not decode the Rust-encoded bytes");
        Self { codec, ptr }
    }

    fn encode_into(&self, buf: &mut [u8]) -> c_int {
        let len = c_int::try_from(buf.len()).expect("buffer fits an int");
        // SAFETY: `ptr` is a live struct from `from_bytes`; the shim writes at most `len` bytes.
        unsafe { (self.codec.encode_into)(self.ptr, buf.as_mut_ptr(), len) }
    }

    fn encode_alloc(&self) -> c_int {
        // SAFETY: `ptr` is a live struct from `from_bytes`.
        unsafe { (self.codec.encode_alloc)(self.ptr) }
    }

    fn encoded_size(&self) -> usize {
        // SAFETY: `ptr` is a live struct from `from_bytes`.
        let n = unsafe { (self.codec.encoded_size)(self.ptr) };
        usize::try_from(n).expect("non-negative size")
    }
}

impl Drop for CMsg<'_> {
    fn drop(&mut self) {
        // SAFETY: `ptr` came from `from_bytes` and is freed exactly once.
        unsafe { (self.codec.free)(self.ptr) }
    }
}

fn c_decode(codec: &CCodec, bytes: &[u8]) -> c_int {
    let len = c_int::try_from(bytes.len()).expect("message fits an int");
    // SAFETY: the shim reads at most `len` bytes from `bytes`.
    unsafe { (codec.decode)(bytes.as_ptr(), len) }
}

fn pose() -> Pose {
    Pose {
        utime: 1_734_000_000_123_456,
        robot_id: 3,
        position_in_world_m: [12.5, -7.25, -1.5],
        velocity_in_world_m_s: [0.31, -0.02, 0.001],
        heading_rad: 1.2345,
        yaw_rate_rad_s: -0.05,
        position_std_m: 0.12,
    }
}

fn obstacle_list(n: usize) -> ObstacleList {
    let obstacles: Vec<ObstacleReport> = (0..n)
        .map(|i| {
            let x = i as f64;
            ObstacleReport {
                utime: 1_734_000_000_000_000 + 1000 * i as i64,
                robot_id: (i % 5) as i32,
                obstacle_id: 100 + i as i32,
                position_in_world_m: [x * 1.5 - 20.0, 30.0 - x * 0.75],
                radius_m: 0.5 + 0.01 * x,
            }
        })
        .collect();
    ObstacleList {
        utime: 1_734_000_000_500_000,
        num_obstacles: obstacles.len() as i32,
        obstacles,
    }
}

fn path(n: usize) -> Path {
    let waypoints: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let t = i as f64 * 0.05;
            [t.cos() * 40.0, t.sin() * 25.0 + t]
        })
        .collect();
    Path {
        utime: 1_734_000_000_900_000,
        robot_id: 0,
        status: Path::OK,
        plan_seq: 42,
        cost_m: 187.5,
        expansions: 12_345,
        num_waypoints: waypoints.len() as i32,
        waypoints_in_world_m: waypoints,
    }
}

/// Paired Rust/C ratios measured by `paired_ratio` for one message.
struct Paired {
    group: &'static str,
    bytes: usize,
    encode: f64,
    encode_into: f64,
    decode: f64,
}

/// Filled while benchmarking, printed at the end.
static PAIRED: Mutex<Vec<Paired>> = Mutex::new(Vec::new());

/// True unless this is a real measurement: `cargo bench` passes `--bench`; without it
/// (`cargo test --benches`) criterion only smoke-tests each benchmark once. Listing and
/// profiling (`--list`, `--profile-time`) skip the paired ratios too.
fn quick_mode() -> bool {
    let args: Vec<String> = std::env::args().collect();
    !args.iter().any(|a| a == "--bench")
        || args
            .iter()
            .any(|a| a == "--test" || a == "--list" || a == "--profile-time")
}

/// Median over many rounds of (time of a batch of `rust`) / (time of a batch of `c`), the two
/// batches run back to back in alternating order. Unlike two separate criterion runs this is
/// robust against load that changes over time on a shared machine.
fn paired_ratio(rust: &mut dyn FnMut(), c: &mut dyn FnMut()) -> f64 {
    fn batch(f: &mut dyn FnMut(), n: u32) -> f64 {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        t.elapsed().as_secs_f64()
    }
    // A batch of at least ~50 us of the slower side keeps timer noise small.
    let mut n = 1u32;
    while batch(rust, n).max(batch(c, n)) < 50e-6 && n < (1 << 24) {
        n *= 2;
    }
    let mut ratios: Vec<f64> = (0..401)
        .map(|round| {
            if round % 2 == 0 {
                let r = batch(rust, n);
                r / batch(c, n)
            } else {
                let c_time = batch(c, n);
                batch(rust, n) / c_time
            }
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    ratios[ratios.len() / 2]
}

/// Benchmarks one message: Rust and C encode and decode of the same content.
fn bench_message<T: Message>(c: &mut Criterion, group: &'static str, msg: &T, codec: &CCodec) {
    let bytes = msg.encode().expect("benchmark message encodes");
    let cmsg = CMsg::from_bytes(codec, &bytes);
    assert_eq!(cmsg.encoded_size(), bytes.len(), "C and Rust sizes differ");
    let mut cbuf = vec![0u8; bytes.len()];
    assert_eq!(cmsg.encode_into(&mut cbuf), bytes.len() as c_int);
    assert_eq!(cbuf, bytes, "C and Rust encodings differ");
    assert_eq!(c_decode(codec, &bytes), bytes.len() as c_int);
    assert_eq!(&T::decode(&bytes).expect("Rust decodes its own bytes"), msg);

    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("encode/rust", |b| {
        b.iter(|| black_box(black_box(msg).encode()))
    });
    g.bench_function("encode/c", |b| {
        b.iter(|| black_box(black_box(&cmsg).encode_alloc()))
    });
    let mut rbuf = Vec::with_capacity(bytes.len());
    msg.encode_into(&mut rbuf)
        .expect("benchmark message encodes");
    assert_eq!(rbuf, bytes, "encode_into differs from encode");
    g.bench_function("encode_into/rust", |b| {
        b.iter(|| black_box(black_box(msg).encode_into(black_box(&mut rbuf)).is_ok()))
    });
    g.bench_function("encode_into/c", |b| {
        b.iter(|| black_box(black_box(&cmsg).encode_into(black_box(&mut cbuf))))
    });
    g.bench_function("decode/rust", |b| {
        b.iter(|| black_box(T::decode(black_box(&bytes))))
    });
    g.bench_function("decode/c", |b| {
        b.iter(|| black_box(c_decode(codec, black_box(&bytes))))
    });
    g.finish();

    if quick_mode() {
        return;
    }
    let encode = paired_ratio(
        &mut || {
            black_box(black_box(msg).encode().ok());
        },
        &mut || {
            black_box(black_box(&cmsg).encode_alloc());
        },
    );
    let encode_into = paired_ratio(
        &mut || {
            black_box(black_box(msg).encode_into(black_box(&mut rbuf)).is_ok());
        },
        &mut || {
            black_box(black_box(&cmsg).encode_into(black_box(&mut cbuf)));
        },
    );
    let decode = paired_ratio(
        &mut || {
            black_box(T::decode(black_box(&bytes)).ok());
        },
        &mut || {
            black_box(c_decode(codec, black_box(&bytes)));
        },
    );
    if let Ok(mut rows) = PAIRED.lock() {
        rows.push(Paired {
            group,
            bytes: bytes.len(),
            encode,
            encode_into,
            decode,
        });
    }
}

const GROUPS: [&str; 3] = ["codec_pose", "codec_obstacle_list_50", "codec_path_200"];

fn benches(c: &mut Criterion) {
    let pose_c = c::pose();
    let obstacles_c = c::obstacle_list();
    let path_c = c::path();
    bench_message(c, GROUPS[0], &pose(), &pose_c);
    bench_message(c, GROUPS[1], &obstacle_list(50), &obstacles_c);
    bench_message(c, GROUPS[2], &path(200), &path_c);
}

criterion_group!(codec, benches);

/// Where criterion keeps its estimates (same rule as criterion 0.5).
fn criterion_dir() -> PathBuf {
    if let Some(home) = std::env::var_os("CRITERION_HOME") {
        return PathBuf::from(home);
    }
    if let Some(target) = std::env::var_os("CARGO_TARGET_DIR") {
        return PathBuf::from(target).join("criterion");
    }
    // The bench binary lives in <target>/release/deps/.
    std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.parent()?.parent()?.join("criterion")))
        .unwrap_or_else(|| PathBuf::from("target/criterion"))
}

/// Time in ns of one benchmark from the estimates criterion saved during this run (`since`):
/// the slope of the linear regression (the figure criterion prints), or the mean.
fn time_ns(group: &str, bench: &str, since: SystemTime) -> Option<f64> {
    let file = criterion_dir()
        .join(group)
        .join(bench.replace('/', "_"))
        .join("new/estimates.json");
    if std::fs::metadata(&file).ok()?.modified().ok()? < since {
        return None; // left over from an earlier run (e.g. filtered out this time)
    }
    let text = std::fs::read_to_string(file).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    ["slope", "mean"]
        .iter()
        .find_map(|k| v.get(k)?.get("point_estimate")?.as_f64())
}

fn print_ratios(since: SystemTime) {
    let Ok(rows) = PAIRED.lock() else { return };
    if rows.is_empty() {
        return;
    }
    println!(
        "\nRust/C time ratios (< 1 means Rust is faster). \"paired\" = median of 401 back-to-back"
    );
    println!("batch pairs; the ns columns are criterion's estimates from this run.");
    println!(
        "| message | bytes | Rust encode ns | C encode ns | encode Rust/C (paired) | Rust encode_into ns | C encode_into ns | encode_into Rust/C (paired) | Rust decode ns | C decode ns | decode Rust/C (paired) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for row in rows.iter() {
        let get = |b: &str| {
            time_ns(row.group, b, since).map_or_else(|| "-".to_string(), |t| format!("{t:.1}"))
        };
        println!(
            "| {} | {} | {} | {} | {:.2} | {} | {} | {:.2} | {} | {} | {:.2} |",
            row.group,
            row.bytes,
            get("encode/rust"),
            get("encode/c"),
            row.encode,
            get("encode_into/rust"),
            get("encode_into/c"),
            row.encode_into,
            get("decode/rust"),
            get("decode/c"),
            row.decode
        );
    }
}

fn main() {
    let start = SystemTime::now();
    codec();
    Criterion::default().configure_from_args().final_summary();
    print_ratios(start);
}
