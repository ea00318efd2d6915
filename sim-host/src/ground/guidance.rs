//! The ground's guidance updates: at each TCM cut-off, target guidance and
//! differential guidance re-linearised about a reference flown through the
//! navigation solution, iterated to the nonlinear solution of the same law
//! (docs/METHODS.md §7; the message is [`guidance_core::guidance_update`]).
//!
//! From the estimate `x̂` at its node `a` (the ground fix at the cut-off,
//! or the on-board filter's last solution of the arc):
//!
//! 1. the legs `a → tₖ` along the reference from `x̂`
//!    ([`super::filter::Ground::fly`], with the nominal's deterministic
//!    maneuvers), and `δx̃ₖ` carried along them as the executive will;
//! 2. pass 0: the plan's own (nominal-linearised) solution at `δx̃ₖ`, the
//!    first planned sequence `Δv_pl`;
//! 3. passes `p = 1 … N`: fly `x_ρ(tₖ)` with `Δv_pl` to the events ahead
//!    (TG: every TCM from `k` on and the end; DG: to `tₖ₊₁`) with the STM
//!    of each segment between TCMs, build the update about it, record the
//!    reference's misses, and solve the law with it
//!    ([`guidance_core::exec::solve_tcm`], the executive's own function):
//!    the new `Δv_pl`.
//!
//! The last pass's update is uplinked; the executive then computes the
//! same command, bit for bit. Each pass is one Newton step of the
//! nonlinear problem (TG: the minimum-norm sequence that puts every C/A
//! at its nominal epoch with its target values; DG: reach the nominal
//! position at `tₖ₊₁`), so the misses fall quadratically until the
//! integrator's floor.
//!
//! With `tg_solve = "multiple"` ([`TgSolve::Multiple`]) TG's steps 2–3 are
//! the multiple-shooting solve of [`super::shooting`] instead, whose last
//! linearisation is the update uplinked.
//!
//! TG rows about the reference are evaluated at its own closest approach
//! `t_ρ` of each flyby, located on the reference: gradients `c_ρ` there,
//! altitude and latitude misses there (what the campaign measures on the
//! truth), and for the trigger, which asks for the C/A at the nominal
//! epoch `tₑ`, the value `g` takes at `tₑ` to first order,
//! `ġ (tₑ − t_ρ)`, with `ġ = |v_rel|² − μ_b/|r_rel|` at the C/A (the
//! two-body rate of `(r − r_b)·(v − v_b)`; Jupiter's tide is 10⁻⁴ of it).
//! Where the flyby's C/A epoch is free (the plan's `free_time_s`), each row
//! also carries its quantity's rate at `t_ρ` (the column of the C/A
//! shift), its constant is built from the quantity at `tₑ` to first order
//! (the value plus the rate times `tₑ − t_ρ`), which the flight code's
//! elimination of the shift takes back to the C/A, and the trigger misses
//! only by how far the C/A falls outside its window.

use super::filter::{Burn, Ground, RecentreError};
use super::shooting::TargetShooting;
use crate::physics::body::Body;
use crate::physics::propagate::{Approach, ApproachSpec, Maneuver, PropagationError, Propagator};
use crate::physics::vec3::{cross, unit};
use crate::tour::flyby_rows::{flyby_gradients, flyby_rates, row_times};
use crate::tour::nominal::FlybyReport;
use guidance_core::exec::{solve_tcm, Guidance, Solution};
use guidance_core::guidance_update::{LawUpdate, RowUpdate};
use guidance_core::plan::{EventKind, Plan, RowKind, MAX_ROWS, MAX_TCMS};
use guidance_core::reference::Leg;
use guidance_core::tg::TgProblem;
use guidance_core::{DeltaV, Epoch, StateDev, Stm};

