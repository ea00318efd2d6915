//! The Earth–Moon kind's navigation timeline and DG plan along a designed
//! transfer (docs/scenarios/lumio.md, "Uplink").
//!
//! The timeline on LUMIO's rules, from the SMIM at `t_d`: an OD arc on
//! days 0–1, a day of cut-off, TCM1 at `t_d + 2 d` (the earliest its
//! bounds, 2–8 d, allow); an OD arc on days 6–7, a day of cut-off, TCM2 at
//! `t_d + 8 d` (6 d after TCM1, at least the 5.5 d asked), which must lie
//! at least 3 days before the HIM. A scenario may move either TCM within
//! those bounds ([`TcmDays`]); each keeps its day of tracking and its day
//! of cut-off before it. The plan is guidance-core's, as the
//! Jovian one: each TCM's `dg_stm` is `Φ(t_k, t_{k+1})` along the transfer
//! to the next guidance epoch (TCM2, then the HIM), so that DG aims each
//! correction at the nominal position at the next maneuver; the HIM's
//! state is a fixed-epoch event with six state rows (1 km, 1 mm/s) for TG;
//! the nominal chain has the start, the arc ends, the TCMs and the end,
//! and with the on-board filter every measurement epoch.

use crate::libration::flow::{flow_stm_with, FlowError};
use crate::libration::transfer::Transfer;
use crate::physics::earth_moon::EarthMoonDynamics;
use crate::physics::ephemeris::DAY_S;
use crate::physics::time::iso_tdb;
use guidance_core::plan::{Event, EventKind, GuidanceLaw, NavSource, Node, Plan, PlanError, RowKind, TargetRowSpec, TcmSlot, PLAN_VERSION};
use guidance_core::{Epoch, Stm};

/// The TCMs' epochs, days after the SMIM; each TCM's OD arc is the day
/// before its day of cut-off, `[t − 2 d, t − 1 d]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TcmDays(pub [f64; 2]);

impl TcmDays {
    /// LUMIO's rules: TCM1 on day 2, TCM2 on day 8.
    pub const RULES: TcmDays = TcmDays([2.0, 8.0]);
    /// TCM1's bounds, days after the SMIM.
    pub const TCM1_BOUNDS_D: [f64; 2] = [2.0, 8.0];
    /// TCM2 at least this after TCM1, days.
    pub const TCM2_AFTER_TCM1_D: f64 = 5.5;
}

impl Default for TcmDays {
    fn default() -> Self {
        TcmDays::RULES
    }
}
/// The last TCM at least this before the HIM, days.
pub const LAST_TCM_BEFORE_HIM_D: f64 = 3.0;
/// 1σ of the initial state at the SMIM (docs/scenarios/lumio.md), km and km/s:
/// the plan's prior variances.
pub const INITIAL_SIGMA: [f64; 2] = [1.0, 1e-5];

/// Why no plan was built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EarthMoonUplinkError {
    /// The transfer is too short for the rules.
    #[error(
        "TCM2 at {tcm2} is less than {LAST_TCM_BEFORE_HIM_D} days before the HIM at {him}: the transfer is too short for the timeline"
    )]
    TooShort {
        /// TCM2's epoch, ISO TDB.
        tcm2: String,
        /// The HIM's.
        him: String,
    },
    /// A TCM epoch outside the timeline's bounds.
    #[error("TCM{tcm} on day {days} after the SMIM: {why}")]
    Bounds {
        /// 1 or 2.
        tcm: usize,
        /// As asked.
        days: f64,
        /// The bound broken.
        why: &'static str,
    },
    /// The transfer could not be flown between two guidance epochs.
    #[error("flow: {0}")]
    Flow(#[from] FlowError),
    /// More chain nodes than a plan holds.
    #[error("{nodes} chain nodes (the measurement epochs among them) exceed the plan's {capacity}")]
    Capacity {
        /// Nodes asked.
        nodes: usize,
        /// The plan's capacity.
        capacity: usize,
    },
    /// A nominal impulse of the transfer away from its TCMs.
    #[error("the transfer's nominal impulse at {epoch} is at no TCM of the timeline (its TCMs: {tcms})")]
    Impulse {
        /// The impulse's epoch, ISO TDB.
        epoch: String,
        /// The TCMs' epochs, ISO TDB.
        tcms: String,
    },
    /// The plan failed its own validation.
    #[error("plan: {0:?}")]
    Plan(PlanError),
}

