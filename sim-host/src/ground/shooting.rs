//! Target guidance's ground solve by multiple shooting across the flybys
//! ahead.
//!
//! The problem at the cut-off of TCM `k`, from the reference state `x_k`
//! at `t_k` (the navigation solution flown to the TCM), is TG's in the full
//! model:
//!
//! ```text
//!   min ½ Σⱼ ‖Δvⱼ‖²   subject to   f_i(x(tₑᵢ)) = 0   for every row i ahead
//! ```
//!
//! (trigger `(r − r_b)·(v − v_b)`, altitude and latitude at each flyby's
//! nominal C/A epoch `tₑ`; a state component at a fixed epoch), with the
//! weighted least-squares compromise of minimum norm where the rows
//! outnumber what the TCMs can meet, exactly as the flight code's solver
//! ([`guidance_core::tg`]). Single shooting flies `x_k` through every
//! flyby ahead in one piece; each flyby multiplies a deviation by 10³–10⁴,
//! so its linearisation is valid only in a basin that shrinks with every
//! flyby. Here the trajectory is cut at **patch nodes**: every TCM ahead
//! and every targeted event, in time order. The unknowns are the impulses
//! `Δvⱼ` and the state `Xₙ` at each node `n ≥ 1` (before the impulse at a
//! TCM node; node 0 is `x_k`, fixed). An arc runs from one node to the
//! next, so no arc crosses more than half a flyby, and the constraints are
//!
//! ```text
//!   continuity   dₙ = φ(tₙ₊₁; tₙ, Xₙ + I_v Δv₍ₙ₎) − Xₙ₊₁ = 0
//!   rows         f_i(X_e(i)) = 0
//! ```
//!
//! Each iteration linearises every arc (its STM `Φₙ`) and **condenses**
//! (Bock & Plitt 1984): the continuity equations, solved forward in time,
//! give every node's correction as `δXₙ = aₙ + Gₙ δΔv` with
//!
//! ```text
//!   a₀ = 0, G₀ = 0,   aₙ₊₁ = Φₙ aₙ + dₙ,   Gₙ₊₁ = Φₙ (Gₙ + E₍ₙ₎)
//! ```
//!
//! (`E₍ₙ₎` puts the TCM of node `n`, if any, on the velocity), so that row
//! `i` becomes linear in the impulses: sensitivities `c_i Φ(tₑ, tⱼ)` (the
//! arcs' STMs multiplied back from the event) and the value
//! `f_i + c_i a_e` it takes with the continuity defects closed. That is a
//! guidance update's TG problem ([`guidance_core::guidance_update`]):
//! `solve_tcm` (the executive's own function) gives the minimum-norm
//! sequence `Δv⁺` that meets it, and the nodes move by `aₙ + Gₙ (Δv⁺ − Δv)`.
//! This is Gauss–Newton on the constraints with the minimum-norm step in
//! the impulses: feasibility converges quadratically, the minimum norm
//! linearly with the constraints' curvature.
//!
//! **Globalisation**: the step is halved (at most [`HALVINGS`] times) until
//! the largest normalised constraint (rows in their tolerances, continuity
//! in [`CONTINUITY_KM`] and [`CONTINUITY_KMS`]) falls, or stays below one
//! tolerance. **Continuation**: where the direct solve fails, the
//! deviation is scaled, `x_k(s) = x*_k + s (x_k − x*_k)`, from `s = 0` (the
//! nominal, solved by zero impulses) to 1, each stage warm-started from the
//! last; the increment grows by half after a stage that converges and halves
//! after one that does not, down to [`MIN_INCREMENT`].
//!
//! The update uplinked is the last linearisation's: with the solve
//! converged, its minimum-norm solution is the converged sequence, and the
//! executive computes the command from it bit for bit.

