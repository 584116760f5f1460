//! The sim side of `sim://link` (see [`crate::link`]): applies the actuator commands robots
//! send on `SHOAL_SIM_THRUST_<id>` / `SHOAL_SIM_SERVO_<id>` and produces each step's sensor
//! messages (`SHOAL_SIM_IMU_<id>`, `SHOAL_SIM_OBSTACLE_<id>`). Bus-agnostic: the caller moves
//! the bytes (`shoal sim`), so this is tested against a [`World`] directly.
//!
//! Per step the caller (1) feeds every command packet received since the last step to
//! [`LinkHost::on_command`], (2) calls [`LinkHost::enforce_timeouts`], (3) steps the world,
//! (4) publishes [`LinkHost::sensor_messages`] and then `SHOAL_CLOCK`.
//!
//! A robot whose commands stop (its process died) has its thrust zeroed after the command
//! timeout (sim time), like an onboard controller's watchdog.
//!
//! ```
//! use sim_backend::link_host::LinkHost;
//! use sim_backend::{SimConfig, World};
//! let mut w = World::new(SimConfig::default()).unwrap();
//! let mut host = LinkHost::new(vec![0, 1, 2], 500_000).unwrap();
//! host.on_command(&mut w, &lcm_types::channels::SIM_THRUST.name(1), b"garbage");
//! assert_eq!(host.stats().bad_packets, 1);
//! w.step();
//! let sensors = host.sensor_messages(&mut w);
//! assert!(sensors.iter().all(|(c, _)| c.starts_with("SHOAL_SIM_")));
//! ```

use bus::rejects::InputCounters;
use hal_lcm::{imu_to_msg, obstacle_to_msg};
use lcm_types::channels;
use lcm_types::shoal::{ServoCommand, ThrusterCommand};
use lcm_types::Message;

use crate::error::{Error, Result};

use crate::world::World;

/// Regex of the command channels the sim subscribes to (`SHOAL_SIM_THRUST_<id>` and
/// `SHOAL_SIM_SERVO_<id>`).
pub fn command_regex() -> String {
    format!(
        "({}|{})",
        channels::SIM_THRUST.pattern(),
        channels::SIM_SERVO.pattern()
    )
}

/// Counters of the sim side.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HostStats {
    /// Thruster and servo commands applied to the world.
    pub commands_applied: u64,
    /// Packets that did not decode, or on a channel that is not a command channel.
    pub bad_packets: u64,
    /// Decoded commands refused: unknown robot, id differing from the channel's, non-finite.
    pub rejected: u64,
    /// Commands older than one already applied (reordered on the bus).
    pub out_of_order: u64,
    /// Commands stamped more than a second ahead of the robot's command stream
    /// ([`bus::stamp::MessageClock`]): refused, so one forged packet cannot make every real
    /// command look old.
    pub ahead_of_clock: u64,
    /// Times a robot's thrust was zeroed because its commands stopped.
    pub timeouts: u64,
    /// IMU samples encoded for `SHOAL_SIM_IMU_<id>`.
    pub imu_samples_sent: u64,
    /// IMU reads that failed (a non-silent dropout): nothing is sent, the link goes stale.
    pub imu_errors: u64,
    /// Obstacle reports encoded for `SHOAL_SIM_OBSTACLE_<id>`.
    pub obstacle_reports_sent: u64,
}

#[derive(Debug, Clone)]
struct RobotLink {
    id: i32,
    /// The robot's command time: its largest accepted command stamp. The robot's clock may
    /// have another origin than the world's (a wall-clock driver), so commands are judged
    /// against their own stream, never against world time.
    clock: bus::stamp::MessageClock,
    last_thrust_utime: Option<i64>,
    last_servo_utime: Option<i64>,
    /// Sim time of the last command received.
    last_rx_utime: Option<i64>,
    timed_out: bool,
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct LinkHost {
    robots: Vec<RobotLink>,
    command_timeout_us: i64,
    stats: HostStats,
    /// What the intake refused (folded into [`HostStats`] by [`LinkHost::stats`]).
    input: InputCounters,
}

enum Kind {
    Thrust,
    Servo,
}

/// A decoded command.
enum Command {
    Thrust(ThrusterCommand),
    Servo(ServoCommand),
}

impl Command {
    fn utime(&self) -> i64 {
        match self {
            Command::Thrust(m) => m.utime,
            Command::Servo(m) => m.utime,
        }
    }
}

impl LinkHost {
    /// `ids[i]` is the robot id of world robot `i`; commands stopping for longer than
    /// `command_timeout_us` (sim time) zero that robot's thrust.
    pub fn new(ids: Vec<i32>, command_timeout_us: i64) -> Result<Self> {
        if command_timeout_us <= 0 {
            return Err(Error::Config("command timeout must be positive".into()));
        }
        Ok(Self {
            robots: ids
                .into_iter()
                .map(|id| RobotLink {
                    id,
                    clock: bus::stamp::MessageClock::new(
                        bus::stamp::DEFAULT_MAX_AHEAD_US,
                        bus::stamp::DEFAULT_RESYNC_AFTER,
                    ),
                    last_thrust_utime: None,
                    last_servo_utime: None,
                    last_rx_utime: None,
                    timed_out: false,
                })
                .collect(),
            command_timeout_us,
            stats: HostStats::default(),
            input: InputCounters::default(),
        })
    }

