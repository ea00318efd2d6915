//! The circular restricted three-body problem (CR3BP) in its synodic
//! frame, non-dimensional: the primaries of masses `1 − μ` and `μ` at
//! `(−μ, 0, 0)` and `(1 − μ, 0, 0)`, unit length their distance, unit time
//! the inverse of their mean motion (Szebehely, *Theory of Orbits*, 1967,
//! ch. 1 and 4; docs/METHODS.md §9).
//!
//! * Equations: `ẍ − 2ẏ = Ωₓ`, `ÿ + 2ẋ = Ω_y`, `z̈ = Ω_z`, with the
//!   effective potential `Ω = (x² + y²)/2 + (1 − μ)/r₁ + μ/r₂`,
//!   `r₁ = ‖ρ − (−μ, 0, 0)‖`, `r₂ = ‖ρ − (1 − μ, 0, 0)‖`.
//! * Variational equations `Φ̇ = A Φ`, `A = [[0, I], [Ω_ρρ, 2K]]`,
//!   `K = [[0, 1, 0], [−1, 0, 0], [0, 0, 0]]`, with the Hessian
//!   `Ω_ρρ = diag(1, 1, 0) + Σᵢ mᵢ/rᵢ³ (3 d̂ᵢd̂ᵢᵀ − I)`.
//! * The Jacobi integral `C = 2Ω − ‖ρ̇‖²`, constant along every solution.
//! * The collinear points: L1 at `x = 1 − μ − γ₁` and L2 at
//!   `x = 1 − μ + γ₂`, with `γ` the positive root of the quintic
//!   `γ⁵ ∓ (3 − μ)γ⁴ + (3 − 2μ)γ³ − μγ² ± 2μγ − μ = 0` (upper signs L1).

use crate::physics::dop853::Ode;
use core::convert::Infallible;

/// A CR3BP of mass parameter `μ = m₂/(m₁ + m₂)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cr3bp {
    /// The mass parameter.
    pub mu: f64,
}

/// A collinear libration point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Collinear {
    /// Between the primaries.
    L1,
    /// Beyond the smaller primary.
    L2,
}

impl Cr3bp {
    /// The potential's gradient `∇Ω` at `ρ` and, when asked, its Hessian.
    fn gradient(&self, p: &[f64; 3], hess: Option<&mut [[f64; 3]; 3]>) -> [f64; 3] {
        let mu = self.mu;
        let primaries = [(1.0 - mu, -mu), (mu, 1.0 - mu)];
        let mut g = [p[0], p[1], 0.0];
        let mut h = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
        for (m, xp) in primaries {
            let d = [p[0] - xp, p[1], p[2]];
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let r = r2.sqrt();
            let m3 = m / (r2 * r);
            for k in 0..3 {
                g[k] -= m3 * d[k];
            }
            let m5 = 3.0 * m3 / r2;
            for i in 0..3 {
                for j in 0..3 {
                    h[i][j] += m5 * d[i] * d[j] - if i == j { m3 } else { 0.0 };
                }
            }
        }
        if let Some(out) = hess {
            *out = h;
        }
        g
    }

    /// `ρ̈` at the state `[ρ; ρ̇]`.
    pub fn acceleration(&self, x: &[f64; 6]) -> [f64; 3] {
        let g = self.gradient(&[x[0], x[1], x[2]], None);
        [g[0] + 2.0 * x[4], g[1] - 2.0 * x[3], g[2]]
    }

