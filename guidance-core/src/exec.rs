//! The executive: the navigation timeline of the plan as a deterministic
//! state machine, `step(epoch, input) -> output`.
//!
//! Timeline of TCM `k` (from the plan's [`TcmSlot`]s):
//!
//! ```text
//!   od_start ──── OD arc: fixes / measurements ──── od_end ─ cut-off ─ epoch
//!                                                     │                  │
//!                         TCM computed here (law of the plan) ──► command executes
//! ```
//!
//! * During an arc the executive takes measurements (filtered on board,
//!   [`NavSource::OnboardFilter`]) or the ground's fix at the arc end
//!   ([`NavSource::GroundFix`]). At the first measurement of an arc the
//!   covariance is widened by the plan's `arc_prior_var`.
//! * At the first step with `epoch ≥ od_end` (and `epoch < tₖ`) that is not
//!   a measurement at `od_end` itself (a tick or a fix there, or any later
//!   step) it propagates the estimate along the chain to `tₖ`,
//!   solves the plan's law and emits the command (epoch `tₖ`, Δv
//!   inertial). A failed solve commands nothing and says so in the status
//!   word.
//! * A step that reaches `tₖ` with the TCM not computed marks it missed.
//!
//! * The chain's legs are the plan's (the nominal's STMs) until the ground
//!   re-centres a stretch of them on its reference
//!   ([`Executive::update_reference`], [`crate::reference`]); they are not
//!   part of [`ExecState`], and [`Executive::reset`] brings back the plan's.
//! * A TCM is computed from the plan's rows (or DG STM) unless the ground
//!   uplinked a guidance update for it ([`Executive::update_guidance`],
//!   [`crate::guidance_update`]); the command then carries
//!   [`status::RECENTRED`].
//!
//! A step whose epoch or input is bad returns a typed error and leaves the
//! state exactly as it was: all work is done on a copy that is committed
//! only on success.

use crate::dg;
use crate::guidance_update::{GuidanceError, GuidanceUpdate, LawUpdate};
use crate::od::{self, Measurement, NavState, OdError, UpdateOutcome};
use crate::plan::{GuidanceLaw, NavSource, Plan, PlanError, TcmSlot};
use crate::reference::{Leg, ReferenceError, ReferenceUpdate};
use crate::tg::{self, SolveCase, SolveMethod, TgError, TgProblem, TgSolution};
use crate::types::{DeltaV, Epoch, StateDev};
use core::fmt;
use serde::{Deserialize, Serialize};

/// An external navigation solution (the ground's OD) at an arc end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavFix {
    /// Epoch of the solution; must be the current arc's end.
    pub epoch: Epoch,
    /// Estimated deviation from the nominal, km and km/s.
    pub dx: StateDev,
    /// Its variances (covariance diagonal), km² and km²/s².
    pub var: [f64; 6],
}

/// What arrives with a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Input {
    /// Time only.
    Tick,
    /// A navigation fix.
    Fix(NavFix),
    /// A tracking or optical measurement.
    Measurement(Measurement),
}

/// A maneuver to execute.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ManeuverCommand {
    /// TCM index in the plan.
    pub tcm: u8,
    /// Execution epoch.
    pub epoch: Epoch,
    /// Impulse in the inertial frame, km/s.
    pub dv: DeltaV,
}

/// Status bits of an [`Output`].
pub mod status {
    /// A maneuver was commanded in this step.
    pub const COMMANDED: u32 = 1 << 0;
    /// A TCM was due but no fix had arrived for its arc.
    pub const NO_FIX: u32 = 1 << 1;
    /// A TCM solve failed; nothing commanded.
    pub const SOLVE_FAILED: u32 = 1 << 2;
    /// A TCM epoch passed before its solve could run.
    pub const MISSED: u32 = 1 << 3;
    /// The TG solve was a least-squares compromise.
    pub const LEAST_SQUARES: u32 = 1 << 4;
    /// A measurement was rejected by the gate.
    pub const REJECTED: u32 = 1 << 5;
    /// A fix was accepted.
    pub const FIX_ACCEPTED: u32 = 1 << 6;
    /// A measurement was used.
    pub const MEASUREMENT_USED: u32 = 1 << 7;
    /// Every TCM of the plan is behind.
    pub const TIMELINE_DONE: u32 = 1 << 8;
    /// The TCM commanded in this step was computed from the ground's
    /// guidance update, not the plan's nominal rows.
    pub const RECENTRED: u32 = 1 << 9;
}

