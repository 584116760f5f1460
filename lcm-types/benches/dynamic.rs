//! The dynamic JSON codec against generated code on the same messages.
//!
//! Run: `cargo bench -p lcm-types --bench dynamic`. Expect the dynamic codec to be several
//! times slower (it builds a `serde_json::Value` tree); this bench keeps that factor visible.
#![allow(missing_docs)] // criterion_group!/criterion_main! define public, undocumented functions
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use lcm_types::dynamic::TypeRegistry;
use lcm_types::shoal::{ObstacleReport, Path, RobotTruth, SimTruth};
use lcm_types::Message;
use std::hint::black_box;

fn truth() -> SimTruth {
    SimTruth {
        utime: 1_000_000,
        num_robots: 3,
        robots: (0..3)
            .map(|i| RobotTruth {
                robot_id: i,
                position_in_world_m: [f64::from(i), 2.0, -1.0],
                heading_rad: 0.3,
                ..RobotTruth::default()
            })
            .collect(),
        num_obstacles: 10,
        obstacles: (0..10)
            .map(|i| ObstacleReport {
                obstacle_id: i,
                radius_m: 0.5,
                ..ObstacleReport::default()
            })
            .collect(),
        current_in_world_m_s: [0.1, 0.0],
    }
}

fn path() -> Path {
    Path {
        num_waypoints: 200,
        waypoints_in_world_m: (0..200).map(|i| [f64::from(i), 0.5]).collect(),
        ..Path::default()
    }
}

fn bench<T: Message>(c: &mut Criterion, name: &str, msg: &T, reg: &TypeRegistry) {
    let bytes = msg.encode().unwrap();
    let json = reg.decode_as(T::TYPE_NAME, &bytes).unwrap();
    assert_eq!(reg.encode(T::TYPE_NAME, &json).unwrap(), bytes);
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("decode/generated", |b| {
        b.iter(|| black_box(T::decode(black_box(&bytes))))
    });
    g.bench_function("decode/dynamic", |b| {
        b.iter(|| black_box(reg.decode(black_box(&bytes))))
    });
    g.bench_function("encode/generated", |b| {
        b.iter(|| black_box(black_box(msg).encode()))
    });
    g.bench_function("encode/dynamic", |b| {
        b.iter(|| black_box(reg.encode(T::TYPE_NAME, black_box(&json))))
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    let reg = TypeRegistry::shoal();
    bench(c, "dynamic_sim_truth", &truth(), &reg);
    bench(c, "dynamic_path_200", &path(), &reg);
}

criterion_group!(dynamic, benches);
criterion_main!(dynamic);