/// One TCM opportunity: OD arc and TCM epoch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Opportunity {
    /// Start of the OD arc.
    pub od_start: Epoch,
    /// Its end (the data cut-off).
    pub od_end: Epoch,
    /// The TCM.
    pub tcm: Epoch,
}

/// The timeline of a transfer from `departure` to `arrival` with its TCMs
/// on `days`, each checked against the rules' bounds.
pub fn timeline(departure: Epoch, arrival: Epoch, days: &TcmDays) -> Result<Vec<Opportunity>, EarthMoonUplinkError> {
    let [t1, t2] = days.0;
    let [lo, hi] = TcmDays::TCM1_BOUNDS_D;
    if !(t1.is_finite() && (lo..=hi).contains(&t1)) {
        return Err(EarthMoonUplinkError::Bounds { tcm: 1, days: t1, why: "must lie 2 to 8 days after the SMIM" });
    }
    if !(t2.is_finite() && t2 - t1 >= TcmDays::TCM2_AFTER_TCM1_D) {
        return Err(EarthMoonUplinkError::Bounds { tcm: 2, days: t2, why: "must lie at least 5.5 days after TCM1" });
    }
    let at = |d: f64| Epoch(departure.0 + d * DAY_S);
    let opps: Vec<Opportunity> = days.0.iter().map(|&t| Opportunity { od_start: at(t - 2.0), od_end: at(t - 1.0), tcm: at(t) }).collect();
    if let Some(last) = opps.last() {
        if last.tcm.0 > arrival.0 - LAST_TCM_BEFORE_HIM_D * DAY_S {
            return Err(EarthMoonUplinkError::TooShort { tcm2: iso_tdb(last.tcm), him: iso_tdb(arrival) });
        }
    }
    Ok(opps)
}

/// The on-board filter a plan asks for: its measurement epochs (each a
/// chain node) and its tuning.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterPlan {
    /// Every scheduled measurement epoch, in order.
    pub measurement_epochs: Vec<Epoch>,
    /// Gate on a measurement's `ν²/S`.
    pub gate_nis: f64,
    /// White-acceleration process noise PSD, km²/s³.
    pub process_noise_psd: f64,
    /// The prior's variances at the departure, km², km²/s² (the folded
    /// departure covariance's diagonal: the SMIM's execution error is most
    /// of it).
    pub prior_var: [f64; 6],
}

