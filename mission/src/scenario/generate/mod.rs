//! `shoal gen --seed N [--family NAME]`: one complete, commented scenario drawn from a seed.
//!
//! The generator draws a mission the project has never seen: a team of 1 to 6 robots (the
//! paper's triangle for 3, a V or a line otherwise) with any start heading and goal direction,
//! 10 to 40 m of mission, a pillar field between start and goal with open water before and
//! after it, sometimes obstacles that appear during the run, sometimes a tank, a water current
//! from none to 6 cm/s, and the faults of its family. Every tuning value is left at the crates'
//! defaults: a generated mission gets exactly what a user's mission gets.
//!
//! Determinism: one ChaCha8 generator per concern (layout, field, appearing obstacles,
//! current, faults), each keyed by the seed and its own stream number, so redrawing a blocked
//! field never shifts the current or the faults. Every value is rounded to what the file
//! prints (mm, mrad) before it is used, and the scenario that is checked and run is the one
//! parsed back from the text: the same seed gives the same file on every machine.
//!
//! Distributions and the family mix are in `docs/generate.md`; [`field`] draws the obstacles
//! and checks passability with the planner itself; [`mod@write`] prints the TOML.

pub mod field;
pub mod layout;
pub mod write;

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scenario::setup;
use crate::scenario::Scenario;

pub use field::Pillar;
pub use layout::{Layout, ShapeDraw};

/// Stream numbers of the generator's draws (far from the simulator's and the fault draws').
const STREAM_BASE: u64 = 0x6E << 48;
const STREAM_FAMILY: u64 = 1;
const STREAM_LAYOUT: u64 = 2;
const STREAM_FIELD: u64 = 3;
const STREAM_APPEARING: u64 = 4;
const STREAM_CURRENT: u64 = 5;
const STREAM_FAULTS: u64 = 6;

/// The random stream `which` of `seed`.
pub(crate) fn stream(seed: u64, which: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_BASE | which);
    rng
}

/// `x` rounded to `digits` decimals (what the file prints).
pub(crate) fn round_to(x: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    let r = (x * k).round() / k;
    if r == 0.0 {
        0.0 // no "-0.000" in the file
    } else {
        r
    }
}

/// A uniform draw in `[lo, hi]`, rounded to `digits` decimals.
pub(crate) fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64, digits: i32) -> f64 {
    if hi <= lo {
        return round_to(lo, digits);
    }
    round_to(rng.gen_range(lo..=hi), digits)
}

/// A family of generated missions: what goes wrong during them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Family {
    /// No injected fault.
    NoFault,
    /// The first leader's propulsion stops silently.
    LeaderStop,
    /// A follower's propulsion stops silently.
    FollowerStop,
    /// One thruster of one robot fails (the other three still steer).
    ThrusterFailure,
    /// One robot's IMU drops out for a while.
    ImuDropout,
    /// One robot's obstacle feed goes silent.
    FeedDropout,
    /// Two faults on two robots, kinds and times drawn independently.
    TwoFaults,
}

impl Family {
    /// Every family with its share of the default mix, in percent (sums to 100).
    pub const MIX: [(Family, u32); 7] = [
        (Family::NoFault, 40),
        (Family::LeaderStop, 15),
        (Family::FollowerStop, 12),
        (Family::ThrusterFailure, 10),
        (Family::ImuDropout, 8),
        (Family::FeedDropout, 7),
        (Family::TwoFaults, 8),
    ];

    /// The name used by `--family` and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Family::NoFault => "no-fault",
            Family::LeaderStop => "leader-stop",
            Family::FollowerStop => "follower-stop",
            Family::ThrusterFailure => "thruster-failure",
            Family::ImuDropout => "imu-dropout",
            Family::FeedDropout => "feed-dropout",
            Family::TwoFaults => "two-faults",
        }
    }

    /// One line on what the family is.
    pub fn description(self) -> &'static str {
        match self {
            Family::NoFault => "no injected fault",
            Family::LeaderStop => "the first leader's propulsion stops silently",
            Family::FollowerStop => "a follower's propulsion stops silently",
            Family::ThrusterFailure => "one thruster of one robot fails",
            Family::ImuDropout => "one robot's IMU drops out for 2-20 s",
            Family::FeedDropout => "one robot's obstacle feed goes silent",
            Family::TwoFaults => "two faults on two robots",
        }
    }

    /// The family named `name`.
    pub fn from_name(name: &str) -> Option<Family> {
        Self::MIX.iter().map(|(f, _)| *f).find(|f| f.name() == name)
    }

    /// Every family name, comma-separated (for error messages).
    pub fn names() -> String {
        Self::MIX
            .iter()
            .map(|(f, _)| f.name())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The smallest team this family makes sense for: a propulsion stop needs a robot to
    /// take over, two faults need two robots to hit and one left healthy.
    pub fn min_team(self) -> usize {
        match self {
            Family::LeaderStop | Family::FollowerStop => 2,
            Family::TwoFaults => 3,
            _ => 1,
        }
    }

    /// The family of `seed` under the default mix.
    pub fn draw(seed: u64) -> Family {
        let mut rng = stream(seed, STREAM_FAMILY);
        let mut pick = rng.gen_range(0..100u32);
        for (f, share) in Self::MIX {
            if pick < share {
                return f;
            }
            pick -= share;
        }
        Family::NoFault
    }
}

