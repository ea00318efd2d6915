//! The roto-pulsating synodic frame of the Earth–Moon system: origin the
//! Earth–Moon barycentre, x from the Earth to the Moon, z along their
//! orbital angular momentum, unit length the instantaneous Earth–Moon
//! distance ℓ(t), unit time the constant `T* = √(ℓ*³/(μ_E + μ_M))`
//! (docs/METHODS.md §9.1). With the Moon on a circle of radius ℓ* it is
//! the CR3BP's frame, the Earth at `(−μ, 0, 0)` and the Moon at
//! `(1 − μ, 0, 0)`; with DE440 they stay there and the frame breathes and
//! wobbles with the Moon's true orbit.
//!
//! From the Moon's geocentric `r_M, v_M, a_M`: `b = μ r_M` (the
//! barycentre), `x̂ = r_M/ℓ`, `ẑ = h/‖h‖` with `h = r_M × v_M`,
//! `ŷ = ẑ × x̂`, `C = [x̂ ŷ ẑ]`; the frame turns at
//! `ω = (ℓ (a_M·ẑ)/‖h‖, 0, ‖h‖/ℓ²)` in its own axes (`dx̂/dt = ω × x̂`,
//! `dẑ/dt = −(r_M × a_M)·ŷ/‖h‖ ŷ`). Then
//!
//! `ρ = Cᵀ(r − b)/ℓ`, `ρ' = T* [Cᵀ(v − ḃ)/ℓ − ω × ρ − (ℓ̇/ℓ) ρ]`,
//!
//! and back `r = b + ℓ C ρ`, `v = ḃ + C (ℓ̇ ρ + ℓ (ρ'/T* + ω × ρ))`.
//! `a_M` enters only ω's x component (the turning of the Moon's orbital
//! plane); it is taken from the two-body pull of the Earth and, when the
//! ephemeris has it, the Sun's tide on the Moon. The planets' tides left
//! out (up to 10⁻⁴ of the Sun's) turn the frame about x differently by
//! that fraction of ω_x: against DE440, a point at rest half an Earth–Moon
//! distance from the barycentre moves 4·10⁻⁸ km/s off the frame rebuilt
//! each minute.

use crate::physics::earth_moon::{LunarBody, LunarEphemeris, LunarError, MU_EARTH_KM3_S2, MU_MOON_KM3_S2, MU_SUN_KM3_S2};
use crate::physics::vec3::{cross, dot, norm};
use guidance_core::Epoch;

/// The CR3BP's mass parameter of the Earth–Moon system, `μ_M/(μ_E + μ_M)`
/// (0.01215058426994, docs/scenarios/lumio.md).
pub const MU: f64 = MU_MOON_KM3_S2 / (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2);

/// The reference Earth–Moon distance ℓ* that sets the time unit, km.
pub const REFERENCE_DISTANCE_KM: f64 = 384_400.0;

/// The time unit `T* = √(ℓ*³/(μ_E + μ_M))`, s (4.343 days).
pub fn time_unit_s() -> f64 {
    (REFERENCE_DISTANCE_KM.powi(3) / (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2)).sqrt()
}

/// The frame at one epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct SynodicFrame {
    /// The barycentre's geocentric state, km and km/s.
    b: [f64; 6],
    /// ℓ, km, and ℓ̇, km/s.
    l: f64,
    l_dot: f64,
    /// `C` by columns: x̂, ŷ, ẑ.
    axes: [[f64; 3]; 3],
    /// ω in the frame's axes, rad/s.
    omega: [f64; 3],
    /// T*, s.
    t_unit: f64,
}

impl SynodicFrame {
    /// The frame at `epoch` from `ephemeris`; the Sun's tide on the Moon
    /// enters `a_M` when `with_sun`.
    pub fn at(ephemeris: &dyn LunarEphemeris, epoch: Epoch, with_sun: bool) -> Result<SynodicFrame, LunarError> {
        let m = ephemeris.state(LunarBody::Moon, epoch)?;
        let r = [m[0], m[1], m[2]];
        let l = norm(&r);
        let k = (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2) / (l * l * l);
        let mut acc = [-k * r[0], -k * r[1], -k * r[2]];
        if with_sun {
            let s = ephemeris.state(LunarBody::Sun, epoch)?;
            let rs = [s[0], s[1], s[2]];
            let d = [r[0] - rs[0], r[1] - rs[1], r[2] - rs[2]];
            let (d3, s3) = (norm(&d).powi(3), norm(&rs).powi(3));
            for i in 0..3 {
                acc[i] -= MU_SUN_KM3_S2 * (d[i] / d3 + rs[i] / s3);
            }
        }
        Ok(SynodicFrame::from_moon(&m, &acc))
    }

    /// The frame from the Moon's geocentric state and acceleration.
    pub fn from_moon(moon: &[f64; 6], acc: &[f64; 3]) -> SynodicFrame {
        let (r, v) = ([moon[0], moon[1], moon[2]], [moon[3], moon[4], moon[5]]);
        let l = norm(&r);
        let h = cross(&r, &v);
        let hn = norm(&h);
        let x = [r[0] / l, r[1] / l, r[2] / l];
        let z = [h[0] / hn, h[1] / hn, h[2] / hn];
        let y = cross(&z, &x);
        let b = core::array::from_fn(|i| MU * moon[i]);
        SynodicFrame {
            b,
            l,
            l_dot: dot(&r, &v) / l,
            axes: [x, y, z],
            omega: [l * dot(acc, &z) / hn, 0.0, hn / (l * l)],
            t_unit: time_unit_s(),
        }
    }

