//! One stage of the shooting: the iteration from a start to convergence
//! or failure, its line search over the step's two parts, its
//! acceleration and the test by the command's flight (the parent
//! module's documentation gives the method).

use super::{Evaluation, Iterate, Quantity, Step, TargetShooting, ACCELERATE_BELOW, CONVERGED, HALVINGS, MEMORY, NULL_HALVINGS, STEP_KMS};
use crate::ground::anderson::anderson;
use crate::ground::guidance::{flyby_row, nearest_approach};
use crate::physics::propagate::{ApproachSpec, Maneuver};
use guidance_core::guidance_update::LawUpdate;
use guidance_core::plan::{MAX_ROWS, MAX_TCMS};
use guidance_core::{DeltaV, Epoch};

impl TargetShooting<'_, '_> {
    /// Fly `sequence` (from TCM `k` on, with the nominal's maneuvers) from
    /// `x0` at TCM `k` to the end of the phase in one piece: where every
    /// row ahead is then within its tolerance at its C/A (the state rows
    /// at the end), that flight as an iterate (no continuity defect).
    fn flown_meeting_rows(&self, x0: &[f64; 6], sequence: &[DeltaV]) -> Option<Iterate> {
        let plan = self.ground.plan;
        let t0 = self.nodes[0];
        let mut mans: Vec<Maneuver> =
            plan.tcms.iter().skip(self.k).zip(sequence).map(|(slot, dv)| Maneuver { epoch: slot.epoch, dv_kms: dv.0 }).collect();
        mans.extend(self.ground.maneuvers.iter().filter(|m| m.epoch.0 > t0.0 && m.epoch.0 <= plan.end.0));
        let mut bodies: Vec<ApproachSpec> = Vec::new();
        for a in self.approaches.iter().flatten() {
            if !bodies.iter().any(|b| b.body == a.body) {
                bodies.push(*a);
            }
        }
        let stops: Vec<Epoch> = self.nodes[1..].iter().copied().chain([plan.end]).collect();
        let tr = self.capped.propagate(t0, x0, &stops, &mans, &bodies, false).ok()?;
        let end = tr.samples.last()?;
        for row in &self.rows {
            let f = match row.quantity {
                Quantity::State { component, target } => end.state[component] - target,
                Quantity::Flyby { flyby, kind, epoch } => {
                    let fb = &self.ground.flybys[flyby];
                    let (_, ca) = nearest_approach(tr.approaches.iter().map(|a| ((), a)), fb.body, epoch)?;
                    flyby_row(kind, fb, epoch, ca)?.miss(row.free_time_s)
                }
            };
            if (row.weight * f).abs() >= 1.0 {
                return None;
            }
        }
        // The samples at the nodes are after their impulses.
        let dv: Vec<[f64; 3]> = (0..self.nodes.len()).map(|n| sequence.get(n).map_or([0.0; 3], |d| d.0)).collect();
        let mut x = vec![*x0];
        for (sample, d) in tr.samples.iter().zip(&dv[1..]) {
            let mut before = sample.state;
            for c in 0..3 {
                before[3 + c] -= d[c];
            }
            x.push(before);
        }
        (x.len() == self.nodes.len()).then_some(Iterate { dv, x })
    }

    /// `z + α δz`, the start node kept.
    fn moved(z: &Iterate, dz: &Iterate, alpha: f64) -> Iterate {
        let add = |a: &[f64], d: &[f64], i: usize| a[i] + alpha * d[i];
        Iterate {
            dv: z.dv.iter().zip(&dz.dv).map(|(a, d)| core::array::from_fn(|i| add(a, d, i))).collect(),
            x: z.x
                .iter()
                .zip(&dz.x)
                .enumerate()
                .map(|(n, (a, d))| if n == 0 { *a } else { core::array::from_fn(|i| add(a, d, i)) })
                .collect(),
        }
    }

    /// `z + α δ_f + β (δz − δ_f)`, the start node kept: `α` of the
    /// feasibility part of the step and `β` of its null-space part.
    fn split(z: &Iterate, step: &Step, alpha: f64, beta: f64) -> Iterate {
        let (dz, f) = (&step.dz, &step.feasibility);
        let part = |d: &[f64], f: &[f64], i: usize| alpha * f[i] + beta * (d[i] - f[i]);
        let mixed = Iterate {
            dv: dz.dv.iter().zip(&f.dv).map(|(d, f)| core::array::from_fn(|i| part(d, f, i))).collect(),
            x: dz.x.iter().zip(&f.x).map(|(d, f)| core::array::from_fn(|i| part(d, f, i))).collect(),
        };
        Self::moved(z, &mixed, 1.0)
    }

