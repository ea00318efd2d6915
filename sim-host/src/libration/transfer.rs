//! Transfers from the low lunar orbit onto the quasi-halo: first guesses
//! patched by periselene distance, then optimised (docs/METHODS.md §9.5).
//!
//! **Patching.** At every backward periselene of a manifold leg, the
//! LLO's periselene (ν = 0) is placed at each orientation of a grid in
//! (i, Ω, ω); the guess is the orientation nearest the leg's periselene,
//! and its distance is the patching error.
//!
//! **Optimisation.** Minimise `J = ½‖Δv_SMIM‖² + ½‖Δv_HIM‖²` over the
//! departure and arrival epochs, the LLO angles (i, Ω, ω, ν) and
//! `Δv_HIM`, with position continuity at departure. The arrival is on the
//! quasi-halo, `x(t_a) = (r_h, v_h − Δv_HIM)`, flown back to `t_d`; there
//! `r(t_d) = r_M + r_LLO` and `Δv_SMIM = v(t_d) − v_M − v_LLO`. The three
//! continuity equations fix `Δv_HIM` given the rest (Newton's method on
//! `∂r(t_d)/∂Δv_HIM = −Φ_rv(t_d, t_a)`), leaving a bounded problem in the
//! six others, solved by SLSQP (Kraft 1988, the project's optimiser) with
//! central-difference gradients.

use crate::libration::flow::{flow_stm_with, FlowError, Impulse};
use crate::libration::llo::{LloAngles, LloShape};
use crate::libration::manifold::{ManifoldLeg, Periselene};
use crate::libration::quasi_halo::{QuasiHalo, QuasiHaloError};
use crate::physics::earth_moon::{EarthMoonDynamics, LunarBody, LunarError};
use crate::physics::ephemeris::DAY_S;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// The orientation grid of the patching, degrees: `[from, to, step]`
/// each, `to` included only where it is not the same angle as `from`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchGrid {
    /// Inclination.
    pub i_deg: [f64; 3],
    /// Node.
    pub raan_deg: [f64; 3],
    /// Argument of periselene.
    pub argp_deg: [f64; 3],
}

impl PatchGrid {
    /// The values of one axis, rad.
    fn axis(a: [f64; 3]) -> Vec<f64> {
        let [from, to, step] = a;
        let n = ((to - from) / step + 1e-9).floor() as usize;
        let wraps = (to - from - 360.0).abs() < 1e-9;
        (0..=n).filter(|&k| !(wraps && k == n)).map(|k| (from + k as f64 * step).to_radians()).collect()
    }

    /// Every orientation `(i, Ω, ω)`, rad.
    pub fn orientations(&self) -> Vec<[f64; 3]> {
        let (is, os, ws) = (Self::axis(self.i_deg), Self::axis(self.raan_deg), Self::axis(self.argp_deg));
        let mut out = Vec::with_capacity(is.len() * os.len() * ws.len());
        for &i in &is {
            for &o in &os {
                for &w in &ws {
                    out.push([i, o, w]);
                }
            }
        }
        out
    }
}

/// A first guess: a leg's periselene and the LLO orientation nearest it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Guess {
    /// The leg's index among those flown.
    pub leg: usize,
    /// The leg's arrival on the quasi-halo.
    pub arrival: Epoch,
    /// The periselene patched.
    pub periselene: Periselene,
    /// The LLO there (ν = 0).
    pub angles: LloAngles,
    /// `Δv_HIM` of the leg: the halo's velocity less the leg's, km/s.
    pub dv_him_kms: [f64; 3],
    /// Distance between the two periselenes, km.
    pub distance_km: f64,
}

/// The best guess of each leg over its periselenes and the grid.
pub fn patch(shape: &LloShape, grid: &PatchGrid, legs: &[ManifoldLeg]) -> Vec<Guess> {
    let orientations = grid.orientations();
    let mut out = Vec::new();
    for (k, leg) in legs.iter().enumerate() {
        let mut best: Option<Guess> = None;
        for p in &leg.periselenes {
            for o in &orientations {
                let angles = LloAngles { i: o[0], raan: o[1], argp: o[2], nu: 0.0 };
                let x = shape.state(&angles);
                let d = (0..3).map(|c| (x[c] - p.state[c]).powi(2)).sum::<f64>().sqrt();
                if best.is_none_or(|b| d < b.distance_km) {
                    let dv_him_kms = [-leg.displacement[3], -leg.displacement[4], -leg.displacement[5]];
                    best = Some(Guess { leg: k, arrival: leg.arrival, periselene: *p, angles, dv_him_kms, distance_km: d });
                }
            }
        }
        out.extend(best);
    }
    out
}

