//! Builds the bad-input fixtures in `tests/fixtures/bad-input/` and what each injected message
//! must do to the modules' counters.
//!
//! `inject.lcmlog` holds, for every channel the modules subscribe to (listed from the run's
//! `counters.json`, i.e. from `Node::subscriptions()`), three undecodable packets (random
//! bytes, a valid-length packet with a wrong fingerprint, a packet cut in half), then decodable
//! messages with bad values: NaN/±inf in poses, setpoints, goals, paths and formation states,
//! obstacle radii of -1, NaN, +inf, 1e9 m (rejected) and 0 m (a point obstacle, accepted),
//! channel/robot id mismatches and utimes that are negative or far ahead.
//! `truncated.lcmlog` is a short IMU log of robot 0 whose last event is cut off.
//!
//! The committed files must equal what [`inject_events`] and [`truncated_log`] build (checked by
//! `bad_input.rs`); rewrite them with
//! `SHOAL_WRITE_FIXTURES=1 cargo test -p shoal-tests --test bad_input`.

use lcm_types::channels::{
    CLOCK, COLLISION, FORMATION, GOAL, IMU, OBSTACLE, OBSTACLES, PATH, POSE, SETPOINT, STATUS,
    TRUTH,
};
use lcm_types::shoal::{
    Collision, FormationState, Goal, ImuSample, ObstacleList, ObstacleReport, Path, Pose,
    RobotStatus, Setpoint, SimClock, SimTruth,
};
use lcm_types::Message;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// First injection, sim µs (V formation, before any obstacle is seen).
pub const FIRST_US: i64 = 5_000_000;
/// Spacing of injected events, µs (two sim steps).
pub const SPACING_US: i64 = 20_000;
/// Where the accepted zero-radius obstacles are put (a corner of the map, away from the route).
pub const POINT_OBSTACLE_M: [f64; 2] = [-3.5, -5.5];
/// Obstacle ids of the injected reports (robot `i` reports `BASE_OBSTACLE_ID + i`).
pub const BASE_OBSTACLE_ID: i32 = 900;

/// A counter a message must raise by one: (module name, counter name).
pub type Bump = (String, &'static str);

/// One injected message.
pub struct Injected {
    pub utime: i64,
    pub channel: String,
    pub data: Vec<u8>,
    /// The counters it raises, beyond the decode errors of undecodable packets (those follow
    /// from the subscriptions: see [`decode_error_counter`]).
    pub bumps: Vec<Bump>,
    /// Undecodable on purpose.
    pub undecodable: bool,
}

/// The counter an undecodable packet on `channel` raises in `module`.
pub fn decode_error_counter(module: &str, channel: &str) -> &'static str {
    if module.starts_with("robot-") {
        if channel.starts_with(SETPOINT.prefix()) {
            "setpoint_decode_errors"
        } else if channel == CLOCK.name() {
            "clock_decode_errors"
        } else if channel.starts_with(POSE.prefix()) {
            "pose_decode_errors"
        } else if channel == OBSTACLES.name() {
            "obstacle_list_decode_errors"
        } else {
            "formation_decode_errors"
        }
    } else {
        "decode_errors"
    }
}

