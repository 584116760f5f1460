//! The driver on `replay://` of a log written here handles setpoints exactly as on a live
//! backend fed the same samples; corrupt events are counted and skipped.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use bus::eventlog::{LogReader, LogWriter};
use common::fake_backend;
use driver::replay::ReplayBackend;
use driver::{DriverConfig, Outgoing, RobotDriver};
use hal::{Backend, ImuReading};
use hal_lcm::{imu_from_msg, imu_to_msg, obstacle_from_msg};
use lcm_types::channels;
use lcm_types::shoal::{ImuSample, ObstacleReport, Setpoint};
use lcm_types::Message;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::Path;

const ID: i32 = 1;
const GARBAGE: &[u8] = b"\x00garbage between events\xff";

fn sample(t_us: i64, robot_id: i32) -> ImuSample {
    let t = t_us as f64 * 1e-6;
    imu_to_msg(
        robot_id,
        &ImuReading {
            utime: t_us,
            orientation_body_to_world: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2 + 0.05 * t),
            angular_rate_in_body_rad_s: Vector3::new(0.0, 0.0, 0.05),
            position_in_world_m: Vector3::new(0.1 * t, -0.05 * t, -1.5),
            ..Default::default()
        },
    )
}

/// Writes the fixture log; returns the number of corrupt events on robot 1's channels.
fn write_log(path: &Path) -> u64 {
    let mut w = LogWriter::create(path).unwrap();
    let mut corrupt = 0;
    let mut garbage_at = None;
    for k in 0..=100 {
        let t = 1_000_000 + k * 20_000; // 50 Hz for 2 s
        w.write_event(t, &channels::IMU.name(ID), &sample(t, ID).encode().unwrap())
            .unwrap();
        w.write_event(t, &channels::IMU.name(2), &sample(t, 2).encode().unwrap())
            .unwrap();
        if k % 5 == 0 && t < 2_000_000 {
            let sp = Setpoint {
                utime: t,
                robot_id: ID,
                mode: Setpoint::POSITION,
                position_in_world_m: if k == 25 {
                    [f64::NAN, 0.0, 0.0]
                } else {
                    [4.0, 1.0, -2.0]
                },
                heading_rad: 0.5,
                max_speed_m_s: 0.3,
                ..Default::default()
            };
            w.write_event(t, &channels::SETPOINT.name(ID), &sp.encode().unwrap())
                .unwrap();
        }
        if k % 10 == 3 {
            let ob = ObstacleReport {
                utime: t,
                robot_id: ID,
                obstacle_id: 7,
                position_in_world_m: [2.0, 1.0],
                radius_m: if k == 13 { f64::NAN } else { 0.3 },
            };
            w.write_event(t, &channels::OBSTACLE.name(ID), &ob.encode().unwrap())
                .unwrap();
            // The same obstacle again 0 ms later: rate-limited by the driver, not corrupt.
            w.write_event(t, &channels::OBSTACLE.name(ID), &ob.encode().unwrap())
                .unwrap();
            if k == 13 {
                corrupt += 2;
            }
        }
        if k == 40 || k == 41 {
            w.write_event(t, &channels::IMU.name(ID), b"not an imu sample")
                .unwrap();
            corrupt += 1;
        }
        if k == 60 {
            w.flush().unwrap();
            garbage_at = Some(std::fs::metadata(path).unwrap().len() as usize);
        }
    }
    w.finish().unwrap();
    // Splice garbage between two events.
    let mut bytes = std::fs::read(path).unwrap();
    let at = garbage_at.unwrap();
    bytes.splice(at..at, GARBAGE.iter().copied());
    std::fs::write(path, bytes).unwrap();
    corrupt
}

fn is_compared(m: &Outgoing) -> bool {
    !matches!(m, Outgoing::Status(_))
}