impl fmt::Display for Family {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A water current as drawn (zero everywhere for still water).
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentDraw {
    /// Uniform current (x, y), m/s.
    pub uniform_in_world_m_s: [f64; 2],
    /// Speed of the uniform current as drawn (0..0.06), m/s.
    pub speed_m_s: f64,
    /// Direction the uniform current flows to, world frame, rad (any).
    pub direction_rad: f64,
    /// Eddies: RMS speed of the varying part, m/s (0.002..0.015; 0 in still water).
    pub varying_rms_m_s: f64,
    /// Eddies: typical wavelength, m (5..15).
    pub wavelength_m: f64,
    /// Eddies: typical period, s (60..180).
    pub period_s: f64,
    /// Turbulence std per horizontal axis, m/s.
    pub turbulence_std_m_s: f64,
}

/// One fault as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultDraw {
    /// Robot id (0 is the first leader, 1..n-1 the followers).
    pub robot: i32,
    /// The scenario's fault kind name (`propulsion_stop`, ...).
    pub kind: &'static str,
    /// Sim time it starts, s: 10..70 % of the expected mission time, at least 10 s.
    pub at_s: f64,
    /// Sim time it ends, s: `imu_dropout` 2..20 s later, `obstacle_feed_silent` 10..60 s later
    /// one time in two; `None`: it lasts to the end of the run.
    pub until_s: Option<f64>,
    /// `thruster_failure` only: the thruster that fails (0..3).
    pub thruster: Option<usize>,
    /// `imu_dropout` only: reads return nothing instead of an error (one time in two).
    pub silent: Option<bool>,
}

/// Everything drawn for one seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    /// The seed everything was drawn from (also the scenario's `seed`).
    pub seed: u64,
    /// What goes wrong during the mission.
    pub family: Family,
    /// Whether the family was given (`--family`) or drawn from the mix.
    pub family_given: bool,
    /// The team, its shape, start, goal and map.
    pub layout: Layout,
    /// The pillar field and the obstacles that appear during the run.
    pub field: field::Field,
    /// The water current.
    pub current: CurrentDraw,
    /// The family's faults, in time order.
    pub faults: Vec<FaultDraw>,
    /// Longest sim time the run may take, s.
    pub duration_s: f64,
}

/// A generated scenario: the file's text and the scenario parsed back from it.
#[derive(Debug, Clone)]
pub struct Generated {
    /// Everything drawn for the seed.
    pub mission: Mission,
    /// The scenario file, TOML with a comment on every drawn value.
    pub text: String,
    /// [`Self::text`] parsed back, validated and checked passable: what is run.
    pub scenario: Scenario,
}

/// Nominal team speed used to place fault times inside the mission, m/s (below the formation's
/// default virtual-leader cruise speed of 0.2 m/s: the leader slows down while the team forms).
pub const NOMINAL_SPEED_M_S: f64 = 0.15;

/// Draws the mission of `seed` (of `family`, or of the family the default mix gives the seed),
/// writes it and checks it: the text parses, validates, and the field is passable.
pub fn generate(seed: u64, family: Option<Family>) -> crate::Result<Generated> {
    let family_given = family.is_some();
    let family = family.unwrap_or_else(|| Family::draw(seed));
    let layout = layout::draw(&mut stream(seed, STREAM_LAYOUT), family);
    let current = draw_current(&mut stream(seed, STREAM_CURRENT));
    // How long the mission should take at the nominal speed; faults fall inside it.
    let expected_s = 1.2 * layout.length_m / NOMINAL_SPEED_M_S;
    let faults = draw_faults(
        &mut stream(seed, STREAM_FAULTS),
        family,
        &layout,
        expected_s,
    );
    let duration_s = round_to(60.0 + 2.5 * expected_s, -1);
    let mut mission = Mission {
        seed,
        family,
        family_given,
        layout,
        field: field::Field::default(),
        current,
        faults,
        duration_s,
    };
    let file = format!("generated seed {seed}");
    // The field is drawn on the grid the run will plan on: the scenario's own planner grid.
    let bare = Scenario::from_toml_str(&file, &write::scenario_toml(&mission))?;
    mission.field = field::draw(
        &mission.layout,
        &setup::planner_config(&bare).grid,
        &mut stream(seed, STREAM_FIELD),
        &mut stream(seed, STREAM_APPEARING),
    )?;
    let text = write::scenario_toml(&mission);
    let scenario = Scenario::from_toml_str(&file, &text)?;
    setup::check(&scenario)?;
    field::check_passable(&scenario)?;
    Ok(Generated {
        mission,
        text,
        scenario,
    })
}

