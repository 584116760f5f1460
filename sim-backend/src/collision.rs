//! Collision detection and response between robots (spheres), obstacles (vertical
//! cylinders), tank walls and the floor.
//!
//! Contacts are resolved inelastically: the robot is pushed out along the contact normal and
//! loses its velocity into the contact (two robots share the push and end with the same
//! normal velocity). An event is reported when a contact **starts**; a robot resting
//! against a wall produces one event, not one per step.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// What a robot hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum CollisionKind {
    /// A pillar (vertical cylinder) of the world's obstacles.
    Obstacle,
    /// Another robot (spheres touching).
    Robot,
    /// A tank wall or the floor.
    Wall,
}

/// A contact that started this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionEvent {
    /// Sim time of the step that detected it, µs.
    pub utime: i64,
    /// Robot index (for two robots, the lower index; `other_id` is the higher).
    pub robot: usize,
    /// What the robot hit.
    pub kind: CollisionKind,
    /// Obstacle id, other robot index, or -1 for a wall or the floor.
    pub other_id: i32,
    /// Penetration depth before resolution, m.
    pub depth_m: f64,
    /// Contact point (x, y) in the world frame, m.
    pub position_in_world_m: Vector2<f64>,
}

/// Identity of an ongoing contact, for onset detection. Ordered, so contact lists are
/// compared deterministically.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct ContactKey {
    /// Robot index (for two robots, the lower one).
    pub robot: usize,
    /// What the robot touches.
    pub kind: CollisionKind,
    /// Obstacle id, other robot index, or wall number (0 x-min, 1 x-max, 2 y-min, 3 y-max, 4 floor).
    pub other: i64,
}

/// The horizontal extent of the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Bounds {
    /// A rectangular tank with walls.
    Tank {
        /// Lower-left corner (x, y), m.
        min_in_world_m: [f64; 2],
        /// Upper-right corner (x, y), m.
        max_in_world_m: [f64; 2],
    },
    /// No walls.
    OpenWater,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds::Tank {
            min_in_world_m: [-5.0, -5.0],
            max_in_world_m: [15.0, 15.0],
        }
    }
}

/// A detected contact with its resolution data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Who touches what.
    pub key: ContactKey,
    /// Penetration depth, m (> 0).
    pub depth_m: f64,
    /// Unit normal pointing from the obstacle/wall into the robot; for two robots, from
    /// `key.robot` towards the other.
    pub normal: Vector3<f64>,
    /// Contact point (x, y) in the world frame, m (for the floor, under the robot's centre).
    pub point_in_world_m: Vector2<f64>,
}

/// Robot sphere vs vertical cylinder (2D): the contact, if they overlap.
///
/// ```
/// use sim_backend::collision::robot_obstacle;
/// use nalgebra::{Vector2, Vector3};
/// let c = robot_obstacle(&Vector3::new(0.9, 0.0, -1.0), 0.2, &Vector2::zeros(), 0.8).unwrap();
/// assert!((c.0 - 0.1).abs() < 1e-12);
/// assert!(robot_obstacle(&Vector3::new(1.1, 0.0, -1.0), 0.2, &Vector2::zeros(), 0.8).is_none());
/// ```
pub fn robot_obstacle(
    p: &Vector3<f64>,
    robot_radius_m: f64,
    center: &Vector2<f64>,
    radius_m: f64,
) -> Option<(f64, Vector3<f64>, Vector2<f64>)> {
    let d = p.xy() - center;
    let dist = d.norm();
    let depth = robot_radius_m + radius_m - dist;
    if depth <= 0.0 {
        return None;
    }
    let n2 = if dist > 1e-12 { d / dist } else { Vector2::x() };
    let point = center + n2 * radius_m;
    Some((depth, Vector3::new(n2.x, n2.y, 0.0), point))
}

/// Two robot spheres: depth and unit normal from `a` to `b`, if they overlap.
pub fn robot_robot(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    radius_m: f64,
) -> Option<(f64, Vector3<f64>)> {
    let d = b - a;
    let dist2 = d.norm_squared();
    let reach = 2.0 * radius_m;
    if dist2 >= reach * reach {
        return None;
    }
    let dist = dist2.sqrt();
    let n = if dist > 1e-12 { d / dist } else { Vector3::x() };
    Some((reach - dist, n))
}