    /// The counters.
    pub fn stats(&self) -> HostStats {
        let i = &self.input;
        HostStats {
            bad_packets: i.decode_errors + i.unknown_channels,
            rejected: self.stats.rejected + i.id_mismatches + i.invalid_values,
            out_of_order: i.stale_messages,
            ahead_of_clock: i.bad_utimes,
            ..self.stats
        }
    }

    /// Ids of the robots that have sent at least one command (their link is up).
    pub fn linked_ids(&self) -> Vec<i32> {
        self.robots
            .iter()
            .filter(|r| r.last_rx_utime.is_some())
            .map(|r| r.id)
            .collect()
    }

    /// True once every robot has sent a command.
    pub fn all_linked(&self) -> bool {
        self.robots.iter().all(|r| r.last_rx_utime.is_some())
    }

    /// Applies one command packet (bad ones are counted and skipped). The packet goes
    /// through the bus intake ([`bus::rejects::InputCounters`]): it decodes as its channel's
    /// type and names the robot of its channel, its stamp passes the robot's command clock,
    /// and it is not older than the last command of its kind.
    pub fn on_command(&mut self, w: &mut World, channel: &str, data: &[u8]) {
        let id = channels::SIM_THRUST
            .robot_id(channel)
            .map(|id| (Kind::Thrust, id))
            .or_else(|| {
                channels::SIM_SERVO
                    .robot_id(channel)
                    .map(|id| (Kind::Servo, id))
            });
        let Some((kind, id)) = id else {
            let command_channel = [channels::SIM_THRUST.prefix(), channels::SIM_SERVO.prefix()]
                .iter()
                .any(|p| channel.starts_with(p));
            if command_channel {
                // A command channel with no robot id (`SHOAL_SIM_THRUST_x`): no such robot.
                self.stats.rejected += 1;
            } else {
                self.input.unknown_channels += 1;
            }
            return;
        };
        let Some(index) = self.robots.iter().position(|r| r.id == id) else {
            self.stats.rejected += 1;
            return;
        };
        let now = w.utime();
        let Some(r) = self.robots.get_mut(index) else {
            return;
        };
        let command = match kind {
            Kind::Thrust => self
                .input
                .decode_from(&channels::SIM_THRUST, id, channel, data)
                .map(Command::Thrust),
            Kind::Servo => self
                .input
                .decode_from(&channels::SIM_SERVO, id, channel, data)
                .map(Command::Servo),
        };
        let Some(command) = command else {
            return;
        };
        let utime = command.utime();
        if !self
            .input
            .accept_stamp(&mut r.clock, utime, "sim link host")
        {
            return;
        }
        let last = match command {
            Command::Thrust(_) => &mut r.last_thrust_utime,
            Command::Servo(_) => &mut r.last_servo_utime,
        };
        if last.is_some_and(|t| utime < t) {
            self.input.stale_messages += 1;
            return;
        }
        let applied = match &command {
            Command::Thrust(m) => w.set_thrust_command(index, m.thrust_n),
            Command::Servo(m) => w.set_servo_command(index, m.angle_rad),
        };
        if applied.is_err() {
            self.input.invalid_values += 1;
            tracing::debug!(robot = r.id, utime, "sim link: command refused");
            return;
        }
        *last = Some(utime);
        self.stats.commands_applied += 1;
        r.last_rx_utime = Some(now);
        if r.timed_out {
            r.timed_out = false;
            tracing::info!(robot = r.id, "sim link: commands back");
        }
    }

    /// Zeroes the thrust of robots whose commands stopped for longer than the timeout.
    pub fn enforce_timeouts(&mut self, w: &mut World) {
        let now = w.utime();
        for (i, r) in self.robots.iter_mut().enumerate() {
            let silent = r
                .last_rx_utime
                .is_some_and(|t| now - t > self.command_timeout_us);
            if silent && !r.timed_out {
                r.timed_out = true;
                self.stats.timeouts += 1;
                tracing::warn!(robot = r.id, now, "sim link: no commands, thrust zeroed");
                let _ = w.set_thrust_command(i, [0.0; hal::NUM_THRUSTERS]);
            }
        }
    }

