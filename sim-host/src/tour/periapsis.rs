//! A flyby's periapsis in the body frame of its moon, and the periapsis
//! of a hyperbola through it (the shooting's unknowns).
//!
//! Body frame of a moon (synchronous rotation): `x̂` towards Jupiter,
//! `ẑ` along the orbit normal (its spin axis), `ŷ = ẑ × x̂`; latitude from
//! its equator, longitude from the sub-Jovian meridian, east positive.

use super::spec::FlybySpec;
use crate::physics::body::Body;
use crate::physics::ephemeris::{Ephemeris, EphemerisError};
use crate::physics::vec3::{cross, dot, unit, V3};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// A flyby periapsis in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Periapsis {
    /// C/A epoch.
    pub epoch: Epoch,
    /// Latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// Azimuth of the velocity from north towards east, rad.
    pub azimuth: f64,
    /// Speed relative to the body, km/s.
    pub speed: f64,
}

/// The moon frame `[x̂, ŷ, ẑ]` (rows) at `t`.
pub(super) fn body_frame(eph: &dyn Ephemeris, body: Body, t: f64) -> Result<[V3; 3], EphemerisError> {
    let s = eph.state(body, Epoch(t))?;
    let (r, v) = ([s[0], s[1], s[2]], [s[3], s[4], s[5]]);
    let z = unit(&cross(&r, &v));
    let x = unit(&[-r[0], -r[1], -r[2]]);
    Ok([x, cross(&z, &x), z])
}

impl Periapsis {
    /// Jupiter-centred state at the periapsis for altitude `alt` above `body`.
    pub fn state(&self, eph: &dyn Ephemeris, body: Body, alt: f64) -> Result<[f64; 6], EphemerisError> {
        let t = self.epoch.0;
        let b = eph.state(body, self.epoch)?;
        let f = body_frame(eph, body, t)?;
        let (cl, sl, co, so) = (self.lat.cos(), self.lat.sin(), self.lon.cos(), self.lon.sin());
        let local_r = [cl * co, cl * so, sl];
        let north = [-sl * co, -sl * so, cl];
        let east = [-so, co, 0.0];
        let local_v = [0, 1, 2].map(|k| self.azimuth.cos() * north[k] + self.azimuth.sin() * east[k]);
        let to_inertial = |l: &V3| [0, 1, 2].map(|k| f[0][k] * l[0] + f[1][k] * l[1] + f[2][k] * l[2]);
        let (ri, vi) = (to_inertial(&local_r), to_inertial(&local_v));
        let rp = body.radius_km() + alt;
        Ok(core::array::from_fn(|k| if k < 3 { b[k] + rp * ri[k] } else { b[k] + self.speed * vi[k - 3] }))
    }

    /// The periapsis with relative position direction `rhat` and velocity
    /// direction `vhat` (inertial unit vectors) and speed `speed`.
    pub(super) fn from_directions(
        eph: &dyn Ephemeris,
        body: Body,
        t: f64,
        rhat: &V3,
        vhat: &V3,
        speed: f64,
    ) -> Result<Periapsis, EphemerisError> {
        let f = body_frame(eph, body, t)?;
        let l = [dot(&f[0], rhat), dot(&f[1], rhat), dot(&f[2], rhat)];
        let lat = l[2].clamp(-1.0, 1.0).asin();
        let lon = l[1].atan2(l[0]);
        let lv = [dot(&f[0], vhat), dot(&f[1], vhat), dot(&f[2], vhat)];
        let north = [-lat.sin() * lon.cos(), -lat.sin() * lon.sin(), lat.cos()];
        let east = [-lon.sin(), lon.cos(), 0.0];
        let azimuth = dot(&lv, &east).atan2(dot(&lv, &north));
        Ok(Periapsis { epoch: Epoch(t), lat, lon, azimuth, speed })
    }
}

/// Periapsis of a hyperbola about `body` at `t` with asymptotic velocity
/// `vinf` (incoming when `incoming`, else outgoing), periapsis radius
/// `rp`, and the B-plane orientation chosen to put the periapsis as near
/// as it can reach to the flyby's latitude and longitude (a latitude
/// alone: that latitude; a longitude alone: that meridian; neither: the
/// body's orbit plane). The periapsis lies at `90° + δ/2` from the
/// incoming asymptote, `sin(δ/2) = 1/(1 + rp v∞²/μ)`.
pub(super) fn hyperbola_periapsis(
    eph: &dyn Ephemeris,
    body: Body,
    t: f64,
    vinf: &V3,
    incoming: bool,
    rp: f64,
    flyby: &FlybySpec,
) -> Result<Periapsis, EphemerisError> {
    let mu = body.mu_km3_s2();
    let vi2 = dot(vinf, vinf);
    let s = unit(vinf);
    let half = (1.0 / (1.0 + rp * vi2 / mu)).asin();
    let f = body_frame(eph, body, t)?;
    // Periapsis directions on the cone about ±s: r̂ = cos a ŝ + sin a (cos β ê₁ + sin β ê₂).
    let along = if incoming { -(half.sin()) } else { half.sin() };
    let a = along.acos();
    let e1 = unit(&cross(&s, &f[2]));
    let e2 = cross(&s, &e1);
    let target = flyby.latitude_deg.unwrap_or(0.0).to_radians().sin();
    let miss_of = |r: &V3| match flyby.longitude_deg.map(f64::to_radians) {
        None => (dot(r, &f[2]) - target).abs(),
        Some(lon) => {
            let lat = flyby.latitude_deg.map_or_else(|| dot(r, &f[2]).clamp(-1.0, 1.0).asin(), f64::to_radians);
            let want = [0, 1, 2].map(|k| lat.cos() * (lon.cos() * f[0][k] + lon.sin() * f[1][k]) + lat.sin() * f[2][k]);
            1.0 - dot(r, &want)
        }
    };
    // Pick β by scanning for the direction closest to the target.
    let mut best = (f64::INFINITY, [0.0; 3]);
    for i in 0..3600 {
        let beta = i as f64 * std::f64::consts::TAU / 3600.0;
        let r = [0, 1, 2].map(|k| a.cos() * s[k] + a.sin() * (beta.cos() * e1[k] + beta.sin() * e2[k]));
        let miss = miss_of(&r);
        if miss < best.0 {
            best = (miss, r);
        }
    }
    let rhat = best.1;
    // Velocity at periapsis: in the plane of ŝ and r̂, perpendicular to r̂,
    // along the motion.
    let vhat = unit(&add(&s, &rhat, -dot(&s, &rhat)));
    let vp = (vi2 + 2.0 * mu / rp).sqrt();
    Periapsis::from_directions(eph, body, t, &rhat, &vhat, vp)
}

/// `a + s b`.
pub(super) fn add(a: &V3, b: &V3, s: f64) -> V3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}
