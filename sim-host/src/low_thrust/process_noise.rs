//! The low-thrust kind's process noise and its linearisation
//! (docs/METHODS.md §10.6; docs/scenarios/margo.md, "Uncertainty").
//!
//! Seven first-order Gauss–Markov processes ([`GaussMarkov`], one
//! correlation time τ) perturb the force model of
//! [`crate::physics::heliocentric`]:
//!
//! `ω = [ω_S, ω_T, θ₁, θ₂, ε_x, ε_y, ε_z]` — the SRP's magnitude error and
//! the thrust's (fractions), the thrust's pointing error about two axes
//! normal to it (rad), a residual acceleration (km/s², ICRF). The truth's
//! acceleration is
//!
//! `a = a₀(t, x, w) + ω_S Γ r/r³ + k [(1 + ω_T) R(θ) w_u − w_u] + ε`,
//!
//! with `k = 10⁻³ T_max(r) s / m*` (the flown throttle `s m / m*`,
//! [`crate::low_thrust::profile`]) and `w_u` the (interpolated) thrust
//! direction, `R(θ)` the rotation of `w_u` by `|θ|` towards
//! `θ₁ ê₁ + θ₂ ê₂`, `ê₁ = unit(û × r̂)`, `ê₂ = û × ê₁`. The thruster's mass
//! flow is the nominal's (the error is in the thrust delivered, not in the
//! propellant used).
//!
//! Linearised about `ω = 0`: `δa = G ω` with the columns
//! `G = [Γ r/r³, k w_u, k|w_u| ê₁, k|w_u| ê₂, I₃]`, and the extended state
//! `z = [δx; ω]` (δx of `[r; v; m]`) obeys
//!
//! `ż = [[A, Gₓ], [0, −I/τ]] z`, `Gₓ = [0₃; G; 0]` (mass unaffected),
//!
//! whose STM `Φ_z = [[Φ, Φ_xω], [0, e^{−Δt/τ} I]]` [`extended_stm`]
//! integrates with the state.

use crate::low_thrust::profile::ControlProfile;
use crate::physics::dop853::{integrate, Control, IntegrationError, Ode, Tolerances};
use crate::physics::gauss_markov::GaussMarkov;
use crate::physics::heliocentric::{HeliocentricDynamics, SolarError};
use crate::physics::thruster::operating_point;
use crate::physics::vec3::{cross, norm};
use serde::{Deserialize, Serialize};

/// Noise states: SRP, thrust magnitude, two pointing angles, three
/// residual accelerations.
pub const NOISE: usize = 7;
/// The extended state `[δx; ω]`.
pub const EXTENDED: usize = 7 + NOISE;

/// The process noise's 1σ and correlation time, in the analyst's units
/// of a campaign file (`[process_noise]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessNoise {
    /// SRP magnitude, % of it.
    pub srp_pct: f64,
    /// Thrust magnitude, % of it.
    pub thrust_magnitude_pct: f64,
    /// Thrust pointing, degrees per axis normal to it.
    pub thrust_pointing_deg: f64,
    /// Residual acceleration, km/s² per axis.
    pub residual_km_s2: f64,
    /// Correlation time τ of every process, days.
    pub correlation_time_d: f64,
}

impl Default for ProcessNoise {
    /// The thesis's (docs/scenarios/margo.md).
    fn default() -> Self {
        ProcessNoise { srp_pct: 10.0, thrust_magnitude_pct: 1.0, thrust_pointing_deg: 1.0, residual_km_s2: 1e-11, correlation_time_d: 1.0 }
    }
}

impl ProcessNoise {
    /// No process noise.
    pub const OFF: ProcessNoise =
        ProcessNoise { srp_pct: 0.0, thrust_magnitude_pct: 0.0, thrust_pointing_deg: 0.0, residual_km_s2: 0.0, correlation_time_d: 1.0 };