/// Why no update could be built for a TCM; the executive flies the plan's
/// rows for it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GuidanceFailure {
    /// The reference could not be flown.
    #[error("reference propagation: {0}")]
    Propagation(String),
    /// A flyby ahead has no closest approach on the reference.
    #[error("{0} not found on the reference")]
    FlybyLost(String),
    /// The law could not be solved with the update.
    #[error("solve: {0}")]
    Solve(String),
    /// A pass missed the targets by more than the pass before it.
    #[error("pass {pass} diverges: largest miss {miss:.3e} after {previous:.3e}")]
    Diverged {
        /// The pass (1-based).
        pass: usize,
        /// Its largest weighted miss (TG) or position miss in km (DG).
        miss: f64,
        /// The previous pass's.
        previous: f64,
    },
    /// The multiple-shooting solve did not converge, even by continuation
    /// ([`super::shooting`]).
    #[error("multiple shooting not converged: continuation reached {scale:.3} of the deviation; merit {miss:.3e} tolerances after {iterations} iterations")]
    NotConverged {
        /// The share of the deviation the last converged stage reached.
        scale: f64,
        /// The merit of the last iteration, in tolerances
        /// ([`super::shooting`]).
        miss: f64,
        /// Iterations over all stages.
        iterations: usize,
    },
    /// More legs or rows than an update holds.
    #[error("{0} exceed the update's capacity")]
    Capacity(&'static str),
    /// The plan or the estimate does not give what the update needs.
    #[error("{0}")]
    Plan(String),
}

impl From<RecentreError> for GuidanceFailure {
    fn from(e: RecentreError) -> Self {
        GuidanceFailure::Propagation(e.to_string())
    }
}

impl From<PropagationError> for GuidanceFailure {
    fn from(e: PropagationError) -> Self {
        GuidanceFailure::Propagation(e.to_string())
    }
}

/// The converged update of one TCM and how the passes went.
#[derive(Debug, Clone)]
pub struct Iterated {
    /// The update to uplink (built on the last pass's reference).
    pub update: Guidance<MAX_TCMS, MAX_ROWS>,
    /// The command it gives.
    pub command: DeltaV,
    /// Per pass: the reference's largest miss (TG: `max |w f|`, in row
    /// tolerances, over the flybys it reaches; DG: the position miss at
    /// `tₖ₊₁`, km).
    pub misses: Vec<f64>,
    /// Flybys the last pass's reference did not reach: their rows kept
    /// the nominal linearisation in the update.
    pub lost: Vec<String>,
    /// The impulses the last solve plans from this TCM on (TG: the whole
    /// sequence; DG: this TCM's).
    pub sequence: Vec<DeltaV>,
    /// `Some(why)`: the solve did not converge all the way and the update
    /// uplinked is the best it reached: a pass diverged and this is the
    /// update whose solution was flown with the smallest miss (the misses
    /// stop there), or the continuation stopped short of the deviation and
    /// this is its last converged stage's.
    pub stalled: Option<String>,
    /// TG by multiple shooting: the continuation stages solved (1: the
    /// direct solve converged); 0 for the passes.
    pub stages: usize,
    /// TG by multiple shooting: the converged patch states (epoch, state
    /// before the impulse at a TCM), the next TCM's warm start.
    pub patches: Vec<(Epoch, [f64; 6])>,
}

/// What the last TCM's solve planned, carried to the next one as its
/// start.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Planned {
    /// The impulses from this TCM on.
    pub sequence: Vec<DeltaV>,
    /// The patch states of the multiple shooting (empty for the passes).
    pub patches: Vec<(Epoch, [f64; 6])>,
}

impl Planned {
    /// What `it` plans for the TCM after its own.
    pub fn after(it: &Iterated) -> Planned {
        Planned { sequence: it.sequence.get(1..).unwrap_or(&[]).to_vec(), patches: it.patches.clone() }
    }
}

/// How the ground solves TG's nonlinear problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TgSolve {
    /// Multiple shooting with patch nodes at the TCMs ahead (one flyby per
    /// arc), step halving and continuation on the deviation (the module
    /// `ground::shooting`).
    Multiple,
    /// Single shooting: passes of one Gauss–Newton step each through every
    /// flyby ahead, with step halving. The default until multiple shooting
    /// converges on every TCM (README, "TG's ground solve by multiple
    /// shooting").
    #[default]
    Single,
}

/// Step halvings a pass may take before the iteration is divergent.
pub const HALVINGS: usize = 3;

/// A reference that misses by less than this (TG: row tolerances; DG:
/// km) has converged: its update is solved and the passes stop. A
/// thousandth of a tolerance (1 m of altitude) is far below the
/// navigation errors and near the integrator's floor through one flyby.
pub const CONVERGED: f64 = 1e-3;

/// A law's terms about one reference.
struct Terms {
    law: LawUpdate<MAX_TCMS, MAX_ROWS>,
    /// The largest miss over the rows the reference reaches.
    miss: f64,
    /// Flybys it does not reach (TG).
    lost: Vec<String>,
}

