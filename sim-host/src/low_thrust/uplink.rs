//! The low-thrust kind's navigation timeline along a design: the nominal
//! as it is flown, and one DG plan per TCM (docs/METHODS.md §10.6;
//! docs/scenarios/margo.md, "Navigation").
//!
//! **The nominal as flown.** The collocated trajectory meets its nodes
//! to the mesh's tolerance, but re-flown open loop from the departure it
//! drifts (the design lingers near the unstable L2 point, e-folding in
//! weeks). The nominal the spacecraft flies is therefore the design's
//! control open loop from each TCM, with a nominal cold-gas impulse at
//! each TCM that re-aims it at the collocated position at the next TCM
//! (the last at the target's position at arrival): phase `k` starts at
//! `t_k` from the state flown there plus `Δv_k`, found by Newton's method
//! on `r(t_{k+1}) = r*(t_{k+1})` with `Φ_rv` of the phase. These impulses
//! are deterministic (the design's, not the navigation's).
//!
//! **Plans.** Each TCM `k` has its own plan (an 800-day cruise with a TCM
//! a month holds more TCMs and tracking epochs than one plan's
//! capacities; the ground uplinks the next plan after each TCM): the OD
//! arc `[t_k − c − a, t_k − c]` (a days of tracking, c of cut-off), the TCM
//! at `t_k`, the plan's end at the next guidance epoch. The law is DG with
//! `q = 0` on `Φ(t_k, t_{k+1})` of the nominal (the position at the next
//! TCM, or the target's at arrival). The filter starts each arc from the
//! scenario's initial 1σ as its a priori (each arc its own OD, as the
//! ground's arcs are), and carries the Gauss–Markov processes as white
//! acceleration noise of their largest variance along the arc,
//! `q = 2 τ max_t λ_max(G Σ_ω Gᵀ)`: the white limit of a process of
//! correlation time τ for spans longer than τ, larger within a pass
//! (where the process is nearly a bias), so the filter is conservative
//! there.

use crate::low_thrust::process_noise::{acceleration_variance, extended_stm, ProcessNoise};
use crate::low_thrust::profile::{ControlProfile, DesignNode, OpenLoop};
use crate::physics::dop853::{integrate, Control, IntegrationError, Tolerances};
use crate::physics::ephemeris::DAY_S;
use crate::physics::heliocentric::{HeliocentricDynamics, SolarError};
use crate::physics::thruster::G0_M_S2;
use crate::physics::time::iso_tdb;
use guidance_core::plan::{GuidanceLaw, NavSource, Node, Plan, PlanError, TcmSlot, PLAN_VERSION};
use guidance_core::{Epoch, Stm};
use serde::{Deserialize, Serialize};

/// The tolerances of every flight of this kind (the design's
/// re-propagation's: rtol 10⁻¹², steps of at most 5 days).
pub const FLIGHT: Tolerances = Tolerances { rtol: 1e-12, atol: 1e-9, error_components: 7, h_max: 5.0 * DAY_S, max_steps: 1_000_000 };

/// A nominal impulse of the nominal as flown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NominalImpulse {
    /// Its TCM's epoch, ISO TDB.
    pub tcm_tdb: String,
    /// The impulse, ICRF, m/s.
    pub dv_mps: [f64; 3],
    /// Its cold gas, kg.
    pub cold_gas_kg: f64,
}

/// The largest miss of a nominal impulse's re-aim at the next guidance
/// epoch, km: a few times the flow's reproducibility where the nominal
/// leaves L2 ([`FlownNominal::new`]), far inside the navigation's errors.
pub const AIM_KM: f64 = 1.0;

/// What the navigation reads of `design.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignFile {
    /// The scenario's name.
    pub name: String,
    /// Propellant of the design, kg.
    pub propellant_kg: f64,
    /// The TCM epochs, ISO TDB, by the design scenario's `[plan]`.
    #[serde(default)]
    pub tcms: Vec<String>,
    /// The nodes.
    pub nodes: Vec<DesignNode>,
}

