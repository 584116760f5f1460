//! The safety layer of every robot's driver: the last stage before the velocity loop, thrust
//! allocation and the actuators, on the robot's own host. Whatever a module asks for (the
//! planner's path, a formation slot, a forged setpoint), the desired velocity the controller
//! derives from it passes through [`SafetyLayer::filter`] first, so a mistake anywhere above
//! does not become a collision with a pillar or a teammate.
//!
//! # Method: safety barrier certificates (a velocity-space barrier per neighbour)
//!
//! Each neighbour `k` in range gives one linear constraint on the robot's horizontal velocity
//! `v`, from a barrier `h_k` = hull gap minus a margin, which may shrink no faster than
//! `h_k / τ` (`time_constant_s`): `h_k` decays at most exponentially and never crosses zero.
//! With `n_k` the unit vector toward the neighbour and `v_k` its velocity:
//!
//! - **pillar** (own feed and the planner's fused list) and, in a tank, each **wall**
//!   (`walls_m`): `n_k · v <= h_k / τ`;
//! - **cooperating teammate** (fresh `SHOAL_POSE_<id>`, no fault flag):
//!   `n_k · v <= max(n_k · v_k, 0) + ½ h_k / τ`: each of the two takes half of the allowed
//!   closing speed (the reciprocal split of ORCA, van den Berg et al. 2011, in the barrier
//!   form of Wang, Ames and Egerstedt, "Safety barrier certificates for collisions-free
//!   multirobot systems", IEEE T-RO 2017), and each answers for its own approach: a teammate
//!   moving away lends its speed (a line follows its leader closely), one coming closer does
//!   not push the robot away while the gap is outside the margin — it runs the same rule and
//!   slows itself. With `n_k · v_k` alone (ORCA's split of the relative velocity) a follower
//!   closing in from behind pushed its leader on past the goal it had stopped at (generated
//!   mission 237; 11 of 500 ended with the leader 0.3-0.6 m off its goal before this rule and
//!   the planner's arrival heading). The pair still closes no faster than `h / τ` in every
//!   case: if either recedes, the other's bound carries it; if both approach, each is held to
//!   `½ h / τ`;
//! - **non-cooperating teammate** (a fault flag from the formation, or a pose older than
//!   `pose_timeout_s`): the full share, `n_k · v <= n_k · v_k + h_k / τ`, with `v_k = 0` for a
//!   stale pose.
//!
//! **Braking.** The velocity loop needs time to take a new velocity (the thrusters give the
//! 50 kg robot about 0.3 m/s² at most, less while the servos slew), so a barrier on the desired
//! velocity alone let a follower catching up at 0.4 m/s run into a pillar it had been told to
//! stop short of. The gap each bound uses is therefore the gap left after braking the present
//! approach: `h_k` less `a² / (2 b)` with `a` the robot's own measured approach speed
//! (beyond what the neighbour's bound already credits it) and `b` = `braking_decel_m_s2`
//! (0.15 m/s²), over the robot's share for a teammate (half the gap is its own). A robot
//! passing beside a pillar, or at rest, has no approach and is not affected.
//!
//! **Uncertainty.** `h_k` is the gap the robot is sure of: the estimated gap minus the margin
//! and `uncertainty_sigmas` (2) standard deviations of the position error (the robot's own
//! `position_std_m`, for a teammate combined with the one in its pose: `√(σ² + σ_k²)`), the
//! inflation capped at `max_uncertainty_m`. In a recorded generated mission (seed 185, 8,490
//! pose estimates of six robots against the simulated truth) the estimate was off by 1.2 σ at the
//! median and 2.9 σ at the 99th percentile (σ ≈ 2 cm): an honest σ, but a bare 5 cm margin is
//! used up by 2.4 σ, and there the leader touched a pillar it was skirting at the margin (42 of
//! 500 generated missions had a powered collision with a pillar before this rule and the braking
//! one below). With 2 σ the hull touches only when the error along the normal exceeds the margin
//! plus 2 σ (4.4 σ at σ = 2 cm), and the layer's 0.09 m stays inside the planner's 0.1 m margin,
//! so a path at the planner's margin is still untouched.
//!
//! Inside a margin (`h_k < 0`) the bound is negative: the robot backs away, no faster than
//! `max_escape_m_s`. The velocity closest to the desired one that meets every constraint is
//! found exactly ([`barrier::closest_feasible`], a 2D quadratic program); when none does
//! (boxed in), the least violating candidate. A neighbour beside the robot does not slow it
//! (`n_k · v = 0` for motion along the pillar's tangent): a robot passing a pillar at the
//! planner's margin is not touched. Barriers over velocity rather than ORCA's velocity
//! obstacles fit here because the robot's velocity loop (4 1/s) lags the desired velocity:
//! a constraint on the rate at which a gap closes stays valid through that lag, where ORCA's
//! time-horizon cones assume the new velocity is taken at once.
//!
//! Then the **collision monitor**, the final check: a neighbour whose hull is closer than
//! `stop_gap_m` gets no approaching component at all.
//!
//! What it changed is counted ([`SafetyCounters`], published in `robot_status_t`) and the
//! reason logged at debug level (`RUST_LOG=driver::safety=debug`).
//!
//! ```
//! use driver::safety::{OwnState, SafetyConfig, SafetyLayer};
//! use nalgebra::{Vector2, Vector3};
//! let mut s = SafetyLayer::new(0, SafetyConfig::default());
//! // A pillar of 0.5 m radius 1 m east of the robot's centre: 0.3 m of water to the hull.
//! s.observe_obstacle(7, Vector2::new(1.0, 0.0), 0.5, 0);
//! // At rest at the origin, its estimate good to 2 cm (one standard deviation).
//! let own = OwnState { position_std_m: 0.02, ..OwnState::default() };
//! let toward = s.filter(0, &own, Vector3::new(0.3, 0.0, 0.0));
//! assert!(toward.x < 0.3 && toward.x > 0.0); // slowed, not stopped, 0.3 m away
//! let past = s.filter(0, &own, Vector3::new(0.0, 0.3, 0.0));
//! assert_eq!(past, Vector3::new(0.0, 0.3, 0.0)); // passing beside it: untouched
//! ```

