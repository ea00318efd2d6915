//! A PCE run on a campaign's scenario (docs/METHODS.md §6): the uncertain
//! inputs are the error models' standard-normal draws whose σ is above
//! zero ([`uncertain_inputs`]: the initial state and EU1 execution, d = 9,
//! with perfect knowledge; 6 more per cut-off with OD errors). PCE-CUT
//! flies the CUT points as the samples of a campaign ([`Campaign::with_points`]:
//! every law, the same executive and links, parts on disk, resumable) and
//! fits by quadrature; PCE-LS flies random samples and fits by least
//! squares. Each law's outputs (each TCM's ‖Δv‖, their sum, every flyby
//! quantity) are expanded, and the surrogate is sampled (seeded) for the
//! statistics of docs/METHODS.md §5. Against a Monte Carlo campaign of the same
//! scenario the run also gives the truth's statistics and the error of
//! Monte Carlo with as many flights, over disjoint blocks of its samples.

use crate::campaign::differences;
use crate::campaign::sample::{uncertain_inputs, Uncertain};
use crate::campaign::scenario::{NavMode, Scenario};
use crate::campaign::stats::{kqe, mean, percentile, sorted, std};
use crate::campaign::store::Record;
use crate::campaign::{Campaign, CampaignError, Manifest};
use crate::rng::Stream;
use crate::uq::cut::{CutError, CutRule};
use crate::uq::hermite::Basis;
use crate::uq::pce::{check_order, least_squares, quadrature, Expansion, PceError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How the expansion is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Method {
    /// Quadrature on the CUT4 points (p ≤ 2).
    #[value(name = "pce-cut4")]
    #[serde(rename = "pce-cut4")]
    Cut4,
    /// Quadrature on the CUT6 points (p ≤ 3).
    #[value(name = "pce-cut6")]
    #[serde(rename = "pce-cut6")]
    Cut6,
    /// Least squares on random samples.
    #[value(name = "pce-ls")]
    #[serde(rename = "pce-ls")]
    LeastSquares,
}

impl Method {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Cut4 => "pce-cut4",
            Method::Cut6 => "pce-cut6",
            Method::LeastSquares => "pce-ls",
        }
    }

    /// The default total order: the highest the rule integrates, 2 for
    /// least squares.
    pub fn default_order(self) -> usize {
        match self {
            Method::Cut6 => 3,
            Method::Cut4 | Method::LeastSquares => 2,
        }
    }
}

/// What a run does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The fit.
    pub method: Method,
    /// Total order p.
    pub order: usize,
    /// With least squares: samples flown (default twice the terms).
    pub samples: Option<u64>,
    /// Draws of the surrogate for its statistics.
    pub draws: usize,
}

