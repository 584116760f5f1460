//! The driver's own messages to and from its types: `pose_t` from the pose estimate and
//! `setpoint_t` as an unchecked request. Sensor readings are converted by `hal_lcm`.

use crate::control::PoseEstimate;
use crate::setpoint::SetpointRequest;
use lcm_types::shoal::{Pose, Setpoint};

/// [`PoseEstimate`] -> `pose_t`.
pub fn pose_to_msg(robot_id: i32, p: &PoseEstimate, position_std_m: f64) -> Pose {
    Pose {
        utime: p.utime,
        robot_id,
        position_in_world_m: p.position_in_world_m.into(),
        velocity_in_world_m_s: p.velocity_in_world_m_s.into(),
        heading_rad: p.heading_rad,
        yaw_rate_rad_s: p.yaw_rate_rad_s,
        position_std_m,
    }
}

/// `setpoint_t` -> an unchecked [`SetpointRequest`].
pub fn setpoint_request(m: &Setpoint) -> SetpointRequest {
    SetpointRequest {
        utime: m.utime,
        robot_id: m.robot_id,
        mode: m.mode,
        position_in_world_m: m.position_in_world_m,
        velocity_in_world_m_s: m.velocity_in_world_m_s,
        heading_rad: m.heading_rad,
        max_speed_m_s: m.max_speed_m_s,
    }
}
