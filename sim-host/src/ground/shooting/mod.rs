//! Target guidance's ground solve by multiple shooting across the flybys
//! ahead.
//!
//! The problem at the cut-off of TCM `k`, from the reference state `x_k`
//! at `t_k` (the navigation solution flown to the TCM), is TG's in the full
//! model:
//!
//! ```text
//!   min ½ Σⱼ ‖Δvⱼ‖²   subject to   f_i = 0   for every row i ahead
//! ```
//!
//! (trigger, altitude and latitude of each flyby at its closest approach,
//! as [`super::guidance`] defines them, the trigger met anywhere in its
//! window where the C/A's time is free; a state component at the end),
//! with the weighted least-squares compromise of minimum norm where the
//! rows outnumber what the TCMs can meet, as the flight code's solver
//! ([`guidance_core::tg`]). Single shooting flies `x_k` through every flyby
//! ahead in one piece; each flyby multiplies a deviation by 10³–10⁴, so its
//! linearisation is valid only in a basin that shrinks with every flyby.
//! Here the trajectory is cut at **patch nodes at the TCMs ahead**, which
//! the timeline puts days away from every C/A. The unknowns are the
//! impulses `Δvₙ` and the state `Xₙ` before the impulse at each node
//! `n ≥ 1` (node 0 is `x_k`, fixed). An arc runs from one node to the next,
//! so an arc crosses at most the flybys between two TCMs (one on these
//! tours), and the constraints are
//!
//! ```text
//!   continuity   dₙ = φ(tₙ₊₁; tₙ, Xₙ + I_v Δvₙ) − Xₙ₊₁ = 0
//!   rows         f_i(C/A located on the arc of its flyby) = 0
//! ```
//!
//! the last node's arc running to the end of the phase. Patch nodes at the
//! closest approaches themselves were tried first and measured worse: the
//! Cartesian state at a fixed epoch near periapsis is strongly nonlinear
//! in the arrival time (a 0.5 m/s change of the impulses moved the 8C1
//! patch by 400 km and 73 m/s), and the line search stalled there.
//!
//! Each iteration linearises every arc (its STM `Φₙ`, and `Φ(tₙ, t_ρ)` to
//! each C/A on it) and **condenses** (Bock & Plitt 1984): the continuity
//! equations, solved forward in time, give every node's correction as
//! `δXₙ = aₙ + Gₙ δΔv` with
//!
//! ```text
//!   a₀ = 0, G₀ = 0,   aₙ₊₁ = Φₙ aₙ + dₙ,   Gₙ₊₁ = Φₙ (Gₙ + Eₙ)
//! ```
//!
//! (`Eₙ` puts node `n`'s impulse on the velocity), so that row `i` on the
//! arc of node `n` becomes linear in the impulses: sensitivities
//! `c_i Φ(tₙ, t_ρ) Φₙ₋₁ ⋯ Φⱼ` and the value `f_i + c_i Φ(tₙ, t_ρ) aₙ` it
//! takes with the continuity defects closed. That is a guidance update's
//! TG problem ([`guidance_core::guidance_update`]): `solve_tcm` (the
//! executive's own function) gives the minimum-norm sequence `Δv⁺` that
//! meets it, and the nodes move by `aₙ + Gₙ (Δv⁺ − Δv)`. This is
//! Gauss–Newton on the constraints with the minimum-norm step in the
//! impulses: feasibility converges quadratically, the minimum norm
//! linearly with the constraints' curvature.
//!
//! **The step's two parts.** `Δv⁺ − Δv = J⁺(b − J Δv) − (I − J⁺J) Δv`:
//! the least change that meets the linearised rows (Newton on the
//! constraints) and a part in the rows' null space (the minimum norm's).
//! The line search tries the whole step, then the null-space part
//! shortened (by halves, [`NULL_HALVINGS`] times, starting from twice the
//! share last taken), then the feasibility part alone, halved up to
//! [`HALVINGS`] times; a trial is taken when the merit, the larger of the
//! largest continuity defect (in [`CONTINUITY_KM`] and [`CONTINUITY_KMS`])
//! and the rows' `‖W f‖` (in their tolerances), falls or stays below one
//! tolerance. Where the rows curve so much that the whole null-space step
//! (measured: up to 10 m/s at TCM 1 of the largest deviations) breaks
//! them by tens of tolerances, the iterate moves along their manifold by
//! shorter steps instead of stalling on a halved whole step. The
//! accelerated trial and the longest null-space trial, where not taken,
//! are tried once more restored by one Newton step on the rows at the
//! trial (a second-order correction: a step along the null space leaves
//! the rows by its square).
//!
//! **Acceleration**: near feasibility (merit below [`ACCELERATE_BELOW`])
//! the iteration `Δv ← F(Δv)`, `F` the minimum-norm solution at `Δv`, is
//! Anderson-accelerated over the last [`MEMORY`] iterates ([`crate::ground::anderson`]):
//! its linear tail (the step falling by 0.75–0.95 per iteration where the
//! Lagrangian's curvature on the null space is nearly flat) then ends in a
//! few iterations.
//!
//! **Converged** when the step no longer moves an impulse by
//! [`STEP_KMS`], every arc meets and every row is within its tolerance;
//! or **met** when the iterate is within one tolerance and the command
//! its update gives, flown from the cut-off state in one piece (no patch),
//! meets every row within its tolerance: that is what the executive will
//! fly, whatever is left of the minimum norm's linear tail. A row
//! criterion of 10⁻² tolerance (10 m at 8C1) was measured below the
//! integration's floor for the rows two flybys ahead: the rows of
//! iterates 10⁻⁸ km/s apart scatter by 0.05–0.7 tolerance.
//!
//! **Continuation**: where the direct solve fails, the
//! deviation is scaled, `x_k(s) = x_a + s (x_k − x_a)`, from an anchor
//! `x_a` the problem is solved at (the previous TCM's plan, else the
//! nominal with zero impulses) to 1, each stage warm-started from the
//! last; the increment grows by half after a stage that converges and
//! halves after one that does not, down to [`MIN_INCREMENT`].
//!
//! The update uplinked is the last linearisation's: with the solve
//! converged, its minimum-norm solution is the converged sequence, and the
//! executive computes the command from it bit for bit.