/// What the ground needs to build guidance updates.
pub struct GuidanceGround<'a> {
    /// The ground's propagator (the truth's force model).
    pub prop: &'a Propagator<'a>,
    /// The plan flown.
    pub plan: &'a Plan,
    /// Its [`Plan::id`].
    pub plan_id: u32,
    /// The nominal's flybys (bodies, C/A altitudes and latitudes), by label.
    pub flybys: &'a [FlybyReport],
    /// The nominal's deterministic maneuvers (EU1).
    pub maneuvers: &'a [Maneuver],
    /// The nominal state at the end of the phase.
    pub end_state: [f64; 6],
    /// TG's solve.
    pub tg_solve: TgSolve,
}

/// A reference flown from `tₖ` with a planned sequence: per segment
/// between guidance epochs its start, STM and the approaches in it.
struct Flight {
    /// Segment starts `tₖ, tₖ₊₁, …`; the last segment ends at `end`.
    starts: Vec<Epoch>,
    /// `Φ_ρ` over each segment.
    stms: Vec<Stm>,
    /// Approaches located in each segment, with `Φ_ρ(segment start, t_ρ)`.
    approaches: Vec<Vec<Approach>>,
    /// The state at the end of the last segment.
    end_state: [f64; 6],
}

/// Dispersed references pass farther from the moons than the design's
/// 2·10⁴ km: minima up to this distance count as flybys.
pub(crate) const FLYBY_RANGE_KM: f64 = 2e5;

/// A reference's C/A of a flyby lies within this of the nominal epoch.
pub(crate) const FLYBY_WINDOW_S: f64 = 2.0 * 86_400.0;