/// Why a run cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum UqError {
    /// No CUT rule.
    #[error("{0}")]
    Cut(#[from] CutError),
    /// No expansion.
    #[error("{0}")]
    Pce(#[from] PceError),
    /// The campaign.
    #[error("{0}")]
    Campaign(Box<CampaignError>),
    /// Filter navigation has no fixed set of inputs.
    #[error("uq needs nav = \"surrogate\": with the filter in the loop the errors are the measurement noise, hundreds of inputs")]
    Filter,
    /// Every σ is zero.
    #[error("the scenario has no uncertain input: every σ of [errors] is zero")]
    NoInputs,
    /// A point was not flown to the end.
    #[error("{law} could not fly point {point} ({reason}): an expansion needs every point")]
    FailedPoint {
        /// The law.
        law: String,
        /// The point (sample) index.
        point: u64,
        /// Why.
        reason: String,
    },
    /// The Monte Carlo campaign compared with is of another scenario.
    #[error("the Monte Carlo campaign compared with is of another scenario: {0}")]
    OtherScenario(String),
}

impl From<CampaignError> for UqError {
    fn from(e: CampaignError) -> UqError {
        UqError::Campaign(Box::new(e))
    }
}

/// A run ready to fly: its campaign, inputs, basis and rule.
pub struct Prepared {
    /// The campaign whose samples are the run's flights.
    pub campaign: Campaign,
    /// The uncertain inputs, in order.
    pub inputs: Vec<Uncertain>,
    /// The chaos basis.
    pub basis: Basis,
    /// The CUT rule (none for least squares).
    pub rule: Option<CutRule>,
    /// The settings.
    pub settings: Settings,
}

/// Check everything and build the run's campaign, before any flight.
pub fn prepare(scenario: Scenario, settings: Settings) -> Result<Prepared, UqError> {
    if scenario.nav == NavMode::Filter {
        return Err(UqError::Filter);
    }
    let errors = scenario.errors();
    let campaign = Campaign::new(scenario)?;
    let mut inputs = uncertain_inputs(&errors, campaign.manifest.tcms, campaign.nominal().map_or(0, |n| n.maneuvers.len()));
    if campaign.manifest.arrival.is_some() && (errors.eu1_magnitude > 0.0 || errors.eu1_pointing_deg > 0.0) {
        // The Earth–Moon kind folds the SMIM's execution into the
        // departure's velocity draws (campaign::earth_moon): they are
        // inputs whenever the SMIM is uncertain.
        let velocity = [3, 4, 5].map(Uncertain::Initial);
        inputs.retain(|i| !velocity.contains(i));
        let at = inputs.iter().take_while(|i| matches!(i, Uncertain::Initial(_))).count();
        inputs.splice(at..at, velocity);
    }
    if inputs.is_empty() {
        return Err(UqError::NoInputs);
    }
    let d = inputs.len();
    let basis = Basis::new(d, settings.order);
    let (campaign, rule) = match settings.method {
        Method::Cut4 | Method::Cut6 => {
            let order = if settings.method == Method::Cut4 { 4 } else { 6 };
            let rule = CutRule::new(order, d)?;
            check_order(rule.order, rule.exact_degree(), settings.order)?;
            let label = format!("CUT{order}, PCE order {}", settings.order);
            (campaign.with_points(&label, inputs.clone(), rule.points.clone()), Some(rule))
        }
        Method::LeastSquares => {
            let n = settings.samples.unwrap_or(2 * basis.len() as u64);
            if (n as usize) < basis.len() {
                return Err(PceError::TooFewSamples { samples: n as usize, terms: basis.len(), order: basis.order, dim: d }.into());
            }
            (campaign.with_samples(n), None)
        }
    };
    Ok(Prepared { campaign, inputs, basis, rule, settings })
}

/// The outputs expanded per law: each TCM's ‖Δv‖, their sum, each
/// flyby's C/A epoch, altitude and latitude errors (the Earth–Moon kind:
/// the arrival's [`ARRIVAL_OUTPUTS`]), and each TCM's Δv components
/// (ICRF). A norm is a cone at Δv = 0, which no polynomial
/// follows; the components are smooth, so the norms are also derived
/// from their sampled expansions ([`COMPONENTS`]).
pub fn output_names(m: &Manifest) -> Vec<String> {
    let mut v: Vec<String> = (1..=m.tcms).map(|k| format!("tcm{k}_dv_mps")).collect();
    v.push("dv_total_mps".into());
    for f in &m.flybys {
        v.extend([format!("{}.epoch_s", f.label), format!("{}.altitude_km", f.label), format!("{}.latitude_deg", f.label)]);
    }
    if m.arrival.is_some() {
        v.extend(ARRIVAL_OUTPUTS.map(String::from));
    }
    for k in 1..=m.tcms {
        v.extend(["x", "y", "z"].map(|a| format!("tcm{k}.dv_{a}_mps")));
    }
    v
}

/// The Earth–Moon kind's arrival outputs: the epoch's offset, the distance
/// to the quasi-halo, `‖HIM‖` and the HIM's components (ICRF).
pub const ARRIVAL_OUTPUTS: [&str; 6] =
    ["arrival.epoch_s", "arrival.distance_km", "him_mps", "him.dv_x_mps", "him.dv_y_mps", "him.dv_z_mps"];

/// How many outputs come before the TCMs' components in `m`'s records.
fn before_components(m: &Manifest) -> usize {
    m.tcms + 1 + 3 * m.flybys.len() + if m.arrival.is_some() { ARRIVAL_OUTPUTS.len() } else { 0 }
}

/// The suffix of an output derived from the sampled component expansions.
pub const COMPONENTS: &str = " from components";

/// Every sampled column's name: [`output_names`], then each ‖Δv_k‖ and
/// the total derived from the components.
pub fn sampled_names(m: &Manifest) -> Vec<String> {
    let mut v = output_names(m);
    v.extend((1..=m.tcms).map(|k| format!("tcm{k}_dv_mps{COMPONENTS}")).chain([format!("dv_total_mps{COMPONENTS}")]));
    v
}

/// One record's outputs, in [`output_names`] order.
pub fn record_outputs(r: &Record) -> Vec<f64> {
    let mut v: Vec<f64> = r.tcm_dv_mps.iter().map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).collect();
    v.push(r.total_dv_mps);
    v.extend(r.flybys.iter().flatten());
    if let Some(a) = r.arrival {
        v.extend([a.epoch_s, r.final_position_error_km, r.final_velocity_error_mps]);
        v.extend(a.him_mps);
    }
    v.extend(r.tcm_dv_mps.iter().flatten());
    v
}

