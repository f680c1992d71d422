//! Phase estimation (paper Sec. 4.3, eqs. 18-19): which phase of the skill the robot is at.
//!
//! `s* = argmin_s |Log_{x_d(s)}(phi_n(x_r))|^2_{Q_n(s)} + lambda (s - s_pred)^2`
//!
//! over the reference grid, then refined between grid points. The grid scan visits the knots
//! outwards from `s_pred` and stops in each direction once the regulariser alone exceeds the best
//! objective found (the tracking cost is non-negative, so no knot further out can win): near the
//! reference a step reads a handful of knots, not the whole grid. The refinement works on the
//! two intervals next to the best knot `a`, with its neighbour `b` (either side): along the
//! geodesic `x_d(tau) = Exp_a(tau v)`, `v = Log_a(b)` (precomputed per knot and side), the
//! residual is to first order `e(tau) = Log_a(x) - tau v` (exact for a pose on the reference),
//! the precision `(1 - tau) Q_a + tau Q_b`, so the objective is the cubic
//!
//! `f(tau) = (1 - tau) |e(tau)|^2_{Q_a} + tau |e(tau)|^2_{Q_b} + lambda (s_a + tau (s_b - s_a) - s_pred)^2`,
//!
//! (an interval across a change of system is refined from its earlier knot, in whose system
//! [`Track::at`] runs its reference, with that knot's precision) minimised on `[0, 1]` by
//! golden-section search on its coefficients (six quadratic forms per
//! side, no further manifold maps). `f(0)` is the knot's exact objective, so the refinement never
//! ends worse than the grid. Two choices depart from eqs. (18)-(19) as printed, on purpose:
//! - The residual is weighted by the precision `Q_n(s)`, so that do-not-matter directions (the
//!   angle about a can) do not pull the phase: a robot pushed round the can keeps its phase.
//!   Eq. (18) uses the plain residual norm.
//! - The regulariser is centred on the *predicted* phase `s_pred = s_prev + dt/T` rather than on
//!   `s_prev` (eq. 19 as printed): centred on `s_prev` it stalls the phase wherever the reference
//!   moves slowly. With `lambda = 0` (or no prediction) this is eq. (18), precision-weighted.
//!
//! Where the optimal strategy hands over between systems, the track has one part per selected
//! system ([`Track::parts`]) and the tracking cost is the sum of the parts' costs at the same
//! phase, each in its own system with its own stages' precisions (eq. 20 kept per system); the
//! scan and the refinement above run on that sum.
//!
//! The regulariser keeps the estimate on the current branch of a reference that passes the same
//! place twice (a loop), where the unregularised argmin may jump to the other branch.

use crate::error::{Error, Result, SettingsError};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::coords::{Dimension, Pose3, System};
use crate::manifold::{KnownManifold, Manifold};
use crate::skill::{Skill, Strategy, planar};
use crate::stats::golden_section;

/// Settings of the phase estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhaseSettings {
    /// `lambda` of eq. (19), in units of the precision-weighted squared residual per squared
    /// phase. Default 1e6: a departure of 0.001 from the predicted phase (a quarter of one 10 ms
    /// step of a 4 s skill) costs as much as a residual of one standard deviation. Much weaker
    /// (1e2, 1e4) and the phase follows the arm's lag behind its command instead of the skill's
    /// clock: on the chips can, trials of the optimal strategy then end with the phase near 0.5
    /// after 1.5 T (2 of 10 succeed at 1e4, 7 of 10 at 1e6; `tests/integration/replay.rs`).
    /// Stronger, the phase runs on the clock: it no longer stalls where the arm lags or the
    /// system changes to a more precise one, but a push round the can is partly pulled back in
    /// the last stage. Optimal successes in 50 trials (`geomimic replay --trials 50 --settings`
    /// with `[phase] lambda = ...`, seed 0): chips can 38 at 1e6, 45 at 1e8; bowl 28, 36;
    /// baseball 3, 19; at 1e8 the hand pushed 0.76 rad round the can ends only 0.24 rad round
    /// (`tests/integration/replay.rs` requires half).
    pub lambda: f64,
    /// Golden-section iterations of the refinement between grid points. Default 40 (the
    /// bracket shrinks by 0.618^40, about 4e-9, of a grid interval; each iteration evaluates a
    /// cubic, a few flops).
    pub refinement_iterations: usize,
}

