//! The manifold LQR as a phase-driven tracking controller (paper Sec. 4.2, eqs. 12-16): the
//! command the impedance controller follows.
//!
//! The gains come from one backward Riccati recursion over the skill's horizon: `N = round(T /
//! dt)` steps of the point mass `e_{t+1} = e_t + u_t dt` (eq. 14) with `Q_t` the track's
//! precision at phase `t / N` and `R = r I`. Every system's tangent space of a 3-D pose has six
//! coordinates (three of position, three of orientation), so one recursion serves a track that
//! switches systems. At run time, with the measured pose `x` at phase `s` (step `k = round(s N)`):
//!
//! `e = Log_{mu(s)}(phi_n(x))` (eq. 12), `u = -K_k e` (eq. 16), and the command
//! `x_c = phi_n^-1(Exp_{mu(s + dt/T)}(e + u dt))` (eq. 15),
//!
//! the error carried to the next reference point so that the reference's own motion moves the
//! point mass, and the system `n` the one of the track at `s`.
//!
//! **Hand-over at a switch.** Where the optimal strategy's stages select different systems
//! (the baseball: cylindrical-z, then spherical) the track has one part per selected system
//! ([`Track::parts`]), each with its own Riccati recursion and precision `P_n(s) = sum_{i:
//! n*_i = n} h_i(s) Q_{n,i}` (eq. 20 kept per system). Each part gives its next error `e'_n`
//! and carried point `b_n`; the command is the one Gauss-Newton step in the tangent at `x` that
//! minimises `sum_n |Log_{b_n}(phi_n(x_c)) - e'_n|^2_{P_n}`:
//! `delta = H^+ sum_n D_n^T P_n (e'_n - r_n)`, `H = sum_n D_n^T P_n D_n`, `r_n` the residual at
//! `x` and `D_n` its Jacobian. As the responsibilities move from one stage to the next, the
//! weights move from one part to the other and the command follows continuously: it does not
//! jump where the systems' references stand apart (6.4 cm and 136 degrees at the baseball's
//! switch). Blending whole systems by their responsibility shares instead deadlocked the
//! baseball (0 of 50): the phase estimate stalled before the switch.
//!
//! **Speed limits on the arm.** The command's offset from `x` is limited, position and rotation
//! each on its own. For a point mass that reaches its command every period (the reaching
//! demos) the limits are `max_linear_speed dt` and `max_angular_speed dt`. Under an impedance
//! ([`ManifoldLqr::under_impedance`]) the arm moves at about `Kp / Kv` times the offset, so the
//! rotation's offset is limited to `omega_max Kv / Kp` ([`impedance_offset_limits`]; with the
//! paper's gains `2.5 * 7.07 / 100 = 0.177` rad). Limiting it to `omega_max dt` = 0.025 rad
//! there capped the arm's turning at about 0.35 rad/s, a seventh of the limit (the baseball's
//! closed loop crept through its 136 degree turn at the switch and succeeded in 3 of 50
//! trials). The translation keeps `v_max dt` (see [`ManifoldLqr::under_impedance`] for why).
//! A direction of zero precision (a do-not-matter direction) has zero
//! gain: a push along it is kept. Nor does the reference's own motion move the command along
//! such a direction: within one system the error is carried to
//! `mu~ = Exp_{mu(s)}(P Log_{mu(s)}(mu(s + dt/T)))` instead of `mu(s + dt/T)`, `P` the projector
//! onto the range of the knot's precision (eigenvalues above 1e-9 of the largest). Along the
//! angle about a can the reference is the demonstrations' mean angle, which means nothing: with
//! a GMR of many components it swings round at several rad/s, and the command went with it.

use crate::error::{Error, Result, SettingsError};
use nalgebra::{DMatrix, Matrix6, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::control::impedance::ImpedanceSettings;
use crate::control::lqr::{LqrProblem, LqrStatus};
use crate::control::phase::{Ambient, Reference, Track};
use crate::coords::Pose3;

/// Settings of the tracking controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingSettings {
    /// Control period (s). Default 0.01 (100 Hz, the logging rate).
    pub dt: f64,
    /// Control weight: `R = r I`. Default 0.01.
    pub r: f64,
    /// Command rate limit (m/s). Default 1.7, the Panda's Cartesian translation limit.
    pub max_linear_speed: f64,
    /// Command rate limit (rad/s). Default 2.5, the Panda's Cartesian rotation limit.
    pub max_angular_speed: f64,
}

