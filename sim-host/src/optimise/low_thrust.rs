//! The integrated approach on a low-thrust transfer (docs/METHODS.md
//! §10.7): the departure, the time of flight and the TCMs' epochs chosen
//! with the stochastic propellant in the objective,
//!
//! ```text
//! J(t₀, T, t₁) = m_D(t₀, T) + E[m_S(t₀, T, t₁)],
//! ```
//!
//! `m_D` the deterministic propellant (the design's electric propellant
//! and the nominal impulses' cold gas), `m_S` the cold gas of the TCMs'
//! corrections DG computes on board, its mean over a campaign of the
//! point on common random numbers (the same seed, the same draws per
//! sample at every point), as the thesis counts its total.
//!
//! **A point** `u ∈ [0, 1]³` is, about the campaign's design: the
//! departure within ± `optimise.departure_window_h`, the time of flight
//! within ± `optimise.time_of_flight_window_d`, and the first TCM's day
//! after departure in `optimise.first_tcm_days` (the others every
//! `[plan] interval_d` after it to `[plan] last_before_d` before the
//! rendezvous, so that the schedule's phase is the decision). The centre
//! of the epoch windows is the campaign's design itself.
//!
//! **The design at a point** is the collocation re-solved with its
//! departure and time of flight held there, from the campaign's design
//! moved to them ([`crate::low_thrust::transfer::moved_guess`], on its
//! refined mesh), never from a neighbour's: an evaluation depends on its
//! point alone, so that a resumed run, which replays its log, sees the
//! same values. The TCM day does not change the design: one is solved per
//! (t₀, T) and kept for the run.
//!
//! A point whose design or plans cannot be made, or whose every sample
//! failed, is an infeasible evaluation of objective [`REFUSED_KG`] (a
//! constant, for the resumed run's sake); every other point is feasible.

use crate::campaign::low_thrust::FlownLowThrust;
use crate::campaign::scenario::{Scenario, ScenarioError};
use crate::campaign::stats::{mean, paired_bootstrap_ci, percentile, sorted};
use crate::campaign::store::Record;
use crate::campaign::summary::PropellantSummary;
use crate::campaign::{in_process, Campaign, CampaignError};
use crate::input::MissionKind;
use crate::low_thrust::design::{design_from, tcm_epochs, LowThrustDesign};
use crate::low_thrust::scenario::LowThrustScenario;
use crate::low_thrust::uplink::DesignFile;
use crate::optimise::driver::{convergence, Entry, Evaluation, Finished, Problem, Settings};
use crate::physics::ephemeris::DAY_S;
use crate::physics::heliocentric::{open_solar_kernel, SolarBody, SolarEphemeris};
use crate::physics::time::iso_tdb;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex};

/// The objective of a point that could not be flown, kg: above any
/// transfer of the kind (M-ARGO's tank holds 2.8 kg).
pub const REFUSED_KG: f64 = 100.0;

/// The decision vector's length: the departure, the time of flight, the
/// first TCM's day.
pub const DIM: usize = 3;

const HOUR_S: f64 = 3_600.0;

/// A sample whose filter rejected more measurements than this is lost
/// (docs/scenarios/margo.md, "Navigation": a week's pass holds 26).
pub const LOST_REJECTED: u32 = 500;

/// The thesis's first guess and optimum (docs/scenarios/margo.md): time
/// of flight d, deterministic, stochastic and total propellant kg.
pub const THESIS: [(&str, f64, f64, f64, f64); 2] =
    [("first guess", 796.0, 0.857, 0.067, 0.924), ("optimised", 798.12, 0.858, 0.038, 0.896)];

/// A point of the decision vector, in physical units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// The departure.
    pub departure: Epoch,
    /// The time of flight, days.
    pub time_of_flight_d: f64,
    /// The first TCM, days after the departure.
    pub first_tcm_d: f64,
}

/// The box about the campaign's design (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LowThrustBox {
    /// The design's departure, the centre of its window.
    pub departure: Epoch,
    /// The design's time of flight, days.
    pub time_of_flight_d: f64,
    /// ± the departure, h.
    pub departure_h: f64,
    /// ± the time of flight, d.
    pub time_of_flight_window_d: f64,
    /// The first TCM's days after the departure, the bounds.
    pub first_tcm_days: [f64; 2],
}

