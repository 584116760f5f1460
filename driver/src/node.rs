//! The driver as a [`bus::node::Node`].
//!
//! [`DriverNode`] subscribes to `SHOAL_SETPOINT_<id>`, `SHOAL_FORMATION`, the teammates'
//! `SHOAL_POSE_<id>` and the fused `SHOAL_OBSTACLES` (for the safety layer), and — with
//! [`TimeSource::BusClock`] — to `SHOAL_CLOCK`, stepping the driver at every clock message
//! (lockstep and simulated runs). With [`TimeSource::External`] the owner calls
//! [`DriverNode::step`] with its own (injected) clock, e.g. the wall clock of `shoal robot`.

use crate::{Outgoing, RobotDriver};
use bus::node::{Node, Outbox};
use bus::source::SourceLatch;
use bus::stamp::{Stamp, TickGuard};
use hal::backend::Backend;
use lcm_types::channels;
use lcm_types::shoal::FormationState;

/// Where the driver's time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// Step at every `SHOAL_CLOCK` message, at its `utime`.
    BusClock,
    /// The owner calls [`DriverNode::step`].
    External,
}

/// A [`RobotDriver`] on the bus.
pub struct DriverNode<B: Backend> {
    driver: RobotDriver<B>,
    name: String,
    time: TimeSource,
    setpoint_channel: String,
    /// utime of the latest formation state taken.
    formation_utime: Option<i64>,
    /// Judges `SHOAL_CLOCK` ticks.
    clock: TickGuard,
    /// The formation node followed.
    formation_source: SourceLatch,
}

/// The largest step between two `SHOAL_CLOCK` ticks the driver follows, µs. The simulator
/// ticks every few milliseconds; a second is far beyond any real tick and far below an
/// attack that would matter.
pub const MAX_CLOCK_STEP_US: i64 = bus::stamp::DEFAULT_MAX_AHEAD_US;

impl<B: Backend> DriverNode<B> {
    /// Wraps `driver` as the node `robot-<id>`, stepped at `SHOAL_CLOCK` ticks or by the
    /// owner, as `time` says.
    pub fn new(driver: RobotDriver<B>, time: TimeSource) -> Self {
        let id = driver.robot_id();
        Self {
            name: format!("robot-{id}"),
            setpoint_channel: channels::SETPOINT.name(id),
            driver,
            time,
            formation_utime: None,
            clock: TickGuard::new(MAX_CLOCK_STEP_US, bus::stamp::DEFAULT_RESYNC_AFTER),
            formation_source: SourceLatch::default(),
        }
    }

    /// The driver inside (its counters, status and backend).
    pub fn driver(&self) -> &RobotDriver<B> {
        &self.driver
    }
    /// The driver inside, mutably (e.g. to hand it a setpoint directly in tests).
    pub fn driver_mut(&mut self) -> &mut RobotDriver<B> {
        &mut self.driver
    }
    /// Ends the node and gives back its driver.
    pub fn into_driver(self) -> RobotDriver<B> {
        self.driver
    }

    /// Steps the driver at `now_utime` and queues its publications.
    pub fn step(&mut self, now_utime: i64, out: &mut Outbox) {
        let msgs = self.driver.step(now_utime);
        publish_all(self.driver.robot_id(), &msgs, out);
    }
}

impl<B: Backend> DriverNode<B> {
    /// A `SHOAL_CLOCK` tick: stepped only if it is a plausible next tick ([`TickGuard`]). A
    /// jump is counted and ignored; a persistent, self-consistent disagreement is adopted,
    /// counted in `clock_resyncs` and logged as an error (a backwards one still leaves the
    /// driver refusing to step, counted in `clock_backwards`: restart a robot with its
    /// simulator).
    fn on_clock_tick(&mut self, utime: i64, out: &mut Outbox) {
        let c = &mut self.driver.counters.clock_in;
        match self.clock.observe(utime) {
            Stamp::Accepted => self.step(utime, out),
            Stamp::Resynced => {
                c.clock_resyncs += 1;
                tracing::error!(
                    robot = self.driver.robot_id(),
                    utime,
                    // channel-literal: log prose
                    "SHOAL_CLOCK disagrees persistently with this driver's time: following it"
                );
                self.step(utime, out);
            }
            Stamp::Backwards => c.stale_messages += 1,
            Stamp::AheadOfClock | Stamp::Negative => c.bad_utimes += 1,
        }
    }

    /// Takes the robot's role from a formation state unless it is invalid or out of order.
    fn handle_formation(&mut self, f: &FormationState) {
        let finite = f.virtual_leader_in_world_m.iter().all(|v| v.is_finite());
        let now = self.driver.now_utime();
        let within_clock = self.driver.stamp_within_clock(f.utime);
        let c = &mut self.driver.counters.formation_in;
        if !finite || f.ranks.len() != f.fault_flags.len() {
            c.invalid_values += 1;
            return;
        }
        if !within_clock {
            c.bad_utimes += 1;
            return;
        }
        let followed = self.formation_source.followed();
        if !c.accept_source(
            &mut self.formation_source,
            f.source_id,
            now,
            channels::FORMATION.name(),
        ) {
            return;
        }
        if followed.is_some_and(|s| s != f.source_id) {
            // Another formation node took over: its states are ordered afresh.
            self.formation_utime = None;
        }
        if self.formation_utime.is_some_and(|t| f.utime < t) {
            c.stale_messages += 1;
        } else {
            self.formation_utime = Some(f.utime);
            self.driver.handle_formation(f);
        }
    }
}

