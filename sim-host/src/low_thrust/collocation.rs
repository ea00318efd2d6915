//! Direct collocation of an optimal-control problem by Hermite–Simpson in
//! separated form (Betts, *Practical Methods for Optimal Control and
//! Estimation Using Nonlinear Programming*, 2nd ed., §4.6.6), solved by
//! IPOPT (feature `ipopt`; docs/METHODS.md §10.3).
//!
//! On a mesh `0 = τ₀ < … < τ_K = 1` of the phase `t = t₀ + τ T`, the
//! unknowns are the states `x_k` at the nodes, the controls `w_k` at the
//! nodes, the states `x̄_k` at the segments' midpoints, `t₀` and `T`. The
//! control is linear between nodes (`w̄_k = (w_k + w_{k+1})/2`, the
//! re-propagation's control). Each segment `h_k = T (τ_{k+1} − τ_k)` adds
//! the defects
//!
//! - Simpson: `x_{k+1} − x_k − h_k/6 (f_k + 4 f̄_k + f_{k+1}) = 0`,
//! - Hermite: `x̄_k − (x_k + x_{k+1})/2 − h_k/8 (f_k − f_{k+1}) = 0`,
//!
//! each node a path constraint `c_L ≤ c(w_k) ≤ c_U` and the phase its
//! boundary conditions on `(t₀, x₀, t_f, x_f)`; the objective is a
//! function of the same (Mayer form). The constraint Jacobian is sparse:
//! each segment's `2N` rows touch its two nodes, its midpoint, `t₀` and
//! `T`, from `A = ∂f/∂x`, `B = ∂f/∂w` and `∂f/∂t` of the system.
//!
//! The NLP is solved in scaled variables: states over `state_scale`, time
//! as `(t − t_ref)/t_scale`, so that every unknown and defect is of order
//! one. [`refine`] splits the segments whose re-propagation (DOP853, the
//! controls interpolated) misses the next node by more than a tolerance.

use crate::physics::dop853::{integrate, Control, Ode, Tolerances};
use nlp_ipopt::{Bounds, Multipliers, Options, Problem, Status};

/// `f` with `A = ∂f/∂x`, `B = ∂f/∂w`, `∂f/∂t` at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearised<const N: usize, const M: usize> {
    /// `f(t, x, w)`.
    pub f: [f64; N],
    /// `∂f/∂x`, row-major.
    pub a: [[f64; N]; N],
    /// `∂f/∂w`.
    pub b: [[f64; M]; N],
    /// `∂f/∂t`.
    pub t: [f64; N],
}

/// The gradient of a function of the phase's ends `(t₀, x₀, t_f, x_f)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndGradient<const N: usize> {
    /// `∂/∂t₀` (at fixed `t_f`).
    pub t0: f64,
    /// `∂/∂x₀`.
    pub x0: [f64; N],
    /// `∂/∂t_f`.
    pub tf: f64,
    /// `∂/∂x_f`.
    pub xf: [f64; N],
}

impl<const N: usize> EndGradient<N> {
    /// Zero.
    pub fn zero() -> Self {
        EndGradient { t0: 0.0, x0: [0.0; N], tf: 0.0, xf: [0.0; N] }
    }
}

/// An optimal-control problem of one phase: a system of `N` states and
/// `M` controls, a path constraint on the control, equality boundary
/// conditions and a Mayer objective, all in physical units.
pub trait OptimalControl<const N: usize, const M: usize> {
    /// `f(t, x, w)`; `None` where the system cannot be evaluated.
    fn rhs(&self, t: f64, x: &[f64; N], w: &[f64; M]) -> Option<[f64; N]>;
    /// `f` with its derivatives.
    fn linearised(&self, t: f64, x: &[f64; N], w: &[f64; M]) -> Option<Linearised<N, M>>;
    /// The path constraint `c(w)` and its gradient (kept in [`Phase::path_bounds`]).
    fn path(&self, w: &[f64; M]) -> (f64, [f64; M]);
    /// How many boundary conditions.
    fn boundary_count(&self) -> usize;
    /// The boundary conditions `b(t₀, x₀, t_f, x_f) = 0` (each of order one
    /// where violated by a meaningful amount) into `values`, their gradients
    /// into `gradients` when given; `false` where they cannot be evaluated.
    fn boundary(
        &self,
        t0: f64,
        x0: &[f64; N],
        tf: f64,
        xf: &[f64; N],
        values: &mut [f64],
        gradients: Option<&mut [EndGradient<N>]>,
    ) -> bool;
    /// The objective (minimised) and its gradient.
    fn objective(&self, t0: f64, x0: &[f64; N], tf: f64, xf: &[f64; N]) -> (f64, EndGradient<N>);
}