/// `2u − 1`: the centre of a symmetric window at `u = ½`, exactly zero.
fn signed(u: f64) -> f64 {
    2.0 * u - 1.0
}

impl LowThrustBox {
    /// The point `u`.
    pub fn decode(&self, u: &[f64]) -> Point {
        let at = |k: usize| u.get(k).copied().unwrap_or(0.5);
        let [lo, hi] = self.first_tcm_days;
        Point {
            departure: Epoch(self.departure.0 + signed(at(0)) * self.departure_h * HOUR_S),
            time_of_flight_d: self.time_of_flight_d + signed(at(1)) * self.time_of_flight_window_d,
            first_tcm_d: lo + at(2) * (hi - lo),
        }
    }

    /// The point of the design with its first TCM on day `first_tcm_d`
    /// (clamped to the box).
    pub fn start(&self, first_tcm_d: f64) -> Vec<f64> {
        let [lo, hi] = self.first_tcm_days;
        vec![0.5, 0.5, if hi > lo { ((first_tcm_d - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.0 }]
    }
}

/// Why the optimisation cannot start.
#[derive(Debug, thiserror::Error)]
pub enum LowThrustOptimiseError {
    /// The campaign scenario, its design or its kernel.
    #[error("{0}")]
    Campaign(Box<CampaignError>),
    /// Not a campaign of the low-thrust kind.
    #[error("the low-thrust optimisation is the low-thrust kind's; this scenario is another kind's")]
    Kind,
}

impl From<CampaignError> for LowThrustOptimiseError {
    fn from(e: CampaignError) -> Self {
        LowThrustOptimiseError::Campaign(Box::new(e))
    }
}

/// What an evaluation tells of its point (an entry's `detail`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detail {
    /// Departure, ISO TDB.
    pub departure_tdb: String,
    /// Arrival, ISO TDB.
    pub arrival_tdb: String,
    /// Time of flight, days.
    pub time_of_flight_d: f64,
    /// The first TCM, days after the departure.
    pub first_tcm_d: f64,
    /// TCMs in the schedule.
    pub tcms: usize,
    /// The design's electric propellant, kg (absent without a design).
    pub design_kg: Option<f64>,
    /// The deterministic propellant `m_D`, kg.
    pub deterministic_kg: Option<f64>,
    /// The mean stochastic propellant `E[m_S]` over the flown samples, kg.
    pub stochastic_kg: Option<f64>,
    /// `J`, kg.
    pub total_kg: Option<f64>,
    /// The median stochastic propellant, kg: beside the mean, how much of
    /// it the lost samples' tail holds.
    pub stochastic_median_kg: Option<f64>,
    /// Samples lost: their filter rejected more than [`LOST_REJECTED`]
    /// measurements (it diverged and DG steered on a wrong estimate).
    pub lost: usize,
    /// Samples that failed (left out of the mean).
    pub failed: usize,
    /// Why the point could not be flown.
    pub refused: Option<String>,
}

impl Detail {
    fn of(p: &Point, tcms: usize) -> Detail {
        Detail {
            departure_tdb: iso_tdb(p.departure),
            arrival_tdb: iso_tdb(Epoch(p.departure.0 + p.time_of_flight_d * DAY_S)),
            time_of_flight_d: p.time_of_flight_d,
            first_tcm_d: p.first_tcm_d,
            tcms,
            design_kg: None,
            deterministic_kg: None,
            stochastic_kg: None,
            total_kg: None,
            stochastic_median_kg: None,
            lost: 0,
            failed: 0,
            refused: None,
        }
    }
}

/// The design at a point's (t₀, T), kept by the bits of both.
type Designs = Mutex<BTreeMap<(u64, u64), Arc<Result<LowThrustDesign, String>>>>;

/// The optimisation ready to run on the campaign's design.
pub struct LowThrustRun {
    /// The campaign scenario as given.
    pub scenario: Scenario,
    /// The scenario of an evaluation: `optimise.samples` in one part.
    pub eval: Scenario,
    /// The design scenario `[low_thrust] scenario` names.
    pub design_scenario: LowThrustScenario,
    /// The campaign's design: the first guess.
    pub base: DesignFile,
    /// The box.
    pub bounds: LowThrustBox,
    /// The start: the design with its scenario's first TCM day.
    pub start: Vec<f64>,
    kernel: Box<dyn SolarEphemeris>,
    designs: Designs,
}

/// A design's `(t₀, T)` in its own file's terms: the first and last
/// nodes' epochs.
fn span(d: &DesignFile) -> Option<(f64, f64)> {
    Some((d.nodes.first()?.epoch_s, d.nodes.last()?.epoch_s))
}

impl LowThrustRun {
    /// Read the campaign's design scenario and design, open the kernel
    /// over the box (with the target's elements' epoch) and lay out the
    /// decision vector about the design.
    pub fn prepare(scenario: Scenario) -> Result<LowThrustRun, LowThrustOptimiseError> {
        if scenario.kind != MissionKind::LowThrust {
            return Err(LowThrustOptimiseError::Kind);
        }
        let o = &scenario.optimise;
        o.check().map_err(|(key, value, why)| {
            CampaignError::Scenario(ScenarioError::Value { key: format!("optimise.{key}"), value: value.to_string(), why })
        })?;
        // The campaign's own checks, its design read and flown once.
        let eval = Scenario { samples: o.samples, part_size: o.samples, ..scenario.clone() };
        FlownLowThrust::open(&eval)?;
        let design_scenario = FlownLowThrust::design_scenario(&scenario)?;
        let lt = scenario.low_thrust.as_ref().ok_or(LowThrustOptimiseError::Kind)?;
        let bad = |key: &'static str, message: String| CampaignError::LowThrust { key, message };
        let json = std::fs::read_to_string(&lt.design).map_err(|e| bad("design", format!("{}: {e}", lt.design)))?;
        let base: DesignFile = serde_json::from_str(&json).map_err(|e| bad("design", format!("{}: {e}", lt.design)))?;
        let (t0, tf) = span(&base).ok_or_else(|| bad("design", format!("{}: no nodes", lt.design)))?;
        let bounds = LowThrustBox {
            departure: Epoch(t0),
            time_of_flight_d: (tf - t0) / DAY_S,
            departure_h: o.departure_window_h,
            time_of_flight_window_d: o.time_of_flight_window_d,
            first_tcm_days: o.first_tcm_days,
        };
        let window = design_scenario.window().map_err(|e| bad("scenario", e.to_string()))?;
        let margin = o.departure_window_h * HOUR_S + o.time_of_flight_window_d * DAY_S + 10.0 * DAY_S;
        let (from, to) = (Epoch(window.elements_epoch.0.min(t0 - margin)), Epoch(tf + margin));
        let mut bodies = design_scenario.dynamics.bodies.clone();
        for b in [SolarBody::Earth, SolarBody::Moon] {
            if !bodies.contains(&b) {
                bodies.push(b);
            }
        }
        let path = scenario.design_kernel(&lt.scenario, design_scenario.dynamics.kernel.as_deref()).map_err(|m| bad("scenario", m))?;
        let kernel = open_solar_kernel(&path, from, to, &bodies).map_err(|e| CampaignError::Ephemeris(Box::new(e)))?;
        let start = bounds.start(design_scenario.plan.first_after_d);
        Ok(LowThrustRun { scenario, eval, design_scenario, base, bounds, start, kernel, designs: Mutex::new(BTreeMap::new()) })
    }

