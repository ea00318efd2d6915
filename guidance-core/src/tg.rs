//! Target guidance (TG): the minimum-norm impulse sequence that meets the
//! linearised targets of the events still ahead (docs/METHODS.md §2).
//!
//! With `TCMs j = k..M` ahead and target/trigger rows `c` ahead, the targets
//! are met when `B Δv = −B₀ δx̃ₖ`, where `B` has blocks `c Φ(tⱼ, tₑ) I_v`
//! (zero when `tⱼ ≥ tₑ`: causality) and `B₀` rows `c Φ(tₖ, tₑ)`. Each row
//! here carries its block row of `B` ([`TgRow::b`]) and its right-hand side
//! `−B₀ δx̃ₖ` ([`TgRow::rhs`]); building them from the plan is the
//! executive's job.
//!
//! The solution minimises `½‖Δv‖²` among the minimisers of
//! `‖W(B Δv − rhs)‖`, `W = diag(weights)`:
//!
//! * **Cholesky path** (full row rank, `m ≤ n`): `A = W B`,
//!   `A Aᵀ λ = W rhs`, `Δv = Aᵀ λ`, the closed form `Δv = B⁺ rhs`. `AAᵀ` is
//!   factored by [`dense::cholesky`] with a pivot-ratio check; a pivot ratio
//!   below [`TgSettings::pivot_tol`] sends the problem to the other path.
//! * **Complete orthogonal decomposition** (over-determined or rank
//!   deficient): Householder QR of `Aᵀ` with column pivoting (Golub &
//!   Van Loan §5.4.1; the columns of `Aᵀ` are the rows of `A`), truncated at
//!   the numerical rank `r` (pivot norm ≤ [`TgSettings::rank_tol`] × largest
//!   row norm), gives `P A = L Q₁ᵀ` with `L` (m × r) of full column rank and
//!   `Q₁` orthonormal. Then `Δv = Q₁ L⁺ P y`: a triangular solve when
//!   `r = m`, a Householder least-squares solve of `L` otherwise. This is
//!   LAPACK's `xGELSY` organised by rows; it never forms `AᵀA` or an inverse
//!   and terminates in a fixed number of steps (no iterative SVD).
//!
//! **Free target times.** Where a flyby's C/A may happen at `tₑ + τ`,
//! `|τ| ≤ τ_max` (the plan's `Event::free_time_s`), each of its rows is
//! the quantity at the shifted C/A, `bᵢ·Δv + ċᵢ τ = rhsᵢ` with `ċᵢ` the
//! quantity's rate there, and its trigger row says where the C/A falls,
//! `b_g·Δv + ġ τ = rhs_g` (`ġ > 0`). `τ` costs nothing, so the trigger row
//! gives it: `τ = (rhs_g − b_g·Δv)/ġ`, and the event's other rows less
//! `ċᵢ/ġ` times the trigger row no longer hold it (built so by the
//! executive, the trigger rows held in [`TgProblem::times`]). Where a
//! solution's `τ` crosses its bound, that time is fixed at the bound (its
//! trigger row back among the rows with `rhs_g − ġ τ_max`, the reduced
//! rows unchanged: a row operation) and the problem solved again, the
//! most violated first, at most once per free time ([`solve_with_times`];
//! a time fixed is not released, so with two bounds active at once the
//! answer is feasible but may not be the constrained minimum).
//!
//! Row weights are `1/tolerance` of each row (km for altitudes, rad for
//! latitudes, km²/s for triggers, km and km/s for a final state); they do
//! not change an exact solution but decide the compromise of a least-squares
//! one and equilibrate the rows for both paths.

use crate::dense::{self, Reflector};
use crate::types::DeltaV;
use serde::{Deserialize, Serialize};

/// One linearised constraint row: `Σⱼ bⱼ·Δvⱼ = rhs`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TgRow<const T: usize> {
    /// `c Φ(tⱼ, tₑ) I_v` for each TCM `j` ahead (index 0 executes now);
    /// zero where `tⱼ ≥ tₑ`. Units: row units per km/s.
    pub b: [[f64; 3]; T],
    /// `−c Φ(tₖ, tₑ) δx̃ₖ`, the row's predicted miss with its sign flipped.
    pub rhs: f64,
    /// `1 / tolerance` of the row, strictly positive.
    pub weight: f64,
}