/// The phase's mesh, scales and bounds (physical units).
#[derive(Debug, Clone, PartialEq)]
pub struct Phase<const N: usize, const M: usize> {
    /// `τ₀ = 0 < τ₁ < … < τ_K = 1`.
    pub mesh: Vec<f64>,
    /// Each state's unit in the NLP.
    pub state_scale: [f64; N],
    /// The NLP's time unit, s.
    pub time_scale_s: f64,
    /// The NLP's time origin, s.
    pub time_origin_s: f64,
    /// Lower and upper bounds of the state.
    pub state_bounds: ([f64; N], [f64; N]),
    /// Lower and upper bounds of the control.
    pub control_bounds: ([f64; M], [f64; M]),
    /// Bounds of the path constraint.
    pub path_bounds: (f64, f64),
    /// Bounds of `t₀`, s.
    pub start_bounds_s: (f64, f64),
    /// Bounds of `T`, s.
    pub duration_bounds_s: (f64, f64),
}

/// A trajectory on a mesh: the NLP's unknowns in physical units.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<const N: usize, const M: usize> {
    /// `t₀`, s.
    pub start_s: f64,
    /// `T`, s.
    pub duration_s: f64,
    /// `τ_k`.
    pub mesh: Vec<f64>,
    /// `x_k`.
    pub states: Vec<[f64; N]>,
    /// `w_k`.
    pub controls: Vec<[f64; M]>,
    /// `x̄_k`, one per segment.
    pub midpoints: Vec<[f64; N]>,
}

impl<const N: usize, const M: usize> Trajectory<N, M> {
    /// The epoch of node `k`, s.
    pub fn node_epoch(&self, k: usize) -> f64 {
        self.start_s + self.mesh.get(k).copied().unwrap_or(1.0) * self.duration_s
    }

    /// The control at `t` (linear between nodes, held outside).
    pub fn control_at(&self, t: f64) -> [f64; M] {
        crate::low_thrust::profile::interpolate(&self.mesh, &self.controls, (t - self.start_s) / self.duration_s)
    }
}

/// How a solve ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved<const N: usize, const M: usize> {
    /// The last iterate.
    pub trajectory: Trajectory<N, M>,
    /// IPOPT's status.
    pub status: Status,
    /// IPOPT's iterations.
    pub iterations: usize,
    /// The objective there.
    pub objective: f64,
    /// The largest scaled defect (Simpson and Hermite).
    pub max_defect: f64,
    /// The largest boundary-condition violation (scaled).
    pub max_boundary: f64,
    /// The largest path-constraint violation.
    pub max_path: f64,
    /// Index of the worst constraint and what it is, for messages.
    pub worst: String,
    /// The multipliers there, in the NLP's layout (for a warm start on a
    /// refined mesh, [`carry_multipliers`]).
    pub multipliers: Multipliers,
}

/// Why a phase was not transcribed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CollocationError {
    /// The mesh is not increasing from 0 to 1, or has fewer than two nodes.
    #[error("the mesh must increase from 0 to 1 over two nodes or more: {0}")]
    Mesh(String),
    /// The guess does not fit the mesh.
    #[error("the first guess has {states} states, {controls} controls and {midpoints} midpoints for a mesh of {nodes} nodes")]
    Guess {
        /// States given.
        states: usize,
        /// Controls given.
        controls: usize,
        /// Midpoints given.
        midpoints: usize,
        /// Nodes of the mesh.
        nodes: usize,
    },
    /// IPOPT refused the problem before iterating.
    #[error("the NLP solver: {0}")]
    Solver(#[from] nlp_ipopt::SolveError),
}

/// The NLP of a phase (module documentation), as IPOPT or any other NLP
/// solver sees it ([`transcribe`]).
pub struct Nlp<'p, P, const N: usize, const M: usize> {
    problem: &'p P,
    phase: &'p Phase<N, M>,
    /// The point the jets were last evaluated at (empty before the first).
    evaluated_at: Vec<f64>,
    /// The jets there, nodes then midpoints ([`Nlp::evaluate`]).
    jets: Vec<Linearised<N, M>>,
}

/// Entries of a node's block: `x_k`, `w_k`, then `x̄_k` (none after the last).
const fn block(n: usize, m: usize) -> usize {
    2 * n + m
}

impl<'p, P: OptimalControl<N, M>, const N: usize, const M: usize> Nlp<'p, P, N, M> {
    fn segments(&self) -> usize {
        self.phase.mesh.len() - 1
    }
    fn x(&self, k: usize) -> usize {
        k * block(N, M)
    }
    fn w(&self, k: usize) -> usize {
        k * block(N, M) + N
    }
    fn mid(&self, k: usize) -> usize {
        k * block(N, M) + N + M
    }
    fn t0(&self) -> usize {
        self.segments() * block(N, M) + N + M
    }
    fn variables(&self) -> usize {
        self.t0() + 2
    }
    fn rows(&self) -> usize {
        self.segments() * 2 * N + self.phase.mesh.len() + self.problem.boundary_count()
    }