/// Why the nominal could not be flown or planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UplinkError {
    /// Too few nodes, or epochs out of order.
    #[error("the design: {0}")]
    Design(String),
    /// A TCM outside the transfer, or out of order.
    #[error("TCM {index} at {epoch}: {why}")]
    Tcm {
        /// From 1.
        index: usize,
        /// ISO TDB.
        epoch: String,
        /// What is wrong.
        why: &'static str,
    },
    /// A flight stopped.
    #[error("the nominal flown from {from} to {to}: {why}")]
    Flight {
        /// ISO TDB.
        from: String,
        /// ISO TDB.
        to: String,
        /// Why.
        why: String,
    },
    /// Newton's method did not re-aim a phase.
    #[error(
        "the nominal impulse at TCM {index} did not converge: {miss_km:.3e} km from the collocated position at the next guidance epoch"
    )]
    Aim {
        /// From 1.
        index: usize,
        /// The last miss, km.
        miss_km: f64,
    },
    /// More chain nodes than a plan holds.
    #[error("TCM {index}: {nodes} chain nodes (its tracking epochs among them) exceed a plan's {capacity}; shorten the OD arc")]
    Capacity {
        /// From 1.
        index: usize,
        /// Nodes asked.
        nodes: usize,
        /// A plan's capacity.
        capacity: usize,
    },
    /// A plan failed its own validation.
    #[error("TCM {index}'s plan: {error:?}")]
    Plan {
        /// From 1.
        index: usize,
        /// Why.
        error: PlanError,
    },
}

/// A flight of this kind that stopped, between ISO TDB epochs.
pub(crate) fn flight_error(from: f64, to: f64, e: IntegrationError<SolarError>) -> UplinkError {
    UplinkError::Flight { from: iso_tdb(Epoch(from)), to: iso_tdb(Epoch(to)), why: e.to_string() }
}

/// The propellant a cold-gas impulse of `dv_kms` burns from `mass_kg`
/// (Tsiolkovsky), kg: `m (1 − e^{−|Δv|/(Isp g₀)})`.
pub fn cold_gas_kg(mass_kg: f64, dv_kms: &[f64; 3], isp_s: f64) -> f64 {
    let dv = 1e3 * (dv_kms[0] * dv_kms[0] + dv_kms[1] * dv_kms[1] + dv_kms[2] * dv_kms[2]).sqrt();
    mass_kg * (1.0 - (-dv / (isp_s * G0_M_S2)).exp())
}

/// `x` after an impulse `dv_kms` burnt by cold gas.
pub fn burnt(x: &[f64; 7], dv_kms: &[f64; 3], isp_s: f64) -> [f64; 7] {
    let mut y = *x;
    for i in 0..3 {
        y[3 + i] += dv_kms[i];
    }
    y[6] -= cold_gas_kg(x[6], dv_kms, isp_s);
    y
}

/// The nominal as flown (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlownNominal {
    /// The design's control.
    pub profile: ControlProfile,
    /// Departure.
    pub departure: Epoch,
    /// Arrival.
    pub arrival: Epoch,
    /// The TCMs.
    pub tcms: Vec<Epoch>,
    /// The nominal impulse at each TCM, km/s.
    pub impulses_kms: Vec<[f64; 3]>,
    /// The cold gas each burns, kg.
    pub impulses_kg: Vec<f64>,
    /// Each phase's first state: the departure's, then the state just
    /// after each TCM's nominal impulse.
    pub starts: Vec<[f64; 7]>,
    /// The collocated state at arrival (the target's position and
    /// velocity, the design's final mass).
    pub goal: [f64; 7],
    /// The nominal's state at arrival.
    pub end: [f64; 7],
    /// The cold gas's Isp, s.
    pub cold_gas_isp_s: f64,
}