impl<const T: usize> TgRow<T> {
    /// A row with every entry zero and unit weight.
    pub const ZERO: TgRow<T> = TgRow { b: [[0.0; 3]; T], rhs: 0.0, weight: 1.0 };

    fn flat(&self) -> &[f64] {
        self.b.as_flattened()
    }
}

/// A free C/A epoch: its event's trigger row, taken out of the rows
/// (module documentation, "Free target times").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeTime<const T: usize> {
    /// `b_g·Δv + ġ τ = rhs_g`: its `b_g`, `rhs_g` and weight (used once
    /// the time is fixed).
    pub trigger: TgRow<T>,
    /// `ġ`, the trigger's rate at the C/A, km²/s², > 0.
    pub rate: f64,
    /// `τ_max`, s.
    pub bound_s: f64,
    /// `Some(τ)`: fixed at its bound by [`solve_with_times`].
    pub fixed_s: Option<f64>,
}

impl<const T: usize> FreeTime<T> {
    /// The C/A shift `τ = (rhs_g − b_g·Δv)/ġ` the impulses `x` give, s
    /// (the fixed value once fixed).
    pub fn shift_s(&self, x: &[[f64; 3]; T]) -> f64 {
        self.fixed_s.unwrap_or_else(|| (self.trigger.rhs - dense::dot(self.trigger.flat(), x.as_flattened())) / self.rate)
    }
}

/// The linear system of one TG solve.
#[derive(Debug, Clone, PartialEq)]
pub struct TgProblem<const R: usize, const T: usize> {
    /// Rows ahead (at most `R`).
    pub rows: heapless::Vec<TgRow<T>, R>,
    /// Number of TCMs ahead, including the one being computed (≤ `T`).
    pub tcms: usize,
    /// The free C/A epochs ahead, their shifts eliminated from `rows`.
    pub times: heapless::Vec<FreeTime<T>, R>,
}

impl<const R: usize, const T: usize> TgProblem<R, T> {
    /// No rows, no TCM: the storage a problem is built in.
    pub const fn new() -> Self {
        TgProblem { rows: heapless::Vec::new(), tcms: 0, times: heapless::Vec::new() }
    }
}

impl<const R: usize, const T: usize> Default for TgProblem<R, T> {
    fn default() -> Self {
        Self::new()
    }
}

/// Numerical thresholds of the TG solver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TgSettings {
    /// Smallest accepted Cholesky pivot ratio `sin²θ` (see
    /// [`dense::cholesky`]). Default 1e-8: a row is kept on the cheap path
    /// only while it is at least 1e-4 rad away from the span of the others.
    pub pivot_tol: f64,
    /// Numerical-rank threshold of the orthogonal path, relative to the
    /// largest weighted row norm. Default 1e-10.
    pub rank_tol: f64,
}

impl Default for TgSettings {
    fn default() -> Self {
        TgSettings { pivot_tol: 1e-8, rank_tol: 1e-10 }
    }
}

/// Which problem the solve met.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolveCase {
    /// Full row rank, `m ≤ n`: every row met to rounding, minimum-norm Δv.
    Exact,
    /// More rows than unknowns, or rank deficient: the weighted
    /// least-squares compromise of minimum norm. The residuals say which
    /// rows are missed and by how much.
    LeastSquares,
}

/// Which factorisation produced the answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolveMethod {
    /// No rows ahead: nothing to target, zero Δv.
    NoRows,
    /// Cholesky of `W B Bᵀ W`.
    Cholesky,
    /// Complete orthogonal decomposition.
    CompleteOrthogonal,
}