    /// Solve one stage from `z` (its start node set) in at most `cap`
    /// iterations; the converged iterate, its update rows and sequence.
    /// `misses` hears each iteration's merit; `budget` counts down the
    /// iterations left.
    pub(super) fn stage(
        &self,
        mut z: Iterate,
        cap: usize,
        misses: &mut Vec<f64>,
        budget: &mut usize,
    ) -> Option<(Iterate, LawUpdate<MAX_TCMS, MAX_ROWS>, Vec<DeltaV>)> {
        let mut ev = self.evaluate(&z).ok()?;
        let mut history: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        // The share of the null-space part to try first: twice the last
        // taken, so that where the rows curve too much for the whole of
        // it the iterate moves along their manifold by shorter steps,
        // each restored by the next step's feasibility part.
        let mut reach = 1.0_f64;
        for _ in 0..cap {
            if *budget == 0 {
                return None;
            }
            *budget -= 1;
            let m = ev.merit(&self.rows);
            misses.push(m);
            let step = self.step(&z, &ev).ok()?;
            let largest_dv = step.dz.dv.iter().flatten().fold(0.0_f64, |a, b| a.max(b.abs()));
            // Converged: the impulses no longer move, the arcs meet, and the
            // rows are met (or at their least-squares compromise).
            if largest_dv < STEP_KMS && ev.continuity() < 1.0 && (step.least_squares || ev.rows(&self.rows).0 < CONVERGED) {
                return Some((z, step.law, step.sequence));
            }
            // Met: the iterate within one tolerance, and the command its
            // update gives, flown from the stage's start in one piece,
            // meets every row within its tolerance; that flight is the
            // iterate returned (the next TCM's warm start).
            if !step.least_squares && m < 1.0 {
                if let Some(flown) = self.flown_meeting_rows(&z.x[0], &step.sequence) {
                    return Some((flown, step.law, step.sequence));
                }
            }
            let u: Vec<f64> = z.dv.iter().flatten().copied().collect();
            let r: Vec<f64> = step.dz.dv.iter().flatten().copied().collect();
            let accelerated = if m < ACCELERATE_BELOW { anderson(&history, &u, &r) } else { None };
            history.push((u, r));
            if history.len() > MEMORY {
                history.remove(0);
            }
            let mut moved = false;
            if let Some(ddv) = accelerated {
                let trial = Self::moved(&z, &step.along(ddv), 1.0);
                if let Some((t, e)) = self.taken(m, trial) {
                    (z, ev, moved) = (t, e, true);
                } else {
                    history.clear();
                }
            }
            let from = reach;
            let shortened = (0..NULL_HALVINGS).map(|h| (1.0, from / f64::powi(2.0, h as i32)));
            let feasibility_only = (0..=HALVINGS).map(|h| (1.0 / f64::powi(2.0, h as i32), 0.0));
            // The longest trial, as the accelerated one, with its
            // second-order correction; the shorter ones as they are.
            for (i, (alpha, beta)) in shortened.chain(feasibility_only).enumerate() {
                if moved {
                    break;
                }
                let trial = Self::split(&z, &step, alpha, beta);
                let taken = if i == 0 {
                    self.taken(m, trial)
                } else {
                    self.evaluate(&trial).ok().filter(|t| Self::accept(m, t.merit(&self.rows))).map(|t| (trial, t))
                };
                if let Some((t, e)) = taken {
                    (z, ev, moved) = (t, e, true);
                    if alpha == 1.0 {
                        reach = f64::min(1.0, 2.0 * beta).max(from / f64::powi(2.0, NULL_HALVINGS as i32));
                    }
                }
            }
            if !moved {
                return None;
            }
        }
        None
    }

    /// The trial `trial` from an iterate of merit `m`, or where it is not
    /// taken, the trial restored by its own step's feasibility part (a
    /// second-order correction: a step along the rows' null space leaves
    /// them by its square, which one Newton step on the rows takes back),
    /// with its evaluation, if either is taken.
    fn taken(&self, m: f64, trial: Iterate) -> Option<(Iterate, Evaluation)> {
        let ev = self.evaluate(&trial).ok()?;
        let mt = ev.merit(&self.rows);
        if Self::accept(m, mt) {
            return Some((trial, ev));
        }
        if !mt.is_finite() {
            return None;
        }
        let step = self.step(&trial, &ev).ok()?;
        let restored = Self::moved(&trial, &step.feasibility, 1.0);
        let er = self.evaluate(&restored).ok()?;
        Self::accept(m, er.merit(&self.rows)).then_some((restored, er))
    }

    /// A trial's merit `trial` is taken from an iterate's `m` when it
    /// falls, or stays below one tolerance.
    fn accept(m: f64, trial: f64) -> bool {
        trial.is_finite() && (trial < m || trial < 1.0)
    }
}