    /// The instantaneous Earth–Moon distance ℓ, km.
    pub fn distance_km(&self) -> f64 {
        self.l
    }

    /// `Cᵀ u`: a vector of ICRF axes (a difference of positions, km) in
    /// the frame's axes: x̂ from the Earth to the Moon, ẑ along the Moon's
    /// orbital angular momentum.
    pub fn rotate_in(&self, u: &[f64; 3]) -> [f64; 3] {
        core::array::from_fn(|k| dot(&self.axes[k], u))
    }

    /// `C u`: a vector in the frame's axes back in ICRF axes.
    fn rotate_out(&self, u: &[f64; 3]) -> [f64; 3] {
        let c = &self.axes;
        core::array::from_fn(|i| c[0][i] * u[0] + c[1][i] * u[1] + c[2][i] * u[2])
    }

    /// A geocentric inertial state (km, km/s) as `[ρ; ρ']`, non-dimensional.
    pub fn to_synodic(&self, x: &[f64; 6]) -> [f64; 6] {
        let dr = [x[0] - self.b[0], x[1] - self.b[1], x[2] - self.b[2]];
        let dv = [x[3] - self.b[3], x[4] - self.b[4], x[5] - self.b[5]];
        let p = self.rotate_in(&dr).map(|c| c / self.l);
        let w = cross(&self.omega, &p);
        let u = self.rotate_in(&dv);
        let k = self.l_dot / self.l;
        core::array::from_fn(|i| if i < 3 { p[i] } else { self.t_unit * (u[i - 3] / self.l - w[i - 3] - k * p[i - 3]) })
    }

    /// `[ρ; ρ']` back as a geocentric inertial state.
    pub fn to_inertial(&self, s: &[f64; 6]) -> [f64; 6] {
        let p = [s[0], s[1], s[2]];
        let w = cross(&self.omega, &p);
        let r = self.rotate_out(&p);
        let vel: [f64; 3] = core::array::from_fn(|k| self.l_dot * p[k] + self.l * (s[3 + k] / self.t_unit + w[k]));
        let v = self.rotate_out(&vel);
        core::array::from_fn(|i| if i < 3 { self.b[i] + self.l * r[i] } else { self.b[i] + v[i - 3] })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::earth_moon::CircularMoon;

    #[test]
    fn the_mass_parameter_is_the_scenarios() {
        assert!((MU - 0.012_150_584_269_94).abs() < 1e-14, "{MU}");
    }

    #[test]
    fn states_round_trip_and_the_primaries_sit_still_on_the_x_axis() {
        // An inclined, eccentric Moon so that every term of ω and ℓ̇ works.
        let moon = [3.6e5, 1.2e5, 3.0e4, -0.3, 0.95, 0.08];
        let r = norm(&[moon[0], moon[1], moon[2]]);
        let k = (MU_EARTH_KM3_S2 + MU_MOON_KM3_S2) / r.powi(3);
        let acc = [-k * moon[0] + 1e-8, -k * moon[1], -k * moon[2] + 3e-9];
        let f = SynodicFrame::from_moon(&moon, &acc);
        let x = [4.1e5, -2.0e4, 7.0e4, 0.1, 1.05, -0.2];
        let back = f.to_inertial(&f.to_synodic(&x));
        for i in 0..6 {
            assert!((back[i] - x[i]).abs() <= 4.0 * f64::EPSILON * x[i].abs().max(1.0) * 10.0, "{i}: {} vs {}", back[i], x[i]);
        }
        let m = f.to_synodic(&moon);
        let e = f.to_synodic(&[0.0; 6]);
        let expect_m = [1.0 - MU, 0.0, 0.0, 0.0, 0.0, 0.0];
        let expect_e = [-MU, 0.0, 0.0, 0.0, 0.0, 0.0];
        for i in 0..6 {
            assert!((m[i] - expect_m[i]).abs() < 1e-14 && (e[i] - expect_e[i]).abs() < 1e-14, "{m:?} {e:?}");
        }
    }

    #[test]
    fn on_the_circular_moon_the_frame_turns_at_the_mean_motion() {
        let moon = CircularMoon { distance_km: REFERENCE_DISTANCE_KM, phase_rad: 0.7 };
        let f = SynodicFrame::at(&moon, Epoch(1e6), false).unwrap();
        // A point at rest in the frame at L-something moves on the circle
        // of the Moon's rate: its inertial speed is n·r.
        let p = [1.15, 0.0, 0.0, 0.0, 0.0, 0.0];
        let x = f.to_inertial(&p);
        let rb = [x[0] - f.b[0], x[1] - f.b[1], x[2] - f.b[2]];
        let vb = [x[3] - f.b[3], x[4] - f.b[4], x[5] - f.b[5]];
        let n = moon.rate_rad_s();
        assert!((norm(&vb) - n * norm(&rb)).abs() < 1e-15 * norm(&vb).max(1.0) * 10.0);
        assert!((n * f.t_unit - 1.0).abs() < 1e-15);
    }
}