/// What happened to a TCM.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TcmOutcome {
    /// Not yet due.
    Pending,
    /// Commanded with this impulse.
    Commanded(DeltaV),
    /// No fix for its arc.
    NoFix,
    /// Its solve failed.
    SolveFailed(SolveError),
    /// Its epoch passed before it was computed.
    Missed,
}

/// A failed guidance solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SolveError {
    /// From target guidance.
    Target(TgError),
    /// From differential guidance.
    Differential(dg::DgError),
    /// Propagating the estimate to the TCM failed.
    Navigation(OdError),
    /// The guidance update does not fit the plan's law.
    Guidance(GuidanceError),
}

/// Running counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// Measurements used by the filter.
    pub measurements_used: u32,
    /// Measurements rejected by the gate.
    pub measurements_rejected: u32,
    /// Fixes accepted.
    pub fixes: u32,
    /// Maneuvers commanded.
    pub commands: u32,
    /// Solves that failed.
    pub solve_failures: u32,
}

/// Diagnostics of the last TG solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveReport {
    /// TCM index.
    pub tcm: u8,
    /// Exact or least squares.
    pub case: SolveCase,
    /// Factorisation.
    pub method: SolveMethod,
    /// Rows ahead.
    pub rows: u8,
    /// Numerical rank.
    pub rank: u8,
    /// Largest `|weight × residual|` over the rows (dimensionless).
    pub max_weighted_residual: f64,
}

/// The result of a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// The maneuver commanded in this step, if any.
    pub command: Option<ManeuverCommand>,
    /// The current estimate and its covariance.
    pub estimate: NavState,
    /// [`status`] bits.
    pub status: u32,
    /// Running counts.
    pub counters: Counters,
    /// The TG solve of this step, if one ran.
    pub solve: Option<SolveReport>,
}

/// A refused step; the state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum StepError {
    /// The step epoch is NaN or infinite.
    NonFiniteEpoch,
    /// The step epoch is outside the plan's phase.
    OutsidePlan {
        /// Epoch given.
        epoch: Epoch,
    },
    /// The step epoch is before the previous step's.
    OutOfOrder {
        /// Epoch given.
        epoch: Epoch,
        /// Previous step's epoch.
        last: Epoch,
    },
    /// An input epoch lies after the step epoch.
    FutureInput {
        /// Input epoch.
        epoch: Epoch,
    },
    /// A fix with a NaN, infinity or non-positive variance.
    BadFix,
    /// A fix that is not at the end of the current OD arc.
    FixNotExpected {
        /// Fix epoch.
        epoch: Epoch,
    },
    /// A measurement outside the current OD arc, before the current
    /// estimate, or in ground-fix mode.
    MeasurementNotExpected {
        /// Measurement epoch.
        epoch: Epoch,
    },
    /// A measurement epoch that is not a node of the plan's chain.
    NotANode {
        /// Measurement epoch.
        epoch: Epoch,
    },
    /// The filter refused the measurement.
    Filter(OdError),
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepError::NonFiniteEpoch => write!(f, "step epoch is not finite"),
            StepError::OutsidePlan { epoch } => write!(f, "step epoch {} s is outside the plan", epoch.0),
            StepError::OutOfOrder { epoch, last } => write!(f, "step epoch {} s is before the last step {} s", epoch.0, last.0),
            StepError::FutureInput { epoch } => write!(f, "input epoch {} s is after the step epoch", epoch.0),
            StepError::BadFix => write!(f, "navigation fix has a non-finite value or non-positive variance"),
            StepError::FixNotExpected { epoch } => write!(f, "navigation fix at {} s is not at the current arc end", epoch.0),
            StepError::MeasurementNotExpected { epoch } => write!(f, "measurement at {} s is outside the current OD arc", epoch.0),
            StepError::NotANode { epoch } => write!(f, "measurement epoch {} s is not a plan node", epoch.0),
            StepError::Filter(e) => write!(f, "filter refused the measurement: {e:?}"),
        }
    }
}

impl core::error::Error for StepError {}