impl GuidanceGround<'_> {
    /// The update for TCM `k` from the estimate `dx` (deviation from the
    /// nominal) at chain node `a`, after `passes ≥ 1` passes (DG, and TG
    /// by single shooting), starting from what the last TCM planned (the
    /// sequence from TCM `k` on and, for multiple shooting, its patch
    /// states; `None` or an empty sequence: the plan's own solution).
    pub fn iterate(&self, k: usize, a: usize, dx: &StateDev, passes: u32, planned: Option<&Planned>) -> Result<Iterated, GuidanceFailure> {
        let plan = self.plan;
        let slot = plan.tcms.get(k).ok_or_else(|| GuidanceFailure::Plan(format!("no TCM {k}")))?;
        let node = |t: Epoch| plan.node_at(t).ok_or_else(|| GuidanceFailure::Plan(format!("{} s is not a chain node", t.0)));
        let tcm_node = node(slot.epoch)?;
        let nominal_at = |n: usize| plan.nodes.get(n).map(|nd| nd.nominal);
        let x_a: [f64; 6] = {
            let nom = nominal_at(a).ok_or_else(|| GuidanceFailure::Plan(format!("no chain node {a}")))?;
            core::array::from_fn(|i| nom[i] + dx[i])
        };
        if a >= tcm_node {
            return Err(GuidanceFailure::Plan(format!("the estimate's node {a} is not before TCM {k}'s node {tcm_node}")));
        }
        // 1. The legs a → tₖ along the reference, and δx̃ₖ carried on them.
        let burns: Vec<Burn> =
            self.maneuvers.iter().map(|&maneuver| Burn { maneuver, nominal_kms: [0.0; 3], magnitude: 0.0, pointing_rad: 0.0 }).collect();
        let to_tcm = Ground { prop: self.prop, plan, plan_id: self.plan_id }.fly(a, &x_a, tcm_node, &burns)?;
        let mut legs = heapless::Vec::new();
        for leg in &to_tcm.update.legs {
            legs.push(*leg).map_err(|_| GuidanceFailure::Capacity("legs from the estimate to the TCM"))?;
        }
        let dx_k = legs.iter().fold(*dx, |d, leg: &Leg| leg.carry(&d));
        let x_k = to_tcm.states.last().copied().ok_or_else(|| GuidanceFailure::Plan("no leg to the TCM".into()))?;
        let nom_k = nominal_at(tcm_node).unwrap_or(x_k);
        let rho_k: [f64; 6] = core::array::from_fn(|i| x_k[i] - nom_k[i]);
        let mut update = Guidance {
            plan_id: self.plan_id,
            tcm: u8::try_from(k).map_err(|_| GuidanceFailure::Capacity("TCM index"))?,
            cutoff: slot.od_end,
            first: u16::try_from(a + 1).map_err(|_| GuidanceFailure::Capacity("chain nodes"))?,
            legs,
            law: LawUpdate::Differential { stm: Stm::IDENTITY, offset: [0.0; 6] },
        };
        let mut scratch = TgProblem::new();
        let solve = |u: Option<&Guidance<MAX_TCMS, MAX_ROWS>>, scratch: &mut TgProblem<MAX_ROWS, MAX_TCMS>| {
            solve_tcm(plan, k, &dx_k, u, scratch).map_err(|e| GuidanceFailure::Solve(format!("{e:?}")))
        };
        // TG by multiple shooting: the converged rows uplinked.
        if let (guidance_core::plan::GuidanceLaw::Target(_), TgSolve::Multiple) = (plan.law, self.tg_solve) {
            let shot = TargetShooting::new(self, k, x_k, nom_k, &update)?.solve(planned)?;
            update.law = shot.law;
            let solution = solve(Some(&update), &mut scratch)?;
            let (command, sequence) = (solution.now(), sequence_of(&solution));
            return Ok(Iterated {
                update,
                command,
                misses: shot.misses,
                lost: Vec::new(),
                sequence,
                stalled: shot.reached.map(|s| format!("continuation reached {s:.3} of the deviation, the update about it flown")),
                stages: shot.stages,
                patches: shot.patches,
            });
        }
        // 2. The first planned sequence.
        let mut sequence = match planned {
            Some(p) if !p.sequence.is_empty() => p.sequence.clone(),
            _ => sequence_of(&solve(None, &mut scratch)?),
        };
        // 3. The passes.
        let terms = |seq: &[DeltaV]| match plan.law {
            guidance_core::plan::GuidanceLaw::Target(_) => self.target_terms(k, &x_k, &rho_k, seq),
            guidance_core::plan::GuidanceLaw::Differential { .. } => self.differential_terms(k, &x_k, &rho_k, seq),
        };
        let mut misses: Vec<f64> = Vec::new();
        let mut flown: Option<(Vec<DeltaV>, usize)> = None;
        let mut command = DeltaV::ZERO;
        let mut lost = Vec::new();
        // The update whose solution was flown as it came (no halving) and
        // missed least: what is uplinked if a later pass diverges.
        let mut best: Option<(f64, Iterated)> = None;
        let mut last: Option<Iterated> = None;
        for pass in 1..=passes.max(1) as usize {
            let mut t = terms(&sequence)?;
            let mut halvings = 0;
            if let (Some(&previous), Some((before, lost_before))) = (misses.last(), &flown) {
                let worse = |t: &Terms| t.lost.len() > *lost_before || (t.lost.len() == *lost_before && t.miss > previous && t.miss > 1.0);
                while worse(&t) {
                    if halvings == HALVINGS {
                        // The best update counts only if its flown solution
                        // improved on the sequence the iteration started from.
                        return match best.filter(|(m, _)| misses.first().is_some_and(|first| m < first)) {
                            Some((_, it)) => {
                                Ok(Iterated { stalled: Some(format!("pass {pass} diverged, the best update before it flown")), ..it })
                            }
                            None => Err(GuidanceFailure::Diverged { pass, miss: t.miss, previous }),
                        };
                    }
                    sequence =
                        sequence.iter().zip(before).map(|(a, b)| DeltaV(core::array::from_fn(|i| 0.5 * (a.0[i] + b.0[i])))).collect();
                    t = terms(&sequence)?;
                    halvings += 1;
                }
            }
            let previous = misses.last().copied();
            misses.push(t.miss);
            if let (0, Some(prev)) = (halvings, last.take()) {
                if t.lost.is_empty() && best.as_ref().is_none_or(|(m, _)| t.miss < *m) {
                    best = Some((t.miss, Iterated { misses: misses.clone(), ..prev }));
                }
            }
            flown = Some((sequence.clone(), t.lost.len()));
            lost = t.lost;
            update.law = t.law;
            let solution = solve(Some(&update), &mut scratch)?;
            command = solution.now();
            sequence = sequence_of(&solution);
            last = Some(Iterated {
                update: update.clone(),
                command,
                misses: Vec::new(),
                lost: lost.clone(),
                sequence: sequence.clone(),
                stalled: None,
                stages: 0,
                patches: Vec::new(),
            });
            // Converged: below a thousandth of a tolerance, or within one
            // tolerance and no longer halving (the floor the flybys make
            // of the integrator's error).
            let floor = previous.is_some_and(|p| t.miss < 1.0 && t.miss > 0.5 * p);
            if lost.is_empty() && (t.miss < CONVERGED || floor) {
                break;
            }
        }
        Ok(Iterated { update, command, misses, lost, sequence, stalled: None, stages: 0, patches: Vec::new() })
    }

    /// TG terms about the reference flown from `x_k` with `sequence`
    /// (`sequence[j − k]` at TCM `j`), and the largest weighted miss. A
    /// flyby the reference does not reach keeps its rows linearised about
    /// the nominal (the plan's sensitivities, `κ = 0`).
    fn target_terms(&self, k: usize, x_k: &[f64; 6], rho_k: &StateDev, sequence: &[DeltaV]) -> Result<Terms, GuidanceFailure> {
        let plan = self.plan;
        let ahead: Vec<usize> = plan.rows_ahead(k).collect();
        let t_k = plan.tcms[k].epoch;
        let bodies: Vec<ApproachSpec> = {
            let mut v: Vec<ApproachSpec> = Vec::new();
            for f in self.flybys.iter().filter(|f| f.epoch.0 > t_k.0) {
                if !v.iter().any(|s| s.body == f.body) {
                    v.push(ApproachSpec { body: f.body, max_distance_km: FLYBY_RANGE_KM });
                }
            }
            v
        };
        let flight = self.fly(k, x_k, sequence, &bodies)?;
        let mut rows = heapless::Vec::new();
        let mut worst: f64 = 0.0;
        let mut lost: Vec<String> = Vec::new();
        for &i in &ahead {
            let spec = &plan.rows[i];
            let event = &plan.events[usize::from(spec.event)];
            let about_nominal = || -> Result<RowUpdate<MAX_TCMS>, GuidanceFailure> {
                let sens = heapless::Vec::from_slice(&spec.sens[k..]).map_err(|_| GuidanceFailure::Capacity("sensitivities"))?;
                Ok(RowUpdate { sens, constant: 0.0, rate: spec.rate })
            };
            // The row's gradient, its value on the reference (the linear
            // one, and the miss), its rate, its segment and
            // Φ_ρ(segment start, t_ρ).
            let (c, (f, miss), rate, seg, phi_in) = match event.kind {
                EventKind::FixedEpoch => {
                    let RowKind::State(q) = spec.kind else {
                        return Err(GuidanceFailure::Plan(format!("row {i}: a fixed-epoch event with a flyby row")));
                    };
                    let q = usize::from(q);
                    let c: [f64; 6] = core::array::from_fn(|j| if j == q { 1.0 } else { 0.0 });
                    let seg = flight.starts.len() - 1;
                    let f = flight.end_state[q] - self.end_state[q];
                    (c, (f, f), 0.0, seg, flight.stms[seg])
                }
                EventKind::Flyby => {
                    let label = event.label.as_str();
                    let fb = self.flybys.iter().find(|f| f.label == label).ok_or_else(|| GuidanceFailure::FlybyLost(label.into()))?;
                    let found = nearest_approach(
                        flight.approaches.iter().enumerate().flat_map(|(s, v)| v.iter().map(move |a| (s, a))),
                        fb.body,
                        event.epoch,
                    );
                    let Some((seg, ca)) = found else {
                        if !lost.iter().any(|l| l == label) {
                            lost.push(label.into());
                        }
                        rows.push(about_nominal()?).map_err(|_| GuidanceFailure::Capacity("rows"))?;
                        continue;
                    };
                    let row = flyby_row(spec.kind, fb, event.epoch, ca)
                        .ok_or_else(|| GuidanceFailure::Plan(format!("row {i}: a state row on a flyby")))?;
                    let free = event.free_time_s;
                    (row.gradient, (row.linear(free), row.miss(free)), row.rate, seg, ca.stm.unwrap_or(Stm::IDENTITY))
                }
            };
            // sens[j] = c Φ_ρ(tⱼ, t_ρ): c Φ(t_seg, t_ρ) at the event's
            // segment, back through the segment STMs, zero after it.
            let mut sens = vec![[0.0; 6]; flight.starts.len()];
            sens[seg] = row_times(&c, &phi_in);
            for j in (0..seg).rev() {
                sens[j] = row_times(&sens[j + 1], &flight.stms[j]);
            }
            let mut constant = guidance_core::types::dot6(&sens[0], rho_k) - f;
            for ((s, dv), start) in sens.iter().zip(sequence).zip(&flight.starts) {
                if start.0 < event.epoch.0 && start.0 >= t_k.0 {
                    constant += s[3] * dv.0[0] + s[4] * dv.0[1] + s[5] * dv.0[2];
                }
            }
            worst = worst.max((spec.weight * miss).abs());
            let sens = heapless::Vec::from_slice(&sens[..plan.tcms.len() - k]).map_err(|_| GuidanceFailure::Capacity("sensitivities"))?;
            rows.push(RowUpdate { sens, constant, rate }).map_err(|_| GuidanceFailure::Capacity("rows"))?;
        }
        Ok(Terms { law: LawUpdate::Target { rows }, miss: worst, lost })
    }

    /// DG terms about the reference flown from `x_k` with `sequence[0]` to
    /// the next guidance epoch, and its position miss there (km).
    fn differential_terms(&self, k: usize, x_k: &[f64; 6], rho_k: &StateDev, sequence: &[DeltaV]) -> Result<Terms, GuidanceFailure> {
        let plan = self.plan;
        let flight = self.fly(k, x_k, &sequence[..1], &[])?;
        let next = plan.tcms.get(k + 1).map(|s| s.epoch);
        let target = match next {
            Some(t) => plan.node_at(t).and_then(|n| plan.nodes.get(n)).map(|n| n.nominal),
            None => Some(self.end_state),
        }
        .ok_or_else(|| GuidanceFailure::Plan(format!("TCM {} is not a chain node", k + 1)))?;
        let stm = flight.stms[0];
        let rho_next: [f64; 6] = core::array::from_fn(|i| flight.end_state[i] - target[i]);
        let dv = sequence[0].0;
        let after: [f64; 6] = core::array::from_fn(|i| rho_k[i] + if i >= 3 { dv[i - 3] } else { 0.0 });
        let mapped = stm.apply(&after);
        let offset: [f64; 6] = core::array::from_fn(|i| rho_next[i] - mapped[i]);
        let miss = (rho_next[0] * rho_next[0] + rho_next[1] * rho_next[1] + rho_next[2] * rho_next[2]).sqrt();
        Ok(Terms { law: LawUpdate::Differential { stm, offset }, miss, lost: Vec::new() })
    }

    /// Fly from `x_k` at TCM `k` with `sequence[j]` at TCM `k + j` (the
    /// nominal's maneuvers too), segment by segment to the next guidance
    /// epoch after the last impulse given (the end for TG's full
    /// sequence), each with its STM and the approaches to `bodies` in it.
    fn fly(&self, k: usize, x_k: &[f64; 6], sequence: &[DeltaV], bodies: &[ApproachSpec]) -> Result<Flight, GuidanceFailure> {
        let plan = self.plan;
        let mut starts: Vec<Epoch> = plan.tcms.iter().skip(k).map(|s| s.epoch).collect();
        let segments = sequence.len().min(starts.len());
        starts.truncate(segments);
        let ends: Vec<Epoch> = (0..segments).map(|s| plan.tcms.get(k + s + 1).map_or(plan.end, |n| n.epoch)).collect();
        let mut flight = Flight { starts, stms: Vec::new(), approaches: Vec::new(), end_state: *x_k };
        let mut x = *x_k;
        for (s, &end) in ends.iter().enumerate() {
            let t0 = flight.starts[s];
            let mut mans = vec![Maneuver { epoch: t0, dv_kms: sequence[s].0 }];
            mans.extend(self.maneuvers.iter().filter(|m| m.epoch.0 > t0.0 && m.epoch.0 <= end.0));
            let tr = self.prop.propagate(t0, &x, &[end], &mans, bodies, true)?;
            let last = tr.samples.last().ok_or(PropagationError::EpochBehind(end.0))?;
            x = last.state;
            flight.stms.push(last.stm.unwrap_or(Stm::IDENTITY));
            flight.approaches.push(tr.approaches);
        }
        flight.end_state = x;
        Ok(flight)
    }
}