/// The statistics compared: mean, σ, 95th percentile, its KQE.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Four {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Kernel quantile estimate of the 95th.
    pub kqe95: f64,
}

impl Four {
    /// Of samples `x`.
    pub fn of(x: &[f64]) -> Four {
        let s = sorted(x);
        Four { mean: mean(x), std: std(x), p95: percentile(&s, 0.95), kqe95: kqe(&s, 0.95) }
    }

    fn map2(self, o: Four, f: impl Fn(f64, f64) -> f64) -> Four {
        Four { mean: f(self.mean, o.mean), std: f(self.std, o.std), p95: f(self.p95, o.p95), kqe95: f(self.kqe95, o.kqe95) }
    }
}

/// One output of one law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputResult {
    /// Its name ([`output_names`]).
    pub name: String,
    /// The expansion's mean `c₀` and σ from its coefficients; the
    /// percentiles from the sampled surrogate.
    pub pce: Four,
    /// The sampled surrogate's 50th and 99th percentiles.
    pub p50: f64,
    /// 99th.
    pub p99: f64,
    /// Per order 1…p, the share of σ it carries.
    pub decay: Vec<f64>,
    /// The share of the output's σ over the flights that the expansion
    /// leaves in its residuals, `‖y − ŷ‖/σ_y` (weighted as the fit is):
    /// near 0 for a smooth response, 1 for one the basis cannot follow.
    pub unexplained: Option<f64>,
    /// Against Monte Carlo, when one was given.
    pub against: Option<Against>,
}

/// An output against a Monte Carlo campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Against {
    /// The truth: every Monte Carlo sample.
    pub truth: Four,
    /// Samples in the truth.
    pub truth_samples: usize,
    /// |PCE − truth|.
    pub pce_error: Four,
    /// Disjoint blocks of as many samples as the run's flights, each
    /// against the truth of the other samples: their RMS error.
    pub equal_cost_rms_error: Four,
    /// Blocks used.
    pub blocks: usize,
    /// `pce_error / equal_cost_rms_error`: below 1, PCE beats Monte Carlo
    /// of the same cost.
    pub ratio: Four,
}

/// The run's result, as `uq.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UqResult {
    /// The campaign's name.
    pub scenario: String,
    /// The fit.
    pub method: Method,
    /// Total order p.
    pub order: usize,
    /// The inputs, in order.
    pub inputs: Vec<String>,
    /// Terms L.
    pub terms: usize,
    /// Flights per law.
    pub flights: usize,
    /// With a CUT rule: radii, weights and the largest moment residual.
    pub rule: Option<RuleSummary>,
    /// With least squares: the condition number of Ψ per law.
    pub condition: BTreeMap<String, f64>,
    /// Surrogate draws.
    pub draws: usize,
    /// Their seed.
    pub seed: u64,
    /// Per law, per output.
    pub laws: BTreeMap<String, Vec<OutputResult>>,
}

/// A CUT rule as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RuleSummary {
    /// r₁, r₂ (r₃).
    pub radii: Vec<f64>,
    /// w₀, w₁, w₂ (w₃).
    pub weights: Vec<f64>,
    /// Largest moment residual over every monomial up to its degree.
    pub moment_residual: f64,
}

