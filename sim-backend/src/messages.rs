//! Thin conversions from the sim's own types to the `shoal` LCM messages it publishes
//! (`SHOAL_CLOCK`, `SHOAL_TRUTH`, `SHOAL_COLLISION`). When they are published is the
//! mission's schedule (`mission::run::schedule`), shared by the lockstep run and `shoal sim`.

use crate::collision::{CollisionEvent, CollisionKind};
use crate::error::{Error, Result};
use crate::obstacle::Obstacle;
use crate::world::{TruthSnapshot, World};
use lcm_types::shoal::{Collision, ObstacleReport, RobotTruth, SimClock, SimTruth};

/// Robot id used in truth obstacle entries (nobody reported them).
pub const TRUTH_REPORTER_ID: i32 = -1;

fn to_i32(what: &str, v: usize) -> Result<i32> {
    i32::try_from(v).map_err(|_| Error::Config(format!("{what} {v} does not fit an int32")))
}

/// `shoal.collision_t` for an event.
pub fn collision_msg(e: &CollisionEvent) -> Result<Collision> {
    Ok(Collision {
        utime: e.utime,
        robot_id: to_i32("robot id", e.robot)?,
        kind: match e.kind {
            CollisionKind::Obstacle => Collision::WITH_OBSTACLE,
            CollisionKind::Robot => Collision::WITH_ROBOT,
            CollisionKind::Wall => Collision::WITH_WALL,
        },
        other_id: e.other_id,
        depth_m: e.depth_m,
        position_in_world_m: [e.position_in_world_m.x, e.position_in_world_m.y],
    })
}

fn obstacle_msg(utime: i64, o: &Obstacle) -> ObstacleReport {
    ObstacleReport {
        utime,
        robot_id: TRUTH_REPORTER_ID,
        obstacle_id: o.id,
        position_in_world_m: [o.center_in_world_m.x, o.center_in_world_m.y],
        radius_m: o.radius_m,
    }
}

/// `shoal.sim_truth_t` for a snapshot.
pub fn truth_msg(t: &TruthSnapshot) -> Result<SimTruth> {
    let robots = t
        .robots
        .iter()
        .map(|r| {
            let s = &r.state;
            Ok(RobotTruth {
                robot_id: to_i32("robot id", r.id)?,
                position_in_world_m: s.position_in_world_m.into(),
                velocity_in_world_m_s: s.velocity_in_world_m_s.into(),
                heading_rad: s.heading_rad,
                yaw_rate_rad_s: s.yaw_rate_rad_s,
                propulsion_failed: r.propulsion_failed,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let obstacles: Vec<ObstacleReport> = t
        .obstacles
        .iter()
        .map(|o| obstacle_msg(t.utime, o))
        .collect();
    Ok(SimTruth {
        utime: t.utime,
        num_robots: to_i32("robot count", robots.len())?,
        robots,
        num_obstacles: to_i32("obstacle count", obstacles.len())?,
        obstacles,
        current_in_world_m_s: [t.current_at_origin_m_s.x, t.current_at_origin_m_s.y],
    })
}

/// `shoal.sim_clock_t` for the world's current time.
pub fn clock_msg(w: &World) -> SimClock {
    SimClock {
        utime: w.utime(),
        step: i64::try_from(w.step_count()).unwrap_or(i64::MAX),
        dt_us: w.dt_us(),
        // The seed's bits, reinterpreted (int64 on the wire).
        seed: w.seed() as i64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::obstacle::ObstacleConfig;
    use lcm_types::Message;

    #[test]
    fn truth_and_clock_round_trip_the_wire() {
        let mut cfg = SimConfig::default();
        cfg.obstacles.push(ObstacleConfig {
            id: 3,
            position_in_world_m: [1.0, 2.0],
            radius_m: 0.4,
            appear_at_s: 0.0,
            vanish_at_s: None,
        });
        let mut w = World::new(cfg).unwrap();
        w.run_until(500_000);
        let m = truth_msg(&w.truth()).unwrap();
        assert_eq!(m.num_robots, 3);
        assert_eq!(m.obstacles[0].obstacle_id, 3);
        let back = SimTruth::decode(&m.encode().unwrap()).unwrap();
        assert_eq!(back, m);
        let c = clock_msg(&w);
        assert_eq!((c.utime, c.step, c.dt_us, c.seed), (500_000, 50, 10_000, 1));
    }

    #[test]
    fn collision_kinds_map_to_schema_consts() {
        let e = CollisionEvent {
            utime: 5,
            robot: 2,
            kind: CollisionKind::Wall,
            other_id: -1,
            depth_m: 0.01,
            position_in_world_m: nalgebra::Vector2::new(1.0, 2.0),
        };
        let m = collision_msg(&e).unwrap();
        assert_eq!(
            (m.kind, m.other_id, m.robot_id),
            (Collision::WITH_WALL, -1, 2)
        );
    }
}
