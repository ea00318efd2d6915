//! SPICE kernels as the ephemeris (feature `spice`), read by `anise`: the
//! user's SPK files (e.g. a Jovian satellite kernel with de440s), loaded
//! from paths they give; nothing is downloaded. States are geometric
//! (no aberration), Jupiter's centre (NAIF 599) as observer, J2000 axes
//! (ICRF at this level), at TDB epochs (SPICE ET).

use crate::physics::body::Body;
use crate::physics::ephemeris::{BodyState, Ephemeris, EphemerisError};
use anise::constants::orientations::J2000;
use anise::prelude::{Almanac, Frame};
use guidance_core::Epoch;

/// NAIF id of a body.
pub const fn naif_id(body: Body) -> i32 {
    match body {
        Body::Jupiter => 599,
        Body::Io => 501,
        Body::Europa => 502,
        Body::Ganymede => 503,
        Body::Callisto => 504,
        Body::Sun => 10,
        Body::Earth => 399,
    }
}

/// An ephemeris from SPK kernels.
pub struct SpiceEphemeris {
    almanac: Almanac,
}

/// A kernel that could not be loaded.
#[derive(Debug, thiserror::Error)]
#[error("SPICE kernel {path}: {reason}")]
pub struct KernelError {
    /// The file.
    pub path: String,
    /// What anise said.
    pub reason: String,
}

impl SpiceEphemeris {
    /// Load every kernel of `paths`.
    pub fn load(paths: &[&str]) -> Result<Self, KernelError> {
        let mut almanac = Almanac::default();
        for p in paths {
            almanac = almanac.load(p).map_err(|e| KernelError { path: (*p).to_string(), reason: e.to_string() })?;
        }
        Ok(SpiceEphemeris { almanac })
    }
}

impl Ephemeris for SpiceEphemeris {
    fn state(&self, body: Body, epoch: Epoch) -> Result<BodyState, EphemerisError> {
        if !epoch.0.is_finite() {
            return Err(EphemerisError::NonFiniteEpoch(epoch.0));
        }
        if body == Body::Jupiter {
            return Ok([0.0; 6]);
        }
        let t = hifitime::Epoch::from_tdb_seconds(epoch.0);
        let s = self
            .almanac
            .translate(Frame::new(naif_id(body), J2000), Frame::new(naif_id(Body::Jupiter), J2000), t, None)
            .map_err(|_| EphemerisError::UnknownBody(body))?;
        let (r, v) = (s.radius_km, s.velocity_km_s);
        Ok([r[0], r[1], r[2], v[0], v[1], v[2]])
    }
}