    /// What makes two runs the same run: the evaluation scenario, the
    /// design, the box, the driver's settings.
    pub fn identity(&self, settings: &Settings) -> serde_json::Value {
        serde_json::json!({ "scenario": self.eval, "design": self.base.nodes, "box": self.bounds, "driver": settings })
    }

    /// The design scenario of point `p`: its departure and time of flight
    /// held, its first TCM on `p`'s day.
    fn scenario_at(&self, p: &Point) -> LowThrustScenario {
        let mut s = self.design_scenario.clone();
        let t = &mut s.transfer;
        (t.departure_from, t.departure_to, t.departure_guess) = (iso_tdb(p.departure), iso_tdb(p.departure), iso_tdb(p.departure));
        (t.min_time_of_flight_d, t.max_time_of_flight_d, t.time_of_flight_guess_d) =
            (p.time_of_flight_d, p.time_of_flight_d, p.time_of_flight_d);
        s.plan.first_after_d = p.first_tcm_d;
        s
    }

    /// The design at `p` (module documentation) with its TCMs by `p`'s
    /// schedule, or why it has none.
    pub fn design_at(&self, p: &Point) -> Result<DesignFile, String> {
        let s = self.scenario_at(p);
        let (t0, tf) = span(&self.base).ok_or("the campaign's design has no nodes")?;
        let centre = p.departure.0 == self.bounds.departure.0 && p.time_of_flight_d == self.bounds.time_of_flight_d;
        let (nodes, propellant_kg, span) = if centre {
            (self.base.nodes.clone(), self.base.propellant_kg, (t0, tf))
        } else {
            let solved = {
                let key = (p.departure.0.to_bits(), p.time_of_flight_d.to_bits());
                // Held while a design is solved: the driver evaluates one
                // point at a time, and each (t₀, T) is solved once.
                let mut cache = self.designs.lock().map_err(|_| "the design cache was poisoned by a panic")?;
                cache
                    .entry(key)
                    .or_insert_with(|| {
                        Arc::new(design_from(&s, self.kernel.as_ref(), Some(&self.base.nodes), |_| {}).map_err(|e| e.to_string()))
                    })
                    .clone()
            };
            let d = solved.as_ref().as_ref().map_err(Clone::clone)?;
            let (Some(a), Some(b)) = (d.nodes.first(), d.nodes.last()) else { return Err("the design has no nodes".into()) };
            (d.nodes.clone(), d.propellant_kg, (a.epoch_s, b.epoch_s))
        };
        let tcms = tcm_epochs(&s, span.0, span.1).into_iter().map(iso_tdb).collect();
        Ok(DesignFile { name: s.name.clone(), propellant_kg, tcms, nodes })
    }

