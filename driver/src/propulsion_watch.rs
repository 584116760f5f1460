//! Propulsion monitor: does the robot respond to its thrust the way its model says it should?
//!
//! A whole-propulsion stop (every pump silent, feedback still echoing the command, the
//! paper's leader fault) leaves [`crate::thruster_watch`] nothing to see. This monitor
//! predicts the horizontal acceleration from what the driver commanded and compares it with
//! what the IMU measures:
//!
//! ```text
//! a_pred = (R(psi) F_body(thrust, servo angles) - (k |v| + b) v) / m_eff
//! x      = -(a_meas - a_pred - bias) . F_hat * m_eff / |F|      (1 dead, 0 healthy)
//! g      = max(0, g + (x - drift) dt)                           CUSUM, alarm at g >= alarm_s
//! ```
//!
//! `F_body` comes through the allocation's forward map from a first-order model of the pumps'
//! spin-up and the servos' lag; `x` is the residual along the commanded force, normalised so
//! that a robot whose propulsion produces nothing reads 1 whatever its speed, drag or current
//! (the drag term is the same on both sides), and a healthy one 0. A pump that
//! [`crate::thruster_watch`] has found dead is left out of the prediction (the driver passes
//! its thrust as zero), so a failed thruster whose partners compensate reads 0.
//!
//! **Why CUSUM.** The change is a step in the mean of `x` from 0 to 1 with both levels known
//! after normalisation: Page's CUSUM with drift halfway between them is the optimal sequential
//! test for that (minimum detection delay for a given false-alarm rate), needs one number of
//! state and no window. A GLR would also estimate the unknown size of the step, which the
//! normalisation already fixes.
//!
//! **Gating.** Evidence is taken only while the modelled force is at least `min_force_n`:
//! with no command, a dead and a healthy robot look the same.
//!
//! **Currents.** A steady current changes the velocity, not the response to thrust: the drag
//! model uses the ground velocity, and the slow `bias` (time constant `bias_time_constant_s`,
//! frozen while evidence accumulates) absorbs what the current and the accelerometer's bias
//! add to the residual. A dead robot drifting with the current still reads 1: its
//! acceleration does not follow the force it is commanded.
//!
//! **Contact.** A healthy robot pushing against a pillar, a teammate or a wall does not
//! accelerate along the contact normal either. Contact is a different signature: it is tied
//! to a direction, and across that direction the robot still responds. The component of the
//! force pushing into a known neighbour closer than `contact_gap_m` (from the safety layer),
//! and into the direction of an impact (a measured deceleration larger than anything the
//! thrust and drag can produce, the signature of an unknown wall) while the robot stays within
//! `contact_gap_m` of where it hit, is removed before the test. What is left must still be at
//! least `min_force_n` to count.
//!
//! **Recovery.** The alarm latches; it clears after `clear_s` of gated evidence below the drift
//! without a break (the pumps came back).
//!
//! ```
//! use hal::geometry::Geometry;
//! use driver::propulsion_watch::{PropulsionSample, PropulsionWatch, PropulsionWatchConfig};
//! use nalgebra::{UnitQuaternion, Vector2, Vector3};
//! let geometry = Geometry::default();
//! let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
//! // Thrusters 2 N each, servos pointing forward: about 8 N east; the robot does not accelerate.
//! let sample = |t: i64| PropulsionSample {
//!     now_us: t,
//!     thrust_n: [2.0; 4],
//!     angle_rad: [0.0; 8],
//!     orientation: UnitQuaternion::identity(),
//!     accel_in_body_m_s2: Some(Vector3::zeros()),
//!     position_in_world_m: Vector2::zeros(),
//!     velocity_in_world_m_s: Vector2::zeros(),
//!     contact_normals: &[],
//! };
//! let mut t = 0;
//! while !w.faulty() && t < 10_000_000 {
//!     w.update(&geometry, &sample(t));
//!     t += 20_000;
//! }
//! assert!(w.faulty() && t < 3_000_000, "detected after {t} us");
//! ```