/// Per law, the records in sample order; a failed one is refused, or left
/// out with `skip_failed` (a Monte Carlo truth reports its failures).
fn by_law(records: &[Record], skip_failed: bool) -> Result<BTreeMap<String, Vec<&Record>>, UqError> {
    let mut m: BTreeMap<String, Vec<&Record>> = BTreeMap::new();
    for r in records {
        if !r.error.is_empty() {
            if skip_failed {
                continue;
            }
            return Err(UqError::FailedPoint { law: r.law.name().into(), point: r.sample, reason: r.error.clone() });
        }
        m.entry(r.law.name().into()).or_default().push(r);
    }
    for v in m.values_mut() {
        v.sort_by_key(|r| r.sample);
    }
    Ok(m)
}

impl Prepared {
    /// Fit every law's outputs on the run's `records`, sample the
    /// surrogate (`seed`), and compare with Monte Carlo `mc` if given.
    pub fn fit(&self, records: &[Record], seed: u64, mc: Option<(&Manifest, &[Record])>) -> Result<Fitted, UqError> {
        let m = &self.campaign.manifest;
        let names = output_names(m);
        let laws = by_law(records, false)?;
        let mut expansions: BTreeMap<String, Vec<Expansion>> = BTreeMap::new();
        let mut condition = BTreeMap::new();
        let mut unexplained: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for (law, rs) in &laws {
            let ys: Vec<Vec<f64>> = rs.iter().map(|r| record_outputs(r)).collect();
            let xi: Vec<Vec<f64>> = rs.iter().map(|r| self.campaign.draws(r.sample).inputs(&self.inputs)).collect();
            let (e, weights) = match &self.rule {
                Some(rule) => (quadrature(&self.basis, rule, &ys)?, rule.point_weights.clone()),
                None => {
                    let reg = least_squares(&self.basis, &xi, &ys)?;
                    condition.insert(law.clone(), reg.condition);
                    (reg.expansions, vec![1.0 / xi.len() as f64; xi.len()])
                }
            };
            unexplained.insert(law.clone(), unexplained_share(&self.basis, &e, &xi, &ys, &weights));
            expansions.insert(law.clone(), e);
        }
        // The surrogate, every law on the same draws.
        let mut stream = Stream::new(seed, 0);
        let mut psi = vec![0.0; self.basis.len()];
        let mut sampled: BTreeMap<String, Vec<Vec<f64>>> =
            expansions.iter().map(|(l, e)| (l.clone(), vec![Vec::with_capacity(self.settings.draws); e.len()])).collect();
        let mut xi = vec![0.0; self.inputs.len()];
        for _ in 0..self.settings.draws {
            xi.iter_mut().for_each(|x| *x = stream.normal());
            self.basis.eval_into(&xi, &mut psi);
            for (law, es) in &expansions {
                if let Some(cols) = sampled.get_mut(law) {
                    for (col, e) in cols.iter_mut().zip(es) {
                        col.push(e.value(&psi));
                    }
                }
            }
        }
        // The truth's outputs per law, column by column, read once.
        let truth: Option<BTreeMap<String, Vec<Vec<f64>>>> = match mc {
            Some((mm, recs)) => {
                same_scenario(m, mm)?;
                let by = by_law(recs, true)?;
                Some(by.into_iter().map(|(law, rs)| (law, columns(&rs, names.len()))).collect())
            }
            None => None,
        };
        let flights = laws.values().map(Vec::len).max().unwrap_or(0);
        let mut out = BTreeMap::new();
        let mut derived: BTreeMap<String, Vec<Vec<f64>>> = sampled.keys().map(|l| (l.clone(), Vec::new())).collect();
        for (law, es) in &expansions {
            let cols = &sampled[law];
            let mut results = Vec::new();
            for (k, (e, col)) in es.iter().zip(cols).enumerate() {
                let s = sorted(col);
                let pce = Four { mean: e.mean(), std: e.std(), p95: percentile(&s, 0.95), kqe95: kqe(&s, 0.95) };
                let against = truth.as_ref().and_then(|t| t.get(law)?.get(k)).map(|x| against(x, pce, flights));
                results.push(OutputResult {
                    name: names.get(k).cloned().unwrap_or_default(),
                    pce,
                    p50: percentile(&s, 0.5),
                    p99: percentile(&s, 0.99),
                    decay: e.decay(&self.basis),
                    unexplained: unexplained.get(law).and_then(|u| u.get(k).copied()),
                    against,
                });
            }
            // Each ‖Δv_k‖ and their sum from the sampled components.
            let tcms = m.tcms;
            let base = before_components(m);
            let norms: Vec<Vec<f64>> = (0..tcms)
                .map(|k| {
                    let c = |a: usize| cols.get(base + 3 * k + a).map_or(&[][..], |v| &v[..]);
                    c(0).iter().zip(c(1)).zip(c(2)).map(|((x, y), z)| (x * x + y * y + z * z).sqrt()).collect()
                })
                .collect();
            let total: Vec<f64> = (0..self.settings.draws).map(|j| norms.iter().map(|n| n.get(j).copied().unwrap_or(0.0)).sum()).collect();
            for (direct, x) in norms.iter().chain([&total]).enumerate() {
                if let Some(cols) = derived.get_mut(law) {
                    cols.push(x.clone());
                }
                let pce = Four::of(x);
                let s = sorted(x);
                let against = truth.as_ref().and_then(|t| t.get(law)?.get(direct)).map(|y| against(y, pce, flights));
                let name = format!("{}{COMPONENTS}", names.get(direct).cloned().unwrap_or_default());
                let (p50, p99) = (percentile(&s, 0.5), percentile(&s, 0.99));
                results.push(OutputResult { name, pce, p50, p99, decay: Vec::new(), unexplained: None, against });
            }
            out.insert(law.clone(), results);
        }
        let result = UqResult {
            scenario: m.scenario.name.clone(),
            method: self.settings.method,
            order: self.basis.order,
            inputs: self.inputs.iter().map(|i| i.name()).collect(),
            terms: self.basis.len(),
            flights,
            rule: self.rule.as_ref().map(|r| RuleSummary {
                radii: r.radii.clone(),
                weights: r.weights.clone(),
                moment_residual: r.moment_residual(),
            }),
            condition,
            draws: self.settings.draws,
            seed,
            laws: out,
        };
        for (law, cols) in derived {
            if let Some(s) = sampled.get_mut(&law) {
                s.extend(cols);
            }
        }
        Ok(Fitted { result, sampled })
    }
}

