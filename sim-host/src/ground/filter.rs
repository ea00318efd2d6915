//! The ground's re-centring of the on-board filter's reference
//! ([`guidance_core::reference`]), arc by arc.
//!
//! For OD arc `k` the anchor is the filter's solution at the previous
//! cut-off (the phase start for the first arc). [`Ground::fly`] flies a
//! reference from an anchor state through the chain nodes up to the arc's
//! TCM, with the TCMs commanded so far and the nominal's own maneuvers
//! (EU1), and turns it into the legs the executive propagates along: per
//! leg the STM along the reference and the jump
//! `j(n) = (x_r(n) − x*(n)) − Φ_r(n) (x_r⁺(n−1) − x*(n−1))`. The update also
//! carries the maneuvers' execution covariance, `|Δv|² (σ_m² d̂d̂ᵀ +
//! σ_p² (I − d̂d̂ᵀ))` (the linearisation of `sample::executed`), mapped
//! to the end of the leg they lie in.
//!
//! After the arc's data the filter's solution `x̂(m)` at its last
//! measurement node is taken back to the anchor epoch along the
//! linearisation that produced it ([`Reference::step`]):
//! `x_a ← x_a + Φ_r(a, m)⁻¹ (x̂(m) − x_r(m))`, and the arc's data are
//! filtered again about the reference from that anchor. Without process
//! noise the filter's solution is the linearised MAP estimate of the
//! anchor state (prior and data) mapped to `m`, so this is one
//! Gauss–Newton iteration on the arc (an iterated linearised filter): the
//! linearisation error falls with the square of the distance between
//! reference and truth, from thousands of km after an uncontrolled flyby
//! to the size of the estimate error. (Flying `x̂(m)` back in the full
//! dynamics instead would not be: where the data leave a direction to the
//! prior, a small error at `m` can map back to hundreds of km across a
//! flyby.)
//!
//! What no linearisation holds is the curvature of the flow over the
//! uncertainty that is left: a flyby maps a few km of unobserved
//! cross-track error before it into a bent, non-Gaussian spread after it,
//! and a filter that ignores the bend is too confident along the thinnest
//! directions of its covariance. [`Ground::curvature`] measures the
//! second-order remainder of the flow over the gap before the arc's data by
//! the unscented transform, and the update adds its covariance where the
//! data begin.

use crate::libration::flow::{flow, flow_stm, FlowError};
use crate::physics::earth_moon::EarthMoonDynamics;
use crate::physics::propagate::{Maneuver, PropagationError, Propagator};
use guidance_core::plan::{Plan, MAX_NODES};
use guidance_core::reference::{Leg, ReferenceUpdate};
use guidance_core::{Epoch, Stm};

/// A reference update at the plan's chain capacity, as uplinked.
pub type Update = ReferenceUpdate<MAX_NODES>;

/// A maneuver of the reference and its execution 1σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Burn {
    /// Epoch and Δv (km/s).
    pub maneuver: Maneuver,
    /// The part of `maneuver.dv_kms` the plan's chain already flies from
    /// the node at its epoch, km/s: an Earth–Moon transfer's nominal TCM
    /// impulse, whose node holds the state before it; zero for a TCM and
    /// for a designed maneuver the chain does not start a leg with.
    pub nominal_kms: [f64; 3],
    /// Magnitude 1σ, fraction.
    pub magnitude: f64,
    /// Pointing 1σ per axis, rad.
    pub pointing_rad: f64,
}

impl Burn {
    /// `true` when its execution is uncertain.
    pub fn is_uncertain(&self) -> bool {
        (self.magnitude > 0.0 || self.pointing_rad > 0.0) && self.maneuver.dv_kms.iter().any(|v| *v != 0.0)
    }