    /// What the point `u` is, and the campaign of scenario `s` there or
    /// why it has none.
    pub fn campaign_at(&self, s: &Scenario, u: &[f64]) -> (Detail, Result<Campaign, String>) {
        let p = self.bounds.decode(u);
        let design = match self.design_at(&p) {
            Ok(d) => d,
            Err(why) => return (Detail::of(&p, 0), Err(format!("no design: {why}"))),
        };
        let mut detail = Detail::of(&p, design.tcms.len());
        detail.design_kg = Some(design.propellant_kg);
        let label = format!("the design at {}, {:.3} d", detail.departure_tdb, p.time_of_flight_d);
        let flown = FlownLowThrust::of(s, &self.scenario_at(&p), &design, &label).map_err(|e| e.to_string());
        (detail, flown.map(|f| Campaign::of_low_thrust(s.clone(), f)))
    }

    /// The evaluation at `u` on seed `seed`.
    pub fn evaluate_with_seed(&self, u: &[f64], seed: u64) -> Result<Evaluation, String> {
        let s = Scenario { seed, ..self.eval.clone() };
        let (mut detail, campaign) = self.campaign_at(&s, u);
        let refused = |mut detail: Detail, why: String| {
            detail.refused = Some(why);
            Ok(Evaluation { objective: REFUSED_KG, constraint: -1.0, detail: serde_json::to_value(detail).unwrap_or_default() })
        };
        let campaign = match campaign {
            Ok(c) => c,
            Err(why) => return refused(detail, why),
        };
        let records = campaign.fly_all(&in_process, &|_| {}).map_err(|e| e.to_string())?;
        let flown: Vec<f64> = records.iter().filter(|r| r.error.is_empty()).filter_map(|r| r.propellant.map(|p| p.stochastic_kg)).collect();
        detail.failed = records.len() - flown.len();
        let Some(row) = campaign.manifest.propellant.as_ref() else { return refused(detail, "no propellant row".into()) };
        if flown.is_empty() {
            return refused(detail, "every sample failed".into());
        }
        detail.lost = records.iter().filter(|r| r.error.is_empty() && r.tracking[1] > LOST_REJECTED).count();
        detail.stochastic_median_kg = Some(percentile(&sorted(&flown), 0.5));
        let stochastic = mean(&flown);
        let total = row.deterministic_kg + stochastic;
        (detail.deterministic_kg, detail.stochastic_kg, detail.total_kg) = (Some(row.deterministic_kg), Some(stochastic), Some(total));
        Ok(Evaluation { objective: total, constraint: 1.0, detail: serde_json::to_value(detail).unwrap_or_default() })
    }
}

impl Problem for LowThrustRun {
    fn evaluate(&self, u: &[f64]) -> Result<Evaluation, String> {
        self.evaluate_with_seed(u, self.eval.seed)
    }
}

/// One point's fresh-sample figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flown {
    /// The decision vector there.
    pub point: Detail,
    /// The campaign's propellant summary.
    pub propellant: PropellantSummary,
}