impl Default for TrackingSettings {
    fn default() -> Self {
        Self {
            dt: 0.01,
            r: 0.01,
            max_linear_speed: 1.7,
            max_angular_speed: 2.5,
        }
    }
}

impl TrackingSettings {
    /// Checks that the period, the control weight and the rate limits are positive and finite.
    pub fn validate(&self) -> Result<()> {
        crate::settings::positive("tracking.dt", self.dt)?;
        crate::settings::positive("tracking.r", self.r)?;
        crate::settings::positive("tracking.max_linear_speed", self.max_linear_speed)?;
        crate::settings::positive("tracking.max_angular_speed", self.max_angular_speed)
    }
}

/// The controller: the track and its gains.
#[derive(Debug, Clone)]
pub struct ManifoldLqr {
    track: Track,
    /// Per part of the track's cost ([`Track::parts`]), its gains and projectors.
    parts: Vec<PartGains>,
    duration: f64,
    settings: TrackingSettings,
    /// The largest offset of the command from the measured pose: position (m), rotation (rad).
    offset_limits: [f64; 2],
    /// How the Riccati recursion ended.
    pub status: LqrStatus,
}

/// The LQR of one part of a track's cost.
#[derive(Debug, Clone)]
struct PartGains {
    /// `K_t` per step of the horizon.
    gains: Vec<DMatrix<f64>>,
    /// Per knot, the projector onto the range of its precision (row-major, `d x d`).
    precise: Vec<[[f64; 6]; 6]>,
}

/// One command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The commanded pose (object frame).
    pub pose: Pose3,
    /// The LQR's stage cost `e^T Q e` at the measured pose.
    pub cost: f64,
    /// Whether the rate limit scaled the command down.
    pub limited: bool,
}

/// The projector `V_+ V_+^T` onto the span of the eigenvectors of the symmetric `q` whose
/// eigenvalues exceed 1e-9 of the largest (at most 6 x 6; row-major, zero-padded).
fn range_projector(q: &DMatrix<f64>) -> [[f64; 6]; 6] {
    let d = q.nrows().min(6);
    let mut p = [[0.0; 6]; 6];
    let e = nalgebra::SymmetricEigen::new(q.view((0, 0), (d, d)).into_owned());
    let top = e.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (k, lambda) in e.eigenvalues.iter().enumerate() {
        if top > 0.0 && *lambda > 1e-9 * top {
            let v = e.eigenvectors.column(k);
            for (i, row) in p.iter_mut().enumerate().take(d) {
                for (j, x) in row.iter_mut().enumerate().take(d) {
                    *x += v[i] * v[j];
                }
            }
        }
    }
    p
}

impl ManifoldLqr {
    /// The controller of `track` (3-D) over a skill of duration `duration` seconds.
    pub fn new(track: Track, duration: f64, settings: TrackingSettings) -> Result<Self> {
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        if !(settings.dt.is_finite() && settings.dt > 0.0) {
            return bad(
                "tracking.dt",
                format!("must be positive, got {}", settings.dt),
            );
        }
        if !(duration.is_finite() && duration >= settings.dt) {
            return bad("duration", format!("must be at least dt, got {duration}"));
        }
        if !(settings.max_linear_speed > 0.0 && settings.max_angular_speed > 0.0) {
            return bad("tracking.max_speed", "rate limits must be positive".into());
        }
        let steps = (duration / settings.dt).round() as usize;
        let mut status = LqrStatus::Solved;
        let mut parts = Vec::with_capacity(track.parts().len());
        for part in track.parts() {
            let d = part.knots[0].precision.nrows();
            let q = (0..=steps)
                .map(|t| part.at(t as f64 / steps as f64).precision)
                .collect();
            let solution = LqrProblem::point_mass(d, settings.dt, q, settings.r).solve()?;
            if solution.status != LqrStatus::Solved {
                status = solution.status;
            }
            parts.push(PartGains {
                gains: solution.gains,
                precise: part
                    .knots
                    .iter()
                    .map(|k| range_projector(&k.precision))
                    .collect(),
            });
        }
        Ok(Self {
            track,
            parts,
            duration,
            offset_limits: [
                settings.max_linear_speed * settings.dt,
                settings.max_angular_speed * settings.dt,
            ],
            settings,
            status,
        })
    }