use super::guidance::Planned;
use super::guidance::{GuidanceFailure, GuidanceGround};
use crate::physics::body::Body;
use crate::physics::dop853::Tolerances;
use crate::physics::propagate::{Maneuver, PropagationError, Propagator};
use crate::physics::vec3::{cross, unit};
use crate::tour::uplink::{flyby_gradients, row_times};
use guidance_core::exec::{solve_tcm, Guidance, Solution};
use guidance_core::guidance_update::{LawUpdate, RowUpdate};
use guidance_core::plan::{EventKind, RowKind, MAX_ROWS, MAX_TCMS};
use guidance_core::tg::TgProblem;
use guidance_core::{DeltaV, Epoch, Stm};

/// Continuity tolerance in position, km (10 m): a defect of this size
/// counts as one tolerance in the merit.
pub const CONTINUITY_KM: f64 = 1e-2;
/// Continuity tolerance in velocity, km/s (1 cm/s).
pub const CONTINUITY_KMS: f64 = 1e-5;
/// Converged: every row below this many tolerances (10 m of altitude),
/// every continuity defect below one tolerance (its effect on the rows is
/// in the update's constants to first order), and the last step's impulses
/// below [`STEP_KMS`].
pub const CONVERGED: f64 = 1e-2;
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
/// The smallest continuation increment before the solve has failed.
pub const MIN_INCREMENT: f64 = 1.0 / 32.0;
/// Iterations over all stages at most.
pub const MAX_TOTAL_ITERATIONS: usize = 80;
/// Integrator steps an arc may take (an arc of a trial step that runs into
/// a moon would otherwise crawl to the integrator's own limit).
const ARC_STEPS: usize = 20_000;

/// What a node of the shooting is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    /// TCM `j` of the plan (the impulse applies at departure).
    Tcm(usize),
    /// Event `e` of the plan.
    Event(usize),
}

#[derive(Debug, Clone, Copy)]
struct PatchNode {
    epoch: Epoch,
    role: Role,
}

/// A row ahead: the node it is evaluated at, its weight (1/tolerance) and
/// what it measures there.
struct Row {
    node: usize,
    weight: f64,
    quantity: Quantity,
}

#[derive(Debug, Clone, Copy)]
enum Quantity {
    Trigger { body: Body },
    Altitude { body: Body, target_km: f64 },
    Latitude { body: Body, target_rad: f64 },
    State { component: usize, target: f64 },
}

/// The unknowns: impulses of the TCM nodes (in node order) and the states
/// of nodes `1..`.
#[derive(Debug, Clone)]
struct Iterate {
    dv: Vec<[f64; 3]>,
    /// `x[0]` is the fixed start `x_k(s)`.
    x: Vec<[f64; 6]>,
}

/// The constraints at an iterate, with the arcs' STMs.
struct Evaluation {
    defects: Vec<[f64; 6]>,
    stms: Vec<Stm>,
    values: Vec<f64>,
    gradients: Vec<[f64; 6]>,
}

impl Evaluation {
    /// Every constraint in tolerances: the rows, then each arc's position
    /// and velocity defect.
    fn scaled<'s>(&'s self, rows: &'s [Row]) -> impl Iterator<Item = f64> + 's {
        let rows = self.values.iter().zip(rows).map(|(f, r)| (r.weight * f).abs());
        let arcs = self.defects.iter().flat_map(|d| {
            let p = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() / CONTINUITY_KM;
            let v = (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]).sqrt() / CONTINUITY_KMS;
            [p, v]
        });
        rows.chain(arcs)
    }

    /// The largest constraint in tolerances.
    fn merit(&self, rows: &[Row]) -> f64 {
        self.scaled(rows).fold(0.0, f64::max)
    }
}

/// The solve's answer.
#[derive(Debug, Clone)]
pub struct Shot {
    /// The TG rows about the converged iterate, as uplinked.
    pub law: LawUpdate<MAX_TCMS, MAX_ROWS>,
    /// The sequence they give, from TCM `k` on (one per plan TCM).
    pub sequence: Vec<DeltaV>,
    /// Per iteration, over all stages: the largest constraint in
    /// tolerances before its step.
    pub misses: Vec<f64>,
    /// Stages solved: 1 when the direct solve converged, else 2 (the
    /// anchor's) plus the continuation stages that converged.
    pub stages: usize,
    /// The converged patch states (epoch, state before the impulse at a
    /// TCM), node 0 included.
    pub patches: Vec<(Epoch, [f64; 6])>,
}