impl Default for PhaseSettings {
    fn default() -> Self {
        Self {
            lambda: 1e6,
            refinement_iterations: 40,
        }
    }
}

impl PhaseSettings {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(SettingsError::Invalid {
                field: "phase.lambda",
                reason: format!("must be finite and non-negative, got {}", self.lambda),
            }
            .into());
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
    pub dimension: Dimension,
    /// The knots, by increasing phase.
    pub knots: Vec<Knot>,
    manifolds: Vec<(System, KnownManifold)>,
    /// `Log_{k_j}(k_{j+1})` in tangent coordinates at knot `j` (`None` across a change of
    /// system or at the last knot).
    forward: Vec<Option<Tangent>>,
    /// `Log_{k_j}(k_{j-1})` (`None` across a change of system or at the first knot).
    backward: Vec<Option<Tangent>>,
    /// Where the strategy's cost is a sum of terms in different systems (the hand-over at a
    /// switch, [`Skill::handover_terms`](crate::skill::Skill::handover_terms)): one
    /// single-system track per term, on this track's phases; see [`Track::parts`]. Empty
    /// otherwise.
    parts: Vec<Track>,
}

/// The most terms a track's cost has (one per candidate system).
const MAX_PARTS: usize = 6;

/// A point of the reference between knots (see [`Track::reference`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reference {
    /// The phase (clamped to the track).
    pub phase: f64,
    /// The system of the residual.
    pub system: System,
    /// The point (first `ambient_dim` values).
    pub point: Ambient,
    /// The knots whose precisions are blended, `(1 - weight) Q_lo + weight Q_hi`.
    pub lo: usize,
    /// See `lo`.
    pub hi: usize,
    /// See `lo`.
    pub weight: f64,
}

/// The largest ambient dimension of a system's manifold (3-D cylindrical and spherical).
const MAX_AMBIENT: usize = 8;
/// The largest tangent dimension (3-D poses).
const MAX_TANGENT: usize = 6;

/// A point of a system's manifold on the stack (the first `ambient_dim` values are used).
pub(crate) type Ambient = [f64; MAX_AMBIENT];
/// Tangent coordinates on the stack (the first `dim` values are used).
type Tangent = [f64; MAX_TANGENT];

/// `e^T Q e` for the first `Q.nrows()` values of `e`, without allocation.
pub(crate) fn quadratic_form(q: &DMatrix<f64>, e: &[f64]) -> f64 {
    bilinear_form(q, e, e)
}

/// `u^T Q v` for the first `Q.nrows()` values of `u` and `v`, without allocation.
fn bilinear_form(q: &DMatrix<f64>, u: &[f64], v: &[f64]) -> f64 {
    let d = q.nrows();
    let mut sum = 0.0;
    for j in 0..d {
        let mut col = 0.0;
        for i in 0..d {
            col += q[(i, j)] * u[i];
        }
        sum += col * v[j];
    }
    sum
}

impl Track {
    /// A track from knots (phases increasing, at least two). Errors on a system that does not
    /// apply to `dimension` or phases out of order.
    pub fn new(dimension: Dimension, knots: Vec<Knot>) -> Result<Self> {
        if knots.len() < 2 || knots.windows(2).any(|w| w[1].phase <= w[0].phase) {
            return Err(SettingsError::Invalid {
                field: "track",
                reason: "needs at least two knots with increasing phases".into(),
            }
            .into());
        }
        let mut manifolds: Vec<(System, KnownManifold)> = Vec::new();
        for k in &knots {
            if !manifolds.iter().any(|(s, _)| *s == k.system) {
                manifolds.push((k.system, k.system.manifold(dimension)?));
            }
        }
        let mut track = Self {
            dimension,
            knots,
            manifolds,
            forward: Vec::new(),
            backward: Vec::new(),
            parts: Vec::new(),
        };
        let n = track.knots.len();
        // Across a change of system the neighbour's pose is expressed in this knot's system
        // (`None` where it cannot be).
        let chord = |a: usize, b: usize| -> Option<Tangent> {
            let (ka, kb) = (&track.knots[a], &track.knots[b]);
            let x = if ka.system == kb.system {
                let mut x = [0.0; MAX_AMBIENT];
                x[..kb.point.len()].copy_from_slice(kb.point.as_slice());
                x
            } else {
                let pose = track.decode(kb.system, kb.point.as_slice())?;
                track.encode(ka.system, &pose)?
            };
            Some(track.log_coords(ka.system, ka.point.as_slice(), &x))
        };
        let forward = (0..n)
            .map(|j| if j + 1 < n { chord(j, j + 1) } else { None })
            .collect();
        // Backwards only within a system: across a switch the interval's reference is the
        // forward geodesic in the earlier knot's system.
        let backward = (0..n)
            .map(|j| {
                let same = j > 0 && track.knots[j - 1].system == track.knots[j].system;
                if same { chord(j, j - 1) } else { None }
            })
            .collect();
        track.forward = forward;
        track.backward = backward;
        Ok(track)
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
        let mut track = Self::new(skill.dimension, knots)?;
        let systems = skill.selected_systems();
        if strategy == Strategy::Optimal && systems.len() > 1 {
            let mut parts: Vec<Vec<Knot>> = vec![Vec::with_capacity(phases.len()); systems.len()];
            for &s in phases {
                for (part, term) in parts.iter_mut().zip(skill.handover_terms(s)?) {
                    part.push(Knot {
                        phase: s,
                        system: term.system,
                        point: term.point,
                        precision: term.precision,
                    });
                }
            }
            track.parts = parts
                .into_iter()
                .map(|knots| Self::new(skill.dimension, knots))
                .collect::<Result<_>>()?;
        }
        Ok(track)
    }

