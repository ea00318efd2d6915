//! The quasi-halo: the CR3BP halo carried into the ephemeris model by
//! multiple shooting over its revolutions (docs/METHODS.md §9.3).
//!
//! Seed: the halo's states every `1/m` of its period, placed in the
//! synodic frame of the real Moon at epochs `tₖ = t₀ + τₖ T*` and taken
//! to geocentric inertial states `xₖ`. Unknowns: the `N` node states
//! (epochs fixed); constraints: the `N − 1` continuities
//! `Fₖ = φ(xₖ; tₖ → tₖ₊₁) − xₖ₊₁ = 0`, with `∂Fₖ/∂xₖ = Φₖ` and
//! `∂Fₖ/∂xₖ₊₁ = −I`. Each Newton step is the least-norm one,
//! `δ = −Jᵀ(J Jᵀ)⁻¹ F`, in the scaled unknowns `x/(ℓ*, ℓ*/T*)` so that a
//! kilometre and a metre per second weigh alike; the least-norm step keeps
//! the solution near the seed's geometry (the CR3BP halo), the ends free.

use crate::libration::flow::{flow, flow_stm, FlowError};
use crate::libration::halo::{Halo, TOLERANCES as CR3BP_TOLERANCES};
use crate::physics::cr3bp::Cr3bp;
use crate::physics::dop853::{integrate, Control};
use crate::physics::earth_moon::{EarthMoonDynamics, LunarError};
use crate::physics::synodic::{time_unit_s, SynodicFrame, REFERENCE_DISTANCE_KM};
use crate::physics::time::iso_tdb;
use guidance_core::Epoch;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One node of the quasi-halo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Its epoch.
    pub epoch: Epoch,
    /// Geocentric inertial state, km and km/s (ICRF axes).
    pub state: [f64; 6],
}

/// The converged quasi-halo and what it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuasiHalo {
    /// The nodes, in time order; the trajectory between two is the flow
    /// from the first.
    pub nodes: Vec<Node>,
    /// Newton iterations made.
    pub iterations: usize,
    /// The largest position discontinuity left at a node, km.
    pub continuity_km: f64,
    /// The largest velocity discontinuity, km/s.
    pub continuity_km_s: f64,
    /// The CR3BP Jacobi constant of the nodes in the synodic frame: least,
    /// mean, largest (a quasi-halo's is not constant).
    pub jacobi: [f64; 3],
    /// The largest `|z|` of the nodes in the synodic frame, km (ℓ(t) |ζ|).
    pub z_amplitude_km: f64,
}

/// Why no quasi-halo was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QuasiHaloError {
    /// The window is empty or not finite, or too short for two nodes.
    #[error("the quasi-halo's window from {from} to {to} s TDB holds no revolution")]
    BadWindow {
        /// Start asked.
        from: f64,
        /// End asked.
        to: f64,
    },
    /// The ephemeris refused an epoch of the window.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] LunarError),
    /// A segment could not be flown.
    #[error("segment from node {node}: {error}")]
    Flow {
        /// The segment's first node.
        node: usize,
        /// Why.
        error: FlowError,
    },
    /// A state was asked outside the nodes' span.
    #[error("epoch {epoch} is outside the quasi-halo, {from} to {to}")]
    Outside {
        /// The epoch asked, ISO TDB.
        epoch: String,
        /// The first node's, ISO TDB.
        from: String,
        /// The last node's.
        to: String,
    },
    /// Newton did not converge.
    #[error("multiple shooting did not converge in {iterations} iterations: continuity {km:e} km, {km_s:e} km/s")]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// Position residual left, km.
        km: f64,
        /// Velocity residual left, km/s.
        km_s: f64,
    },
}

impl QuasiHalo {
    /// The state at `epoch` (geocentric inertial), flown from the node
    /// before it.
    pub fn state_at(&self, dynamics: &EarthMoonDynamics, epoch: Epoch) -> Result<[f64; 6], QuasiHaloError> {
        let outside = || QuasiHaloError::Outside {
            epoch: iso_tdb(epoch),
            from: self.nodes.first().map_or_else(String::new, |n| iso_tdb(n.epoch)),
            to: self.nodes.last().map_or_else(String::new, |n| iso_tdb(n.epoch)),
        };
        let k = self.nodes.partition_point(|n| n.epoch.0 <= epoch.0);
        let last = self.nodes.last().ok_or_else(outside)?;
        if k == 0 || !epoch.0.is_finite() || epoch.0 > last.epoch.0 {
            return Err(outside());
        }
        let node = &self.nodes[k - 1];
        flow(dynamics, node.epoch, &node.state, epoch).map_err(|error| QuasiHaloError::Flow { node: k - 1, error })
    }
}

/// Continuity wanted: 10⁻⁶ km and 10⁻⁹ km/s, the integrator's own
/// accuracy over a segment (10⁻¹² of 4·10⁵ km).
const CONVERGED_KM: f64 = 1e-6;
const CONVERGED_KM_S: f64 = 1e-9;

/// The integrator's noise over a segment: its 10⁻¹² relative error of
/// 4·10⁵ km (4·10⁻⁷ km) a step, a random walk over the 30-odd steps of a
/// quarter revolution, 2·10⁻⁶ km, bounded here by 10⁻⁵ km. Newton's
/// iteration, quadratic above it, wanders on it: a step that does not
/// lower a continuity already below this bound has reached the floor, and
/// the nodes are taken as they are (with the planets on it wanders at
/// 1.3·10⁻⁶ km).
const FLOOR_KM: f64 = 1e-5;

