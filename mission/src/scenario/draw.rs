//! Seeded draws in a scenario: fault times (`at_s = { min = 40.0, max = 120.0 }`) and fault
//! targets (`robot = "random_follower"`), resolved per run seed by [`Scenario::for_seed`].
//!
//! Each draw has its own ChaCha8 stream, keyed by the fault's index and the field, in a range
//! of stream numbers the simulator never uses (`sim_backend::rng` keys its streams by
//! `robot << 8 | subsystem`, below 2^40): drawing a fault time never shifts the current, the
//! IMU or the sensing noise, and adding a random fault never shifts another fault's draw.

use std::fmt;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;

/// Base of the fault draw streams (above every simulator stream).
const FAULT_STREAM: u64 = 0xFA << 48;
/// Field keys inside a fault's streams.
const FIELD_AT: u64 = 1;
const FIELD_ROBOT: u64 = 2;
const FIELD_FOR: u64 = 3;

/// The random stream of field `field` of fault `index` for `seed` (same arguments, same
/// stream).
pub fn stream(seed: u64, index: usize, field: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(FAULT_STREAM | ((index as u64 & 0xFFFF_FFFF) << 8) | field);
    rng
}

/// A time, s: fixed, or drawn uniformly from `[min, max]` per seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeSpec {
    /// `at_s = 100.0`.
    At(f64),
    /// `at_s = { min = 40.0, max = 120.0 }`.
    Uniform {
        /// Lower end, s (`0 <= min`).
        min: f64,
        /// Upper end, s (`min <= max`).
        max: f64,
    },
}

impl TimeSpec {
    /// The fixed value, or the range's lower end before resolution.
    pub fn min_s(self) -> f64 {
        match self {
            TimeSpec::At(v) => v,
            TimeSpec::Uniform { min, .. } => min,
        }
    }

    /// The fixed value, or the range's upper end before resolution.
    pub fn max_s(self) -> f64 {
        match self {
            TimeSpec::At(v) => v,
            TimeSpec::Uniform { max, .. } => max,
        }
    }

    /// The value drawn from `rng` (a fixed time draws nothing).
    pub fn draw(self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            TimeSpec::At(v) => v,
            TimeSpec::Uniform { min, max } if max > min => rng.gen_range(min..=max),
            TimeSpec::Uniform { min, .. } => min,
        }
    }

    /// Checks the value(s) at key path `path`: finite, non-negative, `min <= max`.
    pub fn check(self, path: &str) -> crate::Result<()> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        match self {
            TimeSpec::At(v) if !ok(v) => {
                fail!(Scenario, "{path}: must be a non-negative number, got {v}")
            }
            TimeSpec::Uniform { min, .. } if !ok(min) => {
                fail!(
                    Scenario,
                    "{path}.min: must be a non-negative number, got {min}"
                )
            }
            TimeSpec::Uniform { max, .. } if !ok(max) => {
                fail!(
                    Scenario,
                    "{path}.max: must be a non-negative number, got {max}"
                )
            }
            TimeSpec::Uniform { min, max } if max < min => {
                fail!(
                    Scenario,
                    "{path}.max: must be at least min ({min}), got {max}"
                )
            }
            _ => Ok(()),
        }
    }
}

impl Serialize for TimeSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            TimeSpec::At(v) => s.serialize_f64(v),
            TimeSpec::Uniform { min, max } => {
                let mut m = s.serialize_map(Some(2))?;
                m.serialize_entry("min", &min)?;
                m.serialize_entry("max", &max)?;
                m.end()
            }
        }
    }
}

struct TimeVisitor;