impl FlownNominal {
    /// The nominal of the design `nodes` with TCMs at `tcms`, its impulses
    /// burnt by cold gas of `isp_s`.
    pub fn new(dynamics: &HeliocentricDynamics, nodes: &[DesignNode], tcms: &[Epoch], isp_s: f64) -> Result<FlownNominal, UplinkError> {
        if nodes.len() < 2 || nodes.windows(2).any(|p| p[1].epoch_s.partial_cmp(&p[0].epoch_s) != Some(core::cmp::Ordering::Greater)) {
            return Err(UplinkError::Design("at least two nodes, in time order".into()));
        }
        let profile = ControlProfile::of(nodes);
        let (t0, tf) = (nodes[0].epoch_s, nodes[nodes.len() - 1].epoch_s);
        let mut prev = t0;
        for (k, t) in tcms.iter().enumerate() {
            if !(t.0 > prev && t.0 < tf) {
                let why = if t.0 > t0 && t.0 < tf { "TCMs must be in time order" } else { "must lie inside the transfer" };
                return Err(UplinkError::Tcm { index: k + 1, epoch: iso_tdb(*t), why });
            }
            prev = t.0;
        }
        let ol = OpenLoop { dynamics, profile: &profile };
        let fly = |a: f64, x: &[f64; 7], b: f64| {
            integrate(&ol, a, x, b, &FLIGHT, |_| Control::Continue).map(|r| r.1).map_err(|e| flight_error(a, b, e))
        };
        // The collocated state at t: the last node at or before it, flown on.
        let collocated = |t: f64| -> Result<[f64; 7], UplinkError> {
            let k = nodes.partition_point(|n| n.epoch_s <= t).saturating_sub(1);
            fly(nodes[k].epoch_s, &nodes[k].state, t)
        };
        let goal = nodes[nodes.len() - 1].state;
        let mut starts = vec![nodes[0].state];
        let mut impulses = Vec::with_capacity(tcms.len());
        let mut impulses_kg = Vec::with_capacity(tcms.len());
        let (mut t, mut x) = (t0, nodes[0].state);
        for (k, tk) in tcms.iter().enumerate() {
            x = fly(t, &x, tk.0)?;
            t = tk.0;
            let next = tcms.get(k + 1).map_or(tf, |e| e.0);
            let aim = if next == tf { goal } else { collocated(next)? };
            // Newton on r(t_{k+1}) = r*, ∂r/∂Δv = Φ_rv (the flown throttle
            // follows the mass, so the cold gas burnt does not move the
            // trajectory). The flow is reproducible to a few hundred metres
            // where the nominal leaves L2 (DOP853 at rtol 10⁻¹² against
            // 10⁻¹³, TCM 18 of the baseline): the best iterate is kept, and
            // the iteration stops when the step is below 1 µm/s.
            let mut dv = [0.0; 3];
            let mut best = (f64::INFINITY, dv);
            for _ in 0..12 {
                // Φ_rv only: the noise block's τ (a day) is not used.
                let (y, phi) = extended_stm(dynamics, &profile, DAY_S, t, &burnt(&x, &dv, isp_s), next, &FLIGHT)
                    .map_err(|e| flight_error(t, next, e))?;
                let miss: [f64; 3] = core::array::from_fn(|i| y[i] - aim[i]);
                let miss_km = (miss[0] * miss[0] + miss[1] * miss[1] + miss[2] * miss[2]).sqrt();
                if miss_km < best.0 {
                    best = (miss_km, dv);
                }
                if miss_km < 1e-6 {
                    break;
                }
                let rv: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| phi[i][3 + j]));
                let Some(step) = solve3(&rv, &miss) else { break };
                for i in 0..3 {
                    dv[i] -= step[i];
                }
                if (step[0] * step[0] + step[1] * step[1] + step[2] * step[2]).sqrt() < 1e-9 {
                    break;
                }
            }
            let (miss_km, dv) = best;
            if miss_km.is_nan() || miss_km >= AIM_KM {
                return Err(UplinkError::Aim { index: k + 1, miss_km });
            }
            impulses_kg.push(cold_gas_kg(x[6], &dv, isp_s));
            x = burnt(&x, &dv, isp_s);
            impulses.push(dv);
            starts.push(x);
        }
        let end = fly(t, &x, tf)?;
        Ok(FlownNominal {
            profile,
            departure: Epoch(t0),
            arrival: Epoch(tf),
            tcms: tcms.to_vec(),
            impulses_kms: impulses,
            impulses_kg,
            starts,
            goal,
            end,
            cold_gas_isp_s: isp_s,
        })
    }

    /// The nominal impulses as a campaign writes them (`impulses.json`).
    pub fn impulses(&self) -> Vec<NominalImpulse> {
        self.tcms
            .iter()
            .zip(&self.impulses_kms)
            .zip(&self.impulses_kg)
            .map(|((t, dv), kg)| NominalImpulse { tcm_tdb: iso_tdb(*t), dv_mps: dv.map(|v| 1e3 * v), cold_gas_kg: *kg })
            .collect()
    }

    /// The phase `t` lies in: the number of TCMs strictly before it (a TCM's
    /// own epoch belongs to the phase before its impulse).
    pub fn phase_of(&self, t: f64) -> usize {
        self.tcms.partition_point(|e| e.0 < t)
    }

    /// The phase's start epoch.
    pub fn phase_start(&self, phase: usize) -> f64 {
        if phase == 0 {
            self.departure.0
        } else {
            self.tcms.get(phase - 1).map_or(self.arrival.0, |e| e.0)
        }
    }

    /// The nominal's state at `t` (before the impulse at a TCM's epoch).
    pub fn state(&self, dynamics: &HeliocentricDynamics, t: f64) -> Result<[f64; 7], UplinkError> {
        Ok(self.states(dynamics, &[t])?.first().copied().unwrap_or(self.end))
    }

    /// The nominal's states at `epochs`, each flown on from the one before
    /// it in the same phase (ascending epochs fly each phase once), else
    /// from its phase's start.
    pub fn states(&self, dynamics: &HeliocentricDynamics, epochs: &[f64]) -> Result<Vec<[f64; 7]>, UplinkError> {
        let ol = OpenLoop { dynamics, profile: &self.profile };
        let mut out = Vec::with_capacity(epochs.len());
        let mut at: Option<(usize, f64, [f64; 7])> = None;
        for &t in epochs {
            let p = self.phase_of(t);
            let (a, x) = match at {
                Some((q, a, x)) if q == p && a <= t => (a, x),
                _ => (self.phase_start(p), self.starts.get(p).copied().unwrap_or(self.end)),
            };
            let y = integrate(&ol, a, &x, t, &FLIGHT, |_| Control::Continue).map(|r| r.1).map_err(|e| flight_error(a, t, e))?;
            at = Some((p, t, y));
            out.push(y);
        }
        Ok(out)
    }
}