/// The quasi-halo over `[from, to]` from `halo` (of `sys`), `per_revolution`
/// nodes a period, in `dynamics`.
pub fn quasi_halo(
    dynamics: &EarthMoonDynamics,
    sys: &Cr3bp,
    halo: &Halo,
    from: Epoch,
    to: Epoch,
    per_revolution: usize,
) -> Result<QuasiHalo, QuasiHaloError> {
    let t_unit = time_unit_s();
    let dtau = halo.period / per_revolution.max(1) as f64;
    if !(from.0.is_finite() && to.0.is_finite()) || to.0 - from.0 < dtau * t_unit {
        return Err(QuasiHaloError::BadWindow { from: from.0, to: to.0 });
    }
    let n = ((to.0 - from.0) / (dtau * t_unit)).floor() as usize + 1;
    // The seed: the halo every dtau (one period's states, repeated).
    let mut ring = Vec::with_capacity(per_revolution);
    let mut x = halo.x0;
    ring.push(x);
    for _ in 1..per_revolution {
        let (_, next, _) = integrate(sys, 0.0, &x, dtau, &CR3BP_TOLERANCES, |_| Control::Continue)
            .map_err(|_| QuasiHaloError::BadWindow { from: from.0, to: to.0 })?;
        x = next;
        ring.push(x);
    }
    let mut nodes = Vec::with_capacity(n);
    for k in 0..n {
        let epoch = Epoch(from.0 + k as f64 * dtau * t_unit);
        let frame = SynodicFrame::at(dynamics.ephemeris, epoch, dynamics.forces.sun)?;
        nodes.push(Node { epoch, state: frame.to_inertial(&ring[k % per_revolution]) });
    }
    let scale = |i: usize| if i < 3 { REFERENCE_DISTANCE_KM } else { REFERENCE_DISTANCE_KM / t_unit };
    let rows = 6 * (n - 1);
    let mut iterations = 0;
    let mut previous_km = f64::INFINITY;
    loop {
        let segments: Vec<Result<([f64; 6], guidance_core::Stm), QuasiHaloError>> = (0..n - 1)
            .into_par_iter()
            .map(|k| {
                flow_stm(dynamics, nodes[k].epoch, &nodes[k].state, nodes[k + 1].epoch)
                    .map_err(|error| QuasiHaloError::Flow { node: k, error })
            })
            .collect();
        let mut f = nalgebra::DVector::<f64>::zeros(rows);
        let mut j = nalgebra::DMatrix::<f64>::zeros(rows, 6 * n);
        let (mut km, mut km_s) = (0.0_f64, 0.0_f64);
        for (k, seg) in segments.into_iter().enumerate() {
            let (end, phi) = seg?;
            for i in 0..6 {
                let miss = end[i] - nodes[k + 1].state[i];
                if i < 3 {
                    km = km.max(miss.abs());
                } else {
                    km_s = km_s.max(miss.abs());
                }
                f[6 * k + i] = miss / scale(i);
                for c in 0..6 {
                    j[(6 * k + i, 6 * k + c)] = phi.0[i][c] * scale(c) / scale(i);
                }
                j[(6 * k + i, 6 * (k + 1) + i)] = -1.0;
            }
        }
        let stalled = km < FLOOR_KM && km_s < CONVERGED_KM_S && km >= previous_km;
        if (km < CONVERGED_KM && km_s < CONVERGED_KM_S) || stalled {
            return finish(dynamics, sys, nodes, iterations, km, km_s);
        }
        previous_km = km;
        if iterations >= 20 || !(km.is_finite() && km_s.is_finite()) {
            return Err(QuasiHaloError::NotConverged { iterations, km, km_s });
        }
        let jjt = &j * j.transpose();
        let w = jjt.cholesky().map(|c| c.solve(&f)).ok_or(QuasiHaloError::NotConverged { iterations, km, km_s })?;
        let delta = j.transpose() * w;
        for (k, node) in nodes.iter_mut().enumerate() {
            for i in 0..6 {
                node.state[i] -= delta[6 * k + i] * scale(i);
            }
        }
        iterations += 1;
    }
}

/// The converged nodes described in the synodic frame.
fn finish(
    dynamics: &EarthMoonDynamics,
    sys: &Cr3bp,
    nodes: Vec<Node>,
    iterations: usize,
    km: f64,
    km_s: f64,
) -> Result<QuasiHalo, QuasiHaloError> {
    let (mut lo, mut hi, mut sum, mut z_amplitude_km) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0_f64);
    for node in &nodes {
        let frame = SynodicFrame::at(dynamics.ephemeris, node.epoch, dynamics.forces.sun)?;
        let s = frame.to_synodic(&node.state);
        let c = sys.jacobi(&s);
        (lo, hi, sum) = (lo.min(c), hi.max(c), sum + c);
        z_amplitude_km = z_amplitude_km.max(s[2].abs() * frame.distance_km());
    }
    let mean = sum / nodes.len() as f64;
    Ok(QuasiHalo { nodes, iterations, continuity_km: km, continuity_km_s: km_s, jacobi: [lo, mean, hi], z_amplitude_km })
}