/// Still water one time in seven; otherwise a uniform current of 0-6 cm/s in any direction
/// with eddies and turbulence.
fn draw_current(rng: &mut ChaCha8Rng) -> CurrentDraw {
    if rng.gen_range(0..7u32) == 0 {
        return CurrentDraw {
            uniform_in_world_m_s: [0.0, 0.0],
            speed_m_s: 0.0,
            direction_rad: 0.0,
            varying_rms_m_s: 0.0,
            wavelength_m: 8.0,
            period_s: 120.0,
            turbulence_std_m_s: 0.0,
        };
    }
    let speed_m_s = uniform(rng, 0.0, 0.06, 3);
    let direction_rad = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI, 3);
    CurrentDraw {
        uniform_in_world_m_s: [
            round_to(speed_m_s * direction_rad.cos(), 4),
            round_to(speed_m_s * direction_rad.sin(), 4),
        ],
        speed_m_s,
        direction_rad,
        varying_rms_m_s: uniform(rng, 0.002, 0.015, 3),
        wavelength_m: uniform(rng, 5.0, 15.0, 1),
        period_s: uniform(rng, 60.0, 180.0, 0),
        turbulence_std_m_s: uniform(rng, 0.001, 0.008, 3),
    }
}

/// A fault time inside the mission: 10-70 % of the expected mission time, at least 10 s.
fn fault_time(rng: &mut ChaCha8Rng, expected_s: f64) -> f64 {
    uniform(rng, (0.1 * expected_s).max(10.0), 0.7 * expected_s, 1)
}

/// One fault of `kind` on `robot`.
fn fault_of(rng: &mut ChaCha8Rng, kind: &'static str, robot: i32, expected_s: f64) -> FaultDraw {
    let at_s = fault_time(rng, expected_s);
    let mut f = FaultDraw {
        robot,
        kind,
        at_s,
        until_s: None,
        thruster: None,
        silent: None,
    };
    match kind {
        "thruster_failure" => f.thruster = Some(rng.gen_range(0..4usize)),
        "imu_dropout" => {
            f.until_s = Some(round_to(at_s + uniform(rng, 2.0, 20.0, 1), 1));
            f.silent = Some(rng.gen_bool(0.5));
        }
        "obstacle_feed_silent" if rng.gen_bool(0.5) => {
            f.until_s = Some(round_to(at_s + uniform(rng, 10.0, 60.0, 1), 1));
        }
        _ => {}
    }
    f
}