/// The executive's timeline state: small, fixed-size, serialisable. With
/// the chain's legs and the updates it makes the executive's [`Memory`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExecState<const T: usize> {
    /// Epoch of the last accepted step.
    pub last_step: Option<Epoch>,
    /// The navigation estimate.
    pub nav: NavState,
    /// Chain node at `nav.epoch`.
    pub node: u16,
    /// The TCM whose arc end the current fix belongs to.
    pub fix_for: Option<u8>,
    /// Next TCM to compute.
    pub next_tcm: u8,
    /// Outcome of each TCM so far.
    pub outcomes: heapless::Vec<TcmOutcome, T>,
    /// Running counts.
    pub counters: Counters,
}

/// Everything an executive holds besides its plan, what a saved state (an
/// FMU state, a checkpoint) carries to continue bit for bit: the timeline
/// state, the chain's legs as last re-centred, the covariance the last
/// reference update adds and the last guidance update accepted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Memory<const T: usize, const R: usize, const K: usize> {
    /// [`Plan::id`] of the plan flown.
    pub plan_id: u32,
    /// The timeline state.
    pub state: ExecState<T>,
    /// The chain's legs, one per node (node 0's unused).
    pub legs: heapless::Vec<Leg, K>,
    /// The covariance the last reference update adds, and the node where.
    pub noise: Option<(u16, [[f64; 6]; 6])>,
    /// The last guidance update accepted.
    pub guidance: Option<Guidance<T, R>>,
}

/// A [`Memory`] that does not belong to this executive; nothing changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MemoryError {
    /// Saved with another plan.
    WrongPlan {
        /// The memory's plan id.
        found: u32,
        /// The id of the plan flown.
        expected: u32,
    },
    /// Its legs, TCM outcomes or positions do not fit the plan, or a leg
    /// is not finite.
    Shape,
}

impl fmt::Display for MemoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MemoryError::WrongPlan { found, expected } => {
                write!(f, "executive memory of plan {found:#010x}, the plan flown is {expected:#010x}")
            }
            MemoryError::Shape => write!(f, "executive memory does not fit the plan (legs, TCM outcomes or chain node)"),
        }
    }
}

impl core::error::Error for MemoryError {}

/// Legs a guidance update carries at most (estimate node to TCM node).
pub const GUIDANCE_LEGS: usize = 16;

/// The guidance update an executive of capacities `T`, `R` takes.
pub type Guidance<const T: usize, const R: usize> = GuidanceUpdate<T, R, GUIDANCE_LEGS>;

/// A TCM's solution: TG's whole planned sequence, or DG's impulse.
#[derive(Debug, Clone, PartialEq)]
pub enum Solution<const R: usize, const T: usize> {
    /// Target guidance.
    Target(TgSolution<R, T>),
    /// Differential guidance.
    Differential(DeltaV),
}

impl<const R: usize, const T: usize> Solution<R, T> {
    /// The impulse to execute now.
    pub fn now(&self) -> DeltaV {
        match self {
            Solution::Target(s) => s.now(),
            Solution::Differential(dv) => *dv,
        }
    }
}

/// Solve the plan's law for TCM `k` at the deviation `dx` (`δx̃ₖ` at `tₖ`,
/// before the burn): about the nominal (the plan's rows or DG STM), or
/// about the reference of `update` (docs/METHODS.md §7). The executive and the
/// ground's guidance iteration both call this, so they agree bit for bit.
/// `update` must have passed [`GuidanceUpdate::check`] for this plan and
/// TCM; `scratch` holds the TG problem afterwards.
pub fn solve_tcm<const T: usize, const R: usize, const K: usize, const L: usize>(
    plan: &Plan<T, R, K>,
    k: usize,
    dx: &StateDev,
    update: Option<&GuidanceUpdate<T, R, L>>,
    scratch: &mut TgProblem<R, T>,
) -> Result<Solution<R, T>, SolveError> {
    let Some(slot) = plan.tcms.get(k) else { return Err(SolveError::Navigation(OdError::Degenerate)) };
    let dg = |r: Result<DeltaV, dg::DgError>| r.map(Solution::Differential).map_err(SolveError::Differential);
    match (plan.law, update.map(|u| &u.law)) {
        (GuidanceLaw::Differential { q_s2 }, None) => dg(dg::solve(dx, &slot.dg_stm, q_s2)),
        (GuidanceLaw::Differential { q_s2 }, Some(LawUpdate::Differential { stm, offset })) => dg(dg::solve_about(dx, stm, offset, q_s2)),
        (GuidanceLaw::Target(settings), None) => {
            plan.tg_problem(k, dx, scratch);
            tg::solve_with_times(scratch, &settings).map(Solution::Target).map_err(SolveError::Target)
        }
        (GuidanceLaw::Target(settings), Some(LawUpdate::Target { rows })) => {
            // The update's rows are those ahead of the TCM, in plan order.
            let mut ahead = rows.iter();
            let per_spec = plan.rows.iter().map(|spec| {
                let is_ahead = plan.targets(k, usize::from(spec.event));
                match is_ahead.then(|| ahead.next()).flatten() {
                    Some(r) => (r.sens.as_slice(), r.constant, r.rate),
                    None => (&[][..], if is_ahead { f64::NAN } else { 0.0 }, 0.0),
                }
            });
            plan.fill_tg(k, dx, per_spec, scratch);
            tg::solve_with_times(scratch, &settings).map(Solution::Target).map_err(SolveError::Target)
        }
        _ => Err(SolveError::Guidance(GuidanceError::WrongLaw)),
    }
}