use crate::error::{Error, Result};
use hal::geometry::Geometry;
use hal::servos::NUM_SERVOS;
use hal::thrusters::NUM_THRUSTERS;
use nalgebra::{UnitQuaternion, Vector2, Vector3};

/// The hull's response model and the test's thresholds.
#[derive(Debug, Clone, PartialEq)]
pub struct PropulsionWatchConfig {
    /// Off: never alarms.
    pub enabled: bool,
    /// Mass including added mass, kg. Default 50.3: the 40 cm sphere, neutrally buoyant in
    /// fresh water (33.5 kg), plus half the displaced mass as added mass.
    pub effective_mass_kg: f64,
    /// Quadratic drag `k` in `(k |v| + b) v`, kg/m. Default 29.5 (0.5 rho Cd A, Cd 0.47).
    pub quadratic_drag_kg_m: f64,
    /// Linear drag `b`, N s/m. Default 1.0.
    pub linear_drag_n_s_m: f64,
    /// Pump spin-up time constant, s. Default 0.1.
    pub thrust_time_constant_s: f64,
    /// Servo lag time constant, s. Default 0.05.
    pub servo_time_constant_s: f64,
    /// Low-pass on force and both accelerations before they are compared, s. Default 0.3:
    /// about 0.003 m/s^2 of accelerometer noise left, against 0.02 m/s^2 from the smallest
    /// force that counts.
    pub filter_time_constant_s: f64,
    /// Least horizontal force (after contact) that is evidence, N. Default 1.0.
    pub min_force_n: f64,
    /// CUSUM drift `k`: halfway between healthy (0) and dead (1). Default 0.5.
    pub drift: f64,
    /// Largest residual that is evidence. A dead robot reads 1 (its drag is all that moves
    /// it); a reading well beyond means the hull accelerated against the force, which no
    /// hypothesis explains (servos slewing behind a chattering command in a multi-process run,
    /// a collision): such a tick counts neither way. Default 2.
    pub max_evidence: f64,
    /// CUSUM alarm level, s of full evidence above the drift. Default 0.6: a dead robot is
    /// flagged after about 1.2 s of commanded force, past the pumps' and filters' lags.
    pub alarm_s: f64,
    /// Gated, healthy evidence needed without a break to clear an alarm, s. Default 5.
    pub clear_s: f64,
    /// Time constant of the residual bias (current, accelerometer bias), s. Default 10.
    pub bias_time_constant_s: f64,
    /// The drag term's velocity: the IMU's acceleration integrated, pulled towards the pose
    /// estimate's velocity with this time constant, s. Default 2: a position fix moves the
    /// pose estimate by centimetres in one sample, a velocity spike of tenths of m/s that
    /// would read as metres per second squared of drag.
    pub velocity_time_constant_s: f64,
    /// A neighbour (or the place of an impact) closer than this is in contact, m. Default 0.05.
    pub contact_gap_m: f64,
    /// A measured deceleration this much larger than the model allows is an impact, m/s^2.
    /// Default 0.5 (the pumps can give at most 16 N / 50 kg = 0.32 m/s^2).
    pub impact_m_s2: f64,
}

impl Default for PropulsionWatchConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            effective_mass_kg: 50.3,
            quadratic_drag_kg_m: 29.5,
            linear_drag_n_s_m: 1.0,
            thrust_time_constant_s: 0.1,
            servo_time_constant_s: 0.05,
            filter_time_constant_s: 0.3,
            min_force_n: 1.0,
            drift: 0.5,
            max_evidence: 2.0,
            alarm_s: 0.6,
            clear_s: 5.0,
            bias_time_constant_s: 10.0,
            velocity_time_constant_s: 2.0,
            contact_gap_m: 0.05,
            impact_m_s2: 0.5,
        }
    }
}

