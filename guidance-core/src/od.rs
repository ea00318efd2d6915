//! Linear orbit determination: a Kalman filter on the deviation from the
//! nominal trajectory, with sequential scalar updates (docs/METHODS.md §3).
//!
//! * Time update with the nominal STM and process noise:
//!   `δx̂⁻ = Φ δx̂⁺`, `P⁻ = Φ P⁺ Φᵀ + Q`.
//! * Scalar measurement update (no matrix inverse on board):
//!   `S = H P⁻ Hᵀ + R`, `K = P⁻ Hᵀ / S`, `δx̂⁺ = δx̂⁻ + K ν`,
//!   `P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ` (Joseph form, Bucy & Joseph
//!   1968), then symmetrised `P ← (P + Pᵀ)/2`.
//! * Gating: a measurement with normalised innovation squared `ν²/S` above
//!   the threshold is rejected and counted, not used.
//!
//! Measurement models ([`Observable`]) evaluate `h` and `H = ∂h/∂x` at the
//! current estimate `x* + δx̂⁻` with the observer's state given.

use crate::types::{Epoch, StateDev};
use nalgebra::{Matrix6, Vector6};
use serde::{Deserialize, Serialize};

/// The filter state: deviation estimate and its covariance at an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    /// Epoch of the estimate.
    pub epoch: Epoch,
    /// `δx̂`, km and km/s.
    pub dx: StateDev,
    /// `P`, row-major, km², km²/s, km²/s².
    pub p: [[f64; 6]; 6],
}

/// Why the filter refused an input (its state is then unchanged).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum OdError {
    /// A NaN or infinity in the STM, Q, the measurement or the observer.
    NonFiniteInput,
    /// The measurement variance is not positive.
    NonPositiveVariance,
    /// The innovation variance `S` is not finite and positive.
    BadInnovationVariance,
    /// The gating threshold is not finite and positive.
    BadGate,
    /// The measurement geometry is degenerate (observer at the spacecraft,
    /// line of sight along the pole).
    Degenerate,
}

/// What a measurement update did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum UpdateOutcome {
    /// Used; `nis = ν²/S`.
    Accepted {
        /// Normalised innovation squared.
        nis: f64,
    },
    /// Rejected by the gate; state unchanged.
    Rejected {
        /// Normalised innovation squared.
        nis: f64,
    },
}

/// An observer (ground station, or the target body for optical navigation)
/// state in the same frame as the spacecraft, km and km/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Observer {
    /// Position, km.
    pub r: [f64; 3],
    /// Velocity, km/s.
    pub v: [f64; 3],
}

/// A scalar observable and its model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Observable {
    /// `ρ = ‖r − r_obs‖`, km.
    Range,
    /// `ρ̇ = (r − r_obs)·(v − v_obs)/ρ`, km/s.
    RangeRate,
    /// Right ascension of `r_b − r` (the observer is the body), rad.
    RightAscension,
    /// Declination of `r_b − r`, rad.
    Declination,
}