#[test]
fn replay_matches_live_setpoint_handling() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot1.lcmlog");
    let corrupt = write_log(&path);
    let (events, _) = LogReader::read_all(&path).unwrap();

    let replay = ReplayBackend::open(&path, ID).unwrap();
    let stats = replay.stats();
    assert_eq!(stats.corrupt_events, corrupt);
    assert_eq!(stats.imu_samples, 101);
    assert_eq!(stats.obstacle_reports, 2 * 9);
    assert_eq!(stats.skipped_bytes, GARBAGE.len() as u64);
    assert_eq!(replay.scheme(), "replay");

    let mut a = RobotDriver::new(replay, DriverConfig::new(ID)).unwrap();
    let mut b = RobotDriver::new(fake_backend(), DriverConfig::new(ID)).unwrap();
    let sp_channel = channels::SETPOINT.name(ID);
    let imu_channel = channels::IMU.name(ID);
    let ob_channel = channels::OBSTACLE.name(ID);
    let mut next = 0;
    let (mut out_a, mut out_b) = (Vec::new(), Vec::new());
    let mut t = 1_000_000;
    while t <= 3_500_000 {
        // Deliver everything logged up to now: setpoints to both drivers, samples to the
        // live backend (the replay backend reads them from the log itself).
        while let Some(e) = events.get(next).filter(|e| e.utime <= t) {
            if e.channel == sp_channel {
                a.handle_setpoint_bytes(&e.data);
                b.handle_setpoint_bytes(&e.data);
            } else if e.channel == imu_channel {
                if let Some(r) = ImuSample::decode(&e.data)
                    .ok()
                    .and_then(|m| imu_from_msg(&m).ok())
                {
                    b.backend_mut().imu.queue.push_back(r);
                }
            } else if e.channel == ob_channel {
                let r = obstacle_from_msg(&ObstacleReport::decode(&e.data).unwrap());
                if r.is_valid() {
                    b.backend_mut().obstacles.queue.push_back(r);
                }
            }
            next += 1;
        }
        out_a.extend(a.step(t).into_iter().filter(is_compared));
        out_b.extend(b.step(t).into_iter().filter(is_compared));
        t += 10_000;
    }
    assert_eq!(out_a, out_b);
    assert_eq!(
        a.backend().thrusters.commands().len(),
        b.backend().thrusters.commands.len()
    );
    for ((_, ra), rb) in a
        .backend()
        .thrusters
        .commands()
        .iter()
        .zip(&b.backend().thrusters.commands)
    {
        assert_eq!(ra, rb);
    }
    for ((_, ra), rb) in a
        .backend()
        .servos
        .commands()
        .iter()
        .zip(&b.backend().servos.commands)
    {
        assert_eq!(ra, rb);
    }
    // The setpoint handling itself: same accepted / rejected, the NaN one rejected.
    assert_eq!(a.validator().accepted(), 9);
    assert_eq!(
        a.validator()
            .rejected(driver::setpoint::Rejection::NonFinite),
        1
    );
    assert_eq!(b.validator().accepted(), 9);
    // It moved while setpoints came, then failed safe after they stopped (last at 1.9 s).
    let thrusts: Vec<(i64, [f64; 4])> = out_a
        .iter()
        .filter_map(|m| match m {
            Outgoing::Thrust(c) => Some((c.utime, c.thrust_n)),
            _ => None,
        })
        .collect();
    assert!(thrusts
        .iter()
        .any(|(t, c)| *t < 2_000_000 && c.iter().any(|x| *x != 0.0)));
    assert!(thrusts
        .iter()
        .filter(|(t, _)| *t > 2_220_000)
        .all(|(_, c)| *c == [0.0; 4]));
    assert!(a.failsafe() && b.failsafe());
    // Obstacles: 9 valid reports, each duplicate rate-limited.
    let obstacles = out_a
        .iter()
        .filter(|m| matches!(m, Outgoing::Obstacle(_)))
        .count();
    assert_eq!(obstacles, 9);
    assert_eq!(a.counters().obstacle_rate_limited, 9);
    // Depth from the recorded position estimate of the last sample (z = -1.5).
    assert_eq!(
        hal::DepthSensor::read_depth_m(&mut a.backend_mut().imu),
        Ok(1.5)
    );
    // Replay time stamps the recorded commands with log time.
    assert_eq!(
        a.backend().thrusters.commands().front().map(|c| c.0),
        Some(1_000_000)
    );
}

#[test]
fn missing_or_empty_logs() {
    let dir = tempfile::tempdir().unwrap();
    let err = ReplayBackend::open(dir.path().join("nope.lcmlog"), 0).unwrap_err();
    assert!(err.to_string().contains("nope.lcmlog"), "{err}");
    let empty = dir.path().join("empty.lcmlog");
    std::fs::write(&empty, b"").unwrap();
    let r = ReplayBackend::open(&empty, 0).unwrap();
    assert_eq!(r.stats().imu_samples, 0);
    assert_eq!(r.time_span(), None);
    let mut imu = r.imu.clone();
    assert_eq!(
        hal::DepthSensor::read_depth_m(&mut imu),
        Err(hal::ErrorKind::Timeout)
    );
}
