//! Formation geometry around a virtual leader (VL).
//!
//! Each robot `i` of a formation has a *slot*: a distance `d_i` and an angle `theta_i` relative
//! to the virtual leader and its heading `alpha`. While the formation moves, robot `i`'s target is
//!
//! ```text
//! target_i = VL + d_i * (cos(theta_i + alpha), sin(theta_i + alpha))
//! ```
//!
//! Angles are in the world frame (x east, y north, counter-clockwise positive); `theta = 0` is
//! straight ahead of the virtual leader, `theta = pi/2` on its left.
//!
//! The functions are generic over the scalar (`f32` or `f64`) through [`nalgebra::RealField`].

use nalgebra::{RealField, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// One robot's place in a formation, relative to the virtual leader and its heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Slot<T = f64> {
    /// Distance from the virtual leader, m.
    pub distance_m: T,
    /// Angle from the virtual leader's heading, rad (0 = ahead, pi/2 = left).
    pub angle_rad: T,
}

impl<T: RealField + Copy> Slot<T> {
    /// The slot at `offset_in_leader_m` (x forward, y left) in the virtual leader's frame.
    ///
    /// ```
    /// use formation::geometry::Slot;
    /// use nalgebra::Vector2;
    /// let s = Slot::from_offset(Vector2::new(0.0_f64, 2.0));
    /// assert!((s.distance_m - 2.0).abs() < 1e-12);
    /// assert!((s.angle_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// ```
    pub fn from_offset(offset_in_leader_m: Vector2<T>) -> Self {
        let d = offset_in_leader_m.norm();
        let angle = if d > T::zero() {
            offset_in_leader_m.y.atan2(offset_in_leader_m.x)
        } else {
            T::zero()
        };
        Slot {
            distance_m: d,
            angle_rad: angle,
        }
    }

    /// This slot as an offset (x forward, y left) in the virtual leader's frame, m.
    pub fn offset_in_leader_m(&self) -> Vector2<T> {
        Vector2::new(
            self.distance_m * self.angle_rad.cos(),
            self.distance_m * self.angle_rad.sin(),
        )
    }
}

/// Wrap an angle to `(-pi, pi]`.
///
/// ```
/// use formation::geometry::wrap_angle;
/// let a = wrap_angle(3.0 * std::f64::consts::PI);
/// assert!((a - std::f64::consts::PI).abs() < 1e-12);
/// ```
pub fn wrap_angle<T: RealField + Copy>(angle_rad: T) -> T {
    let two_pi = T::two_pi();
    let mut a = angle_rad % two_pi;
    if a > T::pi() {
        a -= two_pi;
    } else if a <= -T::pi() {
        a += two_pi;
    }
    a
}

/// The centroid of `positions`, or `None` for an empty slice.
///
/// ```
/// use formation::geometry::centroid;
/// use nalgebra::Vector2;
/// let c = centroid(&[Vector2::new(0.0_f64, 0.0), Vector2::new(2.0, 4.0)]).unwrap();
/// assert_eq!(c, Vector2::new(1.0, 2.0));
/// ```
pub fn centroid<T: RealField + Copy>(positions: &[Vector2<T>]) -> Option<Vector2<T>> {
    if positions.is_empty() {
        return None;
    }
    let mut sum = Vector2::zeros();
    let mut n = T::zero();
    for p in positions {
        sum += p;
        n += T::one();
    }
    Some(sum / n)
}

