//! The Earth–Moon mission kind's force model: a spacecraft in the
//! geocentric inertial frame (ICRF axes) under the Earth with its J2, the
//! Moon and the Sun as third bodies with their indirect terms, and
//! cannon-ball solar radiation pressure (docs/scenarios/lumio.md,
//! "Dynamics"; docs/METHODS.md §9.1):
//!
//! `a = −μ_E r/r³ + a_J2(r) − Σ_b μ_b (d_b/d_b³ + r_b/r_b³) + a_SRP`,
//! `d_b = r − r_b`, `a_SRP = Γ d_S/d_S³` with `Γ = γ₀ c_r (A/m)`, the sum
//! over the Moon, the Sun and, when asked, the seven other planets (their
//! systems' barycentres, DE440's μ).
//!
//! The J2 term and the point masses are those of the Jovian model
//! ([`crate::physics::dynamics`]) with the Earth's constants; its pole is
//! the IAU's (`α = −0.641° T`, `δ = 90° − 0.557° T`, T in Julian
//! centuries). The gradient `G = ∂a/∂r` adds the SRP's
//! `Γ/d³ (I − 3 d̂d̂ᵀ)` (the point mass's with `−Γ` for `μ`).
//!
//! Where the Moon and the Sun are comes from a [`LunarEphemeris`]: DE440
//! through an SPK kernel (feature `spice`), or [`CircularMoon`], the Moon on
//! the CR3BP's circle, with which this model *is* the CR3BP seen from an
//! inertial frame (the test of the model and of the synodic frame).

use crate::physics::body::Body;
use crate::physics::dop853::Ode;
use crate::physics::dynamics::{j2, point_mass, scaled_variational, third_body};
use crate::physics::ephemeris::{BodyState, Ephemeris, EphemerisError, DAY_S};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// μ of the Earth, km³/s² (docs/scenarios/lumio.md).
pub const MU_EARTH_KM3_S2: f64 = 398_600.435_436_095_9;
/// μ of the Moon, km³/s².
pub const MU_MOON_KM3_S2: f64 = 4_902.800_066_163_796;
/// μ of the Sun, km³/s² (DE440's).
pub const MU_SUN_KM3_S2: f64 = 132_712_440_041.279_4;
/// The Earth's mean radius, km, also J2's reference radius.
pub const R_EARTH_KM: f64 = 6_371.008_366_666_667;
/// The Moon's mean radius, km.
pub const R_MOON_KM: f64 = 1_737.4;
/// The Earth's J2.
pub const J2_EARTH: f64 = 0.001_082_616;
/// The scenario's SRP constant γ₀, km³/s², as printed.
pub const SRP_GAMMA0_KM3_S2: f64 = 2.210_656_810_8e6;

/// A body of this kind's ephemeris; a planet is its system's barycentre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LunarBody {
    /// The Moon.
    Moon,
    /// The Sun.
    Sun,
    /// Mercury.
    Mercury,
    /// Venus.
    Venus,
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

impl LunarBody {
    /// The planets other than the Earth, innermost first.
    pub const PLANETS: [LunarBody; 7] = [
        LunarBody::Mercury,
        LunarBody::Venus,
        LunarBody::Mars,
        LunarBody::Jupiter,
        LunarBody::Saturn,
        LunarBody::Uranus,
        LunarBody::Neptune,
    ];

    /// μ, km³/s²: DE440's (Park et al. 2021, Table 8; a planet with its
    /// satellites).
    pub const fn mu_km3_s2(self) -> f64 {
        match self {
            LunarBody::Moon => MU_MOON_KM3_S2,
            LunarBody::Sun => MU_SUN_KM3_S2,
            LunarBody::Mercury => 22_031.868_551,
            LunarBody::Venus => 324_858.592,
            LunarBody::Mars => 42_828.375_816,
            LunarBody::Jupiter => 126_712_764.1,
            LunarBody::Saturn => 37_940_584.841_8,
            LunarBody::Uranus => 5_794_556.4,
            LunarBody::Neptune => 6_836_527.100_58,
        }
    }
}

/// Why the ephemeris gave no state.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LunarError {
    /// The epoch is not finite.
    #[error("epoch {0} s TDB is not finite")]
    NonFiniteEpoch(f64),
    /// The source has no state of the body then (a kernel checked over
    /// the design's window when opened, asked outside it; the circular
    /// Moon asked for the Sun).
    #[error("no state of the {body:?} at {epoch_s} s TDB past J2000 in the ephemeris")]
    NoState {
        /// The body asked.
        body: LunarBody,
        /// The epoch asked.
        epoch_s: f64,
    },
}