/// The result of a TG solve.
#[derive(Debug, Clone, PartialEq)]
pub struct TgSolution<const R: usize, const T: usize> {
    /// The planned impulse sequence, km/s; `dv[0]` executes now, the rest
    /// are recomputed at later TCMs (receding horizon). Zero beyond
    /// [`TgProblem::tcms`].
    pub dv: [DeltaV; T],
    /// Exact or least squares.
    pub case: SolveCase,
    /// Factorisation used.
    pub method: SolveMethod,
    /// Numerical rank of `W B`.
    pub rank: usize,
    /// `Σⱼ bⱼ·Δvⱼ − rhs` for each row, in the row's own units; zero beyond
    /// the number of rows.
    pub residuals: [f64; R],
    /// The C/A shift `τ` of each of [`TgProblem::times`], s; zero beyond.
    pub times_s: [f64; R],
}

impl<const R: usize, const T: usize> TgSolution<R, T> {
    /// The impulse to execute now.
    pub fn now(&self) -> DeltaV {
        self.dv.first().copied().unwrap_or(DeltaV::ZERO)
    }
}

/// Why a TG solve produced no maneuver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TgError {
    /// No TCM ahead (`tcms == 0`) while rows are ahead.
    NoManeuverAhead,
    /// `tcms` exceeds the capacity `T`.
    TooManyTcms {
        /// Requested.
        tcms: usize,
        /// Capacity.
        capacity: usize,
    },
    /// A row holds a NaN or infinite entry.
    NonFiniteRow {
        /// Row index.
        row: usize,
    },
    /// A row weight is not finite and positive.
    BadWeight {
        /// Row index.
        row: usize,
    },
    /// The factorisation produced a non-finite Δv (overflow).
    NonFiniteSolution,
    /// A free time holds a non-finite entry or a rate that is not
    /// positive.
    BadFreeTime {
        /// Index into [`TgProblem::times`].
        time: usize,
    },
    /// A free time fixed at its bound found no room among the rows.
    RowCapacity,
}

/// Solve the TG problem (see the module documentation for the method).
pub fn solve<const R: usize, const T: usize>(problem: &TgProblem<R, T>, settings: &TgSettings) -> Result<TgSolution<R, T>, TgError> {
    let tcms = problem.tcms;
    if tcms > T {
        return Err(TgError::TooManyTcms { tcms, capacity: T });
    }
    for (i, row) in problem.rows.iter().enumerate() {
        if !(row.rhs.is_finite() && row.flat().iter().all(|v| v.is_finite())) {
            return Err(TgError::NonFiniteRow { row: i });
        }
        if !(row.weight.is_finite() && row.weight > 0.0) {
            return Err(TgError::BadWeight { row: i });
        }
    }
    let m = problem.rows.len();
    let n = 3 * tcms;
    let mut out = TgSolution {
        dv: [DeltaV::ZERO; T],
        case: SolveCase::Exact,
        method: SolveMethod::NoRows,
        rank: 0,
        residuals: [0.0; R],
        times_s: [0.0; R],
    };
    if m == 0 {
        return Ok(out);
    }
    if tcms == 0 {
        return Err(TgError::NoManeuverAhead);
    }
    let mut x = [[0.0; 3]; T];
    let cheap = m <= n && solve_cholesky(problem, n, settings.pivot_tol, &mut x);
    if cheap {
        out.method = SolveMethod::Cholesky;
        out.rank = m;
    } else {
        out.method = SolveMethod::CompleteOrthogonal;
        out.rank = solve_cod(problem, n, settings.rank_tol, &mut x);
    }
    out.case = if out.rank == m { SolveCase::Exact } else { SolveCase::LeastSquares };
    if !x.as_flattened().iter().all(|v| v.is_finite()) {
        return Err(TgError::NonFiniteSolution);
    }
    for (res, row) in out.residuals.iter_mut().zip(&problem.rows) {
        *res = dense::dot(row.flat(), x.as_flattened()) - row.rhs;
    }
    for (dv, xj) in out.dv.iter_mut().zip(x) {
        *dv = DeltaV(xj);
    }
    Ok(out)
}