    fn state(&self, z: &[f64], at: usize) -> [f64; N] {
        core::array::from_fn(|i| z[at + i] * self.phase.state_scale[i])
    }
    fn control(&self, z: &[f64], at: usize) -> [f64; M] {
        core::array::from_fn(|j| z[at + j])
    }
    fn times(&self, z: &[f64]) -> (f64, f64) {
        let p = self.phase;
        (p.time_origin_s + p.time_scale_s * z[self.t0()], p.time_scale_s * z[self.t0() + 1])
    }

    /// The jets at the nodes and midpoints of `z` into `self.jets`, scaled
    /// to the NLP's units: `f̃ = t_s f / s_x`, `Ã = t_s s_x,j A / s_x,i`,
    /// `B̃ = t_s B / s_x`, `∂f̃/∂t̃ = t_s² ∂f/∂t / s_x`; once per point (IPOPT
    /// asks the constraints and their Jacobian at the same one). `false`
    /// where the system cannot be evaluated.
    fn evaluate(&mut self, z: &[f64]) -> bool {
        if self.evaluated_at != z {
            let (t0, dur) = self.times(z);
            let k_max = self.segments();
            let mut jets = Vec::with_capacity(2 * k_max + 1);
            let (s, ts) = (self.phase.state_scale, self.phase.time_scale_s);
            let scaled = |l: Linearised<N, M>| Linearised {
                f: core::array::from_fn(|i| ts * l.f[i] / s[i]),
                a: core::array::from_fn(|i| core::array::from_fn(|j| ts * l.a[i][j] * s[j] / s[i])),
                b: core::array::from_fn(|i| core::array::from_fn(|j| ts * l.b[i][j] / s[i])),
                t: core::array::from_fn(|i| ts * ts * l.t[i] / s[i]),
            };
            for k in 0..=k_max {
                let Some(l) =
                    self.problem.linearised(t0 + self.phase.mesh[k] * dur, &self.state(z, self.x(k)), &self.control(z, self.w(k)))
                else {
                    return false;
                };
                jets.push(scaled(l));
            }
            for k in 0..k_max {
                let tau = 0.5 * (self.phase.mesh[k] + self.phase.mesh[k + 1]);
                let (wa, wb) = (self.control(z, self.w(k)), self.control(z, self.w(k + 1)));
                let w: [f64; M] = core::array::from_fn(|j| 0.5 * (wa[j] + wb[j]));
                let Some(l) = self.problem.linearised(t0 + tau * dur, &self.state(z, self.mid(k)), &w) else { return false };
                jets.push(scaled(l));
            }
            self.jets = jets;
            self.evaluated_at = z.to_vec();
        }
        true
    }

    fn ends(&self, z: &[f64]) -> (f64, [f64; N], f64, [f64; N]) {
        let (t0, dur) = self.times(z);
        (t0, self.state(z, self.x(0)), t0 + dur, self.state(z, self.x(self.segments())))
    }

    /// The columns of an end gradient, scaled, as `(column, value)`.
    fn end_columns(&self, g: &EndGradient<N>) -> Vec<(usize, f64)> {
        let (s, ts) = (self.phase.state_scale, self.phase.time_scale_s);
        let mut out = Vec::with_capacity(2 * N + 2);
        out.extend((0..N).map(|i| (self.x(0) + i, g.x0[i] * s[i])));
        out.extend((0..N).map(|i| (self.x(self.segments()) + i, g.xf[i] * s[i])));
        out.push((self.t0(), ts * (g.t0 + g.tf)));
        out.push((self.t0() + 1, ts * g.tf));
        out
    }
}

