//! Halo orbits of the CR3BP about a collinear point, by differential
//! correction and natural-parameter continuation (Howell, "Three-
//! dimensional, periodic, 'halo' orbits", *Celestial Mechanics* 32, 1984;
//! docs/METHODS.md §9.2).
//!
//! A halo is symmetric about the x–z plane: it crosses `y = 0`
//! perpendicularly, `x₀ = (x, 0, z, 0, ẏ, 0)`, and again half a period
//! later. With `Φ` the STM to that crossing and `f = ρ̈` there, the
//! crossing's own shift `δt = −δy/ẏ` gives the corrections
//!
//! `δẋ = (Φ₃ⱼ − ẍ Φ₁ⱼ/ẏ) δx₀ⱼ`, `δż = (Φ₅ⱼ − z̈ Φ₁ⱼ/ẏ) δx₀ⱼ`,
//!
//! over the free components `j` of `x₀`. The family is followed in three
//! stages, each from the previous one's solution:
//!
//! 1. the planar Lyapunov family from its linear seed
//!    `x₀ = x_L − A`, `ẏ₀ = k ω A` (`ω` the in-plane frequency,
//!    `ω² = (2 − c₂ + √(9c₂² − 8c₂))/2`, `k = (ω² + 1 + 2c₂)/(2ω)`,
//!    `c₂ = μ/γ³ + (1 − μ)/(1 ± γ)³`), `ẏ₀` free, `ẋ = 0` targeted;
//! 2. along it, the orbit where its out-of-plane block of the monodromy
//!    has trace 2 (an eigenvalue pair at 1: the halo family branches off),
//!    found by bisection on the amplitude;
//! 3. the halo family from there in `z₀` (`x₀`, `ẏ₀` free, `ẋ = ż = 0`),
//!    until the Jacobi constant passes the one asked, then with `C`
//!    itself held (`x₀`, `z₀`, `ẏ₀` free, the row `∂C/∂x₀` added).

use crate::physics::cr3bp::{stm, Collinear, Cr3bp};
use crate::physics::dop853::{integrate, Control, DenseStep, Tolerances};
use crate::physics::dynamics::with_identity;
use serde::{Deserialize, Serialize};

/// Which half of the family: the sign of `z` at the x–z crossings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Branch {
    /// `z > 0` at both crossings (Howell's class I).
    Northern,
    /// `z < 0` (class II), the mirror image in `z`.
    Southern,
}

/// A periodic orbit of the family, non-dimensional.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Halo {
    /// The state at the crossing nearer the smaller primary,
    /// `(x, 0, z, 0, ẏ, 0)`.
    pub x0: [f64; 6],
    /// The period.
    pub period: f64,
    /// The Jacobi constant.
    pub jacobi: f64,
    /// The largest `|z|` along the orbit.
    pub z_amplitude: f64,
    /// `max |x(T) − x(0)|` after one whole period from `x0`.
    pub periodicity: f64,
    /// The monodromy matrix `Φ(T, 0)`.
    pub monodromy: [[f64; 6]; 6],
}

/// Why no halo was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HaloError {
    /// The asked Jacobi constant is not finite.
    #[error("the Jacobi constant {0} is not a finite number")]
    BadJacobi(f64),
    /// The orbit did not come back to `y = 0`.
    #[error("the trajectory from {0:?} did not cross y = 0 again within 10 time units")]
    NoCrossing([f64; 6]),
    /// A correction did not converge.
    #[error("the differential correction of the {stage} did not converge: residual {residual:e} after {iterations} iterations")]
    NotConverged {
        /// Which stage: Lyapunov, bifurcation, halo, fixed Jacobi.
        stage: &'static str,
        /// The last residual.
        residual: f64,
        /// Iterations made.
        iterations: usize,
    },
    /// No bifurcation along the Lyapunov family in the amplitudes tried.
    #[error("no halo bifurcation on the Lyapunov family below amplitude {0}")]
    NoBifurcation(f64),
    /// The family's Jacobi constants do not reach the one asked.
    #[error("the halo family from its bifurcation (C = {from}) to z₀ = {z0_reached} does not reach C = {asked}")]
    OutOfFamily {
        /// The constant asked.
        asked: f64,
        /// The constant at the bifurcation.
        from: f64,
        /// How far the continuation went in `z₀`.
        z0_reached: f64,
    },
}

/// The integrator's settings for the CR3BP (non-dimensional time).
pub const TOLERANCES: Tolerances = Tolerances { rtol: 1e-13, atol: 1e-14, error_components: 6, h_max: 0.05, max_steps: 200_000 };