/// The executive with its plan (capacities as [`Plan`]).
#[derive(Debug, Clone)]
pub struct Executive<const T: usize = 12, const R: usize = 24, const K: usize = 256> {
    plan: Plan<T, R, K>,
    plan_id: u32,
    state: ExecState<T>,
    scratch: TgProblem<R, T>,
    /// The chain's legs as last re-centred ([`crate::reference`]).
    legs: heapless::Vec<Leg, K>,
    /// The covariance the last update adds, and the node where.
    noise: Option<(u16, [[f64; 6]; 6])>,
    /// The last guidance update accepted.
    guidance: Option<Guidance<T, R>>,
}

/// The plan's own legs: the nominal STMs, no jumps.
fn plan_legs<const T: usize, const R: usize, const K: usize>(plan: &Plan<T, R, K>) -> heapless::Vec<Leg, K> {
    plan.nodes.iter().map(|n| Leg::nominal(n.stm)).collect()
}

impl<const T: usize, const R: usize, const K: usize> Executive<T, R, K> {
    /// Validate the plan and start at its first epoch with the prior.
    pub fn new(plan: Plan<T, R, K>) -> Result<Self, PlanError> {
        plan.validate()?;
        let mut outcomes = heapless::Vec::new();
        for _ in 0..plan.tcms.len() {
            let _ = outcomes.push(TcmOutcome::Pending);
        }
        let state = ExecState {
            last_step: None,
            nav: NavState::with_variances(plan.start, [0.0; 6], plan.prior_var),
            node: 0,
            fix_for: None,
            next_tcm: 0,
            outcomes,
            counters: Counters::default(),
        };
        let legs = plan_legs(&plan);
        let plan_id = plan.id();
        let scratch = TgProblem::new();
        Ok(Executive { plan, plan_id, state, scratch, legs, noise: None, guidance: None })
    }

    /// [`Plan::id`] of the plan flown, computed once when it was loaded.
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// Take the ground's guidance update for one TCM
    /// ([`crate::guidance_update`]): its legs replace the chain's from the
    /// update's first node to the TCM's, and the TCM is computed from its
    /// terms. A refused update changes nothing, and no burn is computed
    /// from it.
    pub fn update_guidance(&mut self, update: &Guidance<T, R>) -> Result<(), GuidanceError> {
        update.check(&self.plan, self.plan_id, self.state.next_tcm)?;
        for (leg, new) in self.legs.iter_mut().skip(usize::from(update.first)).zip(&update.legs) {
            *leg = *new;
        }
        self.guidance = Some(update.clone());
        Ok(())
    }

    /// The plan flown.
    pub fn plan(&self) -> &Plan<T, R, K> {
        &self.plan
    }

    /// The current state.
    pub fn state(&self) -> &ExecState<T> {
        &self.state
    }

    /// Everything the executive holds besides its plan.
    pub fn memory(&self) -> Memory<T, R, K> {
        Memory {
            plan_id: self.plan_id,
            state: self.state.clone(),
            legs: self.legs.clone(),
            noise: self.noise,
            guidance: self.guidance.clone(),
        }
    }