impl<P: OptimalControl<N, M>, const N: usize, const M: usize> Problem for Nlp<'_, P, N, M> {
    fn objective(&mut self, z: &[f64]) -> Option<f64> {
        let (t0, x0, tf, xf) = self.ends(z);
        Some(self.problem.objective(t0, &x0, tf, &xf).0)
    }

    fn gradient(&mut self, z: &[f64], grad: &mut [f64]) -> bool {
        let (t0, x0, tf, xf) = self.ends(z);
        grad.fill(0.0);
        for (c, v) in self.end_columns(&self.problem.objective(t0, &x0, tf, &xf).1) {
            grad[c] += v;
        }
        true
    }

    fn constraints(&mut self, z: &[f64], g: &mut [f64]) -> bool {
        let k_max = self.segments();
        if !self.evaluate(z) {
            return false;
        }
        let (mesh, jets) = (&self.phase.mesh, &self.jets);
        let dur = z[self.t0() + 1];
        for k in 0..k_max {
            let h = dur * (mesh[k + 1] - mesh[k]);
            let (fa, fb, fm) = (&jets[k].f, &jets[k + 1].f, &jets[k_max + 1 + k].f);
            for i in 0..N {
                let (xa, xb, xm) = (z[self.x(k) + i], z[self.x(k + 1) + i], z[self.mid(k) + i]);
                g[2 * N * k + i] = xb - xa - h / 6.0 * (fa[i] + 4.0 * fm[i] + fb[i]);
                g[2 * N * k + N + i] = xm - 0.5 * (xa + xb) - h / 8.0 * (fa[i] - fb[i]);
            }
        }
        let path0 = 2 * N * k_max;
        for k in 0..=k_max {
            g[path0 + k] = self.problem.path(&self.control(z, self.w(k))).0;
        }
        let (t0, x0, tf, xf) = self.ends(z);
        self.problem.boundary(t0, &x0, tf, &xf, &mut g[path0 + k_max + 1..], None)
    }

    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let k_max = self.segments();
        let mut p = Vec::new();
        for k in 0..k_max {
            let cols: Vec<usize> = (self.x(k)..self.x(k) + block(N, M))
                .chain(self.x(k + 1)..self.x(k + 1) + N + M)
                .chain([self.t0(), self.t0() + 1])
                .collect();
            for row in 2 * N * k..2 * N * (k + 1) {
                p.extend(cols.iter().map(|&c| (row, c)));
            }
        }
        let path0 = 2 * N * k_max;
        for k in 0..=k_max {
            p.extend((0..M).map(|j| (path0 + k, self.w(k) + j)));
        }
        let cols: Vec<usize> = self.end_columns(&EndGradient::zero()).iter().map(|c| c.0).collect();
        for b in 0..self.problem.boundary_count() {
            p.extend(cols.iter().map(|&c| (path0 + k_max + 1 + b, c)));
        }
        p
    }

    fn jacobian(&mut self, z: &[f64], v: &mut [f64]) -> bool {
        let k_max = self.segments();
        if !self.evaluate(z) {
            return false;
        }
        let (mesh, jets) = (&self.phase.mesh, &self.jets);
        let dur = z[self.t0() + 1];
        let width = block(N, M) + N + M + 2;
        let mut at = 0;
        for k in 0..k_max {
            let dtau = mesh[k + 1] - mesh[k];
            let h = dur * dtau;
            let (ja, jb, jm) = (&jets[k], &jets[k + 1], &jets[k_max + 1 + k]);
            let (ta, tb, tm) = (mesh[k], mesh[k + 1], mesh[k] + 0.5 * dtau);
            for r in 0..2 * N {
                let (i, simpson) = (r % N, r < N);
                let row = &mut v[at..at + width];
                row.fill(0.0);
                // Columns: x_k (N), w_k (M), x̄_k (N), x_{k+1} (N), w_{k+1} (M), t̃₀, T̃.
                let (cx, cw, cm, cx1, cw1, ct) = (0, N, N + M, 2 * N + M, 3 * N + M, 3 * N + 2 * M);
                let eye = |j: usize| if i == j { 1.0 } else { 0.0 };
                if simpson {
                    let c = h / 6.0;
                    for j in 0..N {
                        row[cx + j] = -eye(j) - c * ja.a[i][j];
                        row[cm + j] = -4.0 * c * jm.a[i][j];
                        row[cx1 + j] = eye(j) - c * jb.a[i][j];
                    }
                    for j in 0..M {
                        row[cw + j] = -c * (ja.b[i][j] + 2.0 * jm.b[i][j]);
                        row[cw1 + j] = -c * (jb.b[i][j] + 2.0 * jm.b[i][j]);
                    }
                    row[ct] = -c * (ja.t[i] + 4.0 * jm.t[i] + jb.t[i]);
                    row[ct + 1] =
                        -dtau / 6.0 * (ja.f[i] + 4.0 * jm.f[i] + jb.f[i]) - c * (ta * ja.t[i] + 4.0 * tm * jm.t[i] + tb * jb.t[i]);
                } else {
                    let c = h / 8.0;
                    for j in 0..N {
                        row[cx + j] = -0.5 * eye(j) - c * ja.a[i][j];
                        row[cm + j] = eye(j);
                        row[cx1 + j] = -0.5 * eye(j) + c * jb.a[i][j];
                    }
                    for j in 0..M {
                        row[cw + j] = -c * ja.b[i][j];
                        row[cw1 + j] = c * jb.b[i][j];
                    }
                    row[ct] = -c * (ja.t[i] - jb.t[i]);
                    row[ct + 1] = -dtau / 8.0 * (ja.f[i] - jb.f[i]) - c * (ta * ja.t[i] - tb * jb.t[i]);
                }
                at += width;
            }
        }
        for k in 0..=k_max {
            let g = self.problem.path(&self.control(z, self.w(k))).1;
            v[at..at + M].copy_from_slice(&g);
            at += M;
        }
        let (t0, x0, tf, xf) = self.ends(z);
        let nb = self.problem.boundary_count();
        let mut values = vec![0.0; nb];
        let mut grads = vec![EndGradient::zero(); nb];
        if !self.problem.boundary(t0, &x0, tf, &xf, &mut values, Some(&mut grads)) {
            return false;
        }
        for g in &grads {
            for (_, value) in self.end_columns(g) {
                v[at] = value;
                at += 1;
            }
        }
        true
    }
}

