//! Phase estimation (paper Sec. 4.3, eqs. 18-19): which phase of the skill the robot is at.
//!
//! `s* = argmin_s |Log_{x_d(s)}(phi_n(x_r))|^2_{Q_n(s)} + lambda (s - s_pred)^2`
//!
//! over the reference grid, then refined between grid points by a golden-section search on the
//! interval around the best grid phase (the reference interpolated along the geodesic, the
//! precision linearly). Two choices depart from eqs. (18)-(19) as printed, on purpose:
//! - The residual is weighted by the precision `Q_n(s)`, so that do-not-matter directions (the
//!   angle about a can) do not pull the phase: a robot pushed round the can keeps its phase.
//!   Eq. (18) uses the plain residual norm.
//! - The regulariser is centred on the *predicted* phase `s_pred = s_prev + dt/T` rather than on
//!   `s_prev` (eq. 19 as printed): centred on `s_prev` it stalls the phase wherever the reference
//!   moves slowly. With `lambda = 0` (or no prediction) this is eq. (18), precision-weighted.
//!
//! The regulariser keeps the estimate on the current branch of a reference that passes the same
//! place twice (a loop), where the unregularised argmin may jump to the other branch.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::coords::{Pose3, System};
use crate::error::{Error, Result};
use crate::manifold::{KnownManifold, Manifold};
use crate::skill::{Skill, Strategy, planar};

/// Settings of the phase estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhaseSettings {
    /// `lambda` of eq. (19), in units of the precision-weighted squared residual per squared
    /// phase. Default 100: a phase jump of 0.1 costs as much as a residual of one standard
    /// deviation.
    pub lambda: f64,
    /// Golden-section iterations of the refinement between grid points. Default 40 (the
    /// bracket shrinks by 0.618^40, about 4e-9, of a grid interval).
    pub refinement_iterations: usize,
}

impl Default for PhaseSettings {
    fn default() -> Self {
        Self {
            lambda: 100.0,
            refinement_iterations: 40,
        }
    }
}

impl PhaseSettings {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(Error::InvalidSetting {
                field: "phase.lambda",
                reason: format!("must be finite and non-negative, got {}", self.lambda),
            });
        }
        Ok(())
    }
}

/// One point of a reference track: the system, the reference point and the precision at a phase.
#[derive(Debug, Clone, PartialEq)]
pub struct Knot {
    /// Phase.
    pub phase: f64,
    /// The system of the residual.
    pub system: System,
    /// The reference point (ambient coordinates of the system's manifold).
    pub point: DVector<f64>,
    /// The precision (tangent coordinates at `point`).
    pub precision: DMatrix<f64>,
}

/// What a strategy tracks over phase, on a grid: the knots the controllers and the phase
/// estimate read.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// 2 (planar) or 3.
    pub dimension: usize,
    /// The knots, by increasing phase.
    pub knots: Vec<Knot>,
    manifolds: Vec<(System, KnownManifold)>,
}

impl Track {
    /// A track from knots (phases increasing, at least two). Errors on a system that does not
    /// apply to `dimension` or phases out of order.
    pub fn new(dimension: usize, knots: Vec<Knot>) -> Result<Self> {
        if knots.len() < 2 || knots.windows(2).any(|w| w[1].phase <= w[0].phase) {
            return Err(Error::InvalidSetting {
                field: "track",
                reason: "needs at least two knots with increasing phases".into(),
            });
        }
        let mut manifolds: Vec<(System, KnownManifold)> = Vec::new();
        for k in &knots {
            if !manifolds.iter().any(|(s, _)| *s == k.system) {
                manifolds.push((k.system, k.system.manifold(dimension)?));
            }
        }
        Ok(Self {
            dimension,
            knots,
            manifolds,
        })
    }

    /// The track of `strategy` on the skill's reference grid ([`Skill::target`] at each phase).
    pub fn from_skill(skill: &Skill, strategy: Strategy) -> Result<Self> {
        Self::from_skill_at(skill, strategy, &skill.precision.phase)
    }