/// The multiple-shooting problem of one TCM.
pub struct TargetShooting<'g, 'a> {
    ground: &'g GuidanceGround<'a>,
    k: usize,
    nodes: Vec<PatchNode>,
    /// Per node, the index of its impulse among the unknowns (TCM nodes).
    impulse: Vec<Option<usize>>,
    rows: Vec<Row>,
    /// The nominal `x*_k` and the reference `x_k` at the TCM.
    nominal_k: [f64; 6],
    x_k: [f64; 6],
    /// The update the rows go into (legs, cut-off, ids).
    template: &'g Guidance<MAX_TCMS, MAX_ROWS>,
    /// The ground's propagator with [`ARC_STEPS`] at most per arc.
    capped: Propagator<'a>,
}

/// `a + s b`.
fn axpy<const N: usize>(a: &[f64; N], s: f64, b: &[f64; N]) -> [f64; N] {
    core::array::from_fn(|i| a[i] + s * b[i])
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
        let mut events: Vec<usize> = ahead.iter().map(|&i| usize::from(plan.rows[i].event)).collect();
        events.sort_unstable();
        events.dedup();
        let last = events.iter().filter_map(|&e| plan.events.get(e)).map(|e| e.epoch.0).fold(t_k.0, f64::max);
        let mut nodes: Vec<PatchNode> = plan
            .tcms
            .iter()
            .enumerate()
            .skip(k)
            .filter(|(j, s)| *j == k || s.epoch.0 < last)
            .map(|(j, s)| PatchNode { epoch: s.epoch, role: Role::Tcm(j) })
            .collect();
        for &e in &events {
            let ev = plan.events.get(e).ok_or_else(|| GuidanceFailure::Plan(format!("no event {e}")))?;
            nodes.push(PatchNode { epoch: ev.epoch, role: Role::Event(e) });
        }
        nodes.sort_by(|a, b| a.epoch.0.total_cmp(&b.epoch.0));
        if nodes.windows(2).any(|w| w[0].epoch.0 >= w[1].epoch.0) {
            return Err(GuidanceFailure::Plan("two shooting nodes at one epoch (a TCM at an event)".into()));
        }
        let mut rows = Vec::new();
        for &i in &ahead {
            let spec = &plan.rows[i];
            let e = usize::from(spec.event);
            let event = &plan.events[e];
            let node = nodes.iter().position(|n| n.role == Role::Event(e)).ok_or_else(|| GuidanceFailure::Plan(format!("row {i}")))?;
            let quantity = match (event.kind, spec.kind) {
                (EventKind::FixedEpoch, RowKind::State(q)) => {
                    if event.epoch != plan.end {
                        return Err(GuidanceFailure::Plan(format!("row {i}: a state row at {} s, not the end", event.epoch.0)));
                    }
                    let q = usize::from(q);
                    Quantity::State { component: q, target: ground.end_state[q] }
                }
                (EventKind::Flyby, kind) => {
                    let label = event.label.as_str();
                    let fb = ground.flybys.iter().find(|f| f.label == label).ok_or_else(|| GuidanceFailure::FlybyLost(label.into()))?;
                    match kind {
                        RowKind::Trigger => Quantity::Trigger { body: fb.body },
                        RowKind::Altitude => Quantity::Altitude { body: fb.body, target_km: fb.altitude_km },
                        RowKind::Latitude => Quantity::Latitude { body: fb.body, target_rad: fb.latitude_deg.to_radians() },
                        RowKind::State(_) => return Err(GuidanceFailure::Plan(format!("row {i}: a state row on a flyby"))),
                    }
                }
                (EventKind::FixedEpoch, _) => return Err(GuidanceFailure::Plan(format!("row {i}: a fixed-epoch event with a flyby row"))),
            };
            rows.push(Row { node, weight: spec.weight, quantity });
        }
        let mut count = 0;
        let impulse = nodes
            .iter()
            .map(|p| {
                let slot = matches!(p.role, Role::Tcm(_)).then_some(count);
                count += usize::from(slot.is_some());
                slot
            })
            .collect();
        let tol = Tolerances { max_steps: ARC_STEPS.min(ground.prop.tol.max_steps), ..ground.prop.tol };
        let capped = Propagator { tol, ..*ground.prop };
        Ok(TargetShooting { ground, k, nodes, impulse, rows, nominal_k, x_k, template, capped })
    }

    /// The TCM nodes in order, `(node, plan TCM)`: the order of the
    /// impulses among the unknowns.
    fn tcm_slots(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.nodes.iter().enumerate().filter_map(|(n, p)| match p.role {
            Role::Tcm(j) => Some((n, j)),
            Role::Event(_) => None,
        })
    }

    /// The start of the shooting: `sequence` (from TCM `k` on), and each
    /// node at the state `warm` gives for its epoch (the last TCM's
    /// converged patches), else on the nominal (TCMs from the plan's chain,
    /// events flown from the TCM before them along the nominal). The start
    /// node is `x_k`.
    fn start(&self, sequence: &[DeltaV], warm: &[(Epoch, [f64; 6])]) -> Result<Iterate, GuidanceFailure> {
        let plan = self.ground.plan;
        let dv: Vec<[f64; 3]> = self.tcm_slots().map(|(_, j)| sequence.get(j - self.k).map_or([0.0; 3], |d| d.0)).collect();
        let mut x = vec![self.x_k];
        let mut known = (self.nodes[0].epoch, self.nominal_k);
        for p in &self.nodes[1..] {
            let warm_state = warm.iter().find(|(t, _)| *t == p.epoch).map(|(_, w)| *w);
            let state = match (p.role, warm_state) {
                (Role::Tcm(j), warm_state) => {
                    let node = plan.node_at(plan.tcms[j].epoch).and_then(|n| plan.nodes.get(n));
                    let s = node.map(|n| n.nominal).ok_or_else(|| GuidanceFailure::Plan(format!("TCM {j} is not a chain node")))?;
                    known = (p.epoch, s);
                    warm_state.unwrap_or(s)
                }
                (Role::Event(_), Some(w)) => w,
                (Role::Event(e), None) if plan.events[e].kind == EventKind::FixedEpoch => self.ground.end_state,
                (Role::Event(_), None) => self.arc(self.ground.prop, known.0, p.epoch, &known.1, [0.0; 3], false)?.0,
            };
            x.push(state);
        }
        Ok(Iterate { dv, x })
    }

    /// The converged patch states of `z` with their epochs, node 0 included.
    fn patches(&self, z: &Iterate) -> Vec<(Epoch, [f64; 6])> {
        self.nodes.iter().zip(&z.x).map(|(p, x)| (p.epoch, *x)).collect()
    }

    /// Fly from `x` at `t0` (impulse `dv` at departure, the nominal's
    /// deterministic maneuvers on the way) to `t1`: the state there and
    /// `Φ(t1, t0)`.
    fn arc(
        &self,
        prop: &Propagator,
        t0: Epoch,
        t1: Epoch,
        x: &[f64; 6],
        dv: [f64; 3],
        stm: bool,
    ) -> Result<([f64; 6], Stm), GuidanceFailure> {
        let mut mans = vec![Maneuver { epoch: t0, dv_kms: dv }];
        mans.extend(self.ground.maneuvers.iter().filter(|m| m.epoch.0 > t0.0 && m.epoch.0 <= t1.0));
        let tr = prop.propagate(t0, x, &[t1], &mans, &[], stm)?;
        let s = tr.samples.last().ok_or(PropagationError::EpochBehind(t1.0))?;
        Ok((s.state, s.stm.unwrap_or(Stm::IDENTITY)))
    }

    /// The constraints at `z`, with every arc's STM.
    fn evaluate(&self, z: &Iterate) -> Result<Evaluation, GuidanceFailure> {
        let mut defects = Vec::with_capacity(self.nodes.len());
        let mut stms = Vec::with_capacity(self.nodes.len());
        for n in 0..self.nodes.len() - 1 {
            let dv = self.impulse[n].map_or([0.0; 3], |i| z.dv[i]);
            let (y, phi) = self.arc(&self.capped, self.nodes[n].epoch, self.nodes[n + 1].epoch, &z.x[n], dv, true)?;
            defects.push(core::array::from_fn(|i| y[i] - z.x[n + 1][i]));
            stms.push(phi);
        }
        let mut values = Vec::with_capacity(self.rows.len());
        let mut gradients = Vec::with_capacity(self.rows.len());
        for row in &self.rows {
            let (f, c) = self.row(row, &z.x[row.node], self.nodes[row.node].epoch)?;
            values.push(f);
            gradients.push(c);
        }
        Ok(Evaluation { defects, stms, values, gradients })
    }

    /// A row's value and gradient at the state `x` of its node.
    fn row(&self, row: &Row, x: &[f64; 6], t: Epoch) -> Result<(f64, [f64; 6]), GuidanceFailure> {
        let flyby = |body| -> Result<_, GuidanceFailure> {
            let b = self.ground.prop.dynamics.ephemeris.state(body, t).map_err(|e| GuidanceFailure::Propagation(e.to_string()))?;
            let h = unit(&cross(&[b[0], b[1], b[2]], &[b[3], b[4], b[5]]));
            let rel: [f64; 6] = core::array::from_fn(|i| x[i] - b[i]);
            let r = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
            Ok((rel, r, h, flyby_gradients(x, &b, &h)))
        };
        Ok(match row.quantity {
            Quantity::Trigger { body } => {
                let (rel, _, _, (c, _, _)) = flyby(body)?;
                (rel[0] * rel[3] + rel[1] * rel[4] + rel[2] * rel[5], c)
            }
            Quantity::Altitude { body, target_km } => {
                let (_, r, _, (_, c, _)) = flyby(body)?;
                (r - body.radius_km() - target_km, c)
            }
            Quantity::Latitude { body, target_rad } => {
                let (rel, r, h, (_, _, c)) = flyby(body)?;
                let s = (h[0] * rel[0] + h[1] * rel[1] + h[2] * rel[2]) / r;
                (s.clamp(-1.0, 1.0).asin() - target_rad, c)
            }
            Quantity::State { component, target } => {
                (x[component] - target, core::array::from_fn(|i| if i == component { 1.0 } else { 0.0 }))
            }
        })
    }

    /// The condensed step at `z`: the rows of the update (sensitivities
    /// per TCM from `k` on, constants), the sequence they give, and the
    /// step in the unknowns.
    fn step(&self, z: &Iterate, ev: &Evaluation) -> Result<(LawUpdate<MAX_TCMS, MAX_ROWS>, Vec<DeltaV>, Iterate), GuidanceFailure> {
        let plan = self.ground.plan;
        let tcms_ahead = plan.tcms.len() - self.k;
        let n_dv = z.dv.len();
        // Forward: aₙ and Gₙ (6 × 3·n_dv).
        let mut a = vec![[0.0; 6]];
        let mut g = vec![vec![[0.0; 6]; 3 * n_dv]]; // columns
        for n in 0..self.nodes.len() - 1 {
            let phi = &ev.stms[n];
            let mut cols = g[n].clone();
            if let Some(i) = self.impulse[n] {
                for c in 0..3 {
                    cols[3 * i + c][3 + c] += 1.0;
                }
            }
            g.push(cols.iter().map(|col| phi.apply(col)).collect());
            let mapped = phi.apply(&a[n]);
            a.push(core::array::from_fn(|i| mapped[i] + ev.defects[n][i]));
        }
        // Rows: c Φ(tₑ, tⱼ) back from the event node; the value with the
        // defects closed; κ as guidance_update defines it about ρ = x_k(s) − x*_k.
        let rho: [f64; 6] = core::array::from_fn(|i| z.x[0][i] - self.nominal_k[i]);
        let mut rows = heapless::Vec::new();
        for ((row, f), c) in self.rows.iter().zip(&ev.values).zip(&ev.gradients) {
            let mut sens = vec![[0.0; 6]; tcms_ahead];
            let mut s = *c;
            for n in (0..row.node).rev() {
                s = row_times(&s, &ev.stms[n]);
                if let Role::Tcm(j) = self.nodes[n].role {
                    sens[j - self.k] = s;
                }
            }
            let f_lin = f + guidance_core::types::dot6(c, &a[row.node]);
            let mut constant = guidance_core::types::dot6(&sens[0], &rho) - f_lin;
            for ((n, j), dv) in self.tcm_slots().zip(&z.dv) {
                if n < row.node {
                    let sj = &sens[j - self.k];
                    constant += sj[3] * dv[0] + sj[4] * dv[1] + sj[5] * dv[2];
                }
            }
            let sens = heapless::Vec::from_slice(&sens).map_err(|_| GuidanceFailure::Capacity("sensitivities"))?;
            rows.push(RowUpdate { sens, constant }).map_err(|_| GuidanceFailure::Capacity("rows"))?;
        }
        let law = LawUpdate::Target { rows };
        let update = Guidance { law: law.clone(), ..self.template.clone() };
        let mut scratch = TgProblem { rows: heapless::Vec::new(), tcms: 0 };
        let solution = solve_tcm(plan, self.k, &rho, Some(&update), &mut scratch).map_err(|e| GuidanceFailure::Solve(format!("{e:?}")))?;
        let Solution::Target(t) = solution else { return Err(GuidanceFailure::Plan("the plan's law is not TG".into())) };
        let sequence: Vec<DeltaV> = t.dv[..tcms_ahead.min(MAX_TCMS)].to_vec();
        let ddv: Vec<[f64; 3]> =
            self.tcm_slots().zip(&z.dv).map(|((_, j), dv)| core::array::from_fn(|c| sequence[j - self.k].0[c] - dv[c])).collect();
        let flat: Vec<f64> = ddv.iter().flatten().copied().collect();
        let dx: Vec<[f64; 6]> = (0..self.nodes.len())
            .map(|n| core::array::from_fn(|i| a[n][i] + g[n].iter().zip(&flat).map(|(col, d)| col[i] * d).sum::<f64>()))
            .collect();
        Ok((law, sequence, Iterate { dv: ddv, x: dx }))
    }

    /// `z + α δz`, the start node kept.
    fn moved(z: &Iterate, dz: &Iterate, alpha: f64) -> Iterate {
        Iterate {
            dv: z.dv.iter().zip(&dz.dv).map(|(a, b)| axpy(a, alpha, b)).collect(),
            x: z.x.iter().zip(&dz.x).enumerate().map(|(n, (a, b))| if n == 0 { *a } else { axpy(a, alpha, b) }).collect(),
        }
    }

    /// Solve one stage from `z` (its start node set) in at most `cap`
    /// iterations; the converged iterate, its update rows and sequence.
    /// `misses` hears each iteration's merit; `budget` counts down the
    /// iterations left.
    fn stage(
        &self,
        mut z: Iterate,
        cap: usize,
        misses: &mut Vec<f64>,
        budget: &mut usize,
    ) -> Option<(Iterate, LawUpdate<MAX_TCMS, MAX_ROWS>, Vec<DeltaV>)> {
        let mut ev = self.evaluate(&z).ok()?;
        for _ in 0..cap {
            if *budget == 0 {
                return None;
            }
            *budget -= 1;
            let m = ev.merit(&self.rows);
            misses.push(m);
            let (law, sequence, dz) = self.step(&z, &ev).ok()?;
            let largest_dv = dz.dv.iter().flatten().fold(0.0_f64, |a, b| a.max(b.abs()));
            let rows_miss = ev.values.iter().zip(&self.rows).fold(0.0_f64, |a, (f, r)| a.max((r.weight * f).abs()));
            if largest_dv < STEP_KMS && rows_miss < CONVERGED && m < 1.0 {
                return Some((z, law, sequence));
            }
            let mut alpha = 1.0;
            let mut moved = false;
            for _ in 0..=HALVINGS {
                let trial = Self::moved(&z, &dz, alpha);
                if let Ok(t) = self.evaluate(&trial) {
                    let mt = t.merit(&self.rows);
                    if mt.is_finite() && (mt < m || mt < 1.0) {
                        (z, ev) = (trial, t);
                        moved = true;
                        break;
                    }
                }
                alpha *= 0.5;
            }
            if !moved {
                return None;
            }
        }
        None
    }

    /// Solve from what the last TCM planned (its impulses and patch
    /// states; without patches, zero impulses on the nominal: the plan's
    /// own sequence is linear about the nominal through every flyby ahead
    /// and starts far outside the basin, 0.1–0.4 km/s measured): directly,
    /// then by continuation on the deviation from an anchor the problem is
    /// solved at, the last TCM's plan where its patches hold this TCM's
    /// epoch (its state there), else the nominal (zero impulses).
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
            });
        }
        let mut misses = Vec::new();
        let mut budget = MAX_TOTAL_ITERATIONS;
        let warm = planned.map_or(&[][..], |p| p.patches.as_slice());
        let start = if warm.is_empty() { &[][..] } else { planned.map_or(&[][..], |p| p.sequence.as_slice()) };
        let z0 = self.start(start, warm)?;
        if let Some((z, law, sequence)) = self.stage(z0.clone(), DIRECT_ITERATIONS, &mut misses, &mut budget) {
            return Ok(Shot { law, sequence, misses, stages: 1, patches: self.patches(&z) });
        }
        let (anchor, z_anchor) = match warm.iter().find(|(t, _)| *t == self.nodes[0].epoch) {
            Some((_, x)) => (*x, z0),
            None => (self.nominal_k, Iterate { dv: vec![[0.0; 3]; z0.dv.len()], ..self.start(&[], &[])? }),
        };
        let at = |z: &Iterate, s: f64| {
            let mut z = z.clone();
            z.x[0] = core::array::from_fn(|i| anchor[i] + s * (self.x_k[i] - anchor[i]));
            z
        };
        let mut stages = 2;
        let (mut solved, _, _) =
            self.stage(at(&z_anchor, 0.0), MAX_ITERATIONS, &mut misses, &mut budget).ok_or_else(|| self.failure(0.0, &misses))?;
        let (mut s, mut increment) = (0.0_f64, 0.25_f64);
        loop {
            let next = (s + increment).min(1.0);
            match self.stage(at(&solved, next), MAX_ITERATIONS, &mut misses, &mut budget) {
                Some((z, law, sequence)) => {
                    stages += 1;
                    if next >= 1.0 {
                        return Ok(Shot { law, sequence, misses, stages, patches: self.patches(&z) });
                    }
                    (solved, s, increment) = (z, next, 1.5 * increment);
                }
                None => {
                    increment = 0.5 * (next - s);
                    if increment < MIN_INCREMENT || budget == 0 {
                        return Err(self.failure(s, &misses));
                    }
                }
            }
        }
    }

    fn failure(&self, s: f64, misses: &[f64]) -> GuidanceFailure {
        GuidanceFailure::NotConverged { scale: s, miss: misses.last().copied().unwrap_or(f64::NAN), iterations: misses.len() }
    }
}