/// Contacts of one robot with the tank walls and the floor, appended to `out`.
pub fn robot_walls(
    robot: usize,
    p: &Vector3<f64>,
    radius_m: f64,
    bounds: &Bounds,
    floor_z_m: Option<f64>,
    out: &mut Vec<Contact>,
) {
    if let Bounds::Tank {
        min_in_world_m,
        max_in_world_m,
    } = bounds
    {
        let walls = [
            (0, min_in_world_m[0] + radius_m - p.x, Vector3::x()),
            (1, p.x - (max_in_world_m[0] - radius_m), -Vector3::x()),
            (2, min_in_world_m[1] + radius_m - p.y, Vector3::y()),
            (3, p.y - (max_in_world_m[1] - radius_m), -Vector3::y()),
        ];
        for (id, depth, normal) in walls {
            if depth > 0.0 {
                let point = p.xy() - normal.xy() * radius_m;
                out.push(Contact {
                    key: ContactKey {
                        robot,
                        kind: CollisionKind::Wall,
                        other: id,
                    },
                    depth_m: depth,
                    normal,
                    point_in_world_m: point,
                });
            }
        }
    }
    if let Some(floor) = floor_z_m {
        let depth = floor + radius_m - p.z;
        if depth > 0.0 {
            out.push(Contact {
                key: ContactKey {
                    robot,
                    kind: CollisionKind::Wall,
                    other: 4,
                },
                depth_m: depth,
                normal: Vector3::z(),
                point_in_world_m: p.xy(),
            });
        }
    }
}

/// Pushes a robot out of a static contact and removes its velocity into it.
pub fn resolve_static(p: &mut Vector3<f64>, v: &mut Vector3<f64>, c: &Contact) {
    *p += c.normal * c.depth_m;
    let vn = v.dot(&c.normal);
    if vn < 0.0 {
        *v -= c.normal * vn;
    }
}

/// Separates two equal-mass robots; `n` points from a to b.
pub fn resolve_pair(
    pa: &mut Vector3<f64>,
    va: &mut Vector3<f64>,
    pb: &mut Vector3<f64>,
    vb: &mut Vector3<f64>,
    depth_m: f64,
    n: &Vector3<f64>,
) {
    *pa -= n * (0.5 * depth_m);
    *pb += n * (0.5 * depth_m);
    let approach = (*va - *vb).dot(n);
    if approach > 0.0 {
        // Perfectly inelastic along n: both end with the mean normal velocity.
        *va -= n * (0.5 * approach);
        *vb += n * (0.5 * approach);
    }
}

/// Keys in `current` that are not in `previous` (both sorted).
pub fn new_contacts<'a>(
    previous: &'a [ContactKey],
    current: &'a [Contact],
) -> impl Iterator<Item = &'a Contact> + 'a {
    current
        .iter()
        .filter(move |c| previous.binary_search(&c.key).is_err())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_touching_and_apart() {
        let a = Vector3::new(0.0, 0.0, -1.0);
        assert!(robot_robot(&a, &Vector3::new(0.41, 0.0, -1.0), 0.2).is_none());
        let (d, n) = robot_robot(&a, &Vector3::new(0.3, 0.0, -1.0), 0.2).unwrap();
        assert!((d - 0.1).abs() < 1e-12);
        assert_eq!(n, Vector3::x());
        // vertical separation counts: spheres, not discs
        assert!(robot_robot(&a, &Vector3::new(0.3, 0.0, -0.5), 0.2).is_none());
    }

    #[test]
    fn walls_and_floor() {
        let b = Bounds::Tank {
            min_in_world_m: [0.0, 0.0],
            max_in_world_m: [10.0, 5.0],
        };
        let mut out = Vec::new();
        robot_walls(
            3,
            &Vector3::new(0.1, 4.9, -1.9),
            0.2,
            &b,
            Some(-2.0),
            &mut out,
        );
        let ids: Vec<i64> = out.iter().map(|c| c.key.other).collect();
        assert_eq!(ids, vec![0, 3, 4]);
        assert!((out[0].depth_m - 0.1).abs() < 1e-12);
        out.clear();
        robot_walls(
            3,
            &Vector3::new(5.0, 2.0, -1.0),
            0.2,
            &Bounds::OpenWater,
            None,
            &mut out,
        );
        assert!(out.is_empty());
    }

    #[test]
    fn static_resolution_removes_inward_velocity() {
        let mut p = Vector3::new(0.9, 0.0, -1.0);
        let mut v = Vector3::new(-0.3, 0.2, 0.0);
        let (depth, normal, point) = robot_obstacle(&p, 0.2, &Vector2::zeros(), 0.8).unwrap();
        let c = Contact {
            key: ContactKey {
                robot: 0,
                kind: CollisionKind::Obstacle,
                other: 1,
            },
            depth_m: depth,
            normal,
            point_in_world_m: point,
        };
        resolve_static(&mut p, &mut v, &c);
        assert!((p.x - 1.0).abs() < 1e-12);
        assert_eq!(v, Vector3::new(0.0, 0.2, 0.0));
    }

    #[test]
    fn pair_resolution_conserves_momentum() {
        let (mut pa, mut pb) = (Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.3, 0.0, 0.0));
        let (mut va, mut vb) = (Vector3::new(0.2, 0.1, 0.0), Vector3::new(-0.1, 0.0, 0.0));
        let before = va + vb;
        let (d, n) = robot_robot(&pa, &pb, 0.2).unwrap();
        resolve_pair(&mut pa, &mut va, &mut pb, &mut vb, d, &n);
        assert!(((va + vb) - before).norm() < 1e-12);
        assert!(((pb - pa).norm() - 0.4).abs() < 1e-12);
        assert!((va.x - vb.x).abs() < 1e-12);
    }
}
