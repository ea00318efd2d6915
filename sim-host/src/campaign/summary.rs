//! A campaign's summary: per law the statistics of the stochastic Δv
//! (total and per TCM) and of every flyby quantity's error, and the
//! paired comparison of the laws on their common samples. Written as
//! `summary.json`; computed from the stored records only, so a merged
//! sharded campaign and an unsharded one give the same bytes.

use crate::campaign::stats::{kqe, paired_bootstrap_ci, sorted, Cost, Spread};
use crate::campaign::store::Record;
use crate::campaign::Manifest;
use crate::ground::guidance::TgSolve;
use crate::tour::uplink::Law;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Everything `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The campaign (scenario, timeline, flybys).
    pub campaign: Manifest,
    /// Per law, keyed `"tg"`, `"dg"`.
    #[serde(flatten)]
    pub laws: BTreeMap<String, LawSummary>,
    /// TG against DG on the same samples (when both flew).
    pub paired: Option<Paired>,
}

/// One law's statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LawSummary {
    /// Samples flown to the end.
    pub samples: usize,
    /// Samples that failed (flyby lost, flight software refusal).
    pub failed: usize,
    /// Up to five failure reasons, `"sample i: why"`.
    pub failures: Vec<String>,
    /// Σ‖Δv_k‖ per sample, m/s.
    pub dv_total_mps: Cost,
    /// ‖Δv_k‖ per TCM, m/s, in timeline order.
    pub dv_per_tcm_mps: Vec<Cost>,
    /// Error of every flyby quantity from the nominal, keyed
    /// `"<event>.<quantity>"` (`altitude_km`, `latitude_deg`, `epoch_s`).
    pub targets: BTreeMap<String, Spread>,
    /// Position error at the phase end, km.
    pub final_position_error_km: Spread,
    /// Velocity error at the phase end, m/s.
    pub final_velocity_error_mps: Spread,
    /// Navigation knowledge at each arc end, in timeline order.
    pub knowledge: Vec<ArcKnowledge>,
    /// Measurements per sample (zeros with the surrogate).
    pub tracking: TrackingSummary,
    /// With the filter: the knowledge after each slot of the tracking
    /// schedule (`campaign.history` gives the epochs).
    pub knowledge_history: Vec<HistoryPoint>,
    /// What the law was linearised about, and how the ground's passes went.
    pub guidance: GuidanceSummary,
    /// The Earth–Moon kind: the arrival on the quasi-halo (absent for the
    /// tour).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arrival: Option<ArrivalSummary>,
    /// The low-thrust kind: the propellant (absent for the other kinds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub propellant: Option<PropellantSummary>,
}

/// The low-thrust kind's propellant over the samples: the deterministic
/// (the design's and the nominal impulses') and the stochastic (the cold
/// gas of the TCMs' corrections), as the thesis counts them
/// (docs/scenarios/margo.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PropellantSummary {
    /// The deterministic propellant, kg.
    pub deterministic_kg: f64,
    /// The stochastic propellant per sample, kg (mean, σ, percentiles
    /// with bootstrap intervals, kernel quantiles).
    pub stochastic_kg: Cost,
    /// Bootstrap 95 % interval of its mean, kg.
    pub stochastic_mean_ci: [f64; 2],
    /// Bootstrap 95 % intervals of its kernel quantile estimates at 95 %
    /// and 99 %, kg.
    pub stochastic_kqe_ci: [[f64; 2]; 2],
    /// The stochastic mean over the deterministic.
    pub stochastic_fraction: f64,
    /// Deterministic plus the stochastic mean, kg.
    pub total_kg: f64,
    /// Its bootstrap 95 % interval, kg.
    pub total_ci: [f64; 2],
    /// The mass at arrival, kg.
    pub final_mass_kg: Spread,
}

/// The propellant over the flown samples `ok` of the campaign `m`.
fn propellant_summary(m: &Manifest, row: &crate::campaign::PropellantRow, ok: &[&&Record]) -> PropellantSummary {
    let s = &m.scenario;
    let kg: Vec<f64> = ok.iter().map(|r| r.propellant.map_or(f64::NAN, |p| p.stochastic_kg)).collect();
    let fin: Vec<f64> = ok.iter().map(|r| r.propellant.map_or(f64::NAN, |p| p.final_mass_kg)).collect();
    let pick = |idx: &[usize]| idx.iter().map(|&i| kg[i]).collect::<Vec<_>>();
    let mean_ci = paired_bootstrap_ci(kg.len(), s.bootstrap, s.seed, |idx| crate::campaign::stats::mean(&pick(idx)));
    let kqe_ci = [0.95, 0.99].map(|p| paired_bootstrap_ci(kg.len(), s.bootstrap, s.seed, |idx| kqe(&sorted(&pick(idx)), p)));
    let cost = Cost::of(&kg, s.bootstrap, s.seed);
    PropellantSummary {
        deterministic_kg: row.deterministic_kg,
        stochastic_fraction: cost.mean / row.deterministic_kg,
        total_kg: row.deterministic_kg + cost.mean,
        total_ci: mean_ci.map(|c| row.deterministic_kg + c),
        stochastic_kg: cost,
        stochastic_mean_ci: mean_ci,
        stochastic_kqe_ci: kqe_ci,
        final_mass_kg: Spread::of(&fin),
    }
}

/// The arrival on the quasi-halo over the samples, and the transfer's cost
/// as the thesis's Problem 1 counts it (docs/scenarios/lumio.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArrivalSummary {
    /// `‖HIM‖` per sample, m/s.
    pub him_mps: Cost,
    /// The distance to the quasi-halo at the arrival, km.
    pub distance_km: Cost,
    /// The arrival's epoch less the nominal's, s.
    pub epoch_s: Spread,
    /// The allowed distance, km.
    pub within_km: f64,
    /// `P(distance ≤ within_km)` over every sample, a failed one counted
    /// outside.
    pub p_within: f64,
    /// Its 95 % Wilson score interval.
    pub p_within_ci: [f64; 2],
    /// `Δv_D`: the nominal's SMIM and HIM, m/s.
    pub dv_deterministic_mps: f64,
    /// `Δv_D+S = Δv_D + Σ_j Q(0.99, ‖Δv_j‖)`, the TCMs' 99 % quantiles by
    /// the kernel estimator, m/s.
    pub dv_deterministic_stochastic_mps: f64,
    /// Its bootstrap 95 % interval (the samples resampled jointly), m/s.
    pub dv_deterministic_stochastic_ci: [f64; 2],
}

/// The 95 % Wilson score interval of a proportion `k / n`:
/// `(p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n)`, `z = 1.96`
/// (Wilson 1927); `[0, 1]` with no sample.
pub fn wilson_interval(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (z, n) = (1.959_963_984_540_054_f64, n as f64);
    let p = k as f64 / n;
    let centre = p + z * z / (2.0 * n);
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    let d = 1.0 + z * z / n;
    [((centre - half) / d).max(0.0), ((centre + half) / d).min(1.0)]
}

/// The arrival over the flown samples `ok` of `rows` (every sample), with
/// each TCM's magnitudes `tcms[k]` (in `ok`'s order) and their costs.
fn arrival_summary(
    m: &Manifest,
    a: &crate::campaign::ArrivalRow,
    rows: &[&Record],
    ok: &[&&Record],
    tcms: &[Vec<f64>],
    per_tcm: &[Cost],
) -> ArrivalSummary {
    let s = &m.scenario;
    let distance: Vec<f64> = ok.iter().map(|r| r.final_position_error_km).collect();
    let him: Vec<f64> = ok.iter().map(|r| r.final_velocity_error_mps).collect();
    let epoch: Vec<f64> = ok.iter().map(|r| r.arrival.map_or(f64::NAN, |x| x.epoch_s)).collect();
    let within = distance.iter().filter(|&&d| d <= a.within_km).count();
    let dv_d = a.smim_mps + a.him_mps + a.impulses_mps.iter().sum::<f64>();
    let q99 =
        |idx: &[usize]| -> f64 { tcms.iter().map(|v| kqe(&sorted(&idx.iter().map(|&i| v[i]).collect::<Vec<_>>()), 0.99)).sum::<f64>() };
    ArrivalSummary {
        him_mps: Cost::of(&him, s.bootstrap, s.seed),
        distance_km: Cost::of(&distance, s.bootstrap, s.seed),
        epoch_s: Spread::of(&epoch),
        within_km: a.within_km,
        p_within: within as f64 / rows.len().max(1) as f64,
        p_within_ci: wilson_interval(within, rows.len()),
        dv_deterministic_mps: dv_d,
        dv_deterministic_stochastic_mps: dv_d + per_tcm.iter().map(|c| c.kqe_p99).sum::<f64>(),
        dv_deterministic_stochastic_ci: paired_bootstrap_ci(ok.len(), s.bootstrap, s.seed, q99).map(|q| dv_d + q),
    }
}

/// The guidance linearisation of one law over the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GuidanceSummary {
    /// `"nominal"` or `"recentred"`.
    pub linearisation: String,
    /// Ground passes per TCM (re-centred).
    pub passes: u32,
    /// How the re-centred law was solved: `"passes"` (DG, and TG by
    /// single shooting) or `"multiple shooting"` (TG; its misses are per
    /// iteration, over every continuation stage, and its stalled TCMs flew
    /// the last converged stage); empty about the nominal.
    #[serde(default)]
    pub solve: String,
    /// TCMs flown about a ground update's reference.
    pub recentred_tcms: usize,
    /// TCMs where no update could be built (the nominal rows were flown).
    pub fallbacks: usize,
    /// TCMs re-centred with the rows of a flyby the reference did not
    /// reach kept about the nominal.
    pub partly_recentred_tcms: usize,
    /// TCMs whose iteration diverged after some progress: the best update
    /// before the diverging pass was flown.
    pub stalled_tcms: usize,
    /// Fall-backs per TCM, in timeline order.
    pub fallbacks_per_tcm: Vec<usize>,
    /// Up to five samples' guidance notes (fall-backs, stalled and
    /// partly re-centred TCMs), `"sample i, TCM k: why"`.
    pub notes: Vec<String>,
    /// Per pass, over every re-centred TCM of every sample: the median
    /// and the largest of the reference's largest miss (TG: in row
    /// tolerances; DG: km).
    pub misses_median: Vec<f64>,
    /// See `misses_median`.
    pub misses_max: Vec<f64>,
}

impl GuidanceSummary {
    /// [`GuidanceSummary::solve`] of TG by multiple shooting.
    pub const MULTIPLE_SHOOTING: &'static str = "multiple shooting";
    /// [`GuidanceSummary::solve`] of the passes (DG, TG by single shooting).
    pub const PASSES: &'static str = "passes";
}

impl GuidanceSummary {
    /// The median misses after each pass, `"a → b → …"`.
    pub fn misses_text(&self) -> String {
        self.misses_median.iter().map(|m| format!("{m:.2e}")).collect::<Vec<_>>().join(" → ")
    }
}

fn guidance_summary(m: &Manifest, law: Law, ok: &[&&Record]) -> GuidanceSummary {
    use crate::campaign::store::GuidanceColumns as G;
    let g = &m.scenario.guidance;
    let count = |mode: u32| ok.iter().map(|r| r.guidance.mode.iter().filter(|&&x| x == mode).count()).sum::<usize>();
    let fallbacks_per_tcm = (0..m.tcms).map(|k| ok.iter().filter(|r| r.guidance.mode.get(k) == Some(&G::FELL_BACK)).count()).collect();
    let notes =
        ok.iter().filter(|r| !r.guidance.notes.is_empty()).take(5).map(|r| format!("sample {}, {}", r.sample, r.guidance.notes)).collect();
    let depth = ok.iter().flat_map(|r| r.guidance.misses.iter().map(Vec::len)).max().unwrap_or(0);
    let at = |p: usize| -> Vec<f64> { ok.iter().flat_map(|r| r.guidance.misses.iter().filter_map(move |v| v.get(p).copied())).collect() };
    GuidanceSummary {
        linearisation: g.of(law).name().into(),
        passes: g.passes_for(law).unwrap_or(0),
        solve: match (g.passes_for(law), law, g.tg_solve) {
            (None, _, _) => String::new(),
            (Some(_), Law::Tg, TgSolve::Multiple) => GuidanceSummary::MULTIPLE_SHOOTING.into(),
            (Some(_), _, _) => GuidanceSummary::PASSES.into(),
        },
        recentred_tcms: count(G::RECENTRED),
        fallbacks: count(G::FELL_BACK),
        partly_recentred_tcms: count(G::PARTLY),
        stalled_tcms: count(G::STALLED),
        fallbacks_per_tcm,
        notes,
        misses_median: (0..depth).map(|p| crate::campaign::stats::percentile(&crate::campaign::stats::sorted(&at(p)), 0.5)).collect(),
        misses_max: (0..depth).map(|p| at(p).into_iter().fold(0.0, f64::max)).collect(),
    }
}

/// The knowledge at one epoch of the history over the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryPoint {
    /// Samples with an estimate there.
    pub samples: usize,
    /// Mean NEES.
    pub nees_mean: f64,
    /// RMS position error, radial / along / cross-track, km.
    pub err_rms_km: [f64; 3],
    /// RMS of the position 1σ, km.
    pub sigma_km: [f64; 3],
    /// RMS velocity error, m/s.
    pub err_rms_mps: [f64; 3],
    /// RMS of the velocity 1σ, m/s.
    pub sigma_mps: [f64; 3],
}

/// `√(mean x²)` of the finite values of `v`.
fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.filter(|x| x.is_finite()).fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n as f64).sqrt()
}

fn history_point(ok: &[&&Record], i: usize) -> HistoryPoint {
    let at: Vec<&[f32; crate::campaign::store::HISTORY]> =
        ok.iter().filter_map(|r| r.history.get(i)).filter(|h| h[0].is_finite()).collect();
    let q = |j: usize| rms(at.iter().map(|h| f64::from(h[j])));
    let nees: Vec<f64> = at.iter().map(|h| f64::from(h[0])).collect();
    HistoryPoint {
        samples: at.len(),
        nees_mean: crate::campaign::stats::mean(&nees),
        err_rms_km: [q(1), q(2), q(3)],
        sigma_km: [q(4), q(5), q(6)],
        err_rms_mps: [q(7), q(8), q(9)],
        sigma_mps: [q(10), q(11), q(12)],
    }
}

/// Knowledge at one arc end over the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArcKnowledge {
    /// Mean NEES over the samples (6 for a consistent filter).
    pub nees_mean: f64,
    /// The 95 % interval of the mean NEES of a consistent filter, χ²(6N)/N.
    pub nees_bounds: [f64; 2],
    /// RMS position error, radial / along / cross-track, km.
    pub err_rms_km: [f64; 3],
    /// Mean position 1σ of the estimate, radial / along / cross-track, km.
    pub sigma_km: [f64; 3],
    /// RMS velocity error, m/s.
    pub err_rms_mps: [f64; 3],
    /// Mean velocity 1σ, m/s.
    pub sigma_mps: [f64; 3],
    /// Mean position 1σ on the Earth line-of-sight / along / cross axes, km.
    pub los_sigma_km: [f64; 3],
    /// The same for velocity, m/s.
    pub los_sigma_mps: [f64; 3],
}

/// Measurement counts over the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingSummary {
    /// Mean measurements used per sample.
    pub used_mean: f64,
    /// Mean measurements rejected by the gate per sample.
    pub rejected_mean: f64,
    /// Outliers planted, all samples.
    pub outliers_planted: u64,
    /// Planted outliers the gate rejected, all samples.
    pub outliers_rejected: u64,
    /// Measurements rejected that were not planted outliers, all samples.
    pub false_rejections: u64,
}

fn arc_knowledge(ok: &[&&Record], k: usize) -> ArcKnowledge {
    let col = |q: usize| -> Vec<f64> { ok.iter().map(|r| r.knowledge.get(k).map_or(f64::NAN, |v| v[q])).collect() };
    let rms = |q: usize| rms(col(q).into_iter());
    let mean = |q: usize| crate::campaign::stats::mean(&col(q));
    let (lo, hi) = crate::navigation::knowledge::nees_bounds(6.0, ok.len().max(1));
    ArcKnowledge {
        nees_mean: mean(0),
        nees_bounds: [lo, hi],
        err_rms_km: [rms(1), rms(2), rms(3)],
        sigma_km: [mean(4), mean(5), mean(6)],
        err_rms_mps: [rms(7), rms(8), rms(9)],
        sigma_mps: [mean(10), mean(11), mean(12)],
        los_sigma_km: [mean(13), mean(14), mean(15)],
        los_sigma_mps: [mean(16), mean(17), mean(18)],
    }
}

fn tracking_summary(ok: &[&&Record]) -> TrackingSummary {
    let sum = |q: usize| ok.iter().map(|r| u64::from(r.tracking[q])).sum::<u64>();
    let n = ok.len().max(1) as f64;
    TrackingSummary {
        used_mean: sum(0) as f64 / n,
        rejected_mean: sum(1) as f64 / n,
        outliers_planted: sum(2),
        outliers_rejected: sum(3),
        false_rejections: sum(1) - sum(3),
    }
}

/// The paired comparison on samples both laws flew.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    /// Samples in the comparison.
    pub samples: usize,
    /// Mean of Δv_TG − Δv_DG, m/s.
    pub dv_difference_mean_mps: f64,
    /// Its standard deviation, m/s.
    pub dv_difference_std_mps: f64,
    /// Fraction of samples where TG spent less.
    pub tg_cheaper_fraction: f64,
}

/// Flyby quantities, in record order, as named in the keys.
pub const QUANTITIES: [&str; 3] = ["epoch_s", "altitude_km", "latitude_deg"];

fn law_summary(m: &Manifest, law: Law, rows: &[&Record]) -> LawSummary {
    let ok: Vec<&&Record> = rows.iter().filter(|r| r.error.is_empty()).collect();
    let failures = rows.iter().filter(|r| !r.error.is_empty()).take(5).map(|r| format!("sample {}: {}", r.sample, r.error)).collect();
    let s = &m.scenario;
    let total: Vec<f64> = ok.iter().map(|r| r.total_dv_mps).collect();
    let norm = |d: &[f64; 3]| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let tcms: Vec<Vec<f64>> = (0..m.tcms).map(|k| ok.iter().map(|r| r.tcm_dv_mps.get(k).map_or(f64::NAN, norm)).collect()).collect();
    let per_tcm: Vec<Cost> = tcms.iter().map(|v| Cost::of(v, s.bootstrap, s.seed)).collect();
    let mut targets = BTreeMap::new();
    for (e, f) in m.flybys.iter().enumerate() {
        for (q, name) in QUANTITIES.iter().enumerate() {
            let v: Vec<f64> = ok.iter().map(|r| r.flybys.get(e).map_or(f64::NAN, |x| x[q])).collect();
            targets.insert(format!("{}.{name}", f.label), Spread::of(&v));
        }
    }
    let fin: Vec<f64> = ok.iter().map(|r| r.final_position_error_km).collect();
    let fin_v: Vec<f64> = ok.iter().map(|r| r.final_velocity_error_mps).collect();
    let arrival = m.arrival.as_ref().map(|a| arrival_summary(m, a, rows, &ok, &tcms, &per_tcm));
    let propellant = m.propellant.as_ref().map(|p| propellant_summary(m, p, &ok));
    LawSummary {
        samples: ok.len(),
        failed: rows.len() - ok.len(),
        failures,
        dv_total_mps: Cost::of(&total, s.bootstrap, s.seed),
        dv_per_tcm_mps: per_tcm,
        targets,
        final_position_error_km: Spread::of(&fin),
        final_velocity_error_mps: Spread::of(&fin_v),
        knowledge: (0..m.tcms).map(|k| arc_knowledge(&ok, k)).collect(),
        tracking: tracking_summary(&ok),
        knowledge_history: (0..m.history.len()).map(|i| history_point(&ok, i)).collect(),
        guidance: guidance_summary(m, law, &ok),
        arrival,
        propellant,
    }
}

impl Summary {
    /// The summary of `records` (any order) of the campaign `m`.
    pub fn of(m: &Manifest, records: &[Record]) -> Summary {
        let mut laws = BTreeMap::new();
        for &law in &m.scenario.laws {
            let rows: Vec<&Record> = records.iter().filter(|r| r.law == law).collect();
            laws.insert(law.name().to_string(), law_summary(m, law, &rows));
        }
        let cost = |law: Law| -> BTreeMap<u64, f64> {
            records.iter().filter(|r| r.law == law && r.error.is_empty()).map(|r| (r.sample, r.total_dv_mps)).collect()
        };
        let (tg, dg) = (cost(Law::Tg), cost(Law::Dg));
        let d: Vec<f64> = tg.iter().filter_map(|(i, t)| dg.get(i).map(|g| t - g)).collect();
        let paired = (!d.is_empty()).then(|| Paired {
            samples: d.len(),
            dv_difference_mean_mps: crate::campaign::stats::mean(&d),
            dv_difference_std_mps: crate::campaign::stats::std(&d),
            tg_cheaper_fraction: d.iter().filter(|&&x| x < 0.0).count() as f64 / d.len() as f64,
        });
        Summary { campaign: m.clone(), laws, paired }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}
