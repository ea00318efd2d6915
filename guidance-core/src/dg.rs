//! Differential guidance (DG), the classic TCM law (docs/METHODS.md §1).
//!
//! At TCM epoch `tₖ` with `Φ = Φ(tₖ, tₖ₊₁)` to the next guidance epoch:
//!
//! ```text
//! Δvₖ = −(ΦrvᵀΦrv + q ΦvvᵀΦvv)⁻¹ (ΦrvᵀΦrr + q ΦvvᵀΦvr) δrₖ − δvₖ
//! ```
//!
//! the minimiser of `‖δrₖ₊₁‖² + q‖δvₖ₊₁‖²` (δvₖ₊₁ before any burn at
//! `tₖ₊₁`). Derivation: with `u = δvₖ + Δvₖ`, `δrₖ₊₁ = Φrr δr + Φrv u` and
//! `δvₖ₊₁ = Φvr δr + Φvv u`; setting the gradient in `u` to zero gives the
//! 3 × 3 normal equations `M u = −N δr` above. `q` (s²) weighs velocity
//! against position; `q = 0` nulls `δrₖ₊₁` and needs `Φrv` invertible.
//!
//! `M` is symmetric positive semi-definite and is factored by Cholesky with
//! the same pivot-ratio test as target guidance: a singular or badly
//! conditioned `M` is an error, never a NaN maneuver.

use crate::dense;
use crate::types::{DeltaV, StateDev, Stm};
use serde::{Deserialize, Serialize};

/// Why a DG solve produced no maneuver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum DgError {
    /// `q` is negative or not finite.
    BadWeight,
    /// The STM or the deviation holds a NaN or infinity.
    NonFiniteInput,
    /// `M` is singular or too ill-conditioned: the pivot ratio of its
    /// Cholesky factor fell below the threshold.
    Singular {
        /// Pivot ratio found (see [`dense::cholesky`]).
        ratio: f64,
    },
}

/// Smallest accepted pivot ratio of `M` (as for target guidance).
pub const PIVOT_TOL: f64 = 1e-10;

/// The DG impulse at `tₖ` from the deviation `δx̃ₖ` (just before the burn),
/// the STM to the next guidance epoch, and the velocity weight `q_s2` (s²).
pub fn solve(dx: &StateDev, stm: &Stm, q_s2: f64) -> Result<DeltaV, DgError> {
    solve_about(dx, stm, &[0.0; 6], q_s2)
}

/// DG about a reference other than the nominal (docs/METHODS.md §7): the
/// deviation at `tₖ₊₁` is predicted as `Φ (δx̃ₖ + I_v Δvₖ) + e`, with `Φ`
/// the STM along the reference and `e` its offset
/// ([`crate::guidance_update`]); the minimiser of `‖δrₖ₊₁‖² + q‖δvₖ₊₁‖²`
/// is then
///
/// ```text
/// Δvₖ = −M⁻¹ (N δrₖ + Φrvᵀ e_r + q Φvvᵀ e_v) − δvₖ
/// ```
///
/// with `M`, `N` as in [`solve`], which is the case `e = 0`.
pub fn solve_about(dx: &StateDev, stm: &Stm, offset: &StateDev, q_s2: f64) -> Result<DeltaV, DgError> {
    if !(q_s2.is_finite() && q_s2 >= 0.0) {
        return Err(DgError::BadWeight);
    }
    if !(stm.is_finite() && dx.iter().chain(offset).all(|v| v.is_finite())) {
        return Err(DgError::NonFiniteInput);
    }
    let phi = &stm.0;
    // Column c of the block Φ_xy is phi[row][col] with row in the x block
    // (0..3 position, 3..6 velocity) and col in the y block.
    let blk =
        |r0: usize, c0: usize, i: usize, j: usize| -> f64 { phi.get(r0 + i).and_then(|r| r.get(c0 + j)).copied().unwrap_or(f64::NAN) };
    let mut m = [[0.0; 3]; 3];
    let mut rhs = [0.0; 3];
    for (i, (mi, ri)) in m.iter_mut().zip(rhs.iter_mut()).enumerate() {
        for (j, mij) in mi.iter_mut().enumerate() {
            let mut s = 0.0;
            for k in 0..3 {
                s += blk(0, 3, k, i) * blk(0, 3, k, j) + q_s2 * blk(3, 3, k, i) * blk(3, 3, k, j);
            }
            *mij = s;
        }
        let mut s = 0.0;
        for (j, dr) in dx.iter().take(3).enumerate() {
            let mut nij = 0.0;
            for k in 0..3 {
                nij += blk(0, 3, k, i) * blk(0, 0, k, j) + q_s2 * blk(3, 3, k, i) * blk(3, 0, k, j);
            }
            s += nij * dr;
        }
        for (k, (er, ev)) in offset.iter().zip(offset.iter().skip(3)).take(3).enumerate() {
            s += blk(0, 3, k, i) * er + q_s2 * blk(3, 3, k, i) * ev;
        }
        *ri = -s;
    }
    dense::cholesky(&mut m, 3, PIVOT_TOL).map_err(|e| DgError::Singular { ratio: e.ratio })?;
    dense::solve_lower(&m, 3, &mut rhs);
    dense::solve_lower_transposed(&m, 3, &mut rhs);
    let dv = [rhs[0] - dx[3], rhs[1] - dx[4], rhs[2] - dx[5]];
    if dv.iter().all(|v| v.is_finite()) {
        Ok(DeltaV(dv))
    } else {
        Err(DgError::NonFiniteInput)
    }
}