/// A regular expression (no look-around: liblcm's and the lockstep runner's engines both
/// take it) matching every decimal id but `id`: the teammates' channels without this
/// robot's own.
///
/// ```
/// use driver::node::other_ids_pattern;
/// assert_eq!(other_ids_pattern(5), "([0-9]{2,}|[0-46-9])");
/// ```
pub fn other_ids_pattern(id: i32) -> String {
    let digits: Vec<u32> = id
        .to_string()
        .chars()
        .filter_map(|c| c.to_digit(10))
        .collect();
    let k = digits.len();
    let mut alternatives = Vec::new();
    if k > 1 {
        alternatives.push(format!("[0-9]{{1,{}}}", k - 1));
    }
    alternatives.push(format!("[0-9]{{{},}}", k + 1));
    for (i, &d) in digits.iter().enumerate() {
        let prefix: String = digits[..i].iter().map(|x| x.to_string()).collect();
        let others: String = (0..10u32)
            .filter(|x| *x != d)
            .map(|x| x.to_string())
            .collect::<String>();
        let class = compress_class(&others);
        let rest = k - i - 1;
        let tail = if rest == 0 {
            String::new()
        } else {
            format!("[0-9]{{{rest}}}")
        };
        alternatives.push(format!("{prefix}[{class}]{tail}"));
    }
    format!("({})", alternatives.join("|"))
}

/// `"012346789"` -> `"0-46-9"`: runs of consecutive digits as ranges.
fn compress_class(digits: &str) -> String {
    let v: Vec<u32> = digits.chars().filter_map(|c| c.to_digit(10)).collect();
    let mut out = String::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        if j > i {
            out += &format!("{}-{}", v[i], v[j]);
        } else {
            out += &v[i].to_string();
        }
        i = j + 1;
    }
    out
}

/// Queues `msgs` of robot `robot_id` into `out` on their channels.
pub fn publish_all(robot_id: i32, msgs: &[Outgoing], out: &mut Outbox) {
    for m in msgs {
        let channel = m.channel(robot_id);
        match m {
            Outgoing::Imu(x) => out.publish(&channel, x),
            Outgoing::Pose(x) => out.publish(&channel, x),
            Outgoing::Obstacle(x) => out.publish(&channel, x),
            Outgoing::Status(x) => out.publish(&channel, x),
            Outgoing::Thrust(x) => out.publish(&channel, x),
            Outgoing::Servo(x) => out.publish(&channel, x),
        };
    }
}

impl<B: Backend> Node for DriverNode<B> {
    fn name(&self) -> &str {
        &self.name
    }

    /// The counters of `robot_status_t` as of the driver's last step.
    fn named_counters(&self) -> Vec<(String, u64)> {
        let s = self.driver.status(self.driver.now_utime().unwrap_or(0));
        s.counter_names
            .into_iter()
            .zip(s.counter_values)
            .map(|(k, v)| (k, u64::try_from(v).unwrap_or(0)))
            .collect()
    }

    fn subscriptions(&self) -> Vec<String> {
        let mut subs = vec![
            self.setpoint_channel.clone(),
            channels::FORMATION.name().to_string(),
            channels::OBSTACLES.name().to_string(),
            format!(
                "{}{}",
                channels::POSE.prefix(),
                other_ids_pattern(self.driver.robot_id())
            ),
        ];
        if self.time == TimeSource::BusClock {
            subs.push(channels::CLOCK.name().to_string());
        }
        subs
    }

    /// The bus's drops on this driver's subscription appear in its status (`bus_auth_rejected`:
    /// unsigned, badly signed or replayed packets with a key; `bus_queue_dropped`).
    fn on_bus_stats(&mut self, stats: &bus::SubscriptionStats) {
        let c = &mut self.driver.counters;
        c.bus_auth_rejected = stats.auth_rejected;
        c.bus_queue_dropped = stats.dropped;
    }

    fn on_message(&mut self, channel: &str, data: &[u8], out: &mut Outbox) {
        let c = &mut self.driver.counters;
        if channel == self.setpoint_channel {
            self.driver.handle_setpoint_bytes(data);
        } else if channels::FORMATION.is(channel) {
            if let Some(f) = c.formation_in.decode_on(&channels::FORMATION, data) {
                self.handle_formation(&f);
            }
        } else if channels::OBSTACLES.is(channel) {
            if let Some(l) = c.obstacle_list_in.decode_on(&channels::OBSTACLES, data) {
                self.driver.handle_obstacles(&l);
            }
        } else if channel.starts_with(channels::POSE.prefix()) {
            // A pose whose id disagrees with its channel is not trusted.
            if let Some(p) = c.pose_in.decode_robot(&channels::POSE, channel, data) {
                self.driver.handle_pose(&p);
            }
        } else if channels::CLOCK.is(channel) && self.time == TimeSource::BusClock {
            if let Some(t) = c.clock_in.decode_on(&channels::CLOCK, data) {
                self.on_clock_tick(t.utime, out);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::other_ids_pattern;

    #[test]
    fn the_teammate_pattern_matches_every_id_but_its_own() {
        for id in [0, 1, 5, 9, 10, 12, 99, 100, 120, 4095] {
            let re = regex::Regex::new(&format!("^{}$", other_ids_pattern(id))).unwrap();
            for other in 0..2000 {
                assert_eq!(
                    re.is_match(&other.to_string()),
                    other != id,
                    "{id} vs {other}"
                );
            }
            assert!(re.is_match("123456"));
            assert!(!re.is_match(""));
        }
    }
}