    /// Execution covariance of the Δv, km²/s² (3×3).
    pub fn covariance(&self) -> [[f64; 3]; 3] {
        let dv = self.maneuver.dv_kms;
        let n2: f64 = dv.iter().map(|v| v * v).sum();
        let (sm, sp) = (self.magnitude * self.magnitude, self.pointing_rad * self.pointing_rad);
        core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                let along = dv[i] * dv[j];
                let eye = if i == j { n2 } else { 0.0 };
                sm * along + sp * (eye - along)
            })
        })
    }
}

/// The truth's force model as the ground flies its references: a state
/// from `t0` to `t1` (either way) with the impulses of `maneuvers` at
/// their epochs, added forward (one at `t0` before leaving) and taken off
/// backward, as [`Propagator`] does, with its STM `Φ(t1, t0)` when asked.
/// The
/// Jovian kind's [`Propagator`] and the Earth–Moon kind's dynamics are
/// both one.
pub trait GroundFlow: Sync {
    /// The state at `t1` and, with `with_stm`, the STM.
    fn flow(
        &self,
        t0: Epoch,
        x0: &[f64; 6],
        t1: Epoch,
        maneuvers: &[Maneuver],
        with_stm: bool,
    ) -> Result<([f64; 6], Option<Stm>), RecentreError>;
}

impl GroundFlow for Propagator<'_> {
    fn flow(
        &self,
        t0: Epoch,
        x0: &[f64; 6],
        t1: Epoch,
        maneuvers: &[Maneuver],
        with_stm: bool,
    ) -> Result<([f64; 6], Option<Stm>), RecentreError> {
        let s =
            self.propagate(t0, x0, &[t1], maneuvers, &[], with_stm)?.samples.last().copied().ok_or(PropagationError::EpochBehind(t1.0))?;
        Ok((s.state, s.stm))
    }
}

impl GroundFlow for EarthMoonDynamics<'_> {
    fn flow(
        &self,
        t0: Epoch,
        x0: &[f64; 6],
        t1: Epoch,
        maneuvers: &[Maneuver],
        with_stm: bool,
    ) -> Result<([f64; 6], Option<Stm>), RecentreError> {
        // In the direction of travel: forward, each impulse added when its
        // epoch is reached, one at t0 before leaving; backward, taken off,
        // one at t0 left alone (the state there is after it).
        let dir = if t1.0 >= t0.0 { 1.0 } else { -1.0 };
        let ahead = |e: f64| if dir > 0.0 { e >= t0.0 } else { e < t0.0 };
        let burns: Vec<&Maneuver> = maneuvers.iter().filter(|m| ahead(m.epoch.0) && dir * (t1.0 - m.epoch.0) >= 0.0).collect();
        let mut stops: Vec<Epoch> = burns.iter().map(|m| m.epoch).chain([t1]).collect();
        stops.sort_by(|a, b| (dir * a.0).total_cmp(&(dir * b.0)));
        stops.dedup();
        let (mut t, mut x, mut phi) = (t0, *x0, nalgebra::Matrix6::identity());
        for stop in stops {
            if dir * (stop.0 - t.0) > 0.0 {
                if with_stm {
                    let (y, step) = flow_stm(self, t, &x, stop)?;
                    (x, phi) = (y, step.matrix() * phi);
                } else {
                    x = flow(self, t, &x, stop)?;
                }
                t = stop;
            }
            for m in burns.iter().filter(|m| m.epoch == stop) {
                for k in 0..3 {
                    x[3 + k] += dir * m.dv_kms[k];
                }
            }
        }
        Ok((x, with_stm.then(|| Stm::from_matrix(&phi))))
    }
}