use super::guidance::{flyby_row, nearest_approach, GuidanceFailure, GuidanceGround, Planned, FLYBY_RANGE_KM};
use crate::physics::dop853::Tolerances;
use crate::physics::propagate::{ApproachSpec, Maneuver, PropagationError, Propagator};
use crate::tour::flyby_rows::row_times;
use guidance_core::exec::{solve_tcm, Guidance, Solution};
use guidance_core::guidance_update::{LawUpdate, RowUpdate};
use guidance_core::plan::{EventKind, RowKind, MAX_ROWS, MAX_TCMS};
use guidance_core::tg::{SolveCase, TgProblem};
use guidance_core::{DeltaV, Epoch, Stm};

mod search;

/// Continuity tolerance in position, km (10 m): a defect of this size
/// counts as one tolerance in the merit.
pub const CONTINUITY_KM: f64 = 1e-2;
/// Continuity tolerance in velocity, km/s (1 cm/s).
pub const CONTINUITY_KMS: f64 = 1e-5;
/// Converged: every row below this many tolerances (1 km of altitude,
/// the plan's row tolerance), or at its least-squares compromise where the
/// rows outnumber what the impulses can meet; every continuity defect
/// below one tolerance (its effect on the rows is in the update's
/// constants to first order); and the last step's impulses below
/// [`STEP_KMS`].
pub const CONVERGED: f64 = 1.0;
/// The largest impulse change of a converged iteration, km/s (1 cm/s):
/// the minimum norm converges linearly (measured: the step falls by 0.3 to
/// 0.75 per iteration near the solution), and the update's solution is the
/// step's end, so the command is within about this of the nonlinear
/// optimum, 10⁻⁴ of a TCM's typical size.
pub const STEP_KMS: f64 = 1e-5;
/// Iterations of one continuation stage at most.
pub const MAX_ITERATIONS: usize = 15;
/// Iterations of the direct solve at most, before continuation: a start
/// inside the basin converges in 3 to 7 (measured on the reference
/// campaign).
pub const DIRECT_ITERATIONS: usize = 8;
/// Step halvings before a stage has failed.
pub const HALVINGS: usize = 6;
/// Halvings of the null-space part of a step before only its feasibility
/// part is taken.
pub const NULL_HALVINGS: usize = 6;
/// Anderson acceleration of the minimum-norm iteration starts once the
/// merit is below this many tolerances (the linear tail).
pub const ACCELERATE_BELOW: f64 = 1e3;
/// Iterations Anderson acceleration remembers.
pub const MEMORY: usize = 5;
/// The smallest continuation increment before the solve has failed.
pub const MIN_INCREMENT: f64 = 1.0 / 32.0;
/// Iterations over all stages at most.
pub const MAX_TOTAL_ITERATIONS: usize = 80;
/// Integrator steps an arc may take (an arc of a trial step that runs into
/// a moon would otherwise crawl to the integrator's own limit).
const ARC_STEPS: usize = 20_000;