/// A valid encoding of a typical message of the type `channel` carries.
fn valid_packet(channel: &str) -> Vec<u8> {
    let id = robot_of(channel).unwrap_or(0);
    let enc = |r: Result<Vec<u8>, lcm_types::EncodeError>| r.expect("a valid message encodes");
    match prefix_of(channel) {
        p if p == POSE.prefix() => enc(pose(id, 1, [1.0, 0.0, -1.5], 0.0).encode()),
        p if p == OBSTACLE.prefix() => {
            enc(report(id, 1, BASE_OBSTACLE_ID, POINT_OBSTACLE_M, 0.0).encode())
        }
        p if p == STATUS.prefix() => enc(RobotStatus {
            robot_id: id,
            backend: "sim".into(),
            num_counters: 1,
            counter_names: vec!["x".into()],
            counter_values: vec![1],
            ..RobotStatus::default()
        }
        .encode()),
        p if p == SETPOINT.prefix() => enc(Setpoint {
            robot_id: id,
            mode: Setpoint::HOLD,
            ..Setpoint::default()
        }
        .encode()),
        c if GOAL.is(c) => enc(goal(1, [20.0, 0.0, -1.5], 0.3).encode()),
        c if FORMATION.is(c) => enc(formation_state(1, [0.0, 0.0]).encode()),
        c if PATH.is(c) => enc(path(1, Path::OK, vec![[0.0, 0.0], [1.0, 0.0]]).encode()),
        c if OBSTACLES.is(c) => enc(ObstacleList {
            utime: 1,
            num_obstacles: 1,
            obstacles: vec![report(0, 1, 1, [7.5, 1.4], 0.6)],
        }
        .encode()),
        c if CLOCK.is(c) => enc(SimClock::default().encode()),
        c if TRUTH.is(c) => enc(SimTruth::default().encode()),
        c if COLLISION.is(c) => enc(Collision::default().encode()),
        _ => panic!("no message type known for channel {channel}: extend fixture.rs"),
    }
}

/// `SHOAL_POSE_` for `SHOAL_POSE_3`, the channel itself otherwise.
fn prefix_of(channel: &str) -> &str {
    channel.trim_end_matches(|c: char| c.is_ascii_digit())
}

/// The robot id at the end of a per-robot channel.
pub fn robot_of(channel: &str) -> Option<i32> {
    let p = prefix_of(channel);
    if p.len() == channel.len() {
        return None;
    }
    channel[p.len()..].parse().ok()
}

fn pose(id: i32, utime: i64, p: [f64; 3], heading_rad: f64) -> Pose {
    Pose {
        utime,
        robot_id: id,
        position_in_world_m: p,
        heading_rad,
        position_std_m: 0.02,
        ..Pose::default()
    }
}

fn report(id: i32, utime: i64, obstacle_id: i32, p: [f64; 2], radius_m: f64) -> ObstacleReport {
    ObstacleReport {
        utime,
        robot_id: id,
        obstacle_id,
        position_in_world_m: p,
        radius_m,
    }
}

fn goal(utime: i64, p: [f64; 3], tolerance_m: f64) -> Goal {
    Goal {
        utime,
        position_in_world_m: p,
        tolerance_m,
    }
}

fn formation_state(utime: i64, vl: [f64; 2]) -> FormationState {
    FormationState {
        utime,
        shape: FormationState::SHAPE_TRIANGLE,
        mode: FormationState::MODE_V,
        leader_id: -1,
        virtual_leader_in_world_m: vl,
        num_robots: 3,
        ranks: vec![0, 1, 2],
        targets_in_world_m: vec![[0.0; 2]; 3],
        error_m: vec![0.0; 3],
        fault_flags: vec![0; 3],
        reason: "injected".into(),
        ..FormationState::default()
    }
}

fn path(utime: i64, status: i8, wps: Vec<[f64; 2]>) -> Path {
    Path {
        utime,
        robot_id: -1,
        status,
        plan_seq: 1,
        cost_m: 1.0,
        expansions: 1,
        num_waypoints: wps.len() as i32,
        waypoints_in_world_m: wps,
    }
}

fn setpoint(id: i32, utime: i64, mode: i8) -> Setpoint {
    Setpoint {
        utime,
        robot_id: id,
        mode,
        position_in_world_m: [1.0, 0.0, -1.5],
        heading_rad: 0.0,
        max_speed_m_s: 0.1,
        ..Setpoint::default()
    }
}

