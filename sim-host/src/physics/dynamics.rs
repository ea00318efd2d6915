//! The force model: Jupiter point mass + J2 about the IAU pole, the four
//! Galilean moons and the Sun as third bodies with their indirect terms,
//! in the Jupiter-centred ICRF frame (docs/scenarios/juice-europa.md,
//! "Dynamics"), and its analytic Jacobian `G = ∂a/∂r` for the variational
//! equations `Φ̇ = A Φ`, `A = [[0, I], [G, 0]]`.
//!
//! * Central body: `a = −μ r/r³`, `G = −μ/r³ (I − 3 r̂ r̂ᵀ)`.
//! * J2 (pole `p`, `s = p·r`, `k = −(3/2) J2 μ R²`):
//!   `a = k [(r⁻⁵ − 5 s² r⁻⁷) r + 2 s r⁻⁵ p]`,
//!   `G = k [(r⁻⁵ − 5 s² r⁻⁷) I + (35 s² r⁻⁹ − 5 r⁻⁷) r rᵀ
//!          − 10 s r⁻⁷ (r pᵀ + p rᵀ) + 2 r⁻⁵ p pᵀ]`,
//!   the gradient of `U = −(μ J2 R²/2r³)(3 s²/r² − 1)` (Vallado §8.7).
//! * Third body `b` at `r_b`, `d = r − r_b`:
//!   `a = −μ_b (d/d³ + r_b/r_b³)` (the second term is the body's pull on
//!   Jupiter, the indirect term), `G = −μ_b/d³ (I − 3 d̂ d̂ᵀ)`.

use crate::physics::body::{Body, J2_JUPITER, MOONS, R_JUPITER_KM};
use crate::physics::dop853::Ode;
use crate::physics::ephemeris::{Ephemeris, EphemerisError, DAY_S};
use crate::physics::vec3::dot;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// Which terms of the force model are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ForceSettings {
    /// Jupiter's J2.
    pub j2: bool,
    /// The four Galilean moons.
    pub moons: bool,
    /// The Sun.
    pub sun: bool,
}

impl ForceSettings {
    /// The full model of the scenario.
    pub const FULL: ForceSettings = ForceSettings { j2: true, moons: true, sun: true };
    /// Jupiter as a point mass only.
    pub const TWO_BODY: ForceSettings = ForceSettings { j2: false, moons: false, sun: false };
}

/// Jupiter's spin axis (IAU 2015, nutation ignored) at `t` s TDB past
/// J2000: RA = 268.056595° − 0.006499° T, Dec = 64.495303° + 0.002413° T.
pub fn jupiter_pole(t: f64) -> [f64; 3] {
    let cy = t / (36_525.0 * DAY_S);
    let ra = (268.056_595 - 0.006_499 * cy).to_radians();
    let dec = (64.495_303 + 0.002_413 * cy).to_radians();
    [libm::cos(dec) * libm::cos(ra), libm::cos(dec) * libm::sin(ra), libm::sin(dec)]
}

/// The Jovian force model over an ephemeris.
#[derive(Clone, Copy)]
pub struct Dynamics<'e> {
    /// Where the perturbing bodies are.
    pub ephemeris: &'e dyn Ephemeris,
    /// Terms on.
    pub forces: ForceSettings,
}

/// The third bodies at one epoch.
struct Perturbers {
    mu: [f64; 5],
    r: [[f64; 3]; 5],
    n: usize,
}

impl<'e> Dynamics<'e> {
    /// The model with the given terms.
    pub fn new(ephemeris: &'e dyn Ephemeris, forces: ForceSettings) -> Self {
        Dynamics { ephemeris, forces }
    }