    /// The terms of the track's cost: `|Log_{x_d(s)}(phi_n(x))|^2_{Q(s)}` is summed over these
    /// single-system tracks, which share this track's phases. For the `optimal` strategy of a
    /// skill whose stages select several systems, one per selected system
    /// ([`Skill::handover_terms`](crate::skill::Skill::handover_terms)): the phase estimate
    /// and the manifold LQR combine them, so that a switch is a hand-over. Otherwise the track
    /// itself, whose knots (one system each, switching at `argmax_i h_i`) are also what the
    /// figures draw and the records name.
    pub fn parts(&self) -> &[Track] {
        if self.parts.is_empty() {
            std::slice::from_ref(self)
        } else {
            &self.parts
        }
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
    /// close grid points). Across a change of system the geodesic runs in `a`'s system to
    /// `b`'s pose expressed in it, with `a`'s precision, so that the reference moves
    /// continuously through the switch (were it to hold `a`'s point, a phase-driven command
    /// would stay there and the phase, which follows the arm, would never cross the switch);
    /// where `b`'s pose cannot be expressed in `a`'s system, the next knot.
    pub fn at(&self, s: f64) -> Knot {
        let r = self.reference(s);
        let (a, b) = (&self.knots[r.lo], &self.knots[r.hi]);
        Knot {
            phase: r.phase,
            system: r.system,
            point: DVector::from_column_slice(&r.point[..a.point.len()]),
            precision: if r.hi == r.lo {
                a.precision.clone()
            } else {
                &a.precision * (1.0 - r.weight) + &b.precision * r.weight
            },
        }
    }

    /// [`Track::at`] without allocation: the point on the stack, the precision as two knots
    /// and a weight.
    pub(crate) fn reference(&self, s: f64) -> Reference {
        let first = &self.knots[0];
        let last = &self.knots[self.knots.len() - 1];
        let s = s.clamp(first.phase, last.phase);
        let j = self
            .knots
            .partition_point(|k| k.phase <= s)
            .clamp(1, self.knots.len() - 1);
        let (a, b) = (&self.knots[j - 1], &self.knots[j]);
        let tau = (s - a.phase) / (b.phase - a.phase);
        let Some(chord) = &self.forward[j - 1] else {
            let near = if tau <= 0.0 { j - 1 } else { j };
            let k = &self.knots[near];
            let mut point = [0.0; MAX_AMBIENT];
            point[..k.point.len()].copy_from_slice(k.point.as_slice());
            return Reference {
                phase: s,
                system: k.system,
                point,
                lo: near,
                hi: near,
                weight: 0.0,
            };
        };
        let c: Tangent = std::array::from_fn(|i| chord[i] * tau);
        let point = self.exp_coords(a.system, a.point.as_slice(), &c);
        // Across a change of system the precision stays the one of `a`'s system.
        let (hi, weight) = if a.system == b.system {
            (j, tau)
        } else {
            (j - 1, 0.0)
        };
        Reference {
            phase: s,
            system: a.system,
            point,
            lo: j - 1,
            hi,
            weight,
        }
    }

    /// `|e|^2_{Q(s)}` at a [`Reference`]: `(1 - w) e^T Q_lo e + w e^T Q_hi e`.
    pub(crate) fn weighted(&self, r: &Reference, e: &[f64]) -> f64 {
        let a = quadratic_form(&self.knots[r.lo].precision, e);
        if r.hi == r.lo || r.weight == 0.0 {
            a
        } else {
            (1.0 - r.weight) * a + r.weight * quadratic_form(&self.knots[r.hi].precision, e)
        }
    }

    /// `Log_{r}(phi_n(x))` in tangent coordinates at the reference, on the stack.
    pub(crate) fn reference_residual(&self, r: &Reference, pose: &Pose3) -> Option<Tangent> {
        let x = self.encode(r.system, pose)?;
        Some(self.log_coords(r.system, &r.point, &x))
    }

    /// `phi_n^-1(point)` as a 3-D pose (planar poses in `z = 0`, turned about `z`).
    fn decode(&self, system: System, point: &[f64]) -> Option<Pose3> {
        system.decode_lifted(self.dimension, point).ok()
    }

    /// `phi_n(x)` for the track's dimension, on the stack; `None` where `system` cannot
    /// represent the pose.
    fn encode(&self, system: System, pose: &Pose3) -> Option<Ambient> {
        let mut out = [0.0; MAX_AMBIENT];
        let n = system.ambient_dim(self.dimension);
        if self.dimension.is_planar() {
            system.encode2_into(&planar(pose), &mut out[..n]).ok()?;
        } else {
            system.encode3_into(pose, &mut out[..n]).ok()?;
        }
        Some(out)
    }

    /// `Log_{base}(x)` in tangent coordinates, `base` and `x` points of `system` (only the
    /// first `ambient_dim` values of `x` are read).
    pub(crate) fn log_coords(&self, system: System, base: &[f64], x: &Ambient) -> Tangent {
        let m = self.manifold(system);
        let (n, d) = (m.ambient_dim(), m.dim());
        let mut v = [0.0; MAX_AMBIENT];
        m.log_into(&base[..n], &x[..n], &mut v[..n]);
        let mut c = [0.0; MAX_TANGENT];
        m.to_coords_into(&base[..n], &v[..n], &mut c[..d]);
        c
    }

    /// `Exp_{base}(c)` of the tangent coordinates `c` (first `dim` values), on the stack.
    pub(crate) fn exp_coords(&self, system: System, base: &[f64], c: &[f64]) -> Ambient {
        let m = self.manifold(system);
        let (n, d) = (m.ambient_dim(), m.dim());
        let mut v = [0.0; MAX_AMBIENT];
        m.vector_from_coords_into(&base[..n], &c[..d], &mut v[..n]);
        let mut out = [0.0; MAX_AMBIENT];
        m.exp_into(&base[..n], &v[..n], &mut out[..n]);
        out
    }

    /// [`Track::residual`] on the stack: the first `knot.precision.nrows()` values are used.
    pub(crate) fn residual_fixed(&self, knot: &Knot, pose: &Pose3) -> Option<Tangent> {
        let x = self.encode(knot.system, pose)?;
        Some(self.log_coords(knot.system, knot.point.as_slice(), &x))
    }

    /// The residual at a knot and its derivative with respect to a twist `[v; omega]` of the
    /// pose (the pose moved to `(p + v, exp(omega) q)`, axes of the pose's frame of reference):
    /// `D = dLog_mu/dy . dphi/dtwist`, the first from [`Manifold::log_coords_jacobian_into`]
    /// (analytic), the second analytic for 3-D Cartesian poses (`dp/dv = I`,
    /// `dq/domega = (0, omega) q / 2`) and by central differences of the coordinate map (step
    /// 1e-6) otherwise. `D` is `d x 6` (`d` the precision's size, rows past it zero). `None`
    /// where the system cannot represent the pose.
    pub(crate) fn residual_jacobian(
        &self,
        knot: &Knot,
        pose: &Pose3,
    ) -> Option<(Tangent, [[f64; 6]; MAX_TANGENT])> {
        self.residual_jacobian_at(knot.system, knot.point.as_slice(), pose)
    }

    /// [`Track::residual_jacobian`] about any point `base` of `system` (its first
    /// `ambient_dim` values).
    pub(crate) fn residual_jacobian_at(
        &self,
        system: System,
        base: &[f64],
        pose: &Pose3,
    ) -> Option<(Tangent, [[f64; 6]; MAX_TANGENT])> {
        let y = self.encode(system, pose)?;
        let m = self.manifold(system);
        let (n, d) = (m.ambient_dim(), m.dim());
        let base = &base[..n];
        let r = self.log_coords(system, base, &y);
        // L: d x n, row-major.
        let mut l = [0.0; MAX_TANGENT * MAX_AMBIENT];
        m.log_coords_jacobian_into(base, &y[..n], &mut l[..d * n]);
        // E: n x 6, e[i][k].
        let mut e = [[0.0; 6]; MAX_AMBIENT];
        if self.dimension == Dimension::Spatial && system == System::Cartesian {
            let q = pose.orientation;
            let (w, u) = (q.w, q.imag());
            for i in 0..3 {
                e[i][i] = 1.0;
                // dq_w / domega = -u^T / 2, dq_vec / domega = (w I - [u]x) / 2.
                e[3][3 + i] = -0.5 * u[i];
            }
            let cross = u.cross_matrix();
            for i in 0..3 {
                for k in 0..3 {
                    e[4 + i][3 + k] = 0.5 * (if i == k { w } else { 0.0 } - cross[(i, k)]);
                }
            }
        } else {
            let h = 1e-6;
            for k in 0..6 {
                let shifted = |sign: f64| -> Option<Ambient> {
                    let mut v = nalgebra::Vector3::zeros();
                    v[k % 3] = sign * h;
                    let p = if k < 3 {
                        Pose3 {
                            position: pose.position + v,
                            orientation: pose.orientation,
                        }
                    } else {
                        Pose3 {
                            position: pose.position,
                            orientation: nalgebra::UnitQuaternion::from_scaled_axis(v)
                                * pose.orientation,
                        }
                    };
                    self.encode(system, &p)
                };
                let (plus, minus) = (shifted(1.0)?, shifted(-1.0)?);
                for i in 0..n {
                    e[i][k] = (plus[i] - minus[i]) / (2.0 * h);
                }
            }
        }
        let mut dmat = [[0.0; 6]; MAX_TANGENT];
        for (row, lrow) in dmat.iter_mut().zip(l.chunks(n)).take(d) {
            for (k, out) in row.iter_mut().enumerate() {
                *out = (0..n).map(|i| lrow[i] * e[i][k]).sum();
            }
        }
        Some((r, dmat))
    }

    /// `Log_{x_d}(phi_n(x))` in tangent coordinates at the knot, `None` where the knot's system
    /// cannot represent the pose.
    pub fn residual(&self, knot: &Knot, pose: &Pose3) -> Option<DVector<f64>> {
        let e = self.residual_fixed(knot, pose)?;
        Some(DVector::from_column_slice(&e[..knot.precision.nrows()]))
    }

    /// The pose of a knot's reference point `phi_n^-1(x_d)` (a planar pose lies in z = 0 and
    /// turns about z).
    pub fn knot_pose(&self, knot: &Knot) -> Result<Pose3> {
        let n = knot.system.ambient_dim(self.dimension);
        let point = &knot.point.as_slice()[..n.min(knot.point.len())];
        knot.system.decode_lifted(self.dimension, point)
    }

    /// The precision-weighted squared residual `|Log_{x_d(s)}(phi_n(x))|^2_{Q(s)}` at a knot
    /// (infinite where the system cannot represent the pose).
    pub fn tracking_cost(&self, knot: &Knot, pose: &Pose3) -> f64 {
        match self.residual_fixed(knot, pose) {
            Some(e) => quadratic_form(&knot.precision, &e),
            None => f64::INFINITY,
        }
    }
}

/// The result of a phase estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseEstimate {
    /// `s*`.
    pub phase: f64,
    /// The objective at `s*` (tracking cost plus regulariser); between knots the refinement's
    /// first-order model of it (module docs), exact at a knot and for a pose on the reference.
    pub cost: f64,
    /// The tracking cost alone at `s*` (likewise).
    pub tracking_cost: f64,
}

