//! The minimum-propellant low-thrust rendezvous (docs/METHODS.md §10.2):
//! from the Sun–Earth L2 point to the target, departure epoch and time of
//! flight free in their bounds, as an [`OptimalControl`] problem of the
//! heliocentric force model, with its first guess.
//!
//! - Departure: the state of the Sun–(Earth+Moon) CR3BP's L2 point at
//!   `t₀`, scaled from the Earth–Moon barycentre's heliocentric state,
//!   `x_L2 = k x_EMB` with `k = x_L2 + μ` in the CR3BP's units (1.01004):
//!   the parking orbit's amplitude and its escape are not modelled; the
//!   wet mass at `t₀`.
//! - Arrival: the target's position and velocity at `t_f`.
//! - Objective: the final mass, maximised (`J = −m_f/m₀`).
//! - Path: `|û|² = 1`, `0 ≤ s ≤ 1` (the thrust's direction and the
//!   throttle, [`crate::physics::heliocentric`]).
//!
//! The NLP's units are the AU, the time unit `TU = √(AU³/μ_S)` (58.13 d),
//! `AU/TU` (29.78 km/s) and the wet mass.

use crate::low_thrust::asteroid::Asteroid;
use crate::low_thrust::collocation::{EndGradient, Linearised, OptimalControl, Phase, Trajectory};
use crate::low_thrust::elements::{icrf_to_ecliptic, kepler};
use crate::low_thrust::profile::DesignNode;
use crate::physics::cr3bp::{Collinear, Cr3bp};
use crate::physics::earth_moon::{MU_EARTH_KM3_S2, MU_MOON_KM3_S2, MU_SUN_KM3_S2};
use crate::physics::ephemeris::{BodyState, AU_KM};
use crate::physics::heliocentric::{HeliocentricDynamics, SolarBody, SolarEphemeris};
use guidance_core::Epoch;

/// The NLP's time unit, s.
pub fn time_unit_s() -> f64 {
    (AU_KM * AU_KM * AU_KM / MU_SUN_KM3_S2).sqrt()
}

/// The NLP's unit of each state: AU, AU/TU, the wet mass.
pub fn state_scale(wet_mass_kg: f64) -> [f64; 7] {
    let v = AU_KM / time_unit_s();
    [AU_KM, AU_KM, AU_KM, v, v, v, wet_mass_kg]
}

/// `k` of the departure model: the Sun–(Earth+Moon) L2 point's distance
/// from the Sun over the barycentre's.
pub fn l2_factor() -> f64 {
    let mu = (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2) / (MU_SUN_KM3_S2 + MU_EARTH_KM3_S2 + MU_MOON_KM3_S2);
    Cr3bp { mu }.collinear_x(Collinear::L2) + mu
}

/// The Earth–Moon barycentre's heliocentric state at `t` s.
fn barycentre(ephemeris: &dyn SolarEphemeris, t: f64) -> Option<BodyState> {
    let e = ephemeris.state(SolarBody::Earth, Epoch(t)).ok()?;
    let m = ephemeris.state(SolarBody::Moon, Epoch(t)).ok()?;
    let w = MU_MOON_KM3_S2 / (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2);
    Some(core::array::from_fn(|i| (1.0 - w) * e[i] + w * m[i]))
}

/// The departure state `x_L2(t)` and its rate (central differences of the
/// ephemeris over ±60 s: the barycentre's acceleration, 6·10⁻⁹ km/s²,
/// to 10⁻¹⁰ relative).
pub fn departure_state(ephemeris: &dyn SolarEphemeris, t: f64) -> Option<(BodyState, BodyState)> {
    let k = l2_factor();
    let x = barycentre(ephemeris, t)?;
    let (up, dn) = (barycentre(ephemeris, t + 60.0)?, barycentre(ephemeris, t - 60.0)?);
    Some((x.map(|c| k * c), core::array::from_fn(|i| k * (up[i] - dn[i]) / 120.0)))
}

/// The rendezvous problem.
pub struct Rendezvous<'e> {
    /// The force model.
    pub dynamics: HeliocentricDynamics<'e>,
    /// The target.
    pub target: &'e Asteroid,
    /// The wet mass, kg.
    pub wet_mass_kg: f64,
}

impl Rendezvous<'_> {
    fn scale(&self) -> [f64; 7] {
        state_scale(self.wet_mass_kg)
    }
}

