//! The schedule optimisation of a scenario (docs/METHODS.md §8): the decision
//! vector of [`Schedule`] (TCM epochs, designed maneuvers' epochs), each
//! point evaluated as a campaign of the scenario with those epochs
//! written out (`timeline.tcm_epochs`, `timeline.maneuver_epochs`), so that
//! the nominal is designed again for each maneuver epoch (its Δv the one
//! that keeps the flyby targets) and the timeline rules are checked as for
//! any campaign.
//!
//! **The estimator** is Monte Carlo on common random numbers: the same
//! `optimise.samples` draws (the scenario's seed, samples `0..n`) at every
//! point, so J is a deterministic function of the point, smooth wherever
//! each sample's flight is. PCE-CUT is not used: with OD errors each
//! cut-off adds 6 inputs (d = 39 on the Europa phase), beyond any CUT
//! rule, and a norm's cone at Δv = 0 is not a polynomial.

use crate::campaign::scenario::Scenario;
use crate::campaign::stats::{paired_bootstrap_ci, percentile, sorted};
use crate::campaign::store::{GuidanceColumns, Record};
use crate::campaign::{in_process, Campaign, CampaignError, FlownNominal};
use crate::optimise::driver::{convergence, Entry, Evaluation, Finished, Problem, Settings};
use crate::optimise::objective::{norm, tcm_quantile_mps, Cost};
use crate::optimise::schedule::{Schedule, ScheduleError};
use crate::physics::time::{iso_tdb, parse_epoch};
use crate::tour::uplink::{check_timeline, Law};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};

/// The level of the tour's TCM quantiles in J.
pub const TOUR_LEVEL: f64 = 0.95;

/// Why an optimisation cannot start.
#[derive(Debug, thiserror::Error)]
pub enum OptimiseError {
    /// The scenario's campaign.
    #[error("{0}")]
    Campaign(Box<CampaignError>),
    /// The decision vector.
    #[error("schedule: {0}")]
    Schedule(#[from] ScheduleError),
    /// The law is not in the scenario.
    #[error("law {0}: the scenario flies {1}")]
    Law(String, String),
}

impl From<CampaignError> for OptimiseError {
    fn from(e: CampaignError) -> Self {
        OptimiseError::Campaign(Box::new(e))
    }
}

/// An optimisation ready to run: the scenario, the law optimised, the
/// evaluation scenario and the decision vector's layout and start.
pub struct Run {
    /// The scenario as given (its laws, samples and seed are the
    /// optimised scenario's).
    pub scenario: Scenario,
    /// The law whose cost is optimised.
    pub law: Law,
    /// The scenario of an evaluation: that law alone, `optimise.samples`.
    pub eval: Scenario,
    /// The decision vector.
    pub schedule: Schedule,
    /// The start: the scenario's own schedule.
    pub start: Vec<f64>,
    /// The largest objective seen, given to a point with no design.
    worst: AtomicU64,
}

/// What an evaluation tells of its point (an entry's `detail`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detail {
    /// TCM epochs, ISO TDB.
    pub tcm_epochs: Vec<String>,
    /// Maneuver epochs, ISO TDB.
    pub maneuver_epochs: BTreeMap<String, String>,
    /// The cost (absent when the point has no design).
    pub cost: Option<Cost>,
    /// TCMs that fell back to the nominal rows, over all samples.
    pub fallbacks: usize,
    /// Why the point could not be flown.
    pub refused: Option<String>,
}

impl Run {
    /// Check `scenario` (its timeline against the rules, the windows of
    /// every TCM and maneuver) and lay out the decision vector, before
    /// any flight.
    pub fn prepare(scenario: Scenario, law: Law) -> Result<Run, OptimiseError> {
        if !scenario.laws.contains(&law) {
            let flies = scenario.laws.iter().map(|l| l.name()).collect::<Vec<_>>().join(", ");
            return Err(OptimiseError::Law(law.name().into(), flies));
        }
        let eval =
            Scenario { laws: vec![law], samples: scenario.optimise.samples, part_size: scenario.optimise.samples, ..scenario.clone() };
        let flown = Campaign::flown_nominal(&eval)?;
        let n = flown.nominal();
        eval.validate(n).map_err(CampaignError::from)?;
        let settings = eval.uplink().map_err(CampaignError::from)?;
        let start =
            check_timeline(n, &settings).map_err(|e| CampaignError::Scenario(crate::campaign::scenario::ScenarioError::Timeline(e)))?;
        let schedule = Schedule::new(n, &settings, &start, &scenario.optimise)?;
        let u = schedule.point(n, &start.iter().map(|o| o.tcm).collect::<Vec<_>>())?;
        Ok(Run { scenario, law, eval, schedule, start: u, worst: AtomicU64::new(0) })
    }

