//! The simulated world: N robots, obstacles, walls, water; stepped in lockstep.
//!
//! [`World::step`] advances every robot by one fixed step `dt` in index order, then detects
//! and resolves contacts, then lets the sensors sample. Nothing in here reads the wall clock
//! or iterates a hash map: the same config (including the seed) gives the same trajectory,
//! bit for bit. Commands set between two steps act from the next step on (zero-order hold).

use crate::actuators::ActuatorModel;
use crate::collision::{
    new_contacts, resolve_pair, resolve_static, robot_obstacle, robot_robot, robot_walls,
    CollisionEvent, CollisionKind, Contact, ContactKey,
};
use crate::config::SimConfig;
use crate::current::{update_interval_steps, CurrentField};
use crate::dynamics::{Dynamics, RigidState};
use crate::error::{Error, Result};
use crate::faults::{FaultKind, FaultSchedule};
use crate::obstacle::{Obstacle, ObstacleConfig};
use crate::robot::RobotSim;
use crate::sensing::SensingStats;
use hal::{ImuReading, ObstacleReading, ThrusterMeasurement, NUM_SERVOS, NUM_THRUSTERS};
use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

/// Collision events kept until drained; beyond this they are counted and dropped.
const MAX_PENDING_EVENTS: usize = 4096;

/// Ground truth of one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotTruth {
    /// Robot id (= index).
    pub id: usize,
    /// True position, velocity (world frame), heading and yaw rate: no sensor noise or drift.
    pub state: RigidState,
    /// True while the propulsion-stop fault is active.
    pub propulsion_failed: bool,
}

/// Ground truth of the whole world at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthSnapshot {
    /// Sim time of the snapshot, µs.
    pub utime: i64,
    /// Every robot, in index order.
    pub robots: Vec<RobotTruth>,
    /// Obstacles present now (reported or not).
    pub obstacles: Vec<Obstacle>,
    /// Large-scale current at the origin (x, y), m/s.
    pub current_at_origin_m_s: Vector2<f64>,
}

/// The world.
#[derive(Debug, Clone)]
pub struct World {
    cfg: SimConfig,
    utime: i64,
    step: u64,
    dt_s: f64,
    water_interval_steps: u64,
    dynamics: Dynamics,
    actuator_model: ActuatorModel,
    field: CurrentField,
    obstacles: Vec<Obstacle>,
    robots: Vec<RobotSim>,
    schedule: FaultSchedule,
    contacts: Vec<Contact>,
    previous_contacts: Vec<ContactKey>,
    events: Vec<CollisionEvent>,
    collision_count: u64,
    dropped_events: u64,
}