/// The approach to `body` nearest the nominal epoch `t_e`, within
/// [`FLYBY_WINDOW_S`], among `approaches` (each with a tag, e.g. its
/// segment).
pub(crate) fn nearest_approach<'a, T>(
    approaches: impl Iterator<Item = (T, &'a Approach)>,
    body: Body,
    t_e: Epoch,
) -> Option<(T, &'a Approach)> {
    approaches
        .filter(|(_, a)| a.body == body && (a.epoch.0 - t_e.0).abs() < FLYBY_WINDOW_S)
        .min_by(|(_, a), (_, b)| (a.epoch.0 - t_e.0).abs().total_cmp(&(b.epoch.0 - t_e.0).abs()))
}

/// A flyby row at a reference's closest approach: its gradient there, its
/// value and its rate ([`TargetRowSpec::rate`]).
///
/// [`TargetRowSpec::rate`]: guidance_core::plan::TargetRowSpec::rate
#[derive(Debug, Clone, Copy)]
pub(crate) struct FlybyRow {
    /// `c_ρ` at the C/A.
    pub gradient: [f64; 6],
    /// The altitude or latitude miss at `t_ρ`; for the trigger, which
    /// asks for the C/A at `tₑ`, the value `g` takes at `tₑ` to first
    /// order, `ġ (tₑ − t_ρ)`.
    pub value: f64,
    /// The rate of the row's quantity at the C/A, row units per s.
    pub rate: f64,
    kind: RowKind,
    /// `tₑ − t_ρ`, s.
    early_s: f64,
}

