//! Fusion of noisy circle reports (obstacle centre and radius) into one estimate per key.
//!
//! Every robot reports the obstacles it senses (`obstacle_report_t`: centre, radius, with
//! ~1-3 cm of noise per report). [`CircleFusion`] keeps, per key (the obstacle id), a
//! recursive estimate of a **static** circle: a Kalman filter with no process noise, which
//! is the running mean of the reports, with the variance of that mean (the covariance of the
//! centre is isotropic, `position_variance_m2` per axis; the radius has its own variance).
//! After `n` consistent reports of noise `σ` the variance is `σ² / n`.
//!
//! A report is *consistent* when its normalized innovation is within the gate:
//! `d² = |z_c − x_c|² / (P_c + R_c) + (z_r − x_r)² / (P_r + R_r) ≤ gate²`
//! (chi-square with 3 degrees of freedom; `gate_sigma` = 5 lets through all but ~1.5e-5 of
//! the reports of a static obstacle). An inconsistent report is not fused: it is kept as a
//! *candidate*; a second inconsistent report that agrees with the candidate (its own
//! innovation against it within the gate) confirms a **move**, and the estimate restarts
//! from the mean of the two. A single outlier therefore never moves the estimate, and a
//! real move is taken after two reports (one scan of two robots, or two scans of one).
//!
//! ```
//! use planner::fusion::{CircleFusion, FusionConfig, Update};
//! let mut f = CircleFusion::new(FusionConfig { position_std_m: 0.03, radius_std_m: 0.01, gate_sigma: 5.0 });
//! assert_eq!(f.observe(7, [1.00, 2.00], 0.50, 100), Update::New);
//! assert_eq!(f.observe(7, [1.02, 1.98], 0.51, 200), Update::Fused);
//! let e = f.get(&7).unwrap();
//! assert!((e.position_m[0] - 1.01).abs() < 1e-12 && (e.radius_m - 0.505).abs() < 1e-12);
//! assert!((e.position_variance_m2 - 0.03f64.powi(2) / 2.0).abs() < 1e-12);
//! // A single far report is an outlier; a second one where it was confirms a move.
//! assert_eq!(f.observe(7, [3.0, 2.0], 0.5, 300), Update::Outlier);
//! assert_eq!(f.get(&7).unwrap().reports, 2);
//! assert_eq!(f.observe(7, [3.01, 2.0], 0.5, 400), Update::Moved);
//! assert!((f.get(&7).unwrap().position_m[0] - 3.005).abs() < 1e-12);
//! ```

use std::collections::BTreeMap;

use crate::circle::Circle;

/// How far circle `a` reaches beyond circle `b` (largest over directions), m; negative when
/// `a` lies strictly inside `b`.
pub fn sticks_out_m(a: &Circle, b: &Circle) -> f64 {
    (a.x_m - b.x_m).hypot(a.y_m - b.y_m) + a.radius_m - b.radius_m
}

/// Whether the grid, holding `old` for an obstacle, should take `new`: at once when `new`
/// reaches beyond `old` by more than `threshold_m` (it moved or grew), but only when `old`
/// reaches beyond `new` by more than twice that for a shrink or a move inward, so the map
/// errs on the large side. Always for a first circle.
///
/// ```
/// use planner::fusion::needs_update;
/// use planner::circle::Circle;
/// let c = |x_m, radius_m| Circle { x_m, y_m: 0.0, radius_m };
/// assert!(needs_update(None, &c(0.0, 1.0), 0.025));
/// assert!(!needs_update(Some(&c(0.0, 1.0)), &c(0.02, 1.0), 0.025));
/// assert!(needs_update(Some(&c(0.0, 1.0)), &c(0.0, 1.03), 0.025));
/// assert!(!needs_update(Some(&c(0.0, 1.0)), &c(0.0, 0.96), 0.025));
/// assert!(needs_update(Some(&c(0.0, 1.0)), &c(0.0, 0.94), 0.025));
/// ```
pub fn needs_update(old: Option<&Circle>, new: &Circle, threshold_m: f64) -> bool {
    match old {
        None => true,
        Some(old) => {
            sticks_out_m(new, old) > threshold_m || sticks_out_m(old, new) > 2.0 * threshold_m
        }
    }
}

/// Noise model and gate of the fusion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionConfig {
    /// Standard deviation of a report's centre, per axis, m.
    pub position_std_m: f64,
    /// Standard deviation of a report's radius, m.
    pub radius_std_m: f64,
    /// Gate on the normalized innovation (in standard deviations).
    pub gate_sigma: f64,
}

