//! Each OD arc's a priori: the arc before it carried through its TCM.
//!
//! Each TCM flies its own plan, so each OD arc's filter starts afresh at
//! its plan's start `s_{k+1}`. Started from the departure's 1σ about the
//! nominal (zero mean), it pulls the estimate towards the nominal while
//! the truth wanders off it under the process noise and the last
//! correction, and the TCM it feeds corrects too little
//! (docs/scenarios/margo.md, "Navigation", measures it). The ground
//! instead carries arc `k`'s solution, `δx̂` and `P` at its cut-off `c_k`
//! as downlinked, through TCM `k`'s correction `Δv_k` to `s_{k+1}`:
//!
//! ```text
//!   δx(s) = Φ_h (Φ_c δx̂ + [0; Δv_k]),     P(s) = Φ_h Φ_c P Φ_cᵀ Φ_hᵀ
//! ```
//!
//! (`Φ_c` the nominal's STM from the cut-off to `t_k`, plan `k`'s own
//! leg; `Φ_h` from just after the TCM's impulse to `s_{k+1}`), and
//! uplinks it with plan `k+1` as a reference update
//! ([`guidance_core::reference`]): the first leg's jump `Φ₁ δx(s)` and the
//! covariance `Φ₁ P(s) Φ₁ᵀ` at node 1, which make the filter's state at
//! node 1 the a priori `N(δx(s), P(s) + P₀)` time-updated over the leg.
//!
//! `P₀`, plan `k+1`'s own a priori, is the process noise of the handover
//! `[c_k, s_{k+1}]`: the plan's white acceleration `Q(Δt)`
//! ([`guidance_core::od::process_noise`]), bounded above by its doubled
//! diagonal (`2 diag Q − Q` is positive semi-definite: per axis its
//! off-diagonal `b = qΔt²/2` meets `b² ≤ ac = q²Δt⁴/3`), and never below
//! 10⁻⁶ of the departure's variances (10⁻³ of its σ: a plan's variances
//! must be positive, and without process noise `Q` is zero). Without an
//! estimate at the cut-off (the filter took no data) the ground uplinks
//! the departure's 1σ as the covariance, zero mean: the arc as if alone.

use crate::ground::filter::Update;
use crate::low_thrust::process_noise::{extended_stm, ProcessNoise};
use crate::low_thrust::uplink::{flight_error, FlownNominal, UplinkError, FLIGHT};
use crate::physics::heliocentric::HeliocentricDynamics;
use guidance_core::od::{process_noise, NavState};
use guidance_core::plan::Plan;
use guidance_core::reference::Leg;
use guidance_core::{DeltaV, Stm};
use nalgebra::{Matrix6, Vector6};

/// What carries arc `k`'s solution to arc `k+1`'s start.
#[derive(Debug, Clone, PartialEq)]
pub struct Handover {
    /// `Φ_c`: the cut-off to the TCM.
    cutoff_to_tcm: Stm,
    /// `Φ_h`: just after the TCM's impulse to the next arc's start.
    tcm_to_start: Stm,
}

impl Handover {
    /// The handover from plan `k` (TCM `k`) to `next`, plan `k+1`, along
    /// `nominal`.
    pub fn between(
        dynamics: &HeliocentricDynamics,
        nominal: &FlownNominal,
        noise: &ProcessNoise,
        k: usize,
        plan: &Plan,
        next: &Plan,
    ) -> Result<Handover, UplinkError> {
        let missing = |why| UplinkError::Tcm { index: k + 1, epoch: String::new(), why };
        let slot = plan.tcms.first().ok_or(missing("its plan has no TCM"))?;
        let cutoff_to_tcm = plan.node_at(slot.epoch).and_then(|i| plan.nodes.get(i)).ok_or(missing("its plan has no TCM node"))?.stm;
        let after = nominal.starts.get(k + 1).ok_or(missing("no state after its impulse"))?;
        let (_, phi) = extended_stm(dynamics, &nominal.profile, noise.tau_s(), slot.epoch.0, after, next.start.0, &FLIGHT)
            .map_err(|e| flight_error(slot.epoch.0, next.start.0, e))?;
        Ok(Handover { cutoff_to_tcm, tcm_to_start: Stm(core::array::from_fn(|r| core::array::from_fn(|c| phi[r][c]))) })
    }

    /// `(δx(s), P(s))` of the module documentation from the estimate at the
    /// cut-off and the correction commanded at the TCM.
    pub fn carry(&self, estimate: &NavState, dv: &DeltaV) -> ([f64; 6], Matrix6<f64>) {
        let mut at_tcm = Leg::nominal(self.cutoff_to_tcm).carry(&estimate.dx);
        for (v, d) in at_tcm[3..].iter_mut().zip(&dv.0) {
            *v += d;
        }
        let mean = Leg::nominal(self.tcm_to_start).carry(&at_tcm);
        let phi = self.tcm_to_start.matrix() * self.cutoff_to_tcm.matrix();
        let p = Matrix6::from_fn(|i, j| estimate.p[i][j]);
        (mean, phi * p * phi.transpose())
    }
}

/// Plan `next`'s own a priori variances: twice the diagonal of its white
/// acceleration's `Q` over the `dt_s` seconds of the handover, at least
/// 10⁻⁶ of `departure` (the departure's a priori variances).
pub fn handover_variances(next: &Plan, dt_s: f64, departure: &[f64; 6]) -> [f64; 6] {
    let q = process_noise(next.process_noise_psd, dt_s);
    core::array::from_fn(|i| (2.0 * q[(i, i)]).max(1e-6 * departure[i]))
}

/// The reference update that gives `next`'s filter the a priori
/// `N(mean, cov)` at its start (on top of its own `prior_var`).
pub fn a_priori_update(next: &Plan, mean: &[f64; 6], cov: &Matrix6<f64>) -> Option<Update> {
    let phi1 = next.nodes.get(1)?.stm;
    let m = phi1.matrix();
    let mapped = m * cov * m.transpose();
    let noise = core::array::from_fn(|i| core::array::from_fn(|j| 0.5 * (mapped[(i, j)] + mapped[(j, i)])));
    let dx = m * Vector6::from_column_slice(mean);
    let mut legs = heapless::Vec::new();
    legs.push(Leg { stm: phi1, jump: core::array::from_fn(|i| dx[i]) }).ok()?;
    Some(Update { plan_id: next.id(), first: 1, legs, noise_node: 1, noise })
}
