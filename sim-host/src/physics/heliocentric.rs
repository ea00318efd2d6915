//! The low-thrust kind's force model: a spacecraft of state `x = [r; v; m]`
//! (km, km/s, kg) in the heliocentric frame (ICRF axes, centred on the
//! Sun) under the Sun, the planets, solar radiation pressure and the
//! electric thruster (docs/scenarios/margo.md, "Dynamics"; docs/METHODS.md
//! §10.1):
//!
//! `ṙ = v`,
//! `v̇ = −μ_S r/r³ − Σ_b μ_b (d_b/d_b³ + r_b/r_b³) + Γ r/r³ + T_max(r) s û / (10³ m)`,
//! `ṁ = −T_max(r) s / (Isp(r) g₀)`,
//!
//! with `d_b = r − r_b` (the indirect term: the frame's centre falls
//! towards the planets), `Γ = Q c_r (A/m)` and `Q = S₀ AU²/c` (the solar
//! constant S₀ = 1361 W/m² over the speed of light, in km³/s² per m²/kg),
//! the thruster's curves from [`crate::physics::thruster`]. The control
//! is `w = [û; s]`: the thrust's direction (kept a unit vector by the
//! transcription's path constraint `|û|² = 1`) and the throttle `s ∈ [0,
//! 1]`, so that thrust and mass flow are smooth in the control and the
//! constraint's gradient never vanishes (on a coast arc too).
//!
//! [`HeliocentricDynamics::derivatives`] gives `f` with `A = ∂f/∂x`,
//! `B = ∂f/∂w` and `∂f/∂t` (the planets move: `∂a/∂t = Σ_b ∂a/∂r_b v_b`),
//! for the STM and the collocation's Jacobian.

use crate::physics::dop853::Ode;
use crate::physics::dynamics::{point_mass, third_body};
use crate::physics::earth_moon::{LunarBody, MU_EARTH_KM3_S2, MU_MOON_KM3_S2, MU_SUN_KM3_S2};
use crate::physics::ephemeris::{BodyState, AU_KM};
use crate::physics::thruster::{operating_point, G0_M_S2};
use crate::physics::vec3::dot;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// `S₀ AU² / c` in km³/s² per m²/kg: 1361 W/m² (IAU 2015 B3's nominal
/// total solar irradiance) over c = 299 792 458 m/s, times AU², times
/// 10⁻³ for N/kg → km/s².
pub const SOLAR_PRESSURE_KM3_S2: f64 = 1361.0 / 299_792_458.0 * AU_KM * AU_KM * 1e-3;

/// A body of the heliocentric ephemeris: the Earth and the Moon apart
/// (the transfer leaves from near them), the other planets as their
/// systems' barycentres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolarBody {
    /// Mercury.
    Mercury,
    /// Venus.
    Venus,
    /// The Earth.
    Earth,
    /// The Moon.
    Moon,
    /// The Mars system.
    Mars,
    /// The Jupiter system.
    Jupiter,
    /// The Saturn system.
    Saturn,
    /// The Uranus system.
    Uranus,
    /// The Neptune system.
    Neptune,
}

impl SolarBody {
    /// Every body, innermost first.
    pub const ALL: [SolarBody; 9] = [
        SolarBody::Mercury,
        SolarBody::Venus,
        SolarBody::Earth,
        SolarBody::Moon,
        SolarBody::Mars,
        SolarBody::Jupiter,
        SolarBody::Saturn,
        SolarBody::Uranus,
        SolarBody::Neptune,
    ];

    /// μ, km³/s² (DE440's).
    pub const fn mu_km3_s2(self) -> f64 {
        match self {
            SolarBody::Mercury => LunarBody::Mercury.mu_km3_s2(),
            SolarBody::Venus => LunarBody::Venus.mu_km3_s2(),
            SolarBody::Earth => MU_EARTH_KM3_S2,
            SolarBody::Moon => MU_MOON_KM3_S2,
            SolarBody::Mars => LunarBody::Mars.mu_km3_s2(),
            SolarBody::Jupiter => LunarBody::Jupiter.mu_km3_s2(),
            SolarBody::Saturn => LunarBody::Saturn.mu_km3_s2(),
            SolarBody::Uranus => LunarBody::Uranus.mu_km3_s2(),
            SolarBody::Neptune => LunarBody::Neptune.mu_km3_s2(),
        }
    }
}