    /// What makes two runs the same run: the evaluation scenario, the law,
    /// the driver's settings.
    pub fn identity(&self, settings: &Settings) -> serde_json::Value {
        serde_json::json!({ "scenario": self.eval, "law": self.law, "driver": settings })
    }

    /// `s` with the epochs of `u`: its maneuvers moved, and the nominal
    /// they make.
    fn moved(&self, s: &Scenario, u: &[f64]) -> Result<(Scenario, FlownNominal), CampaignError> {
        let mut s = s.clone();
        s.timeline.maneuver_epochs = self.schedule.maneuver_epochs(u).into_iter().map(|(l, t)| (l, iso_tdb(t))).collect();
        let flown = Campaign::flown_nominal(&s)?;
        Ok((s, flown))
    }

    /// The campaign of scenario `s` at `u`, with the TCM epochs of the
    /// point on the nominal the point makes.
    pub fn campaign_at(&self, s: &Scenario, u: &[f64]) -> Result<Campaign, String> {
        let (mut s, flown) = self.moved(s, u).map_err(|e| e.to_string())?;
        let tcms = self.schedule.tcm_epochs(flown.nominal(), u).map_err(|e| e.to_string())?;
        s.timeline.tcm_epochs = tcms.into_iter().map(iso_tdb).collect();
        Campaign::on(s, flown).map_err(|e| e.to_string())
    }

    /// The scenario as given with the epochs of `e`, spelled out.
    pub fn scenario_of(&self, e: &Entry) -> Result<Scenario, serde_json::Error> {
        let d: Detail = serde_json::from_value(e.value.detail.clone())?;
        let mut s = self.scenario.clone();
        s.timeline.tcm_epochs = d.tcm_epochs;
        s.timeline.maneuver_epochs = d.maneuver_epochs;
        Ok(s)
    }

    /// The evaluation at `u` on seed `seed`.
    pub fn evaluate_with_seed(&self, u: &[f64], seed: u64) -> Result<Evaluation, String> {
        let s = Scenario { seed, ..self.eval.clone() };
        let refused = |why: String, tcm_epochs: Vec<String>, maneuver_epochs: BTreeMap<String, String>| {
            let d = Detail { tcm_epochs, maneuver_epochs, cost: None, fallbacks: 0, refused: Some(why) };
            // Worse than any flown point: F̂ = 0 gives −p/(1 − p).
            let p = self.scenario.optimise.final_probability;
            let constraint = -p / (1.0 - p) - 1.0;
            Ok(Evaluation {
                objective: f64::from_bits(self.worst.load(Ordering::Relaxed)),
                constraint,
                detail: serde_json::to_value(d).unwrap_or_default(),
            })
        };
        let maneuvers: BTreeMap<String, String> = self.schedule.maneuver_epochs(u).into_iter().map(|(l, t)| (l, iso_tdb(t))).collect();
        let campaign = match self.campaign_at(&s, u) {
            Ok(c) => c,
            Err(why) => return refused(why, Vec::new(), maneuvers),
        };
        let tcm_epochs: Vec<String> = campaign.manifest.timeline.iter().map(|t| t.tcm_tdb.clone()).collect();
        let records = campaign.fly_all(&in_process, &|_| {}).map_err(|e| e.to_string())?;
        let o = &self.scenario.optimise;
        let cost = Cost::of(&records, &campaign.deterministic_dv_mps(), TOUR_LEVEL, o.final_position_km);
        let fallbacks = records.iter().flat_map(|r| r.guidance.mode.iter()).filter(|&&m| m == GuidanceColumns::FELL_BACK).count();
        let worst = f64::from_bits(self.worst.load(Ordering::Relaxed)).max(cost.j_mps);
        self.worst.store(worst.to_bits(), Ordering::Relaxed);
        let value = Evaluation {
            objective: cost.j_mps,
            constraint: (cost.final_within - o.final_probability) / (1.0 - o.final_probability),
            detail: serde_json::Value::Null,
        };
        let d = Detail {
            tcm_epochs,
            maneuver_epochs: campaign.manifest.scenario.timeline.maneuver_epochs.clone(),
            cost: Some(cost),
            fallbacks,
            refused: None,
        };
        Ok(Evaluation { detail: serde_json::to_value(d).unwrap_or_default(), ..value })
    }
}