impl OptimalControl<7, 4> for Rendezvous<'_> {
    fn rhs(&self, t: f64, x: &[f64; 7], w: &[f64; 4]) -> Option<[f64; 7]> {
        self.dynamics.rhs(t, x, w).ok()
    }

    fn linearised(&self, t: f64, x: &[f64; 7], w: &[f64; 4]) -> Option<Linearised<7, 4>> {
        let d = self.dynamics.derivatives(t, x, w).ok()?;
        Some(Linearised { f: d.f, a: d.a, b: d.b, t: d.t })
    }

    fn path(&self, w: &[f64; 4]) -> (f64, [f64; 4]) {
        (w[0] * w[0] + w[1] * w[1] + w[2] * w[2], [2.0 * w[0], 2.0 * w[1], 2.0 * w[2], 0.0])
    }

    fn boundary_count(&self) -> usize {
        13
    }

    fn boundary(&self, t0: f64, x0: &[f64; 7], tf: f64, xf: &[f64; 7], v: &mut [f64], g: Option<&mut [EndGradient<7>]>) -> bool {
        let s = self.scale();
        let Some((dep, dep_rate)) = departure_state(self.dynamics.ephemeris, t0) else { return false };
        let Ok((arr, arr_rate)) = self.target.state_and_rate(Epoch(tf), self.dynamics.ephemeris, self.dynamics.bodies) else {
            return false;
        };
        for i in 0..6 {
            v[i] = (x0[i] - dep[i]) / s[i];
            v[7 + i] = (xf[i] - arr[i]) / s[i];
        }
        v[6] = (x0[6] - self.wet_mass_kg) / s[6];
        if let Some(g) = g {
            for (k, gk) in g.iter_mut().enumerate() {
                *gk = EndGradient::zero();
                match k {
                    0..=5 => {
                        gk.x0[k] = 1.0 / s[k];
                        gk.t0 = -dep_rate[k] / s[k];
                    }
                    6 => gk.x0[6] = 1.0 / s[6],
                    _ => {
                        let i = k - 7;
                        gk.xf[i] = 1.0 / s[i];
                        gk.tf = -arr_rate[i] / s[i];
                    }
                }
            }
        }
        true
    }

    fn objective(&self, _t0: f64, _x0: &[f64; 7], _tf: f64, xf: &[f64; 7]) -> (f64, EndGradient<7>) {
        let mut g = EndGradient::zero();
        g.xf[6] = -1.0 / self.wet_mass_kg;
        (-xf[6] / self.wet_mass_kg, g)
    }
}

/// Cylindrical coordinates about the ecliptic pole: `(ρ, θ, z)` and rates
/// `(ρ̇, θ̇, ż)`.
fn cylindrical(x: &BodyState) -> ([f64; 3], [f64; 3]) {
    let e = icrf_to_ecliptic(x);
    let rho = e[0].hypot(e[1]);
    let th = e[1].atan2(e[0]);
    ([rho, th, e[2]], [(e[0] * e[3] + e[1] * e[4]) / rho, (e[0] * e[4] - e[1] * e[3]) / (rho * rho), e[5]])
}

/// Back from [`cylindrical`] to an ICRF state.
fn from_cylindrical(p: [f64; 3], r: [f64; 3]) -> BodyState {
    let (s, c) = p[1].sin_cos();
    let e = [p[0] * c, p[0] * s, p[2], r[0] * c - p[0] * r[1] * s, r[0] * s + p[0] * r[1] * c, r[2]];
    crate::low_thrust::elements::ecliptic_to_icrf(&e)
}