impl Observable {
    /// `(h(x), ∂h/∂x)` at the absolute state `x = [r; v]`.
    ///
    /// Partials: `∂ρ/∂r = uᵀ`, `u = (r − r_obs)/ρ`; `∂ρ̇/∂r = (Δv − ρ̇ u)ᵀ/ρ`,
    /// `∂ρ̇/∂v = uᵀ`; with `d = r_b − r = (x, y, z)`, `s² = x² + y²`:
    /// `∂α/∂r = −(−y, x, 0)/s²`, `∂δ/∂r = −(−xz, −yz, s²)/(ρ² s)`.
    pub fn model(self, x: &StateDev, obs: &Observer) -> Result<(f64, [f64; 6]), OdError> {
        let [rx, ry, rz, vx, vy, vz] = *x;
        let d = [rx - obs.r[0], ry - obs.r[1], rz - obs.r[2]];
        let dv = [vx - obs.v[0], vy - obs.v[1], vz - obs.v[2]];
        let rho = libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if !(rho > 0.0 && rho.is_finite()) {
            return Err(OdError::Degenerate);
        }
        let u = [d[0] / rho, d[1] / rho, d[2] / rho];
        match self {
            Observable::Range => Ok((rho, [u[0], u[1], u[2], 0.0, 0.0, 0.0])),
            Observable::RangeRate => {
                let rr = u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2];
                let g = [0, 1, 2].map(|i| (dv.get(i).copied().unwrap_or(f64::NAN) - rr * u.get(i).copied().unwrap_or(f64::NAN)) / rho);
                Ok((rr, [g[0], g[1], g[2], u[0], u[1], u[2]]))
            }
            Observable::RightAscension | Observable::Declination => {
                // Line of sight from the spacecraft to the body: −d.
                let (px, py, pz) = (-d[0], -d[1], -d[2]);
                let s2 = px * px + py * py;
                let s = libm::sqrt(s2);
                if !(s > 0.0) {
                    return Err(OdError::Degenerate);
                }
                if self == Observable::RightAscension {
                    Ok((libm::atan2(py, px), [py / s2, -px / s2, 0.0, 0.0, 0.0, 0.0]))
                } else {
                    let k = rho * rho * s;
                    Ok((libm::asin(pz / rho), [px * pz / k, py * pz / k, -s2 / k, 0.0, 0.0, 0.0]))
                }
            }
        }
    }

    /// The innovation `z − h`, wrapped to (−π, π] for right ascension.
    pub fn innovation(self, z: f64, h: f64) -> f64 {
        let nu = z - h;
        if self == Observable::RightAscension {
            let two_pi = 2.0 * core::f64::consts::PI;
            let w = nu - two_pi * libm::floor(nu / two_pi + 0.5);
            if w <= -core::f64::consts::PI {
                w + two_pi
            } else {
                w
            }
        } else {
            nu
        }
    }
}

/// A scalar measurement with its 1σ noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Epoch of the measurement.
    pub epoch: Epoch,
    /// What is measured.
    pub kind: Observable,
    /// Measured value, km, km/s or rad.
    pub value: f64,
    /// 1σ noise in the same unit, > 0.
    pub sigma: f64,
    /// Observer state at the epoch.
    pub observer: Observer,
}

impl Measurement {
    /// `true` when every number is finite and σ > 0.
    pub fn check(&self) -> Result<(), OdError> {
        let finite = self.epoch.is_finite()
            && self.value.is_finite()
            && self.sigma.is_finite()
            && self.observer.r.iter().chain(&self.observer.v).all(|v| v.is_finite());
        if !finite {
            Err(OdError::NonFiniteInput)
        } else if !(self.sigma > 0.0) {
            Err(OdError::NonPositiveVariance)
        } else {
            Ok(())
        }
    }
}

/// White-acceleration process noise over `dt` seconds with power spectral
/// density `psd` (km²/s³): `Q = psd [[dt³/3 I, dt²/2 I], [dt²/2 I, dt I]]`.
pub fn process_noise(psd: f64, dt: f64) -> Matrix6<f64> {
    let dt = libm::fabs(dt);
    let (a, b, c) = (psd * dt * dt * dt / 3.0, psd * dt * dt / 2.0, psd * dt);
    Matrix6::from_fn(|i, j| match (i < 3, j < 3, i % 3 == j % 3) {
        (_, _, false) => 0.0,
        (true, true, true) => a,
        (false, false, true) => c,
        _ => b,
    })
}

impl NavState {
    /// A state with the given covariance diagonal (variances).
    pub fn with_variances(epoch: Epoch, dx: StateDev, var: [f64; 6]) -> NavState {
        let mut p = [[0.0; 6]; 6];
        for (i, (row, v)) in p.iter_mut().zip(var).enumerate() {
            if let Some(pii) = row.get_mut(i) {
                *pii = v;
            }
        }
        NavState { epoch, dx, p }
    }