impl Problem for Run {
    fn evaluate(&self, u: &[f64]) -> Result<Evaluation, String> {
        self.evaluate_with_seed(u, self.eval.seed)
    }
}

/// J at one point over several seeds: the estimator's noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Noise {
    /// The seeds.
    pub seeds: Vec<u64>,
    /// J at each, m/s.
    pub j_mps: Vec<f64>,
    /// Their mean and standard deviation, m/s.
    pub mean_mps: f64,
    /// See `mean_mps`.
    pub std_mps: f64,
}

impl Noise {
    /// Of the values `j` on `seeds`.
    pub fn of(seeds: Vec<u64>, j_mps: Vec<f64>) -> Noise {
        Noise { mean_mps: crate::campaign::stats::mean(&j_mps), std_mps: crate::campaign::stats::std(&j_mps), seeds, j_mps }
    }
}

/// One law's fresh-sample figures for one schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flown {
    /// The designed maneuvers, m/s.
    pub maneuvers_mps: f64,
    /// J on the fresh samples (maneuvers + Σ per-TCM KQE p95), m/s.
    pub j_mps: f64,
    /// p95 of Σ_k ‖Δv_k‖ per sample, m/s.
    pub p95_stochastic_mps: f64,
    /// Per TCM p95, m/s.
    pub tcm_p95_mps: Vec<f64>,
    /// F̂_d(R).
    pub final_within: f64,
    /// Median final position error, km.
    pub final_median_km: f64,
    /// Targeted flyby quantities: (name, σ) of their errors.
    pub target_std: Vec<(String, f64)>,
    /// Failed samples.
    pub failed: usize,
}

/// The verification of one law on fresh samples: the rules' schedule and
/// the optimised one on the same draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verified {
    /// The law.
    pub law: Law,
    /// Paired samples.
    pub samples: usize,
    /// The rules' schedule.
    pub rules: Flown,
    /// The optimised one.
    pub optimised: Flown,
    /// Reduction of p95 of the total (maneuvers + stochastic), m/s, and its
    /// paired bootstrap 95 % interval.
    pub p95_total_reduction_mps: f64,
    /// See `p95_total_reduction_mps`.
    pub p95_total_reduction_ci: [f64; 2],
    /// Reduction of J, m/s, and its paired bootstrap 95 % interval.
    pub j_reduction_mps: f64,
    /// See `j_reduction_mps`.
    pub j_reduction_ci: [f64; 2],
}

/// J of the records `idx` of `r` (all succeeded), maneuvers `m` m/s.
fn j_of(r: &[&Record], idx: &[usize], m: f64) -> f64 {
    m + tcm_quantile_mps(&idx.iter().filter_map(|&i| r.get(i).copied()).collect::<Vec<_>>(), TOUR_LEVEL).iter().sum::<f64>()
}

fn p95_total(r: &[&Record], idx: &[usize], m: f64) -> f64 {
    m + percentile(&sorted(&idx.iter().map(|&i| r[i].total_dv_mps).collect::<Vec<_>>()), 0.95)
}