pub mod barrier;

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Vector2, Vector3};

use crate::error::Result;
use barrier::HalfPlane;

/// Parameters of the safety layer (defaults for the 0.4 m SUR; see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// Off: the desired velocity passes unchanged. Default on.
    pub enabled: bool,
    /// Hull radius of this robot and of its teammates, m. Default 0.2.
    pub hull_radius_m: f64,
    /// Water kept between hull and pillar, m. Default 0.05: half the planner's default
    /// safety margin, so a path at the planner's margin is never touched.
    pub obstacle_margin_m: f64,
    /// Water kept between two hulls, m. Default 0.1.
    pub teammate_margin_m: f64,
    /// A gap may close no faster than (gap − margin) / this, s. Default 1.5: from 0.3 m of
    /// water a robot may approach at 0.17 m/s, at 0.1 m at 0.03 m/s.
    pub time_constant_s: f64,
    /// Neighbours whose hull gap is below this are constrained, m. Default 3.0.
    pub range_m: f64,
    /// A teammate's pose older than this (own clock) is stale: non-cooperating, s. Default 1.0.
    pub pose_timeout_s: f64,
    /// Fastest the layer makes a robot back out of a margin, m/s. Default 0.1.
    pub max_escape_m_s: f64,
    /// Collision monitor: no approach at all once a hull gap is below this, m. Default 0.02.
    pub stop_gap_m: f64,
    /// Standard deviations of the position error added to every margin (module docs).
    /// Default 2.0.
    pub uncertainty_sigmas: f64,
    /// The most the uncertainty adds to a margin, m. Default 0.25: a teammate that reports
    /// it is lost is kept a hull apart, not fled from across the tank.
    pub max_uncertainty_m: f64,
    /// Deceleration the robot is counted on for braking, m/s² (module docs). Default 0.15:
    /// half of what four aligned 4 N thrusters give the 50 kg robot, the rest left for servo
    /// slew, yaw and current.
    pub braking_decel_m_s2: f64,
    /// The walls of a tank, as its lower-left and upper-right corners (x, y), m, world
    /// frame: four more neighbours, kept `obstacle_margin_m` off like pillars. `None` (the
    /// default) in open water.
    pub walls_m: Option<([f64; 2], [f64; 2])>,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            hull_radius_m: 0.2,
            obstacle_margin_m: 0.05,
            teammate_margin_m: 0.1,
            time_constant_s: 1.5,
            range_m: 3.0,
            pose_timeout_s: 1.0,
            max_escape_m_s: 0.1,
            stop_gap_m: 0.02,
            uncertainty_sigmas: 2.0,
            max_uncertainty_m: 0.25,
            braking_decel_m_s2: 0.15,
            walls_m: None,
        }
    }
}

