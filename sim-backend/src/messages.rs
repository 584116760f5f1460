//! Thin conversions between the sim's own types and the `shoal` LCM messages
//! (`SHOAL_CLOCK`, `SHOAL_TRUTH`, `SHOAL_COLLISION`, and, for multi-process runs, the
//! `SHOAL_THRUST_<id>` / `SHOAL_SERVO_<id>` commands the sim applies).

use crate::collision::{CollisionEvent, CollisionKind};
use crate::error::{Error, Result};
use crate::obstacle::Obstacle;
use crate::world::{TruthSnapshot, World};
use lcm_types::shoal::{
    Collision, ObstacleReport, RobotTruth, ServoCommand, SimClock, SimTruth, ThrusterCommand,
};
use lcm_types::{channels, Message};

/// Channel of `shoal.sim_clock_t`, every step.
pub const CLOCK_CHANNEL: &str = channels::CLOCK.name();
/// Channel of `shoal.sim_truth_t`.
pub const TRUTH_CHANNEL: &str = channels::TRUTH.name();
/// Channel of `shoal.collision_t`, on event.
pub const COLLISION_CHANNEL: &str = channels::COLLISION.name();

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

fn robot_index(w: &World, robot_id: i32) -> Result<usize> {
    let i = usize::try_from(robot_id).map_err(|_| Error::NoSuchRobot(usize::MAX))?;
    w.robot(i)?;
    Ok(i)
}

/// Applies a `shoal.thruster_command_t` (multi-process runs). Same checks as the hal path.
pub fn apply_thruster_command(w: &mut World, m: &ThrusterCommand) -> Result<()> {
    let i = robot_index(w, m.robot_id)?;
    w.set_thrust_command(i, m.thrust_n)
}

/// Applies a `shoal.servo_command_t` (multi-process runs).
pub fn apply_servo_command(w: &mut World, m: &ServoCommand) -> Result<()> {
    let i = robot_index(w, m.robot_id)?;
    w.set_servo_command(i, m.angle_rad)
}

fn encode<M: Message>(m: &M) -> Result<Vec<u8>> {
    m.encode()
        .map_err(|e| Error::Encode(format!("{}: {e}", M::TYPE_NAME)))
}

/// What the sim publishes after each step, as (channel, encoded bytes), independent of
/// any bus: the clock every step, truth at `truth_rate_hz` (20 Hz in docs/channels.md),
/// and every collision event (drained from the world).
#[derive(Debug, Clone)]
pub struct SimOutputs {
    truth_period_us: i64,
    next_truth_utime: i64,
}

impl SimOutputs {
    /// Truth at `truth_rate_hz` (rounded to whole µs), first at the first call.
    pub fn new(truth_rate_hz: f64) -> Result<Self> {
        crate::error::check_range("truth_rate_hz", truth_rate_hz, 1e-3, 1e6)?;
        Ok(Self {
            truth_period_us: ((1e6 / truth_rate_hz).round() as i64).max(1),
            next_truth_utime: i64::MIN,
        })
    }

    /// Messages due now, in a fixed order: clock, truth (if due), collisions.
    pub fn collect(&mut self, w: &mut World) -> Result<Vec<(&'static str, Vec<u8>)>> {
        let mut out = vec![(CLOCK_CHANNEL, encode(&clock_msg(w))?)];
        let now = w.utime();
        if now >= self.next_truth_utime {
            out.push((TRUTH_CHANNEL, encode(&truth_msg(&w.truth())?)?));
            self.next_truth_utime = if self.next_truth_utime == i64::MIN {
                now + self.truth_period_us
            } else {
                // Stay on the grid; skip slots missed by a coarse caller.
                let mut n = self.next_truth_utime + self.truth_period_us;
                while n <= now {
                    n += self.truth_period_us;
                }
                n
            };
        }
        for e in w.drain_collisions() {
            out.push((COLLISION_CHANNEL, encode(&collision_msg(&e)?)?));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::obstacle::ObstacleConfig;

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
    fn outputs_clock_every_step_truth_at_rate_and_collisions() {
        let mut cfg = SimConfig::default();
        // Robot 0 starts inside an obstacle: one collision on the first step.
        cfg.obstacles.push(ObstacleConfig {
            id: 1,
            position_in_world_m: [0.3, 0.0],
            radius_m: 0.3,
            appear_at_s: 0.0,
            vanish_at_s: None,
        });
        let mut w = World::new(cfg).unwrap();
        let mut o = SimOutputs::new(20.0).unwrap();
        let mut counts = std::collections::BTreeMap::new();
        for _ in 0..100 {
            w.step();
            for (ch, bytes) in o.collect(&mut w).unwrap() {
                *counts.entry(ch).or_insert(0) += 1;
                if ch == COLLISION_CHANNEL {
                    let c = Collision::decode(&bytes).unwrap();
                    assert_eq!((c.robot_id, c.other_id, c.utime), (0, 1, 10_000));
                }
            }
        }
        assert_eq!(counts[CLOCK_CHANNEL], 100);
        assert_eq!(counts[TRUTH_CHANNEL], 20);
        assert_eq!(counts[COLLISION_CHANNEL], 1);
        assert!(SimOutputs::new(0.0).is_err());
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

    #[test]
    fn commands_from_messages_are_checked() {
        let mut w = World::new(SimConfig::default()).unwrap();
        let good = ThrusterCommand {
            utime: 0,
            robot_id: 1,
            thrust_n: [1.0; 4],
        };
        apply_thruster_command(&mut w, &good).unwrap();
        let nan = ThrusterCommand {
            thrust_n: [f64::NAN; 4],
            ..good.clone()
        };
        assert!(matches!(
            apply_thruster_command(&mut w, &nan),
            Err(Error::InvalidCommand(_))
        ));
        let unknown = ThrusterCommand {
            robot_id: 9,
            ..good.clone()
        };
        assert!(apply_thruster_command(&mut w, &unknown).is_err());
        let negative = ServoCommand {
            utime: 0,
            robot_id: -1,
            angle_rad: [0.0; 8],
        };
        assert!(apply_servo_command(&mut w, &negative).is_err());
    }
}