/// Why the reference could not be flown.
#[derive(Debug, thiserror::Error)]
pub enum RecentreError {
    /// The propagation failed.
    #[error("reference propagation: {0}")]
    Propagation(#[from] PropagationError),
    /// The Earth–Moon kind's flight failed.
    #[error("reference flight: {0}")]
    EarthMoon(#[from] FlowError),
    /// The node range is empty or outside the chain.
    #[error("reference from node {from} to node {to}: not a stretch of the {nodes}-node chain")]
    Range {
        /// Anchor node.
        from: usize,
        /// Last node.
        to: usize,
        /// Chain length.
        nodes: usize,
    },
    /// Noise for two nodes (maneuvers with execution errors in two legs,
    /// or the curvature where the maneuvers' noise is not): it could not
    /// be added at one node without skipping the measurements between them.
    #[error("noise at nodes {first} and {second}: one update adds its noise at one node")]
    TwoNoiseNodes {
        /// The first node.
        first: usize,
        /// The other.
        second: usize,
    },
    /// More legs than an update holds.
    #[error("{0} legs exceed the update capacity")]
    Capacity(usize),
}

/// A reference flown from an anchor: the update for the executive, and
/// the reference's states at the nodes it ends (before any impulse there).
pub struct Reference {
    /// The anchor node.
    pub from: usize,
    /// The anchor state.
    pub anchor: [f64; 6],
    /// The legs to nodes `from + 1 ..`, as uplinked.
    pub update: Update,
    /// `x_r(n)` at nodes `from + 1 ..`.
    pub states: Vec<[f64; 6]>,
    pivot: usize,
}

impl Reference {
    /// The node whose state the iterations move: the anchor, or, when the
    /// update adds maneuver execution noise, the node where it does.
    /// Between the anchor and that node the truth differs from any
    /// reference by the execution errors, which no anchor state explains;
    /// after it the reference is free flight up to the arc's TCM.
    pub fn pivot(&self) -> usize {
        self.pivot
    }

    /// `Φ_r(a, b)`: the product of the legs from node `a` to node `b`
    /// (`from ≤ a ≤ b`).
    fn phi(&self, a: usize, b: usize) -> nalgebra::Matrix6<f64> {
        let legs = self.update.legs.iter().skip(a - self.from).take(b - a);
        legs.fold(nalgebra::Matrix6::identity(), |acc, leg| leg.stm.matrix() * acc)
    }

    fn state_at(&self, node: usize) -> Option<[f64; 6]> {
        match node.checked_sub(self.from + 1) {
            None => (node == self.from).then_some(self.anchor),
            Some(k) => self.states.get(k).copied(),
        }
    }

    /// The Gauss–Newton step: the state at the [`Reference::pivot`] `p`
    /// whose linearised flow passes through `x_m` at node `m > p`,
    /// `x_r(p) + Φ_r(p, m)⁻¹ (x_m − x_r(m))`, with `Φ_r(p, m)` the product
    /// of the legs; `None` for a node the reference does not reach or a
    /// singular `Φ`.
    pub fn step(&self, m: usize, x_m: &[f64; 6]) -> Option<[f64; 6]> {
        let p = self.pivot();
        let (x_p, x_r) = (self.state_at(p).filter(|_| m > p)?, self.state_at(m)?);
        let r = nalgebra::Vector6::from_fn(|i, _| x_m[i] - x_r[i]);
        let d = self.phi(p, m).lu().solve(&r)?;
        Some(core::array::from_fn(|i| x_p[i] + d[i]))
    }

    /// `Φ_r(a, m)⁻¹ P(m) Φ_r(a, m)⁻ᵀ`: the covariance of the anchor state
    /// that the filter's covariance `p_m` at node `m` implies, with no
    /// process noise in between (the smoothed covariance of a linear
    /// filter); its negative eigenvalues (rounding through an
    /// ill-conditioned `Φ`) are set to zero. `None` for a node the reference
    /// does not reach or a singular `Φ`.
    pub fn smoothed(&self, m: usize, p_m: &Mat6) -> Option<Mat6> {
        m.checked_sub(self.from).filter(|&k| k >= 1 && k <= self.states.len())?;
        let inv = self.phi(self.from, m).try_inverse()?;
        let s = inv * nalgebra::Matrix6::from_fn(|i, j| p_m[i][j]) * inv.transpose();
        Some(positive_part(&(0.5 * (s + s.transpose()))))
    }

    /// Add the covariance `q` at node `n`, where the update's maneuver
    /// noise (if any) already is.
    pub fn add_noise(&mut self, n: usize, q: &Mat6) -> Result<(), RecentreError> {
        let u = &mut self.update;
        let noisy = u.noise.iter().flatten().any(|v| *v != 0.0);
        if noisy && usize::from(u.noise_node) != n {
            return Err(RecentreError::TwoNoiseNodes { first: usize::from(u.noise_node), second: n });
        }
        u.noise_node = u16::try_from(n).unwrap_or(u16::MAX);
        for (row, qrow) in u.noise.iter_mut().zip(q) {
            for (v, qv) in row.iter_mut().zip(qrow) {
                *v += qv;
            }
        }
        Ok(())
    }

    /// The same reference up to the pivot, flown again from `x_pivot`
    /// there to its last node; the noise stays the one up to the pivot.
    pub fn refly(&self, ground: &Ground, x_pivot: &[f64; 6], burns: &[Burn]) -> Result<Reference, RecentreError> {
        let p = self.pivot();
        let to = self.from + self.states.len();
        let after = ground.fly(p, x_pivot, to, burns)?;
        let kept = p - self.from;
        let mut update = self.update.clone();
        update.legs.truncate(kept);
        for leg in after.update.legs {
            update.legs.push(leg).map_err(|_| RecentreError::Capacity(to - self.from))?;
        }
        let mut states = self.states[..kept].to_vec();
        states.extend(after.states);
        let anchor = if kept == 0 { *x_pivot } else { self.anchor };
        Ok(Reference { from: self.from, anchor, update, states, pivot: self.pivot })
    }
}

/// What the ground needs to re-centre.
pub struct Ground<'a> {
    /// The ground's flow (the truth's force model).
    pub prop: &'a dyn GroundFlow,
    /// The plan whose chain is re-centred.
    pub plan: &'a Plan,
    /// Its [`Plan::id`], which every update names.
    pub plan_id: u32,
}

type Mat6 = [[f64; 6]; 6];

impl Ground<'_> {
    fn nodes(&self, from: usize, to: usize) -> Result<&[guidance_core::plan::Node], RecentreError> {
        let nodes = &self.plan.nodes;
        if from >= to || to >= nodes.len() {
            return Err(RecentreError::Range { from, to, nodes: nodes.len() });
        }
        Ok(&nodes[from..=to])
    }