impl SafetyConfig {
    /// Every value finite and in range.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("safety.hull_radius_m", self.hull_radius_m, true),
            ("safety.obstacle_margin_m", self.obstacle_margin_m, true),
            ("safety.teammate_margin_m", self.teammate_margin_m, true),
            ("safety.time_constant_s", self.time_constant_s, false),
            ("safety.range_m", self.range_m, false),
            ("safety.pose_timeout_s", self.pose_timeout_s, false),
            ("safety.max_escape_m_s", self.max_escape_m_s, false),
            ("safety.stop_gap_m", self.stop_gap_m, true),
            ("safety.uncertainty_sigmas", self.uncertainty_sigmas, true),
            ("safety.max_uncertainty_m", self.max_uncertainty_m, true),
            ("safety.braking_decel_m_s2", self.braking_decel_m_s2, false),
        ];
        crate::control::check_fields(&fields)?;
        if let Some((lo, hi)) = self.walls_m {
            let ok = lo.iter().chain(&hi).all(|v| v.is_finite()) && lo[0] < hi[0] && lo[1] < hi[1];
            if !ok {
                return Err(crate::error::Error::Config {
                    field: "safety.walls_m",
                    value: format!("{lo:?} .. {hi:?}"),
                    reason: "the corners must be finite, lower-left below upper-right".into(),
                });
            }
        }
        Ok(())
    }
}

/// What the robot knows of itself when its desired velocity is filtered (world frame).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OwnState {
    /// Estimated position, m.
    pub position_m: Vector2<f64>,
    /// Estimated velocity, m/s: what it closes in with before any new command takes hold.
    pub velocity_m_s: Vector2<f64>,
    /// Standard deviation of the position estimate, m (non-finite or negative: unknown,
    /// the largest inflation).
    pub position_std_m: f64,
}

/// What the layer changed, counted per control tick.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SafetyCounters {
    /// Ticks where a pillar's or a wall's constraint changed the desired velocity.
    pub obstacle_limited: u64,
    /// Ticks where a teammate's constraint changed it.
    pub teammate_limited: u64,
    /// Ticks where no velocity met every constraint (boxed in).
    pub boxed_in: u64,
    /// Ticks where the collision monitor removed an approach.
    pub monitor_stops: u64,
}