/// The faults of `family` (robot 0 is the first leader; followers are 1..n-1).
fn draw_faults(
    rng: &mut ChaCha8Rng,
    family: Family,
    layout: &Layout,
    expected_s: f64,
) -> Vec<FaultDraw> {
    let n = layout.team as i32;
    let any_robot = |rng: &mut ChaCha8Rng| rng.gen_range(0..n);
    match family {
        Family::NoFault => Vec::new(),
        Family::LeaderStop => vec![fault_of(rng, "propulsion_stop", 0, expected_s)],
        Family::FollowerStop => {
            let robot = rng.gen_range(1..n.max(2));
            vec![fault_of(rng, "propulsion_stop", robot, expected_s)]
        }
        Family::ThrusterFailure => {
            let robot = any_robot(rng);
            vec![fault_of(rng, "thruster_failure", robot, expected_s)]
        }
        Family::ImuDropout => {
            let robot = any_robot(rng);
            vec![fault_of(rng, "imu_dropout", robot, expected_s)]
        }
        Family::FeedDropout => {
            let robot = any_robot(rng);
            vec![fault_of(rng, "obstacle_feed_silent", robot, expected_s)]
        }
        Family::TwoFaults => {
            const KINDS: [&str; 4] = [
                "propulsion_stop",
                "thruster_failure",
                "imu_dropout",
                "obstacle_feed_silent",
            ];
            let first = any_robot(rng);
            let mut second = rng.gen_range(0..n - 1);
            if second >= first {
                second += 1;
            }
            let mut faults: Vec<FaultDraw> = [first, second]
                .into_iter()
                .map(|robot| {
                    let kind = KINDS[rng.gen_range(0..KINDS.len())];
                    fault_of(rng, kind, robot, expected_s)
                })
                .collect();
            faults.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
            faults
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mix_sums_to_one_hundred_and_names_round_trip() {
        assert_eq!(Family::MIX.iter().map(|(_, s)| s).sum::<u32>(), 100);
        for (f, _) in Family::MIX {
            assert_eq!(Family::from_name(f.name()), Some(f));
        }
        assert_eq!(Family::from_name("nope"), None);
    }

    #[test]
    fn the_default_mix_is_what_the_docs_say_over_many_seeds() {
        let n = 20_000u64;
        let mut counts = std::collections::BTreeMap::new();
        for seed in 0..n {
            *counts.entry(Family::draw(seed)).or_insert(0u64) += 1;
        }
        for (f, share) in Family::MIX {
            let got = counts.get(&f).copied().unwrap_or(0) as f64 / n as f64 * 100.0;
            assert!(
                (got - f64::from(share)).abs() < 1.5,
                "{f}: {got:.1} % drawn, {share} % documented"
            );
        }
    }

    #[test]
    fn round_to_prints_no_negative_zero() {
        assert_eq!(round_to(-0.0001, 3).to_string(), "0");
        assert_eq!(round_to(1.23456, 3), 1.235);
        assert_eq!(round_to(1234.0, -1), 1230.0);
    }

    #[test]
    fn every_drawn_scenario_validates_is_passable_and_repeats_itself() {
        for seed in 1..=60 {
            let a = generate(seed, None).unwrap_or_else(|e| panic!("seed {seed}: {}", e.report()));
            let b = generate(seed, None).unwrap();
            assert_eq!(a.text, b.text, "seed {seed} drew two different files");
            assert_eq!(a.scenario.seed, seed);
            assert_eq!(a.scenario.robots.len(), a.mission.layout.team);
            assert!(a.scenario.formation.is_some() == (a.mission.layout.team > 1));
            field::check_passable(&a.scenario).unwrap();
            // The file holds every drawn value: parsing it again gives the same scenario.
            let again = Scenario::from_toml_str("again", &a.text).unwrap();
            assert_eq!(again.obstacles, a.scenario.obstacles);
            assert_eq!(again.faults, a.scenario.faults);
        }
    }

    #[test]
    fn a_given_family_is_that_family_for_every_seed() {
        for (family, _) in Family::MIX {
            for seed in 1..=4 {
                let g = generate(seed, Some(family)).unwrap();
                assert_eq!(g.mission.family, family);
                assert!(g.text.contains(&format!("--family {family}")));
                let kinds: Vec<&str> = g.scenario.faults.iter().map(|f| f.kind.name()).collect();
                match family {
                    Family::NoFault => assert!(kinds.is_empty()),
                    Family::LeaderStop => {
                        assert_eq!(kinds, ["propulsion_stop"]);
                        assert_eq!(g.scenario.faults[0].robot.id(), Some(0));
                    }
                    Family::FollowerStop => {
                        assert_eq!(kinds, ["propulsion_stop"]);
                        assert!(g.scenario.faults[0].robot.id().unwrap() >= 1);
                    }
                    Family::ThrusterFailure => assert_eq!(kinds, ["thruster_failure"]),
                    Family::ImuDropout => assert_eq!(kinds, ["imu_dropout"]),
                    Family::FeedDropout => assert_eq!(kinds, ["obstacle_feed_silent"]),
                    Family::TwoFaults => assert_eq!(kinds.len(), 2),
                }
                for f in &g.scenario.faults {
                    let at = f.at_s.min_s();
                    assert!(
                        at >= 10.0 && at < g.scenario.run.duration_s,
                        "{family} {seed}"
                    );
                }
            }
        }
    }

    #[test]
    fn no_generated_scenario_sets_a_tuning_value() {
        for seed in 1..=30 {
            let g = generate(seed, None).unwrap();
            for key in [
                "_gain_",
                "stall_",
                "heading_min_displacement",
                "safety_margin",
                "[planner]",
            ] {
                assert!(!g.text.contains(key), "seed {seed} sets {key}");
            }
            assert_eq!(g.scenario.robot.position_gain_1_s, None);
        }
    }

    #[test]
    fn two_faults_hit_two_different_robots_in_time_order() {
        for seed in 0..200 {
            let g = layout::draw(&mut stream(seed, STREAM_LAYOUT), Family::TwoFaults);
            let f = draw_faults(
                &mut stream(seed, STREAM_FAULTS),
                Family::TwoFaults,
                &g,
                200.0,
            );
            assert_eq!(f.len(), 2);
            assert_ne!(f[0].robot, f[1].robot, "seed {seed}");
            assert!(f[0].at_s <= f[1].at_s);
            assert!(f.iter().all(|x| (0..g.team as i32).contains(&x.robot)));
        }
    }
}