/// Why the ephemeris gave no state.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SolarError {
    /// The epoch is not finite.
    #[error("epoch {0} s TDB is not finite")]
    NonFiniteEpoch(f64),
    /// The source has no state of the body then.
    #[error("no state of the {body:?} at {epoch_s} s TDB past J2000 in the ephemeris")]
    NoState {
        /// The body asked.
        body: SolarBody,
        /// The epoch asked.
        epoch_s: f64,
    },
}

/// Heliocentric states of the planets, ICRF axes, km and km/s.
pub trait SolarEphemeris: Send + Sync {
    /// State of `body` relative to the Sun's centre at `epoch`.
    fn state(&self, body: SolarBody, epoch: Epoch) -> Result<BodyState, SolarError>;
    /// What this ephemeris is, as the outputs that used it state it.
    fn describe(&self) -> String;
}

/// The heliocentric ephemeris of the SPK kernel at `path` (DE440),
/// checked over `from`–`to` for `bodies` (feature `spice`; without it,
/// refused by name).
#[cfg(feature = "spice")]
pub fn open_solar_kernel(
    path: &str,
    from: Epoch,
    to: Epoch,
    bodies: &[SolarBody],
) -> Result<Box<dyn SolarEphemeris>, crate::physics::choice::ChoiceError> {
    let kernel = crate::physics::spice::SolarKernel::open(path, from, to, bodies)
        .map_err(|source| crate::physics::choice::ChoiceError::Kernel { group: "planets", source })?;
    Ok(Box::new(kernel))
}

/// The kind's ephemeris as the navigation asks for bodies
/// ([`crate::physics::ephemeris::Ephemeris`], the tour's interface): the
/// Sun at the origin, the Earth (the stations' geocentre) from the
/// heliocentric ephemeris, no other body.
pub struct SunCentred<'e>(pub &'e dyn SolarEphemeris);

impl crate::physics::ephemeris::Ephemeris for SunCentred<'_> {
    fn state(&self, body: crate::physics::body::Body, epoch: Epoch) -> Result<BodyState, crate::physics::ephemeris::EphemerisError> {
        use crate::physics::body::Body;
        use crate::physics::ephemeris::EphemerisError;
        if !epoch.0.is_finite() {
            return Err(EphemerisError::NonFiniteEpoch(epoch.0));
        }
        match body {
            Body::Sun => Ok([0.0; 6]),
            Body::Earth => self.0.state(SolarBody::Earth, epoch).map_err(|_| EphemerisError::Kernel { body, epoch_s: epoch.0 }),
            _ => Err(EphemerisError::UnknownBody(body)),
        }
    }

    fn describe(&self) -> String {
        self.0.describe()
    }
}

/// See the `spice` build's: this build reads no kernel.
#[cfg(not(feature = "spice"))]
pub fn open_solar_kernel(
    path: &str,
    _from: Epoch,
    _to: Epoch,
    _bodies: &[SolarBody],
) -> Result<Box<dyn SolarEphemeris>, crate::physics::choice::ChoiceError> {
    Err(crate::physics::choice::ChoiceError::NoSpice { group: "planets", path: path.into() })
}

/// The spacecraft's constants in the force model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spacecraft {
    /// Area over mass, m²/kg (taken at the wet mass: the SRP's Γ is fixed).
    pub area_to_mass_m2_kg: f64,
    /// Reflectivity coefficient c_r.
    pub reflectivity: f64,
}

impl Spacecraft {
    /// `Γ = Q c_r (A/m)`, km³/s².
    pub fn srp_km3_s2(self) -> f64 {
        SOLAR_PRESSURE_KM3_S2 * self.reflectivity * self.area_to_mass_m2_kg
    }
}