    /// The first key whose value is out of its domain, with why.
    pub fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        for (key, v) in [
            ("srp_pct", self.srp_pct),
            ("thrust_magnitude_pct", self.thrust_magnitude_pct),
            ("thrust_pointing_deg", self.thrust_pointing_deg),
            ("residual_km_s2", self.residual_km_s2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, v, "a 1σ must be finite and ≥ 0"));
            }
        }
        if !(self.correlation_time_d.is_finite() && self.correlation_time_d > 0.0) {
            return Err(("correlation_time_d", self.correlation_time_d, "must be finite and > 0"));
        }
        Ok(())
    }

    /// The seven processes in the simulator's units (fractions, rad,
    /// km/s²), in the order of `ω`.
    pub fn processes(&self) -> [GaussMarkov; NOISE] {
        let tau_s = self.correlation_time_d * 86_400.0;
        let p = self.thrust_pointing_deg.to_radians();
        let s =
            [self.srp_pct * 1e-2, self.thrust_magnitude_pct * 1e-2, p, p, self.residual_km_s2, self.residual_km_s2, self.residual_km_s2];
        s.map(|sigma| GaussMarkov { sigma, tau_s })
    }

    /// τ, s.
    pub fn tau_s(&self) -> f64 {
        self.correlation_time_d * 86_400.0
    }
}

/// `ê₁ = unit(û × r̂)`, `ê₂ = û × ê₁` (`ẑ` in place of `r̂` when the thrust
/// is radial); `None` without a direction.
pub fn pointing_axes(u: &[f64; 3], r: &[f64; 3]) -> Option<([f64; 3], [f64; 3])> {
    let nu = norm(u);
    if nu.is_nan() || nu <= 0.0 {
        return None;
    }
    let uh = u.map(|c| c / nu);
    let rh = r.map(|c| c / norm(r));
    let e1 = [rh, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]].iter().map(|d| cross(&uh, d)).find(|e| norm(e) > 1e-9)?;
    let e1 = e1.map(|c| c / norm(&e1));
    Some((e1, cross(&uh, &e1)))
}

/// The truth's acceleration less the nominal's at `(x, w)` with the noise
/// `omega` (module documentation), km/s².
pub fn perturbation(srp_km3_s2: f64, x: &[f64; 7], w: &[f64; 4], omega: &[f64; NOISE]) -> [f64; 3] {
    let r = [x[0], x[1], x[2]];
    let rn = norm(&r);
    let mut a = [omega[4], omega[5], omega[6]];
    let srp = omega[0] * srp_km3_s2 / (rn * rn * rn);
    let k = 1e-3 * operating_point(rn).max_thrust_n * w[3] / x[6];
    let u = [w[0], w[1], w[2]];
    let turned = match pointing_axes(&u, &r) {
        Some((e1, e2)) if k != 0.0 => {
            let th = (omega[2] * omega[2] + omega[3] * omega[3]).sqrt();
            let nu = norm(&u);
            if th > 0.0 {
                let d: [f64; 3] = core::array::from_fn(|i| (omega[2] * e1[i] + omega[3] * e2[i]) / th);
                core::array::from_fn(|i| th.cos() * u[i] + th.sin() * nu * d[i])
            } else {
                u
            }
        }
        _ => u,
    };
    for i in 0..3 {
        a[i] += srp * r[i] + k * ((1.0 + omega[1]) * turned[i] - u[i]);
    }
    a
}

/// `G = ∂a/∂ω` at `ω = 0` (module documentation), row-major 3 × 7.
pub fn sensitivity(srp_km3_s2: f64, x: &[f64; 7], w: &[f64; 4]) -> [[f64; NOISE]; 3] {
    let r = [x[0], x[1], x[2]];
    let rn = norm(&r);
    let k = 1e-3 * operating_point(rn).max_thrust_n * w[3] / x[6];
    let u = [w[0], w[1], w[2]];
    let nu = norm(&u);
    let (e1, e2) = pointing_axes(&u, &r).unwrap_or(([0.0; 3], [0.0; 3]));
    core::array::from_fn(|i| {
        let mut row = [0.0; NOISE];
        row[0] = srp_km3_s2 * r[i] / (rn * rn * rn);
        row[1] = k * u[i];
        row[2] = k * nu * e1[i];
        row[3] = k * nu * e2[i];
        row[4 + i] = 1.0;
        row
    })
}

