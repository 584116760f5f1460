//! What the simulator publishes after each step, in this order, for the lockstep run
//! ([`super::runner`]) and the multi-process `shoal sim` alike:
//!
//! 1. `SHOAL_CLOCK` (the world's sim time, step and seed);
//! 2. a `SHOAL_COLLISION` for every contact the step began;
//! 3. `SHOAL_TRUTH` every [`setup::truth_every_steps`] steps (`run.truth_rate_hz`);
//! 4. `SHOAL_GOAL` from `goal.at_s` on, then at 1 Hz.
//!
//! One schedule for both, so a multi-process run's log has the lockstep run's messages in the
//! lockstep run's order (its robots' sensor data, published by `shoal sim`'s link host just
//! before, aside).

use lcm_types::channels;
use lcm_types::shoal::Goal;
use lcm_types::Message;
use sim_backend::{messages, World};

use crate::scenario::{setup, Scenario};
use crate::{Context, Result};

/// How often `SHOAL_GOAL` is repeated once it is out, µs of sim time.
pub const GOAL_EVERY_US: i64 = 1_000_000;

/// The publication schedule of one run (see the module docs).
#[derive(Debug, Clone)]
pub struct Schedule {
    goal: Goal,
    goal_first_us: i64,
    next_goal_us: i64,
    truth_every: u64,
}

impl Schedule {
    /// The schedule `s` sets: its goal and when it is first sent, its truth rate.
    pub fn new(s: &Scenario) -> Self {
        let goal_first_us = (s.goal.at_s * 1e6).round() as i64;
        Self {
            goal: setup::goal_msg(s),
            goal_first_us,
            next_goal_us: goal_first_us,
            truth_every: setup::truth_every_steps(s),
        }
    }

    /// Appends the messages due after the step `world` has just made, as (channel, encoded
    /// message), in the order of the module docs. Collisions are drained from the world.
    pub fn after_step(
        &mut self,
        world: &mut World,
        out: &mut Vec<(&'static str, Vec<u8>)>,
    ) -> Result<()> {
        let utime = world.utime();
        encode(out, channels::CLOCK.name(), &messages::clock_msg(world))?;
        for e in world.drain_collisions() {
            encode(
                out,
                channels::COLLISION.name(),
                &messages::collision_msg(&e)?,
            )?;
        }
        if world.step_count() % self.truth_every == 0 {
            encode(
                out,
                channels::TRUTH.name(),
                &messages::truth_msg(&world.truth())?,
            )?;
        }
        if utime >= self.goal_first_us && utime >= self.next_goal_us {
            let mut g = self.goal.clone();
            g.utime = utime;
            encode(out, channels::GOAL.name(), &g)?;
            self.next_goal_us = utime + GOAL_EVERY_US;
        }
        Ok(())
    }
}

fn encode<T: Message>(
    out: &mut Vec<(&'static str, Vec<u8>)>,
    channel: &'static str,
    msg: &T,
) -> Result<()> {
    let bytes = msg
        .encode()
        .with_context(|| format!("encoding {channel}"))?;
    out.push((channel, bytes));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tank experiment: 10 ms steps, truth at the default 20 Hz, the goal sent from 1 s.
    fn scenario() -> Scenario {
        let text = include_str!("../../../scenarios/tank.toml");
        Scenario::from_toml_str("tank.toml", text).unwrap()
    }

    #[test]
    fn clock_every_step_truth_at_its_rate_goal_from_at_s_then_at_one_hertz() {
        let s = scenario();
        let mut world = World::new(setup::sim_config(&s, 1)).unwrap();
        let mut schedule = Schedule::new(&s);
        let mut out = Vec::new();
        let mut per_channel = std::collections::BTreeMap::<&str, Vec<i64>>::new();
        for _ in 0..=250 {
            out.clear();
            schedule.after_step(&mut world, &mut out).unwrap();
            assert_eq!(out.first().map(|m| m.0), Some(channels::CLOCK.name()));
            for (c, _) in &out {
                per_channel.entry(c).or_default().push(world.utime());
            }
            world.step();
        }
        // 251 steps of 10 ms: t = 0 .. 2.5 s.
        assert_eq!(per_channel[channels::CLOCK.name()].len(), 251);
        // 20 Hz truth at 100 Hz steps: every fifth step, from step 0.
        assert_eq!(per_channel[channels::TRUTH.name()].len(), 51);
        assert_eq!(
            per_channel[channels::GOAL.name()],
            vec![1_000_000, 2_000_000]
        );
        assert!(!per_channel.contains_key(channels::COLLISION.name()));
    }
}