    /// The controller whose command an impedance follows ([`ImpedanceSettings`]): the
    /// rotation of the command from the measured pose limited to what the impedance turns into
    /// the angular speed limit (module docs), `omega_max min_i(Kv_i / Kp_i)` over the
    /// rotational axes (no limit where every rotational `Kp_i` is zero). The translation keeps
    /// `v_max dt`: limited to `v_max Kv / Kp` (0.035 m with the paper's gains) the arm reaches
    /// the object at up to 1.7 m/s, and the paper's damping ratio of 0.35 overshoots by about
    /// 30 % of the offset (measured on `planar-box-opening`, 50 trials: optimal 31 -> 27 of 50,
    /// one trial entering the lid by 1.1 cm, three ending more than 2 cm from their command).
    /// A 1.7 cm offset already gives `1.7 cm * Kp / Kv` = 0.83 m/s.
    pub fn under_impedance(mut self, impedance: &ImpedanceSettings) -> Self {
        self.offset_limits[1] = impedance_offset_limits(&self.settings, impedance)[1];
        self
    }

    /// The track.
    pub fn track(&self) -> &Track {
        &self.track
    }

    /// The step of the horizon at phase `s`.
    fn step_at(&self, s: f64) -> usize {
        let n = self.parts[0].gains.len();
        ((s.clamp(0.0, 1.0) * n as f64).round() as usize).min(n - 1)
    }

    /// The command for the measured pose `x` at phase `s` (module docs; a track of several
    /// parts: `ManifoldLqr::handover_command`).
    pub fn command(&self, x: &Pose3, s: f64) -> Result<Command> {
        if self.track.parts().len() > 1 {
            return self.handover_command(x, s);
        }
        let knot = self.track.reference(s);
        let next = self.track.reference(s + self.settings.dt / self.duration);
        let e = self
            .track
            .reference_residual(&knot, x)
            .ok_or_else(|| Error::Unrepresentable {
                system: knot.system.name(),
                reason: format!("the measured pose at phase {s:.3}"),
            })?;
        let cost = self.track.weighted(&knot, &e);
        // At a change of system the state is re-expressed in the new one: the error relative
        // to the next reference point, in its system (tangent coordinates of different systems
        // do not mean the same thing).
        let e = if next.system == knot.system {
            e
        } else {
            self.track
                .reference_residual(&next, x)
                .ok_or_else(|| Error::Unrepresentable {
                    system: next.system.name(),
                    reason: format!("the measured pose at phase {s:.3}"),
                })?
        };
        let gain = &self.parts[0].gains[self.step_at(s)];
        let d = gain.nrows();
        let e_next = next_error(gain, &e, self.settings.dt);
        // Carried to the next reference point, in its system (the knot's system at s + dt/T);
        // within one system, only the reference's motion along precise directions.
        let n = next.system.ambient_dim(self.track.dimension);
        let base = if next.system == knot.system {
            carried_point(&self.track, &self.parts[0], &knot, &next)
        } else {
            next.point
        };
        let point = self.track.exp_coords(next.system, &base[..n], &e_next[..d]);
        let point = &point[..n];
        let target = next.system.decode_lifted(self.track.dimension, point)?;
        Ok(self.limited(x, target, cost))
    }