    /// The track of `strategy` at the given phases (increasing).
    pub fn from_skill_at(skill: &Skill, strategy: Strategy, phases: &[f64]) -> Result<Self> {
        let knots = phases
            .iter()
            .map(|&s| {
                let t = skill.target(strategy, s)?;
                Ok(Knot {
                    phase: s,
                    system: t.system,
                    point: t.point,
                    precision: t.precision,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Self::new(skill.dimension, knots)
    }

    fn manifold(&self, system: System) -> &KnownManifold {
        // Every knot's system was added in `new`.
        &self
            .manifolds
            .iter()
            .find(|(s, _)| *s == system)
            .unwrap_or(&self.manifolds[0])
            .1
    }

    /// The knot at phase `s` (clamped to the track): between two knots of one system the point
    /// on the geodesic, `Exp_a(tau Log_a(b))`, and the precision `(1 - tau) Q_a + tau Q_b`
    /// (transported by the identity of tangent coordinates, a first-order approximation between
    /// close grid points); across a change of system, the nearer knot.
    pub fn at(&self, s: f64) -> Knot {
        let first = &self.knots[0];
        let last = &self.knots[self.knots.len() - 1];
        let s = s.clamp(first.phase, last.phase);
        let j = self
            .knots
            .partition_point(|k| k.phase <= s)
            .clamp(1, self.knots.len() - 1);
        let (a, b) = (&self.knots[j - 1], &self.knots[j]);
        let tau = (s - a.phase) / (b.phase - a.phase);
        if a.system != b.system {
            let mut k = if tau < 0.5 { a.clone() } else { b.clone() };
            k.phase = s;
            return k;
        }
        let m = self.manifold(a.system);
        let v: Vec<f64> = m
            .log(a.point.as_slice(), b.point.as_slice())
            .iter()
            .map(|x| x * tau)
            .collect();
        Knot {
            phase: s,
            system: a.system,
            point: DVector::from_vec(m.exp(a.point.as_slice(), &v)),
            precision: &a.precision * (1.0 - tau) + &b.precision * tau,
        }
    }

    /// `Log_{x_d}(phi_n(x))` in tangent coordinates at the knot, `None` where the knot's system
    /// cannot represent the pose.
    pub fn residual(&self, knot: &Knot, pose: &Pose3) -> Option<DVector<f64>> {
        let point = if self.dimension == 2 {
            knot.system.encode2(&planar(pose)).ok()?
        } else {
            knot.system.encode3(pose).ok()?
        };
        let m = self.manifold(knot.system);
        Some(DVector::from_vec(
            m.log_coords(knot.point.as_slice(), &point),
        ))
    }

    /// The precision-weighted squared residual `|Log_{x_d(s)}(phi_n(x))|^2_{Q(s)}` at a knot
    /// (infinite where the system cannot represent the pose).
    pub fn tracking_cost(&self, knot: &Knot, pose: &Pose3) -> f64 {
        match self.residual(knot, pose) {
            Some(e) => e.dot(&(&knot.precision * &e)),
            None => f64::INFINITY,
        }
    }
}

/// The result of a phase estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseEstimate {
    /// `s*`.
    pub phase: f64,
    /// The objective at `s*` (tracking cost plus regulariser).
    pub cost: f64,
    /// The tracking cost alone at `s*`.
    pub tracking_cost: f64,
}

/// Estimates the phase of `pose` on `track` (module docs). `predicted` is `s_prev + dt/T`;
/// `None` (or `lambda = 0`) gives the unregularised estimate of eq. (18). Errors when no knot's
/// system can represent the pose.
pub fn estimate_phase(
    track: &Track,
    pose: &Pose3,
    predicted: Option<f64>,
    settings: &PhaseSettings,
) -> Result<PhaseEstimate> {
    settings.validate()?;
    let objective = |knot: &Knot| -> (f64, f64) {
        let c = track.tracking_cost(knot, pose);
        let reg = predicted.map_or(0.0, |p| settings.lambda * (knot.phase - p).powi(2));
        (c + reg, c)
    };
    let mut best = (0, f64::INFINITY);
    for (j, k) in track.knots.iter().enumerate() {
        let (v, _) = objective(k);
        if v < best.1 {
            best = (j, v);
        }
    }
    if !best.1.is_finite() {
        return Err(Error::Unrepresentable {
            system: track.knots[0].system.name(),
            reason: "the pose cannot be expressed in any system of the track".into(),
        });
    }
    // Golden-section search on the bracket around the best knot.
    let n = track.knots.len();
    let lo = track.knots[best.0.saturating_sub(1)].phase;
    let hi = track.knots[(best.0 + 1).min(n - 1)].phase;
    let f = |s: f64| objective(&track.at(s)).0;
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..settings.refinement_iterations {
        if fc <= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    let s = 0.5 * (a + b);
    let knot = track.at(s);
    let (v, tracking) = objective(&knot);
    // The refinement never ends worse than the best knot.
    let k = &track.knots[best.0];
    if v <= best.1 {
        Ok(PhaseEstimate {
            phase: s,
            cost: v,
            tracking_cost: tracking,
        })
    } else {
        let (v, tracking) = objective(k);
        Ok(PhaseEstimate {
            phase: k.phase,
            cost: v,
            tracking_cost: tracking,
        })
    }
}