    /// Each robot's sensor data due at the world's time, as (channel, bytes): its new IMU
    /// sample and the obstacle reports delivered by now. Publish before `SHOAL_CLOCK`.
    pub fn sensor_messages(&mut self, w: &mut World) -> Vec<(String, Vec<u8>)> {
        let now = w.utime();
        let mut out = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            match w.read_imu(i, now) {
                Ok(Some(reading)) => {
                    if let Ok(bytes) = imu_to_msg(r.id, &reading).encode() {
                        self.stats.imu_samples_sent += 1;
                        out.push((channels::SIM_IMU.name(r.id), bytes));
                    }
                }
                Ok(None) => {}
                Err(_) => self.stats.imu_errors += 1,
            }
            if let Ok(reports) = w.poll_obstacles(i, now) {
                for rep in reports {
                    if let Ok(bytes) = obstacle_to_msg(r.id, &rep).encode() {
                        self.stats.obstacle_reports_sent += 1;
                        out.push((channels::SIM_OBSTACLE.name(r.id), bytes));
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use lcm_types::channels;

    fn thrust_channel(id: i32) -> String {
        channels::SIM_THRUST.name(id)
    }

    fn servo_channel(id: i32) -> String {
        channels::SIM_SERVO.name(id)
    }

    fn thrust(id: i32, utime: i64, t: f64) -> Vec<u8> {
        ThrusterCommand {
            utime,
            robot_id: id,
            thrust_n: [t; 4],
        }
        .encode()
        .unwrap()
    }

    #[test]
    fn commands_are_applied_and_bad_ones_counted() {
        let mut w = World::new(SimConfig::default()).unwrap();
        let mut h = LinkHost::new(vec![0, 1, 2], 500_000).unwrap();
        h.on_command(&mut w, &thrust_channel(1), &thrust(1, 10, 1.0));
        assert_eq!(w.robot(1).unwrap().actuators.thrust_command_n, [1.0; 4]);
        assert_eq!(h.linked_ids(), vec![1]);
        // One command stamped far in the future is refused and does not make the real ones
        // look old.
        h.on_command(&mut w, &thrust_channel(1), &thrust(1, 1 << 62, 3.0));
        assert_eq!(h.stats().ahead_of_clock, 1);
        assert!(!h.all_linked());
        // id differs from the channel's, unknown robot, NaN, garbage, older than applied.
        h.on_command(&mut w, &thrust_channel(1), &thrust(2, 20, 2.0));
        h.on_command(&mut w, &thrust_channel(7), &thrust(7, 20, 2.0));
        h.on_command(&mut w, &thrust_channel(1), &thrust(1, 20, f64::NAN));
        h.on_command(&mut w, &servo_channel(1), &[1, 2, 3]);
        h.on_command(
            &mut w,
            &format!("{}x", channels::SIM_THRUST.prefix()),
            &thrust(1, 20, 2.0),
        );
        h.on_command(&mut w, &thrust_channel(1), &thrust(1, 5, 3.0));
        let s = h.stats();
        assert_eq!(
            (
                s.commands_applied,
                s.rejected,
                s.bad_packets,
                s.out_of_order
            ),
            (1, 4, 1, 1)
        );
        assert_eq!(w.robot(1).unwrap().actuators.thrust_command_n, [1.0; 4]);
        let servo = ServoCommand {
            utime: 30,
            robot_id: 0,
            angle_rad: [0.1; 8],
        };
        h.on_command(&mut w, &servo_channel(0), &servo.encode().unwrap());
        assert_eq!(w.robot(0).unwrap().actuators.servo_command_rad, [0.1; 8]);
    }

    #[test]
    fn silent_robot_gets_zero_thrust_after_the_timeout() {
        let mut w = World::new(SimConfig::default()).unwrap();
        let mut h = LinkHost::new(vec![0, 1, 2], 50_000).unwrap();
        h.on_command(&mut w, &thrust_channel(0), &thrust(0, 0, 1.0));
        for _ in 0..5 {
            h.enforce_timeouts(&mut w);
            w.step();
        }
        assert_eq!(w.robot(0).unwrap().actuators.thrust_command_n, [1.0; 4]);
        for _ in 0..2 {
            h.enforce_timeouts(&mut w);
            w.step();
        }
        assert_eq!(w.robot(0).unwrap().actuators.thrust_command_n, [0.0; 4]);
        assert_eq!(h.stats().timeouts, 1);
    }

    #[test]
    fn sensor_messages_are_the_worlds_readings() {
        let cfg = SimConfig::default();
        let mut a = World::new(cfg.clone()).unwrap();
        let mut b = World::new(cfg).unwrap();
        let mut h = LinkHost::new(vec![0, 1, 2], 500_000).unwrap();
        let mut samples = 0;
        for _ in 0..10 {
            a.step();
            b.step();
            let msgs = h.sensor_messages(&mut a);
            let direct = b.read_imu(0, b.utime()).unwrap();
            let sent = msgs.iter().find(|(c, _)| *c == channels::SIM_IMU.name(0));
            assert_eq!(direct.is_some(), sent.is_some());
            if let (Some(r), Some((_, bytes))) = (direct, sent) {
                let m = lcm_types::shoal::ImuSample::decode(bytes).unwrap();
                assert_eq!(hal_lcm::imu_from_msg(&m).unwrap(), r);
                samples += 1;
            }
        }
        assert!(samples >= 4, "{samples}");
    }
}