/// A sample's noise on a grid: `ω(t₀ + j h)`, linear between grid points,
/// held outside.
#[derive(Debug, Clone, PartialEq)]
pub struct NoisePath {
    /// `t₀`, s.
    pub start_s: f64,
    /// `h`, s.
    pub step_s: f64,
    /// `ω` at each grid point.
    pub values: Vec<[f64; NOISE]>,
}

impl NoisePath {
    /// The path over `[start_s, end_s]` on steps of `step_s`, each process
    /// drawn by its exact discretisation from the deviates `z` (process
    /// by process, in the order of `ω`).
    pub fn draw(noise: &ProcessNoise, start_s: f64, end_s: f64, step_s: f64, mut z: impl FnMut() -> f64) -> NoisePath {
        let n = ((end_s - start_s) / step_s).ceil().max(0.0) as usize + 1;
        let paths = noise.processes().map(|p| p.path(step_s, n, &mut z));
        NoisePath { start_s, step_s, values: (0..n).map(|j| core::array::from_fn(|q| paths[q][j])).collect() }
    }

    /// No noise.
    pub fn zero(start_s: f64) -> NoisePath {
        NoisePath { start_s, step_s: 1.0, values: vec![[0.0; NOISE]] }
    }

    /// `ω(t)`.
    pub fn at(&self, t: f64) -> [f64; NOISE] {
        let x = (t - self.start_s) / self.step_s;
        let n = self.values.len();
        if n == 0 {
            return [0.0; NOISE];
        }
        if x <= 0.0 {
            return self.values[0];
        }
        let j = (x.floor() as usize).min(n - 1);
        if j + 1 >= n {
            return self.values[n - 1];
        }
        let s = x - j as f64;
        core::array::from_fn(|q| (1.0 - s) * self.values[j][q] + s * self.values[j + 1][q])
    }

    /// The grid points strictly inside `(a, b)`, where the forcing has a
    /// kink: a flight stops there so that no step straddles one.
    pub fn knots(&self, a: f64, b: f64) -> impl Iterator<Item = f64> + '_ {
        let (lo, hi) = (a.min(b), a.max(b));
        let first = ((lo - self.start_s) / self.step_s).floor().max(0.0) as usize;
        let last = (self.values.len().saturating_sub(1)).min(((hi - self.start_s) / self.step_s).ceil().max(0.0) as usize);
        (first..=last).map(move |j| self.start_s + j as f64 * self.step_s).filter(move |&t| t > lo && t < hi)
    }
}

/// The truth: the spacecraft on the design's control with a noise path.
pub struct Truth<'a> {
    /// The force model.
    pub dynamics: &'a HeliocentricDynamics<'a>,
    /// The control.
    pub profile: &'a ControlProfile,
    /// The noise.
    pub noise: &'a NoisePath,
}

impl Ode<7> for Truth<'_> {
    type Error = SolarError;
    fn rhs(&self, t: f64, y: &[f64; 7], dy: &mut [f64; 7]) -> Result<(), SolarError> {
        let w = self.profile.flown(t, y[6]);
        *dy = self.dynamics.rhs(t, y, &w)?;
        let da = perturbation(self.dynamics.srp_km3_s2, y, &w, &self.noise.at(t));
        for i in 0..3 {
            dy[3 + i] += da[i];
        }
        Ok(())
    }
}

impl Truth<'_> {
    /// The truth flown from `(t0, x0)` to `t1`, stopping at every knot of
    /// the noise path between them.
    pub fn flow(&self, t0: f64, x0: &[f64; 7], t1: f64, tol: &Tolerances) -> Result<[f64; 7], IntegrationError<SolarError>> {
        let mut stops: Vec<f64> = self.noise.knots(t0, t1).collect();
        if t1 < t0 {
            stops.reverse();
        }
        stops.push(t1);
        let (mut t, mut x) = (t0, *x0);
        for k in stops {
            x = integrate(self, t, &x, k, tol, |_| Control::Continue)?.1;
            t = k;
        }
        Ok(x)
    }
}

