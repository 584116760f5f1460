//! Cost of one allocation step and one driver control tick, as ratios to a baseline measured
//! in the same process (the bare 12x6 pseudo-inverse product, `Allocator::solve`).
#![allow(missing_docs)] // criterion_group!/criterion_main! define public, undocumented functions
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use driver::allocation::{Allocator, Wrench};
use driver::{DriverConfig, RobotDriver};
use hal::geometry::Geometry;
use hal::{ErrorKind, Imu, ImuReading, ObstacleFeed, ObstacleReading, Parts, Servos, Thrusters};
use lcm_types::shoal::Setpoint;
use nalgebra::Vector3;

struct Null;
impl Thrusters for Null {
    type Error = ErrorKind;
    fn set_thrusts_n(&mut self, _: [f64; 4]) -> Result<(), ErrorKind> {
        Ok(())
    }
}
impl Servos for Null {
    type Error = ErrorKind;
    fn set_angles_rad(&mut self, _: [f64; 8]) -> Result<(), ErrorKind> {
        Ok(())
    }
}
/// A new sample at every read.
impl Imu for Null {
    type Error = ErrorKind;
    fn read_sample(&mut self, now: i64) -> Result<Option<ImuReading>, ErrorKind> {
        Ok(Some(ImuReading {
            utime: now,
            ..Default::default()
        }))
    }
}
impl ObstacleFeed for Null {
    type Error = ErrorKind;
    fn poll_reports(&mut self, _: i64) -> Result<Vec<ObstacleReading>, ErrorKind> {
        Ok(Vec::new())
    }
}

fn bench(c: &mut Criterion) {
    let wrenches: Vec<Wrench> = (0..64)
        .map(|i| {
            let a = i as f64 * 0.3;
            Wrench::new(
                Vector3::new(3.0 * a.cos(), 3.0 * a.sin(), 0.5),
                0.2 * a.sin(),
            )
        })
        .collect();
    let mut alloc = Allocator::new(Geometry::default()).unwrap();
    let mut i = 0;
    c.bench_function("baseline: solve (pseudo-inverse product)", |b| {
        b.iter(|| {
            i = (i + 1) % wrenches.len();
            black_box(alloc.solve(black_box(&wrenches[i])).unwrap())
        })
    });
    c.bench_function("allocate (rate-limited step)", |b| {
        b.iter(|| {
            i = (i + 1) % wrenches.len();
            black_box(alloc.allocate(black_box(&wrenches[i]), 0.02).unwrap())
        })
    });
    let backend = Parts::new("null", Null, Null, Null, Null);
    let mut driver = RobotDriver::new(backend, DriverConfig::new(0)).unwrap();
    let mut t = 0i64;
    c.bench_function("driver step with a control tick", |b| {
        b.iter(|| {
            t += 20_000;
            let sp = Setpoint {
                utime: t,
                mode: Setpoint::POSITION,
                position_in_world_m: [5.0, 1.0, -1.0],
                max_speed_m_s: 0.3,
                ..Default::default()
            };
            let _ = driver.handle_setpoint(&sp);
            black_box(driver.step(t))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