impl FlybyRow {
    /// The value the update's constant is built from: with the event's
    /// time free, each row's quantity at `tₑ` to first order (`value +
    /// rate (tₑ − t_ρ)`), as the flight code's elimination of the shift
    /// reads it ([`guidance_core::tg`], "Free target times"); with the time
    /// fixed, the value.
    pub fn linear(&self, free_time_s: f64) -> f64 {
        if free_time_s > 0.0 && self.kind != RowKind::Trigger {
            self.value + self.rate * self.early_s
        } else {
            self.value
        }
    }

    /// The miss measured against the row's tolerance: with the event's
    /// time free, a trigger misses only by how far the C/A falls outside
    /// its window, in trigger units (`ġ (|tₑ − t_ρ| − τ_max)`).
    pub fn miss(&self, free_time_s: f64) -> f64 {
        if free_time_s > 0.0 && self.kind == RowKind::Trigger {
            self.value.signum() * (self.value.abs() - self.rate * free_time_s).max(0.0)
        } else {
            self.value
        }
    }
}

/// A flyby row at the reference's closest approach `ca` (module
/// documentation): `None` for a state row.
pub(crate) fn flyby_row(kind: RowKind, fb: &FlybyReport, t_e: Epoch, ca: &Approach) -> Option<FlybyRow> {
    let b = ca.body_state;
    let h = unit(&cross(&[b[0], b[1], b[2]], &[b[3], b[4], b[5]]));
    let (trig, alt, lat) = flyby_gradients(&ca.state, &b, &h);
    let rates = flyby_rates(&ca.state, &b, &h, fb.body.mu_km3_s2());
    let rel = ca.relative();
    let r = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
    let early_s = t_e.0 - ca.epoch.0;
    let (gradient, value, rate) = match kind {
        RowKind::Trigger => (trig, rates[0] * early_s, rates[0]),
        RowKind::Altitude => (alt, r - fb.body.radius_km() - fb.altitude_km, rates[1]),
        RowKind::Latitude => {
            let s = (h[0] * rel[0] + h[1] * rel[1] + h[2] * rel[2]) / r;
            (lat, s.clamp(-1.0, 1.0).asin() - fb.latitude_deg.to_radians(), rates[2])
        }
        RowKind::State(_) => return None,
    };
    Some(FlybyRow { gradient, value, rate, kind, early_s })
}

/// The impulses a solution plans from its TCM on (TG: the whole
/// sequence; DG: its one impulse).
fn sequence_of(s: &Solution<MAX_ROWS, MAX_TCMS>) -> Vec<DeltaV> {
    match s {
        Solution::Target(t) => t.dv[..t.dv.len().min(MAX_TCMS)].to_vec(),
        Solution::Differential(dv) => vec![*dv],
    }
}