/// A fitted run: its result and the sampled surrogate.
pub struct Fitted {
    /// The statistics.
    pub result: UqResult,
    /// Per law, per output ([`output_names`], then each ‖Δv_k‖ and the
    /// total [`COMPONENTS`]): the surrogate's draws.
    pub sampled: BTreeMap<String, Vec<Vec<f64>>>,
}

/// The `n` outputs of `records`, one column per output.
fn columns(records: &[&Record], n: usize) -> Vec<Vec<f64>> {
    let mut cols = vec![Vec::with_capacity(records.len()); n];
    for r in records {
        let row = record_outputs(r);
        for (k, c) in cols.iter_mut().enumerate() {
            c.push(row.get(k).copied().unwrap_or(f64::NAN));
        }
    }
    cols
}

/// Per output, `√(Σ w (y − ŷ)²) / √(Σ w (y − ȳ)²)` over the flights.
fn unexplained_share(basis: &Basis, e: &[Expansion], xi: &[Vec<f64>], ys: &[Vec<f64>], w: &[f64]) -> Vec<f64> {
    let psi: Vec<Vec<f64>> = xi.iter().map(|x| basis.eval(x)).collect();
    e.iter()
        .enumerate()
        .map(|(k, ex)| {
            let y = |q: usize| ys[q].get(k).copied().unwrap_or(f64::NAN);
            let mean: f64 = (0..ys.len()).map(|q| w[q] * y(q)).sum();
            let var: f64 = (0..ys.len()).map(|q| w[q] * (y(q) - mean).powi(2)).sum();
            let res: f64 = (0..ys.len()).map(|q| w[q] * (y(q) - ex.value(&psi[q])).powi(2)).sum();
            if var > 0.0 {
                (res / var).sqrt()
            } else {
                0.0
            }
        })
        .collect()
}