    /// The projector `V_+ V_+^T` onto the twists at the measured pose `x` (object axes,
    /// `[v; omega]`, the pose moved to `(p + v, exp(omega) q)`) that the track's cost at phase
    /// `s` is precise about: the eigenvectors of `H = sum_n D_n^T P_n(s) D_n` (each part's
    /// precision pulled back through its coordinate map's Jacobian `D_n` at `x`, as in the
    /// hand-over) whose eigenvalues exceed `tau` times the largest. Its complement holds the
    /// do-not-matter directions: round a can, round a ball, the heading about a planar object.
    pub fn precise_directions(&self, x: &Pose3, s: f64, tau: f64) -> Result<Matrix6<f64>> {
        let mut h = Matrix6::<f64>::zeros();
        for part in self.track.parts() {
            let knot = part.reference(s);
            let n = knot.system.ambient_dim(part.dimension);
            let (_, jac) = part
                .residual_jacobian_at(knot.system, &knot.point[..n], x)
                .ok_or_else(|| Error::Unrepresentable {
                    system: knot.system.name(),
                    reason: format!("the measured pose at phase {s:.3}"),
                })?;
            let d = part.knots[knot.lo].precision.nrows();
            pull_back(part, &knot, d, |i, a, w, j| {
                for b in 0..6 {
                    h[(a, b)] += jac[i][a] * w * jac[j][b];
                }
            });
        }
        let eig = nalgebra::SymmetricEigen::new(h);
        let top = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(*v));
        let mut p = Matrix6::<f64>::zeros();
        for (k, lambda) in eig.eigenvalues.iter().enumerate() {
            if top > 0.0 && *lambda > tau * top {
                let v = eig.eigenvectors.column(k);
                p += v * v.transpose();
            }
        }
        Ok(p)
    }

    /// The command where the track's cost has several parts, each in its own system (the
    /// hand-over at a switch; [`Track::parts`]). Each part `n` runs its own LQR as in
    /// [`ManifoldLqr::command`]: its error `e_n = Log_{mu_n(s)}(phi_n(x))`, its next error
    /// `e_n' = (I - dt K_n) e_n` and the point `b_n` it is carried to. The command is the pose
    /// whose errors come closest to these, in the sum of the parts' costs: one Gauss-Newton
    /// step in the tangent space at `x` (twist `delta = [v; omega]`, the pose moved to
    /// `(p + v, exp(omega) q)`),
    ///
    /// `delta = H^+ sum_n D_n^T P_n (e_n' - r_n)`, `H = sum_n D_n^T P_n D_n`,
    ///
    /// with `r_n = Log_{b_n}(phi_n(x))`, `D_n = d r_n / d delta` (each precision pulled back to
    /// the one tangent space through its coordinate map's Jacobian) and `P_n` the part's
    /// precision, weighted by its stages' responsibilities (DESIGN, "Manifold LQR"). Directions
    /// no part is precise about (eigenvalues of `H` below 1e-9 of its largest) do not move.
    /// The first-order model is good for one period's step, which the speed limits cap.
    fn handover_command(&self, x: &Pose3, s: f64) -> Result<Command> {
        let step = self.step_at(s);
        let mut h = nalgebra::Matrix6::<f64>::zeros();
        let mut g = nalgebra::Vector6::<f64>::zeros();
        let mut cost = 0.0;
        for (part, lqr) in self.track.parts().iter().zip(&self.parts) {
            let knot = part.reference(s);
            let next = part.reference(s + self.settings.dt / self.duration);
            let unrepresentable = || Error::Unrepresentable {
                system: knot.system.name(),
                reason: format!("the measured pose at phase {s:.3}"),
            };
            let e = part
                .reference_residual(&knot, x)
                .ok_or_else(unrepresentable)?;
            cost += part.weighted(&knot, &e);
            let gain = &lqr.gains[step];
            let d = gain.nrows();
            let e_next = next_error(gain, &e, self.settings.dt);
            let n = knot.system.ambient_dim(part.dimension);
            let base = carried_point(part, lqr, &knot, &next);
            let (r, jac) = part
                .residual_jacobian_at(knot.system, &base[..n], x)
                .ok_or_else(unrepresentable)?;
            pull_back(part, &knot, d, |i, a, w, j| {
                g[a] += jac[i][a] * w * (e_next[j] - r[j]);
                for b in 0..6 {
                    h[(a, b)] += jac[i][a] * w * jac[j][b];
                }
            });
        }
        let eig = nalgebra::SymmetricEigen::new(h);
        let top = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(*v));
        let mut delta = nalgebra::Vector6::<f64>::zeros();
        for (k, lambda) in eig.eigenvalues.iter().enumerate() {
            if top > 0.0 && *lambda > 1e-9 * top {
                let v = eig.eigenvectors.column(k);
                delta += v * (v.dot(&g) / lambda);
            }
        }
        let target = Pose3 {
            position: x.position + delta.fixed_rows::<3>(0),
            orientation: UnitQuaternion::from_scaled_axis(delta.fixed_rows::<3>(3).into_owned())
                * x.orientation,
        };
        Ok(self.limited(x, target, cost))
    }

    /// The command `target` with its offset from the measured pose `x` limited (the speed
    /// limits, module docs), each part on its own.
    fn limited(&self, x: &Pose3, target: Pose3, cost: f64) -> Command {
        let dp = target.position - x.position;
        let dr = (target.orientation * x.orientation.inverse()).scaled_axis();
        let [lin, ang] = self.offset_limits;
        let scale_p = (lin / dp.norm().max(f64::MIN_POSITIVE)).min(1.0);
        let scale_r = (ang / dr.norm().max(f64::MIN_POSITIVE)).min(1.0);
        let pose = Pose3 {
            position: if scale_p < 1.0 {
                x.position + dp * scale_p
            } else {
                target.position
            },
            orientation: if scale_r < 1.0 {
                UnitQuaternion::from_scaled_axis(dr * scale_r) * x.orientation
            } else {
                target.orientation
            },
        };
        Command {
            pose,
            cost,
            limited: scale_p < 1.0 || scale_r < 1.0,
        }
    }
}