    fn perturbers(&self, t: f64) -> Result<Perturbers, EphemerisError> {
        let mut p = Perturbers { mu: [0.0; 5], r: [[0.0; 3]; 5], n: 0 };
        let mut bodies = [Body::Jupiter; 5];
        let moons = if self.forces.moons { &MOONS[..] } else { &[] };
        let sun = if self.forces.sun { &[Body::Sun][..] } else { &[] };
        for b in moons.iter().chain(sun) {
            bodies[p.n] = *b;
            p.mu[p.n] = b.mu_km3_s2();
            p.n += 1;
        }
        self.ephemeris.positions(&bodies[..p.n], Epoch(t), &mut p.r)?;
        Ok(p)
    }

    /// Acceleration at `r` (km) and epoch `t` (s TDB past J2000), km/s²,
    /// and, when `jac` is given, `∂a/∂r` (1/s²) written into it.
    pub fn acceleration(&self, t: f64, r: &[f64; 3], jac: Option<&mut [[f64; 3]; 3]>) -> Result<[f64; 3], EphemerisError> {
        let mu = Body::Jupiter.mu_km3_s2();
        let mut a = [0.0; 3];
        let mut g = [[0.0; 3]; 3];
        let want_g = jac.is_some();
        point_mass(mu, r, &mut a, want_g.then_some(&mut g));
        if self.forces.j2 {
            j2(Body::Jupiter.mu_km3_s2(), J2_JUPITER, R_JUPITER_KM, &jupiter_pole(t), r, &mut a, want_g.then_some(&mut g));
        }
        let p = self.perturbers(t)?;
        for i in 0..p.n {
            third_body(p.mu[i], &p.r[i], r, &mut a, want_g.then_some(&mut g));
        }
        if let Some(out) = jac {
            *out = g;
        }
        Ok(a)
    }
}

/// Add `−μ d/d³` to `a` and `−μ/d³ (I − 3 d̂d̂ᵀ)` to `g`.
pub(crate) fn point_mass(mu: f64, d: &[f64; 3], a: &mut [f64; 3], g: Option<&mut [[f64; 3]; 3]>) {
    let r2 = dot(d, d);
    let r = r2.sqrt();
    let m3 = mu / (r2 * r);
    for k in 0..3 {
        a[k] -= m3 * d[k];
    }
    if let Some(g) = g {
        let m5 = 3.0 * m3 / r2;
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] += m5 * d[i] * d[j] - if i == j { m3 } else { 0.0 };
            }
        }
    }
}

/// Add a third body of parameter `mu` at `rb` (from the central body):
/// its pull on the spacecraft at `r` less its pull on the central body
/// (the indirect term, independent of `r`), and the gradient of the first.
pub(crate) fn third_body(mu: f64, rb: &[f64; 3], r: &[f64; 3], a: &mut [f64; 3], g: Option<&mut [[f64; 3]; 3]>) {
    let d = [r[0] - rb[0], r[1] - rb[1], r[2] - rb[2]];
    point_mass(mu, &d, a, g);
    let rb3 = dot(rb, rb).sqrt().powi(3);
    for k in 0..3 {
        a[k] -= mu * rb[k] / rb3;
    }
}

/// Add the J2 acceleration and its gradient (module documentation) of a
/// body of parameter `mu` (km³/s²), zonal coefficient `j2` at reference
/// radius `radius_km`, spin axis `p` (unit, ICRF).
pub(crate) fn j2(mu: f64, j2: f64, radius_km: f64, p: &[f64; 3], r: &[f64; 3], a: &mut [f64; 3], g: Option<&mut [[f64; 3]; 3]>) {
    let k = -1.5 * j2 * mu * radius_km * radius_km;
    let r2 = dot(r, r);
    let rn = r2.sqrt();
    let s = dot(p, r);
    let r5 = 1.0 / (r2 * r2 * rn);
    let r7 = r5 / r2;
    let f = r5 - 5.0 * s * s * r7;
    for i in 0..3 {
        a[i] += k * (f * r[i] + 2.0 * s * r5 * p[i]);
    }
    if let Some(g) = g {
        let crr = 35.0 * s * s * r7 / r2 - 5.0 * r7;
        for i in 0..3 {
            for j in 0..3 {
                let id = if i == j { f } else { 0.0 };
                g[i][j] += k * (id + crr * r[i] * r[j] - 10.0 * s * r7 * (r[i] * p[j] + p[i] * r[j]) + 2.0 * r5 * p[i] * p[j]);
            }
        }
    }
}

