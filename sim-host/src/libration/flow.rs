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

/// A deterministic impulse of a nominal: `Δv` added to the velocity at
/// `epoch`, km/s (a nominal TCM of the integrated approach,
/// docs/METHODS.md §9.8).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Impulse {
    /// When.
    pub epoch: Epoch,
    /// `Δv`, km/s, ICRF.
    pub dv_kms: [f64; 3],
}

/// The impulses a flight from `t0` to `t1` crosses, in the order met: an
/// impulse at `e` is on the flight when `e ∈ [min(t0, t1), max(t0, t1))`,
/// so that a state at an impulse's epoch is the one before it (a chain
/// node at a TCM holds the pre-burn state, and a flight leaving it burns
/// first; a backward flight ending there takes the impulse off).
fn crossed(impulses: &[Impulse], t0: Epoch, t1: Epoch) -> Vec<Impulse> {
    let (lo, hi) = if t0.0 <= t1.0 { (t0.0, t1.0) } else { (t1.0, t0.0) };
    let mut on: Vec<Impulse> = impulses.iter().filter(|i| i.epoch.0 >= lo && i.epoch.0 < hi).copied().collect();
    on.sort_by(|a, b| if t0.0 <= t1.0 { a.epoch.0.total_cmp(&b.epoch.0) } else { b.epoch.0.total_cmp(&a.epoch.0) });
    on
}

/// The state at `t1` from `x0` at `t0` with `impulses` (either direction;
/// flown backward, an impulse is taken off the velocity) and
/// `Φ(t1, t0)`: the product of the legs' STMs, an impulse fixed in
/// advance being the identity on a deviation.
pub fn flow_stm_with(
    dynamics: &EarthMoonDynamics,
    t0: Epoch,
    x0: &[f64; 6],
    t1: Epoch,
    impulses: &[Impulse],
) -> Result<([f64; 6], Stm), FlowError> {
    let on = crossed(impulses, t0, t1);
    if on.is_empty() {
        return flow_stm(dynamics, t0, x0, t1);
    }
    let sign = if t0.0 <= t1.0 { 1.0 } else { -1.0 };
    let (mut t, mut x, mut phi) = (t0, *x0, nalgebra::Matrix6::<f64>::identity());
    for imp in on {
        if imp.epoch != t {
            let (y, m) = flow_stm(dynamics, t, &x, imp.epoch)?;
            (t, x, phi) = (imp.epoch, y, m.matrix() * phi);
        }
        for k in 0..3 {
            x[3 + k] += sign * imp.dv_kms[k];
        }
    }
    if t != t1 {
        let (y, m) = flow_stm(dynamics, t, &x, t1)?;
        (x, phi) = (y, m.matrix() * phi);
    }
    Ok((x, Stm::from_matrix(&phi)))
}

/// The state at `t1` from `x0` at `t0` with `impulses`, as
/// [`flow_stm_with`] without the STM.
pub fn flow_with(dynamics: &EarthMoonDynamics, t0: Epoch, x0: &[f64; 6], t1: Epoch, impulses: &[Impulse]) -> Result<[f64; 6], FlowError> {
    let on = crossed(impulses, t0, t1);
    if on.is_empty() {
        return flow(dynamics, t0, x0, t1);
    }
    let sign = if t0.0 <= t1.0 { 1.0 } else { -1.0 };
    let (mut t, mut x) = (t0, *x0);
    for imp in on {
        if imp.epoch != t {
            (t, x) = (imp.epoch, flow(dynamics, t, &x, imp.epoch)?);
        }
        for k in 0..3 {
            x[3 + k] += sign * imp.dv_kms[k];
        }
    }
    if t != t1 {
        x = flow(dynamics, t, &x, t1)?;
    }
    Ok(x)
}