/// Geocentric states of the Moon and the Sun, ICRF axes, km and km/s.
pub trait LunarEphemeris: Send + Sync {
    /// State of `body` relative to the Earth's centre at `epoch`.
    fn state(&self, body: LunarBody, epoch: Epoch) -> Result<BodyState, LunarError>;
    /// What this ephemeris is, as the outputs that used it state it.
    fn describe(&self) -> String;
}

/// The lunar ephemeris of the SPK kernel at `path` (DE440), checked over
/// `from`–`to` for `bodies` (feature `spice`; without it, refused by
/// name).
#[cfg(feature = "spice")]
pub fn open_lunar_kernel(
    path: &str,
    from: Epoch,
    to: Epoch,
    bodies: &[LunarBody],
) -> Result<Box<dyn LunarEphemeris>, crate::physics::choice::ChoiceError> {
    let kernel = crate::physics::spice::LunarKernel::open(path, from, to, bodies)
        .map_err(|source| crate::physics::choice::ChoiceError::Kernel { group: "planets", source })?;
    Ok(Box::new(kernel))
}

/// See the `spice` build's: this build reads no kernel.
#[cfg(not(feature = "spice"))]
pub fn open_lunar_kernel(
    path: &str,
    _from: Epoch,
    _to: Epoch,
    _bodies: &[LunarBody],
) -> Result<Box<dyn LunarEphemeris>, crate::physics::choice::ChoiceError> {
    Err(crate::physics::choice::ChoiceError::NoSpice { group: "planets", path: path.into() })
}

/// The Moon on the CR3BP's circle: radius `distance_km` in the ICRF x–y
/// plane, rate `n = √((μ_E + μ_M)/ℓ³)`, at `phase` rad at J2000; no Sun.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircularMoon {
    /// The Earth–Moon distance ℓ, km.
    pub distance_km: f64,
    /// The Moon's angle from the x axis at J2000, rad.
    pub phase_rad: f64,
}

impl CircularMoon {
    /// The Moon's mean motion, rad/s.
    pub fn rate_rad_s(&self) -> f64 {
        ((MU_EARTH_KM3_S2 + MU_MOON_KM3_S2) / self.distance_km.powi(3)).sqrt()
    }
}

impl LunarEphemeris for CircularMoon {
    fn state(&self, body: LunarBody, epoch: Epoch) -> Result<BodyState, LunarError> {
        if !epoch.0.is_finite() {
            return Err(LunarError::NonFiniteEpoch(epoch.0));
        }
        if body == LunarBody::Sun {
            return Err(LunarError::NoState { body, epoch_s: epoch.0 });
        }
        let n = self.rate_rad_s();
        let th = self.phase_rad + n * epoch.0;
        let (s, c) = (libm::sin(th), libm::cos(th));
        let l = self.distance_km;
        Ok([l * c, l * s, 0.0, -l * n * s, l * n * c, 0.0])
    }

    fn describe(&self) -> String {
        format!("the Moon on a circle of {} km (CR3BP), no Sun", self.distance_km)
    }
}

/// The kind's ephemeris as the navigation asks for bodies
/// ([`Ephemeris`], the tour's central-body-relative interface): the Earth
/// at the origin, the Sun from the lunar ephemeris, no other body.
pub struct Geocentric<'e>(pub &'e dyn LunarEphemeris);

impl Ephemeris for Geocentric<'_> {
    fn state(&self, body: Body, epoch: Epoch) -> Result<BodyState, EphemerisError> {
        if !epoch.0.is_finite() {
            return Err(EphemerisError::NonFiniteEpoch(epoch.0));
        }
        match body {
            Body::Earth => Ok([0.0; 6]),
            Body::Sun => self.0.state(LunarBody::Sun, epoch).map_err(|_| EphemerisError::Kernel { body, epoch_s: epoch.0 }),
            _ => Err(EphemerisError::UnknownBody(body)),
        }
    }

    fn describe(&self) -> String {
        self.0.describe()
    }
}