/// `f`, `∂f/∂x`, `∂f/∂w`, `∂f/∂t` at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivatives {
    /// `f(t, x, w)`.
    pub f: [f64; 7],
    /// `∂f/∂x`, row-major.
    pub a: [[f64; 7]; 7],
    /// `∂f/∂w`.
    pub b: [[f64; 4]; 7],
    /// `∂f/∂t`.
    pub t: [f64; 7],
}

/// The heliocentric force model over an ephemeris.
#[derive(Clone, Copy)]
pub struct HeliocentricDynamics<'e> {
    /// Where the planets are.
    pub ephemeris: &'e dyn SolarEphemeris,
    /// The planets pulling (every one for the design; none for the tests
    /// against Kepler's problem).
    pub bodies: &'e [SolarBody],
    /// `Γ` of the SRP, km³/s² (0: off).
    pub srp_km3_s2: f64,
}

impl HeliocentricDynamics<'_> {
    /// Gravity and SRP at `r` (km) and `t` (s TDB past J2000), km/s²; with
    /// `grad`, `∂a/∂r` and `∂a/∂t` written there.
    pub fn acceleration(&self, t: f64, r: &[f64; 3], grad: Option<(&mut [[f64; 3]; 3], &mut [f64; 3])>) -> Result<[f64; 3], SolarError> {
        let mut a = [0.0; 3];
        let mut g = [[0.0; 3]; 3];
        let mut at = [0.0; 3];
        let want = grad.is_some();
        point_mass(MU_SUN_KM3_S2 - self.srp_km3_s2, r, &mut a, want.then_some(&mut g));
        for &body in self.bodies {
            let s = self.ephemeris.state(body, Epoch(t))?;
            let rb = [s[0], s[1], s[2]];
            if want {
                // ∂a/∂r_b = −G(d_b) + ∂(−μ r_b/r_b³)/∂r_b = −G(d_b) + G(r_b).
                let mut gd = [[0.0; 3]; 3];
                third_body(body.mu_km3_s2(), &rb, r, &mut a, Some(&mut gd));
                let mut gi = [[0.0; 3]; 3];
                point_mass(body.mu_km3_s2(), &rb, &mut [0.0; 3], Some(&mut gi));
                for i in 0..3 {
                    for j in 0..3 {
                        g[i][j] += gd[i][j];
                        at[i] += (gi[i][j] - gd[i][j]) * s[3 + j];
                    }
                }
            } else {
                third_body(body.mu_km3_s2(), &rb, r, &mut a, None);
            }
        }
        if let Some((gout, tout)) = grad {
            *gout = g;
            *tout = at;
        }
        Ok(a)
    }

    /// `f(t, x, w)` (module documentation).
    pub fn rhs(&self, t: f64, x: &[f64; 7], w: &[f64; 4]) -> Result<[f64; 7], SolarError> {
        let r = [x[0], x[1], x[2]];
        let a = self.acceleration(t, &r, None)?;
        let op = operating_point(dot(&r, &r).sqrt());
        let k = 1e-3 * op.max_thrust_n * w[3] / x[6];
        Ok([x[3], x[4], x[5], a[0] + k * w[0], a[1] + k * w[1], a[2] + k * w[2], -op.max_thrust_n * w[3] / (op.isp_s * G0_M_S2)])
    }

    /// `f` with its derivatives in `x`, `w` and `t`.
    pub fn derivatives(&self, t: f64, x: &[f64; 7], w: &[f64; 4]) -> Result<Derivatives, SolarError> {
        let r = [x[0], x[1], x[2]];
        let (mut g, mut at) = ([[0.0; 3]; 3], [0.0; 3]);
        let acc = self.acceleration(t, &r, Some((&mut g, &mut at)))?;
        let rn = dot(&r, &r).sqrt();
        let op = operating_point(rn);
        let m = x[6];
        let k = 1e-3 * op.max_thrust_n * w[3] / m;
        let flow = op.isp_s * G0_M_S2;
        let mut d = Derivatives { f: [0.0; 7], a: [[0.0; 7]; 7], b: [[0.0; 4]; 7], t: [0.0; 7] };
        d.f = [x[3], x[4], x[5], acc[0] + k * w[0], acc[1] + k * w[1], acc[2] + k * w[2], -op.max_thrust_n * w[3] / flow];
        for i in 0..3 {
            d.a[i][3 + i] = 1.0;
            for j in 0..3 {
                // Gravity, SRP, and the thrust's dependence on r through P(r).
                d.a[3 + i][j] = g[i][j] + 1e-3 * op.dthrust_dr_n_km * w[3] / m * w[i] * r[j] / rn;
            }
            d.a[3 + i][6] = -k * w[i] / m;
            d.b[3 + i][i] = k;
            d.b[3 + i][3] = 1e-3 * op.max_thrust_n / m * w[i];
            d.t[3 + i] = at[i];
        }
        // ṁ = −T s / (Isp g₀): ∂/∂r through T and Isp.
        let dmdot_dr = -w[3] / G0_M_S2 * (op.dthrust_dr_n_km * op.isp_s - op.max_thrust_n * op.disp_dr_s_km) / (op.isp_s * op.isp_s);
        for (a6, rj) in d.a[6].iter_mut().zip(r) {
            *a6 = dmdot_dr * rj / rn;
        }
        d.b[6][3] = -op.max_thrust_n / flow;
        Ok(d)
    }
}

