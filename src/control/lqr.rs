//! Linear-quadratic regulators: the recursive (Riccati) and the batch (App. A.1-A.5) solution of
//!
//! `min_u  sum_{t=0}^{N-1} x_t^T Q_t x_t + sum_{t=0}^{N-2} u_t^T R_t u_t`
//! `s.t.   x_{t+1} = A x_t + B u_t`   (eqs. 3-4, indices from 0: N states, N - 1 controls).
//!
//! **Recursive form** (the backward Riccati recursion, eq. 16's gains). `P_{N-1} = Q_{N-1}`, and
//! for `t = N-2, ..., 0`
//!
//! `K_t = (R_t + B^T P_{t+1} B)^-1 B^T P_{t+1} A`,
//! `P_t = Q_t + A^T P_{t+1} (A - B K_t)`,
//!
//! so that `u_t = -K_t x_t` and the optimal cost-to-go from `x_t` is `x_t^T P_t x_t`.
//!
//! **Batch form** (A.1-A.5). Stacking `x = [x_0; ...; x_{N-1}] = S_x x_0 + S_u u` with
//! `S_x = [I; A; ...; A^{N-1}]` and block `(t, s)` of `S_u` equal to `A^{t-1-s} B` for `s < t`,
//! the cost `x^T Q x + u^T R u` (block-diagonal `Q`, `R`) is minimised by
//!
//! `u = -(S_u^T Q S_u + R)^-1 S_u^T Q S_x x_0`   (A.5),
//!
//! solved by a Cholesky factorisation of the `(N-1) m` square normal matrix (faer). It gives
//! the same controls as the recursion and is its test; its cost grows with the cube of the
//! horizon, so controllers use the recursion.

use crate::error::{Result, SettingsError};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// A time-varying LQR problem with time-invariant dynamics `x_{t+1} = A x_t + B u_t`.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrProblem {
    /// `A` (n x n).
    pub a: DMatrix<f64>,
    /// `B` (n x m).
    pub b: DMatrix<f64>,
    /// `Q_0, ..., Q_{N-1}` (n x n, symmetric positive semi-definite): one per state.
    pub q: Vec<DMatrix<f64>>,
    /// `R_0, ..., R_{N-2}` (m x m, symmetric positive definite): one per control.
    pub r: Vec<DMatrix<f64>>,
}

/// How a Riccati recursion ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum LqrStatus {
    /// Every gain was computed.
    Solved,
    /// `R_t + B^T P_{t+1} B` was not positive definite at this step (an indefinite `Q`); the
    /// gains from this step back to 0 are zero.
    NotPositiveDefinite {
        /// The step `t`.
        step: usize,
    },
}

/// The recursive solution: gains and cost-to-go.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// `K_0, ..., K_{N-2}` (m x n): `u_t = -K_t x_t`.
    pub gains: Vec<DMatrix<f64>>,
    /// `P_0, ..., P_{N-1}`: the cost-to-go from `x_t` is `x_t^T P_t x_t`.
    pub cost_to_go: Vec<DMatrix<f64>>,
    /// How the recursion ended.
    pub status: LqrStatus,
}

/// A trajectory of the closed loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// `x_0, ..., x_{N-1}`.
    pub states: Vec<DVector<f64>>,
    /// `u_0, ..., u_{N-2}`.
    pub controls: Vec<DVector<f64>>,
    /// `sum x_t^T Q_t x_t + sum u_t^T R_t u_t`.
    pub cost: f64,
}