    /// The legs ending at nodes `from + 1 ..= to` along the reference from
    /// `x_from` at node `from`, with `burns` applied at their epochs (a
    /// burn at a node's epoch belongs to the leg leaving it).
    pub fn fly(&self, from: usize, x_from: &[f64; 6], to: usize, burns: &[Burn]) -> Result<Reference, RecentreError> {
        let nodes = self.nodes(from, to)?;
        let mut legs = heapless::Vec::new();
        let mut states = Vec::with_capacity(to - from);
        let mut x = *x_from;
        let mut added = nalgebra::Matrix6::zeros();
        let mut noise_node: Option<usize> = None;
        for (n, pair) in (from + 1..).zip(nodes.windows(2)) {
            let (t0, t1) = (pair[0].epoch, pair[1].epoch);
            let mine: Vec<&Burn> = burns.iter().filter(|b| b.maneuver.epoch.0 >= t0.0 && b.maneuver.epoch.0 < t1.0).collect();
            let uncertain = mine.iter().any(|b| b.is_uncertain());
            if uncertain {
                if let Some(first) = noise_node {
                    return Err(RecentreError::TwoNoiseNodes { first, second: n });
                }
                noise_node = Some(n);
            }
            let start_offset: [f64; 6] = core::array::from_fn(|i| x[i] - pair[0].nominal[i] + burn_at(&mine, t0, i));
            let mut phi = nalgebra::Matrix6::identity();
            let mut noise = nalgebra::Matrix6::zeros();
            let mut t = t0;
            let mut stops: Vec<Epoch> = mine.iter().map(|b| b.maneuver.epoch).filter(|e| e.0 > t0.0).collect();
            stops.push(t1);
            for stop in stops {
                for b in mine.iter().filter(|b| b.maneuver.epoch == t) {
                    let c = b.covariance();
                    for i in 0..3 {
                        for j in 0..3 {
                            noise[(3 + i, 3 + j)] += c[i][j];
                        }
                        x[3 + i] += b.maneuver.dv_kms[i];
                    }
                }
                let (state, stm) = self.prop.flow(t, &x, stop, &[], true)?;
                let step = stm.unwrap_or(Stm::IDENTITY).matrix();
                phi = step * phi;
                if uncertain {
                    noise = step * noise * step.transpose();
                }
                x = state;
                t = stop;
            }
            let jump = core::array::from_fn(|i| x[i] - pair[1].nominal[i] - (0..6).map(|k| phi[(i, k)] * start_offset[k]).sum::<f64>());
            legs.push(Leg { stm: Stm::from_matrix(&phi), jump }).map_err(|_| RecentreError::Capacity(to - from))?;
            states.push(x);
            if uncertain {
                added = noise;
            }
        }
        // Symmetrise what rounding left of Φ Q Φᵀ.
        let noise = core::array::from_fn(|i| core::array::from_fn(|j| 0.5 * (added[(i, j)] + added[(j, i)])));
        let clip = |v: usize| u16::try_from(v).unwrap_or(u16::MAX);
        let update = Update { plan_id: self.plan_id, first: clip(from + 1), legs, noise_node: clip(noise_node.unwrap_or(from + 1)), noise };
        let pivot = noise_node.unwrap_or(from);
        Ok(Reference { from, anchor: *x_from, update, states, pivot })
    }