/// Check the mesh and the guess against each other.
fn check<const N: usize, const M: usize>(phase: &Phase<N, M>, guess: &Trajectory<N, M>) -> Result<(), CollocationError> {
    let m = &phase.mesh;
    let ok = m.len() >= 2 && m.first() == Some(&0.0) && m.last() == Some(&1.0) && m.windows(2).all(|w| w[1] > w[0]);
    if !ok {
        return Err(CollocationError::Mesh(format!("{} nodes from {:?} to {:?}", m.len(), m.first(), m.last())));
    }
    let nodes = m.len();
    if guess.states.len() != nodes || guess.controls.len() != nodes || guess.midpoints.len() + 1 != nodes {
        return Err(CollocationError::Guess {
            states: guess.states.len(),
            controls: guess.controls.len(),
            midpoints: guess.midpoints.len(),
            nodes,
        });
    }
    Ok(())
}

/// The NLP of `problem` on `phase` from `guess`: the problem, its bounds
/// and its start point, in the NLP's units.
pub fn transcribe<'p, P: OptimalControl<N, M>, const N: usize, const M: usize>(
    problem: &'p P,
    phase: &'p Phase<N, M>,
    guess: &Trajectory<N, M>,
) -> Result<(Nlp<'p, P, N, M>, Bounds, Vec<f64>), CollocationError> {
    check(phase, guess)?;
    let tr = Nlp { problem, phase, evaluated_at: Vec::new(), jets: Vec::new() };
    let (n, m) = (tr.variables(), tr.rows());
    let (s, ts, t_ref) = (phase.state_scale, phase.time_scale_s, phase.time_origin_s);
    let mut z = vec![0.0; n];
    let (mut lo, mut hi) = (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]);
    let k_max = tr.segments();
    for k in 0..=k_max {
        let mut put_state = |at: usize, x: &[f64; N], z: &mut [f64]| {
            for i in 0..N {
                z[at + i] = x[i] / s[i];
                lo[at + i] = phase.state_bounds.0[i] / s[i];
                hi[at + i] = phase.state_bounds.1[i] / s[i];
            }
        };
        put_state(tr.x(k), &guess.states[k], &mut z);
        if k < k_max {
            put_state(tr.mid(k), &guess.midpoints[k], &mut z);
        }
        for j in 0..M {
            z[tr.w(k) + j] = guess.controls[k][j];
            lo[tr.w(k) + j] = phase.control_bounds.0[j];
            hi[tr.w(k) + j] = phase.control_bounds.1[j];
        }
    }
    let t0 = tr.t0();
    z[t0] = (guess.start_s - t_ref) / ts;
    z[t0 + 1] = guess.duration_s / ts;
    (lo[t0], hi[t0]) = ((phase.start_bounds_s.0 - t_ref) / ts, (phase.start_bounds_s.1 - t_ref) / ts);
    (lo[t0 + 1], hi[t0 + 1]) = (phase.duration_bounds_s.0 / ts, phase.duration_bounds_s.1 / ts);
    let path0 = 2 * N * k_max;
    let (mut g_lo, mut g_hi) = (vec![0.0; m], vec![0.0; m]);
    for k in 0..=k_max {
        (g_lo[path0 + k], g_hi[path0 + k]) = phase.path_bounds;
    }
    Ok((tr, Bounds { x_lower: lo, x_upper: hi, g_lower: g_lo, g_upper: g_hi }, z))
}

impl<P: OptimalControl<N, M>, const N: usize, const M: usize> Nlp<'_, P, N, M> {
    /// The trajectory of the NLP's point `z`, in physical units.
    pub fn trajectory(&self, z: &[f64]) -> Trajectory<N, M> {
        let k_max = self.segments();
        let (start_s, duration_s) = self.times(z);
        Trajectory {
            start_s,
            duration_s,
            mesh: self.phase.mesh.clone(),
            states: (0..=k_max).map(|k| self.state(z, self.x(k))).collect(),
            controls: (0..=k_max).map(|k| self.control(z, self.w(k))).collect(),
            midpoints: (0..k_max).map(|k| self.state(z, self.mid(k))).collect(),
        }
    }

    /// The violations at `z` by kind (defects, path, boundary), and the
    /// worst constraint named.
    pub fn violations(&mut self, z: &[f64], bounds: &Bounds) -> (f64, f64, f64, String) {
        let k_max = self.segments();
        let m = bounds.g_lower.len();
        let mut g = vec![0.0; m];
        let evaluated = Problem::constraints(self, z, &mut g);
        let violation = |r: usize| {
            if evaluated {
                (bounds.g_lower[r] - g[r]).max(g[r] - bounds.g_upper[r]).max(0.0)
            } else {
                f64::INFINITY
            }
        };
        let worst_in =
            |rows: std::ops::Range<usize>| rows.map(|r| (violation(r), r)).fold((0.0_f64, 0), |a, b| if b.0 > a.0 { b } else { a });
        let path0 = 2 * N * k_max;
        let (max_defect, rd) = worst_in(0..path0);
        let (max_path, rp) = worst_in(path0..path0 + k_max + 1);
        let (max_boundary, rb) = worst_in(path0 + k_max + 1..m);
        let worst = if max_defect >= max_path.max(max_boundary) {
            let (k, i) = (rd / (2 * N), rd % (2 * N));
            format!("the {} defect of state {} on segment {k} ({max_defect:.2e})", if i < N { "Simpson" } else { "Hermite" }, i % N)
        } else if max_boundary >= max_path {
            format!("boundary condition {} ({max_boundary:.2e})", rb - path0 - k_max - 1)
        } else {
            format!("the path constraint at node {} ({max_path:.2e})", rp - path0)
        };
        (max_defect, max_path, max_boundary, worst)
    }
}