impl LqrProblem {
    /// The point mass of the manifold LQR (eq. 14): `A = I`, `B = dt I` in `n` dimensions, with
    /// the given state weights and the control weight `R_t = r I` for every step.
    pub fn point_mass(n: usize, dt: f64, q: Vec<DMatrix<f64>>, r: f64) -> Self {
        let steps = q.len().saturating_sub(1);
        Self {
            a: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n) * dt,
            q,
            r: vec![DMatrix::identity(n, n) * r; steps],
        }
    }

    /// State dimension `n`.
    pub fn state_dim(&self) -> usize {
        self.a.nrows()
    }

    /// Control dimension `m`.
    pub fn control_dim(&self) -> usize {
        self.b.ncols()
    }

    /// Number of states `N`.
    pub fn horizon(&self) -> usize {
        self.q.len()
    }

    /// Checks shapes, finiteness, symmetry and that every `R_t` is positive definite.
    pub fn validate(&self) -> Result<()> {
        let (n, m) = (self.state_dim(), self.control_dim());
        let bad = |field: &'static str, reason: String| {
            Err(SettingsError::Invalid { field, reason }.into())
        };
        if n == 0 || self.a.ncols() != n || self.b.nrows() != n || m == 0 {
            return bad(
                "lqr.dynamics",
                format!(
                    "A is {}x{} and B {}x{}: A must be square and B have A's rows",
                    self.a.nrows(),
                    self.a.ncols(),
                    self.b.nrows(),
                    m
                ),
            );
        }
        if self.q.len() < 2 {
            return bad(
                "lqr.q",
                format!("{} state weights: need at least 2", self.q.len()),
            );
        }
        if self.r.len() + 1 != self.q.len() {
            return bad(
                "lqr.r",
                format!(
                    "{} control weights for {} states: need one fewer",
                    self.r.len(),
                    self.q.len()
                ),
            );
        }
        let finite = |x: &DMatrix<f64>| x.iter().all(|v| v.is_finite());
        if !finite(&self.a) || !finite(&self.b) {
            return bad("lqr.dynamics", "A or B has a non-finite entry".into());
        }
        for (t, q) in self.q.iter().enumerate() {
            if q.shape() != (n, n) || !finite(q) || !symmetric(q) {
                return bad(
                    "lqr.q",
                    format!("Q_{t} is not a finite symmetric {n}x{n} matrix"),
                );
            }
        }
        for (t, r) in self.r.iter().enumerate() {
            if r.shape() != (m, m) || !finite(r) || !symmetric(r) || r.clone().cholesky().is_none()
            {
                return bad(
                    "lqr.r",
                    format!("R_{t} is not a symmetric positive definite {m}x{m} matrix"),
                );
            }
        }
        Ok(())
    }

    /// The backward Riccati recursion (module docs).
    pub fn solve(&self) -> Result<LqrSolution> {
        self.validate()?;
        let n_steps = self.horizon();
        let (n, m) = (self.state_dim(), self.control_dim());
        let mut p = vec![DMatrix::zeros(n, n); n_steps];
        let mut gains = vec![DMatrix::zeros(m, n); n_steps - 1];
        p[n_steps - 1] = self.q[n_steps - 1].clone();
        let bt = self.b.transpose();
        let at = self.a.transpose();
        let mut status = LqrStatus::Solved;
        for t in (0..n_steps - 1).rev() {
            let pb = &p[t + 1] * &self.b;
            let h = &self.r[t] + &bt * &pb;
            let Some(chol) = h.cholesky() else {
                status = LqrStatus::NotPositiveDefinite { step: t };
                break;
            };
            let k = chol.solve(&(pb.transpose() * &self.a));
            let mut pt = &self.q[t] + &at * &p[t + 1] * (&self.a - &self.b * &k);
            symmetrize(&mut pt);
            p[t] = pt;
            gains[t] = k;
        }
        Ok(LqrSolution {
            gains,
            cost_to_go: p,
            status,
        })
    }

    /// The batch solution (A.5): the optimal controls from `x0`, `u_0, ..., u_{N-2}`.
    /// `Ok(None)` when the normal matrix is not positive definite (an indefinite `Q`).
    pub fn solve_batch(&self, x0: &DVector<f64>) -> Result<Option<Vec<DVector<f64>>>> {
        use faer::Mat;
        use faer::linalg::solvers::Solve;
        self.validate()?;
        let (n, m, steps) = (self.state_dim(), self.control_dim(), self.horizon());
        if x0.len() != n {
            return Err(SettingsError::Invalid {
                field: "lqr.x0",
                reason: format!("{} entries for a {n}-D state", x0.len()),
            }
            .into());
        }
        let nu = (steps - 1) * m;
        // Powers A^k, k = 0..N-1.
        let mut powers = vec![DMatrix::identity(n, n)];
        for k in 1..steps {
            powers.push(&self.a * &powers[k - 1]);
        }
        // S_u (N n x (N-1) m) and S_x x0.
        let mut su = Mat::<f64>::zeros(steps * n, nu);
        let mut sx0 = Mat::<f64>::zeros(steps * n, 1);
        for t in 0..steps {
            let ax = &powers[t] * x0;
            for i in 0..n {
                sx0[(t * n + i, 0)] = ax[i];
            }
            for s in 0..t {
                let blk = &powers[t - 1 - s] * &self.b;
                for i in 0..n {
                    for j in 0..m {
                        su[(t * n + i, s * m + j)] = blk[(i, j)];
                    }
                }
            }
        }
        let mut qm = Mat::<f64>::zeros(steps * n, steps * n);
        for (t, q) in self.q.iter().enumerate() {
            for i in 0..n {
                for j in 0..n {
                    qm[(t * n + i, t * n + j)] = q[(i, j)];
                }
            }
        }
        let qsu = &qm * &su;
        let mut h = su.transpose() * &qsu;
        for (t, r) in self.r.iter().enumerate() {
            for i in 0..m {
                for j in 0..m {
                    h[(t * m + i, t * m + j)] += r[(i, j)];
                }
            }
        }
        let g = qsu.transpose() * &sx0;
        let Ok(llt) = h.llt(faer::Side::Lower) else {
            return Ok(None);
        };
        let u = llt.solve(&g);
        Ok(Some(
            (0..steps - 1)
                .map(|t| DVector::from_fn(m, |j, _| -u[(t * m + j, 0)]))
                .collect(),
        ))
    }

    /// The closed loop `u_t = -K_t x_t` from `x0` with the gains of `solution`, and its cost.
    pub fn rollout(&self, solution: &LqrSolution, x0: &DVector<f64>) -> Rollout {
        let mut states = vec![x0.clone()];
        let mut controls = Vec::with_capacity(solution.gains.len());
        let mut cost = 0.0;
        for (t, k) in solution.gains.iter().enumerate() {
            let x = &states[t];
            let u = -(k * x);
            cost += x.dot(&(&self.q[t] * x)) + u.dot(&(&self.r[t] * &u));
            let next = &self.a * x + &self.b * &u;
            controls.push(u);
            states.push(next);
        }
        let last = states.len() - 1;
        cost += states[last].dot(&(&self.q[last] * &states[last]));
        Rollout {
            states,
            controls,
            cost,
        }
    }
}

fn symmetric(m: &DMatrix<f64>) -> bool {
    let scale = m.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    (0..m.nrows()).all(|i| (0..i).all(|j| (m[(i, j)] - m[(j, i)]).abs() <= 1e-9 * scale))
}

fn symmetrize(m: &mut DMatrix<f64>) {
    for i in 0..m.nrows() {
        for j in 0..i {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}