/// Each robot's slot from its initial position, relative to a virtual leader at
/// `virtual_leader_m` (the centroid of `positions` when `None`) heading `heading_rad`.
///
/// This is the paper's initialisation: `d_Fi = |p_i - VL|`, `theta_Fi = atan2(p_i - VL) - alpha_0`.
///
/// ```
/// use formation::geometry::{slots_from_positions, slot_target};
/// use nalgebra::Vector2;
/// let p = [Vector2::new(1.0_f64, 0.0), Vector2::new(-1.0, 0.0)];
/// let slots = slots_from_positions(&p, None, 0.0);
/// // The centroid is the origin; the first robot is 1 m straight ahead.
/// assert!((slots[0].distance_m - 1.0).abs() < 1e-12);
/// assert!(slots[0].angle_rad.abs() < 1e-12);
/// // Re-evaluating the slots at the initial pose gives the initial positions back.
/// let t = slot_target(&Vector2::zeros(), &slots[1], 0.0);
/// assert!((t - p[1]).norm() < 1e-12);
/// ```
pub fn slots_from_positions<T: RealField + Copy>(
    positions: &[Vector2<T>],
    virtual_leader_m: Option<Vector2<T>>,
    heading_rad: T,
) -> Vec<Slot<T>> {
    let Some(vl) = virtual_leader_m.or_else(|| centroid(positions)) else {
        return Vec::new();
    };
    positions
        .iter()
        .map(|p| {
            let rel = p - vl;
            let d = rel.norm();
            let angle = if d > T::zero() {
                wrap_angle(rel.y.atan2(rel.x) - heading_rad)
            } else {
                T::zero()
            };
            Slot {
                distance_m: d,
                angle_rad: angle,
            }
        })
        .collect()
}

/// The world-frame target of `slot` for a virtual leader at `virtual_leader_m` heading `alpha_rad`.
///
/// ```
/// use formation::geometry::{slot_target, Slot};
/// use nalgebra::Vector2;
/// let s = Slot { distance_m: 0.5_f64, angle_rad: 0.0 };
/// // Heading north (alpha = pi/2): the front robot is 0.5 m north of the leader.
/// let t = slot_target(&Vector2::new(1.0, 1.0), &s, std::f64::consts::FRAC_PI_2);
/// assert!((t - Vector2::new(1.0, 1.5)).norm() < 1e-12);
/// ```
pub fn slot_target<T: RealField + Copy>(
    virtual_leader_m: &Vector2<T>,
    slot: &Slot<T>,
    alpha_rad: T,
) -> Vector2<T> {
    let a = slot.angle_rad + alpha_rad;
    virtual_leader_m + Vector2::new(a.cos(), a.sin()) * slot.distance_m
}

/// The targets of all `slots` (same order) for a virtual leader at `virtual_leader_m` heading `alpha_rad`.
///
/// ```
/// use formation::geometry::{formation_targets, Shape};
/// use nalgebra::Vector2;
/// let slots = Shape::PaperTriangle.slots().unwrap();
/// let t = formation_targets(&Vector2::new(0.0, 0.0), &slots, 0.0);
/// assert!((t[0] - Vector2::new(0.5, 0.0)).norm() < 1e-12);
/// assert!((t[1] - Vector2::new(-1.0, 1.0)).norm() < 1e-12);
/// assert!((t[2] - Vector2::new(-1.0, -1.0)).norm() < 1e-12);
/// ```
pub fn formation_targets<T: RealField + Copy>(
    virtual_leader_m: &Vector2<T>,
    slots: &[Slot<T>],
    alpha_rad: T,
) -> Vec<Vector2<T>> {
    slots
        .iter()
        .map(|s| slot_target(virtual_leader_m, s, alpha_rad))
        .collect()
}

/// The virtual leader's heading `alpha` from its successive positions.
///
/// The heading is `atan2` of the displacement since the last accepted position. A new position
/// is accepted only once it is at least `min_displacement_m` from the last accepted one, so a
/// stationary or jittering leader keeps its last valid heading instead of spinning on noise.
///
/// ```
/// use formation::geometry::HeadingEstimator;
/// use nalgebra::Vector2;
/// let mut h = HeadingEstimator::new(0.05_f64, 0.0);
/// h.update(Vector2::new(0.0, 0.0));
/// h.update(Vector2::new(0.0, 1.0)); // moved north
/// assert!((h.heading_rad() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
/// h.update(Vector2::new(0.001, 1.0)); // below the minimum displacement: heading kept
/// assert!((h.heading_rad() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct HeadingEstimator<T = f64> {
    min_displacement_m: T,
    anchor_m: Option<Vector2<T>>,
    heading_rad: T,
}

impl<T: RealField + Copy> HeadingEstimator<T> {
    /// An estimator that starts with `initial_heading_rad` and needs `min_displacement_m`
    /// of motion (clamped to a small positive value) before it changes the heading.
    pub fn new(min_displacement_m: T, initial_heading_rad: T) -> Self {
        let floor = T::default_epsilon().sqrt();
        HeadingEstimator {
            min_displacement_m: if min_displacement_m > floor {
                min_displacement_m
            } else {
                floor
            },
            anchor_m: None,
            heading_rad: initial_heading_rad,
        }
    }