/// Verify `law` on the records of two campaigns flown on the same seed:
/// `rules` (maneuvers `rules_mps`) and `optimised` (`optimised_mps`), of
/// campaign `m` (its targets), bound `bound_km`, `resamples` for the
/// intervals.
pub fn verify(
    law: Law,
    m: &crate::campaign::Manifest,
    (rules, rules_mps): (&[Record], f64),
    (optimised, optimised_mps): (&[Record], f64),
    bound_km: f64,
    resamples: usize,
) -> Verified {
    let of = |rs: &[Record]| -> BTreeMap<u64, Record> { rs.iter().filter(|r| r.law == law).map(|r| (r.sample, r.clone())).collect() };
    let (a, b) = (of(rules), of(optimised));
    let paired: Vec<(&Record, &Record)> =
        a.iter().filter_map(|(i, x)| b.get(i).map(|y| (x, y))).filter(|(x, y)| x.error.is_empty() && y.error.is_empty()).collect();
    let (ra, rb): (Vec<&Record>, Vec<&Record>) = paired.into_iter().unzip();
    let all: Vec<usize> = (0..ra.len()).collect();
    let flown = |r: &[&Record], all_r: &BTreeMap<u64, Record>, mps: f64| {
        let cost = Cost::of(all_r.values(), &[mps], TOUR_LEVEL, bound_km);
        let fin = sorted(&r.iter().map(|x| x.final_position_error_km).collect::<Vec<_>>());
        let target_std = m
            .flybys
            .iter()
            .enumerate()
            .flat_map(|(e, f)| {
                let spread = |q: usize| crate::campaign::stats::std(&r.iter().map(|x| x.flybys[e][q]).collect::<Vec<_>>());
                let mut v = Vec::new();
                if f.altitude_targeted {
                    v.push((format!("{}.altitude_km", f.label), spread(1)));
                }
                if f.latitude_targeted {
                    v.push((format!("{}.latitude_deg", f.label), spread(2)));
                }
                v
            })
            .collect();
        Flown {
            maneuvers_mps: mps,
            j_mps: cost.j_mps,
            p95_stochastic_mps: p95_total(r, &all, 0.0),
            tcm_p95_mps: (0..cost.tcm_quantile_mps.len())
                .map(|k| percentile(&sorted(&r.iter().map(|x| norm(&x.tcm_dv_mps[k])).collect::<Vec<_>>()), 0.95))
                .collect(),
            final_within: cost.final_within,
            final_median_km: percentile(&fin, 0.5),
            target_std,
            failed: cost.failed,
        }
    };
    let (fa, fb) = (flown(&ra, &a, rules_mps), flown(&rb, &b, optimised_mps));
    let seed = m.scenario.seed;
    Verified {
        law,
        samples: ra.len(),
        p95_total_reduction_mps: p95_total(&ra, &all, rules_mps) - p95_total(&rb, &all, optimised_mps),
        p95_total_reduction_ci: paired_bootstrap_ci(ra.len(), resamples, seed, |i| {
            p95_total(&ra, i, rules_mps) - p95_total(&rb, i, optimised_mps)
        }),
        j_reduction_mps: j_of(&ra, &all, rules_mps) - j_of(&rb, &all, optimised_mps),
        j_reduction_ci: paired_bootstrap_ci(ra.len(), resamples, seed, |i| j_of(&ra, i, rules_mps) - j_of(&rb, i, optimised_mps)),
        rules: fa,
        optimised: fb,
    }
}

/// Everything the report shows.
pub struct Reported<'a> {
    /// The run.
    pub run: &'a Run,
    /// The run as the driver finished it.
    pub done: Finished<'a>,
    /// The estimator's noise at the start.
    pub noise: Option<&'a Noise>,
    /// The verification campaigns, per law.
    pub verified: &'a [Verified],
}

fn detail(e: &Entry) -> Option<Detail> {
    serde_json::from_value(e.value.detail.clone()).ok()
}

fn shift_days(a: &str, b: &str) -> String {
    match (parse_epoch(a), parse_epoch(b)) {
        (Ok(Epoch(x)), Ok(Epoch(y))) => format!("{:+.3}", (y - x) / 86_400.0),
        _ => "—".into(),
    }
}