/// The tolerance of every correction, on the crossing's `ẋ`, `ż` and on
/// `C`.
const CONVERGED: f64 = 1e-12;

/// The state and STM at the first perpendicular-candidate crossing of
/// `y = 0` after `t = 0.1` (so the start is not found), and its time;
/// located by Newton's method on the step's interpolant.
fn half_period(sys: &Cr3bp, x0: &[f64; 6]) -> Result<(f64, [f64; 42]), HaloError> {
    let mut hit: Option<DenseStep<42>> = None;
    let mut y_prev = x0[1];
    let mut t_prev = 0.0;
    let _ = integrate(sys, 0.0, &with_identity(x0), 10.0, &TOLERANCES, |d| {
        let y_end = d.state_at(d.t_end())[1];
        let crossed = t_prev > 0.1 && (y_prev > 0.0) != (y_end > 0.0);
        t_prev = d.t_end();
        y_prev = y_end;
        if crossed {
            hit = Some(d.clone());
            Control::Stop
        } else {
            Control::Continue
        }
    });
    let d = hit.ok_or(HaloError::NoCrossing(*x0))?;
    let mut t = d.t + 0.5 * d.h;
    for _ in 0..30 {
        let s = d.state_at(t);
        let dt = s[1] / s[4];
        t -= dt;
        if dt.abs() < 1e-15 {
            break;
        }
    }
    Ok((t, d.state_at(t)))
}

/// One Newton step of the correction: `free` the indices of `x₀` varied,
/// `rows` the crossing's residuals `ẋ`, `ż` wanted and, when `jacobi` is
/// some `C*`, `C(x₀) − C*`. Returns the residual before the step.
fn correct(sys: &Cr3bp, x0: &mut [f64; 6], free: &[usize], want_z: bool, jacobi: Option<f64>) -> Result<f64, HaloError> {
    let (_, y) = half_period(sys, x0)?;
    let phi = stm(&y);
    let f = sys.acceleration(&[y[0], y[1], y[2], y[3], y[4], y[5]]);
    let mut rows: heapless::Vec<([f64; 3], f64), 3> = heapless::Vec::new();
    let row = |k: usize, fk: f64| -> [f64; 3] { core::array::from_fn(|c| free.get(c).map_or(0.0, |&j| phi[k][j] - fk * phi[1][j] / y[4])) };
    let _ = rows.push((row(3, f[0]), y[3]));
    if want_z {
        let _ = rows.push((row(5, f[2]), y[5]));
    }
    if let Some(c) = jacobi {
        let g = sys.jacobi_gradient(x0);
        let _ = rows.push((core::array::from_fn(|c| free.get(c).map_or(0.0, |&j| g[j])), sys.jacobi(x0) - c));
    }
    let residual = rows.iter().fold(0.0_f64, |m, r| m.max(r.1.abs()));
    let n = free.len();
    let mut a = nalgebra::DMatrix::<f64>::zeros(rows.len(), n);
    let mut b = nalgebra::DVector::<f64>::zeros(rows.len());
    for (i, (r, v)) in rows.iter().enumerate() {
        for c in 0..n {
            a[(i, c)] = r[c];
        }
        b[i] = -v;
    }
    // Minimum-norm step (rows ≤ unknowns): δ = Aᵀ (A Aᵀ)⁻¹ b.
    let aat = &a * a.transpose();
    let w = aat.lu().solve(&b).ok_or(HaloError::NotConverged { stage: "correction (singular)", residual, iterations: 0 })?;
    let delta = a.transpose() * w;
    for (c, &j) in free.iter().enumerate() {
        x0[j] += delta[c];
    }
    Ok(residual)
}

/// Iterate [`correct`] to [`CONVERGED`].
fn converge(
    sys: &Cr3bp,
    x0: &mut [f64; 6],
    free: &[usize],
    want_z: bool,
    jacobi: Option<f64>,
    stage: &'static str,
) -> Result<(), HaloError> {
    let mut residual = f64::INFINITY;
    for it in 0..30 {
        residual = correct(sys, x0, free, want_z, jacobi)?;
        if residual < CONVERGED {
            return Ok(());
        }
        if !residual.is_finite() || it > 3 && residual > 1.0 {
            break;
        }
    }
    Err(HaloError::NotConverged { stage, residual, iterations: 30 })
}

