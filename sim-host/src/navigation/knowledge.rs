//! Navigation knowledge: the true error of the on-board estimate against
//! the filter's own covariance, on the axes an analyst reads them.
//!
//! * RTN (radial, along-track, cross-track) of the nominal orbit about
//!   Jupiter: `R = r̂`, `N = (r × v)^`, `T = N × R`.
//! * The Earth line-of-sight frame of the OD surrogate (`sample.rs`):
//!   along `r − r_Earth`, the velocity's part across it, and the third.
//! * NEES `ε = eᵀ P⁻¹ e` of the 6-state error `e = δx̂ − δx`; for a
//!   consistent filter `ε ~ χ²(6)`, and the mean over `N` samples times `N`
//!   is `χ²(6N)` (Bar-Shalom, Li & Kirubarajan 2001, §5.4).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// An orthonormal triad as rows.
pub type Axes = [[f64; 3]; 3];

fn unit(a: Vector3<f64>) -> Vector3<f64> {
    a / a.norm()
}

/// RTN axes of the state `x` (Jupiter-centred).
pub fn rtn(x: &[f64; 6]) -> Axes {
    let (r, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
    let rr = unit(r);
    let n = unit(r.cross(&v));
    let t = n.cross(&rr);
    [rr.into(), t.into(), n.into()]
}

/// The Earth line-of-sight axes of the OD surrogate at `x`, Earth at `earth`.
pub fn line_of_sight(x: &[f64; 6], earth: &[f64; 6]) -> Axes {
    let u = unit(Vector3::new(x[0] - earth[0], x[1] - earth[1], x[2] - earth[2]));
    let v = Vector3::new(x[3], x[4], x[5]);
    let a = unit(v - u * v.dot(&u));
    let c = u.cross(&a);
    [u.into(), a.into(), c.into()]
}

/// The error and 1σ of one estimate on a pair of axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Knowledge {
    /// Position error on the three axes, km.
    pub err_km: [f64; 3],
    /// Position 1σ on the three axes, km.
    pub sigma_km: [f64; 3],
    /// Velocity error, m/s.
    pub err_mps: [f64; 3],
    /// Velocity 1σ, m/s.
    pub sigma_mps: [f64; 3],
    /// NEES, `eᵀ P⁻¹ e` (NaN when `P` is not positive definite).
    pub nees: f64,
}

impl Knowledge {
    /// `e` (km, km/s) and `P` expressed on `axes`: `e' = A e`,
    /// `σ'ᵢ² = (A Pᵦᵦ Aᵀ)ᵢᵢ` per block.
    pub fn on(axes: &Axes, e: &[f64; 6], p: &[[f64; 6]; 6]) -> Knowledge {
        let a = Matrix3::from_fn(|i, j| axes[i][j]);
        let pm = Matrix6::from_fn(|i, j| p[i][j]);
        let ev = Vector6::from_column_slice(e);
        let block = |o: usize| -> ([f64; 3], [f64; 3]) {
            let er = a * ev.fixed_rows::<3>(o);
            let pr = a * pm.fixed_view::<3, 3>(o, o) * a.transpose();
            ([er[0], er[1], er[2]], [pr[(0, 0)].sqrt(), pr[(1, 1)].sqrt(), pr[(2, 2)].sqrt()])
        };
        let ((ep, sp), (ev3, sv)) = (block(0), block(3));
        let nees = pm.cholesky().map_or(f64::NAN, |c| ev.dot(&c.solve(&ev)));
        Knowledge { err_km: ep, sigma_km: sp, err_mps: ev3.map(|v| v * 1e3), sigma_mps: sv.map(|v| v * 1e3), nees }
    }

    /// Every entry NaN: no estimate came back.
    pub const UNKNOWN: Knowledge =
        Knowledge { err_km: [f64::NAN; 3], sigma_km: [f64::NAN; 3], err_mps: [f64::NAN; 3], sigma_mps: [f64::NAN; 3], nees: f64::NAN };
}

/// At an arc end, both frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArcEnd {
    /// On the RTN axes.
    pub rtn: Knowledge,
    /// On the Earth line-of-sight axes (the surrogate's).
    pub los: Knowledge,
}

impl ArcEnd {
    /// Nothing known.
    pub const UNKNOWN: ArcEnd = ArcEnd { rtn: Knowledge::UNKNOWN, los: Knowledge::UNKNOWN };
}

/// The quantile of χ²(k) at the standard-normal quantile `z`, by the
/// Wilson–Hilferty cube-root normal approximation,
/// `k (1 − 2/(9k) + z √(2/(9k)))³` (relative error < 10⁻³ for k ≥ 6;
/// Johnson, Kotz & Balakrishnan 1994, §18.5).
pub fn chi2_quantile(k: f64, z: f64) -> f64 {
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Φ⁻¹(0.975).
const Z975: f64 = 1.959_963_984_540_054;

/// The two-sided 95 % interval of the mean NEES of `n` samples of a
/// `dim`-state: the `χ²(dim·n)` quantiles 0.025 and 0.975, over `n`.
pub fn nees_bounds(dim: f64, n: usize) -> (f64, f64) {
    let k = dim * n as f64;
    (chi2_quantile(k, -Z975) / n as f64, chi2_quantile(k, Z975) / n as f64)
}
