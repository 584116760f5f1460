//! Formation modes, when to switch between them, ranks and their shifting, and the ordered
//! release of followers at the V -> line switch.
//!
//! ```text
//!  FORMING --(formed, or forming timeout; no obstacle near)--> V
//!  FORMING --(formed, obstacle near)-------------------------> LINE
//!  V ------(obstacle within switch distance of the team or the path ahead)--> LINE
//!  LINE ---(switch_back enabled and no obstacle near for clear_time)--------> V
//!  V / LINE --(virtual or real leader within goal tolerance)----------------> DONE
//! ```

use std::collections::BTreeMap;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// The formation's mode (codes match `formation_state_t.MODE_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Robots move to their slots around a stationary virtual leader.
    Forming,
    /// V / triangle around a moving virtual leader.
    V,
    /// Line behind a real leader that follows the planner's path.
    Line,
    /// The goal is reached.
    Done,
}

impl Mode {
    /// The `formation_state_t.MODE_*` code.
    pub fn code(self) -> i8 {
        match self {
            Mode::Forming => 0,
            Mode::V => 1,
            Mode::Line => 2,
            Mode::Done => 3,
        }
    }
}

/// Mode-switching parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModeConfig {
    /// An obstacle whose edge is within this distance of a robot, the virtual leader or the
    /// path ahead triggers line mode, m.
    pub switch_distance_m: f64,
    /// How much of the path ahead of the virtual leader is checked, m.
    pub lookahead_m: f64,
    /// Switch back to V after `clear_time_s` without an obstacle near (the paper never does).
    pub switch_back: bool,
    /// Time without a near obstacle before switching back, s.
    pub clear_time_s: f64,
    /// The team is formed when every robot is within this distance of its slot, m.
    pub forming_tolerance_m: f64,
    /// Stop waiting for stragglers after this long in FORMING, s.
    pub forming_timeout_s: f64,
    /// At the V -> line switch, a follower starts once its predecessor has moved this far, m.
    pub release_distance_m: f64,
}

impl Default for ModeConfig {
    fn default() -> Self {
        ModeConfig {
            switch_distance_m: 3.0,
            lookahead_m: 5.0,
            switch_back: false,
            clear_time_s: 10.0,
            forming_tolerance_m: 0.3,
            forming_timeout_s: 60.0,
            release_distance_m: 0.4,
        }
    }
}

/// A circular obstacle known to the formation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre, world frame, m.
    pub center_m: Vector2<f64>,
    /// Radius, m.
    pub radius_m: f64,
}

/// The first obstacle (by id) whose edge is within `distance_m` of any of `points_m` or of the
/// polyline `path_ahead_m`.
///
/// ```
/// use formation::mode::{obstacle_near, Obstacle};
/// use nalgebra::Vector2;
/// let obs = [(7, Obstacle { center_m: Vector2::new(10.0, 1.0), radius_m: 0.5 })];
/// let path = [Vector2::new(0.0, 0.0), Vector2::new(20.0, 0.0)];
/// assert_eq!(obstacle_near(obs.iter().map(|(i, o)| (*i, o)), &[Vector2::zeros()], &path, 1.0), Some(7));
/// assert_eq!(obstacle_near(obs.iter().map(|(i, o)| (*i, o)), &[Vector2::zeros()], &path[..1], 1.0), None);
/// ```
pub fn obstacle_near<'a, I>(
    obstacles: I,
    points_m: &[Vector2<f64>],
    path_ahead_m: &[Vector2<f64>],
    distance_m: f64,
) -> Option<i32>
where
    I: IntoIterator<Item = (i32, &'a Obstacle)>,
{
    for (id, o) in obstacles {
        let reach = distance_m + o.radius_m.max(0.0);
        let near_point = points_m.iter().any(|p| (p - o.center_m).norm() <= reach);
        let near_path = path_ahead_m.len() >= 2
            && crate::polyline::closest_point(path_ahead_m, &o.center_m)
                .is_some_and(|c| c.distance_m <= reach);
        if near_point || near_path {
            return Some(id);
        }
    }
    None
}

/// What the mode machine needs to know at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeInputs {
    /// Every healthy robot is within the forming tolerance of its slot.
    pub formed: bool,
    /// A near obstacle (its id), if any.
    pub obstacle_near: Option<i32>,
    /// The (virtual or real) leader is within the goal tolerance.
    pub at_goal: bool,
}

/// A change of mode, with the reason to publish.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// Mode before.
    pub from: Mode,
    /// Mode after.
    pub to: Mode,
    /// Human-readable reason.
    pub reason: String,
}

/// The mode state machine (time in message utimes).
#[derive(Debug, Clone)]
pub struct ModeMachine {
    mode: Mode,
    entered_utime: i64,
    last_obstacle_utime: Option<i64>,
    cfg: ModeConfig,
}