/// `M⁻¹ b` by Cramer's rule; `None` when `M` is singular.
fn solve3(m: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    if !(d.abs() > 0.0 && d.is_finite()) {
        return None;
    }
    Some(core::array::from_fn(|c| {
        let mut a = *m;
        for r in 0..3 {
            a[r][c] = b[r];
        }
        det(&a) / d
    }))
}

/// The navigation's rules and tuning for this kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timeline {
    /// Days of tracking in each TCM's OD arc.
    pub arc_d: f64,
    /// Days from the arc's end (the data cut-off) to the TCM.
    pub cutoff_d: f64,
}

/// Each TCM's OD arc `(od_start, od_end)`: `arc_d` days to the cut-off,
/// `cutoff_d` before the TCM, starting no earlier than half a day after
/// the previous TCM (or the departure).
pub fn arcs(departure: Epoch, tcms: &[Epoch], timeline: &Timeline) -> Vec<(Epoch, Epoch)> {
    let mut prev = departure.0;
    tcms.iter()
        .map(|t| {
            let end = t.0 - timeline.cutoff_d * DAY_S;
            let start = (end - timeline.arc_d * DAY_S).max(prev + 0.5 * DAY_S);
            prev = t.0;
            (Epoch(start.min(end - 3600.0)), Epoch(end))
        })
        .collect()
}