/// The orbit through a corrected `x0`: period, Jacobi constant,
/// amplitude, monodromy and periodicity over one whole period.
fn describe(sys: &Cr3bp, x0: &[f64; 6]) -> Result<Halo, HaloError> {
    let (t_half, _) = half_period(sys, x0)?;
    let period = 2.0 * t_half;
    let mut z_amplitude = x0[2].abs();
    let (_, y, _) = integrate(sys, 0.0, &with_identity(x0), period, &TOLERANCES, |d| {
        for k in 1..=8 {
            z_amplitude = z_amplitude.max(d.state_at(d.t + d.h * k as f64 / 8.0)[2].abs());
        }
        Control::Continue
    })
    .map_err(|_| HaloError::NoCrossing(*x0))?;
    let periodicity = (0..6).fold(0.0_f64, |m, k| m.max((y[k] - x0[k]).abs()));
    Ok(Halo { x0: *x0, period, jacobi: sys.jacobi(x0), z_amplitude, periodicity, monodromy: stm(&y) })
}

/// The trace of the out-of-plane block `[[Φ₂₂, Φ₂₅], [Φ₅₂, Φ₅₅]]` of a
/// planar orbit's monodromy, less 2: zero where the halo family branches.
fn vertical_index(sys: &Cr3bp, x0: &[f64; 6]) -> Result<f64, HaloError> {
    let m = describe(sys, x0)?.monodromy;
    Ok(m[2][2] + m[5][5] - 2.0)
}

/// The planar Lyapunov orbit of amplitude `a` about `point`, corrected.
fn lyapunov(sys: &Cr3bp, point: Collinear, a: f64, guess_vy: Option<f64>) -> Result<[f64; 6], HaloError> {
    let xl = sys.collinear_x(point);
    let gamma = (xl - (1.0 - sys.mu)).abs();
    let mu = sys.mu;
    let c2 = match point {
        Collinear::L1 => mu / gamma.powi(3) + (1.0 - mu) / (1.0 - gamma).powi(3),
        Collinear::L2 => mu / gamma.powi(3) + (1.0 - mu) / (1.0 + gamma).powi(3),
    };
    let w = ((2.0 - c2 + (9.0 * c2 * c2 - 8.0 * c2).sqrt()) / 2.0).sqrt();
    let k = (w * w + 1.0 + 2.0 * c2) / (2.0 * w);
    let mut x0 = [xl - a, 0.0, 0.0, 0.0, guess_vy.unwrap_or(k * w * a), 0.0];
    converge(sys, &mut x0, &[4], false, None, "Lyapunov orbit")?;
    Ok(x0)
}