/// Every injected message for the concrete `channels` (sorted) and `modules` (name, concrete
/// channels it subscribes to). Deterministic.
pub fn inject_events(channels: &[String], modules: &[(String, Vec<String>)]) -> Vec<Injected> {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut b = Builder {
        out: Vec::new(),
        t: FIRST_US,
    };
    // Undecodable packets on every channel.
    for c in channels {
        let valid = valid_packet(c);
        let len = rng.gen_range(1..64);
        let mut garbage: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
        if garbage.first() == valid.first() {
            garbage[0] ^= 0xff; // never the right fingerprint by chance
        }
        b.push(c, garbage, Vec::new(), true);
        let mut wrong_fp = valid.clone();
        wrong_fp[3] ^= 0x10;
        b.push(c, wrong_fp, Vec::new(), true);
        b.push(c, valid[..valid.len() / 2].to_vec(), Vec::new(), true);
    }
    // Bad values: each bumps one counter in every module subscribed to its channel that
    // checks it (listed per message).
    let subscribers = |channel: &str, counter: &'static str, only: &str| -> Vec<Bump> {
        modules
            .iter()
            .filter(|(name, chans)| name.starts_with(only) && chans.iter().any(|c| c == channel))
            .map(|(name, _)| (name.clone(), counter))
            .collect()
    };
    let nodes = |channel: &str, counter: &'static str| {
        let mut v = subscribers(channel, counter, "planner");
        v.extend(subscribers(channel, counter, "formation"));
        v
    };
    let robots: Vec<i32> = channels
        .iter()
        .filter(|c| c.starts_with(POSE.prefix()))
        .filter_map(|c| robot_of(c))
        .collect();
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    for &id in &robots {
        let ch = POSE.name(id);
        let now = b.t;
        for p in [
            pose(id, now, [nan, 0.0, -1.5], 0.0),
            pose(id, now, [0.0, inf, -1.5], 0.0),
            pose(id, now, [0.0, 0.0, -1.5], -inf),
        ] {
            // The other robots' drivers (their safety layers) refuse it too.
            let mut bumps = nodes(&ch, "invalid_values");
            bumps.extend(subscribers(&ch, "pose_invalid", "robot-"));
            b.push(&ch, p.encode().unwrap(), bumps, false);
        }
        let other = pose(id + 1, now, [0.0, 0.0, -1.5], 0.0);
        let mut bumps = nodes(&ch, "id_mismatches");
        bumps.extend(subscribers(&ch, "pose_invalid", "robot-"));
        b.push(&ch, other.encode().unwrap(), bumps, false);
        let ch = OBSTACLE.name(id);
        let oid = BASE_OBSTACLE_ID + id;
        for (p, r) in [
            (POINT_OBSTACLE_M, -1.0),
            (POINT_OBSTACLE_M, nan),
            (POINT_OBSTACLE_M, inf),
            (POINT_OBSTACLE_M, 1e9),
            ([nan, 0.0], 0.5),
        ] {
            let m = report(id, b.t, oid, p, r);
            b.push(
                &ch,
                m.encode().unwrap(),
                nodes(&ch, "invalid_values"),
                false,
            );
        }
        // A point obstacle: valid, accepted by the planner and the formation node.
        let m = report(id, b.t, oid, POINT_OBSTACLE_M, 0.0);
        b.push(&ch, m.encode().unwrap(), Vec::new(), false);
        let ch = SETPOINT.name(id);
        let robot = format!("robot-{id}");
        let mut bad = Vec::new();
        let mut s = setpoint(id, b.t, Setpoint::POSITION);
        s.position_in_world_m[0] = nan;
        bad.push((s, "setpoint_rejected_non_finite"));
        let mut s = setpoint(id, b.t, Setpoint::POSITION);
        s.heading_rad = inf;
        bad.push((s, "setpoint_rejected_non_finite"));
        let mut s = setpoint(id, b.t, Setpoint::VELOCITY);
        s.velocity_in_world_m_s = [-inf, 0.0, 0.0];
        bad.push((s, "setpoint_rejected_non_finite"));
        let mut s = setpoint(id, b.t, Setpoint::POSITION);
        s.max_speed_m_s = nan;
        bad.push((s, "setpoint_rejected_non_finite"));
        bad.push((setpoint(id, b.t, 42), "setpoint_rejected_unknown_mode"));
        bad.push((
            setpoint(id + 1, b.t, Setpoint::POSITION),
            "setpoint_rejected_wrong_robot",
        ));
        for (s, counter) in bad {
            b.push(
                &ch,
                s.encode().unwrap(),
                subscribers(&ch, counter, &robot),
                false,
            );
        }
    }
    // Out-of-range utimes (robot 1's pose).
    let ch = &POSE.name(1);
    for (utime, driver_counter) in [(-5, "pose_stale"), (i64::MAX, "pose_bad_utimes")] {
        let p = pose(1, utime, [0.0, 0.0, -1.5], 0.0);
        let mut bumps = nodes(ch, "bad_utimes");
        bumps.extend(subscribers(ch, driver_counter, "robot-"));
        b.push(ch, p.encode().unwrap(), bumps, false);
    }
    let ch = GOAL.name();
    for g in [
        goal(b.t, [nan, 0.0, -1.5], 0.3),
        goal(b.t, [20.0, 0.0, -1.5], inf),
        goal(b.t, [20.0, 0.0, -1.5], -1.0),
    ] {
        b.push(ch, g.encode().unwrap(), nodes(ch, "invalid_values"), false);
    }
    let ch = FORMATION.name();
    let mut bumps = nodes(ch, "invalid_values");
    bumps.extend(subscribers(ch, "formation_invalid", "robot-"));
    b.push(
        ch,
        formation_state(b.t, [nan, 0.0]).encode().unwrap(),
        bumps,
        false,
    );
    let ch = PATH.name();
    for p in [
        path(b.t, Path::OK, vec![[0.0, 0.0], [nan, 1.0]]),
        path(b.t, 9, vec![[0.0, 0.0], [1.0, 0.0]]),
    ] {
        b.push(ch, p.encode().unwrap(), nodes(ch, "invalid_values"), false);
    }
    let ch = OBSTACLES.name();
    let list = ObstacleList {
        utime: b.t,
        num_obstacles: 1,
        obstacles: vec![report(0, b.t, BASE_OBSTACLE_ID, POINT_OBSTACLE_M, nan)],
    };
    let mut bumps = nodes(ch, "invalid_values");
    bumps.extend(subscribers(ch, "obstacle_list_invalid", "robot-"));
    b.push(ch, list.encode().unwrap(), bumps, false);
    b.out
}