    /// Feed the next position; returns the (possibly unchanged) heading.
    pub fn update(&mut self, position_m: Vector2<T>) -> T {
        match self.anchor_m {
            None => self.anchor_m = Some(position_m),
            Some(a) => {
                let d = position_m - a;
                if d.norm() >= self.min_displacement_m {
                    self.heading_rad = d.y.atan2(d.x);
                    self.anchor_m = Some(position_m);
                }
            }
        }
        self.heading_rad
    }

    /// Restart from `position_m` with `heading_rad` (e.g. when the leader is re-initialised).
    pub fn reset(&mut self, position_m: Vector2<T>, heading_rad: T) {
        self.anchor_m = Some(position_m);
        self.heading_rad = heading_rad;
    }

    /// The current heading, rad.
    pub fn heading_rad(&self) -> T {
        self.heading_rad
    }
}

fn default_front_distance() -> f64 {
    0.5
}
fn default_rear_distance() -> f64 {
    std::f64::consts::SQRT_2
}
fn default_rear_angle() -> f64 {
    3.0 * std::f64::consts::FRAC_PI_4
}

/// A formation shape, built from parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Shape {
    /// The paper's triangle: F1 at `d = 0.5, theta = 0`; F2 and F3 at `d = sqrt(2)`,
    /// `theta = 3pi/4` and `5pi/4`.
    PaperTriangle,
    /// A triangle with one robot ahead and two behind, symmetric about the heading.
    Triangle {
        /// Distance of the front robot ahead of the virtual leader, m.
        #[serde(default = "default_front_distance")]
        front_distance_m: f64,
        /// Distance of each rear robot from the virtual leader, m.
        #[serde(default = "default_rear_distance")]
        rear_distance_m: f64,
        /// Angle of the left rear robot from the heading, rad (the right one is mirrored).
        #[serde(default = "default_rear_angle")]
        rear_angle_rad: f64,
    },
    /// A V of `count` robots: robot 0 at the apex, then alternately left and right down the arms.
    /// The virtual leader sits at the centroid of the V.
    V {
        /// Number of robots (at least 1).
        count: usize,
        /// Angle between each arm and the backward axis, rad (0 < angle < pi/2 for a V).
        arm_angle_rad: f64,
        /// Distance between neighbours along an arm, m.
        spacing_m: f64,
    },
    /// `count` robots one behind the other along the heading, centred on the virtual leader.
    Line {
        /// Number of robots (at least 1).
        count: usize,
        /// Distance between neighbours, m.
        spacing_m: f64,
    },
    /// Each robot keeps the distance and angle it had to the team's centroid when the formation
    /// started (the paper's initialisation); see [`Shape::slots_for`].
    InitialPositions,
    /// Explicit slots, in rank order.
    Custom {
        /// One slot per robot.
        slots: Vec<Slot<f64>>,
    },
}

impl Shape {
    /// The `formation_state_t.SHAPE_*` code.
    pub fn code(&self) -> i8 {
        match self {
            Shape::PaperTriangle | Shape::Triangle { .. } => 0,
            Shape::V { .. } => 1,
            Shape::Line { .. } => 2,
            Shape::Custom { .. } | Shape::InitialPositions => 3,
        }
    }

    /// The slots for robots at `positions` with the formation heading `heading_rad`: the
    /// shape's own slots, or for [`Shape::InitialPositions`] the slots measured from the
    /// positions around their centroid.
    ///
    /// ```
    /// use formation::geometry::Shape;
    /// use nalgebra::Vector2;
    /// let p = [Vector2::new(0.0, 1.0), Vector2::new(0.0, -1.0)];
    /// let s = Shape::InitialPositions.slots_for(&p, 0.0).unwrap();
    /// assert!((s[0].angle_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// ```
    pub fn slots_for(
        &self,
        positions_m: &[Vector2<f64>],
        heading_rad: f64,
    ) -> Result<Vec<Slot<f64>>> {
        match self {
            Shape::InitialPositions => {
                if positions_m.is_empty() {
                    return Err(Error::InvalidShape("no initial positions".into()));
                }
                Ok(slots_from_positions(positions_m, None, heading_rad))
            }
            other => other.slots(),
        }
    }