/// The filter's tuning common to every plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterTuning {
    /// Gate on `ν²/S`.
    pub gate_nis: f64,
    /// The a priori variances at each arc's start, km², km²/s².
    pub prior_var: [f64; 6],
}

/// TCM `k`'s plan (module documentation): its chain through the tracking
/// epochs `measurements` (inside its arc, ascending), with the filter on
/// them, or the ground's fix at its cut-off when there are none and
/// `filter` is `None`.
pub fn tcm_plan(
    dynamics: &HeliocentricDynamics,
    nominal: &FlownNominal,
    noise: &ProcessNoise,
    arc: (Epoch, Epoch),
    k: usize,
    measurements: &[Epoch],
    filter: Option<FilterTuning>,
) -> Result<Plan, UplinkError> {
    let tk = nominal.tcms.get(k).copied().ok_or(UplinkError::Tcm { index: k + 1, epoch: String::new(), why: "no such TCM" })?;
    let end = nominal.tcms.get(k + 1).copied().unwrap_or(nominal.arrival);
    if !(arc.0 .0 >= nominal.phase_start(k) && arc.1 .0 < tk.0) {
        return Err(UplinkError::Tcm {
            index: k + 1,
            epoch: iso_tdb(tk),
            why: "its OD arc must lie after the previous TCM and end before it",
        });
    }
    let mut epochs = vec![arc.0];
    epochs.extend(measurements.iter().filter(|e| e.0 > arc.0 .0 && e.0 < arc.1 .0));
    epochs.extend([arc.1, tk, end]);
    let mut plan = Plan {
        version: PLAN_VERSION,
        law: GuidanceLaw::Differential { q_s2: 0.0 },
        horizon: 0,
        nav: if filter.is_some() { NavSource::OnboardFilter } else { NavSource::GroundFix },
        gate_nis: filter.map_or(25.0, |f| f.gate_nis),
        process_noise_psd: 0.0,
        prior_var: filter.map_or([1.0; 6], |f| f.prior_var),
        arc_prior_var: [0.0; 6],
        start: arc.0,
        end,
        tcms: heapless::Vec::new(),
        events: heapless::Vec::new(),
        rows: heapless::Vec::new(),
        nodes: heapless::Vec::new(),
    };
    if epochs.len() > plan.nodes.capacity() {
        return Err(UplinkError::Capacity { index: k + 1, nodes: epochs.len(), capacity: plan.nodes.capacity() });
    }
    let tau = noise.tau_s();
    let mut x = nominal.state(dynamics, arc.0 .0)?;
    let mut q_max: f64 = 0.0;
    let mut dg = Stm::IDENTITY;
    for (i, e) in epochs.iter().enumerate() {
        let stm = if i == 0 {
            Stm::IDENTITY
        } else {
            let a = epochs[i - 1].0;
            // Across the TCM the phase after its impulse.
            let from = if a == tk.0 { nominal.starts.get(k + 1).copied().unwrap_or(x) } else { x };
            let (y, phi) =
                extended_stm(dynamics, &nominal.profile, tau, a, &from, e.0, &FLIGHT).map_err(|err| flight_error(a, e.0, err))?;
            x = y;
            Stm(core::array::from_fn(|r| core::array::from_fn(|c| phi[r][c])))
        };
        if e.0 <= arc.1 .0 {
            q_max = q_max.max(acceleration_variance(noise, dynamics.srp_km3_s2, &x, &nominal.profile.flown(e.0, x[6])));
        }
        if i == epochs.len() - 1 {
            dg = stm;
        }
        let _ = plan.nodes.push(Node { epoch: *e, nominal: core::array::from_fn(|j| x[j]), stm });
    }
    plan.process_noise_psd = if filter.is_some() { 2.0 * tau * q_max } else { 0.0 };
    let _ = plan.tcms.push(TcmSlot { od_start: arc.0, od_end: arc.1, epoch: tk, dg_stm: dg });
    plan.validate().map_err(|error| UplinkError::Plan { index: k + 1, error })?;
    Ok(plan)
}