impl SafetyCounters {
    /// (name, value) pairs for `robot_status_t`.
    pub fn named(&self) -> [(&'static str, u64); 4] {
        [
            ("safety_obstacle_limited", self.obstacle_limited),
            ("safety_teammate_limited", self.teammate_limited),
            ("safety_boxed_in", self.boxed_in),
            ("safety_monitor_stops", self.monitor_stops),
        ]
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Disc {
    position_m: Vector2<f64>,
    radius_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Teammate {
    utime: i64,
    position_m: Vector2<f64>,
    velocity_m_s: Vector2<f64>,
    position_std_m: f64,
}

/// Who a constraint is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Obstacle(i32),
    Teammate(i32),
    Wall,
}

/// One neighbour's constraint and the numbers the monitor needs.
#[derive(Debug, Clone, Copy)]
struct Neighbour {
    kind: Kind,
    plane: HalfPlane,
    /// Hull-to-hull gap, m.
    gap_m: f64,
}

/// The layer's state: the neighbours it knows and what it did. See the module docs.
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    robot_id: i32,
    config: SafetyConfig,
    obstacles: BTreeMap<i32, Disc>,
    teammates: BTreeMap<i32, Teammate>,
    faulty: BTreeSet<i32>,
    counters: SafetyCounters,
}

impl SafetyLayer {
    /// The layer of robot `robot_id`.
    pub fn new(robot_id: i32, config: SafetyConfig) -> Self {
        Self {
            robot_id,
            config,
            obstacles: BTreeMap::new(),
            teammates: BTreeMap::new(),
            faulty: BTreeSet::new(),
            counters: SafetyCounters::default(),
        }
    }

    /// The margins, ranges and time constants in use.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// What the layer has changed so far, in control ticks.
    pub fn counters(&self) -> SafetyCounters {
        self.counters
    }

    /// An obstacle as sensed or as fused by the planner (the latest report of an id wins;
    /// non-finite values are ignored).
    pub fn observe_obstacle(
        &mut self,
        id: i32,
        position_m: Vector2<f64>,
        radius_m: f64,
        _utime: i64,
    ) {
        if position_m.iter().all(|v| v.is_finite()) && radius_m.is_finite() && radius_m >= 0.0 {
            self.obstacles.insert(
                id,
                Disc {
                    position_m,
                    radius_m,
                },
            );
        }
    }

    /// A teammate's pose (its own `SHOAL_POSE_<id>`, with the standard deviation of its
    /// position, m); older than the last one, not finite, or with a negative deviation:
    /// ignored.
    pub fn observe_teammate(
        &mut self,
        id: i32,
        utime: i64,
        position_m: Vector2<f64>,
        velocity_m_s: Vector2<f64>,
        position_std_m: f64,
    ) {
        let finite = position_m
            .iter()
            .chain(velocity_m_s.iter())
            .all(|v| v.is_finite())
            && position_std_m.is_finite()
            && position_std_m >= 0.0;
        let newer = self.teammates.get(&id).is_none_or(|t| utime >= t.utime);
        if id != self.robot_id && finite && newer {
            self.teammates.insert(
                id,
                Teammate {
                    utime,
                    position_m,
                    velocity_m_s,
                    position_std_m,
                },
            );
        }
    }

    /// utime of the latest pose taken from teammate `id`.
    pub fn last_pose_utime(&self, id: i32) -> Option<i64> {
        self.teammates.get(&id).map(|t| t.utime)
    }

    /// The robots the formation flags as faulty (non-cooperating from now on).
    pub fn set_faulty(&mut self, ids: impl IntoIterator<Item = i32>) {
        self.faulty = ids.into_iter().collect();
    }

    /// The margin plus the position uncertainty (a standard deviation, m) it must also cover.
    fn margin_with(&self, margin_m: f64, std_m: f64) -> f64 {
        let c = &self.config;
        let inflation = c.uncertainty_sigmas * std_m;
        // NaN only for 0 sigmas of an unknown deviation: no inflation asked for.
        if inflation > 0.0 {
            margin_m + inflation.min(c.max_uncertainty_m)
        } else {
            margin_m
        }
    }

    fn neighbours(&self, now: i64, own: &OwnState, std_m: f64) -> Vec<Neighbour> {
        let c = &self.config;
        let r = c.hull_radius_m;
        let p = own.position_m;
        let mut out = Vec::new();
        // `sure_gap_m`: the estimated hull gap less the uncertainty it must cover; `closing`:
        // how the neighbour's own velocity along `n` enters the bound.
        let mut push = |kind: Kind,
                        d: Vector2<f64>,
                        sure_gap_m: f64,
                        margin: f64,
                        closing: f64,
                        share: f64| {
            let dist = d.norm();
            if sure_gap_m > c.range_m || dist < 1e-9 {
                return;
            }
            let n = d / dist;
            // The gap left once the present approach is braked away (module docs).
            let approach = (n.dot(&own.velocity_m_s) - closing).max(0.0);
            // Over the robot's share: it may use only that share of the gap.
            let braking_m = approach * approach / (2.0 * c.braking_decel_m_s2 * share);
            let h = sure_gap_m - margin - braking_m;
            let bound = (share * h / c.time_constant_s).max(-c.max_escape_m_s);
            out.push(Neighbour {
                kind,
                plane: HalfPlane::new(n, closing + bound),
                gap_m: sure_gap_m,
            });
        };
        let own = self.margin_with(0.0, std_m);
        for (&id, o) in &self.obstacles {
            let d = o.position_m - p;
            let gap = d.norm() - o.radius_m - r;
            push(
                Kind::Obstacle(id),
                d,
                gap - own,
                c.obstacle_margin_m,
                0.0,
                1.0,
            );
        }
        if let Some((lo, hi)) = c.walls_m {
            // Each wall as the nearest point of a plane: the same bound as a pillar's.
            let walls = [
                (Vector2::new(-1.0, 0.0), p.x - lo[0]),
                (Vector2::new(1.0, 0.0), hi[0] - p.x),
                (Vector2::new(0.0, -1.0), p.y - lo[1]),
                (Vector2::new(0.0, 1.0), hi[1] - p.y),
            ];
            for (n, dist) in walls {
                push(
                    Kind::Wall,
                    n * dist.max(1e-6),
                    dist - r - own,
                    c.obstacle_margin_m,
                    0.0,
                    1.0,
                );
            }
        }
        let timeout_us = (c.pose_timeout_s * 1e6) as i64;
        for (&id, t) in &self.teammates {
            let stale = now.saturating_sub(t.utime) > timeout_us;
            let cooperating = !stale && !self.faulty.contains(&id);
            let d = t.position_m - p;
            let dist = d.norm();
            let n = if dist > 1e-9 { d / dist } else { d };
            let along = if stale { 0.0 } else { n.dot(&t.velocity_m_s) };
            // A cooperating teammate answers for its own approach (module docs); a faulty or
            // silent one does not, so its full closing speed is this robot's to avoid.
            let (closing, share) = if cooperating {
                (along.max(0.0), 0.5)
            } else {
                (along, 1.0)
            };
            let std_pair = std_m.hypot(t.position_std_m);
            let gap = dist - 2.0 * r - self.margin_with(0.0, std_pair);
            push(
                Kind::Teammate(id),
                d,
                gap,
                c.teammate_margin_m,
                closing,
                share,
            );
        }
        out
    }

    /// Unit vectors from a robot at `position_m` towards every known obstacle and teammate
    /// whose hull is closer than `gap_m` (what it may be touching), at `now_utime`.
    pub fn contact_normals(
        &self,
        now_utime: i64,
        position_m: Vector2<f64>,
        gap_m: f64,
    ) -> Vec<Vector2<f64>> {
        let r = self.config.hull_radius_m;
        let timeout_us = (self.config.pose_timeout_s * 1e6) as i64;
        let obstacles = self
            .obstacles
            .values()
            .map(|o| (o.position_m - position_m, o.radius_m + r));
        let teammates = self
            .teammates
            .values()
            .filter(|t| now_utime.saturating_sub(t.utime) <= timeout_us)
            .map(|t| (t.position_m - position_m, 2.0 * r));
        obstacles
            .chain(teammates)
            .filter_map(|(d, reach)| {
                let dist = d.norm();
                (dist > 1e-9 && dist - reach < gap_m).then(|| d / dist)
            })
            .collect()
    }

    /// The desired velocity made safe, at time `now_utime` (own clock), for the robot as it
    /// knows itself (`own`). Only the horizontal part is changed.
    pub fn filter(
        &mut self,
        now_utime: i64,
        own: &OwnState,
        desired_m_s: Vector3<f64>,
    ) -> Vector3<f64> {
        if !self.config.enabled {
            return desired_m_s;
        }
        let u = Vector2::new(desired_m_s.x, desired_m_s.y);
        let std_m = if own.position_std_m.is_finite() && own.position_std_m >= 0.0 {
            own.position_std_m
        } else {
            f64::INFINITY
        };
        let ns = self.neighbours(now_utime, own, std_m);
        if ns.is_empty() {
            return desired_m_s;
        }
        let planes: Vec<HalfPlane> = ns.iter().map(|n| n.plane).collect();
        let mut v = match barrier::closest_feasible(u, &planes) {
            Some(v) => v,
            None => {
                self.counters.boxed_in += 1;
                barrier::least_violating(u, &planes)
            }
        };
        // Never faster than asked, except to back out of a margin.
        let cap = u.norm().max(self.config.max_escape_m_s);
        if v.norm() > cap {
            v *= cap / v.norm();
        }
        if (v - u).norm() > 1e-9 {
            let binding = |k: &Neighbour| k.plane.violation(u) > 1e-9;
            let obstacle = ns
                .iter()
                .any(|k| binding(k) && matches!(k.kind, Kind::Obstacle(_) | Kind::Wall));
            let teammate = ns
                .iter()
                .any(|k| binding(k) && matches!(k.kind, Kind::Teammate(_)));
            self.counters.obstacle_limited += u64::from(obstacle);
            self.counters.teammate_limited += u64::from(teammate);
            if let Some(k) = ns.iter().find(|k| binding(k)) {
                tracing::debug!(
                    robot = self.robot_id,
                    neighbour = ?k.kind,
                    gap_m = k.gap_m,
                    wanted_m_s = ?(u.x, u.y),
                    allowed_m_s = ?(v.x, v.y),
                    "safety layer limited the velocity"
                );
            }
        }
        // Collision monitor: nothing closer than the stop gap is approached at all.
        let mut stopped = false;
        for k in ns.iter().filter(|k| k.gap_m < self.config.stop_gap_m) {
            let approach = k.plane.normal.dot(&v);
            if approach > 0.0 {
                v -= k.plane.normal * approach;
                stopped = true;
            }
        }
        self.counters.monitor_stops += u64::from(stopped);
        Vector3::new(v.x, v.y, desired_m_s.z)
    }
}

#[cfg(test)]
mod tests;
