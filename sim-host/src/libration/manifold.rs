//! The quasi-halo's stable manifold in the ephemeris model, flown backward
//! to its periselenes (docs/METHODS.md §9.4).
//!
//! At an arrival epoch `t_a` on the quasi-halo, the direction of least
//! stretching over the next `T` (the transfer's length) is the
//! eigenvector `ŝ` of the smallest eigenvalue of the Cauchy–Green tensor
//! `ΦᵀΦ`, `Φ = Φ(t_a + T, t_a)`, in the scaled variables (ℓ*, ℓ*/T*): a
//! displacement along it shrinks the most as the orbit goes on, so the
//! trajectory from `x(t_a) ± ε ŝ` flown backward leaves the orbit along
//! its stable manifold. The displacement is taken among velocity changes
//! only (`Φ` restricted to its velocity columns, `Φ_v`, and `ŝ` the
//! eigenvector of `Φ_vᵀΦ_v`'s smallest eigenvalue): the leg then arrives
//! *on* the orbit with an impulse `−ε ŝ`, the halo injection, which is
//! what the transfer's optimisation varies; the 6-D direction would leave
//! it tens of kilometres off the orbit, a miss the backward flight
//! amplifies past any correction. Its periselenes are the minima of the distance to
//! the Moon met on the way back: roots of `g = (r − r_M)·(v − v_M)` that
//! go from positive to negative as time runs backward, located by the
//! Illinois method on each step's interpolant.

use crate::libration::flow::{flow_observed, flow_stm, FlowError};
use crate::libration::quasi_halo::{QuasiHalo, QuasiHaloError};
use crate::physics::dop853::Control;
use crate::physics::earth_moon::{EarthMoonDynamics, LunarBody, LunarError};
use crate::physics::propagate::illinois;
use crate::physics::synodic::{time_unit_s, REFERENCE_DISTANCE_KM};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// A closest approach to the Moon on a backward leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Periselene {
    /// Its epoch.
    pub epoch: Epoch,
    /// The spacecraft's state relative to the Moon, ICRF axes, km, km/s.
    pub state: [f64; 6],
    /// Its distance from the Moon's centre, km.
    pub distance_km: f64,
}

/// One trajectory of the manifold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifoldLeg {
    /// The arrival epoch on the quasi-halo.
    pub arrival: Epoch,
    /// The quasi-halo's state there (geocentric inertial).
    pub halo_state: [f64; 6],
    /// The displacement `(0, ± ε ŝ)` added there, km and km/s.
    pub displacement: [f64; 6],
    /// The periselenes met flying backward, latest first.
    pub periselenes: Vec<Periselene>,
}

/// Why a leg could not be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ManifoldError {
    /// The arrival is not on the quasi-halo, or the halo beyond it is not.
    #[error("quasi-halo: {0}")]
    Halo(#[from] QuasiHaloError),
    /// The flow stopped.
    #[error("flow: {0}")]
    Flow(#[from] FlowError),
    /// The ephemeris refused while locating a periselene.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] LunarError),
    /// The Cauchy–Green tensor has no real smallest eigenvector.
    #[error("the Cauchy–Green tensor at {0} s TDB is not finite")]
    Degenerate(f64),
}

/// The unit vector of scaled variable `i`: ℓ* for positions, ℓ*/T* for
/// velocities.
fn scale(i: usize) -> f64 {
    if i < 3 {
        REFERENCE_DISTANCE_KM
    } else {
        REFERENCE_DISTANCE_KM / time_unit_s()
    }
}

/// `ŝ` at `x_a` (on the orbit at `t_a`) over `horizon_s` among velocity
/// changes: a unit vector, km/s per km/s.
pub fn stable_direction(dynamics: &EarthMoonDynamics, t_a: Epoch, x_a: &[f64; 6], horizon_s: f64) -> Result<[f64; 3], ManifoldError> {
    let (_, phi) = flow_stm(dynamics, t_a, x_a, Epoch(t_a.0 + horizon_s))?;
    let m = nalgebra::Matrix6x3::from_fn(|i, j| phi.0[i][3 + j] * scale(3 + j) / scale(i));
    let cg = m.transpose() * m;
    let eig = cg.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let v = eig.eigenvectors.column(k);
    if !v.iter().all(|c| c.is_finite()) {
        return Err(ManifoldError::Degenerate(t_a.0));
    }
    // A sign fixed by the vector, not by the solver: x component ≥ 0.
    let sign = if v[0] < 0.0 { -1.0 } else { 1.0 };
    Ok(core::array::from_fn(|i| sign * v[i]))
}

/// The leg from `x(t_a)` with its velocity changed by `sign ε ŝ`
/// (ε = `dv_km_s`), flown back over `span_s` with its periselenes.
pub fn leg(
    dynamics: &EarthMoonDynamics,
    halo: &QuasiHalo,
    t_a: Epoch,
    sign: f64,
    dv_km_s: f64,
    horizon_s: f64,
    span_s: f64,
) -> Result<ManifoldLeg, ManifoldError> {
    let x_a = halo.state_at(dynamics, t_a)?;
    halo.state_at(dynamics, Epoch(t_a.0 + horizon_s))?;
    let s = stable_direction(dynamics, t_a, &x_a, horizon_s)?;
    let displacement: [f64; 6] = core::array::from_fn(|i| if i < 3 { 0.0 } else { sign * dv_km_s * s[i - 3] });
    let start: [f64; 6] = core::array::from_fn(|i| x_a[i] + displacement[i]);
    let g = |t: f64, x: &[f64; 6]| -> Result<f64, LunarError> {
        let m = dynamics.ephemeris.state(LunarBody::Moon, Epoch(t))?;
        Ok((0..3).map(|k| (x[k] - m[k]) * (x[3 + k] - m[3 + k])).sum())
    };
    let mut periselenes = Vec::new();
    let mut g_prev = g(t_a.0, &start)?;
    let mut failure = None;
    flow_observed(dynamics, t_a, &start, Epoch(t_a.0 - span_s), |d| {
        let found = (|| -> Result<f64, LunarError> {
            let gb = g(d.t_end(), &d.state_at(d.t_end()))?;
            if g_prev > 0.0 && gb <= 0.0 {
                let tc = illinois(|t| g(t, &d.state_at(t)), d.t, g_prev, d.t_end(), gb, 1e-4)?;
                let x = d.state_at(tc);
                let m = dynamics.ephemeris.state(LunarBody::Moon, Epoch(tc))?;
                let rel: [f64; 6] = core::array::from_fn(|i| x[i] - m[i]);
                let distance_km = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
                periselenes.push(Periselene { epoch: Epoch(tc), state: rel, distance_km });
            }
            Ok(gb)
        })();
        match found {
            Ok(gb) => {
                g_prev = gb;
                Control::Continue
            }
            Err(e) => {
                failure = Some(e);
                Control::Stop
            }
        }
    })?;
    if let Some(e) = failure {
        return Err(e.into());
    }
    Ok(ManifoldLeg { arrival: t_a, halo_state: x_a, displacement, periselenes })
}