impl<'de> Visitor<'de> for TimeVisitor {
    type Value = TimeSpec;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a time in seconds or a range { min = .., max = .. }")
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<TimeSpec, E> {
        Ok(TimeSpec::At(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<TimeSpec, E> {
        Ok(TimeSpec::At(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<TimeSpec, E> {
        Ok(TimeSpec::At(v as f64))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<TimeSpec, A::Error> {
        let (mut min, mut max) = (None, None);
        while let Some(key) = map.next_key::<String>()? {
            let slot = match key.as_str() {
                "min" => &mut min,
                "max" => &mut max,
                other => return Err(de::Error::unknown_field(other, &["min", "max"])),
            };
            if slot.is_some() {
                return Err(de::Error::custom(format!("duplicate field `{key}`")));
            }
            *slot = Some(map.next_value::<f64>()?);
        }
        match (min, max) {
            (Some(min), Some(max)) => Ok(TimeSpec::Uniform { min, max }),
            (None, _) => Err(de::Error::missing_field("min")),
            (_, None) => Err(de::Error::missing_field("max")),
        }
    }
}

impl<'de> Deserialize<'de> for TimeSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(TimeVisitor)
    }
}

/// Which robot a fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotTarget {
    /// `robot = 1`.
    Id(i32),
    /// `robot = "random_follower"`: one of the formation's robots other than the first
    /// leader, drawn per seed.
    RandomFollower,
    /// `robot = "random_robot"`: any robot, drawn per seed.
    RandomRobot,
}

impl RobotTarget {
    const NAMES: [&'static str; 2] = ["random_follower", "random_robot"];

    /// The robot id, if fixed.
    pub fn id(self) -> Option<i32> {
        match self {
            RobotTarget::Id(id) => Some(id),
            _ => None,
        }
    }
}

impl Serialize for RobotTarget {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            RobotTarget::Id(id) => s.serialize_i32(id),
            RobotTarget::RandomFollower => s.serialize_str(Self::NAMES[0]),
            RobotTarget::RandomRobot => s.serialize_str(Self::NAMES[1]),
        }
    }
}

struct RobotVisitor;

impl Visitor<'_> for RobotVisitor {
    type Value = RobotTarget;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a robot id or \"random_follower\" / \"random_robot\"")
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<RobotTarget, E> {
        i32::try_from(v)
            .map(RobotTarget::Id)
            .map_err(|_| de::Error::custom(format!("robot id {v} out of range")))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<RobotTarget, E> {
        i32::try_from(v)
            .map(RobotTarget::Id)
            .map_err(|_| de::Error::custom(format!("robot id {v} out of range")))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<RobotTarget, E> {
        match v {
            "random_follower" => Ok(RobotTarget::RandomFollower),
            "random_robot" => Ok(RobotTarget::RandomRobot),
            other => Err(de::Error::unknown_variant(other, &RobotTarget::NAMES)),
        }
    }
}

impl<'de> Deserialize<'de> for RobotTarget {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(RobotVisitor)
    }
}

impl Scenario {
    /// The formation's team by id order (every robot without a formation or `robot_ids`).
    pub fn team_ids(&self) -> Vec<i32> {
        match &self.formation {
            Some(f) if !f.robot_ids.is_empty() => f.robot_ids.clone(),
            _ => self.robots_by_id().iter().map(|r| r.id).collect(),
        }
    }

    /// Candidates for a random target: the team without its first leader, or every robot.
    pub fn target_candidates(&self, target: RobotTarget) -> Vec<i32> {
        match target {
            RobotTarget::Id(id) => vec![id],
            RobotTarget::RandomFollower => {
                let leader = self.first_leader();
                self.team_ids()
                    .into_iter()
                    .filter(|id| *id != leader)
                    .collect()
            }
            RobotTarget::RandomRobot => self.robots_by_id().iter().map(|r| r.id).collect(),
        }
    }

    /// True when some fault time or target is drawn per seed.
    #[cfg(test)]
    pub fn has_draws(&self) -> bool {
        self.faults.iter().any(|f| {
            f.robot.id().is_none()
                || matches!(f.at_s, TimeSpec::Uniform { .. })
                || matches!(f.for_s, Some(TimeSpec::Uniform { .. }))
        })
    }

    /// The scenario as run with `seed`: `seed` set, every fault time and target drawn from
    /// the seed's fault streams, `for_s` turned into `until_s`. Fixed values stay as they
    /// are, so resolving twice changes nothing.
    pub fn for_seed(&self, seed: u64) -> Scenario {
        let mut s = self.clone();
        s.seed = seed;
        for (i, f) in s.faults.iter_mut().enumerate() {
            let at = f.at_s.draw(&mut stream(seed, i, FIELD_AT));
            f.at_s = TimeSpec::At(at);
            if f.robot.id().is_none() {
                let ids = self.target_candidates(f.robot);
                let picked = ids.choose(&mut stream(seed, i, FIELD_ROBOT)).copied();
                // Validation guarantees a candidate; without one the fault keeps an id that
                // validation rejects.
                f.robot = RobotTarget::Id(picked.unwrap_or(-1));
            }
            if let Some(len) = f.for_s.take() {
                f.until_s = Some(at + len.draw(&mut stream(seed, i, FIELD_FOR)));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEAM: &str = include_str!("../../../scenarios/three-robots.toml");

    fn with_fault(fault: &str) -> String {
        let start = TEAM.find("[[faults]]").unwrap();
        let end = TEAM[start..].find("\n\n").unwrap() + start;
        format!("{}{fault}{}", &TEAM[..start], &TEAM[end..])
    }

    fn load(text: &str) -> crate::Result<Scenario> {
        Scenario::from_toml_str("t.toml", text)
    }

    fn err(text: &str) -> String {
        load(text).unwrap_err().report()
    }

    const RANDOM: &str = "[[faults]]\nrobot = \"random_follower\"\nkind = \"propulsion_stop\"\n\
                          at_s = { min = 40.0, max = 120.0 }";

    #[test]
    fn fixed_values_are_kept_and_resolving_twice_changes_nothing() {
        let s = load(TEAM).unwrap();
        assert!(!s.has_draws());
        let r = s.for_seed(9);
        assert_eq!(r.seed, 9);
        assert_eq!(r.faults, s.faults);
        assert_eq!(r.for_seed(9), r);
    }

    #[test]
    fn same_seed_same_draw_and_draws_stay_in_range() {
        let s = load(&with_fault(RANDOM)).unwrap();
        assert!(s.has_draws());
        let mut robots = std::collections::BTreeSet::new();
        let mut times = Vec::new();
        for seed in 0..200 {
            let a = s.for_seed(seed);
            assert_eq!(a, s.for_seed(seed), "seed {seed}");
            assert!(!a.has_draws());
            let f = &a.faults[0];
            let t = f.at_s.min_s();
            assert!((40.0..=120.0).contains(&t), "seed {seed}: {t}");
            let id = f.robot.id().unwrap();
            assert!(id == 1 || id == 2, "seed {seed}: robot {id}");
            robots.insert(id);
            times.push(t);
            // Resolved, the scenario still validates.
            a.validate().unwrap();
        }
        assert_eq!(robots.len(), 2, "both followers are drawn");
        let below = times.iter().filter(|t| **t < 80.0).count();
        assert!(
            (60..140).contains(&below),
            "{below} of 200 below the midpoint"
        );
    }

    #[test]
    fn fault_draws_do_not_shift_the_simulator() {
        let s = load(&with_fault(RANDOM)).unwrap();
        let fixed = load(TEAM).unwrap();
        // The simulator's configuration differs only in the faults.
        let mut a = crate::scenario::setup::sim_config(&s, 5);
        let b = crate::scenario::setup::sim_config(&fixed, 5);
        assert_ne!(a.faults, b.faults);
        a.faults.clone_from(&b.faults);
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        // And the setup resolves with the run's seed, like the runner.
        let c = crate::scenario::setup::sim_config(&s, 5);
        let r = s.for_seed(5);
        assert_eq!(c.faults[0].at_s, r.faults[0].at_s.min_s());
    }

    #[test]
    fn a_second_fault_does_not_shift_the_first() {
        let one = load(&with_fault(RANDOM)).unwrap();
        let two_text = with_fault(&format!(
            "{RANDOM}\n\n[[faults]]\nrobot = 0\nkind = \"obstacle_feed_silent\"\n\
             at_s = {{ min = 10.0, max = 20.0 }}\nfor_s = {{ min = 5.0, max = 10.0 }}"
        ));
        let two = load(&two_text).unwrap();
        for seed in 0..20 {
            let (a, b) = (one.for_seed(seed), two.for_seed(seed));
            assert_eq!(a.faults[0], b.faults[0]);
            let f = &b.faults[1];
            let (at, until) = (f.at_s.min_s(), f.until_s.unwrap());
            assert!((10.0..=20.0).contains(&at) && (5.0..=10.0).contains(&(until - at)));
        }
    }

    #[test]
    fn bad_draws_are_clear_errors() {
        let cases = [
            (
                "at_s = { min = 120.0, max = 40.0 }",
                "faults[0].at_s.max: must be at least min (120)",
            ),
            (
                "at_s = { min = -1.0, max = 40.0 }",
                "faults[0].at_s.min: must be a non-negative",
            ),
            (
                "at_s = { min = 1.0 }",
                "faults[0].at_s: missing field `max`",
            ),
            (
                "at_s = { min = 1.0, max = 2.0, mode = 3 }",
                "faults[0].at_s: unknown field `mode`",
            ),
            (
                "at_s = { min = 40.0, max = 400.0 }",
                "faults[0].at_s.max: 400 s is not before run.duration_s",
            ),
            ("at_s = \"soon\"", "faults[0].at_s: invalid type: string"),
        ];
        for (at, want) in cases {
            let e = err(&with_fault(
                &RANDOM.replace("at_s = { min = 40.0, max = 120.0 }", at),
            ));
            assert!(e.contains(want), "{at}: {e}");
        }
        let e = err(&with_fault(&RANDOM.replace("random_follower", "any")));
        assert!(
            e.contains("faults[0].robot") && e.contains("random_follower"),
            "{e}"
        );
        let e = err(&with_fault(&format!("{RANDOM}\nuntil_s = 100.0")));
        assert!(e.contains("faults[0].until_s: must be after at_s"), "{e}");
        let e = err(&with_fault(&format!(
            "{RANDOM}\nuntil_s = 200.0\nfor_s = 5.0"
        )));
        assert!(e.contains("faults[0].for_s: not with until_s"), "{e}");
        let e = err(&with_fault(&format!("{RANDOM}\nfor_s = 0.0")));
        assert!(e.contains("faults[0].for_s: must be a positive"), "{e}");
        // A team of one has no follower to draw.
        let single = include_str!("../../../scenarios/tank.toml");
        let e = err(&format!(
            "{single}\n[[faults]]\nrobot = \"random_follower\"\nkind = \"propulsion_stop\"\nat_s = 5.0\n"
        ));
        assert!(e.contains("faults[0].robot: no follower"), "{e}");
    }
}
