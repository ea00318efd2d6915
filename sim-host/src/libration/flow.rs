//! The flow of the Earth–Moon force model between two epochs, with or
//! without its STM: what the ephemeris-model corrections (the quasi-halo,
//! the manifold, the transfers) ask of the integrator.

use crate::physics::dop853::{integrate, Control, DenseStep, IntegrationError, Tolerances};
use crate::physics::dynamics::{stm_of, with_identity};
use crate::physics::earth_moon::{EarthMoonDynamics, LunarError, R_EARTH_KM, R_MOON_KM};
use crate::physics::ephemeris::DAY_S;
use crate::physics::time::iso_tdb;
use guidance_core::{Epoch, Stm};

/// The integrator's settings for the Earth–Moon design: 10⁻¹² relative,
/// 10⁻⁹ km absolute, steps of at most a day.
pub const TOLERANCES: Tolerances = Tolerances { rtol: 1e-12, atol: 1e-9, error_components: 6, h_max: DAY_S, max_steps: 200_000 };

/// Why a flow stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlowError {
    /// The integrator stopped (a non-finite state, an epoch outside the
    /// ephemeris).
    #[error("integration: {0}")]
    Integration(#[from] IntegrationError<LunarError>),
    /// The trajectory went inside the Earth or the Moon.
    #[error("the trajectory hits the {body} at {epoch}")]
    Impact {
        /// Which.
        body: &'static str,
        /// When, ISO TDB.
        epoch: String,
    },
}

/// Refuse a step that ends inside a primary.
fn impact(dynamics: &EarthMoonDynamics, t: f64, r: &[f64; 3]) -> Option<FlowError> {
    let re = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if re < R_EARTH_KM {
        return Some(FlowError::Impact { body: "Earth", epoch: iso_tdb(Epoch(t)) });
    }
    let m = dynamics.ephemeris.state(crate::physics::earth_moon::LunarBody::Moon, Epoch(t)).ok()?;
    let d = ((r[0] - m[0]).powi(2) + (r[1] - m[1]).powi(2) + (r[2] - m[2]).powi(2)).sqrt();
    (d < R_MOON_KM).then(|| FlowError::Impact { body: "Moon", epoch: iso_tdb(Epoch(t)) })
}

/// The state at `t1` from `x0` at `t0` (either direction), and every
/// accepted step's dense output passed to `observe` on the way.
pub fn flow_observed(
    dynamics: &EarthMoonDynamics,
    t0: Epoch,
    x0: &[f64; 6],
    t1: Epoch,
    mut observe: impl FnMut(&DenseStep<6>) -> Control,
) -> Result<[f64; 6], FlowError> {
    let mut hit = None;
    let (_, x1, _) = integrate(dynamics, t0.0, x0, t1.0, &TOLERANCES, |d| {
        let x = d.state_at(d.t_end());
        if let Some(e) = impact(dynamics, d.t_end(), &[x[0], x[1], x[2]]) {
            hit = Some(e);
            return Control::Stop;
        }
        observe(d)
    })?;
    hit.map_or(Ok(x1), Err)
}

/// The state at `t1` from `x0` at `t0`.
pub fn flow(dynamics: &EarthMoonDynamics, t0: Epoch, x0: &[f64; 6], t1: Epoch) -> Result<[f64; 6], FlowError> {
    flow_observed(dynamics, t0, x0, t1, |_| Control::Continue)
}

/// The state at `t1` and the STM `Φ(t1, t0)`.
pub fn flow_stm(dynamics: &EarthMoonDynamics, t0: Epoch, x0: &[f64; 6], t1: Epoch) -> Result<([f64; 6], Stm), FlowError> {
    let mut hit = None;
    let (_, y, _) = integrate(dynamics, t0.0, &with_identity(x0), t1.0, &TOLERANCES, |d| {
        let x = d.state_at(d.t_end());
        hit = impact(dynamics, d.t_end(), &[x[0], x[1], x[2]]);
        if hit.is_some() {
            Control::Stop
        } else {
            Control::Continue
        }
    })?;
    if let Some(e) = hit {
        return Err(e);
    }
    Ok((core::array::from_fn(|i| y[i]), stm_of(&y)))
}
