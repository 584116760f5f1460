//! Dead-thruster detection from the thrusters' own feedback ([`hal::ThrusterFeedback`]).
//!
//! A thruster is **silent** when its feedback reads less than [`DEAD_READING_FRACTION`] of
//! the maximum thrust *and* draws less than [`DEAD_CURRENT_A`] (a powered motor draws its idle
//! current even at zero thrust; a dead or disconnected one draws nothing). It is **dead** when
//! it has been silent for [`DEAD_TIME_US`] without a break while it was commanded, on average
//! over that time, at least [`DEAD_COMMAND_FRACTION`] of the maximum thrust. A healthy pump
//! follows its command within its spin-up lag and never reads zero current, so a dead verdict
//! needs both signals; a small average command (failsafe, hovering) never counts.
//!
//! ```
//! use driver::thruster_watch::{ThrusterWatch, DEAD_TIME_US};
//! let mut w = ThrusterWatch::default();
//! let cmd = [1.0; 4];
//! let thrust = [0.9, 0.0, 0.9, 0.9]; // thruster 1 produces nothing...
//! let current = [0.5, 0.0, 0.5, 0.5]; // ...and draws nothing
//! assert_eq!(w.update(0, &cmd, &thrust, &current, 4.0), None);
//! assert_eq!(w.update(DEAD_TIME_US, &cmd, &thrust, &current, 4.0), Some(1));
//! ```

use hal::thrusters::NUM_THRUSTERS;

/// Average command over the silent stretch, as a fraction of the maximum thrust, above which
/// a silent thruster is dead.
pub const DEAD_COMMAND_FRACTION: f64 = 0.05;
/// Feedback below this fraction of the maximum thrust reads as "no thrust".
pub const DEAD_READING_FRACTION: f64 = 0.01;
/// Motor current below this reads as "no current", A.
pub const DEAD_CURRENT_A: f64 = 0.02;
/// How long a commanded thruster must stay silent before it is dead, µs.
pub const DEAD_TIME_US: i64 = 500_000;

#[derive(Debug, Clone, Copy, Default)]
struct Silence {
    since_us: i64,
    command_sum_n: f64,
    samples: u32,
}

/// Per-thruster silent stretches.
#[derive(Debug, Clone, Default)]
pub struct ThrusterWatch {
    silent: [Option<Silence>; NUM_THRUSTERS],
    dead: [bool; NUM_THRUSTERS],
}

impl ThrusterWatch {
    /// Feeds the thrust last commanded and the feedback (thrust, current) read at `now_us`;
    /// returns the first thruster that is dead by now (it stays dead while it stays silent).
    pub fn update(
        &mut self,
        now_us: i64,
        commanded_n: &[f64; NUM_THRUSTERS],
        measured_n: &[f64; NUM_THRUSTERS],
        current_a: &[f64; NUM_THRUSTERS],
        max_thrust_n: f64,
    ) -> Option<usize> {
        let mut dead = None;
        for k in 0..NUM_THRUSTERS {
            let (c, m, i) = (
                commanded_n[k].abs(),
                measured_n[k].abs(),
                current_a[k].abs(),
            );
            let silent = c.is_finite()
                && m.is_finite()
                && i.is_finite()
                && m < DEAD_READING_FRACTION * max_thrust_n
                && i < DEAD_CURRENT_A;
            if !silent {
                self.silent[k] = None;
                self.dead[k] = false;
                continue;
            }
            let s = self.silent[k].get_or_insert(Silence {
                since_us: now_us,
                ..Silence::default()
            });
            s.command_sum_n += c;
            s.samples += 1;
            let mean_n = s.command_sum_n / f64::from(s.samples);
            if now_us.saturating_sub(s.since_us) >= DEAD_TIME_US
                && mean_n >= DEAD_COMMAND_FRACTION * max_thrust_n
            {
                self.dead[k] = true;
                dead = dead.or(Some(k));
            }
        }
        dead
    }

    /// Which thrusters are dead now (judged dead and silent since).
    pub fn dead(&self) -> [bool; NUM_THRUSTERS] {
        self.dead
    }

    /// Forgets every silent stretch (after a gap in feedback).
    pub fn reset(&mut self) {
        self.silent = [None; NUM_THRUSTERS];
        self.dead = [false; NUM_THRUSTERS];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const IDLE: [f64; 4] = [0.1; 4];

    #[test]
    fn a_powered_pump_is_never_dead_even_reading_zero_thrust() {
        let mut w = ThrusterWatch::default();
        // Spin-up lag: zero thrust but idle current.
        for t in 0..20 {
            assert_eq!(
                w.update(t * 100_000, &[2.0; 4], &[0.0; 4], &IDLE, 4.0),
                None
            );
        }
    }

    #[test]
    fn small_commands_and_breaks_are_not_dead() {
        let mut w = ThrusterWatch::default();
        for t in 0..20 {
            assert_eq!(
                w.update(t * 100_000, &[0.1; 4], &[0.0; 4], &[0.0; 4], 4.0),
                None
            );
        }
        let mut w = ThrusterWatch::default();
        let (cmd, read) = ([1.0; 4], [0.0, 1.0, 1.0, 1.0]);
        let (dead_i, ok_i) = ([0.0, 0.5, 0.5, 0.5], [0.5; 4]);
        assert_eq!(w.update(0, &cmd, &read, &dead_i, 4.0), None);
        assert_eq!(w.update(400_000, &cmd, &[1.0; 4], &ok_i, 4.0), None);
        assert_eq!(w.update(800_000, &cmd, &read, &dead_i, 4.0), None);
        assert_eq!(w.update(1_299_999, &cmd, &read, &dead_i, 4.0), None);
        assert_eq!(w.update(1_300_000, &cmd, &read, &dead_i, 4.0), Some(0));
        assert_eq!(w.dead(), [true, false, false, false]);
        w.reset();
        assert_eq!(w.dead(), [false; 4]);
        assert_eq!(w.update(1_400_000, &cmd, &read, &dead_i, 4.0), None);
        // Non-finite values are not evidence.
        let mut w = ThrusterWatch::default();
        let nan = [f64::NAN; 4];
        assert_eq!(w.update(0, &nan, &[0.0; 4], &[0.0; 4], 4.0), None);
        assert_eq!(
            w.update(DEAD_TIME_US, &nan, &[0.0; 4], &[0.0; 4], 4.0),
            None
        );
    }

    #[test]
    fn an_oscillating_command_counts_by_its_mean_magnitude() {
        let mut w = ThrusterWatch::default();
        let read = [0.0, 1.0, 1.0, 1.0];
        let current = [0.0, 0.5, 0.5, 0.5];
        let mut dead = None;
        for t in 0..=50 {
            let sign = if t % 2 == 0 { 1.0 } else { -1.0 };
            let cmd = [sign * 0.5, 1.0, 1.0, 1.0];
            dead = w.update(t * 10_000, &cmd, &read, &current, 4.0);
        }
        assert_eq!(dead, Some(0));
    }
}