/// The loop that pulls a part's precision `P(s)` back through the residual's Jacobian `D` at
/// the measured pose, `D^T P D` (and the hand-over's `D^T P (e' - r)`): `visit(i, a, w, j)`
/// for every nonzero `w = P_ij` (the knot's two grid precisions blended by its weight) and
/// twist coordinate `a`, in the order the sums are taken.
fn pull_back(
    part: &Track,
    knot: &Reference,
    d: usize,
    mut visit: impl FnMut(usize, usize, f64, usize),
) {
    for i in 0..d {
        for j in 0..d {
            let lo = part.knots[knot.lo].precision[(i, j)];
            let hi = part.knots[knot.hi].precision[(i, j)];
            let w = (1.0 - knot.weight) * lo + knot.weight * hi;
            if w == 0.0 {
                continue;
            }
            for a in 0..6 {
                visit(i, a, w, j);
            }
        }
    }
}

/// The offset limits of a command an impedance follows (see [`ManifoldLqr::under_impedance`]).
///
/// At a steady speed `v` the impedance's spring balances its damper, `Kp x = Kv v`, so the arm
/// moves at `(Kp / Kv)` times the command's offset `x`; the offset that gives the speed limit
/// is `v_max Kv / Kp` (rotation with the default gains: `2.5 * 7.07 / 100 = 0.177` rad). The
/// tightest axis of each part sets its limit.
pub fn impedance_offset_limits(
    tracking: &TrackingSettings,
    impedance: &ImpedanceSettings,
) -> [f64; 2] {
    let kv = impedance.damping_gains();
    let ratio = |axes: std::ops::Range<usize>| {
        axes.filter(|&i| impedance.stiffness[i] > 0.0)
            .map(|i| kv[i] / impedance.stiffness[i])
            .fold(f64::INFINITY, f64::min)
    };
    [
        tracking.max_linear_speed * ratio(0..3),
        tracking.max_angular_speed * ratio(3..6),
    ]
}

/// The point mass's next error `e + u dt` with `u = -K e` (eqs. 14, 16), on the stack (the
/// first `d` of six entries, `d` the gain's size).
fn next_error(gain: &DMatrix<f64>, e: &[f64], dt: f64) -> [f64; 6] {
    let d = gain.nrows();
    std::array::from_fn(|i| {
        if i < d {
            e[i] - dt * (0..d).map(|j| gain[(i, j)] * e[j]).sum::<f64>()
        } else {
            0.0
        }
    })
}

/// The point the error is carried to within one system: `Exp_{mu(s)}(P Log_{mu(s)}(mu(s +
/// dt/T)))`, the reference's own motion along the precise directions only (module docs).
fn carried_point(track: &Track, gains: &PartGains, knot: &Reference, next: &Reference) -> Ambient {
    let n = knot.system.ambient_dim(track.dimension);
    let d = gains.gains.first().map_or(0, DMatrix::nrows);
    let chord = track.log_coords(knot.system, &knot.point[..n], &next.point);
    let p = &gains.precise[knot.lo];
    let moved: [f64; 6] = std::array::from_fn(|i| (0..d).map(|j| p[i][j] * chord[j]).sum::<f64>());
    track.exp_coords(knot.system, &knot.point[..n], &moved[..d])
}