/// Solve `problem` on `phase` from `guess` with IPOPT's `options`.
pub fn solve<P: OptimalControl<N, M>, const N: usize, const M: usize>(
    problem: &P,
    phase: &Phase<N, M>,
    guess: &Trajectory<N, M>,
    options: &Options,
) -> Result<Solved<N, M>, CollocationError> {
    solve_from(problem, phase, guess, None, options)
}

/// [`solve`] from `guess` and, when given, multipliers in the NLP's layout
/// (IPOPT's warm start; the options set `warm_start_init_point`).
pub fn solve_from<P: OptimalControl<N, M>, const N: usize, const M: usize>(
    problem: &P,
    phase: &Phase<N, M>,
    guess: &Trajectory<N, M>,
    multipliers: Option<&Multipliers>,
    options: &Options,
) -> Result<Solved<N, M>, CollocationError> {
    let (mut nlp, bounds, z) = transcribe(problem, phase, guess)?;
    let sol = nlp_ipopt::solve_warm(&mut nlp, &bounds, &z, multipliers, options)?;
    let (max_defect, max_path, max_boundary, worst) = nlp.violations(&sol.x, &bounds);
    Ok(Solved {
        trajectory: nlp.trajectory(&sol.x),
        status: sol.status,
        iterations: sol.iterations,
        objective: sol.objective,
        max_defect,
        max_boundary,
        max_path,
        worst,
        multipliers: sol.multipliers,
    })
}

/// The system flown with the trajectory's controls interpolated.
struct Flown<'a, P, const N: usize, const M: usize> {
    problem: &'a P,
    trajectory: &'a Trajectory<N, M>,
}

impl<P: OptimalControl<N, M>, const N: usize, const M: usize> Ode<N> for Flown<'_, P, N, M> {
    type Error = f64;
    fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N]) -> Result<(), f64> {
        *dy = self.problem.rhs(t, y, &self.trajectory.control_at(t)).ok_or(t)?;
        Ok(())
    }
}

/// Each segment re-propagated from its first node (DOP853 at `tol`, the
/// controls linear): the scaled miss at the next node, max over states.
pub fn segment_errors<P: OptimalControl<N, M>, const N: usize, const M: usize>(
    problem: &P,
    phase: &Phase<N, M>,
    tr: &Trajectory<N, M>,
    tol: &Tolerances,
) -> Vec<f64> {
    let flown = Flown { problem, trajectory: tr };
    (0..tr.mesh.len() - 1)
        .map(|k| match integrate(&flown, tr.node_epoch(k), &tr.states[k], tr.node_epoch(k + 1), tol, |_| Control::Continue) {
            Ok((_, y, _)) => (0..N).map(|i| ((y[i] - tr.states[k + 1][i]) / phase.state_scale[i]).abs()).fold(0.0, f64::max),
            Err(_) => f64::INFINITY,
        })
        .collect()
}

/// The trajectory re-propagated from node `from` through every later
/// node (the states there, node `from`'s first).
pub fn repropagate<P: OptimalControl<N, M>, const N: usize, const M: usize>(
    problem: &P,
    tr: &Trajectory<N, M>,
    from: usize,
    tol: &Tolerances,
) -> Option<Vec<[f64; N]>> {
    let flown = Flown { problem, trajectory: tr };
    let mut y = *tr.states.get(from)?;
    let mut out = vec![y];
    for k in from..tr.mesh.len() - 1 {
        y = integrate(&flown, tr.node_epoch(k), &y, tr.node_epoch(k + 1), tol, |_| Control::Continue).ok()?.1;
        out.push(y);
    }
    Some(out)
}

