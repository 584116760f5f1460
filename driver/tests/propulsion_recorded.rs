//! The propulsion watch on a recorded multi-process run (`tests/fixtures/
//! multiprocess-leader-0.lcmlog`: robot 0, the leader of `scenarios/three-robots.toml` under
//! `shoal sim` + `shoal robot --backend sim://link`, seed 1): what its driver commanded
//! (`SHOAL_THRUST_0`, `SHOAL_SERVO_0`), measured (`SHOAL_IMU_0`) and estimated
//! (`SHOAL_POSE_0`) from 66 to 76 s (healthy, among the pillars, its thrust command reversing
//! every 100-200 ms) and from 96 to 104 s (its propulsion stops at 100 s).
//!
//! Regression: with every residual counted as evidence the watch took this healthy leader out
//! at 73.9 s (the hull accelerated against a chattering command while the servos slewed).
//! Residuals beyond `max_evidence` are no evidence either way; the real stop is still caught.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use driver::propulsion_watch::{PropulsionSample, PropulsionWatch, PropulsionWatchConfig};
use hal::geometry::Geometry;
use lcm_types::channels;
use lcm_types::shoal::{ImuSample, Pose, ServoCommand, ThrusterCommand};
use lcm_types::Message;
use nalgebra::{Quaternion, UnitQuaternion, Vector2, Vector3};

fn fixture() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/multiprocess-leader-0.lcmlog")
}

/// Alarm times (s) of a watch fed the recording between `from_s` and `to_s`, one update per
/// recorded control tick with the thrust of the tick before, as the driver does.
fn alarms(config: &PropulsionWatchConfig, from_s: f64, to_s: f64) -> Vec<f64> {
    let (events, stats) = bus::eventlog::LogReader::read_all(fixture()).unwrap();
    assert!(stats.is_clean());
    let g = Geometry::default();
    let mut w = PropulsionWatch::new(config.clone());
    let (mut thrust, mut angle) = ([0.0; 4], [0.0; 8]);
    let (mut pose, mut accel, mut orientation) = (None::<Pose>, None, UnitQuaternion::identity());
    let mut out = Vec::new();
    let inside = |t: i64| (from_s * 1e6..to_s * 1e6).contains(&(t as f64));
    let (imu_0, pose_0) = (channels::IMU.name(0), channels::POSE.name(0));
    let (servo_0, thrust_0) = (channels::SERVO.name(0), channels::THRUST.name(0));
    for e in events.iter().filter(|e| inside(e.utime)) {
        match e.channel.as_str() {
            c if c == imu_0 => {
                let m = ImuSample::decode(&e.data).unwrap();
                let q = m.orientation_wxyz;
                orientation =
                    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
                let a = m.linear_accel_m_s2;
                accel = Some(Vector3::new(a[0], a[1], a[2]));
            }
            c if c == pose_0 => pose = Some(Pose::decode(&e.data).unwrap()),
            c if c == servo_0 => angle = ServoCommand::decode(&e.data).unwrap().angle_rad,
            c if c == thrust_0 => {
                let m = ThrusterCommand::decode(&e.data).unwrap();
                if let Some(p) = &pose {
                    let s = PropulsionSample {
                        now_us: m.utime,
                        thrust_n: thrust,
                        angle_rad: angle,
                        orientation,
                        accel_in_body_m_s2: accel.take(),
                        position_in_world_m: Vector2::new(
                            p.position_in_world_m[0],
                            p.position_in_world_m[1],
                        ),
                        velocity_in_world_m_s: Vector2::new(
                            p.velocity_in_world_m_s[0],
                            p.velocity_in_world_m_s[1],
                        ),
                        contact_normals: &[],
                    };
                    if w.update(&g, &s) {
                        out.push(m.utime as f64 * 1e-6);
                    }
                }
                thrust = m.thrust_n;
            }
            _ => {}
        }
    }
    out
}

#[test]
fn the_chattering_healthy_leader_is_not_taken_out() {
    let defaults = PropulsionWatchConfig::default();
    assert_eq!(alarms(&defaults, 66.0, 76.0), Vec::<f64>::new());
    // The recording is the hard case: counting every residual raises the false alarm.
    let every = PropulsionWatchConfig {
        max_evidence: 3.0,
        ..defaults
    };
    let a = alarms(&every, 66.0, 76.0);
    assert!(a.iter().any(|t| (73.0..74.5).contains(t)), "{a:?}");
}

#[test]
fn its_propulsion_stop_at_100_s_is_still_caught_within_two_and_a_half_seconds() {
    let a = alarms(&PropulsionWatchConfig::default(), 96.0, 104.0);
    assert_eq!(a.len(), 1, "{a:?}");
    assert!((100.0..102.5).contains(&a[0]), "{a:?}");
}