/// A row ahead: the arc it lies on (its node), its weight (1/tolerance)
/// and what it measures.
struct Row {
    node: usize,
    weight: f64,
    quantity: Quantity,
    /// The event's C/A window half-width, s (0: the C/A at `tₑ`).
    free_time_s: f64,
}

#[derive(Debug, Clone, Copy)]
enum Quantity {
    /// A flyby row at the C/A located on the arc.
    Flyby { flyby: usize, kind: RowKind, epoch: Epoch },
    /// Component `component` of the state at the end of the phase.
    State { component: usize, target: f64 },
}

/// The unknowns: the impulse of each node and the states of nodes `1..`.
#[derive(Debug, Clone)]
struct Iterate {
    dv: Vec<[f64; 3]>,
    /// `x[0]` is the fixed start `x_k(s)`.
    x: Vec<[f64; 6]>,
}

/// The constraints at an iterate, with the arcs' STMs.
struct Evaluation {
    /// Per arc between nodes: its defect and `Φₙ`.
    defects: Vec<[f64; 6]>,
    stms: Vec<Stm>,
    /// Per row: its value (the linear one the update is built from), its
    /// miss against its tolerance ([`super::guidance::FlybyRow`]), its
    /// rate and `c Φ(tₙ, t_ρ)`, its gradient at the start of its arc.
    values: Vec<f64>,
    measured: Vec<f64>,
    rates: Vec<f64>,
    gradients: Vec<[f64; 6]>,
}

impl Evaluation {
    /// The largest continuity defect in tolerances ([`CONTINUITY_KM`],
    /// [`CONTINUITY_KMS`]).
    fn continuity(&self) -> f64 {
        self.defects.iter().fold(0.0, |m, d| {
            let p = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() / CONTINUITY_KM;
            let v = (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]).sqrt() / CONTINUITY_KMS;
            m.max(p).max(v)
        })
    }

    /// The rows in their tolerances: the largest, and the Euclidean norm
    /// `‖W f‖` that a least-squares compromise minimises.
    fn rows(&self, rows: &[Row]) -> (f64, f64) {
        let scaled = self.measured.iter().zip(rows).map(|(f, r)| (r.weight * f).abs());
        scaled.fold((0.0, 0.0), |(m, s), w| (f64::max(m, w), s + w * w))
    }

    /// The merit the line search asks to fall: the larger of the largest
    /// continuity defect and `‖W f‖`, both in tolerances (the step is a
    /// descent direction of each).
    fn merit(&self, rows: &[Row]) -> f64 {
        self.continuity().max(self.rows(rows).1.sqrt())
    }
}