/// The mesh with every segment whose error exceeds `tol` halved, and the
/// trajectory carried to it: the new node at an old midpoint takes its
/// collocated state, the new midpoints the Hermite cubic of the segment
/// (`x(σ) = h₀₀ x_k + h₁₀ h f_k + h₀₁ x_{k+1} + h₁₁ h f_{k+1}`), the
/// controls linear. `None` when no segment exceeds it.
pub fn refine<P: OptimalControl<N, M>, const N: usize, const M: usize>(
    problem: &P,
    tr: &Trajectory<N, M>,
    errors: &[f64],
    tol: f64,
) -> Option<Trajectory<N, M>> {
    if errors.iter().all(|&e| e <= tol) {
        return None;
    }
    let mut out =
        Trajectory { start_s: tr.start_s, duration_s: tr.duration_s, mesh: vec![], states: vec![], controls: vec![], midpoints: vec![] };
    let cubic = |k: usize, sigma: f64| -> [f64; N] {
        let (ta, tb) = (tr.node_epoch(k), tr.node_epoch(k + 1));
        let h = tb - ta;
        let fa = problem.rhs(ta, &tr.states[k], &tr.controls[k]).unwrap_or([0.0; N]);
        let fb = problem.rhs(tb, &tr.states[k + 1], &tr.controls[k + 1]).unwrap_or([0.0; N]);
        let (s2, s3) = (sigma * sigma, sigma * sigma * sigma);
        let (h00, h10, h01, h11) = (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + sigma, -2.0 * s3 + 3.0 * s2, s3 - s2);
        core::array::from_fn(|i| h00 * tr.states[k][i] + h10 * h * fa[i] + h01 * tr.states[k + 1][i] + h11 * h * fb[i])
    };
    for (k, &error) in errors.iter().enumerate().take(tr.mesh.len() - 1) {
        out.mesh.push(tr.mesh[k]);
        out.states.push(tr.states[k]);
        out.controls.push(tr.controls[k]);
        if error > tol {
            out.midpoints.push(cubic(k, 0.25));
            out.mesh.push(0.5 * (tr.mesh[k] + tr.mesh[k + 1]));
            out.states.push(tr.midpoints[k]);
            out.controls.push(core::array::from_fn(|j| 0.5 * (tr.controls[k][j] + tr.controls[k + 1][j])));
            out.midpoints.push(cubic(k, 0.75));
        } else {
            out.midpoints.push(tr.midpoints[k]);
        }
    }
    let last = tr.mesh.len() - 1;
    out.mesh.push(1.0);
    out.states.push(tr.states[last]);
    out.controls.push(tr.controls[last]);
    Some(out)
}