/// Solve the TG problem with its free times (module documentation, "Free
/// target times"): [`solve`], then each time whose shift crosses its
/// bound fixed there, the most violated first, and solved again. The
/// problem is left as last solved (fixed times' trigger rows among its
/// rows): solve a problem once, as [`crate::plan::Plan`] builds it.
#[inline(never)]
pub fn solve_with_times<const R: usize, const T: usize>(
    problem: &mut TgProblem<R, T>,
    settings: &TgSettings,
) -> Result<TgSolution<R, T>, TgError> {
    for (i, t) in problem.times.iter().enumerate() {
        let finite = t.trigger.rhs.is_finite() && t.trigger.flat().iter().all(|v| v.is_finite()) && t.bound_s.is_finite();
        if !(finite && t.rate > 0.0 && t.rate.is_finite() && t.bound_s >= 0.0) {
            return Err(TgError::BadFreeTime { time: i });
        }
    }
    let mut sol = solve(problem, settings)?;
    for _ in 0..problem.times.len() {
        let x = sol.dv.map(|d| d.0);
        let mut worst: Option<(usize, f64)> = None;
        for (i, t) in problem.times.iter().enumerate().filter(|(_, t)| t.fixed_s.is_none()) {
            let tau = t.shift_s(&x);
            if tau.abs() > t.bound_s && worst.is_none_or(|(_, w)| tau.abs() - t.bound_s > w) {
                worst = Some((i, tau.abs() - t.bound_s));
            }
        }
        let Some(t) = worst.and_then(|(i, _)| problem.times.get_mut(i)) else { break };
        let tau = t.bound_s.copysign(t.shift_s(&x));
        t.fixed_s = Some(tau);
        let row = TgRow { rhs: t.trigger.rhs - t.rate * tau, ..t.trigger };
        problem.rows.push(row).map_err(|_| TgError::RowCapacity)?;
        sol = solve(problem, settings)?;
    }
    let x = sol.dv.map(|d| d.0);
    for (tau, t) in sol.times_s.iter_mut().zip(&problem.times) {
        *tau = t.shift_s(&x);
    }
    Ok(sol)
}

/// Normal-equation path; `false` when a pivot is too small (nothing
/// written to `x` then).
#[inline(never)]
fn solve_cholesky<const R: usize, const T: usize>(p: &TgProblem<R, T>, n: usize, pivot_tol: f64, x: &mut [[f64; 3]; T]) -> bool {
    let m = p.rows.len();
    let mut g = [[0.0; R]; R];
    for (i, (gi, ri)) in g.iter_mut().zip(&p.rows).enumerate() {
        let bi = ri.flat().get(..n).unwrap_or(&[]);
        for (gij, rj) in gi.iter_mut().zip(&p.rows).take(i + 1) {
            *gij = ri.weight * rj.weight * dense::dot(bi, rj.flat());
        }
    }
    if dense::cholesky(&mut g, m, pivot_tol).is_err() {
        return false;
    }
    let mut lambda = [0.0; R];
    for (l, r) in lambda.iter_mut().zip(&p.rows) {
        *l = r.weight * r.rhs;
    }
    dense::solve_lower(&g, m, &mut lambda);
    dense::solve_lower_transposed(&g, m, &mut lambda);
    let xf = x.as_flattened_mut();
    xf.fill(0.0);
    for (l, r) in lambda.iter().zip(&p.rows) {
        dense::axpy(xf, l * r.weight, r.flat().get(..n).unwrap_or(&[]));
    }
    true
}