/// The verification on fresh samples: the first guess and the optimum
/// flown on the same draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verified {
    /// Paired samples (flown at both).
    pub samples: usize,
    /// The first guess.
    pub first_guess: Flown,
    /// The optimum.
    pub optimised: Flown,
    /// The stochastic propellant's mean reduction over the paired samples,
    /// kg, and its paired bootstrap 95 % interval.
    pub stochastic_reduction_kg: f64,
    /// See `stochastic_reduction_kg`.
    pub stochastic_reduction_ci: [f64; 2],
    /// The total's reduction (the deterministic's change with it), kg,
    /// and its interval.
    pub total_reduction_kg: f64,
    /// See `total_reduction_kg`.
    pub total_reduction_ci: [f64; 2],
}

/// Verify on the records of two campaigns flown on the same seed: the
/// first guess `a` and the optimum `b`; `resamples` for the paired
/// intervals, from `seed`.
pub fn verify(a: (&[Record], Flown), b: (&[Record], Flown), resamples: usize, seed: u64) -> Verified {
    let kg = |rs: &[Record]| -> BTreeMap<u64, f64> {
        rs.iter().filter(|r| r.error.is_empty()).filter_map(|r| r.propellant.map(|p| (r.sample, p.stochastic_kg))).collect()
    };
    let (ka, kb) = (kg(a.0), kg(b.0));
    let d: Vec<f64> = ka.iter().filter_map(|(i, x)| kb.get(i).map(|y| x - y)).collect();
    let of = |idx: &[usize]| mean(&idx.iter().filter_map(|&i| d.get(i).copied()).collect::<Vec<_>>());
    let all: Vec<usize> = (0..d.len()).collect();
    let ci = paired_bootstrap_ci(d.len(), resamples, seed, of);
    let dd = a.1.propellant.deterministic_kg - b.1.propellant.deterministic_kg;
    Verified {
        samples: d.len(),
        stochastic_reduction_kg: of(&all),
        stochastic_reduction_ci: ci,
        total_reduction_kg: dd + of(&all),
        total_reduction_ci: ci.map(|c| dd + c),
        first_guess: a.1,
        optimised: b.1,
    }
}

/// Everything the report shows.
pub struct Reported<'a> {
    /// The run.
    pub run: &'a LowThrustRun,
    /// The run as the driver finished it.
    pub done: Finished<'a>,
    /// The verification on fresh samples.
    pub verified: Option<&'a Verified>,
}

fn detail(e: &Entry) -> Option<Detail> {
    serde_json::from_value(e.value.detail.clone()).ok()
}

fn kg(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{x:.4}"))
}