    /// The covariance of the flow's second-order remainder over the gap
    /// from the reference's anchor to node `gap_end`, for an anchor error
    /// of covariance `spread = Σ λᵢ vᵢ vᵢᵀ`, by the unscented transform:
    /// the 12 sigma points `Xᵢ = x_a ± √(6 λᵢ) vᵢ` (weights 1/12, which
    /// reproduce `spread` exactly) flown in the full dynamics with `burns`,
    /// their remainders `rᵢ = f(Xᵢ) − x_r(gap_end) − Φ_r (Xᵢ − x_a)`, and
    /// `Q = Σ (rᵢ − r̄)(rᵢ − r̄)ᵀ / 12`, symmetric and ≥ 0 by construction
    /// (Julier & Uhlmann, Proc. IEEE 92(3), 2004). For a quadratic flow
    /// the pairs `±` share one remainder `½ T[Xᵢ − x_a]²`.
    pub fn curvature(&self, reference: &Reference, spread: &Mat6, gap_end: usize, burns: &[Burn]) -> Result<Mat6, RecentreError> {
        let from = reference.from;
        let nodes = self.nodes(from, gap_end)?;
        let k = gap_end - from;
        let (t0, t1) = (nodes[0].epoch, nodes[k].epoch);
        let mans: Vec<Maneuver> = burns.iter().map(|b| b.maneuver).filter(|m| m.epoch.0 >= t0.0 && m.epoch.0 < t1.0).collect();
        let phi = reference.phi(from, gap_end);
        let y0 = reference.states.get(k - 1).copied().ok_or(RecentreError::Range { from, to: gap_end, nodes: self.plan.nodes.len() })?;
        let eig = nalgebra::Matrix6::from_fn(|i, j| 0.5 * (spread[i][j] + spread[j][i])).symmetric_eigen();
        let mut rs = Vec::with_capacity(12);
        for (i, lambda) in eig.eigenvalues.iter().enumerate() {
            let a = (6.0 * lambda.max(0.0)).sqrt();
            for sign in [1.0, -1.0] {
                let dx = eig.eigenvectors.column(i) * (sign * a);
                let x: [f64; 6] = core::array::from_fn(|j| reference.anchor[j] + dx[j]);
                let y = self.prop.flow(t0, &x, t1, &mans, false)?.0;
                let lin = phi * dx;
                rs.push(nalgebra::Vector6::from_fn(|j, _| y[j] - y0[j] - lin[j]));
            }
        }
        let mean = rs.iter().sum::<nalgebra::Vector6<f64>>() / rs.len() as f64;
        let q = rs.iter().map(|r| (r - mean) * (r - mean).transpose()).sum::<nalgebra::Matrix6<f64>>() / rs.len() as f64;
        Ok(core::array::from_fn(|i| core::array::from_fn(|j| 0.5 * (q[(i, j)] + q[(j, i)]))))
    }
}