impl ModeMachine {
    /// A machine in FORMING since `now_utime`.
    pub fn new(cfg: ModeConfig, now_utime: i64) -> Self {
        ModeMachine {
            mode: Mode::Forming,
            entered_utime: now_utime,
            last_obstacle_utime: None,
            cfg,
        }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Advance at `now_utime`; returns the transition taken, if any.
    pub fn update(&mut self, now_utime: i64, inputs: &ModeInputs) -> Option<Transition> {
        if inputs.obstacle_near.is_some() {
            self.last_obstacle_utime = Some(now_utime);
        }
        let us = |s: f64| (s * 1e6).round() as i64;
        let next = match self.mode {
            Mode::Forming => {
                let timed_out =
                    now_utime.saturating_sub(self.entered_utime) >= us(self.cfg.forming_timeout_s);
                if inputs.formed || timed_out {
                    let why = if inputs.formed {
                        "formed"
                    } else {
                        "forming timeout"
                    };
                    match inputs.obstacle_near {
                        Some(id) => Some((Mode::Line, format!("{why}; obstacle {id} near"))),
                        None => Some((Mode::V, format!("{why}; open water"))),
                    }
                } else {
                    None
                }
            }
            Mode::V => {
                if inputs.at_goal {
                    Some((Mode::Done, "virtual leader at goal".to_string()))
                } else {
                    inputs
                        .obstacle_near
                        .map(|id| (Mode::Line, format!("obstacle {id} near: switching to line")))
                }
            }
            Mode::Line => {
                if inputs.at_goal {
                    Some((Mode::Done, "leader at goal".to_string()))
                } else if self.cfg.switch_back
                    && inputs.obstacle_near.is_none()
                    && now_utime
                        .saturating_sub(self.last_obstacle_utime.unwrap_or(self.entered_utime))
                        >= us(self.cfg.clear_time_s)
                    && now_utime.saturating_sub(self.entered_utime) >= us(self.cfg.clear_time_s)
                {
                    Some((Mode::V, "clear of obstacles: back to V".to_string()))
                } else {
                    None
                }
            }
            Mode::Done => None,
        };
        let (to, reason) = next?;
        let t = Transition {
            from: self.mode,
            to,
            reason,
        };
        self.mode = to;
        self.entered_utime = now_utime;
        Some(t)
    }
}

/// The rank order of the team: healthy robots first (`[0]` leads), faulty robots after them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ranks {
    healthy: Vec<i32>,
    faulty: Vec<i32>,
}

impl Ranks {
    /// Ranks in the given order, all healthy.
    pub fn new(ids: Vec<i32>) -> Self {
        Ranks {
            healthy: ids,
            faulty: Vec::new(),
        }
    }

    /// Healthy robots in rank order.
    pub fn healthy(&self) -> &[i32] {
        &self.healthy
    }

    /// Robots taken out of the formation, in the order they failed.
    pub fn faulty(&self) -> &[i32] {
        &self.faulty
    }

    /// All robots: healthy in rank order, then faulty.
    pub fn all(&self) -> impl Iterator<Item = i32> + '_ {
        self.healthy.iter().chain(self.faulty.iter()).copied()
    }

    /// Rank of `id` among the healthy robots.
    pub fn rank_of(&self, id: i32) -> Option<usize> {
        self.healthy.iter().position(|&r| r == id)
    }

    /// The healthy robot just ahead of `id`.
    pub fn predecessor_of(&self, id: i32) -> Option<i32> {
        let r = self.rank_of(id)?;
        r.checked_sub(1).and_then(|p| self.healthy.get(p).copied())
    }

    /// Brings a faulty `id` back at the end of the healthy ranks (a robot that recovered).
    /// Returns false if `id` was not faulty.
    pub fn rejoin(&mut self, id: i32) -> bool {
        match self.faulty.iter().position(|&r| r == id) {
            Some(k) => {
                self.faulty.remove(k);
                self.healthy.push(id);
                true
            }
            None => false,
        }
    }

    /// Take `id` out of the chain: everyone behind it moves up one rank (F(i) <- F(i+1)), so
    /// when the leader fails follower 1 leads. Returns false if `id` was not healthy.
    pub fn mark_faulty(&mut self, id: i32) -> bool {
        match self.rank_of(id) {
            Some(r) => {
                self.healthy.remove(r);
                self.faulty.push(id);
                true
            }
            None => false,
        }
    }
}

/// Ordered start of the followers after a V -> line switch: the new leader goes first; each
/// follower holds until its predecessor has started *and* moved `release_distance_m` from where
/// it was at the switch.
#[derive(Debug, Clone, Default)]
pub struct ReleaseSchedule {
    start_m: BTreeMap<i32, Vector2<f64>>,
    released: BTreeMap<i32, bool>,
}

impl ReleaseSchedule {
    /// Begin a switch with the robots at `positions_m`; only `leader` is released.
    pub fn begin(&mut self, leader: i32, positions_m: &BTreeMap<i32, Vector2<f64>>) {
        self.start_m = positions_m.clone();
        self.released = positions_m.keys().map(|&id| (id, id == leader)).collect();
        self.released.insert(leader, true);
    }