    /// The effective potential `Ω` at `ρ`.
    pub fn potential(&self, p: &[f64; 3]) -> f64 {
        let mu = self.mu;
        let r1 = ((p[0] + mu).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt();
        let r2 = ((p[0] - 1.0 + mu).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt();
        0.5 * (p[0] * p[0] + p[1] * p[1]) + (1.0 - mu) / r1 + mu / r2
    }

    /// The Jacobi constant `C = 2Ω − ‖ρ̇‖²` of the state `x`.
    pub fn jacobi(&self, x: &[f64; 6]) -> f64 {
        2.0 * self.potential(&[x[0], x[1], x[2]]) - (x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
    }

    /// `∂C/∂x` of the state (the row that holds the Jacobi constant in a
    /// differential correction): `(2∇Ω, −2ρ̇)`.
    pub fn jacobi_gradient(&self, x: &[f64; 6]) -> [f64; 6] {
        let g = self.gradient(&[x[0], x[1], x[2]], None);
        [2.0 * g[0], 2.0 * g[1], 2.0 * g[2], -2.0 * x[3], -2.0 * x[4], -2.0 * x[5]]
    }

    /// The x coordinate of a collinear point, from its quintic (module
    /// documentation) solved by Newton's method from Hill's estimate
    /// `γ ≈ (μ/3)^{1/3}`; converged to rounding in a handful of steps.
    pub fn collinear_x(&self, point: Collinear) -> f64 {
        let mu = self.mu;
        let s = match point {
            Collinear::L1 => -1.0,
            Collinear::L2 => 1.0,
        };
        // L2: γ⁵ + (3 − μ)γ⁴ + (3 − 2μ)γ³ − μγ² − 2μγ − μ; L1 with s = −1.
        let c = [1.0, s * (3.0 - mu), 3.0 - 2.0 * mu, -mu, -s * 2.0 * mu, -mu];
        let mut gamma = libm::cbrt(mu / 3.0);
        for _ in 0..50 {
            let (mut f, mut df) = (0.0, 0.0);
            for &ck in &c {
                df = df * gamma + f;
                f = f * gamma + ck;
            }
            let step = f / df;
            gamma -= step;
            if step.abs() <= 1e-16 * gamma {
                break;
            }
        }
        1.0 - mu + s * gamma
    }
}

/// The equations of motion of a state `[ρ; ρ̇]`.
impl Ode<6> for Cr3bp {
    type Error = Infallible;
    fn rhs(&self, _t: f64, y: &[f64; 6], dy: &mut [f64; 6]) -> Result<(), Infallible> {
        let a = self.acceleration(y);
        *dy = [y[3], y[4], y[5], a[0], a[1], a[2]];
        Ok(())
    }
}

/// The state with its STM, `[ρ; ρ̇; Φ]`, Φ row-major in `y[6..42]`,
/// `Φ̇ = A Φ` (module documentation); start it with `Φ = I`
/// ([`crate::physics::dynamics::with_identity`]).
impl Ode<42> for Cr3bp {
    type Error = Infallible;
    fn rhs(&self, _t: f64, y: &[f64; 42], dy: &mut [f64; 42]) -> Result<(), Infallible> {
        let mut h = [[0.0; 3]; 3];
        let g = self.gradient(&[y[0], y[1], y[2]], Some(&mut h));
        dy[..3].copy_from_slice(&y[3..6]);
        dy[3..6].copy_from_slice(&[g[0] + 2.0 * y[4], g[1] - 2.0 * y[3], g[2]]);
        let phi = |i: usize, j: usize| y[6 + 6 * i + j];
        for j in 0..6 {
            for i in 0..3 {
                dy[6 + 6 * i + j] = phi(i + 3, j);
                let coriolis = match i {
                    0 => 2.0 * phi(4, j),
                    1 => -2.0 * phi(3, j),
                    _ => 0.0,
                };
                dy[6 + 6 * (i + 3) + j] = h[i][0] * phi(0, j) + h[i][1] * phi(1, j) + h[i][2] * phi(2, j) + coriolis;
            }
        }
        Ok(())
    }
}

/// Φ of an [`Ode<42>`] state.
pub fn stm(y: &[f64; 42]) -> [[f64; 6]; 6] {
    core::array::from_fn(|i| core::array::from_fn(|j| y[6 + 6 * i + j]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::dop853::{integrate, Control, Tolerances};
    use crate::physics::dynamics::with_identity;

    /// The Earth–Moon mass parameter of docs/scenarios/lumio.md.
    const MU: f64 = 0.012_150_584_269_94;

    fn tight() -> Tolerances {
        Tolerances { rtol: 1e-13, atol: 1e-14, error_components: 6, h_max: 0.1, max_steps: 1_000_000 }
    }

    #[test]
    fn the_collinear_points_are_where_the_potential_is_flat_on_the_axis() {
        // A second algorithm: bisection on Ωₓ(x, 0, 0) = 0 between the
        // Moon and well past it, and between the primaries.
        let sys = Cr3bp { mu: MU };
        let omega_x = |x: f64| sys.gradient(&[x, 0.0, 0.0], None)[0];
        let bisect = |mut a: f64, mut b: f64| {
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if (omega_x(m) > 0.0) == (omega_x(a) > 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            0.5 * (a + b)
        };
        let l1 = bisect(0.5, 1.0 - MU - 1e-3);
        let l2 = bisect(1.0 - MU + 1e-3, 1.5);
        assert!((sys.collinear_x(Collinear::L1) - l1).abs() < 1e-14, "{} {l1}", sys.collinear_x(Collinear::L1));
        assert!((sys.collinear_x(Collinear::L2) - l2).abs() < 1e-14, "{} {l2}", sys.collinear_x(Collinear::L2));
        // Published Earth–Moon values (Szebehely's μ differs in the 4th
        // digit, so to 10⁻³): L1 at 0.8369, L2 at 1.1557.
        assert!((l1 - 0.8369).abs() < 1e-3 && (l2 - 1.1557).abs() < 1e-3, "{l1} {l2}");
    }

    #[test]
    fn the_jacobi_constant_is_held_along_a_trajectory() {
        let sys = Cr3bp { mu: MU };
        let x0 = [1.12, 0.01, 0.03, 0.0, 0.17, 0.02];
        let c0 = sys.jacobi(&x0);
        let mut worst = 0.0_f64;
        let (_, x1, _) = integrate(&sys, 0.0, &x0, 3.0, &tight(), |d| {
            worst = worst.max((sys.jacobi(&d.state_at(d.t_end())) - c0).abs());
            Control::Continue
        })
        .unwrap();
        assert!(worst < 1e-12 && (sys.jacobi(&x1) - c0).abs() < 1e-12, "{worst:e}");
    }

    #[test]
    fn the_stm_matches_central_differences() {
        let sys = Cr3bp { mu: MU };
        let x0 = [1.12, 0.01, 0.03, 0.0, 0.17, 0.02];
        let t1 = 1.5;
        let (_, y, _) = integrate(&sys, 0.0, &with_identity(&x0), t1, &tight(), |_| Control::Continue).unwrap();
        let phi = stm(&y);
        let flow = |x: [f64; 6]| integrate(&sys, 0.0, &x, t1, &tight(), |_| Control::Continue).unwrap().1;
        let h = 1e-6;
        let mut worst = 0.0_f64;
        for j in 0..6 {
            let (mut up, mut dn) = (x0, x0);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (flow(up), flow(dn));
            for i in 0..6 {
                let fdiff = (fu[i] - fd[i]) / (2.0 * h);
                worst = worst.max((fdiff - phi[i][j]).abs() / (1.0 + phi[i][j].abs()));
            }
        }
        // Central differences err by h² ∂³x/∂x₀³ ≈ 10⁻¹² × O(10²) plus
        // the integration error over 2h, 10⁻¹³/10⁻⁶.
        assert!(worst < 1e-6, "{worst:e}");
    }
}