/// The Monte Carlo campaign must fly the run's scenario (its name, seed,
/// size, part size and bootstrap aside).
pub fn same_scenario(ours: &Manifest, mc: &Manifest) -> Result<(), UqError> {
    let strip = |m: &Manifest| {
        let mut s = m.scenario.clone();
        (s.samples, s.seed, s.part_size, s.bootstrap) = (0, 0, 0, 0);
        s.name.clear();
        serde_json::to_value(&s).unwrap_or_default()
    };
    let mut diff = Vec::new();
    differences(&strip(mc), &strip(ours), "", &mut diff);
    if diff.is_empty() {
        Ok(())
    } else {
        Err(UqError::OtherScenario(diff.join(", ")))
    }
}

/// `x` (the Monte Carlo samples of one output, in sample order) against
/// the PCE statistics, and blocks of `n` samples against the rest.
fn against(x: &[f64], pce: Four, n: usize) -> Against {
    let truth = Four::of(x);
    let blocks = x.len().checked_div(n).unwrap_or(0).min(20);
    let mut sq = Four { mean: 0.0, std: 0.0, p95: 0.0, kqe95: 0.0 };
    for b in 0..blocks {
        let block = &x[b * n..(b + 1) * n];
        let rest: Vec<f64> = x[..b * n].iter().chain(&x[(b + 1) * n..]).copied().collect();
        let e = Four::of(block).map2(Four::of(&rest), |a, t| a - t);
        sq = sq.map2(e, |s, v| s + v * v);
    }
    let rms = sq.map2(sq, |s, _| if blocks > 0 { (s / blocks as f64).sqrt() } else { f64::NAN });
    let pce_error = pce.map2(truth, |a, b| (a - b).abs());
    Against { truth, truth_samples: x.len(), pce_error, equal_cost_rms_error: rms, blocks, ratio: pce_error.map2(rms, |a, b| a / b) }
}

impl UqResult {
    /// The plain-text table of every law's Δv and of the compared outputs.
    pub fn table(&self, names: &[&str]) -> String {
        let mut s = format!(
            "{} with {} (order {}, {} terms, {} inputs, {} flights per law, surrogate sampled {} times)\n",
            self.scenario,
            self.method.name(),
            self.order,
            self.terms,
            self.inputs.len(),
            self.flights,
            self.draws
        );
        s += &format!(
            "{:<4} {:<22} {:>10} {:>10} {:>10} {:>10} | {:>10} {:>10} {:>10} | {:>9} {:>9} {:>9} {:>9}  decay per order\n",
            "law", "output", "mean", "σ", "p95", "KQE p95", "MC mean", "MC σ", "MC p95", "ratio μ", "ratio σ", "ratio p95", "ratio KQE"
        );
        for (law, rs) in &self.laws {
            for r in rs.iter().filter(|r| names.is_empty() || names.contains(&r.name.as_str())) {
                let p = r.pce;
                s += &format!("{:<4} {:<22} {:>10.4} {:>10.4} {:>10.4} {:>10.4} |", law, r.name, p.mean, p.std, p.p95, p.kqe95);
                match &r.against {
                    Some(a) => {
                        s += &format!(
                            " {:>10.4} {:>10.4} {:>10.4} | {:>9.3} {:>9.3} {:>9.3} {:>9.3}",
                            a.truth.mean, a.truth.std, a.truth.p95, a.ratio.mean, a.ratio.std, a.ratio.p95, a.ratio.kqe95
                        )
                    }
                    None => s += &format!(" {:>10} {:>10} {:>10} | {:>9} {:>9} {:>9} {:>9}", "", "", "", "", "", "", ""),
                }
                let unexplained = r.unexplained.map_or(String::new(), |u| format!(" (σ unexplained {u:.3})"));
                s += &format!("  {}{unexplained}\n", r.decay.iter().map(|d| format!("{d:.3}")).collect::<Vec<_>>().join(" "));
            }
        }
        s
    }
}