impl PropulsionWatchConfig {
    /// Checks every value is finite and >= 0, and effective mass, `min_force_n` and
    /// `alarm_s` > 0; otherwise an [`Error::Config`] naming the field
    /// (`driver.propulsion.<name>`, or `driver.propulsion` for the three that must be > 0).
    pub fn validate(&self) -> Result<()> {
        let fields = [
            (
                "driver.propulsion.effective_mass_kg",
                self.effective_mass_kg,
            ),
            (
                "driver.propulsion.quadratic_drag_kg_m",
                self.quadratic_drag_kg_m,
            ),
            (
                "driver.propulsion.linear_drag_n_s_m",
                self.linear_drag_n_s_m,
            ),
            (
                "driver.propulsion.thrust_time_constant_s",
                self.thrust_time_constant_s,
            ),
            (
                "driver.propulsion.servo_time_constant_s",
                self.servo_time_constant_s,
            ),
            (
                "driver.propulsion.filter_time_constant_s",
                self.filter_time_constant_s,
            ),
            ("driver.propulsion.min_force_n", self.min_force_n),
            ("driver.propulsion.drift", self.drift),
            ("driver.propulsion.max_evidence", self.max_evidence),
            ("driver.propulsion.alarm_s", self.alarm_s),
            ("driver.propulsion.clear_s", self.clear_s),
            (
                "driver.propulsion.bias_time_constant_s",
                self.bias_time_constant_s,
            ),
            (
                "driver.propulsion.velocity_time_constant_s",
                self.velocity_time_constant_s,
            ),
            ("driver.propulsion.contact_gap_m", self.contact_gap_m),
            ("driver.propulsion.impact_m_s2", self.impact_m_s2),
        ];
        for (field, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Config {
                    field,
                    value: v.to_string(),
                    reason: "must be finite and >= 0".into(),
                });
            }
        }
        if !(self.effective_mass_kg > 0.0 && self.min_force_n > 0.0 && self.alarm_s > 0.0) {
            return Err(Error::Config {
                field: "driver.propulsion",
                value: format!(
                    "mass {} kg, min force {} N, alarm {} s",
                    self.effective_mass_kg, self.min_force_n, self.alarm_s
                ),
                reason: "mass, min_force_n and alarm_s must be > 0".into(),
            });
        }
        Ok(())
    }
}

/// What the monitor needs at one control tick.
#[derive(Debug, Clone)]
pub struct PropulsionSample<'a> {
    /// Tick time, µs (driver clock).
    pub now_us: i64,
    /// Thrust commanded over the interval that just ended, N.
    pub thrust_n: [f64; NUM_THRUSTERS],
    /// Servo angles commanded over that interval, rad.
    pub angle_rad: [f64; NUM_SERVOS],
    /// Body to world.
    pub orientation: UnitQuaternion<f64>,
    /// The newest IMU acceleration if a new sample arrived since the last tick.
    pub accel_in_body_m_s2: Option<Vector3<f64>>,
    /// Horizontal position estimate (world x east, y north), m: where an impact happened and
    /// whether the robot has left it.
    pub position_in_world_m: Vector2<f64>,
    /// Horizontal velocity estimate (world frame), m/s, for the drag model.
    pub velocity_in_world_m_s: Vector2<f64>,
    /// Unit vectors from the robot towards neighbours it touches (gap under `contact_gap_m`).
    pub contact_normals: &'a [Vector2<f64>],
}

/// State of the monitor. See the module docs.
#[derive(Debug, Clone)]
pub struct PropulsionWatch {
    config: PropulsionWatchConfig,
    last_us: Option<i64>,
    thrust_model_n: [f64; NUM_THRUSTERS],
    angle_model_rad: [f64; NUM_SERVOS],
    force_n: Vector2<f64>,
    predicted_m_s2: Vector2<f64>,
    measured_m_s2: Vector2<f64>,
    bias_m_s2: Vector2<f64>,
    /// The drag term's velocity (see `velocity_time_constant_s`); `None` before the first tick.
    velocity_m_s: Option<Vector2<f64>>,
    /// Where an impact happened and the direction into the wall.
    impact: Option<(Vector2<f64>, Vector2<f64>)>,
    cusum_s: f64,
    healthy_s: f64,
    faulty: bool,
    alarms: u64,
}