struct Builder {
    out: Vec<Injected>,
    t: i64,
}

impl Builder {
    fn push(&mut self, channel: &str, data: Vec<u8>, bumps: Vec<Bump>, undecodable: bool) {
        self.out.push(Injected {
            utime: self.t,
            channel: channel.to_string(),
            data,
            bumps,
            undecodable,
        });
        self.t += SPACING_US;
    }
}

/// `events` as an `.lcmlog` file's bytes.
pub fn lcmlog_bytes(events: &[(i64, String, Vec<u8>)]) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.lcmlog");
    let mut w = bus::eventlog::LogWriter::create(&p).unwrap();
    for (utime, channel, data) in events {
        w.write_event(*utime, channel, data).unwrap();
    }
    w.finish().unwrap();
    std::fs::read(&p).unwrap()
}

/// Samples in [`truncated_log`] (the last one cut off).
pub const TRUNCATED_SAMPLES: usize = 20;
/// Bytes cut from the end of the last event.
pub const TRUNCATED_CUT: usize = 40;

/// A 50 Hz IMU log of robot 0 (plus a clock message per sample) whose last event lacks its
/// final [`TRUNCATED_CUT`] bytes; returns the bytes and the length of the cut-off tail.
pub fn truncated_log() -> (Vec<u8>, u64) {
    let mut events = Vec::new();
    for k in 0..TRUNCATED_SAMPLES {
        let utime = 20_000 * k as i64;
        events.push((
            utime,
            CLOCK.name().to_string(),
            SimClock {
                utime,
                step: k as i64,
                dt_us: 20_000,
                seed: 1,
            }
            .encode()
            .unwrap(),
        ));
        let imu = ImuSample {
            utime,
            robot_id: 0,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            position_in_world_m: [0.001 * k as f64, 0.0, -1.5],
            position_cov_m2: [1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4],
            quality: 1.0,
            ..ImuSample::default()
        };
        events.push((utime, IMU.name(0), imu.encode().unwrap()));
    }
    let full = lcmlog_bytes(&events);
    let last = events.last().unwrap();
    // Event header (28 bytes) + channel + data.
    let last_len = 28 + last.1.len() + last.2.len();
    let cut = full[..full.len() - TRUNCATED_CUT].to_vec();
    (cut, (last_len - TRUNCATED_CUT) as u64)
}