/// The first guess on `mesh`: the departure's two-body arc and the
/// target's, blended in cylindrical coordinates with the smooth step
/// `β = 3τ² − 2τ³` (the angle from the departure's to the target's, taken
/// continuously with `extra_revolutions` turns added), the mass falling
/// linearly by 4 %, the thrust along the velocity at 5 % throttle.
pub fn first_guess(
    ephemeris: &dyn SolarEphemeris,
    target: &Asteroid,
    wet_mass_kg: f64,
    start: Epoch,
    duration_s: f64,
    extra_revolutions: i32,
    mesh: &[f64],
) -> Option<Trajectory<7, 4>> {
    let (dep, _) = departure_state(ephemeris, start.0)?;
    let arr = target.state(Epoch(start.0 + duration_s)).ok()?;
    let at = |tau: f64, last_dth: &mut Option<f64>| -> Option<[f64; 7]> {
        let t = tau * duration_s;
        let p = kepler(&dep, MU_SUN_KM3_S2, t).ok()?;
        let q = kepler(&arr, MU_SUN_KM3_S2, t - duration_s).ok()?;
        let ((pp, pr), (qp, qr)) = (cylindrical(&p), cylindrical(&q));
        let two_pi = 2.0 * core::f64::consts::PI;
        let mut dth = (qp[1] - pp[1]).rem_euclid(two_pi);
        if dth > core::f64::consts::PI {
            dth -= two_pi;
        }
        // Continuous in τ, so that the blend does not jump a revolution.
        if let Some(last) = *last_dth {
            dth += two_pi * ((last - dth) / two_pi).round();
        }
        *last_dth = Some(dth);
        let dth = dth + two_pi * extra_revolutions as f64;
        let b = tau * tau * (3.0 - 2.0 * tau);
        let mix = |a: f64, c: f64| (1.0 - b) * a + b * c;
        let x = from_cylindrical(
            [mix(pp[0], qp[0]), pp[1] + b * dth, mix(pp[2], qp[2])],
            [mix(pr[0], qr[0]), mix(pr[1], qr[1]), mix(pr[2], qr[2])],
        );
        Some([x[0], x[1], x[2], x[3], x[4], x[5], wet_mass_kg * (1.0 - 0.04 * tau)])
    };
    let mut last = None;
    let mut states = Vec::with_capacity(mesh.len());
    let mut midpoints = Vec::with_capacity(mesh.len());
    for (k, &tau) in mesh.iter().enumerate() {
        states.push(at(tau, &mut last)?);
        if let Some(&next) = mesh.get(k + 1) {
            midpoints.push(at(0.5 * (tau + next), &mut last)?);
        }
    }
    let controls = states
        .iter()
        .map(|x| {
            let v = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]).sqrt();
            [x[3] / v, x[4] / v, x[5] / v, 0.05]
        })
        .collect();
    Some(Trajectory { start_s: start.0, duration_s, mesh: mesh.to_vec(), states, controls, midpoints })
}

/// A first guess from a solved transfer's `nodes` moved to depart at
/// `start` and fly `duration_s`: each node at its fraction `τ` of the
/// solved span, its state the solved `x̂(τ)` plus the changes of the two
/// boundaries blended by the smoothstep `b(τ) = τ²(3 − 2τ)`,
///
/// ```text
/// x(τ) = x̂(τ) + (1 − b) (x_L2(t₀) − x̂(0)) + b (x_T(t_f) − x̂(1)),
/// ```
///
/// its mass and controls the solved ones (midpoints the mean of the
/// neighbouring solved nodes, moved alike). Its mesh is the solved one's:
/// a neighbouring transfer starts on a mesh already refined for its arc,
/// where a first guess from [`first_guess`] starts on a uniform one.
pub fn moved_guess(
    ephemeris: &dyn SolarEphemeris,
    target: &Asteroid,
    nodes: &[DesignNode],
    start: Epoch,
    duration_s: f64,
) -> Option<Trajectory<7, 4>> {
    let (first, last) = (nodes.first()?, nodes.last()?);
    let span = last.epoch_s - first.epoch_s;
    if span.is_nan() || span <= 0.0 {
        return None;
    }
    let (dep, _) = departure_state(ephemeris, start.0)?;
    let arr = target.state(Epoch(start.0 + duration_s)).ok()?;
    let d0: [f64; 6] = core::array::from_fn(|i| dep[i] - first.state[i]);
    let d1: [f64; 6] = core::array::from_fn(|i| arr[i] - last.state[i]);
    let moved = |tau: f64, x: &[f64; 7]| -> [f64; 7] {
        let b = tau * tau * (3.0 - 2.0 * tau);
        core::array::from_fn(|i| if i < 6 { x[i] + (1.0 - b) * d0[i] + b * d1[i] } else { x[i] })
    };
    let mesh: Vec<f64> = nodes.iter().map(|n| (n.epoch_s - first.epoch_s) / span).collect();
    let states = nodes.iter().zip(&mesh).map(|(n, &tau)| moved(tau, &n.state)).collect();
    let midpoints = nodes
        .windows(2)
        .zip(mesh.windows(2))
        .map(|(n, t)| moved(0.5 * (t[0] + t[1]), &core::array::from_fn(|i| 0.5 * (n[0].state[i] + n[1].state[i]))))
        .collect();
    let controls = nodes.iter().map(|n| n.control).collect();
    Some(Trajectory { start_s: start.0, duration_s, mesh, states, controls, midpoints })
}