    /// Release whoever may go now; returns true when everyone in `ranks` is released.
    pub fn update(
        &mut self,
        ranks: &Ranks,
        positions_m: &BTreeMap<i32, Vector2<f64>>,
        release_distance_m: f64,
    ) -> bool {
        if let Some(&leader) = ranks.healthy().first() {
            self.released.insert(leader, true);
        }
        for w in ranks.healthy().windows(2) {
            let (pred, me) = (w[0], w[1]);
            if self.is_released(me) {
                continue;
            }
            let moved = match (self.start_m.get(&pred), positions_m.get(&pred)) {
                (Some(s), Some(p)) => (p - s).norm() >= release_distance_m,
                _ => true,
            };
            if self.is_released(pred) && moved {
                self.released.insert(me, true);
            }
        }
        ranks.healthy().iter().all(|&id| self.is_released(id))
    }

    /// Whether `id` may move. Robots the schedule never saw are released.
    pub fn is_released(&self, id: i32) -> bool {
        self.released.get(&id).copied().unwrap_or(true)
    }

    /// Release everyone (e.g. after a fault re-link).
    pub fn release_all(&mut self) {
        for v in self.released.values_mut() {
            *v = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000;

    fn inputs(formed: bool, obstacle: Option<i32>, at_goal: bool) -> ModeInputs {
        ModeInputs {
            formed,
            obstacle_near: obstacle,
            at_goal,
        }
    }

    #[test]
    fn forming_then_v_then_line_then_done() {
        let mut m = ModeMachine::new(ModeConfig::default(), 0);
        assert_eq!(m.update(S, &inputs(false, None, false)), None);
        assert_eq!(
            m.update(2 * S, &inputs(true, None, false)).unwrap().to,
            Mode::V
        );
        assert_eq!(m.update(3 * S, &inputs(true, None, false)), None);
        let t = m.update(4 * S, &inputs(true, Some(3), false)).unwrap();
        assert_eq!((t.from, t.to), (Mode::V, Mode::Line));
        assert!(t.reason.contains("obstacle 3"));
        // No switch back by default, however long it is clear.
        assert_eq!(m.update(400 * S, &inputs(true, None, false)), None);
        assert_eq!(
            m.update(401 * S, &inputs(true, None, true)).unwrap().to,
            Mode::Done
        );
        assert_eq!(m.update(402 * S, &inputs(true, Some(1), false)), None);
    }

    #[test]
    fn switch_back_after_clear_time_only() {
        let cfg = ModeConfig {
            switch_back: true,
            clear_time_s: 10.0,
            ..ModeConfig::default()
        };
        let mut m = ModeMachine::new(cfg, 0);
        m.update(0, &inputs(true, None, false));
        m.update(S, &inputs(true, Some(1), false));
        assert_eq!(m.mode(), Mode::Line);
        m.update(5 * S, &inputs(true, Some(1), false)); // still near at 5 s
        assert_eq!(m.update(14 * S, &inputs(true, None, false)), None);
        assert_eq!(
            m.update(15 * S, &inputs(true, None, false)).unwrap().to,
            Mode::V
        );
    }

    #[test]
    fn forming_times_out() {
        let mut m = ModeMachine::new(ModeConfig::default(), 0);
        assert_eq!(m.update(59 * S, &inputs(false, None, false)), None);
        let t = m.update(60 * S, &inputs(false, Some(2), false)).unwrap();
        assert_eq!(t.to, Mode::Line);
        assert!(t.reason.contains("timeout"));
    }

    #[test]
    fn rank_shift_on_fault() {
        let mut r = Ranks::new(vec![4, 7, 1, 9]);
        assert!(r.mark_faulty(4));
        assert_eq!(r.healthy(), &[7, 1, 9]);
        assert!(r.mark_faulty(1));
        assert_eq!(r.healthy(), &[7, 9]);
        assert_eq!(r.predecessor_of(9), Some(7));
        assert_eq!(r.all().collect::<Vec<_>>(), vec![7, 9, 4, 1]);
        assert!(!r.mark_faulty(1));
    }

    #[test]
    fn release_is_ordered() {
        let ranks = Ranks::new(vec![0, 1, 2]);
        let mut pos: BTreeMap<i32, Vector2<f64>> = [
            (0, Vector2::new(0.0, 0.0)),
            (1, Vector2::new(-1.0, 1.0)),
            (2, Vector2::new(-1.0, -1.0)),
        ]
        .into();
        let mut s = ReleaseSchedule::default();
        s.begin(0, &pos);
        assert!(!s.update(&ranks, &pos, 0.4));
        assert!(s.is_released(0) && !s.is_released(1) && !s.is_released(2));
        pos.insert(0, Vector2::new(0.5, 0.0));
        assert!(!s.update(&ranks, &pos, 0.4));
        assert!(s.is_released(1) && !s.is_released(2));
        pos.insert(1, Vector2::new(-0.5, 0.8));
        assert!(s.update(&ranks, &pos, 0.4));
    }
}