/// Complete orthogonal decomposition path; returns the numerical rank.
#[inline(never)]
fn solve_cod<const R: usize, const T: usize>(p: &TgProblem<R, T>, n: usize, rank_tol: f64, x: &mut [[f64; 3]; T]) -> usize {
    let m = p.rows.len();
    // Weighted rows A = W B and right-hand side y = W rhs; rows are swapped
    // in place as they are pivoted.
    let mut a = [[[0.0; 3]; T]; R];
    let mut y = [0.0; R];
    let mut taus = [0.0; R];
    let mut scale: f64 = 0.0;
    for ((ai, yi), r) in a.iter_mut().zip(y.iter_mut()).zip(&p.rows) {
        for (d, s) in ai.as_flattened_mut().iter_mut().zip(r.flat()).take(n) {
            *d = r.weight * s;
        }
        *yi = r.weight * r.rhs;
        scale = scale.max(dense::norm(ai.as_flattened()));
    }
    let threshold = rank_tol * scale;
    let mut rank = 0;
    for k in 0..m.min(n) {
        // Pivot: the remaining row with the largest part outside the span
        // of the rows already taken.
        let mut best = (k, -1.0);
        for (i, ai) in a.iter().enumerate().take(m).skip(k) {
            let t = dense::norm(ai.as_flattened().get(k..n).unwrap_or(&[]));
            if t > best.1 {
                best = (i, t);
            }
        }
        if !(best.1 > threshold) {
            break;
        }
        a.swap(k, best.0);
        y.swap(k, best.0);
        let (head, tail) = a.split_at_mut(k + 1);
        let Some(ak) = head.last_mut() else { break };
        let Some(xk) = ak.as_flattened_mut().get_mut(k..n) else { break };
        let Reflector { tau, .. } = dense::make_reflector(xk);
        if let Some(t) = taus.get_mut(k) {
            *t = tau;
        }
        let v = ak.as_flattened().get(k + 1..n).unwrap_or(&[]);
        for ai in tail.iter_mut().take(m.saturating_sub(k + 1)) {
            if let Some(seg) = ai.as_flattened_mut().get_mut(k..n) {
                dense::apply_reflector(v, tau, seg);
            }
        }
        rank = k + 1;
    }
    // P A = L Q₁ᵀ with L[i][j] = a[i][j] for j < min(i + 1, r).
    let l = |i: usize, j: usize| -> f64 {
        if j < (i + 1).min(rank) {
            a.get(i).map_or(f64::NAN, |ai| dense::at(ai.as_flattened(), j))
        } else {
            0.0
        }
    };
    let mut z = [0.0; R];
    if rank == m {
        // Square lower-triangular L: forward substitution.
        for i in 0..m {
            let mut s = dense::at(&y, i);
            for (j, zj) in z.iter().enumerate().take(i) {
                s -= l(i, j) * zj;
            }
            if let Some(zi) = z.get_mut(i) {
                *zi = s / l(i, i);
            }
        }
    } else {
        // Least squares min ‖L z − y‖, L (m × r) of full column rank, by
        // Householder QR of L; columns of L stored as rows of `lt`.
        let mut lt = [[0.0; R]; R];
        for (j, col) in lt.iter_mut().enumerate().take(rank) {
            for (i, c) in col.iter_mut().enumerate().take(m) {
                *c = l(i, j);
            }
        }
        for j in 0..rank {
            let (head, tail) = lt.split_at_mut(j + 1);
            let Some(cj) = head.last_mut() else { break };
            let Some(seg) = cj.get_mut(j..m) else { break };
            let Reflector { tau, .. } = dense::make_reflector(seg);
            let v = cj.get(j + 1..m).unwrap_or(&[]);
            for ck in tail.iter_mut().take(rank - j - 1) {
                if let Some(s) = ck.get_mut(j..m) {
                    dense::apply_reflector(v, tau, s);
                }
            }
            if let Some(s) = y.get_mut(j..m) {
                dense::apply_reflector(v, tau, s);
            }
        }
        // Back substitution with the r × r upper triangle R_L[j][k] = lt[k][j].
        for j in (0..rank).rev() {
            let mut s = dense::at(&y, j);
            for k in j + 1..rank {
                s -= lt.get(k).map_or(f64::NAN, |c| dense::at(c, j)) * dense::at(&z, k);
            }
            if let Some(zj) = z.get_mut(j) {
                *zj = s / lt.get(j).map_or(f64::NAN, |c| dense::at(c, j));
            }
        }
    }
    // Δv = Q₁ z = H₀ H₁ … H_{r−1} [z; 0].
    let xf = x.as_flattened_mut();
    xf.fill(0.0);
    for (xi, zi) in xf.iter_mut().zip(&z).take(rank) {
        *xi = *zi;
    }
    for k in (0..rank).rev() {
        let v = a.get(k).and_then(|ak| ak.as_flattened().get(k + 1..n)).unwrap_or(&[]);
        if let Some(seg) = xf.get_mut(k..n) {
            dense::apply_reflector(v, dense::at(&taus, k), seg);
        }
    }
    rank
}