/// The halo of Jacobi constant `jacobi` about `point` on `branch`
/// (module documentation), and the family's orbits passed on the way
/// (for figures: one every continuation step).
pub fn halo_with_jacobi(sys: &Cr3bp, point: Collinear, branch: Branch, jacobi: f64) -> Result<(Halo, Vec<Halo>), HaloError> {
    if !jacobi.is_finite() {
        return Err(HaloError::BadJacobi(jacobi));
    }
    // Stage 1–2: walk the Lyapunov family up in amplitude until the
    // vertical index changes sign, then bisect.
    let step = 2e-3;
    let mut a = step;
    let mut prev = lyapunov(sys, point, a, None)?;
    let mut idx_prev = vertical_index(sys, &prev)?;
    let mut slope = 0.0; // dẏ₀/dA, the secant predictor
    let (mut lo, mut hi) = loop {
        let next_a = a + step;
        let next = lyapunov(sys, point, next_a, (a > step).then_some(prev[4] + slope * step))?;
        slope = (next[4] - prev[4]) / step;
        let idx = vertical_index(sys, &next)?;
        if (idx > 0.0) != (idx_prev > 0.0) {
            break ((a, prev), (next_a, next));
        }
        if next_a > 0.2 {
            return Err(HaloError::NoBifurcation(next_a));
        }
        (a, prev, idx_prev) = (next_a, next, idx);
    };
    let idx_lo = vertical_index(sys, &lo.1)?;
    for _ in 0..40 {
        let mid_a = 0.5 * (lo.0 + hi.0);
        let mid = lyapunov(sys, point, mid_a, Some(lo.1[4]))?;
        if (vertical_index(sys, &mid)? > 0.0) == (idx_lo > 0.0) {
            lo = (mid_a, mid);
        } else {
            hi = (mid_a, mid);
        }
    }
    let bifurcation = hi.1;
    let c_bifurcation = sys.jacobi(&bifurcation);
    // Stage 3: the halo family in z₀, a secant predictor from the last two.
    let sign = match branch {
        Branch::Northern => 1.0,
        Branch::Southern => -1.0,
    };
    let dz = 2e-3;
    let mut family: Vec<[f64; 6]> = Vec::new();
    let mut x = bifurcation;
    x[2] = sign * dz;
    converge(sys, &mut x, &[0, 4], true, None, "halo orbit")?;
    family.push(x);
    let mut orbits = Vec::new();
    while sys.jacobi(&x) > jacobi {
        if x[2].abs() > 0.5 {
            return Err(HaloError::OutOfFamily { asked: jacobi, from: c_bifurcation, z0_reached: x[2] });
        }
        let mut guess = x;
        if let [.., p, q] = family.as_slice() {
            guess = core::array::from_fn(|k| 2.0 * q[k] - p[k]);
        }
        guess[2] = x[2] + sign * dz;
        converge(sys, &mut guess, &[0, 4], true, None, "halo orbit")?;
        orbits.push(describe(sys, &guess)?);
        family.push(guess);
        x = guess;
    }
    // The bracketing orbit with C held: z₀ joins the free components.
    converge(sys, &mut x, &[0, 2, 4], true, Some(jacobi), "halo orbit at the asked Jacobi constant")?;
    Ok((describe(sys, &x)?, orbits))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MU: f64 = 0.012_150_584_269_94;

    #[test]
    fn the_l2_halo_at_3_09_is_periodic_and_has_its_jacobi_constant() {
        let sys = Cr3bp { mu: MU };
        let (halo, family) = halo_with_jacobi(&sys, Collinear::L2, Branch::Northern, 3.09).unwrap();
        assert!((halo.jacobi - 3.09).abs() < 1e-10, "{}", halo.jacobi);
        assert!(halo.periodicity < 1e-10, "{:e}", halo.periodicity);
        // Every continuation step stayed on the family: periodic, and its
        // Jacobi constant falls monotonically with z₀.
        assert!(family.iter().all(|h| h.periodicity < 1e-9));
        assert!(family.windows(2).all(|w| w[1].jacobi < w[0].jacobi));
        // The southern branch is its mirror image in z (a symmetry of the
        // CR3BP): the same period, z₀ opposite.
        let (south, _) = halo_with_jacobi(&sys, Collinear::L2, Branch::Southern, 3.09).unwrap();
        assert!((south.period - halo.period).abs() < 1e-9 && (south.x0[2] + halo.x0[2]).abs() < 1e-9);
        // The monodromy is symplectic: det Φ = 1, and its eigenvalues come
        // in reciprocal pairs (two at 1 for a periodic orbit).
        let m = nalgebra::Matrix6::from_fn(|i, j| halo.monodromy[i][j]);
        assert!((m.determinant() - 1.0).abs() < 1e-6, "{}", m.determinant());
    }

    #[test]
    fn the_halo_flown_in_the_inertial_model_on_a_circular_moon_keeps_its_jacobi_constant() {
        use crate::physics::dop853::Tolerances;
        use crate::physics::earth_moon::{CircularMoon, EarthMoonDynamics, LunarForces};
        use crate::physics::synodic::{time_unit_s, SynodicFrame, MU as EM_MU, REFERENCE_DISTANCE_KM};
        use guidance_core::Epoch;
        let sys = Cr3bp { mu: EM_MU };
        let (halo, _) = halo_with_jacobi(&sys, Collinear::L2, Branch::Northern, 3.09).unwrap();
        let moon = CircularMoon { distance_km: REFERENCE_DISTANCE_KM, phase_rad: 1.1 };
        let dynamics = EarthMoonDynamics { ephemeris: &moon, forces: LunarForces::EARTH_MOON, srp_km3_s2: 0.0 };
        let t0 = 7.6e8;
        let x0 = SynodicFrame::at(&moon, Epoch(t0), false).unwrap().to_inertial(&halo.x0);
        let synodic = |t: f64, x: &[f64; 6]| SynodicFrame::at(&moon, Epoch(t), false).unwrap().to_synodic(x);
        let c0 = sys.jacobi(&synodic(t0, &x0));
        let tol = Tolerances { rtol: 1e-13, atol: 1e-12, ..Tolerances::default() };
        let mut worst = 0.0_f64;
        let t1 = t0 + halo.period * time_unit_s();
        let (_, x1, _) = integrate(&dynamics, t0, &x0, t1, &tol, |d| {
            worst = worst.max((sys.jacobi(&synodic(d.t_end(), &d.state_at(d.t_end()))) - c0).abs());
            Control::Continue
        })
        .unwrap();
        assert!((c0 - 3.09).abs() < 1e-12 && worst < 1e-12, "C₀ − 3.09 = {:e}, drift {worst:e}", c0 - 3.09);
        // And it closes: the inertial flight agrees with the CR3BP's.
        let back = synodic(t1, &x1);
        let miss = (0..6).fold(0.0_f64, |m, k| m.max((back[k] - halo.x0[k]).abs()));
        assert!(miss < 1e-9, "{miss:e}");
    }
}