    /// The slots of this shape, in rank order ([`Shape::InitialPositions`] is an error here:
    /// use [`Shape::slots_for`]).
    ///
    /// ```
    /// use formation::geometry::Shape;
    /// let slots = Shape::V { count: 5, arm_angle_rad: 0.6, spacing_m: 1.0 }.slots().unwrap();
    /// assert_eq!(slots.len(), 5);
    /// assert!(Shape::Line { count: 0, spacing_m: 1.0 }.slots().is_err());
    /// ```
    pub fn slots(&self) -> Result<Vec<Slot<f64>>> {
        let check_spacing = |s: f64| {
            if s.is_finite() && s > 0.0 {
                Ok(())
            } else {
                Err(Error::InvalidShape(format!(
                    "spacing must be finite and positive, got {s}"
                )))
            }
        };
        let check_count = |n: usize| {
            if (1..=1024).contains(&n) {
                Ok(())
            } else {
                Err(Error::InvalidShape(format!(
                    "count must be between 1 and 1024, got {n}"
                )))
            }
        };
        match self {
            Shape::InitialPositions => Err(Error::InvalidShape(
                "initial_positions slots need the robots' positions".into(),
            )),
            Shape::PaperTriangle => Ok(vec![
                Slot {
                    distance_m: 0.5,
                    angle_rad: 0.0,
                },
                Slot {
                    distance_m: std::f64::consts::SQRT_2,
                    angle_rad: 3.0 * std::f64::consts::FRAC_PI_4,
                },
                Slot {
                    distance_m: std::f64::consts::SQRT_2,
                    angle_rad: 5.0 * std::f64::consts::FRAC_PI_4,
                },
            ]),
            Shape::Triangle {
                front_distance_m,
                rear_distance_m,
                rear_angle_rad,
            } => {
                for v in [*front_distance_m, *rear_distance_m] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(Error::InvalidShape(format!(
                            "triangle distances must be finite and >= 0, got {v}"
                        )));
                    }
                }
                if !rear_angle_rad.is_finite() {
                    return Err(Error::InvalidShape("rear angle must be finite".into()));
                }
                Ok(vec![
                    Slot {
                        distance_m: *front_distance_m,
                        angle_rad: 0.0,
                    },
                    Slot {
                        distance_m: *rear_distance_m,
                        angle_rad: wrap_angle(*rear_angle_rad),
                    },
                    Slot {
                        distance_m: *rear_distance_m,
                        angle_rad: wrap_angle(-*rear_angle_rad),
                    },
                ])
            }
            Shape::V {
                count,
                arm_angle_rad,
                spacing_m,
            } => {
                check_count(*count)?;
                check_spacing(*spacing_m)?;
                if !(arm_angle_rad.is_finite()
                    && *arm_angle_rad > 0.0
                    && *arm_angle_rad < std::f64::consts::FRAC_PI_2)
                {
                    return Err(Error::InvalidShape(format!(
                        "V arm angle must be in (0, pi/2), got {arm_angle_rad}"
                    )));
                }
                let offsets: Vec<Vector2<f64>> = (0..*count)
                    .map(|k| {
                        if k == 0 {
                            return Vector2::zeros();
                        }
                        let along = k.div_ceil(2) as f64 * spacing_m;
                        let side = if k % 2 == 1 { 1.0 } else { -1.0 };
                        Vector2::new(
                            -along * arm_angle_rad.cos(),
                            side * along * arm_angle_rad.sin(),
                        )
                    })
                    .collect();
                Ok(centred_slots(&offsets))
            }
            Shape::Line { count, spacing_m } => {
                check_count(*count)?;
                check_spacing(*spacing_m)?;
                let offsets: Vec<Vector2<f64>> = (0..*count)
                    .map(|k| Vector2::new(-(k as f64) * spacing_m, 0.0))
                    .collect();
                Ok(centred_slots(&offsets))
            }
            Shape::Custom { slots } => {
                check_count(slots.len())?;
                for s in slots {
                    if !(s.distance_m.is_finite() && s.distance_m >= 0.0 && s.angle_rad.is_finite())
                    {
                        return Err(Error::InvalidShape(format!(
                            "custom slot must have finite d >= 0 and finite theta, got {s:?}"
                        )));
                    }
                }
                Ok(slots.clone())
            }
        }
    }
}

