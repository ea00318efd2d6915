//! The low lunar orbit the transfers leave (docs/scenarios/lumio.md,
//! "Dynamics"): a Keplerian ellipse about the Moon of fixed `a` and `e`,
//! its orientation and the departure's true anomaly free, in a
//! Moon-centred Moon-equatorial frame taken, as the thesis does, as the
//! ICRF turned by a fixed 24° about its x axis.
//!
//! State from the elements (Vallado, *Fundamentals of Astrodynamics*,
//! alg. 10): in the perifocal frame `r = p/(1 + e cos ν) (cos ν, sin ν, 0)`,
//! `v = √(μ/p) (−sin ν, e + cos ν, 0)`, `p = a(1 − e²)`; then
//! `R_x(24°) R_z(Ω) R_x(i) R_z(ω)` to Moon-centred ICRF axes.

use crate::physics::earth_moon::MU_MOON_KM3_S2;
use serde::{Deserialize, Serialize};

/// The tilt of the Moon's equator to the ICRF equator, fixed, rad.
pub const EQUATOR_TILT_RAD: f64 = 24.0 * core::f64::consts::PI / 180.0;

/// The ellipse's size and shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LloShape {
    /// Semi-major axis, km.
    pub a_km: f64,
    /// Eccentricity.
    pub e: f64,
}

/// The free angles: orientation and where on the ellipse, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LloAngles {
    /// Inclination to the Moon's equator.
    pub i: f64,
    /// Right ascension of the ascending node.
    pub raan: f64,
    /// Argument of periselene.
    pub argp: f64,
    /// True anomaly of the departure.
    pub nu: f64,
}

impl LloAngles {
    /// As an array `[i, Ω, ω, ν]`.
    pub fn to_array(self) -> [f64; 4] {
        [self.i, self.raan, self.argp, self.nu]
    }

    /// From an array `[i, Ω, ω, ν]`.
    pub fn from_array(a: [f64; 4]) -> LloAngles {
        LloAngles { i: a[0], raan: a[1], argp: a[2], nu: a[3] }
    }
}

/// `R_z(θ) u`.
fn rot_z(t: f64, u: [f64; 3]) -> [f64; 3] {
    let (s, c) = (libm::sin(t), libm::cos(t));
    [c * u[0] - s * u[1], s * u[0] + c * u[1], u[2]]
}

/// `R_x(θ) u`.
fn rot_x(t: f64, u: [f64; 3]) -> [f64; 3] {
    let (s, c) = (libm::sin(t), libm::cos(t));
    [u[0], c * u[1] - s * u[2], s * u[1] + c * u[2]]
}

impl LloShape {
    /// Periselene radius `a(1 − e)`, km.
    pub fn periselene_km(&self) -> f64 {
        self.a_km * (1.0 - self.e)
    }

    /// Moon-centred ICRF state at `angles`, km and km/s.
    pub fn state(&self, angles: &LloAngles) -> [f64; 6] {
        let p = self.a_km * (1.0 - self.e * self.e);
        let (s, c) = (libm::sin(angles.nu), libm::cos(angles.nu));
        let r = p / (1.0 + self.e * c);
        let k = (MU_MOON_KM3_S2 / p).sqrt();
        let turn = |u: [f64; 3]| rot_x(EQUATOR_TILT_RAD, rot_z(angles.raan, rot_x(angles.i, rot_z(angles.argp, u))));
        let (rr, vv) = (turn([r * c, r * s, 0.0]), turn([-k * s, k * (self.e + c), 0.0]));
        [rr[0], rr[1], rr[2], vv[0], vv[1], vv[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_has_the_ellipses_energy_and_angular_momentum() {
        let shape = LloShape { a_km: 12_037.1, e: 0.658_48 };
        let x = shape.state(&LloAngles { i: 0.7, raan: 2.1, argp: -1.3, nu: 0.9 });
        let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        let v2 = x[3] * x[3] + x[4] * x[4] + x[5] * x[5];
        // vis-viva: v² = μ(2/r − 1/a).
        assert!((v2 - MU_MOON_KM3_S2 * (2.0 / r - 1.0 / shape.a_km)).abs() < 1e-13);
        // |h| = √(μ p), and h's angle to the tilted pole is i.
        let h = crate::physics::vec3::cross(&[x[0], x[1], x[2]], &[x[3], x[4], x[5]]);
        let hn = crate::physics::vec3::norm(&h);
        assert!((hn - (MU_MOON_KM3_S2 * shape.a_km * (1.0 - shape.e * shape.e)).sqrt()).abs() < 1e-9);
        let pole = [0.0, -libm::sin(EQUATOR_TILT_RAD), libm::cos(EQUATOR_TILT_RAD)];
        assert!((crate::physics::vec3::dot(&h, &pole) / hn - libm::cos(0.7)).abs() < 1e-14);
        // At ν = 0 the distance is the periselene's.
        let p = shape.state(&LloAngles { i: 0.7, raan: 2.1, argp: -1.3, nu: 0.0 });
        assert!(((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - shape.periselene_km()).abs() < 1e-9);
    }
}