/// The phase of the rendezvous: its scales and bounds.
pub fn phase(
    wet_mass_kg: f64,
    propellant_max_kg: f64,
    departure: (Epoch, Epoch),
    time_of_flight_s: (f64, f64),
    origin: Epoch,
    mesh: Vec<f64>,
) -> Phase<7, 4> {
    let v = 60.0; // km/s: no heliocentric speed near 1 AU comes close
    let r = 3.0 * AU_KM;
    Phase {
        mesh,
        state_scale: state_scale(wet_mass_kg),
        time_scale_s: time_unit_s(),
        time_origin_s: origin.0,
        state_bounds: ([-r, -r, -r, -v, -v, -v, wet_mass_kg - propellant_max_kg], [r, r, r, v, v, v, wet_mass_kg]),
        // The direction's components are held by |û| = 1; their box only
        // keeps the iterates bounded (never active).
        control_bounds: ([-2.0, -2.0, -2.0, 0.0], [2.0, 2.0, 2.0, 1.0]),
        path_bounds: (1.0, 1.0),
        start_bounds_s: (departure.0 .0, departure.1 .0),
        duration_bounds_s: time_of_flight_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::low_thrust::elements::Elements;
    use crate::physics::ephemeris::DAY_S;
    use crate::physics::heliocentric::CircularPlanets;

    #[test]
    fn the_l2_factor_is_the_cr3bp_point_hill_radius_beyond_the_barycentre() {
        // γ ≈ (μ/3)^{1/3} = 0.01004 for μ = 3.04·10⁻⁶ (Hill's sphere), to
        // its next term (−γ²/3 ≈ 3·10⁻⁵).
        let mu = (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2) / (MU_SUN_KM3_S2 + MU_EARTH_KM3_S2 + MU_MOON_KM3_S2);
        let hill = (mu / 3.0).cbrt();
        assert!((l2_factor() - 1.0 - hill).abs() < 5e-5, "{} vs {}", l2_factor() - 1.0, hill);
        // 1.5·10⁶ km from the Earth.
        assert!(((l2_factor() - 1.0) * AU_KM - 1.5e6).abs() < 0.02e6);
    }

    #[test]
    fn the_boundary_gradients_match_central_differences() {
        let eph = CircularPlanets {
            orbits: vec![(SolarBody::Earth, AU_KM, 0.3), (SolarBody::Moon, AU_KM + 3.84e5, 0.3), (SolarBody::Jupiter, 5.2 * AU_KM, 1.0)],
        };
        let bodies = [SolarBody::Earth, SolarBody::Jupiter];
        let el = Elements { a_au: 0.9774, e: 0.0669, i_deg: 0.11, raan_deg: 192.3, argp_deg: 274.9, mean_anomaly_deg: 228.4 };
        let target = Asteroid::propagate(&el, Epoch(0.0), &eph, &bodies, Epoch(0.0), Epoch(1000.0 * DAY_S)).unwrap();
        let problem = Rendezvous {
            dynamics: HeliocentricDynamics { ephemeris: &eph, bodies: &bodies, srp_km3_s2: 0.0 },
            target: &target,
            wet_mass_kg: 22.6,
        };
        let (t0, tf) = (100.0 * DAY_S, 900.0 * DAY_S);
        let x = [1.0e8, 1.1e8, 1.0e3, -20.0, 19.0, 0.01, 22.0];
        let mut v = [0.0; 13];
        let mut g = [EndGradient::zero(); 13];
        assert!(problem.boundary(t0, &x, tf, &x, &mut v, Some(&mut g)));
        let h = 600.0;
        let (mut up, mut dn) = ([0.0; 13], [0.0; 13]);
        problem.boundary(t0 + h, &x, tf, &x, &mut up, None);
        problem.boundary(t0 - h, &x, tf, &x, &mut dn, None);
        for k in 0..6 {
            let fd = (up[k] - dn[k]) / (2.0 * h);
            // Truncation (h n)² ≈ 10⁻¹⁰ of the departure's rate.
            assert!((fd - g[k].t0).abs() < 1e-7 * g[k].t0.abs().max(1e-12), "{k}: {fd:e} vs {:e}", g[k].t0);
        }
        problem.boundary(t0, &x, tf + h, &x, &mut up, None);
        problem.boundary(t0, &x, tf - h, &x, &mut dn, None);
        for k in 7..13 {
            let fd = (up[k] - dn[k]) / (2.0 * h);
            assert!((fd - g[k].tf).abs() < 1e-7 * g[k].tf.abs().max(1e-12), "{k}: {fd:e} vs {:e}", g[k].tf);
        }
    }
}