/// The fused estimate of one circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Centre, m.
    pub position_m: [f64; 2],
    /// Radius (never below 0), m.
    pub radius_m: f64,
    /// Variance of the centre per axis (the covariance is this times the identity), m².
    pub position_variance_m2: f64,
    /// Variance of the radius, m².
    pub radius_variance_m2: f64,
    /// Reports fused since the estimate (re)started.
    pub reports: u64,
    /// Largest utime of a fused report.
    pub utime: i64,
}

/// What a report did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    /// First report of this key: the estimate is the report.
    New,
    /// Consistent with the estimate: averaged in.
    Fused,
    /// Inconsistent and unconfirmed: ignored (kept as a move candidate).
    Outlier,
    /// A second inconsistent report agreeing with the first: the estimate restarted there.
    Moved,
}

#[derive(Debug, Clone, Copy)]
struct Track {
    est: Estimate,
    candidate: Option<Estimate>,
}

/// Per-key fusion of circle reports (see the module docs).
#[derive(Debug, Clone)]
pub struct CircleFusion<K: Ord> {
    cfg: FusionConfig,
    tracks: BTreeMap<K, Track>,
}

impl FusionConfig {
    fn single(&self, position_m: [f64; 2], radius_m: f64, utime: i64) -> Estimate {
        Estimate {
            position_m,
            radius_m: radius_m.max(0.0),
            position_variance_m2: self.position_std_m.powi(2),
            radius_variance_m2: self.radius_std_m.powi(2),
            reports: 1,
            utime,
        }
    }
}

impl Estimate {
    /// Normalized squared innovation of a report against this estimate (`R` from `cfg`).
    fn innovation2(&self, cfg: &FusionConfig, position_m: [f64; 2], radius_m: f64) -> f64 {
        let dx = position_m[0] - self.position_m[0];
        let dy = position_m[1] - self.position_m[1];
        let dr = radius_m - self.radius_m;
        let sp = self.position_variance_m2 + cfg.position_std_m.powi(2);
        let sr = self.radius_variance_m2 + cfg.radius_std_m.powi(2);
        // A zero-noise model accepts only exact repeats.
        let term = |d2: f64, s: f64| {
            if s > 0.0 {
                d2 / s
            } else if d2 == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        };
        term(dx * dx + dy * dy, sp) + term(dr * dr, sr)
    }

    /// Kalman update with no process noise (a static circle).
    fn fuse(&mut self, cfg: &FusionConfig, position_m: [f64; 2], radius_m: f64, utime: i64) {
        let gain = |p: f64, r: f64| if p + r > 0.0 { p / (p + r) } else { 0.0 };
        let kp = gain(self.position_variance_m2, cfg.position_std_m.powi(2));
        let kr = gain(self.radius_variance_m2, cfg.radius_std_m.powi(2));
        for (x, z) in self.position_m.iter_mut().zip(position_m) {
            *x += kp * (z - *x);
        }
        self.radius_m = (self.radius_m + kr * (radius_m - self.radius_m)).max(0.0);
        self.position_variance_m2 *= 1.0 - kp;
        self.radius_variance_m2 *= 1.0 - kr;
        self.reports += 1;
        self.utime = self.utime.max(utime);
    }
}

impl<K: Ord> CircleFusion<K> {
    /// An empty fusion with this noise model.
    pub fn new(cfg: FusionConfig) -> Self {
        Self {
            cfg,
            tracks: BTreeMap::new(),
        }
    }

    /// Takes one report (finite values expected; the caller validates its input).
    pub fn observe(&mut self, key: K, position_m: [f64; 2], radius_m: f64, utime: i64) -> Update {
        let cfg = self.cfg;
        let gate2 = cfg.gate_sigma * cfg.gate_sigma;
        let Some(t) = self.tracks.get_mut(&key) else {
            let est = cfg.single(position_m, radius_m, utime);
            self.tracks.insert(
                key,
                Track {
                    est,
                    candidate: None,
                },
            );
            return Update::New;
        };
        if t.est.innovation2(&cfg, position_m, radius_m) <= gate2 {
            t.est.fuse(&cfg, position_m, radius_m, utime);
            t.candidate = None;
            return Update::Fused;
        }
        match &mut t.candidate {
            Some(c) if c.innovation2(&cfg, position_m, radius_m) <= gate2 => {
                c.fuse(&cfg, position_m, radius_m, utime);
                t.est = *c;
                t.candidate = None;
                Update::Moved
            }
            _ => {
                t.candidate = Some(cfg.single(position_m, radius_m, utime));
                Update::Outlier
            }
        }
    }