/// Which terms of the force model are on (the Earth and the Moon always).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LunarForces {
    /// The Sun as a third body.
    pub sun: bool,
    /// The Earth's J2.
    pub j2: bool,
    /// Solar radiation pressure (needs the Sun's position).
    pub srp: bool,
    /// The seven other planets as third bodies (off unless asked: a
    /// scenario file without the key keeps the model it had).
    #[serde(default)]
    pub planets: bool,
}

impl LunarForces {
    /// The scenario's model: the Sun, J2 and SRP, no planets.
    pub const FULL: LunarForces = LunarForces { sun: true, j2: true, srp: true, planets: false };
    /// The Earth and the Moon only: the CR3BP when the Moon's orbit is a circle.
    pub const EARTH_MOON: LunarForces = LunarForces { sun: false, j2: false, srp: false, planets: false };

    /// The bodies whose states the model asks of its ephemeris.
    pub fn bodies(self) -> Vec<LunarBody> {
        let mut bodies = vec![LunarBody::Moon];
        if self.sun || self.srp {
            bodies.push(LunarBody::Sun);
        }
        if self.planets {
            bodies.extend(LunarBody::PLANETS);
        }
        bodies
    }
}

/// The Earth's spin axis (IAU WGCCRE, precession only) at `t` s TDB past
/// J2000.
pub fn earth_pole(t: f64) -> [f64; 3] {
    let cy = t / (36_525.0 * DAY_S);
    let ra = (-0.641 * cy).to_radians();
    let dec = (90.0 - 0.557 * cy).to_radians();
    [libm::cos(dec) * libm::cos(ra), libm::cos(dec) * libm::sin(ra), libm::sin(dec)]
}

/// The Earth–Moon force model over an ephemeris.
#[derive(Clone, Copy)]
pub struct EarthMoonDynamics<'e> {
    /// Where the Moon and the Sun are.
    pub ephemeris: &'e dyn LunarEphemeris,
    /// Terms on.
    pub forces: LunarForces,
    /// `Γ = γ₀ c_r (A/m)`, km³/s² (module documentation).
    pub srp_km3_s2: f64,
}

impl EarthMoonDynamics<'_> {
    /// Acceleration at `r` (km, geocentric) and `t` (s TDB past J2000),
    /// km/s², and when `jac` is given `∂a/∂r` written into it.
    pub fn acceleration(&self, t: f64, r: &[f64; 3], jac: Option<&mut [[f64; 3]; 3]>) -> Result<[f64; 3], LunarError> {
        let mut a = [0.0; 3];
        let mut g = [[0.0; 3]; 3];
        let want = jac.is_some();
        point_mass(MU_EARTH_KM3_S2, r, &mut a, want.then_some(&mut g));
        if self.forces.j2 {
            j2(MU_EARTH_KM3_S2, J2_EARTH, R_EARTH_KM, &earth_pole(t), r, &mut a, want.then_some(&mut g));
        }
        let moon = self.ephemeris.state(LunarBody::Moon, Epoch(t))?;
        third_body(MU_MOON_KM3_S2, &[moon[0], moon[1], moon[2]], r, &mut a, want.then_some(&mut g));
        if self.forces.sun || self.forces.srp {
            let sun = self.ephemeris.state(LunarBody::Sun, Epoch(t))?;
            let rs = [sun[0], sun[1], sun[2]];
            if self.forces.sun {
                third_body(MU_SUN_KM3_S2, &rs, r, &mut a, want.then_some(&mut g));
            }
            if self.forces.srp {
                // +Γ d/d³ away from the Sun: the point mass of −Γ.
                let d = [r[0] - rs[0], r[1] - rs[1], r[2] - rs[2]];
                point_mass(-self.srp_km3_s2, &d, &mut a, want.then_some(&mut g));
            }
        }
        if self.forces.planets {
            for planet in LunarBody::PLANETS {
                let p = self.ephemeris.state(planet, Epoch(t))?;
                third_body(planet.mu_km3_s2(), &[p[0], p[1], p[2]], r, &mut a, want.then_some(&mut g));
            }
        }
        if let Some(out) = jac {
            *out = g;
        }
        Ok(a)
    }
}

/// The equations of motion of `[r; v]`.
impl Ode<6> for EarthMoonDynamics<'_> {
    type Error = LunarError;
    fn rhs(&self, t: f64, y: &[f64; 6], dy: &mut [f64; 6]) -> Result<(), LunarError> {
        let a = self.acceleration(t, &[y[0], y[1], y[2]], None)?;
        *dy = [y[3], y[4], y[5], a[0], a[1], a[2]];
        Ok(())
    }
}