/// A condensed Gauss–Newton step.
struct Step {
    /// The update's rows at the iterate.
    law: LawUpdate<MAX_TCMS, MAX_ROWS>,
    /// The sequence they give.
    sequence: Vec<DeltaV>,
    /// The step in the unknowns to it.
    dz: Iterate,
    /// Its part that meets the linearised rows with the least change of
    /// the impulses, `J⁺(b − J Δv)`; the rest, `dz − feasibility`, lies in
    /// the rows' null space (the minimum norm's part, `−(I − J⁺J) Δv`).
    feasibility: Iterate,
    /// The condensing's `aₙ` and `Gₙ`: node `n` moves by `aₙ + Gₙ δΔv`.
    a: Vec<[f64; 6]>,
    g: Vec<Vec<[f64; 6]>>,
    /// The rows outnumber what the impulses can meet: their weighted
    /// least-squares compromise.
    least_squares: bool,
}

impl Step {
    /// The step in the unknowns that changes the impulses by `ddv`: the
    /// nodes by `aₙ + Gₙ ddv`, the continuity closed to first order.
    fn along(&self, ddv: Vec<[f64; 3]>) -> Iterate {
        let flat: Vec<f64> = ddv.iter().flatten().copied().collect();
        let x = self
            .a
            .iter()
            .zip(&self.g)
            .map(|(a, g)| core::array::from_fn(|i| a[i] + g.iter().zip(&flat).map(|(col, d)| col[i] * d).sum::<f64>()))
            .collect();
        Iterate { dv: ddv, x }
    }
}

/// The solve's answer.
#[derive(Debug, Clone)]
pub struct Shot {
    /// The TG rows about the converged iterate, as uplinked.
    pub law: LawUpdate<MAX_TCMS, MAX_ROWS>,
    /// The sequence they give, from TCM `k` on (one per plan TCM).
    pub sequence: Vec<DeltaV>,
    /// Per iteration, over all stages: the merit before its step.
    pub misses: Vec<f64>,
    /// Stages solved: 1 when the direct solve converged, else 2 (the
    /// anchor's) plus the continuation stages that converged.
    pub stages: usize,
    /// The converged patch states (epoch, state before the impulse at a
    /// TCM), node 0 included.
    pub patches: Vec<(Epoch, [f64; 6])>,
    /// `Some(s)`: the continuation stopped at `s < 1` of the deviation
    /// (its increment below [`MIN_INCREMENT`] or the iterations spent);
    /// the rows and sequence are that stage's, linearised about a
    /// reference through `x_a + s (x_k − x_a)`, and the executive solves
    /// them at its own estimate. `None`: converged at the estimate.
    pub reached: Option<f64>,
}

/// The multiple-shooting problem of one TCM.
pub struct TargetShooting<'g, 'a> {
    ground: &'g GuidanceGround<'a>,
    k: usize,
    /// Node epochs: TCMs `k, k+1, …` before the last event ahead.
    nodes: Vec<Epoch>,
    rows: Vec<Row>,
    /// Per node: the flybys to locate on its arc.
    approaches: Vec<Vec<ApproachSpec>>,
    /// The nominal `x*_k` and the reference `x_k` at the TCM.
    nominal_k: [f64; 6],
    x_k: [f64; 6],
    /// The update the rows go into (legs, cut-off, ids).
    template: &'g Guidance<MAX_TCMS, MAX_ROWS>,
    /// The ground's propagator with [`ARC_STEPS`] at most per arc.
    capped: Propagator<'a>,
}