/// Estimates the phase of `pose` on `track` (module docs). `predicted` is `s_prev + dt/T`;
/// `None` (or `lambda = 0`) gives the unregularised estimate of eq. (18). The tracking cost is
/// summed over the track's [`Track::parts`] (the hand-over's terms, each in its own system).
/// Errors when no knot's system can represent the pose.
pub fn estimate_phase(
    track: &Track,
    pose: &Pose3,
    predicted: Option<f64>,
    settings: &PhaseSettings,
) -> Result<PhaseEstimate> {
    settings.validate()?;
    let objective = Objective {
        track,
        parts: track.parts(),
        encoded: PartEncodings::new(track.parts(), pose),
        predicted,
        lambda: settings.lambda,
    };
    let Some(best) = objective.best_knot() else {
        return Err(Error::Unrepresentable {
            system: track.knots[0].system.name(),
            reason: "the pose cannot be expressed in any system of the track".into(),
        });
    };
    let mut out = PhaseEstimate {
        phase: track.knots[best.j].phase,
        cost: best.value,
        tracking_cost: best.tracking,
    };
    for (base, nb, forward) in refinement_sides(objective.parts, best.j) {
        let e_base = if base == best.j {
            Some(best.residuals)
        } else {
            objective.residuals(base)
        };
        let Some(e_base) = e_base else { continue };
        let Some(coef) = objective.cubic(base, nb, forward, &e_base) else {
            continue;
        };
        let [aa, ba, ca, ab, bb, cb] = coef;
        let (s_a, h) = (
            track.knots[base].phase,
            track.knots[nb].phase - track.knots[base].phase,
        );
        let model = |tau: f64| -> (f64, f64) {
            let qa_t = aa - 2.0 * tau * ba + tau * tau * ca;
            let qb_t = ab - 2.0 * tau * bb + tau * tau * cb;
            // Clamped at zero: the interpolated precision is positive semi-definite.
            let c = ((1.0 - tau) * qa_t + tau * qb_t).max(0.0);
            (c + objective.regulariser(s_a + tau * h), c)
        };
        let tau = golden_section(|t| model(t).0, 0.0, 1.0, settings.refinement_iterations);
        let (v, c) = model(tau);
        if v < out.cost {
            out = PhaseEstimate {
                phase: s_a + tau * h,
                cost: v,
                tracking_cost: c,
            };
        }
    }
    Ok(out)
}