/// The DG plan along `transfer` with its TCMs on `days` (module
/// documentation): the ground's fix at each cut-off, or with `filter` the
/// on-board filter on its measurements.
pub fn dg_plan(
    dynamics: &EarthMoonDynamics,
    transfer: &Transfer,
    days: &TcmDays,
    filter: Option<&FilterPlan>,
) -> Result<Plan, EarthMoonUplinkError> {
    let (t0, x0, end) = (transfer.departure, transfer.departure_state, transfer.arrival);
    let opps = timeline(t0, end, days)?;
    if let Some(i) = transfer.impulses.iter().find(|i| !opps.iter().any(|o| o.tcm == i.epoch)) {
        let tcms = opps.iter().map(|o| iso_tdb(o.tcm)).collect::<Vec<_>>().join(", ");
        return Err(EarthMoonUplinkError::Impulse { epoch: iso_tdb(i.epoch), tcms });
    }
    let [p, v] = INITIAL_SIGMA.map(|s| s * s);
    let mut plan = Plan {
        version: PLAN_VERSION,
        law: GuidanceLaw::Differential { q_s2: 0.0 },
        horizon: 0,
        nav: if filter.is_some() { NavSource::OnboardFilter } else { NavSource::GroundFix },
        gate_nis: filter.map_or(25.0, |f| f.gate_nis),
        process_noise_psd: filter.map_or(0.0, |f| f.process_noise_psd),
        prior_var: filter.map_or([p, p, p, v, v, v], |f| f.prior_var),
        arc_prior_var: [0.0; 6],
        start: t0,
        end,
        tcms: heapless::Vec::new(),
        events: heapless::Vec::new(),
        rows: heapless::Vec::new(),
        nodes: heapless::Vec::new(),
    };
    // The chain: the start, the measurement epochs, each arc end and TCM,
    // the end; states and STMs node to node along the transfer, a node at
    // a TCM holding the state before its nominal impulse.
    let mut epochs = vec![t0];
    for o in &opps {
        epochs.extend([o.od_end, o.tcm]);
    }
    epochs.push(end);
    if let Some(f) = filter {
        epochs.extend(f.measurement_epochs.iter().filter(|e| e.0 > t0.0 && e.0 < end.0));
        epochs.sort_by(|a, b| a.0.total_cmp(&b.0));
        epochs.dedup();
    }
    if epochs.len() > plan.nodes.capacity() {
        return Err(EarthMoonUplinkError::Capacity { nodes: epochs.len(), capacity: plan.nodes.capacity() });
    }
    let mut states = vec![(x0, Stm::IDENTITY)];
    for w in epochs.windows(2) {
        let prev = states.last().map_or(x0, |s| s.0);
        states.push(flow_stm_with(dynamics, w[0], &prev, w[1], &transfer.impulses)?);
    }
    for (e, (x, stm)) in epochs.iter().zip(&states) {
        let _ = plan.nodes.push(Node { epoch: *e, nominal: *x, stm: *stm });
    }
    // Φ between guidance epochs, as products of the chain's STMs.
    let phi_between = |a: Epoch, b: Epoch| -> Stm {
        let mut m = nalgebra::Matrix6::<f64>::identity();
        for (k, e) in epochs.iter().enumerate().skip(1) {
            if e.0 > a.0 && e.0 <= b.0 {
                m = states[k].1.matrix() * m;
            }
        }
        Stm::from_matrix(&m)
    };
    for (k, o) in opps.iter().enumerate() {
        let next = opps.get(k + 1).map_or(end, |q| q.tcm);
        let _ = plan.tcms.push(TcmSlot { od_start: o.od_start, od_end: o.od_end, epoch: o.tcm, dg_stm: phi_between(o.tcm, next) });
    }
    let label = heapless::String::try_from("HIM").unwrap_or_default();
    let _ = plan.events.push(Event { label, epoch: end, kind: EventKind::FixedEpoch, free_time_s: 0.0 });
    for i in 0..6u8 {
        let mut sens = heapless::Vec::new();
        for slot in &plan.tcms {
            let phi = phi_between(slot.epoch, end);
            let _ = sens.push(phi.0[usize::from(i)]);
        }
        let weight = if i < 3 { 1.0 } else { 1e3 };
        let _ = plan.rows.push(TargetRowSpec { event: 0, kind: RowKind::State(i), weight, rate: 0.0, sens });
    }
    plan.validate().map_err(EarthMoonUplinkError::Plan)?;
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timeline_follows_the_rules_and_a_short_transfer_is_refused() {
        let t0 = Epoch(7.6e8);
        let opps = timeline(t0, Epoch(t0.0 + 15.0 * DAY_S), &TcmDays::RULES).unwrap();
        let days = |e: Epoch| (e.0 - t0.0) / DAY_S;
        assert_eq!(
            opps.iter().map(|o| (days(o.od_start), days(o.od_end), days(o.tcm))).collect::<Vec<_>>(),
            [(0.0, 1.0, 2.0), (6.0, 7.0, 8.0)]
        );
        // TCM1 within its 2–8 d bounds, TCM2 at least 5.5 d after it.
        assert!(days(opps[0].tcm) >= 2.0 && days(opps[0].tcm) <= 8.0 && days(opps[1].tcm) - days(opps[0].tcm) >= 5.5);
        let e = timeline(t0, Epoch(t0.0 + 10.9 * DAY_S), &TcmDays::RULES).unwrap_err().to_string();
        assert!(e.contains("too short"), "{e}");
        // Moved within the bounds, each TCM keeps its day of tracking and
        // of cut-off; outside them, refused by the bound.
        let moved = timeline(t0, Epoch(t0.0 + 15.0 * DAY_S), &TcmDays([4.5, 10.5])).unwrap();
        assert_eq!(
            moved.iter().map(|o| (days(o.od_start), days(o.od_end), days(o.tcm))).collect::<Vec<_>>(),
            [(2.5, 3.5, 4.5), (8.5, 9.5, 10.5)]
        );
        for (bad, what) in
            [([1.5, 8.0], "2 to 8 days"), ([8.5, 14.0], "2 to 8 days"), ([3.0, 8.0], "5.5 days after TCM1"), ([f64::NAN, 8.0], "2 to 8")]
        {
            let e = timeline(t0, Epoch(t0.0 + 15.0 * DAY_S), &TcmDays(bad)).unwrap_err().to_string();
            assert!(e.contains(what), "{bad:?}: {e}");
        }
        let e = timeline(t0, Epoch(t0.0 + 15.0 * DAY_S), &TcmDays([2.0, 12.5])).unwrap_err().to_string();
        assert!(e.contains("too short"), "{e}");
    }
}