/// The state with its scaled STM, as the Jovian model's
/// ([`crate::physics::dynamics::stm_of`] reads Φ back).
impl Ode<42> for EarthMoonDynamics<'_> {
    type Error = LunarError;
    fn rhs(&self, t: f64, y: &[f64; 42], dy: &mut [f64; 42]) -> Result<(), LunarError> {
        let mut g = [[0.0; 3]; 3];
        let a = self.acceleration(t, &[y[0], y[1], y[2]], Some(&mut g))?;
        scaled_variational(y, &a, &g, dy);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::dop853::{integrate, Control, Tolerances};
    use crate::physics::dynamics::{stm_of, with_identity};

    /// A stand-in for the Sun and the planets for the gradient tests:
    /// fixed far away (the planets closer than they come, to weigh).
    struct FixedSun;
    impl LunarEphemeris for FixedSun {
        fn state(&self, body: LunarBody, epoch: Epoch) -> Result<BodyState, LunarError> {
            match body {
                LunarBody::Moon => CircularMoon { distance_km: 384_400.0, phase_rad: 0.3 }.state(body, epoch),
                LunarBody::Sun => Ok([1.4e8, -3.0e7, 1.1e7, 0.0, 0.0, 0.0]),
                planet => {
                    let k = LunarBody::PLANETS.iter().position(|&p| p == planet).unwrap_or(0) as f64;
                    Ok([2.0e6 * (k + 1.0), -1.5e6 * k, 4.0e5, 0.0, 0.0, 0.0])
                }
            }
        }
        fn describe(&self) -> String {
            "test".into()
        }
    }

    #[test]
    fn the_gradient_matches_central_differences_of_the_acceleration() {
        let forces = LunarForces { planets: true, ..LunarForces::FULL };
        let dynamics = EarthMoonDynamics { ephemeris: &FixedSun, forces, srp_km3_s2: 1e9 };
        let r = [3.1e5, 1.4e5, 2.2e4];
        let mut g = [[0.0; 3]; 3];
        dynamics.acceleration(0.0, &r, Some(&mut g)).unwrap();
        let h = 1.0;
        for j in 0..3 {
            let (mut up, mut dn) = (r, r);
            up[j] += h;
            dn[j] -= h;
            let (au, ad) = (dynamics.acceleration(0.0, &up, None).unwrap(), dynamics.acceleration(0.0, &dn, None).unwrap());
            for i in 0..3 {
                let fd = (au[i] - ad[i]) / (2.0 * h);
                // Truncation h² a'''/6 ≈ μ h²/r⁵ ≈ 10⁻²⁴ and rounding
                // 10⁻¹⁶ × 10⁻⁶ / h: 10⁻²¹ on entries of 10⁻¹³.
                assert!((fd - g[i][j]).abs() < 1e-20, "{i}{j}: {fd:e} vs {:e}", g[i][j]);
            }
        }
    }

    #[test]
    fn the_stm_matches_central_differences_of_the_flow() {
        let forces = LunarForces { planets: true, ..LunarForces::FULL };
        let dynamics = EarthMoonDynamics { ephemeris: &FixedSun, forces, srp_km3_s2: 1e9 };
        let tol = Tolerances { rtol: 1e-13, atol: 1e-13, ..Tolerances::default() };
        let x0 = [3.9e5, 1.8e5, 2.0e4, -0.45, 0.85, 0.1];
        let t1 = 5.0 * DAY_S;
        let (_, y, _) = integrate(&dynamics, 0.0, &with_identity(&x0), t1, &tol, |_| Control::Continue).unwrap();
        let phi = stm_of(&y);
        let flow = |x: [f64; 6]| integrate(&dynamics, 0.0, &x, t1, &tol, |_| Control::Continue).unwrap().1;
        for j in 0..6 {
            let h = if j < 3 { 1e-2 } else { 1e-7 };
            let (mut up, mut dn) = (x0, x0);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (flow(up), flow(dn));
            for i in 0..6 {
                let diff = (fu[i] - fd[i]) / (2.0 * h);
                let scale = phi.0[i].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                assert!((diff - phi.0[i][j]).abs() < 1e-6 * scale, "{i}{j}: {diff:e} vs {:e}", phi.0[i][j]);
            }
        }
    }
}