/// The objective of [`estimate_phase`] for one pose: the tracking cost summed over the
/// track's parts plus the regulariser `lambda (s - s_pred)^2`.
struct Objective<'a> {
    track: &'a Track,
    parts: &'a [Track],
    encoded: PartEncodings,
    predicted: Option<f64>,
    lambda: f64,
}

/// The best knot of a search: its index, objective, tracking cost and residual per part.
struct BestKnot {
    j: usize,
    value: f64,
    tracking: f64,
    residuals: [Tangent; MAX_PARTS],
}

impl Objective<'_> {
    /// `lambda (s - s_pred)^2`, 0 without a prediction.
    fn regulariser(&self, s: f64) -> f64 {
        self.predicted
            .map_or(0.0, |p| self.lambda * (s - p).powi(2))
    }

    /// The residual of every part at knot `j`; `None` where a part's system cannot represent
    /// the pose.
    fn residuals(&self, j: usize) -> Option<[Tangent; MAX_PARTS]> {
        let mut out = [[0.0; MAX_TANGENT]; MAX_PARTS];
        for (p, part) in self.parts.iter().enumerate() {
            out[p] = self.encoded.residual(p, part, j)?;
        }
        Some(out)
    }

    /// Knot `j` as the new best if its objective is lower than `best`'s (ties keep the lower
    /// index, as a scan from the first knot would).
    fn visit(&self, j: usize, best: &mut Option<BestKnot>) {
        let Some(e) = self.residuals(j) else { return };
        let c: f64 = self
            .parts
            .iter()
            .zip(&e)
            .map(|(part, e)| quadratic_form(&part.knots[j].precision, e))
            .sum();
        let v = c + self.regulariser(self.track.knots[j].phase);
        let better = match best {
            None => v.is_finite(),
            Some(b) => v < b.value || (v == b.value && j < b.j),
        };
        if better {
            *best = Some(BestKnot {
                j,
                value: v,
                tracking: c,
                residuals: e,
            });
        }
    }

    /// The knot of least objective. With a prediction and `lambda > 0` the search goes
    /// outwards from the prediction, nearest knot first (the regulariser grows monotonically
    /// each way), until the regulariser alone exceeds the best objective; else every knot.
    fn best_knot(&self) -> Option<BestKnot> {
        let knots = &self.track.knots;
        let n = knots.len();
        let mut best = None;
        match self.predicted {
            Some(p) if self.lambda > 0.0 => {
                let split = knots.partition_point(|k| k.phase <= p);
                let (mut up, mut down) = (split, split);
                loop {
                    let next_up = (up < n).then(|| self.regulariser(knots[up].phase));
                    let next_down = (down > 0).then(|| self.regulariser(knots[down - 1].phase));
                    let j = match (next_up, next_down) {
                        (Some(a), Some(b)) if a <= b => {
                            up += 1;
                            (a, up - 1)
                        }
                        (Some(a), None) => {
                            up += 1;
                            (a, up - 1)
                        }
                        (_, Some(b)) => {
                            down -= 1;
                            (b, down)
                        }
                        (None, None) => break,
                    };
                    if j.0 > best.as_ref().map_or(f64::INFINITY, |b: &BestKnot| b.value) {
                        break;
                    }
                    self.visit(j.1, &mut best);
                }
            }
            _ => (0..n).for_each(|j| self.visit(j, &mut best)),
        }
        best
    }

    /// The six quadratic forms of the refinement's cubic on the interval from knot `base` to
    /// `nb` (module docs), summed over the parts, from the residuals `e_base` at `base`;
    /// `None` where a part has no chord there.
    fn cubic(
        &self,
        base: usize,
        nb: usize,
        forward: bool,
        e_base: &[Tangent; MAX_PARTS],
    ) -> Option<[f64; 6]> {
        let mut coef = [0.0; 6];
        for (part, e) in self.parts.iter().zip(e_base) {
            let chord = if forward {
                &part.forward[base]
            } else {
                &part.backward[base]
            };
            let v = chord.as_ref()?;
            let (a, b) = (&part.knots[base], &part.knots[nb]);
            // Across a change of system the chord is in `a`'s system, and so is the precision.
            let qb = if b.system == a.system {
                &b.precision
            } else {
                &a.precision
            };
            let qa = &a.precision;
            let terms = [
                quadratic_form(qa, e),
                bilinear_form(qa, v, e),
                quadratic_form(qa, v),
                quadratic_form(qb, e),
                bilinear_form(qb, v, e),
                quadratic_form(qb, v),
            ];
            for (c, t) in coef.iter_mut().zip(terms) {
                *c += t;
            }
        }
        Some(coef)
    }
}