    /// The estimate of one key.
    pub fn get(&self, key: &K) -> Option<&Estimate> {
        self.tracks.get(key).map(|t| &t.est)
    }

    /// Every estimate, in key order.
    pub fn iter(&self) -> impl Iterator<Item = (&K, &Estimate)> {
        self.tracks.iter().map(|(k, t)| (k, &t.est))
    }

    /// Number of keys.
    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    /// Whether nothing was reported yet.
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cfg() -> FusionConfig {
        FusionConfig {
            position_std_m: 0.03,
            radius_std_m: 0.01,
            gate_sigma: 5.0,
        }
    }

    /// Approximately standard normal (sum of 12 uniforms minus 6).
    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        (0..12).map(|_| rng.gen::<f64>()).sum::<f64>() - 6.0
    }

    #[test]
    fn noise_averages_out_and_variance_shrinks() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut f = CircleFusion::new(cfg());
        let n = 400;
        for i in 0..n {
            let z = [
                5.0 + 0.03 * normal(&mut rng),
                -2.0 + 0.03 * normal(&mut rng),
            ];
            let up = f.observe(1, z, 0.6 + 0.01 * normal(&mut rng), i);
            assert!(matches!(up, Update::New | Update::Fused), "{i}: {up:?}");
        }
        let e = f.get(&1).unwrap();
        assert_eq!(e.reports, n as u64);
        // Standard error 0.03 / 20 = 1.5 mm; 4 standard errors.
        assert!((e.position_m[0] - 5.0).abs() < 0.006, "{:?}", e.position_m);
        assert!((e.position_m[1] + 2.0).abs() < 0.006, "{:?}", e.position_m);
        assert!((e.radius_m - 0.6).abs() < 0.002, "{}", e.radius_m);
        assert!((e.position_variance_m2 - 0.03f64.powi(2) / n as f64).abs() < 1e-12);
        assert!((e.radius_variance_m2 - 0.01f64.powi(2) / n as f64).abs() < 1e-12);
        assert_eq!(e.utime, n - 1);
    }

    #[test]
    fn one_outlier_is_ignored_and_a_confirmed_move_restarts() {
        let mut f = CircleFusion::new(cfg());
        for i in 0..10 {
            f.observe("a", [0.0, 0.0], 1.0, i);
        }
        assert_eq!(f.observe("a", [0.0, 1.0], 1.0, 10), Update::Outlier);
        // Back to normal: the candidate is dropped.
        assert_eq!(f.observe("a", [0.0, 0.0], 1.0, 11), Update::Fused);
        assert_eq!(f.observe("a", [0.0, 1.0], 1.0, 12), Update::Outlier);
        // A second outlier elsewhere does not confirm the first.
        assert_eq!(f.observe("a", [1.0, 0.0], 1.0, 13), Update::Outlier);
        assert_eq!(f.get(&"a").unwrap().position_m, [0.0, 0.0]);
        assert_eq!(f.observe("a", [1.0, 0.01], 1.0, 14), Update::Moved);
        let e = f.get(&"a").unwrap();
        assert_eq!((e.reports, e.utime), (2, 14));
        assert!((e.position_m[1] - 0.005).abs() < 1e-12);
        // A radius jump alone is a move too.
        assert_eq!(f.observe("a", [1.0, 0.0], 0.5, 15), Update::Outlier);
        assert_eq!(f.observe("a", [1.0, 0.0], 0.5, 16), Update::Moved);
        assert_eq!(f.len(), 1);
        assert!(!f.is_empty());
    }

    #[test]
    fn keys_are_independent_and_zero_noise_accepts_repeats() {
        let mut f = CircleFusion::new(FusionConfig {
            position_std_m: 0.0,
            radius_std_m: 0.0,
            gate_sigma: 5.0,
        });
        assert_eq!(f.observe(1, [0.0, 0.0], 1.0, 0), Update::New);
        assert_eq!(f.observe(2, [5.0, 0.0], 1.0, 0), Update::New);
        assert_eq!(f.observe(1, [0.0, 0.0], 1.0, 1), Update::Fused);
        assert_eq!(f.observe(1, [0.0, 0.1], 1.0, 2), Update::Outlier);
        let keys: Vec<_> = f.iter().map(|(k, _)| *k).collect();
        assert_eq!(keys, vec![1, 2]);
        assert_eq!(f.get(&2).unwrap().position_m, [5.0, 0.0]);
    }
}