    /// Continue from a [`Executive::memory`] of an executive of the same
    /// plan; anything else is refused and changes nothing.
    pub fn restore_memory(&mut self, memory: &Memory<T, R, K>) -> Result<(), MemoryError> {
        if memory.plan_id != self.plan_id {
            return Err(MemoryError::WrongPlan { found: memory.plan_id, expected: self.plan_id });
        }
        let st = &memory.state;
        let fits = memory.legs.len() == self.plan.nodes.len()
            && memory.legs.iter().all(Leg::is_finite)
            && st.outcomes.len() == self.plan.tcms.len()
            && usize::from(st.node) < self.plan.nodes.len()
            && usize::from(st.next_tcm) <= self.plan.tcms.len()
            && memory.noise.is_none_or(|(n, _)| usize::from(n) < self.plan.nodes.len());
        if !fits {
            return Err(MemoryError::Shape);
        }
        self.state = memory.state.clone();
        self.legs = memory.legs.clone();
        self.noise = memory.noise;
        self.guidance = memory.guidance.clone();
        Ok(())
    }

    /// Re-centre the chain's legs `update.first …` on the ground's
    /// reference ([`crate::reference`]); the estimate, its epoch and the
    /// timeline are untouched. A bad update changes nothing.
    pub fn update_reference(&mut self, update: &ReferenceUpdate<K>) -> Result<(), ReferenceError> {
        update.check(self.plan_id, self.plan.nodes.len())?;
        for (leg, new) in self.legs.iter_mut().skip(usize::from(update.first)).zip(&update.legs) {
            *leg = *new;
        }
        self.noise = Some((update.noise_node, update.noise));
        Ok(())
    }

    /// The chain's legs as the filter propagates along them now.
    pub fn legs(&self) -> &[Leg] {
        &self.legs
    }