/// The state with its extended STM: `[x; ω; vec Φ_z]`, `ω` decaying as its
/// mean does (`ω̇ = −ω/τ`).
pub struct Extended<'a> {
    /// The force model.
    pub dynamics: &'a HeliocentricDynamics<'a>,
    /// The control.
    pub profile: &'a ControlProfile,
    /// τ, s.
    pub tau_s: f64,
}

/// The extended STM `Φ_z`, row-major.
pub type ExtendedStm = [[f64; EXTENDED]; EXTENDED];

/// `[x; ω]` and `Φ_z`, flattened row-major.
pub const EXTENDED_FLOW: usize = EXTENDED + EXTENDED * EXTENDED;

impl Ode<EXTENDED_FLOW> for Extended<'_> {
    type Error = SolarError;
    fn rhs(&self, t: f64, y: &[f64; EXTENDED_FLOW], dy: &mut [f64; EXTENDED_FLOW]) -> Result<(), SolarError> {
        let x: [f64; 7] = core::array::from_fn(|i| y[i]);
        let w = self.profile.flown(t, x[6]);
        let omega: [f64; NOISE] = core::array::from_fn(|i| y[7 + i]);
        let d = self.dynamics.derivatives(t, &x, &w)?;
        let da = perturbation(self.dynamics.srp_km3_s2, &x, &w, &omega);
        let g = sensitivity(self.dynamics.srp_km3_s2, &x, &w);
        for i in 0..7 {
            dy[i] = d.f[i] + if (3..6).contains(&i) { da[i - 3] } else { 0.0 };
        }
        for q in 0..NOISE {
            dy[7 + q] = -omega[q] / self.tau_s;
        }
        // A_z = [[A, Gₓ], [0, −I/τ]]; Φ̇ = A_z Φ.
        let mut az = [[0.0; EXTENDED]; EXTENDED];
        for ((row, a), b) in az.iter_mut().zip(&d.a).zip(&d.b) {
            row[..7].copy_from_slice(a);
            // The throttle follows the mass: ∂f/∂m += ∂f/∂s · s'/m.
            row[6] += b[3] * w[3] / x[6];
        }
        for i in 0..3 {
            az[3 + i][7..].copy_from_slice(&g[i]);
        }
        for q in 0..NOISE {
            az[7 + q][7 + q] = -1.0 / self.tau_s;
        }
        let phi = &y[EXTENDED..];
        for i in 0..EXTENDED {
            for j in 0..EXTENDED {
                let mut s = 0.0;
                for k in 0..EXTENDED {
                    if az[i][k] != 0.0 {
                        s += az[i][k] * phi[k * EXTENDED + j];
                    }
                }
                dy[EXTENDED + i * EXTENDED + j] = s;
            }
        }
        Ok(())
    }
}

/// The state at `t1` from `(t0, x0)` on the control with no noise, and the
/// extended STM `Φ_z(t1, t0)` about it (module documentation).
pub fn extended_stm(
    dynamics: &HeliocentricDynamics,
    profile: &ControlProfile,
    tau_s: f64,
    t0: f64,
    x0: &[f64; 7],
    t1: f64,
    tol: &Tolerances,
) -> Result<([f64; 7], ExtendedStm), IntegrationError<SolarError>> {
    let mut y = [0.0; EXTENDED_FLOW];
    y[..7].copy_from_slice(x0);
    for i in 0..EXTENDED {
        y[EXTENDED + i * EXTENDED + i] = 1.0;
    }
    let ext = Extended { dynamics, profile, tau_s };
    let tol = Tolerances { error_components: 7, ..*tol };
    let (_, y, _) = integrate(&ext, t0, &y, t1, &tol, |_| Control::Continue)?;
    let x = core::array::from_fn(|i| y[i]);
    let phi = core::array::from_fn(|i| core::array::from_fn(|j| y[EXTENDED + i * EXTENDED + j]));
    Ok((x, phi))
}

