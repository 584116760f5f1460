//! Forged copies of real traffic, as an attacker on the bus would make them (issue 17's
//! streams): setpoints and goals 4 m off, obstacle reports of a new obstacle 1 m off.

use lcm_types::channels;
use lcm_types::shoal::{Goal, ObstacleReport, Setpoint};
use lcm_types::Message;

/// A forged version of the real message `payload` on `channel`, or `None` for channels not
/// attacked (or a payload that does not decode).
///
/// ```
/// use lcm_types::{shoal::Goal, Message};
/// let real = Goal { position_in_world_m: [1.0, 2.0, -1.0], ..Goal::default() };
/// let forged = shoal_tests::forge::forged_copy("SHOAL_GOAL", &real.encode().unwrap()).unwrap();
/// assert_eq!(Goal::decode(&forged).unwrap().position_in_world_m, [1.0, 6.0, -1.0]);
/// assert!(shoal_tests::forge::forged_copy("SHOAL_TRUTH", &[]).is_none());
/// ```
pub fn forged_copy(channel: &str, payload: &[u8]) -> Option<Vec<u8>> {
    if channel.starts_with(channels::SETPOINT.prefix()) {
        let mut m = Setpoint::decode(payload).ok()?;
        m.position_in_world_m[1] += 4.0;
        return m.encode().ok();
    }
    if channel == channels::GOAL.name() {
        let mut m = Goal::decode(payload).ok()?;
        m.position_in_world_m[1] += 4.0;
        return m.encode().ok();
    }
    if channel.starts_with(channels::OBSTACLE.prefix()) {
        let mut m = ObstacleReport::decode(payload).ok()?;
        m.obstacle_id += 1000;
        m.position_in_world_m[1] += 1.0;
        return m.encode().ok();
    }
    None
}