/// Slots for offsets in the leader frame, with the virtual leader moved to their centroid.
fn centred_slots(offsets: &[Vector2<f64>]) -> Vec<Slot<f64>> {
    let c = centroid(offsets).unwrap_or_else(Vector2::zeros);
    offsets.iter().map(|o| Slot::from_offset(o - c)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI, SQRT_2};

    fn close(a: Vector2<f64>, b: Vector2<f64>) -> bool {
        (a - b).norm() < 1e-9
    }

    #[test]
    fn v_shape_is_symmetric_and_centred() {
        let slots = Shape::V {
            count: 5,
            arm_angle_rad: 0.5,
            spacing_m: 1.2,
        }
        .slots()
        .unwrap();
        let offsets: Vec<_> = slots.iter().map(|s| s.offset_in_leader_m()).collect();
        assert!(centroid(&offsets).unwrap().norm() < 1e-9);
        // Robots 1 and 2 mirror each other, as do 3 and 4.
        assert!(close(offsets[1], Vector2::new(offsets[2].x, -offsets[2].y)));
        assert!(close(offsets[3], Vector2::new(offsets[4].x, -offsets[4].y)));
        // Neighbours along the left arm are `spacing` apart.
        assert!(((offsets[3] - offsets[1]).norm() - 1.2).abs() < 1e-9);
        assert!(((offsets[1] - offsets[0]).norm() - 1.2).abs() < 1e-9);
        // The apex is ahead of everyone.
        assert!(offsets[1..].iter().all(|o| o.x < offsets[0].x));
    }

    #[test]
    fn line_shape_is_evenly_spaced() {
        let slots = Shape::Line {
            count: 4,
            spacing_m: 1.0,
        }
        .slots()
        .unwrap();
        let t = formation_targets(&Vector2::new(0.0, 0.0), &slots, FRAC_PI_2);
        for k in 1..4 {
            assert!(close(t[k - 1] - t[k], Vector2::new(0.0, 1.0)));
        }
    }

    #[test]
    fn triangle_matches_paper_with_defaults() {
        let t: Shape = toml::from_str("kind = \"triangle\"").unwrap();
        let a = t.slots().unwrap();
        let b = Shape::PaperTriangle.slots().unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x.distance_m - y.distance_m).abs() < 1e-12);
            assert!(wrap_angle(x.angle_rad - y.angle_rad).abs() < 1e-12);
        }
        assert!((b[1].distance_m - SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn bad_shapes_are_errors() {
        let bad = [
            Shape::V {
                count: 3,
                arm_angle_rad: 2.0,
                spacing_m: 1.0,
            },
            Shape::V {
                count: 3,
                arm_angle_rad: 0.5,
                spacing_m: f64::NAN,
            },
            Shape::Line {
                count: 3,
                spacing_m: -1.0,
            },
            Shape::Custom { slots: vec![] },
            Shape::Custom {
                slots: vec![Slot {
                    distance_m: -1.0,
                    angle_rad: 0.0,
                }],
            },
            Shape::Triangle {
                front_distance_m: f64::INFINITY,
                rear_distance_m: 1.0,
                rear_angle_rad: 2.0,
            },
        ];
        for s in bad {
            assert!(s.slots().is_err(), "{s:?} accepted");
        }
    }

    #[test]
    fn wrap_angle_range() {
        for k in -20..=20 {
            let a = k as f64 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI + 1e-12);
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }

    #[test]
    fn heading_estimator_needs_min_displacement() {
        let mut h = HeadingEstimator::<f64>::new(0.1, 0.3);
        assert_eq!(h.update(Vector2::new(0.0, 0.0)), 0.3);
        // Many tiny steps east accumulate against the anchor and eventually count.
        let mut x: f64 = 0.0;
        for _ in 0..9 {
            x += 0.01;
            assert_eq!(h.update(Vector2::new(x, 0.0)), 0.3);
        }
        x += 0.02;
        assert!(h.update(Vector2::new(x, 0.0)).abs() < 1e-12);
        // Zero motion keeps the heading.
        for _ in 0..10 {
            assert!(h.update(Vector2::new(x, 0.0)).abs() < 1e-12);
        }
    }
}
