//! Back-pressure for `shoal sim`: the clock waits for a module that falls behind.
//!
//! Every module stamps its periodic outputs with the sim time it has seen: the robots'
//! `SHOAL_POSE_<id>` (20 Hz), the planner's and the formation's `SHOAL_SETPOINT_<id>` (10 Hz)
//! and the formation's `SHOAL_FORMATION` (10 Hz). On a busy machine a starved process falls
//! behind the sim: its outputs arrive stamped further and further in the past, the drivers'
//! setpoint timeouts (0.3 s of sim time) fire, the formation loses heartbeats and takes healthy
//! robots out. That is what made `tests/tests/mission_multiprocess.rs` fail on a loaded CI
//! machine: the outcome depended on how much CPU each process got.
//!
//! So `shoal sim` does not step while one of these channels (for the scenario's robots) is more
//! than [`MAX_LAG_US`] of sim time behind the clock, and `--speed` is an upper bound. The
//! wait is bounded, so no module and no packet can freeze the run:
//! - a channel is waited for only while it is *live*: its stamp advanced within
//!   [`ALIVE`] of wall time (a module that died, or stopped publishing a channel, is not);
//! - one wait lasts at most [`MAX_WAIT`]; a channel that has not caught up by then is not
//!   waited for again until it has (a stream forged to lag holds the run once, for at most
//!   that long; on a keyed bus forged packets are dropped before they get here).
//!
//! What it did is counted ([`LagStats`], in `--stats-out`).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use lcm_types::channels;
use lcm_types::shoal::{FormationState, Pose, Setpoint};
use lcm_types::Message;

/// A module whose latest output is further behind the sim's clock than this holds it, µs:
/// below the drivers' 0.3 s setpoint timeout, above the 0.1 s period of the slowest output.
pub const MAX_LAG_US: i64 = 200_000;
/// A channel whose stamp has not advanced for this long (wall time) is not waited for.
pub const ALIVE: Duration = Duration::from_secs(1);
/// The longest one wait for a channel lasts (wall time).
pub const MAX_WAIT: Duration = Duration::from_secs(2);

/// What the back-pressure did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LagStats {
    /// Steps that waited for a module.
    pub held_steps: u64,
    /// Wall time spent waiting, s.
    pub held_wall_s: f64,
    /// Waits that ended with the channel still behind ([`MAX_WAIT`]).
    pub gave_up: u64,
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    utime: i64,
    advanced: Instant,
    /// Given up on: not waited for until it is within the lag again.
    ignored: bool,
}

/// The latest stamp of each module output (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct ModuleLag {
    tracked: Vec<String>,
    streams: BTreeMap<String, Stream>,
    stats: LagStats,
}

impl ModuleLag {
    /// Watches the outputs of the modules of a team of robots `ids`.
    pub fn new(ids: &[i32]) -> Self {
        let mut tracked = vec![channels::FORMATION.name().to_string()];
        for id in ids {
            tracked.push(channels::POSE.name(*id));
            tracked.push(channels::SETPOINT.name(*id));
        }
        Self {
            tracked,
            ..Self::default()
        }
    }

    /// One message heard on the bus at wall time `now`.
    pub fn observe(&mut self, channel: &str, data: &[u8], now: Instant) {
        if !self.tracked.iter().any(|c| c == channel) {
            return;
        }
        let utime = if channels::FORMATION.is(channel) {
            FormationState::decode(data).map(|m| m.utime)
        } else if channel.starts_with(channels::POSE.prefix()) {
            Pose::decode(data).map(|m| m.utime)
        } else {
            Setpoint::decode(data).map(|m| m.utime)
        };
        let Ok(utime) = utime else {
            return;
        };
        match self.streams.get_mut(channel) {
            Some(s) if utime <= s.utime => {}
            Some(s) => {
                s.utime = utime;
                s.advanced = now;
            }
            None => {
                self.streams.insert(
                    channel.to_string(),
                    Stream {
                        utime,
                        advanced: now,
                        ignored: false,
                    },
                );
            }
        }
    }