impl<'g, 'a> TargetShooting<'g, 'a> {
    /// The problem of TCM `k` from the reference state `x_k` at its epoch;
    /// `template` is the update the rows will be uplinked in.
    pub fn new(
        ground: &'g GuidanceGround<'a>,
        k: usize,
        x_k: [f64; 6],
        nominal_k: [f64; 6],
        template: &'g Guidance<MAX_TCMS, MAX_ROWS>,
    ) -> Result<Self, GuidanceFailure> {
        let plan = ground.plan;
        let t_k = plan.tcms.get(k).ok_or_else(|| GuidanceFailure::Plan(format!("no TCM {k}")))?.epoch;
        let ahead: Vec<usize> = plan.rows_ahead(k).collect();
        let event_of = |i: usize| plan.events.get(usize::from(plan.rows[i].event)).ok_or_else(|| GuidanceFailure::Plan(format!("row {i}")));
        let mut last = t_k.0;
        for &i in &ahead {
            last = last.max(event_of(i)?.epoch.0);
        }
        let nodes: Vec<Epoch> =
            plan.tcms.iter().enumerate().skip(k).filter(|(j, s)| *j == k || s.epoch.0 < last).map(|(_, s)| s.epoch).collect();
        // The arc of an event: the last node before it.
        let arc_of = |t: Epoch| nodes.iter().rposition(|n| n.0 < t.0).unwrap_or(0);
        let mut rows = Vec::new();
        let mut approaches: Vec<Vec<ApproachSpec>> = vec![Vec::new(); nodes.len()];
        for &i in &ahead {
            let spec = &plan.rows[i];
            let event = event_of(i)?;
            let node = arc_of(event.epoch);
            let quantity = match (event.kind, spec.kind) {
                (EventKind::FixedEpoch, RowKind::State(q)) => {
                    if event.epoch != plan.end {
                        return Err(GuidanceFailure::Plan(format!("row {i}: a state row at {} s, not the end", event.epoch.0)));
                    }
                    let q = usize::from(q);
                    Quantity::State { component: q, target: ground.end_state[q] }
                }
                (EventKind::Flyby, RowKind::State(_)) => return Err(GuidanceFailure::Plan(format!("row {i}: a state row on a flyby"))),
                (EventKind::Flyby, kind) => {
                    let label = event.label.as_str();
                    let flyby =
                        ground.flybys.iter().position(|f| f.label == label).ok_or_else(|| GuidanceFailure::FlybyLost(label.into()))?;
                    let body = ground.flybys[flyby].body;
                    if !approaches[node].iter().any(|a| a.body == body) {
                        approaches[node].push(ApproachSpec { body, max_distance_km: FLYBY_RANGE_KM });
                    }
                    Quantity::Flyby { flyby, kind, epoch: event.epoch }
                }
                (EventKind::FixedEpoch, _) => return Err(GuidanceFailure::Plan(format!("row {i}: a fixed-epoch event with a flyby row"))),
            };
            rows.push(Row { node, weight: spec.weight, quantity, free_time_s: event.free_time_s });
        }
        let tol = Tolerances { max_steps: ARC_STEPS.min(ground.prop.tol.max_steps), ..ground.prop.tol };
        let capped = Propagator { tol, ..*ground.prop };
        Ok(TargetShooting { ground, k, nodes, rows, approaches, nominal_k, x_k, template, capped })
    }

    /// The start of the shooting: `sequence` (from TCM `k` on), and each
    /// node at the state `warm` gives for its epoch (the last TCM's
    /// converged patches), else on the nominal chain. The start node is
    /// `x_k`.
    fn start(&self, sequence: &[DeltaV], warm: &[(Epoch, [f64; 6])]) -> Result<Iterate, GuidanceFailure> {
        let plan = self.ground.plan;
        let dv = (0..self.nodes.len()).map(|n| sequence.get(n).map_or([0.0; 3], |d| d.0)).collect();
        let mut x = vec![self.x_k];
        for &t in &self.nodes[1..] {
            let state = match warm.iter().find(|(w, _)| *w == t) {
                Some((_, w)) => *w,
                None => plan
                    .node_at(t)
                    .and_then(|n| plan.nodes.get(n))
                    .map(|n| n.nominal)
                    .ok_or_else(|| GuidanceFailure::Plan(format!("{} s is not a chain node", t.0)))?,
            };
            x.push(state);
        }
        Ok(Iterate { dv, x })
    }

    /// The converged patch states of `z` with their epochs, node 0 included.
    fn patches(&self, z: &Iterate) -> Vec<(Epoch, [f64; 6])> {
        self.nodes.iter().copied().zip(z.x.iter().copied()).collect()
    }