impl World {
    /// Validates `cfg` and builds the world at sim time 0.
    pub fn new(cfg: SimConfig) -> Result<Self> {
        cfg.validate()?;
        let dt_s = cfg.dt_s();
        let robots = cfg
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| RobotSim::new(&cfg, i as u32, r, 0))
            .collect();
        let mut obstacles: Vec<Obstacle> =
            cfg.obstacles.iter().map(Obstacle::from_config).collect();
        obstacles.sort_by_key(|o| o.id);
        let mut world = Self {
            dynamics: Dynamics::new(&cfg.params),
            actuator_model: ActuatorModel::new(&cfg.params, &cfg.geometry, dt_s),
            field: CurrentField::new(&cfg.current, cfg.seed),
            schedule: FaultSchedule::new(&cfg.faults),
            utime: 0,
            step: 0,
            dt_s,
            water_interval_steps: update_interval_steps(&cfg.current, cfg.dt_us),
            obstacles,
            robots,
            contacts: Vec::new(),
            previous_contacts: Vec::new(),
            events: Vec::new(),
            collision_count: 0,
            dropped_events: 0,
            cfg,
        };
        world.apply_due_faults();
        world.update_sensors();
        Ok(world)
    }

    /// The config the world was built from.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Sim time, µs.
    pub fn utime(&self) -> i64 {
        self.utime
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Step length, µs.
    pub fn dt_us(&self) -> i64 {
        self.cfg.dt_us
    }

    /// Scenario seed.
    pub fn seed(&self) -> u64 {
        self.cfg.seed
    }

    /// Number of robots.
    pub fn num_robots(&self) -> usize {
        self.robots.len()
    }

    /// Robot `i`.
    pub fn robot(&self, i: usize) -> Result<&RobotSim> {
        self.robots.get(i).ok_or(Error::NoSuchRobot(i))
    }

    fn robot_mut(&mut self, i: usize) -> Result<&mut RobotSim> {
        self.robots.get_mut(i).ok_or(Error::NoSuchRobot(i))
    }

    /// All obstacles, present or not, by id.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Adds an obstacle at run time (e.g. from a scenario script).
    pub fn add_obstacle(&mut self, c: &ObstacleConfig) -> Result<()> {
        c.validate()?;
        if self.obstacles.iter().any(|o| o.id == c.id) {
            return Err(Error::Config(format!("obstacle id {} exists", c.id)));
        }
        self.obstacles.push(Obstacle::from_config(c));
        self.obstacles.sort_by_key(|o| o.id);
        Ok(())
    }

    /// Starts or ends a fault now.
    pub fn set_fault(&mut self, robot: usize, fault: FaultKind, active: bool) -> Result<()> {
        if let FaultKind::ThrusterFailure { thruster } = fault {
            if thruster >= NUM_THRUSTERS {
                return Err(Error::Config(format!(
                    "thruster {thruster} >= {NUM_THRUSTERS}"
                )));
            }
        }
        let r = self.robot_mut(robot)?;
        r.faults.set(fault, active);
        if active {
            match fault {
                FaultKind::ImuDropout { .. } => r.imu.clear(),
                FaultKind::ObstacleFeedSilent => r.sensor.clear(),
                _ => {}
            }
        }
        Ok(())
    }

    fn apply_due_faults(&mut self) {
        let due: Vec<_> = self.schedule.due(self.utime).to_vec();
        for e in due {
            // Specs were validated against the robot count.
            if let Err(err) = self.set_fault(e.robot, e.fault, e.active) {
                tracing::warn!("scheduled fault not applied: {err}");
            }
        }
    }

    /// Advances the world by one step.
    pub fn step(&mut self) {
        let t_s = self.utime as f64 * 1e-6;
        let dt = self.dt_s;
        let field = &self.field;
        let dynamics = &self.dynamics;
        let model = &self.actuator_model;
        let refresh_water = self.step % self.water_interval_steps == 0;
        for r in &mut self.robots {
            r.actuators.step(model, &r.faults.producing());
            let wrench = r.actuators.wrench(model);
            if refresh_water {
                let p = &r.state.position_in_world_m;
                let large = field.velocity_m_s(&Vector2::new(p.x, p.y), t_s);
                r.water_velocity_in_world_m_s =
                    Vector3::new(large.x, large.y, 0.0) + r.turbulence.step();
            }
            let water = r.water_velocity_in_world_m_s;
            let next = dynamics.step_rk4(&r.state, &wrench, &water, dt);
            r.accel_in_world_m_s2 =
                (next.velocity_in_world_m_s - r.state.velocity_in_world_m_s) / dt;
            r.state = next;
        }
        self.utime += self.cfg.dt_us;
        self.step += 1;
        self.collide();
        self.enforce_bounds();
        self.apply_due_faults();
        self.update_sensors();
    }

    /// Steps until `utime() >= target_utime`; returns the number of steps taken.
    pub fn run_until(&mut self, target_utime: i64) -> u64 {
        let mut n = 0;
        while self.utime < target_utime {
            self.step();
            n += 1;
        }
        n
    }

    fn collide(&mut self) {
        let radius = self.cfg.params.radius_m;
        let floor = self.cfg.water_depth_m.map(|d| -d);
        let utime = self.utime;
        self.contacts.clear();
        for (i, r) in self.robots.iter().enumerate() {
            let p = &r.state.position_in_world_m;
            for o in &self.obstacles {
                if !o.present_at(utime) {
                    continue;
                }
                if let Some((depth, normal, point)) =
                    robot_obstacle(p, radius, &o.center_in_world_m, o.radius_m)
                {
                    self.contacts.push(Contact {
                        key: ContactKey {
                            robot: i,
                            kind: CollisionKind::Obstacle,
                            other: i64::from(o.id),
                        },
                        depth_m: depth,
                        normal,
                        point_in_world_m: point,
                    });
                }
            }
            robot_walls(i, p, radius, &self.cfg.bounds, floor, &mut self.contacts);
        }
        let n = self.robots.len();
        for i in 0..n {
            for j in (i + 1)..n {
                let (a, b) = (&self.robots[i].state, &self.robots[j].state);
                if let Some((depth, normal)) =
                    robot_robot(&a.position_in_world_m, &b.position_in_world_m, radius)
                {
                    let point = a.position_in_world_m.xy() + normal.xy() * radius;
                    self.contacts.push(Contact {
                        key: ContactKey {
                            robot: i,
                            kind: CollisionKind::Robot,
                            other: j as i64,
                        },
                        depth_m: depth,
                        normal,
                        point_in_world_m: point,
                    });
                }
            }
        }
        if self.contacts.is_empty() && self.previous_contacts.is_empty() {
            return;
        }
        self.contacts.sort_unstable_by_key(|c| c.key);
        for c in new_contacts(&self.previous_contacts, &self.contacts) {
            self.collision_count += 1;
            if self.events.len() >= MAX_PENDING_EVENTS {
                self.dropped_events += 1;
                continue;
            }
            let other_id = match c.key.kind {
                CollisionKind::Wall => -1,
                _ => i32::try_from(c.key.other).unwrap_or(-1),
            };
            self.events.push(CollisionEvent {
                utime,
                robot: c.key.robot,
                kind: c.key.kind,
                other_id,
                depth_m: c.depth_m,
                position_in_world_m: c.point_in_world_m,
            });
        }
        self.previous_contacts.clear();
        self.previous_contacts
            .extend(self.contacts.iter().map(|c| c.key));
        if !self.cfg.collision_response {
            return;
        }
        for c in &self.contacts {
            match c.key.kind {
                CollisionKind::Robot => {
                    let j = c.key.other as usize;
                    let i = c.key.robot;
                    if let Some((left, right)) = split_pair(&mut self.robots, i, j) {
                        let (sa, sb) = (&mut left.state, &mut right.state);
                        resolve_pair(
                            &mut sa.position_in_world_m,
                            &mut sa.velocity_in_world_m_s,
                            &mut sb.position_in_world_m,
                            &mut sb.velocity_in_world_m_s,
                            c.depth_m,
                            &c.normal,
                        );
                    }
                }
                _ => {
                    if let Some(r) = self.robots.get_mut(c.key.robot) {
                        let s = &mut r.state;
                        resolve_static(&mut s.position_in_world_m, &mut s.velocity_in_world_m_s, c);
                    }
                }
            }
        }
    }

    /// Final projection into the water volume: walls, floor and the surface (the sphere's
    /// centre does not rise above z = 0) are hard limits, even after robots pushed each
    /// other. Velocity out of the volume is removed.
    fn enforce_bounds(&mut self) {
        let r = self.cfg.params.radius_m;
        let floor = self.cfg.water_depth_m.map(|d| -d + r);
        let tank = match &self.cfg.bounds {
            crate::collision::Bounds::Tank {
                min_in_world_m,
                max_in_world_m,
            } => Some((*min_in_world_m, *max_in_world_m)),
            crate::collision::Bounds::OpenWater => None,
        };
        for robot in &mut self.robots {
            let p = &mut robot.state.position_in_world_m;
            let v = &mut robot.state.velocity_in_world_m_s;
            if p.z > 0.0 {
                p.z = 0.0;
                v.z = v.z.min(0.0);
            }
            if let Some(f) = floor {
                if p.z < f {
                    p.z = f;
                    v.z = v.z.max(0.0);
                }
            }
            if let Some((min, max)) = tank {
                for axis in 0..2 {
                    let (lo, hi) = (min[axis] + r, max[axis] - r);
                    if p[axis] < lo {
                        p[axis] = lo;
                        v[axis] = v[axis].max(0.0);
                    } else if p[axis] > hi {
                        p[axis] = hi;
                        v[axis] = v[axis].min(0.0);
                    }
                }
            }
        }
    }

    fn update_sensors(&mut self) {
        let utime = self.utime;
        for r in &mut self.robots {
            let store = !r.faults.imu_dropout;
            r.imu.update(utime, &r.state, &r.accel_in_world_m_s2, store);
            let p = &r.state.position_in_world_m;
            r.sensor.update(
                utime,
                &Vector2::new(p.x, p.y),
                &self.obstacles,
                r.faults.obstacle_feed_silent,
            );
        }
    }

    /// Takes the collision events reported since the last call, in detection order.
    pub fn drain_collisions(&mut self) -> Vec<CollisionEvent> {
        std::mem::take(&mut self.events)
    }

    /// Collisions since the start (including dropped events).
    pub fn collision_count(&self) -> u64 {
        self.collision_count
    }

    /// Events lost because nobody drained them.
    pub fn dropped_collision_events(&self) -> u64 {
        self.dropped_events
    }

    /// The ground truth now.
    pub fn truth(&self) -> TruthSnapshot {
        let t_s = self.utime as f64 * 1e-6;
        TruthSnapshot {
            utime: self.utime,
            robots: self
                .robots
                .iter()
                .enumerate()
                .map(|(id, r)| RobotTruth {
                    id,
                    state: r.state,
                    propulsion_failed: r.faults.propulsion_stopped,
                })
                .collect(),
            obstacles: self
                .obstacles
                .iter()
                .filter(|o| o.present_at(self.utime))
                .cloned()
                .collect(),
            current_at_origin_m_s: self.field.velocity_m_s(&Vector2::zeros(), t_s),
        }
    }

    /// Sets robot `i`'s thrust command, N. Non-finite values reject the whole command
    /// (the previous one stays); values beyond the physical limit saturate.
    pub fn set_thrust_command(&mut self, i: usize, thrust_n: [f64; NUM_THRUSTERS]) -> Result<()> {
        let model = &self.actuator_model;
        let r = self.robots.get_mut(i).ok_or(Error::NoSuchRobot(i))?;
        if let Some(bad) = thrust_n.iter().find(|t| !t.is_finite()) {
            r.commands.rejected += 1;
            return Err(Error::InvalidCommand(format!("thrust {bad} for robot {i}")));
        }
        let mut saturated = false;
        for (slot, t) in r.actuators.thrust_command_n.iter_mut().zip(thrust_n) {
            let s = model.saturate_thrust(t);
            saturated |= s != t;
            *slot = s;
        }
        r.commands.accepted += 1;
        r.commands.saturated += u64::from(saturated);
        Ok(())
    }

    /// Sets robot `i`'s servo command, rad. Non-finite values reject the whole command;
    /// angles beyond the mechanical limits are clamped.
    pub fn set_servo_command(&mut self, i: usize, angle_rad: [f64; NUM_SERVOS]) -> Result<()> {
        let model = &self.actuator_model;
        let r = self.robots.get_mut(i).ok_or(Error::NoSuchRobot(i))?;
        if let Some(bad) = angle_rad.iter().find(|a| !a.is_finite()) {
            r.commands.rejected += 1;
            return Err(Error::InvalidCommand(format!(
                "servo angle {bad} for robot {i}"
            )));
        }
        let mut saturated = false;
        for (k, (slot, a)) in r
            .actuators
            .servo_command_rad
            .iter_mut()
            .zip(angle_rad)
            .enumerate()
        {
            let c = model.clamp_servo(k, a);
            saturated |= c != a;
            *slot = c;
        }
        r.commands.accepted += 1;
        r.commands.saturated += u64::from(saturated);
        Ok(())
    }

    /// Robot `i`'s newest unread IMU sample at or before `now_utime`.
    /// An error while the IMU is dropped out (`Ok(None)` for a silent dropout).
    pub fn read_imu(&mut self, i: usize, now_utime: i64) -> Result<Option<ImuReading>> {
        let r = self.robot_mut(i)?;
        if r.faults.imu_dropout {
            if r.faults.imu_dropout_silent {
                return Ok(None);
            }
            return Err(Error::ImuDropout(i));
        }
        Ok(r.imu.read(now_utime))
    }

    /// Robot `i`'s obstacle reports delivered by `now_utime`.
    pub fn poll_obstacles(&mut self, i: usize, now_utime: i64) -> Result<Vec<ObstacleReading>> {
        let r = self.robot_mut(i)?;
        if r.faults.obstacle_feed_silent {
            return Ok(Vec::new());
        }
        Ok(r.sensor.poll(now_utime))
    }

    /// Robot `i`'s pressure depth, m (positive down), with noise.
    pub fn read_depth_m(&mut self, i: usize) -> Result<f64> {
        let std = self.cfg.depth_sensor.noise_std_m;
        let r = self.robot_mut(i)?;
        let noise = if std > 0.0 {
            std * r.depth_rng.sample::<f64, _>(StandardNormal)
        } else {
            0.0
        };
        Ok((-r.state.position_in_world_m.z + noise).max(0.0))
    }

    /// What robot `i`'s thruster controllers report.
    pub fn thruster_feedback(&self, i: usize) -> Result<ThrusterMeasurement> {
        let r = self.robot(i)?;
        Ok(self
            .actuator_model
            .measurement(&r.actuators, &r.faults.thruster_failed, self.utime))
    }

    /// Counters of robot `i`'s obstacle sensor.
    pub fn sensing_stats(&self, i: usize) -> Result<SensingStats> {
        Ok(self.robot(i)?.sensor.stats())
    }
}

/// Two distinct mutable robots, `i < j`.
fn split_pair(
    robots: &mut [RobotSim],
    i: usize,
    j: usize,
) -> Option<(&mut RobotSim, &mut RobotSim)> {
    if i >= j || j >= robots.len() {
        return None;
    }
    let (left, right) = robots.split_at_mut(j);
    Some((left.get_mut(i)?, right.get_mut(0)?))
}