/// The report (Markdown): timeline before and after, J and its parts per
/// TCM, the constraint, the convergence history, the noise and the
/// verification.
pub fn report(r: &Reported) -> String {
    let run = r.run;
    let o = &run.scenario.optimise;
    let mut t = String::new();
    let law = run.law.name().to_uppercase();
    let _ = writeln!(t, "# Schedule optimisation: {}, {law}\n", run.scenario.name);
    let _ = writeln!(
        t,
        "Objective J = Σ‖Δv_maneuver‖ + Σ_k Q(0.95, ‖Δv_k‖) (kernel quantile), Monte Carlo on common random numbers: {} samples of seed {} at every point. \
         Constraint: P(final position within {} km) ≥ {} (kernel estimate). {}, at most {} evaluations; {} evaluations made, {} in {:.0} s on {} threads. Stopped: {}.\n",
        run.eval.samples, run.eval.seed, o.final_position_km, o.final_probability, r.done.settings.method, r.done.settings.max_evaluations,
        r.done.outcome.entries.len(), if r.done.outcome.entries.is_empty() { "none" } else { "all logged" }, r.done.wall_s, r.done.threads, r.done.outcome.status
    );
    let (Some(first), Some(best)) = (r.done.outcome.entries.first().and_then(detail), detail(&r.done.outcome.best)) else {
        return t;
    };
    if !r.done.outcome.best.feasible() {
        let _ = writeln!(t, "**No evaluated point meets the constraint**: \"optimised\" below is the least infeasible.\n");
    }
    let _ = writeln!(t, "## Timeline\n\n| | before | start | optimised | shift, days |\n|---|---|---|---|---:|");
    for (k, (a, b)) in first.tcm_epochs.iter().zip(&best.tcm_epochs).enumerate() {
        let before = run.schedule.groups.iter().find(|g| (g.first..g.first + g.count).contains(&k)).map_or("", |g| g.before.as_str());
        let _ = writeln!(t, "| TCM {} | {before} | {a} | {b} | {} |", k + 1, shift_days(a, b));
    }
    for (label, a) in &first.maneuver_epochs {
        let b = best.maneuver_epochs.get(label).cloned().unwrap_or_default();
        let _ = writeln!(t, "| {label} | | {a} | {b} | {} |", shift_days(a, &b));
    }
    if let (Some(c0), Some(c1)) = (&first.cost, &best.cost) {
        let _ = writeln!(t, "\n## J and its parts, m/s (the optimisation's samples)\n\n| | start | optimised |\n|---|---:|---:|");
        for (k, (a, b)) in c0.maneuvers_mps.iter().zip(&c1.maneuvers_mps).enumerate() {
            let label = run.schedule.maneuvers.get(k).map_or("maneuver", |m| m.label.as_str());
            let _ = writeln!(t, "| ‖Δv {label}‖ | {a:.3} | {b:.3} |");
        }
        for (k, (a, b)) in c0.tcm_quantile_mps.iter().zip(&c1.tcm_quantile_mps).enumerate() {
            let _ = writeln!(t, "| Q(0.95) TCM {} | {a:.3} | {b:.3} |", k + 1);
        }
        let _ = writeln!(t, "| **J** | **{:.3}** | **{:.3}** |", c0.j_mps, c1.j_mps);
        let _ = writeln!(t, "| P(final ≤ {} km) | {:.4} | {:.4} |", o.final_position_km, c0.final_within, c1.final_within);
        let _ = writeln!(t, "| failed samples | {} | {} |", c0.failed, c1.failed);
        let _ = writeln!(t, "| TCM fall-backs | {} | {} |", first.fallbacks, best.fallbacks);
    }
    if let Some(n) = r.noise {
        let _ = writeln!(
            t,
            "\n## Estimator noise\n\nJ at the start on {} seeds ({} samples each): {:.3} ± {:.3} m/s (range {:.3} – {:.3}).",
            n.seeds.len(),
            run.eval.samples,
            n.mean_mps,
            n.std_mps,
            n.j_mps.iter().copied().fold(f64::INFINITY, f64::min),
            n.j_mps.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        );
    }
    for v in r.verified {
        let l = v.law.name().to_uppercase();
        let _ =
            writeln!(t, "\n## Verification, {l}: {} fresh samples on each schedule\n\n| | rules | optimised |\n|---|---:|---:|", v.samples);
        let row = |t: &mut String, name: &str, a: f64, b: f64| {
            let _ = writeln!(t, "| {name} | {a:.3} | {b:.3} |");
        };
        row(&mut t, "maneuvers, m/s", v.rules.maneuvers_mps, v.optimised.maneuvers_mps);
        row(&mut t, "J, m/s", v.rules.j_mps, v.optimised.j_mps);
        row(&mut t, "p95 Σ‖Δv_k‖, m/s", v.rules.p95_stochastic_mps, v.optimised.p95_stochastic_mps);
        for (k, (a, b)) in v.rules.tcm_p95_mps.iter().zip(&v.optimised.tcm_p95_mps).enumerate() {
            row(&mut t, &format!("p95 TCM {}, m/s", k + 1), *a, *b);
        }
        for ((name, a), (_, b)) in v.rules.target_std.iter().zip(&v.optimised.target_std) {
            row(&mut t, &format!("σ {name}"), *a, *b);
        }
        row(&mut t, &format!("P(final ≤ {} km)", o.final_position_km), v.rules.final_within, v.optimised.final_within);
        row(&mut t, "median final position error, km", v.rules.final_median_km, v.optimised.final_median_km);
        let _ = writeln!(t, "| failed samples | {} | {} |", v.rules.failed, v.optimised.failed);
        let _ = writeln!(
            t,
            "\nReduction of p95 of the total (maneuvers + stochastic): {:.3} m/s [{:.3}, {:.3}]; of J: {:.3} m/s [{:.3}, {:.3}] (paired bootstrap 95 %).",
            v.p95_total_reduction_mps,
            v.p95_total_reduction_ci[0],
            v.p95_total_reduction_ci[1],
            v.j_reduction_mps,
            v.j_reduction_ci[0],
            v.j_reduction_ci[1]
        );
    }
    t.push_str(&convergence(&r.done.outcome.entries, "m/s"));
    t
}