/// The pose in each system of each part of a track, encoded once per estimate, on the stack
/// (a part has at most one knot system per candidate, six in all).
struct PartEncodings {
    slots: [[(Option<System>, Option<Ambient>); 6]; MAX_PARTS],
}

impl PartEncodings {
    fn new(parts: &[Track], pose: &Pose3) -> Self {
        let mut slots = [[(None, None); 6]; MAX_PARTS];
        for (row, part) in slots.iter_mut().zip(parts) {
            for (slot, (system, _)) in row.iter_mut().zip(&part.manifolds) {
                *slot = (Some(*system), part.encode(*system, pose));
            }
        }
        Self { slots }
    }

    /// `Log_{x_d}(phi_n(x))` at knot `j` of part `p`, `None` where its system cannot
    /// represent the pose.
    fn residual(&self, p: usize, part: &Track, j: usize) -> Option<Tangent> {
        let knot = &part.knots[j];
        let x = self.slots[p]
            .iter()
            .find(|(s, _)| *s == Some(knot.system))?
            .1
            .as_ref()?;
        Some(part.log_coords(knot.system, knot.point.as_slice(), x))
    }
}

/// The intervals the phase refinement searches next to the best knot `j`, as (base knot,
/// neighbour, whether the chord is the base's forward one): either side within a system,
/// and for a single track whose knot `j` follows a change of system, the interval before it
/// from its earlier knot (in whose system [`Track::at`] runs its reference).
fn refinement_sides(parts: &[Track], j: usize) -> Vec<(usize, usize, bool)> {
    let first = &parts[0];
    let mut sides = Vec::with_capacity(2);
    if first.forward[j].is_some() {
        sides.push((j, j + 1, true));
    }
    if first.backward[j].is_some() {
        sides.push((j, j - 1, false));
    } else if parts.len() == 1
        && j > 0
        && first.knots[j - 1].system != first.knots[j].system
        && first.forward[j - 1].is_some()
    {
        sides.push((j - 1, j, true));
    }
    sides
}