    /// The first live channel more than [`MAX_LAG_US`] behind `sim_utime`, if any. A channel
    /// given up on is waited for again once it has caught up.
    pub fn lagging(&mut self, sim_utime: i64, now: Instant) -> Option<String> {
        let mut first = None;
        for (channel, s) in &mut self.streams {
            let behind = sim_utime.saturating_sub(s.utime) > MAX_LAG_US;
            if !behind {
                s.ignored = false;
                continue;
            }
            let live = now.saturating_duration_since(s.advanced) < ALIVE;
            if live && !s.ignored && first.is_none() {
                first = Some(channel.clone());
            }
        }
        first
    }

    /// A wait for `channel` that lasted `waited` ended; `caught_up` whether it did.
    pub fn waited(&mut self, channel: &str, waited: Duration, caught_up: bool) {
        self.stats.held_steps += 1;
        self.stats.held_wall_s += waited.as_secs_f64();
        if !caught_up {
            self.stats.gave_up += 1;
            if let Some(s) = self.streams.get_mut(channel) {
                s.ignored = true;
            }
        }
    }

    /// What the back-pressure did so far (`held_for_modules` in `--stats-out`).
    pub fn stats(&self) -> LagStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(utime: i64) -> Vec<u8> {
        Pose {
            utime,
            ..Pose::default()
        }
        .encode()
        .unwrap()
    }

    #[test]
    fn a_module_behind_the_clock_holds_it_until_it_catches_up() {
        let mut lag = ModuleLag::new(&[0]);
        let t0 = Instant::now();
        lag.observe(&channels::POSE.name(0), &pose(1_000_000), t0);
        assert_eq!(lag.lagging(1_150_000, t0), None, "within the lag");
        assert_eq!(
            lag.lagging(1_300_000, t0).as_deref(),
            Some(channels::POSE.name(0).as_str())
        );
        lag.observe(&channels::POSE.name(0), &pose(1_250_000), t0);
        assert_eq!(lag.lagging(1_300_000, t0), None);
        // Other robots' channels and other channels are not watched.
        lag.observe(&channels::POSE.name(7), &pose(0), t0);
        lag.observe(&channels::STATUS.name(0), &pose(0), t0);
        assert_eq!(lag.lagging(1_300_000, t0), None);
    }

    #[test]
    fn a_dead_or_forged_stream_holds_the_clock_a_bounded_time() {
        let mut lag = ModuleLag::new(&[0]);
        let t0 = Instant::now();
        lag.observe(&channels::POSE.name(0), &pose(1_000_000), t0);
        // Old stamps repeated (a replay, a stuck module) do not keep it live.
        let later = t0 + ALIVE / 2;
        lag.observe(&channels::POSE.name(0), &pose(900_000), later);
        assert!(
            lag.lagging(5_000_000, t0 + ALIVE).is_none(),
            "not live any more"
        );
        // A live stream that does not catch up within a wait is given up on, once...
        let mut lag = ModuleLag::new(&[0]);
        lag.observe(&channels::POSE.name(0), &pose(1_000_000), t0);
        let ch = lag.lagging(5_000_000, t0).unwrap();
        lag.waited(&ch, MAX_WAIT, false);
        assert!(lag.lagging(5_000_000, t0).is_none());
        // ...until it is within the lag again.
        lag.observe(&channels::POSE.name(0), &pose(4_900_000), t0);
        assert!(lag.lagging(5_000_000, t0).is_none());
        assert!(lag.lagging(5_200_000, t0).is_some());
        let s = lag.stats();
        assert_eq!((s.held_steps, s.gave_up), (1, 1));
    }

    #[test]
    fn undecodable_messages_are_ignored() {
        let mut lag = ModuleLag::new(&[0]);
        let t0 = Instant::now();
        lag.observe(channels::FORMATION.name(), b"garbage", t0);
        lag.observe(&channels::SETPOINT.name(0), &[], t0);
        assert!(lag.lagging(i64::MAX, t0).is_none());
    }
}