    fn p_matrix(&self) -> Matrix6<f64> {
        Matrix6::from_fn(|i, j| self.p.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN))
    }

    fn set_p(&mut self, p: &Matrix6<f64>) {
        for (i, row) in self.p.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = 0.5 * (p.get((i, j)).copied().unwrap_or(f64::NAN) + p.get((j, i)).copied().unwrap_or(f64::NAN));
            }
        }
    }

    /// `P ← P + diag(var)`: widen the covariance by the variances `var`.
    pub fn widen(&mut self, var: &[f64; 6]) {
        for (i, (row, v)) in self.p.iter_mut().zip(var).enumerate() {
            if let Some(pii) = row.get_mut(i) {
                *pii += v;
            }
        }
    }

    /// `δx ← δx + j`, `P ← P + Q`: the jump and the added covariance of a
    /// re-centred leg ([`crate::reference`]).
    pub fn shift(&mut self, jump: &StateDev, q: &[[f64; 6]; 6]) {
        for (d, j) in self.dx.iter_mut().zip(jump) {
            *d += j;
        }
        for (row, qrow) in self.p.iter_mut().zip(q) {
            for (v, qv) in row.iter_mut().zip(qrow) {
                *v += qv;
            }
        }
    }

    /// 1σ of each component, `√Pᵢᵢ`.
    pub fn sigmas(&self) -> [f64; 6] {
        let mut s = [0.0; 6];
        for (i, (si, row)) in s.iter_mut().zip(&self.p).enumerate() {
            *si = libm::sqrt(row.get(i).copied().unwrap_or(f64::NAN));
        }
        s
    }

    /// `true` when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.epoch.is_finite() && self.dx.iter().chain(self.p.iter().flatten()).all(|v| v.is_finite())
    }

    /// Time update to `epoch` with `stm` = Φ(self.epoch, epoch) and `q`.
    pub fn propagate(&mut self, epoch: Epoch, stm: &Matrix6<f64>, q: &Matrix6<f64>) -> Result<(), OdError> {
        if !(epoch.is_finite() && stm.iter().chain(q.iter()).all(|v| v.is_finite())) {
            return Err(OdError::NonFiniteInput);
        }
        let dx = stm * Vector6::from_column_slice(&self.dx);
        let p = stm * self.p_matrix() * stm.transpose() + q;
        for (d, s) in self.dx.iter_mut().zip(dx.iter()) {
            *d = *s;
        }
        self.set_p(&p);
        self.epoch = epoch;
        Ok(())
    }

    /// Scalar update with measurement row `h` (∂h/∂x), innovation `nu`,
    /// variance `r_var` and gate `gate` on `ν²/S`.
    pub fn update(&mut self, h: &[f64; 6], nu: f64, r_var: f64, gate: f64) -> Result<UpdateOutcome, OdError> {
        if !(nu.is_finite() && r_var.is_finite() && h.iter().all(|v| v.is_finite())) {
            return Err(OdError::NonFiniteInput);
        }
        if !(r_var > 0.0) {
            return Err(OdError::NonPositiveVariance);
        }
        if !(gate.is_finite() && gate > 0.0) {
            return Err(OdError::BadGate);
        }
        let p = self.p_matrix();
        let hv = Vector6::from_column_slice(h);
        let ph = p * hv;
        let s = hv.dot(&ph) + r_var;
        if !(s.is_finite() && s > 0.0) {
            return Err(OdError::BadInnovationVariance);
        }
        let nis = nu * nu / s;
        if !(nis <= gate) {
            return Ok(UpdateOutcome::Rejected { nis });
        }
        let k = ph / s;
        let ikh = Matrix6::identity() - k * hv.transpose();
        let p_new = ikh * p * ikh.transpose() + k * k.transpose() * r_var;
        let dx = Vector6::from_column_slice(&self.dx) + k * nu;
        if !(p_new.iter().chain(dx.iter()).all(|v| v.is_finite())) {
            return Err(OdError::NonFiniteInput);
        }
        for (d, s) in self.dx.iter_mut().zip(dx.iter()) {
            *d = *s;
        }
        self.set_p(&p_new);
        Ok(UpdateOutcome::Accepted { nis })
    }

    /// Process one measurement against the nominal state `nominal` at its
    /// epoch: evaluate the model at `x* + δx̂`, then [`NavState::update`].
    pub fn measure(&mut self, nominal: &StateDev, m: &Measurement, gate: f64) -> Result<UpdateOutcome, OdError> {
        m.check()?;
        let mut x = *nominal;
        for (xi, di) in x.iter_mut().zip(&self.dx) {
            *xi += di;
        }
        let (h, row) = m.kind.model(&x, &m.observer)?;
        let nu = m.kind.innovation(m.value, h);
        self.update(&row, nu, m.sigma * m.sigma, gate)
    }
}