/// `V max(Λ, 0) Vᵀ` of a symmetric matrix.
fn positive_part(m: &nalgebra::Matrix6<f64>) -> Mat6 {
    let e = m.symmetric_eigen();
    let c = e.eigenvectors * nalgebra::Matrix6::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0))) * e.eigenvectors.transpose();
    core::array::from_fn(|i| core::array::from_fn(|j| c[(i, j)]))
}

/// Component `i` of the Δv of the burns at `t` that the chain does not
/// fly (velocity components only): the offset a leg starting at `t` has
/// from its node.
fn burn_at(burns: &[&Burn], t: Epoch, i: usize) -> f64 {
    if i < 3 {
        return 0.0;
    }
    burns.iter().filter(|b| b.maneuver.epoch == t).map(|b| b.maneuver.dv_kms[i - 3] - b.nominal_kms[i - 3]).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::earth_moon::{CircularMoon, LunarForces};
    use crate::physics::ephemeris::DAY_S;

    /// The Earth–Moon flow with an impulse on the way, forward and back:
    /// back at the start, the impulse taken off; its STM against central
    /// differences of the flow (the impulse does not change it).
    #[test]
    fn the_earth_moon_ground_flow_adds_impulses_forward_and_takes_them_off_backward() {
        let moon = CircularMoon { distance_km: 384_400.0, phase_rad: 0.2 };
        let dynamics = EarthMoonDynamics { ephemeris: &moon, forces: LunarForces::EARTH_MOON, srp_km3_s2: 0.0 };
        let (t0, t1) = (Epoch(7.6e8), Epoch(7.6e8 + 3.0 * DAY_S));
        let x0 = [3.2e5, 1.1e5, 1.5e4, -0.3, 0.8, 0.05];
        let burn = [Maneuver { epoch: Epoch(t0.0 + DAY_S), dv_kms: [1e-3, -2e-3, 5e-4] }];
        let (x1, phi) = dynamics.flow(t0, &x0, t1, &burn, true).unwrap();
        let (back, _) = dynamics.flow(t1, &x1, t0, &burn, false).unwrap();
        let miss = (0..6).fold(0.0_f64, |m, i| m.max((back[i] - x0[i]).abs() / if i < 3 { 1.0 } else { 1e-6 }));
        assert!(miss < 1e-3, "back at the start to {miss:e} (km, mm/s)");
        // Without the impulse the end differs by its flow.
        let (free, _) = dynamics.flow(t0, &x0, t1, &[], false).unwrap();
        assert!((0..3).map(|i| (free[i] - x1[i]).powi(2)).sum::<f64>().sqrt() > 10.0);
        let phi = phi.unwrap();
        for j in 0..6 {
            let h = if j < 3 { 1e-2 } else { 1e-7 };
            let (mut up, mut dn) = (x0, x0);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (dynamics.flow(t0, &up, t1, &burn, false).unwrap().0, dynamics.flow(t0, &dn, t1, &burn, false).unwrap().0);
            for i in 0..6 {
                let scale = phi.0[i].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                assert!(((fu[i] - fd[i]) / (2.0 * h) - phi.0[i][j]).abs() < 1e-5 * scale, "Φ[{i}][{j}]");
            }
        }
    }
}