impl PropulsionWatch {
    /// A monitor with empty filters and no alarm. `config` is taken as is: check it with
    /// [`PropulsionWatchConfig::validate`] first (the driver's config does).
    pub fn new(config: PropulsionWatchConfig) -> Self {
        Self {
            config,
            last_us: None,
            thrust_model_n: [0.0; NUM_THRUSTERS],
            angle_model_rad: [0.0; NUM_SERVOS],
            force_n: Vector2::zeros(),
            predicted_m_s2: Vector2::zeros(),
            measured_m_s2: Vector2::zeros(),
            bias_m_s2: Vector2::zeros(),
            velocity_m_s: None,
            impact: None,
            cusum_s: 0.0,
            healthy_s: 0.0,
            faulty: false,
            alarms: 0,
        }
    }

    /// True while the alarm stands.
    pub fn faulty(&self) -> bool {
        self.faulty
    }

    /// The CUSUM statistic, s.
    pub fn statistic_s(&self) -> f64 {
        self.cusum_s
    }

    /// How many times the alarm was raised.
    pub fn alarms(&self) -> u64 {
        self.alarms
    }

    /// Forgets the filters (after a gap in IMU samples); a standing alarm stays.
    pub fn reset(&mut self) {
        let (faulty, alarms) = (self.faulty, self.alarms);
        *self = Self::new(self.config.clone());
        self.faulty = faulty;
        self.alarms = alarms;
    }