    fn chain(&self) -> Chain<'_, T, R, K> {
        Chain { plan: &self.plan, legs: &self.legs, noise: self.noise.as_ref() }
    }

    /// Back to the initial state and the plan's own chain.
    pub fn reset(&mut self) {
        self.legs = plan_legs(&self.plan);
        self.noise = None;
        self.guidance = None;
        let n = self.plan.tcms.len();
        self.state.last_step = None;
        self.state.nav = NavState::with_variances(self.plan.start, [0.0; 6], self.plan.prior_var);
        self.state.node = 0;
        self.state.fix_for = None;
        self.state.next_tcm = 0;
        self.state.outcomes.clear();
        for _ in 0..n {
            let _ = self.state.outcomes.push(TcmOutcome::Pending);
        }
        self.state.counters = Counters::default();
    }

    /// The next epoch at which the timeline needs a step: the current arc's
    /// end, or `None` when every TCM is behind.
    pub fn next_cutoff(&self) -> Option<Epoch> {
        self.plan.tcms.get(usize::from(self.state.next_tcm)).map(|s| s.od_end)
    }

    /// Advance to `epoch` with `input`.
    pub fn step(&mut self, epoch: Epoch, input: &Input) -> Result<Output, StepError> {
        if !epoch.is_finite() {
            return Err(StepError::NonFiniteEpoch);
        }
        if epoch < self.plan.start || epoch > self.plan.end {
            return Err(StepError::OutsidePlan { epoch });
        }
        if let Some(last) = self.state.last_step {
            if epoch < last {
                return Err(StepError::OutOfOrder { epoch, last });
            }
        }
        let mut s = self.state.clone();
        let mut status = 0;
        match input {
            Input::Tick => {}
            Input::Fix(fix) => {
                self.accept_fix(&mut s, fix, epoch)?;
                status |= status::FIX_ACCEPTED;
            }
            Input::Measurement(m) => status |= self.accept_measurement(&mut s, m, epoch)?,
        }
        let taking_data = matches!(input, Input::Measurement(_));
        let (command, solve) = self.run_timeline(&mut s, epoch, taking_data, &mut status);
        if usize::from(s.next_tcm) >= self.plan.tcms.len() {
            status |= status::TIMELINE_DONE;
        }
        s.last_step = Some(epoch);
        let out = Output { command, estimate: s.nav, status, counters: s.counters, solve };
        self.state = s;
        Ok(out)
    }

    fn current_slot(&self, s: &ExecState<T>) -> Option<&TcmSlot> {
        self.plan.tcms.get(usize::from(s.next_tcm))
    }

    fn accept_fix(&self, s: &mut ExecState<T>, fix: &NavFix, epoch: Epoch) -> Result<(), StepError> {
        let ok = fix.epoch.is_finite() && fix.dx.iter().all(|v| v.is_finite()) && fix.var.iter().all(|v| v.is_finite() && *v > 0.0);
        if !ok {
            return Err(StepError::BadFix);
        }
        if fix.epoch > epoch {
            return Err(StepError::FutureInput { epoch: fix.epoch });
        }
        let slot = self.current_slot(s).ok_or(StepError::FixNotExpected { epoch: fix.epoch })?;
        if fix.epoch != slot.od_end {
            return Err(StepError::FixNotExpected { epoch: fix.epoch });
        }
        let node = self.plan.node_at(fix.epoch).ok_or(StepError::FixNotExpected { epoch: fix.epoch })?;
        s.nav = NavState::with_variances(fix.epoch, fix.dx, fix.var);
        s.node = u16::try_from(node).unwrap_or(u16::MAX);
        s.fix_for = Some(s.next_tcm);
        s.counters.fixes = s.counters.fixes.saturating_add(1);
        Ok(())
    }

    fn accept_measurement(&self, s: &mut ExecState<T>, m: &Measurement, epoch: Epoch) -> Result<u32, StepError> {
        m.check().map_err(StepError::Filter)?;
        if m.epoch > epoch {
            return Err(StepError::FutureInput { epoch: m.epoch });
        }
        let not_expected = StepError::MeasurementNotExpected { epoch: m.epoch };
        let slot = self.current_slot(s).ok_or(not_expected)?;
        if self.plan.nav != NavSource::OnboardFilter || m.epoch < slot.od_start || m.epoch > slot.od_end || m.epoch < s.nav.epoch {
            return Err(not_expected);
        }
        let node = self.plan.node_at(m.epoch).ok_or(StepError::NotANode { epoch: m.epoch })?;
        let first_of_arc = s.nav.epoch < slot.od_start;
        self.propagate_to(s, node).map_err(StepError::Filter)?;
        if first_of_arc {
            s.nav.widen(&self.plan.arc_prior_var);
        }
        let nominal = self.plan.nodes.get(node).map(|n| n.nominal).ok_or(StepError::NotANode { epoch: m.epoch })?;
        match s.nav.measure(&nominal, m, self.plan.gate_nis).map_err(StepError::Filter)? {
            UpdateOutcome::Accepted { .. } => {
                s.counters.measurements_used = s.counters.measurements_used.saturating_add(1);
                Ok(status::MEASUREMENT_USED)
            }
            UpdateOutcome::Rejected { .. } => {
                s.counters.measurements_rejected = s.counters.measurements_rejected.saturating_add(1);
                Ok(status::REJECTED)
            }
        }
    }

    /// Time-update `s.nav` along the chain to node `target`, adding each
    /// commanded impulse at its TCM node.
    fn propagate_to(&self, s: &mut ExecState<T>, target: usize) -> Result<(), OdError> {
        self.chain().propagate(&s.outcomes, &mut s.nav, usize::from(s.node), target)?;
        s.node = u16::try_from(target).unwrap_or(u16::MAX);
        Ok(())
    }

    /// Run every TCM whose cut-off has come. A measurement step at the
    /// cut-off epoch itself does not close the arc, so that every
    /// measurement taken at the cut-off is used.
    fn run_timeline(
        &mut self,
        s: &mut ExecState<T>,
        epoch: Epoch,
        taking_data: bool,
        status: &mut u32,
    ) -> (Option<ManeuverCommand>, Option<SolveReport>) {
        while let Some(slot) = self.plan.tcms.get(usize::from(s.next_tcm)).copied() {
            if epoch < slot.od_end || (epoch == slot.od_end && taking_data) {
                break;
            }
            let k = s.next_tcm;
            s.next_tcm = k.saturating_add(1);
            let outcome = if epoch >= slot.epoch {
                *status |= status::MISSED;
                TcmOutcome::Missed
            } else if self.plan.nav == NavSource::GroundFix && s.fix_for != Some(k) {
                *status |= status::NO_FIX;
                TcmOutcome::NoFix
            } else {
                let (outcome, report, recentred) = self.compute_tcm(s, k, &slot);
                if let Some(slot_out) = s.outcomes.get_mut(usize::from(k)) {
                    *slot_out = outcome;
                }
                if recentred {
                    *status |= status::RECENTRED;
                }
                return match outcome {
                    TcmOutcome::Commanded(dv) => {
                        *status |= status::COMMANDED;
                        if report.is_some_and(|r| r.case == SolveCase::LeastSquares) {
                            *status |= status::LEAST_SQUARES;
                        }
                        s.counters.commands = s.counters.commands.saturating_add(1);
                        (Some(ManeuverCommand { tcm: k, epoch: slot.epoch, dv }), report)
                    }
                    _ => {
                        *status |= status::SOLVE_FAILED;
                        s.counters.solve_failures = s.counters.solve_failures.saturating_add(1);
                        (None, report)
                    }
                };
            };
            if let Some(o) = s.outcomes.get_mut(usize::from(k)) {
                *o = outcome;
            }
        }
        (None, None)
    }

    /// TCM `k`'s outcome, its TG report, and whether a guidance update
    /// was used.
    fn compute_tcm(&mut self, s: &mut ExecState<T>, k: u8, slot: &TcmSlot) -> (TcmOutcome, Option<SolveReport>, bool) {
        let fail = |e| (TcmOutcome::SolveFailed(SolveError::Navigation(e)), None, false);
        // The estimate at the arc end, then δx̃ₖ at the TCM epoch.
        let (Some(cut), Some(at_tcm)) = (self.plan.node_at(slot.od_end), self.plan.node_at(slot.epoch)) else {
            return fail(OdError::Degenerate);
        };
        if self.plan.nav == NavSource::OnboardFilter {
            if let Err(e) = self.propagate_to(s, cut) {
                return fail(e);
            }
        }
        let mut nav = s.nav;
        if let Err(e) = self.chain().propagate(&s.outcomes, &mut nav, usize::from(s.node), at_tcm) {
            return fail(e);
        }
        let update = self.guidance.as_ref().filter(|g| g.tcm == k);
        let recentred = update.is_some();
        match solve_tcm(&self.plan, usize::from(k), &nav.dx, update, &mut self.scratch) {
            Ok(Solution::Differential(dv)) => (TcmOutcome::Commanded(dv), None, recentred),
            Ok(Solution::Target(sol)) => {
                let worst = sol.residuals.iter().zip(&self.scratch.rows).fold(0.0f64, |a, (res, row)| a.max(libm::fabs(res * row.weight)));
                let report = SolveReport {
                    tcm: k,
                    case: sol.case,
                    method: sol.method,
                    rows: u8::try_from(self.scratch.rows.len()).unwrap_or(u8::MAX),
                    rank: u8::try_from(sol.rank).unwrap_or(u8::MAX),
                    max_weighted_residual: worst,
                };
                (TcmOutcome::Commanded(sol.now()), Some(report), recentred)
            }
            Err(e) => (TcmOutcome::SolveFailed(e), None, recentred),
        }
    }
}