/// `|G Σ_ω Gᵀ|₂`: the largest variance per axis of the noise's
/// acceleration at `(x, w)`, km²/s⁴ (for a white-noise bound of it).
pub fn acceleration_variance(noise: &ProcessNoise, srp_km3_s2: f64, x: &[f64; 7], w: &[f64; 4]) -> f64 {
    let g = sensitivity(srp_km3_s2, x, w);
    let s = noise.processes().map(|p| p.sigma * p.sigma);
    let c: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| (0..NOISE).map(|q| g[i][q] * s[q] * g[j][q]).sum()));
    // The largest eigenvalue of a symmetric 3 × 3 is at most its largest
    // row sum of magnitudes (Gershgorin).
    (0..3).map(|i| c[i].iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max)
}

/// The velocity variance the processes add in flight along a design's
/// `nodes`, in their white limit (spans beyond τ): each process of 1σ
/// `σ_q` through its column `G_q` adds `2τ σ_q² |G_q|²` per second, so
///
/// `E|δv|² = Σ_k 2τ tr(G Σ_ω Gᵀ)(t_k) Δt_k`,
///
/// trapezoidal over the nodes, km²/s² (docs/METHODS.md §10.6, "A floor
/// under the stochastic propellant"). Its square root is the rms velocity
/// error that the TCMs must remove, whatever the navigation.
pub fn velocity_variance(noise: &ProcessNoise, srp_km3_s2: f64, nodes: &[crate::low_thrust::profile::DesignNode]) -> f64 {
    let var = noise.processes().map(|p| p.sigma * p.sigma);
    let rate = |n: &crate::low_thrust::profile::DesignNode| {
        let g = sensitivity(srp_km3_s2, &n.state, &n.control);
        2.0 * noise.tau_s() * (0..NOISE).map(|q| var[q] * (0..3).map(|i| g[i][q] * g[i][q]).sum::<f64>()).sum::<f64>()
    };
    nodes.windows(2).map(|p| 0.5 * (rate(&p[0]) + rate(&p[1])) * (p[1].epoch_s - p[0].epoch_s)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::heliocentric::{CircularPlanets, SolarBody, SolarEphemeris};
    use guidance_core::Epoch;

    fn planets() -> CircularPlanets {
        CircularPlanets { orbits: vec![(SolarBody::Earth, 1.496e8, -1.0), (SolarBody::Jupiter, 7.78e8, 0.7)] }
    }
    const BODIES: [SolarBody; 2] = [SolarBody::Earth, SolarBody::Jupiter];

    /// A thrust arc turning over 20 days, 0.98 AU from the Sun, 3·10⁶ km
    /// from the test Earth.
    fn arc() -> (ControlProfile, f64, [f64; 7]) {
        let t0 = 1.0e8;
        let e = planets().state(SolarBody::Earth, Epoch(t0)).unwrap();
        let x0 = [e[0] - 2.0e6, e[1] + 2.2e6, e[2] + 3.0e5, e[3] + 0.3, e[4] - 0.2, 0.05, 22.4];
        let u0 = [0.6, 0.8, 0.0];
        let u1 = [-0.48, 0.6, 0.64];
        let profile = ControlProfile {
            epochs: vec![t0, t0 + 10.0 * 86_400.0, t0 + 20.0 * 86_400.0],
            controls: vec![[u0[0], u0[1], u0[2], 1.0], [0.0, 1.0, 0.0, 0.8], [u1[0], u1[1], u1[2], 0.9]],
            masses: vec![22.5, 22.4, 22.3],
        };
        (profile, t0, x0)
    }

    fn tol() -> Tolerances {
        Tolerances { rtol: 1e-13, atol: 1e-10, error_components: 7, h_max: 86_400.0, max_steps: 1_000_000 }
    }

    /// `Φ_z` over 10 days of thrust against central differences of the
    /// truth flown with the noise as states that decay as their mean
    /// (`ω(t) = ω₀ e^{−(t−t₀)/τ}` on a 1-hour grid: the same forcing, its
    /// linear interpolation 4·10⁻⁴ off the exponential), column by column:
    /// position, velocity and mass columns to 10⁻⁶ of the column's size (the
    /// mass's, which the flown throttle makes vanish, to 10⁻⁹ km/kg), the noise
    /// columns to 2 % (the grid's interpolation is that far from the
    /// exponential the STM integrates exactly, and each ω is stepped by a
    /// tenth of its 1σ, where the rotation's second order is 10⁻³ of it).
    #[test]
    fn the_extended_stm_matches_differences_of_the_truth_with_noise_states() {
        let eph = planets();
        let noise = ProcessNoise::default();
        let dyn_ = HeliocentricDynamics { ephemeris: &eph, bodies: &BODIES, srp_km3_s2: 1e9 * 1.0e-2 };
        let (profile, t0, x0) = arc();
        let t1 = t0 + 10.0 * 86_400.0;
        let tau = noise.tau_s();
        let (x1, phi) = extended_stm(&dyn_, &profile, tau, t0, &x0, t1, &tol()).unwrap();
        let flown = |x: &[f64; 7], w0: &[f64; NOISE]| {
            let h = 3600.0;
            let n = ((t1 - t0) / h).ceil() as usize + 1;
            let path =
                NoisePath { start_s: t0, step_s: h, values: (0..n).map(|j| w0.map(|w| w * (-(j as f64 * h) / tau).exp())).collect() };
            Truth { dynamics: &dyn_, profile: &profile, noise: &path }.flow(t0, x, t1, &tol()).unwrap()
        };
        let base = flown(&x0, &[0.0; NOISE]);
        for i in 0..7 {
            assert!((base[i] - x1[i]).abs() < 1e-6 * (1.0 + x1[i].abs()), "state {i}: {} vs {}", base[i], x1[i]);
        }
        let sig = noise.processes().map(|p| p.sigma);
        let steps = [10.0, 10.0, 10.0, 1e-4, 1e-4, 1e-4, 1e-3];
        for j in 0..EXTENDED {
            let h = if j < 7 { steps[j] } else { 0.1 * sig[j - 7] };
            let (mut xp, mut xm) = (x0, x0);
            let (mut wp, mut wm) = ([0.0; NOISE], [0.0; NOISE]);
            if j < 7 {
                xp[j] += h;
                xm[j] -= h;
            } else {
                wp[j - 7] = h;
                wm[j - 7] = -h;
            }
            let (p, m) = (flown(&xp, &wp), flown(&xm, &wm));
            let fd: [f64; 7] = core::array::from_fn(|i| (p[i] - m[i]) / (2.0 * h));
            let col: [f64; 7] = core::array::from_fn(|i| phi[i][j]);
            // The mass column vanishes (the flown throttle follows the
            // mass): held to 10⁻⁹ km per kg.
            let floor = if j == 6 { 1e-3 } else { 1e-300 };
            let size = col.iter().take(6).map(|v| v * v).sum::<f64>().sqrt().max(floor);
            let rel = if j < 7 { 1e-6 } else { 2e-2 };
            for i in 0..6 {
                assert!((fd[i] - col[i]).abs() <= rel * size, "Φ_z[{i}][{j}]: {} against differences {}", col[i], fd[i]);
            }
        }
        // The noise block is e^{−Δt/τ} I.
        for q in 0..NOISE {
            assert!((phi[7 + q][7 + q] - (-(t1 - t0) / tau).exp()).abs() < 1e-10);
        }
    }

    /// The rotation keeps the thrust's magnitude; `G` is the first-order
    /// term of the perturbation for every noise state.
    #[test]
    fn the_perturbation_is_linearised_by_g() {
        let (profile, t0, x0) = arc();
        let w = profile.at(t0 + 3.0e5);
        let srp = 1e7;
        let g = sensitivity(srp, &x0, &w);
        let sig = ProcessNoise::default().processes().map(|p| p.sigma);
        for q in 0..NOISE {
            let mut om = [0.0; NOISE];
            let h = 1e-3 * sig[q];
            om[q] = h;
            let p = perturbation(srp, &x0, &w, &om);
            om[q] = -h;
            let m = perturbation(srp, &x0, &w, &om);
            for i in 0..3 {
                let fd = (p[i] - m[i]) / (2.0 * h);
                assert!((fd - g[i][q]).abs() <= 1e-6 * g.iter().map(|r| r[q].abs()).fold(0.0, f64::max), "G[{i}][{q}] {} vs {fd}", g[i][q]);
            }
        }
        let mut om = [0.0; NOISE];
        om[2] = 0.3;
        om[3] = -0.2;
        let d = perturbation(0.0, &x0, &w, &om);
        let k = 1e-3 * operating_point(norm(&[x0[0], x0[1], x0[2]])).max_thrust_n * w[3] / x0[6];
        let turned: [f64; 3] = core::array::from_fn(|i| d[i] / k + w[i]);
        assert!((norm(&turned) - norm(&[w[0], w[1], w[2]])).abs() < 1e-12);
    }

    /// The velocity variance of the truth flown under many noise paths
    /// against [`velocity_variance`]: 10 days of fixed thrust about the Sun
    /// alone, 800 paths. Over `t = 10 τ` a process's integral has the
    /// variance `2σ²τ (t − τ(1 − e^{−t/τ}))`, 0.9 of the white limit; the
    /// sample's `E|δv|²` (dominated by the two pointing axes) has a
    /// relative standard error near `√(2/(2·800)) = 3.5 %`: held to 12 %.
    #[test]
    fn the_flown_velocity_dispersion_is_the_white_limit_of_the_processes() {
        use crate::low_thrust::profile::DesignNode;
        use crate::rng::Stream;
        let eph = planets();
        let dyn_ = HeliocentricDynamics { ephemeris: &eph, bodies: &[], srp_km3_s2: 1e9 * 1.0e-2 };
        let (t0, days) = (1.0e8, 10.0);
        let t1 = t0 + days * 86_400.0;
        let x0 = [1.4e8, 3.0e7, 1.0e5, -6.0, 29.0, 0.1, 22.4];
        let w = [0.6, 0.8, 0.0, 1.0];
        let profile = ControlProfile { epochs: vec![t0, t1], controls: vec![w, w], masses: vec![22.4, 22.4] };
        let noise = ProcessNoise::default();
        let base = Truth { dynamics: &dyn_, profile: &profile, noise: &NoisePath::zero(t0) }.flow(t0, &x0, t1, &tol()).unwrap();
        let mut stream = Stream::new(7, 0);
        let n = 800;
        let mut sum = 0.0;
        for _ in 0..n {
            let path = NoisePath::draw(&noise, t0, t1, 7200.0, || stream.normal());
            let x = Truth { dynamics: &dyn_, profile: &profile, noise: &path }.flow(t0, &x0, t1, &tol()).unwrap();
            sum += (3..6).map(|i| (x[i] - base[i]).powi(2)).sum::<f64>();
        }
        let flown = sum / n as f64;
        let nodes = [DesignNode::new(t0, x0, w), DesignNode::new(t1, base, w)];
        let tau = noise.tau_s();
        let t = t1 - t0;
        let predicted = velocity_variance(&noise, dyn_.srp_km3_s2, &nodes) * (t - tau * (1.0 - (-t / tau).exp())) / t;
        eprintln!("flown E|δv|² {flown:.4e} km²/s², predicted {predicted:.4e}: ratio {:.4}", flown / predicted);
        assert!((flown / predicted - 1.0).abs() < 0.12, "flown E|δv|² {flown:.3e} against {predicted:.3e} km²/s²");
    }
}