/// The coasting spacecraft, `[r; v]` (thrust off).
impl Ode<6> for HeliocentricDynamics<'_> {
    type Error = SolarError;
    fn rhs(&self, t: f64, y: &[f64; 6], dy: &mut [f64; 6]) -> Result<(), SolarError> {
        let a = self.acceleration(t, &[y[0], y[1], y[2]], None)?;
        *dy = [y[3], y[4], y[5], a[0], a[1], a[2]];
        Ok(())
    }
}

/// A heliocentric ephemeris with the planets on circles in the ecliptic
/// plane of the ICRF's x–y plane (radius, rate from Kepler's third law,
/// phase at J2000): a stand-in for DE440 in tests and where no kernel is
/// given (it is not the solar system; outputs that used it say so).
#[derive(Debug, Clone, PartialEq)]
pub struct CircularPlanets {
    /// `(body, radius km, phase rad at J2000)`.
    pub orbits: Vec<(SolarBody, f64, f64)>,
}

impl SolarEphemeris for CircularPlanets {
    fn state(&self, body: SolarBody, epoch: Epoch) -> Result<BodyState, SolarError> {
        if !epoch.0.is_finite() {
            return Err(SolarError::NonFiniteEpoch(epoch.0));
        }
        let &(_, a, phase) = self.orbits.iter().find(|o| o.0 == body).ok_or(SolarError::NoState { body, epoch_s: epoch.0 })?;
        let n = (MU_SUN_KM3_S2 / (a * a * a)).sqrt();
        let th = phase + n * epoch.0;
        let (s, c) = (libm::sin(th), libm::cos(th));
        Ok([a * c, a * s, 0.0, -a * n * s, a * n * c, 0.0])
    }