/// The equations of motion of a spacecraft state `[r; v]`.
impl Ode<6> for Dynamics<'_> {
    type Error = EphemerisError;
    fn rhs(&self, t: f64, y: &[f64; 6], dy: &mut [f64; 6]) -> Result<(), EphemerisError> {
        let a = self.acceleration(t, &[y[0], y[1], y[2]], None)?;
        *dy = [y[3], y[4], y[5], a[0], a[1], a[2]];
        Ok(())
    }
}

/// Time scale τ of the scaled STM `Ψ = S Φ S⁻¹`, `S = diag(1, 1, 1, τ, τ, τ)`.
///
/// Unscaled, the blocks of Φ span ten decades (Φrv in s, Φvr in 1/s), and
/// one absolute tolerance cannot serve them all: the small Φvr entries
/// were held to 1e-8 relative only, and det Φ drifted by 4e-8 over a
/// flyby. Ψ is dimensionless and O(1)–O(10³) in every block.
pub const STM_TIME_SCALE_S: f64 = DAY_S;

/// The state with its scaled STM, `[r; v; Ψ]` with `Ψ = S Φ S⁻¹` row-major
/// in `y[6..42]`: `ẋ = f(x)`, `Ψ̇ = S A S⁻¹ Ψ`,
/// `S A S⁻¹ = [[0, I/τ], [τ G, 0]]` (from `Φ̇ = A Φ`, `A = [[0, I], [G, 0]]`).
/// The identity is its own scaled form, so `Ψ(t₀) = I`; read Φ back with
/// [`stm_of`].
impl Ode<42> for Dynamics<'_> {
    type Error = EphemerisError;
    fn rhs(&self, t: f64, y: &[f64; 42], dy: &mut [f64; 42]) -> Result<(), EphemerisError> {
        let mut g = [[0.0; 3]; 3];
        let a = self.acceleration(t, &[y[0], y[1], y[2]], Some(&mut g))?;
        scaled_variational(y, &a, &g, dy);
        Ok(())
    }
}

/// The right-hand side of `[r; v; Ψ]` (the [`Ode<42>`] system) from the
/// acceleration `a` and its gradient `g = ∂a/∂r` at `y`, for every force
/// model whose acceleration depends on position only.
pub(crate) fn scaled_variational(y: &[f64; 42], a: &[f64; 3], g: &[[f64; 3]; 3], dy: &mut [f64; 42]) {
    dy[..3].copy_from_slice(&y[3..6]);
    dy[3..6].copy_from_slice(a);
    let psi = |i: usize, j: usize| y[6 + 6 * i + j];
    let tau = STM_TIME_SCALE_S;
    for j in 0..6 {
        for i in 0..3 {
            dy[6 + 6 * i + j] = psi(i + 3, j) / tau;
            dy[6 + 6 * (i + 3) + j] = tau * (g[i][0] * psi(0, j) + g[i][1] * psi(1, j) + g[i][2] * psi(2, j));
        }
    }
}

/// `[x; Ψ = I]`, the start of an [`Ode<42>`] integration.
pub fn with_identity(x: &[f64; 6]) -> [f64; 42] {
    let mut y = [0.0; 42];
    y[..6].copy_from_slice(x);
    for i in 0..6 {
        y[6 + 7 * i] = 1.0;
    }
    y
}

/// `Φ = S⁻¹ Ψ S` from an augmented state of the [`Ode<42>`] system.
pub fn stm_of(y: &[f64; 42]) -> guidance_core::Stm {
    let s = |i: usize| if i < 3 { 1.0 } else { STM_TIME_SCALE_S };
    guidance_core::Stm(core::array::from_fn(|i| core::array::from_fn(|j| y[6 + 6 * i + j] * s(j) / s(i))))
}
