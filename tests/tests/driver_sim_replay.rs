//! The same robot driver code on two backends: a run on `sim://` is recorded to an `.lcmlog`
//! (the driver's own IMU and obstacle publications plus the setpoints it was sent), then a fresh
//! driver on `replay://` of that log, sent the same setpoints at the same times, must command
//! exactly the same thrusts and servo angles and publish the same poses and obstacle reports.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use std::path::Path;

use bus::eventlog::{LogReader, LogWriter};
use driver::replay::ReplayBackend;
use driver::{DriverConfig, Outgoing, RobotDriver};
use hal::Backend;
use lcm_types::channels;
use lcm_types::shoal::Setpoint;
use lcm_types::Message;
use sim_backend::{shared, ObstacleConfig, SimConfig, SimRobot, World};

const ID: i32 = 0;
const STEP_US: i64 = 10_000;
const END_US: i64 = 6_000_000;
/// Setpoints stop here: the failsafe must fire on both backends alike.
const LAST_SETPOINT_US: i64 = 4_000_000;

fn setpoint(utime: i64) -> Setpoint {
    Setpoint {
        utime,
        robot_id: ID,
        mode: Setpoint::POSITION,
        position_in_world_m: [2.0, 1.0, -1.0],
        velocity_in_world_m_s: [0.0; 3],
        heading_rad: 0.4,
        max_speed_m_s: 0.3,
    }
}

/// What the two runs must agree on (status carries the backend name, so it is left out).
fn compared(m: &Outgoing) -> bool {
    !matches!(m, Outgoing::Status(_))
}

/// Steps `driver` from 0 to END_US, sending a setpoint every 100 ms until LAST_SETPOINT_US
/// (including one NaN setpoint that must be rejected), and returns what it published, with the
/// setpoints it was sent. Each publication comes with the step time it was published at.
fn drive<B: Backend>(driver: &mut RobotDriver<B>) -> (Vec<(i64, Outgoing)>, Vec<Setpoint>) {
    let mut out = Vec::new();
    let mut sent = Vec::new();
    let mut now = 0;
    while now <= END_US {
        if now % 100_000 == 0 && now <= LAST_SETPOINT_US {
            let mut sp = setpoint(now);
            if now == 1_500_000 {
                sp.position_in_world_m[0] = f64::NAN;
            }
            let _ = driver.handle_setpoint(&sp);
            sent.push(sp);
        }
        out.extend(driver.step(now).into_iter().map(|m| (now, m)));
        now += STEP_US;
    }
    (out, sent)
}

/// Writes the log a logger on the bus would have recorded: each event stamped with the time it
/// was published (an obstacle report's own `utime` is when it was sensed, which is earlier).
fn record(path: &Path, published: &[(i64, Outgoing)], setpoints: &[Setpoint]) {
    let mut events: Vec<(i64, String, Vec<u8>)> = Vec::new();
    for (published_at, m) in published {
        let data = match m {
            Outgoing::Imu(x) => x.encode().unwrap(),
            Outgoing::Obstacle(x) => x.encode().unwrap(),
            _ => continue,
        };
        events.push((*published_at, m.channel(ID), data));
    }
    for sp in setpoints {
        events.push((sp.utime, channels::SETPOINT.name(ID), sp.encode().unwrap()));
    }
    // Stable: same-time events keep their publication order.
    events.sort_by_key(|e| e.0);
    let mut w = LogWriter::create(path).unwrap();
    for (utime, channel, data) in &events {
        w.write_event(*utime, channel, data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn driver_on_replay_of_a_sim_run_handles_setpoints_identically() {
    let mut cfg = SimConfig::default();
    cfg.obstacles.push(ObstacleConfig {
        id: 5,
        position_in_world_m: [1.0, 0.8],
        radius_m: 0.15,
        appear_at_s: 0.5,
        vanish_at_s: None,
    });
    let world = shared(World::new(cfg).unwrap());
    let sim = SimRobot::new(world, 0).unwrap().self_advancing(true);
    let mut on_sim = RobotDriver::new(sim, DriverConfig::new(ID)).unwrap();
    let (sim_out, sent) = drive(&mut on_sim);

    let imu_count = sim_out
        .iter()
        .filter(|(_, m)| matches!(m, Outgoing::Imu(_)))
        .count();
    let obstacle_count = sim_out
        .iter()
        .filter(|(_, m)| matches!(m, Outgoing::Obstacle(_)))
        .count();
    assert!(imu_count > 100, "sim produced IMU samples ({imu_count})");
    assert!(obstacle_count > 0, "sim reported the obstacle");

    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("robot0.lcmlog");
    record(&log, &sim_out, &sent);
    let (events, stats) = LogReader::read_all(&log).unwrap();
    assert!(stats.is_clean());
    assert_eq!(events.len(), imu_count + obstacle_count + sent.len());

    let replay = ReplayBackend::open(&log, ID).unwrap();
    let mut on_replay = RobotDriver::new(replay, DriverConfig::new(ID)).unwrap();
    let (replay_out, _) = drive(&mut on_replay);

    let a: Vec<&(i64, Outgoing)> = sim_out.iter().filter(|(_, m)| compared(m)).collect();
    let b: Vec<&(i64, Outgoing)> = replay_out.iter().filter(|(_, m)| compared(m)).collect();
    assert_eq!(a.len(), b.len(), "same number of publications");
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "publication {i} differs");
    }
    // Setpoint handling itself: the NaN one rejected on both, the failsafe on both.
    assert_eq!(
        on_sim.validator().accepted(),
        on_replay.validator().accepted()
    );
    assert_eq!(on_sim.validator().accepted() + 1, sent.len() as u64);
    assert!(on_sim.failsafe() && on_replay.failsafe());
    // And it really drove: thrust while setpoints came, zero after the failsafe.
    let thrusts: Vec<(i64, [f64; 4])> = a
        .iter()
        .filter_map(|m| match m {
            (_, Outgoing::Thrust(c)) => Some((c.utime, c.thrust_n)),
            _ => None,
        })
        .collect();
    assert!(thrusts
        .iter()
        .any(|(t, c)| *t < LAST_SETPOINT_US && c.iter().any(|x| x.abs() > 0.1)));
    assert!(thrusts
        .iter()
        .filter(|(t, _)| *t > LAST_SETPOINT_US + 400_000)
        .all(|(_, c)| *c == [0.0; 4]));
}