    /// Feeds one tick; returns true when the alarm was raised at this tick.
    pub fn update(&mut self, geometry: &Geometry, s: &PropulsionSample<'_>) -> bool {
        let c = &self.config;
        let dt_s = match self.last_us {
            Some(t) => (s.now_us.saturating_sub(t)) as f64 * 1e-6,
            None => 0.0,
        };
        self.last_us = Some(s.now_us);
        let inputs_finite = s.thrust_n.iter().chain(&s.angle_rad).all(|v| v.is_finite())
            && s.velocity_in_world_m_s.iter().all(|v| v.is_finite())
            && s.position_in_world_m.iter().all(|v| v.is_finite())
            && s.contact_normals.iter().flatten().all(|v| v.is_finite());
        let Some(accel_body) = s
            .accel_in_body_m_s2
            .filter(|a| a.iter().all(|v| v.is_finite()))
        else {
            return false;
        };
        let dt_ok = dt_s > 0.0 && dt_s < 1.0;
        if !(c.enabled && inputs_finite && dt_ok) {
            return false;
        }
        let lag = |tau: f64| {
            if tau > 0.0 {
                1.0 - (-dt_s / tau).exp()
            } else {
                1.0
            }
        };
        let (at, asv, af) = (
            lag(c.thrust_time_constant_s),
            lag(c.servo_time_constant_s),
            lag(c.filter_time_constant_s),
        );
        for (m, cmd) in self.thrust_model_n.iter_mut().zip(&s.thrust_n) {
            *m += (cmd - *m) * at;
        }
        for (m, cmd) in self.angle_model_rad.iter_mut().zip(&s.angle_rad) {
            *m += (cmd - *m) * asv;
        }
        let (force_body, _) = geometry.forward(&self.thrust_model_n, &self.angle_model_rad);
        let fw = s.orientation * force_body;
        let force = Vector2::new(fw.x, fw.y);
        let aw = s.orientation * accel_body;
        let measured = Vector2::new(aw.x, aw.y);
        let v_pose = s.velocity_in_world_m_s;
        let v = match self.velocity_m_s {
            None => v_pose,
            Some(v) => v + measured * dt_s + (v_pose - v) * lag(c.velocity_time_constant_s),
        };
        self.velocity_m_s = Some(v);
        let drag = (c.quadratic_drag_kg_m * v.norm() + c.linear_drag_n_s_m) * v;
        let predicted = (force - drag) / c.effective_mass_kg;
        self.force_n += (force - self.force_n) * af;
        self.predicted_m_s2 += (predicted - self.predicted_m_s2) * af;
        self.measured_m_s2 += (measured - self.measured_m_s2) * af;
        let residual = self.measured_m_s2 - self.predicted_m_s2 - self.bias_m_s2;

        // An impact: a deceleration beyond the model, against the force.
        let raw = measured - predicted;
        if raw.norm() > c.impact_m_s2 {
            self.impact = Some((s.position_in_world_m, -raw / raw.norm()));
        }
        if let Some((at_m, _)) = self.impact {
            if (s.position_in_world_m - at_m).norm() > c.contact_gap_m {
                self.impact = None;
            }
        }
        let mut f = self.force_n;
        let impact_normal = self.impact.map(|(_, n)| n);
        for n in s.contact_normals.iter().chain(impact_normal.iter()) {
            let into = f.dot(n);
            if into > 0.0 {
                f -= n * into;
            }
        }
        let f_norm = f.norm();
        let gated = f_norm >= c.min_force_n;
        let mut raised = false;
        let x = if gated {
            let f_hat = f / f_norm;
            (-residual.dot(&f_hat) * c.effective_mass_kg / f_norm).clamp(-3.0, 3.0)
        } else {
            0.0
        };
        // Beyond `max_evidence` the hull accelerates against the force faster than a dead
        // robot's drag allows: neither hypothesis explains it (servos slewing behind a
        // chattering command, a collision), so it is no evidence either way.
        if gated && x <= c.max_evidence {
            self.cusum_s = (self.cusum_s + (x - c.drift) * dt_s).clamp(0.0, 2.0 * c.alarm_s);
            if !self.faulty && self.cusum_s >= c.alarm_s {
                self.faulty = true;
                self.alarms += 1;
                self.healthy_s = 0.0;
                raised = true;
            }
            if self.faulty {
                if x < c.drift {
                    self.healthy_s += dt_s;
                } else {
                    self.healthy_s = 0.0;
                }
                if self.healthy_s >= c.clear_s {
                    self.faulty = false;
                    self.cusum_s = 0.0;
                    self.healthy_s = 0.0;
                }
            }
        }
        let quiet = !self.faulty && self.cusum_s < 0.25 * c.alarm_s && self.impact.is_none();
        if quiet && c.bias_time_constant_s > 0.0 {
            let ab = (dt_s / c.bias_time_constant_s).min(1.0);
            let target = self.measured_m_s2 - self.predicted_m_s2;
            self.bias_m_s2 += (target - self.bias_m_s2) * ab;
            let max_bias = 0.05;
            if self.bias_m_s2.norm() > max_bias {
                self.bias_m_s2 *= max_bias / self.bias_m_s2.norm();
            }
        }
        raised
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1-D (east) point robot with the monitor's own model, driven by a P speed
    /// controller through thrusters pointing east; `produces` says whether the pumps push.
    struct Trace {
        geometry: Geometry,
        x_m: f64,
        v_m_s: f64,
        current_m_s: f64,
        wall_at_m: Option<f64>,
        /// Added to the velocity the pose estimate reports (a position fix's jump).
        pose_velocity_error_m_s: f64,
        thrust_n: f64,
        t_us: i64,
    }

    impl Trace {
        fn new() -> Self {
            Self {
                geometry: Geometry::default(),
                x_m: 0.0,
                v_m_s: 0.0,
                current_m_s: 0.0,
                wall_at_m: None,
                pose_velocity_error_m_s: 0.0,
                thrust_n: 0.0,
                t_us: 0,
            }
        }

        /// Runs `seconds`; returns the time of the first alarm (µs) if any.
        fn run(
            &mut self,
            w: &mut PropulsionWatch,
            seconds: f64,
            target_m_s: f64,
            produces: f64,
            normals: &[Vector2<f64>],
        ) -> Option<i64> {
            let c = PropulsionWatchConfig::default();
            let dt = 0.02;
            let mut first = None;
            for _ in 0..(seconds / dt) as usize {
                // Speed over ground, P control, saturated at 4 N per thruster.
                let cmd_total = (30.0 * (target_m_s - self.v_m_s)
                    + 29.5 * target_m_s * target_m_s.abs())
                .clamp(-16.0, 16.0);
                let per = (cmd_total / 4.0).clamp(-4.0, 4.0);
                let u = self.v_m_s - self.current_m_s;
                let drag = (c.quadratic_drag_kg_m * u.abs() + c.linear_drag_n_s_m) * u;
                // The force actually acting lags the command with the pump's time constant.
                let pushed = self.thrust_n * 4.0;
                let mut a = (produces * pushed - drag) / c.effective_mass_kg;
                if let Some(wall) = self.wall_at_m {
                    if self.x_m >= wall && a > 0.0 {
                        a = 0.0;
                        self.v_m_s = 0.0;
                    }
                }
                self.v_m_s += a * dt;
                self.x_m += self.v_m_s * dt;
                self.thrust_n += (per - self.thrust_n) * (1.0 - (-dt / 0.1f64).exp());
                self.t_us += 20_000;
                // Servo azimuth 0 points every pump's thrust along body x (east here).
                let sample = PropulsionSample {
                    now_us: self.t_us,
                    thrust_n: [per; 4],
                    angle_rad: [0.0; 8],
                    orientation: UnitQuaternion::identity(),
                    accel_in_body_m_s2: Some(Vector3::new(a, 0.0, 0.0)),
                    position_in_world_m: Vector2::new(self.x_m, 0.0),
                    velocity_in_world_m_s: Vector2::new(
                        self.v_m_s + self.pose_velocity_error_m_s,
                        0.0,
                    ),
                    contact_normals: normals,
                };
                if w.update(&self.geometry, &sample) && first.is_none() {
                    first = Some(self.t_us);
                }
            }
            first
        }
    }

    #[test]
    fn healthy_robot_cruising_and_turning_never_alarms() {
        let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
        let mut tr = Trace::new();
        assert_eq!(tr.run(&mut w, 20.0, 0.3, 1.0, &[]), None);
        assert_eq!(tr.run(&mut w, 10.0, -0.3, 1.0, &[]), None);
        assert_eq!(tr.run(&mut w, 10.0, 0.0, 1.0, &[]), None);
        assert!(!w.faulty());
    }

    #[test]
    fn dead_robot_gliding_is_flagged_within_two_seconds() {
        let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
        let mut tr = Trace::new();
        assert_eq!(tr.run(&mut w, 20.0, 0.3, 1.0, &[]), None);
        let t0 = tr.t_us;
        let at = tr.run(&mut w, 10.0, 0.3, 0.0, &[]).expect("not detected");
        assert!(at - t0 <= 2_000_000, "latency {} us", at - t0);
        assert!(w.faulty());
    }

    #[test]
    fn dead_robot_drifting_in_a_strong_current_is_flagged() {
        for current in [0.09, -0.09] {
            let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
            let mut tr = Trace::new();
            tr.current_m_s = current;
            assert_eq!(
                tr.run(&mut w, 40.0, 0.3, 1.0, &[]),
                None,
                "current {current}"
            );
            let t0 = tr.t_us;
            let at = tr.run(&mut w, 10.0, 0.3, 0.0, &[]).expect("not detected");
            assert!(at - t0 <= 2_500_000, "current {current}: {} us", at - t0);
        }
    }

    #[test]
    fn a_position_fix_jump_in_the_pose_velocity_is_not_drag() {
        // Braking from 0.3 m/s while the pose estimate's velocity is 0.3 m/s off for 1 s
        // (an acoustic fix moving the position by centimetres).
        let run = |velocity_time_constant_s: f64| {
            // Every residual counts (no `max_evidence`): this rule alone must hold.
            let mut w = PropulsionWatch::new(PropulsionWatchConfig {
                velocity_time_constant_s,
                max_evidence: 3.0,
                ..PropulsionWatchConfig::default()
            });
            let mut tr = Trace::new();
            let mut alarm = tr.run(&mut w, 20.0, 0.3, 1.0, &[]);
            tr.pose_velocity_error_m_s = 0.3;
            alarm = alarm.or(tr.run(&mut w, 1.0, 0.0, 1.0, &[]));
            tr.pose_velocity_error_m_s = 0.0;
            alarm.or(tr.run(&mut w, 10.0, 0.0, 1.0, &[]))
        };
        assert!(
            run(0.0).is_some(),
            "raw pose velocity must be the hard case"
        );
        assert_eq!(run(2.0), None);
    }

    #[test]
    fn failed_thruster_compensated_is_not_a_propulsion_fault() {
        // One pump of four dead: 3/4 of the force; the controller asks for more.
        let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
        let mut tr = Trace::new();
        assert_eq!(tr.run(&mut w, 20.0, 0.3, 0.75, &[]), None);
    }

    #[test]
    fn pushing_a_known_neighbour_or_an_unknown_wall_is_contact_not_a_fault() {
        let east = [Vector2::new(1.0, 0.0)];
        let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
        let mut tr = Trace::new();
        tr.wall_at_m = Some(0.5);
        assert_eq!(tr.run(&mut w, 30.0, 0.3, 1.0, &east), None);
        assert!(tr.x_m >= 0.5);
        // An unknown wall: cruising at 0.3 m/s (thrust balancing drag), the robot hits it
        // (an impact spike), stops and keeps pushing. Without the impact rule this reads
        // exactly like a dead robot.
        let g = Geometry::default();
        let c = PropulsionWatchConfig::default();
        let cruise_n = (c.quadratic_drag_kg_m * 0.3 + c.linear_drag_n_s_m) * 0.3;
        let run = |impact_rule: bool| {
            let mut w = PropulsionWatch::new(PropulsionWatchConfig {
                impact_m_s2: if impact_rule { 0.5 } else { 1e9 },
                // Every residual counts: the impact rule alone must hold.
                max_evidence: 3.0,
                ..PropulsionWatchConfig::default()
            });
            let mut alarms = 0;
            for k in 0..1500i64 {
                let moving = k < 500;
                let accel = if k == 500 { -15.0 } else { 0.0 };
                let s = PropulsionSample {
                    now_us: k * 20_000,
                    thrust_n: [cruise_n / 4.0; 4],
                    angle_rad: [0.0; 8],
                    orientation: UnitQuaternion::identity(),
                    accel_in_body_m_s2: Some(Vector3::new(accel, 0.0, 0.0)),
                    position_in_world_m: Vector2::new(0.006 * k.min(500) as f64, 0.0),
                    velocity_in_world_m_s: Vector2::new(if moving { 0.3 } else { 0.0 }, 0.0),
                    contact_normals: &[],
                };
                if w.update(&g, &s) {
                    alarms += 1;
                }
            }
            alarms
        };
        assert_eq!(run(false), 1, "the wall case must be the hard case");
        let alarms = run(true);
        assert_eq!(alarms, 0);
    }

    #[test]
    fn alarm_clears_when_the_pumps_come_back() {
        let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
        let mut tr = Trace::new();
        tr.run(&mut w, 10.0, 0.3, 1.0, &[]);
        assert!(tr.run(&mut w, 10.0, 0.3, 0.0, &[]).is_some());
        tr.run(&mut w, 20.0, 0.3, 1.0, &[]);
        assert!(!w.faulty());
        assert_eq!(w.alarms(), 1);
    }

    #[test]
    fn no_imu_sample_or_nan_is_no_evidence() {
        let mut w = PropulsionWatch::new(PropulsionWatchConfig::default());
        let g = Geometry::default();
        for k in 0..500 {
            let s = PropulsionSample {
                now_us: k * 20_000,
                thrust_n: [2.0; 4],
                angle_rad: [0.0; 8],
                orientation: UnitQuaternion::identity(),
                accel_in_body_m_s2: if k % 2 == 0 {
                    None
                } else {
                    Some(Vector3::new(f64::NAN, 0.0, 0.0))
                },
                position_in_world_m: Vector2::zeros(),
                velocity_in_world_m_s: Vector2::zeros(),
                contact_normals: &[],
            };
            assert!(!w.update(&g, &s));
        }
        assert!(!w.faulty());
        assert!(PropulsionWatchConfig::default().validate().is_ok());
        let bad = PropulsionWatchConfig {
            effective_mass_kg: f64::NAN,
            ..PropulsionWatchConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
