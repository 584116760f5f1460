//! The HAL's sensor readings as shoal LCM messages and back: `imu_sample_t` for
//! [`ImuReading`] and `obstacle_report_t` for [`ObstacleReading`].
//!
//! The one place where `hal` types meet `lcm-types`: the driver publishes what its devices
//! read with these, the `sim://` link carries readings over the bus with them, and the
//! `replay://` backend reads recorded ones back. A reading that went out through
//! [`imu_to_msg`] comes back bit for bit, so a replayed log reproduces the original run.
//!
//! ```
//! use hal::ImuReading;
//! let reading = ImuReading { utime: 42, ..Default::default() };
//! let msg = hal_lcm::imu_to_msg(3, &reading);
//! assert_eq!((msg.robot_id, msg.utime), (3, 42));
//! assert_eq!(hal_lcm::imu_from_msg(&msg).unwrap(), reading);
//! ```

use hal::imu::ImuReading;
use hal::obstacles::ObstacleReading;
use lcm_types::shoal::{ImuSample, ObstacleReport};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3};

/// Result type of the hal-lcm crate.
pub type Result<T> = std::result::Result<T, BadSample>;

/// An IMU message that cannot be turned into a reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BadSample {
    /// Some number is NaN or infinite, or quality is outside 0..=1.
    #[error("IMU sample holds a non-finite number or a quality outside 0..=1")]
    NonFinite,
    /// The orientation quaternion is (nearly) zero.
    #[error("IMU sample has a zero orientation quaternion")]
    ZeroQuaternion,
}

/// `imu_sample_t` -> [`ImuReading`], normalising the quaternion.
///
/// A quaternion that is already unit to within rounding is taken as it is, so a sample that went
/// through [`imu_to_msg`] comes back bit for bit (replaying a log reproduces the original run).
pub fn imu_from_msg(m: &ImuSample) -> Result<ImuReading> {
    let [w, x, y, z] = m.orientation_wxyz;
    let q = Quaternion::new(w, x, y, z);
    if !q.coords.iter().all(|v| v.is_finite()) {
        return Err(BadSample::NonFinite);
    }
    if q.norm() < 1e-9 {
        return Err(BadSample::ZeroQuaternion);
    }
    let reading = ImuReading {
        utime: m.utime,
        orientation_body_to_world: if (q.norm_squared() - 1.0).abs() <= 8.0 * f64::EPSILON {
            UnitQuaternion::new_unchecked(q)
        } else {
            UnitQuaternion::from_quaternion(q)
        },
        angular_rate_in_body_rad_s: Vector3::from(m.angular_rate_rad_s),
        linear_accel_in_body_m_s2: Vector3::from(m.linear_accel_m_s2),
        position_in_world_m: Vector3::from(m.position_in_world_m),
        // The message is row-major; nalgebra's from_row_slice takes rows.
        position_cov_m2: Matrix3::from_row_slice(&m.position_cov_m2),
        quality: m.quality,
    };
    if reading.is_finite() {
        Ok(reading)
    } else {
        Err(BadSample::NonFinite)
    }
}

/// [`ImuReading`] -> `imu_sample_t` of robot `robot_id`.
pub fn imu_to_msg(robot_id: i32, r: &ImuReading) -> ImuSample {
    let q = r.orientation_body_to_world;
    let mut cov = [0.0; 9];
    for (i, slot) in cov.iter_mut().enumerate() {
        *slot = r.position_cov_m2[(i / 3, i % 3)];
    }
    ImuSample {
        utime: r.utime,
        robot_id,
        orientation_wxyz: [q.w, q.i, q.j, q.k],
        angular_rate_rad_s: r.angular_rate_in_body_rad_s.into(),
        linear_accel_m_s2: r.linear_accel_in_body_m_s2.into(),
        position_in_world_m: r.position_in_world_m.into(),
        position_cov_m2: cov,
        quality: r.quality,
    }
}

/// `obstacle_report_t` -> [`ObstacleReading`] (validity is checked by the caller).
pub fn obstacle_from_msg(m: &ObstacleReport) -> ObstacleReading {
    ObstacleReading {
        utime: m.utime,
        obstacle_id: m.obstacle_id,
        position_in_world_m: Vector2::from(m.position_in_world_m),
        radius_m: m.radius_m,
    }
}

/// [`ObstacleReading`] -> `obstacle_report_t` of robot `robot_id`.
pub fn obstacle_to_msg(robot_id: i32, r: &ObstacleReading) -> ObstacleReport {
    ObstacleReport {
        utime: r.utime,
        robot_id,
        obstacle_id: r.obstacle_id,
        position_in_world_m: r.position_in_world_m.into(),
        radius_m: r.radius_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imu_round_trip_is_bit_exact_for_unit_quaternions() {
        for (r, p, y) in [(0.0, 0.0, 0.01), (0.1, -0.2, 0.3), (3.0, 1.0, -2.5)] {
            let reading = ImuReading {
                orientation_body_to_world: UnitQuaternion::from_euler_angles(r, p, y),
                ..Default::default()
            };
            let back = imu_from_msg(&imu_to_msg(0, &reading)).unwrap();
            assert_eq!(
                back.orientation_body_to_world.coords,
                reading.orientation_body_to_world.coords
            );
        }
        // A quaternion that is far from unit is still normalised.
        let mut m = imu_to_msg(0, &ImuReading::default());
        m.orientation_wxyz = [2.0, 0.0, 0.0, 0.0];
        let back = imu_from_msg(&m).unwrap();
        assert_eq!(back.orientation_body_to_world.w, 1.0);
    }

    #[test]
    fn imu_round_trip_keeps_row_major_covariance() {
        let r = ImuReading {
            utime: 5,
            orientation_body_to_world: UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            position_cov_m2: Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0),
            ..Default::default()
        };
        let m = imu_to_msg(2, &r);
        assert_eq!(
            m.position_cov_m2,
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
        );
        let back = imu_from_msg(&m).unwrap();
        assert!(
            (back
                .orientation_body_to_world
                .angle_to(&r.orientation_body_to_world))
                < 1e-12
        );
        assert_eq!(back.position_cov_m2, r.position_cov_m2);
    }

    #[test]
    fn bad_imu_messages_are_refused() {
        let zero = ImuSample::default();
        assert_eq!(imu_from_msg(&zero), Err(BadSample::ZeroQuaternion));
        let mut nan = imu_to_msg(0, &ImuReading::default());
        nan.linear_accel_m_s2[1] = f64::NAN;
        assert_eq!(imu_from_msg(&nan), Err(BadSample::NonFinite));
        let mut q = imu_to_msg(0, &ImuReading::default());
        q.quality = 2.0;
        assert_eq!(imu_from_msg(&q), Err(BadSample::NonFinite));
    }
}

/// The README's example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