    /// The constraints at `z`, with every arc's STM.
    fn evaluate(&self, z: &Iterate) -> Result<Evaluation, GuidanceFailure> {
        let last = self.nodes.len() - 1;
        let mut defects = Vec::with_capacity(last);
        let mut stms = Vec::with_capacity(last);
        let mut arcs = Vec::with_capacity(self.nodes.len());
        for (n, &t0) in self.nodes.iter().enumerate() {
            let t1 = self.nodes.get(n + 1).copied().unwrap_or(self.ground.plan.end);
            let mut mans = vec![Maneuver { epoch: t0, dv_kms: z.dv[n] }];
            mans.extend(self.ground.maneuvers.iter().filter(|m| m.epoch.0 > t0.0 && m.epoch.0 <= t1.0));
            let tr = self.capped.propagate(t0, &z.x[n], &[t1], &mans, &self.approaches[n], true)?;
            let end = tr.samples.last().ok_or(PropagationError::EpochBehind(t1.0))?;
            let phi = end.stm.unwrap_or(Stm::IDENTITY);
            if let Some(next) = z.x.get(n + 1) {
                defects.push(core::array::from_fn(|i| end.state[i] - next[i]));
                stms.push(phi);
            }
            arcs.push((end.state, phi, tr.approaches));
        }
        let n = self.rows.len();
        let (mut values, mut measured, mut rates, mut gradients) =
            (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for row in &self.rows {
            let (end, phi_end, found) = &arcs[row.node];
            let (c, (f, miss), rate, phi) = match row.quantity {
                Quantity::State { component, target } => {
                    let c: [f64; 6] = core::array::from_fn(|i| if i == component { 1.0 } else { 0.0 });
                    let f = end[component] - target;
                    (c, (f, f), 0.0, *phi_end)
                }
                Quantity::Flyby { flyby, kind, epoch } => {
                    let fb = &self.ground.flybys[flyby];
                    let (_, ca) = nearest_approach(found.iter().map(|a| ((), a)), fb.body, epoch)
                        .ok_or_else(|| GuidanceFailure::FlybyLost(fb.label.clone()))?;
                    let r = flyby_row(kind, fb, epoch, ca).ok_or_else(|| GuidanceFailure::Plan("a state row on a flyby".into()))?;
                    (r.gradient, (r.linear(row.free_time_s), r.miss(row.free_time_s)), r.rate, ca.stm.unwrap_or(Stm::IDENTITY))
                }
            };
            values.push(f);
            measured.push(miss);
            rates.push(rate);
            gradients.push(row_times(&c, &phi));
        }
        Ok(Evaluation { defects, stms, values, measured, rates, gradients })
    }

    /// The condensed step at `z`: the rows of the update (sensitivities
    /// per TCM from `k` on, constants), the sequence they give, and the
    /// step in the unknowns.
    fn step(&self, z: &Iterate, ev: &Evaluation) -> Result<Step, GuidanceFailure> {
        let plan = self.ground.plan;
        let tcms_ahead = plan.tcms.len() - self.k;
        let n_dv = z.dv.len();
        // Forward: aₙ and Gₙ (its 3·n_dv columns).
        let mut a = vec![[0.0; 6]];
        let mut g = vec![vec![[0.0; 6]; 3 * n_dv]];
        for (n, phi) in ev.stms.iter().enumerate() {
            let mut cols = g[n].clone();
            for c in 0..3 {
                cols[3 * n + c][3 + c] += 1.0;
            }
            g.push(cols.iter().map(|col| phi.apply(col)).collect());
            let mapped = phi.apply(&a[n]);
            a.push(core::array::from_fn(|i| mapped[i] + ev.defects[n][i]));
        }
        // Rows: c Φ(tₙ, t_ρ) at the node of the arc, back through the arcs'
        // STMs; the value with the defects closed; κ as guidance_update
        // defines it about ρ = x_k(s) − x*_k.
        let rho: [f64; 6] = core::array::from_fn(|i| z.x[0][i] - self.nominal_k[i]);
        let mut rows = heapless::Vec::new();
        for (((row, f), c), &rate) in self.rows.iter().zip(&ev.values).zip(&ev.gradients).zip(&ev.rates) {
            let mut sens = vec![[0.0; 6]; tcms_ahead];
            sens[row.node] = *c;
            for n in (0..row.node).rev() {
                sens[n] = row_times(&sens[n + 1], &ev.stms[n]);
            }
            let f_lin = f + guidance_core::types::dot6(c, &a[row.node]);
            let mut constant = guidance_core::types::dot6(&sens[0], &rho) - f_lin;
            for (sj, dv) in sens.iter().zip(&z.dv).take(row.node + 1) {
                constant += sj[3] * dv[0] + sj[4] * dv[1] + sj[5] * dv[2];
            }
            let sens = heapless::Vec::from_slice(&sens).map_err(|_| GuidanceFailure::Capacity("sensitivities"))?;
            rows.push(RowUpdate { sens, constant, rate }).map_err(|_| GuidanceFailure::Capacity("rows"))?;
        }
        let law = LawUpdate::Target { rows };
        let solve = |law: &LawUpdate<MAX_TCMS, MAX_ROWS>| {
            let update = Guidance { law: law.clone(), ..self.template.clone() };
            let mut scratch = TgProblem::new();
            match solve_tcm(plan, self.k, &rho, Some(&update), &mut scratch) {
                Ok(Solution::Target(t)) => Ok(t),
                Ok(_) => Err(GuidanceFailure::Plan("the plan's law is not TG".into())),
                Err(e) => Err(GuidanceFailure::Solve(format!("{e:?}"))),
            }
        };
        let t = solve(&law)?;
        let sequence: Vec<DeltaV> = t.dv[..tcms_ahead.min(MAX_TCMS)].to_vec();
        let ddv: Vec<[f64; 3]> = z.dv.iter().zip(&sequence).map(|(dv, new)| core::array::from_fn(|c| new.0[c] - dv[c])).collect();
        // The least change: the same rows about zero impulses, i.e. each
        // constant less its Σⱼ sⱼ·Δvⱼ.
        let LawUpdate::Target { rows: about } = &law else { return Err(GuidanceFailure::Plan("the plan's law is not TG".into())) };
        let mut shifted = about.clone();
        for r in shifted.iter_mut() {
            r.constant -= r.sens.iter().zip(&z.dv).map(|(sj, dv)| sj[3] * dv[0] + sj[4] * dv[1] + sj[5] * dv[2]).sum::<f64>();
        }
        let change = solve(&LawUpdate::Target { rows: shifted })?;
        let feasible_dv: Vec<[f64; 3]> = (0..z.dv.len()).map(|n| change.dv.get(n).map_or([0.0; 3], |d| d.0)).collect();
        let mut step = Step {
            law,
            sequence,
            dz: Iterate { dv: Vec::new(), x: Vec::new() },
            feasibility: Iterate { dv: Vec::new(), x: Vec::new() },
            a,
            g,
            least_squares: t.case == SolveCase::LeastSquares,
        };
        step.dz = step.along(ddv);
        step.feasibility = step.along(feasible_dv);
        Ok(step)
    }

    /// Solve from what the last TCM planned (its impulses and patch
    /// states; without patches, zero impulses on the nominal: the plan's
    /// own sequence is linear about the nominal through every flyby ahead
    /// and starts far outside the basin, 0.1–0.4 km/s measured): directly,
    /// then by continuation on the deviation from an anchor the problem is
    /// solved at: the last TCM's plan where its patches hold this TCM's
    /// epoch (its state there), and the nominal (zero impulses) where there
    /// is none or its own stage does not converge (with a horizon, rows
    /// enter that the last plan never met). A continuation that stops
    /// short returns its last converged stage ([`Shot::reached`]); one that
    /// converges no stage beyond the nominal anchor fails.
    pub fn solve(&self, planned: Option<&Planned>) -> Result<Shot, GuidanceFailure> {
        if self.rows.is_empty() {
            // Nothing ahead to target: no impulse.
            let sequence = vec![DeltaV::ZERO; self.ground.plan.tcms.len() - self.k];
            return Ok(Shot {
                law: LawUpdate::Target { rows: heapless::Vec::new() },
                sequence,
                misses: Vec::new(),
                stages: 1,
                patches: Vec::new(),
                reached: None,
            });
        }
        let mut misses = Vec::new();
        let mut budget = MAX_TOTAL_ITERATIONS;
        let warm = planned.map_or(&[][..], |p| p.patches.as_slice());
        let start = if warm.is_empty() { &[][..] } else { planned.map_or(&[][..], |p| p.sequence.as_slice()) };
        let z0 = self.start(start, warm)?;
        if let Some((z, law, sequence)) = self.stage(z0.clone(), DIRECT_ITERATIONS, &mut misses, &mut budget) {
            return Ok(Shot { law, sequence, misses, stages: 1, patches: self.patches(&z), reached: None });
        }
        let on_plan = warm.iter().find(|(t, _)| *t == self.nodes[0]).map(|(_, x)| *x);
        let nominal = Iterate { dv: vec![[0.0; 3]; z0.dv.len()], ..self.start(&[], &[])? };
        // The last TCM's plan first; where its stage does not converge (a
        // horizon brings rows in that it never met), the nominal.
        let anchors = on_plan.map(|x| (x, z0, false)).into_iter().chain([(self.nominal_k, nominal, true)]);
        for (anchor, z_anchor, is_nominal) in anchors {
            if let Some(shot) = self.continuation(anchor, &z_anchor, is_nominal, &mut misses, &mut budget) {
                return shot;
            }
        }
        Err(self.failure(0.0, &misses))
    }

    /// The continuation on the deviation from `anchor` (its iterate
    /// `z_anchor`, the nominal's when `nominal`) to `x_k`: `None` when the
    /// stage at the anchor itself does not converge. A continuation that
    /// stops short returns its last converged stage ([`Shot::reached`]),
    /// except at the nominal anchor itself (the plan's rows: a failure).
    fn continuation(
        &self,
        anchor: [f64; 6],
        z_anchor: &Iterate,
        nominal: bool,
        misses: &mut Vec<f64>,
        budget: &mut usize,
    ) -> Option<Result<Shot, GuidanceFailure>> {
        let at = |z: &Iterate, s: f64| {
            let mut z = z.clone();
            z.x[0] = core::array::from_fn(|i| anchor[i] + s * (self.x_k[i] - anchor[i]));
            z
        };
        let mut stages = 2;
        let mut solved = self.stage(at(z_anchor, 0.0), MAX_ITERATIONS, misses, budget)?;
        let (mut s, mut increment) = (0.0_f64, 0.25_f64);
        loop {
            let next = (s + increment).min(1.0);
            match self.stage(at(&solved.0, next), MAX_ITERATIONS, misses, budget) {
                Some(done) => {
                    stages += 1;
                    if next >= 1.0 {
                        let (z, law, sequence) = done;
                        let patches = self.patches(&z);
                        return Some(Ok(Shot { law, sequence, misses: std::mem::take(misses), stages, patches, reached: None }));
                    }
                    (solved, s, increment) = (done, next, 1.5 * increment);
                }
                None => {
                    increment = 0.5 * (next - s);
                    if increment < MIN_INCREMENT || *budget == 0 {
                        // The last stage that converged, where it got to
                        // (about the nominal itself, that is the plan's
                        // rows: a fall-back).
                        if s == 0.0 && nominal {
                            return Some(Err(self.failure(s, misses)));
                        }
                        let (z, law, sequence) = solved;
                        let patches = self.patches(&z);
                        return Some(Ok(Shot { law, sequence, misses: std::mem::take(misses), stages, patches, reached: Some(s) }));
                    }
                }
            }
        }
    }

    fn failure(&self, s: f64, misses: &[f64]) -> GuidanceFailure {
        GuidanceFailure::NotConverged { scale: s, miss: misses.last().copied().unwrap_or(f64::NAN), iterations: misses.len() }
    }
}