/// What the filter's time update runs along: the plan's nodes and TCMs,
/// the legs as re-centred, and the update's added covariance.
struct Chain<'a, const T: usize, const R: usize, const K: usize> {
    plan: &'a Plan<T, R, K>,
    legs: &'a [Leg],
    noise: Option<&'a (u16, [[f64; 6]; 6])>,
}

impl<const T: usize, const R: usize, const K: usize> Chain<'_, T, R, K> {
    /// Propagate `nav` from chain node `from` to node `to` (no-op when
    /// `to ≤ from`) leg by leg, `δx ← Φ δx + j`, `P ← Φ P Φᵀ + Q_psd (+ Q_update
    /// at its node)`, adding at each TCM node the impulse commanded there.
    fn propagate(&self, outcomes: &[TcmOutcome], nav: &mut NavState, from: usize, to: usize) -> Result<(), OdError> {
        const NONE: [[f64; 6]; 6] = [[0.0; 6]; 6];
        let nodes = self.plan.nodes.iter().zip(self.legs).enumerate();
        for (n, (node, leg)) in nodes.take(to.saturating_add(1)).skip(from.saturating_add(1)) {
            let q = od::process_noise(self.plan.process_noise_psd, nav.epoch.seconds_to(node.epoch));
            nav.propagate(node.epoch, &leg.stm.matrix(), &q)?;
            let added = match self.noise {
                Some((at, q)) if usize::from(*at) == n => q,
                _ => &NONE,
            };
            nav.shift(&leg.jump, added);
            for (slot, outcome) in self.plan.tcms.iter().zip(outcomes) {
                if let (true, TcmOutcome::Commanded(dv)) = (slot.epoch == node.epoch, outcome) {
                    for (x, d) in nav.dx.iter_mut().skip(3).zip(dv.0) {
                        *x += d;
                    }
                }
            }
        }
        Ok(())
    }
}