/// The multipliers `m` of a solution on a mesh of `nodes` nodes carried to
/// the mesh [`refine`] makes with `errors` and `tol` (`boundary` boundary
/// conditions): a halved segment's Simpson multipliers to both halves (they
/// approximate the costate, independent of the step) and half its Hermite
/// ones (of the order of the step), a new node's path and bound
/// multipliers half the mean of its neighbours', its state's bound
/// multipliers the old midpoint's; all else as it was.
pub fn carry_multipliers<const N: usize, const M: usize>(
    m: &Multipliers,
    nodes: usize,
    errors: &[f64],
    tol: f64,
    boundary: usize,
) -> Multipliers {
    let b = block(N, M);
    let segments = nodes - 1;
    let (mut g, mut lo, mut up) = (Vec::new(), Vec::new(), Vec::new());
    let var = |v: &[f64], at: usize, len: usize| v[at..at + len].to_vec();
    let half_mean = |v: &[f64], a: usize, c: usize, len: usize| (0..len).map(|j| 0.25 * (v[a + j] + v[c + j])).collect::<Vec<f64>>();
    for k in 0..segments {
        let split = errors.get(k).is_some_and(|&e| e > tol);
        let rows = &m.constraints[2 * N * k..2 * N * (k + 1)];
        for (dst, src) in [(&mut lo, &m.lower), (&mut up, &m.upper)] {
            dst.extend(var(src, k * b, N + M));
            dst.extend(var(src, k * b + N + M, N));
            if split {
                dst.extend(var(src, k * b + N + M, N));
                dst.extend(half_mean(src, k * b + N, (k + 1) * b + N, M));
                dst.extend(var(src, k * b + N + M, N));
            }
        }
        let copies = if split { 2 } else { 1 };
        for _ in 0..copies {
            g.extend_from_slice(&rows[..N]);
            g.extend(rows[N..].iter().map(|v| if split { 0.5 * v } else { *v }));
        }
    }
    for (dst, src) in [(&mut lo, &m.lower), (&mut up, &m.upper)] {
        dst.extend(var(src, segments * b, N + M + 2));
    }
    let path0 = 2 * N * segments;
    for k in 0..nodes {
        g.push(m.constraints[path0 + k]);
        if k < segments && errors.get(k).is_some_and(|&e| e > tol) {
            g.push(0.25 * (m.constraints[path0 + k] + m.constraints[path0 + k + 1]));
        }
    }
    g.extend_from_slice(&m.constraints[path0 + nodes..path0 + nodes + boundary]);
    Multipliers { constraints: g, lower: lo, upper: up }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::low_thrust::orbit_raising::{guess, phase, OrbitRaising};

    #[test]
    fn orbit_raising_reaches_the_published_radius_and_the_mesh_refines_until_the_flight_agrees() {
        let p = phase(11);
        let options = Options::quiet(1e-10, 1e-10, 500);
        let mut sol = solve(&OrbitRaising, &p, &guess(&p), &options).unwrap();
        assert!(sol.status.converged(), "{:?}: {}", sol.status, sol.worst);
        let coarse = sol.trajectory.states.last().unwrap()[0];
        let tol = Tolerances { rtol: 1e-12, atol: 1e-12, error_components: 4, ..Tolerances::default() };
        let mut errors = segment_errors(&OrbitRaising, &p, &sol.trajectory, &tol);
        let first = errors.iter().cloned().fold(0.0, f64::max);
        let mut phase = p;
        while let Some(finer) = refine(&OrbitRaising, &sol.trajectory, &errors, 1e-8) {
            phase.mesh = finer.mesh.clone();
            sol = solve(&OrbitRaising, &phase, &finer, &options).unwrap();
            errors = segment_errors(&OrbitRaising, &phase, &sol.trajectory, &tol);
            assert!(sol.status.converged() && phase.mesh.len() < 1000);
        }
        let last = errors.iter().cloned().fold(0.0, f64::max);
        assert!(first > 1e-8 && last <= 1e-8, "{first:e} → {last:e}");
        // Bryson & Ho's r_f = 1.525 at its printed precision (10 segments
        // give 1.5192, the refined mesh 1.52511).
        let rf = sol.trajectory.states.last().unwrap()[0];
        assert!((rf - 1.525).abs() < 5e-4, "r_f = {rf} on {} nodes", phase.mesh.len());
        assert!((coarse - 1.525).abs() > 1e-3, "the coarse mesh was already converged: {coarse}");
        eprintln!(
            "orbit raising: r_f {coarse:.7} on 10 segments, {rf:.7} on {} nodes; segment error {first:.1e} → {last:.1e}",
            phase.mesh.len()
        );
        // The whole flight with the controls interpolated arrives where
        // the collocation says.
        let flown = repropagate(&OrbitRaising, &sol.trajectory, 0, &tol).unwrap();
        let miss = (0..4).map(|i| (flown.last().unwrap()[i] - sol.trajectory.states.last().unwrap()[i]).abs()).fold(0.0, f64::max);
        assert!(miss < 1e-5, "{miss:e}");
    }

    #[test]
    fn multipliers_carried_to_a_refined_mesh_fit_it_and_warm_start_the_solve() {
        let p = phase(11);
        let options = Options::quiet(1e-10, 1e-10, 500);
        let sol = solve(&OrbitRaising, &p, &guess(&p), &options).unwrap();
        let tol = Tolerances { rtol: 1e-12, atol: 1e-12, error_components: 4, ..Tolerances::default() };
        let errors = segment_errors(&OrbitRaising, &p, &sol.trajectory, &tol);
        let finer = refine(&OrbitRaising, &sol.trajectory, &errors, 1e-6).unwrap();
        let carried = carry_multipliers::<4, 2>(&sol.multipliers, p.mesh.len(), &errors, 1e-6, 6);
        let mut q = p.clone();
        q.mesh = finer.mesh.clone();
        let (_, bounds, z) = transcribe(&OrbitRaising, &q, &finer).unwrap();
        assert_eq!((carried.constraints.len(), carried.lower.len(), carried.upper.len()), (bounds.g_lower.len(), z.len(), z.len()));
        let cold = solve(&OrbitRaising, &q, &finer, &options).unwrap();
        let warm_options = options
            .clone()
            .with("warm_start_init_point", nlp_ipopt::OptionValue::Word("yes".into()))
            .with("warm_start_bound_push", nlp_ipopt::OptionValue::Number(1e-9))
            .with("warm_start_mult_bound_push", nlp_ipopt::OptionValue::Number(1e-9))
            .with("mu_init", nlp_ipopt::OptionValue::Number(1e-6));
        let warm = solve_from(&OrbitRaising, &q, &finer, Some(&carried), &warm_options).unwrap();
        assert!(cold.status.converged() && warm.status.converged());
        let (rc, rw) = (cold.trajectory.states.last().unwrap()[0], warm.trajectory.states.last().unwrap()[0]);
        assert!((rc - rw).abs() < 1e-7, "{rc} vs {rw}");
        assert!(warm.iterations < cold.iterations, "warm {} vs cold {}", warm.iterations, cold.iterations);
    }

    #[test]
    fn a_bad_mesh_or_guess_is_refused_before_the_solve() {
        let mut p = phase(5);
        let g = guess(&p);
        p.mesh[2] = p.mesh[1];
        assert!(matches!(solve(&OrbitRaising, &p, &g, &Options::quiet(1e-8, 1e-8, 10)), Err(CollocationError::Mesh(_))));
        let p = phase(6);
        assert!(matches!(solve(&OrbitRaising, &p, &g, &Options::quiet(1e-8, 1e-8, 10)), Err(CollocationError::Guess { nodes: 6, .. })));
    }
}