/// An optimised transfer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transfer {
    /// The guess it started from.
    pub guess: Guess,
    /// SMIM epoch.
    pub departure: Epoch,
    /// HIM epoch.
    pub arrival: Epoch,
    /// The LLO angles at departure.
    pub angles: LloAngles,
    /// SMIM, km/s, ICRF.
    pub dv_smim_kms: [f64; 3],
    /// HIM, km/s.
    pub dv_him_kms: [f64; 3],
    /// The transfer's state just after the SMIM, geocentric.
    pub departure_state: [f64; 6],
    /// Position continuity left at departure, km.
    pub continuity_km: f64,
    /// Cost function evaluations.
    pub evaluations: usize,
    /// How SLSQP ended.
    pub status: String,
    /// The nominal TCM impulses between the SMIM and the HIM (the
    /// integrated approach's, [`shaped`]); none for a transfer designed by
    /// [`optimise`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub impulses: Vec<Impulse>,
}

impl Transfer {
    /// Time of flight, days.
    pub fn time_of_flight_d(&self) -> f64 {
        (self.arrival.0 - self.departure.0) / DAY_S
    }

    /// `‖Δv_SMIM‖`, m/s.
    pub fn smim_m_s(&self) -> f64 {
        1e3 * norm3(&self.dv_smim_kms)
    }

    /// `‖Δv_HIM‖`, m/s.
    pub fn him_m_s(&self) -> f64 {
        1e3 * norm3(&self.dv_him_kms)
    }

    /// `‖Δv_SMIM‖ + ‖Δv_HIM‖`, m/s.
    pub fn total_dv_m_s(&self) -> f64 {
        self.smim_m_s() + self.him_m_s()
    }

    /// `‖Δv‖` of each nominal impulse, m/s.
    pub fn impulses_m_s(&self) -> Vec<f64> {
        self.impulses.iter().map(|i| 1e3 * norm3(&i.dv_kms)).collect()
    }

    /// The nominal impulse at `epoch`, km/s (zero where there is none).
    pub fn impulse_at(&self, epoch: Epoch) -> [f64; 3] {
        self.impulses.iter().filter(|i| i.epoch == epoch).fold([0.0; 3], |a, i| core::array::from_fn(|k| a[k] + i.dv_kms[k]))
    }

    /// The deterministic cost `Δv_D = ‖Δv_SMIM‖ + Σ‖Δv_impulse‖ + ‖Δv_HIM‖`, m/s.
    pub fn deterministic_dv_m_s(&self) -> f64 {
        self.total_dv_m_s() + self.impulses_m_s().iter().sum::<f64>()
    }
}

fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Why a transfer could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    /// The quasi-halo does not hold the arrival.
    #[error("quasi-halo: {0}")]
    Halo(#[from] QuasiHaloError),
    /// The flow stopped.
    #[error("flow: {0}")]
    Flow(#[from] FlowError),
    /// The ephemeris refused.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] LunarError),
    /// Continuity at departure could not be met.
    #[error("position continuity at departure not met: {0:.3e} km left")]
    Continuity(f64),
}

/// The backward flight from the arrival meeting a position at `t_d`.
struct Meeting {
    /// `Δv_HIM`, km/s.
    dv_him: [f64; 3],
    /// The state at `t_d`, geocentric.
    state: [f64; 6],
    /// `Φ(t_d, t_a)` of the flight.
    stm: guidance_core::Stm,
    /// The flight's state at `t_a` (after the halo's velocity less `Δv_HIM`).
    arrival_state: [f64; 6],
    /// The quasi-halo's state at `t_a`.
    halo_state: [f64; 6],
    /// Distance left to the position, km.
    continuity_km: f64,
}

/// The unit of the epochs among the unknowns, s: an hour, so that a unit
/// of each moves the cost alike (a day of departure epoch is 25 km/s of
/// SMIM at the LLO, a radian of its angles 1.4 km/s).
const HOUR_S: f64 = 3_600.0;

/// Position continuity at departure wanted, km: a metre, above the
/// integrator's noise after a backward flight past the Moon (10⁻⁴ km).
const CONTINUITY_KM: f64 = 1e-4;

/// Continuity a shaped transfer accepts where Newton's method stalls
/// above [`CONTINUITY_KM`], km: 10 m, within the design's own re-flight
/// (its transfers re-flown arrive 1–43 m from where they were solved).
const SHAPED_KM: f64 = 1e-2;

/// Continuity an intermediate step of the continuation accepts, km: it
/// only starts the next step.
const STEP_KM: f64 = 1.0;

/// Meet `target` (geocentric, km) at `t_d` from the arrival at `t_a`,
/// through `impulses` on the way, by Newton's method on `Δv_HIM` from
/// `dv_him`, each step halved until the
/// miss falls (the backward flight past the Moon is far from linear), in
/// at most `iterations` steps to [`CONTINUITY_KM`]; where a step no longer
/// lowers the miss, a miss below `accept_km` is met.
fn meet(
    dynamics: &EarthMoonDynamics,
    halo: &QuasiHalo,
    t_d: Epoch,
    t_a: Epoch,
    target: &[f64; 3],
    (dv_him, impulses): ([f64; 3], &[Impulse]),
    (iterations, accept_km): (usize, f64),
) -> Result<Meeting, TransferError> {
    let h = halo.state_at(dynamics, t_a)?;
    let fly = |dv: &[f64; 3]| -> Result<Meeting, TransferError> {
        let x_a = [h[0], h[1], h[2], h[3] - dv[0], h[4] - dv[1], h[5] - dv[2]];
        let (x_d, stm) = flow_stm_with(dynamics, t_a, &x_a, t_d, impulses)?;
        let continuity_km = norm3(&core::array::from_fn(|k| x_d[k] - target[k]));
        Ok(Meeting { dv_him: *dv, state: x_d, stm, arrival_state: x_a, halo_state: h, continuity_km })
    };
    let mut m = fly(&dv_him)?;
    for _ in 0..iterations {
        if m.continuity_km < CONTINUITY_KM {
            return Ok(m);
        }
        // r_d(Δv + δ) ≈ r_d − Φ_rv δ: δ = Φ_rv⁻¹ (r_d − target).
        let e = nalgebra::Vector3::new(m.state[0] - target[0], m.state[1] - target[1], m.state[2] - target[2]);
        let phi_rv = nalgebra::Matrix3::from_fn(|i, j| m.stm.0[i][3 + j]);
        let step = phi_rv.lu().solve(&e).ok_or(TransferError::Continuity(m.continuity_km))?;
        let mut scale = 1.0;
        let mut better = None;
        for _ in 0..12 {
            let trial: [f64; 3] = core::array::from_fn(|k| m.dv_him[k] + scale * step[k]);
            if let Ok(f) = fly(&trial) {
                if f.continuity_km < m.continuity_km {
                    better = Some(f);
                    break;
                }
            }
            scale *= 0.5;
        }
        match better {
            Some(f) => m = f,
            None if m.continuity_km < accept_km => return Ok(m),
            None => break,
        }
    }
    Err(TransferError::Continuity(m.continuity_km))
}

/// The Moon's state at `t` and its time derivative (velocity, and the
/// acceleration by central differences of the ephemeris over ±60 s,
/// exact to 10⁻¹² of it for a series as smooth as DE440's).
fn moon_and_rate(dynamics: &EarthMoonDynamics, t: Epoch) -> Result<([f64; 6], [f64; 6]), TransferError> {
    let m = dynamics.ephemeris.state(LunarBody::Moon, t)?;
    let (up, dn) =
        (dynamics.ephemeris.state(LunarBody::Moon, Epoch(t.0 + 60.0))?, dynamics.ephemeris.state(LunarBody::Moon, Epoch(t.0 - 60.0))?);
    Ok((m, core::array::from_fn(|i| if i < 3 { m[3 + i] } else { (up[i] - dn[i]) / 120.0 })))
}

/// `ẋ = f(t, x)` of the force model.
fn rate(dynamics: &EarthMoonDynamics, t: Epoch, x: &[f64; 6]) -> Result<[f64; 6], TransferError> {
    let a = dynamics.acceleration(t.0, &[x[0], x[1], x[2]], None)?;
    Ok([x[3], x[4], x[5], a[0], a[1], a[2]])
}

/// The cost of a meeting with the LLO at `angles` and its reduced
/// gradient over `z = (t_d, t_a` in hours`, i, Ω, ω, ν)`, `Δv_HIM` being
/// fixed by continuity (the implicit function theorem on `c = 0`):
/// `dΔv_H/dz = −C_h⁻¹ C_z`, `C_h = −Φ_rv`, then
/// `dJ/dz = Δv_Sᵀ (S_z − Φ_vv dΔv_H/dz) + Δv_Hᵀ dΔv_H/dz`, with
/// `∂x_d/∂t_d = f(x_d)`, `∂x_d/∂t_a = Φ (f(x_h) − f(x_a))` and the
/// target's `(v_M, a_M)` in time and the LLO state's derivatives in the
/// angles (central differences of the closed form, 10⁻⁷ rad).
fn cost_and_gradient(
    dynamics: &EarthMoonDynamics,
    shape: &LloShape,
    m: &Meeting,
    t_d: Epoch,
    t_a: Epoch,
    angles: &LloAngles,
) -> Result<(f64, [f64; 6], [f64; 3]), TransferError> {
    let (moon, moon_rate) = moon_and_rate(dynamics, t_d)?;
    let llo = shape.state(angles);
    let dv_s: [f64; 3] = core::array::from_fn(|k| m.state[3 + k] - moon[3 + k] - llo[3 + k]);
    let dv_h = m.dv_him;
    let j = 0.5 * (dv_s.iter().map(|c| c * c).sum::<f64>() + dv_h.iter().map(|c| c * c).sum::<f64>());
    // ∂(x_d − x_target)/∂z, 6 × 6 (rows: position then velocity).
    let mut dz = [[0.0; 6]; 6];
    let fd = rate(dynamics, t_d, &m.state)?;
    let (fh, fa) = (rate(dynamics, t_a, &m.halo_state)?, rate(dynamics, t_a, &m.arrival_state)?);
    let diff: [f64; 6] = core::array::from_fn(|k| fh[k] - fa[k]);
    for i in 0..6 {
        dz[i][0] = (fd[i] - moon_rate[i]) * HOUR_S;
        dz[i][1] = (0..6).map(|k| m.stm.0[i][k] * diff[k]).sum::<f64>() * HOUR_S;
    }
    let a = angles.to_array();
    for c in 0..4 {
        let h = 1e-7;
        let (mut up, mut dn) = (a, a);
        up[c] += h;
        dn[c] -= h;
        let (xu, xd) = (shape.state(&LloAngles::from_array(up)), shape.state(&LloAngles::from_array(dn)));
        for i in 0..6 {
            dz[i][2 + c] = -(xu[i] - xd[i]) / (2.0 * h);
        }
    }
    let c_h = nalgebra::Matrix3::from_fn(|i, k| -m.stm.0[i][3 + k]);
    let c_z = nalgebra::Matrix3x6::from_fn(|i, k| dz[i][k]);
    let ddv = -(c_h.lu().solve(&c_z).ok_or(TransferError::Continuity(m.continuity_km))?);
    let s_h = nalgebra::Matrix3::from_fn(|i, k| -m.stm.0[3 + i][3 + k]);
    let s_z = nalgebra::Matrix3x6::from_fn(|i, k| dz[3 + i][k]);
    let ds = s_z + s_h * ddv;
    let vs = nalgebra::Vector3::from(dv_s);
    let vh = nalgebra::Vector3::from(dv_h);
    let g = ds.transpose() * vs + ddv.transpose() * vh;
    Ok((j, core::array::from_fn(|k| g[k]), dv_s))
}

/// The first guess's meeting: the target moved from the leg's own
/// periselene (which the leg meets exactly) to the LLO's in ten steps,
/// each solved from the last.
fn meet_guess(dynamics: &EarthMoonDynamics, halo: &QuasiHalo, shape: &LloShape, guess: &Guess) -> Result<Meeting, TransferError> {
    let t_d = guess.periselene.epoch;
    let moon = dynamics.ephemeris.state(LunarBody::Moon, t_d)?;
    let llo = shape.state(&guess.angles);
    let mut dv = guess.dv_him_kms;
    let mut last = None;
    for k in 1..=10 {
        let s = k as f64 / 10.0;
        let target: [f64; 3] = core::array::from_fn(|c| moon[c] + (1.0 - s) * guess.periselene.state[c] + s * llo[c]);
        let m = meet(dynamics, halo, t_d, guess.arrival, &target, (dv, &[]), (30, CONTINUITY_KM))?;
        dv = m.dv_him;
        last = Some(m);
    }
    last.ok_or(TransferError::Continuity(f64::INFINITY))
}

/// Optimise the transfer from `guess`; the epochs may move by
/// `epoch_bound_d` days either way. The departure's first guess is the
/// guess's periselene.
pub fn optimise(
    dynamics: &EarthMoonDynamics,
    halo: &QuasiHalo,
    shape: &LloShape,
    guess: &Guess,
    epoch_bound_d: f64,
    max_evaluations: usize,
) -> Result<Transfer, TransferError> {
    let (td0, ta0) = (guess.periselene.epoch, guess.arrival);
    let start = [0.0, 0.0, guess.angles.i, guess.angles.raan, guess.angles.argp, guess.angles.nu];
    let decode = |u: &[f64]| (Epoch(td0.0 + u[0] * HOUR_S), Epoch(ta0.0 + u[1] * HOUR_S), LloAngles::from_array([u[2], u[3], u[4], u[5]]));
    let first = meet_guess(dynamics, halo, shape, guess)?;
    let warm = RefCell::new(first.dv_him);
    let evaluations = RefCell::new(0usize);
    let evaluate = |u: &[f64]| -> Result<(f64, [f64; 6], Meeting, [f64; 3]), TransferError> {
        let (td, ta, angles) = decode(u);
        let moon = dynamics.ephemeris.state(LunarBody::Moon, td)?;
        let llo = shape.state(&angles);
        let target = core::array::from_fn(|c| moon[c] + llo[c]);
        let from = *warm.borrow();
        let m = meet(dynamics, halo, td, ta, &target, (from, &[]), (6, CONTINUITY_KM))?;
        let (j, g, dv_s) = cost_and_gradient(dynamics, shape, &m, td, ta, &angles)?;
        Ok((j, g, m, dv_s))
    };
    let f = |u: &[f64], grad: Option<&mut [f64]>, _: &mut ()| {
        *evaluations.borrow_mut() += 1;
        match evaluate(u) {
            Ok((j, g, m, _)) => {
                *warm.borrow_mut() = m.dv_him;
                if let Some(grad) = grad {
                    grad.copy_from_slice(&g);
                }
                j
            }
            Err(_) => {
                if let Some(grad) = grad {
                    grad.fill(0.0);
                }
                1.0
            }
        }
    };
    let pi = core::f64::consts::PI;
    let bounds = [
        (-24.0 * epoch_bound_d, 24.0 * epoch_bound_d),
        (-24.0 * epoch_bound_d, 24.0 * epoch_bound_d),
        (0.0, pi),
        (start[3] - 2.0 * pi, start[3] + 2.0 * pi),
        (start[4] - 2.0 * pi, start[4] + 2.0 * pi),
        (start[5] - pi, start[5] + pi),
    ];
    let cons: Vec<&dyn slsqp::Func<()>> = Vec::new();
    let tol = slsqp::StopTols { ftol_rel: 1e-9, xtol_abs: vec![1e-9; 6], ..Default::default() };
    let (status, u) = match slsqp::minimize(f, &start, &bounds, &cons, (), max_evaluations, Some(tol)) {
        Ok((s, u, _)) => (format!("SLSQP: {s:?}"), u),
        Err((s, u, _)) => (format!("SLSQP failed: {s:?}"), u),
    };
    let (departure, arrival, angles) = decode(&u);
    let (_, _, m, dv_s) = evaluate(&u)?;
    Ok(Transfer {
        guess: *guess,
        departure,
        arrival,
        angles,
        dv_smim_kms: dv_s,
        dv_him_kms: m.dv_him,
        departure_state: m.state,
        continuity_km: m.continuity_km,
        evaluations: evaluations.into_inner(),
        status,
        impulses: Vec::new(),
    })
}

/// `Δv_HIM` of the guess's first meeting of the LLO (by continuation
/// from the leg's own periselene), km/s.
pub fn meet_first_guess(
    dynamics: &EarthMoonDynamics,
    halo: &QuasiHalo,
    shape: &LloShape,
    guess: &Guess,
) -> Result<[f64; 3], TransferError> {
    meet_guess(dynamics, halo, shape, guess).map(|m| m.dv_him)
}

/// The reduced cost at `(t_d, t_a, angles)` and its gradient over
/// `z = (t_d, t_a` in hours`, i, Ω, ω, ν)`, with `Δv_SMIM`: the meeting
/// solved there from `dv_him` (what the optimisation evaluates).
pub fn reduced_cost(
    dynamics: &EarthMoonDynamics,
    halo: &QuasiHalo,
    shape: &LloShape,
    t_d: Epoch,
    t_a: Epoch,
    angles: &LloAngles,
    dv_him: [f64; 3],
) -> Result<(f64, [f64; 6], [f64; 3]), TransferError> {
    let moon = dynamics.ephemeris.state(LunarBody::Moon, t_d)?;
    let llo = shape.state(angles);
    let target = core::array::from_fn(|c| moon[c] + llo[c]);
    let m = meet(dynamics, halo, t_d, t_a, &target, (dv_him, &[]), (30, CONTINUITY_KM))?;
    let (j, g, _) = cost_and_gradient(dynamics, shape, &m, t_d, t_a, angles)?;
    Ok((j, g, m.dv_him))
}

/// The transfer leaving the LLO at `angles` at `t_d` for the quasi-halo
/// at `t_a` through the nominal `impulses` (the integrated approach's
/// point, docs/METHODS.md §9.8): `Δv_HIM` fixed by position continuity at
/// departure, `Δv_SMIM = v(t_d) − v_M − v_LLO`. The backward flight past
/// the Moon is far from linear (a minute of departure moves the LLO's
/// point by about 90 km along the transfer), so continuity is reached by
/// continuation from `from`, the transfer the point is moved from: the
/// epochs, angles and impulses moved from `from`'s to the point's in `K`
/// equal steps, each meeting solved by Newton's method from the last
/// (as [`optimise`] meets the LLO), `K` = 1, 4, 16 in turn until every
/// step meets it. The answer depends on the point and `from` alone.
pub fn shaped(
    dynamics: &EarthMoonDynamics,
    halo: &QuasiHalo,
    shape: &LloShape,
    from: &Transfer,
    (t_d, t_a): (Epoch, Epoch),
    angles: &LloAngles,
    impulses: &[Impulse],
) -> Result<Transfer, TransferError> {
    let (a0, a1) = (from.angles.to_array(), angles.to_array());
    // Step `s` of the way: its epochs and the LLO's geocentric state.
    let at = |s: f64| -> Result<(Epoch, Epoch, [f64; 6]), TransferError> {
        let td = Epoch(from.departure.0 + s * (t_d.0 - from.departure.0));
        let ta = Epoch(from.arrival.0 + s * (t_a.0 - from.arrival.0));
        let moon = dynamics.ephemeris.state(LunarBody::Moon, td)?;
        let llo = shape.state(&LloAngles::from_array(core::array::from_fn(|k| a0[k] + s * (a1[k] - a0[k]))));
        Ok((td, ta, core::array::from_fn(|c| moon[c] + llo[c])))
    };
    let mut last = TransferError::Continuity(f64::INFINITY);
    for steps in [1usize, 4, 16] {
        let mut dv = from.dv_him_kms;
        let mut met = None;
        for k in 1..=steps {
            let s = k as f64 / steps as f64;
            let (td, ta, target) = at(s)?;
            let on: Vec<Impulse> = impulses.iter().map(|i| Impulse { epoch: i.epoch, dv_kms: i.dv_kms.map(|c| s * c) }).collect();
            match meet(
                dynamics,
                halo,
                td,
                ta,
                &[target[0], target[1], target[2]],
                (dv, &on),
                (30, if k < steps { STEP_KM } else { SHAPED_KM }),
            ) {
                Ok(m) => {
                    dv = m.dv_him;
                    met = Some(m);
                }
                Err(e) => {
                    last = e;
                    met = None;
                    break;
                }
            }
        }
        if let Some(m) = met {
            let (_, _, llo) = at(1.0)?;
            return Ok(Transfer {
                guess: from.guess,
                departure: t_d,
                arrival: t_a,
                angles: *angles,
                dv_smim_kms: core::array::from_fn(|k| m.state[3 + k] - llo[3 + k]),
                dv_him_kms: m.dv_him,
                departure_state: m.state,
                continuity_km: m.continuity_km,
                evaluations: 0,
                status: format!("shaped: position continuity met by Newton's method on the HIM in {steps} continuation steps"),
                impulses: impulses.to_vec(),
            });
        }
    }
    Err(last)
}