/// The report (Markdown): the decision vector and J's parts at the first
/// guess and the optimum beside the thesis's, the verification, the
/// convergence.
pub fn report(r: &Reported) -> String {
    let run = r.run;
    let b = &run.bounds;
    let mut t = String::new();
    let _ = writeln!(t, "# The integrated approach: {}\n", run.scenario.name);
    let _ = writeln!(
        t,
        "Objective J = m_D + E[m_S] (the design's and the nominal impulses' propellant, and the mean cold gas of the TCMs' corrections), \
         Monte Carlo on common random numbers: {} samples of seed {} at every point. Box: departure ± {} h, time of flight ± {} d, \
         first TCM {}–{} d after departure. {}, at most {} evaluations; {} made in {:.0} s on {} threads. Stopped: {}.\n",
        run.eval.samples,
        run.eval.seed,
        b.departure_h,
        b.time_of_flight_window_d,
        b.first_tcm_days[0],
        b.first_tcm_days[1],
        r.done.settings.method,
        r.done.settings.max_evaluations,
        r.done.outcome.entries.len(),
        r.done.wall_s,
        r.done.threads,
        r.done.outcome.status
    );
    let (Some(first), Some(best)) = (r.done.outcome.entries.first().and_then(detail), detail(&r.done.outcome.best)) else {
        return t;
    };
    let [tf, to] = THESIS;
    let _ = writeln!(t, "## The optimisation's samples\n\n| | first guess | optimised | thesis, first guess | thesis, optimised |\n|---|---:|---:|---:|---:|");
    let _ = writeln!(t, "| departure, TDB | {} | {} | 2023-11-09 | — |", first.departure_tdb, best.departure_tdb);
    let _ = writeln!(t, "| time of flight, d | {:.3} | {:.3} | {} | {} |", first.time_of_flight_d, best.time_of_flight_d, tf.1, to.1);
    let _ = writeln!(
        t,
        "| first TCM, days after departure (TCMs) | {:.2} ({}) | {:.2} ({}) | — | — |",
        first.first_tcm_d, first.tcms, best.first_tcm_d, best.tcms
    );
    let _ = writeln!(
        t,
        "| deterministic propellant, kg | {} | {} | {} | {} |",
        kg(first.deterministic_kg),
        kg(best.deterministic_kg),
        tf.2,
        to.2
    );
    let _ = writeln!(
        t,
        "| stochastic propellant (mean), kg | {} | {} | {} | {} |",
        kg(first.stochastic_kg),
        kg(best.stochastic_kg),
        tf.3,
        to.3
    );
    let _ = writeln!(t, "| **J = total**, kg | **{}** | **{}** | {} | {} |", kg(first.total_kg), kg(best.total_kg), tf.4, to.4);
    let _ =
        writeln!(t, "| stochastic propellant (median), kg | {} | {} | | |", kg(first.stochastic_median_kg), kg(best.stochastic_median_kg));
    let _ = writeln!(
        t,
        "| samples lost (filter diverged) / failed | {} / {} | {} / {} | | |",
        first.lost, first.failed, best.lost, best.failed
    );
    if let Some(v) = r.verified {
        let _ = writeln!(t, "\n## Verification: {} fresh samples on each\n\n| | first guess | optimised |\n|---|---:|---:|", v.samples);
        let (a, c) = (&v.first_guess.propellant, &v.optimised.propellant);
        let _ = writeln!(t, "| deterministic, kg | {:.4} | {:.4} |", a.deterministic_kg, c.deterministic_kg);
        let ci =
            |p: &PropellantSummary| format!("{:.4} [{:.4}, {:.4}]", p.stochastic_kg.mean, p.stochastic_mean_ci[0], p.stochastic_mean_ci[1]);
        let _ = writeln!(t, "| stochastic mean, kg [95 % CI] | {} | {} |", ci(a), ci(c));
        let _ = writeln!(t, "| stochastic p95, kg | {:.4} | {:.4} |", a.stochastic_kg.p95, c.stochastic_kg.p95);
        let tot = |p: &PropellantSummary| format!("{:.4} [{:.4}, {:.4}]", p.total_kg, p.total_ci[0], p.total_ci[1]);
        let _ = writeln!(t, "| total, kg [95 % CI] | {} | {} |", tot(a), tot(c));
        let _ = writeln!(
            t,
            "\nPaired over the fresh samples: the stochastic propellant falls by {:.4} kg [{:.4}, {:.4}], the total by {:.4} kg [{:.4}, {:.4}] (bootstrap 95 %).",
            v.stochastic_reduction_kg,
            v.stochastic_reduction_ci[0],
            v.stochastic_reduction_ci[1],
            v.total_reduction_kg,
            v.total_reduction_ci[0],
            v.total_reduction_ci[1]
        );
    }
    t.push_str(&convergence(&r.done.outcome.entries, "kg"));
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> LowThrustBox {
        LowThrustBox {
            departure: Epoch(7.5e8),
            time_of_flight_d: 796.0,
            departure_h: 48.0,
            time_of_flight_window_d: 3.0,
            first_tcm_days: [10.0, 40.0],
        }
    }

    #[test]
    fn the_centre_is_the_design_exactly_and_the_corners_the_windows() {
        let b = unit_box();
        let p = b.decode(&[0.5, 0.5, 0.5]);
        assert_eq!((p.departure, p.time_of_flight_d, p.first_tcm_d), (Epoch(7.5e8), 796.0, 25.0));
        let p = b.decode(&[0.0, 1.0, 1.0]);
        assert_eq!((p.departure, p.time_of_flight_d, p.first_tcm_d), (Epoch(7.5e8 - 48.0 * 3600.0), 799.0, 40.0));
        assert_eq!(b.start(15.0), vec![0.5, 0.5, 1.0 / 6.0]);
        assert_eq!(b.start(99.0)[2], 1.0);
    }
}