    fn describe(&self) -> String {
        format!("{} planets on circles (not an ephemeris)", self.orbits.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planets() -> CircularPlanets {
        CircularPlanets {
            orbits: vec![
                (SolarBody::Venus, 1.08e8, 0.4),
                (SolarBody::Earth, 1.496e8, -1.0),
                (SolarBody::Mars, 2.28e8, 2.0),
                (SolarBody::Jupiter, 7.78e8, 0.7),
            ],
        }
    }
    const BODIES: [SolarBody; 4] = [SolarBody::Venus, SolarBody::Earth, SolarBody::Mars, SolarBody::Jupiter];

    /// A spacecraft 0.5·10⁶ km from the test Earth (its pull at 10⁻⁷
    /// km/s² weighs as much as the thrust), thrusting obliquely.
    fn point() -> (f64, [f64; 7], [f64; 4]) {
        let t = 0.37e6;
        let e = planets().state(SolarBody::Earth, Epoch(t)).unwrap();
        let x = [e[0] + 3.0e5, e[1] - 4.0e5, e[2] + 1.0e5, e[3] + 0.2, e[4] - 0.1, 0.05, 21.7];
        (t, x, [0.3, -0.5, 0.2, 0.7])
    }

    #[test]
    fn the_jacobians_match_central_differences() {
        let eph = planets();
        let dynamics = HeliocentricDynamics {
            ephemeris: &eph,
            bodies: &BODIES,
            srp_km3_s2: Spacecraft { area_to_mass_m2_kg: 0.01327, reflectivity: 1.3 }.srp_km3_s2(),
        };
        let (t, x, w) = point();
        let d = dynamics.derivatives(t, &x, &w).unwrap();
        assert_eq!(d.f, dynamics.rhs(t, &x, &w).unwrap());
        let scale = |i: usize| d.a[i].iter().chain(d.b[i].iter()).fold(d.t[i].abs(), |m, v| m.max(v.abs()));
        for j in 0..7 {
            let h = [10.0, 10.0, 10.0, 1e-6, 1e-6, 1e-6, 1e-4][j];
            let (mut up, mut dn) = (x, x);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (dynamics.rhs(t, &up, &w).unwrap(), dynamics.rhs(t, &dn, &w).unwrap());
            for i in 0..7 {
                let fdiff = (fu[i] - fd[i]) / (2.0 * h);
                // Truncation h² ∂³f/6: for the Earth's pull at 5·10⁵ km,
                // μ h²/d⁵ ≈ 10⁻²⁰ on entries of 10⁻¹⁵ (2·10⁻⁵ relative).
                assert!((fdiff - d.a[i][j]).abs() <= 1e-5 * scale(i) + 1e-30, "A[{i}][{j}]: {fdiff:e} vs {:e}", d.a[i][j]);
            }
        }
        for j in 0..4 {
            let h = 1e-4;
            let (mut up, mut dn) = (w, w);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (dynamics.rhs(t, &x, &up).unwrap(), dynamics.rhs(t, &x, &dn).unwrap());
            for i in 0..7 {
                let fdiff = (fu[i] - fd[i]) / (2.0 * h);
                // f is bilinear in w: rounding only.
                assert!((fdiff - d.b[i][j]).abs() <= 1e-9 * scale(i), "B[{i}][{j}]: {fdiff:e} vs {:e}", d.b[i][j]);
            }
        }
        // 10 s: the test Earth moves 300 km, (300/5·10⁵)² truncation.
        let h = 10.0;
        let (fu, fd) = (dynamics.rhs(t + h, &x, &w).unwrap(), dynamics.rhs(t - h, &x, &w).unwrap());
        for i in 3..6 {
            let fdiff = (fu[i] - fd[i]) / (2.0 * h);
            assert!((fdiff - d.t[i]).abs() <= 1e-5 * d.t[i].abs() + 1e-28, "f_t[{i}]: {fdiff:e} vs {:e}", d.t[i]);
        }
    }

    #[test]
    fn the_mass_flow_is_the_thrust_over_the_exhaust_speed() {
        let eph = planets();
        let dynamics = HeliocentricDynamics { ephemeris: &eph, bodies: &[], srp_km3_s2: 0.0 };
        let x = [AU_KM, 0.0, 0.0, 0.0, 29.78, 0.0, 22.6];
        let f = dynamics.rhs(0.0, &x, &[0.0, 1.0, 0.0, 1.0]).unwrap();
        // At 105.40 W: 1.889 67 mN at 3022.62 s, 6.375·10⁻⁸ kg/s (5.5 g a day).
        let p = 105.40;
        let (thrust_n, isp) = (1e-3 * (-0.7253 + 0.02481 * p), 2652.0 - 18.123 * p + 0.3887 * p * p - 0.00174 * p * p * p);
        assert!((f[6] + thrust_n / (isp * G0_M_S2)).abs() < 1e-9 * f[6].abs(), "{}", f[6]);
        assert!((f[4] - 1e-3 * thrust_n / 22.6).abs() < 1e-9 * f[4]);
        assert_eq!(dynamics.rhs(0.0, &x, &[0.0; 4]).unwrap()[6], 0.0);
    }
}
