//! Problem 1 of the integrated approach on an Earth–Moon transfer
//! (docs/METHODS.md §9.8): the departure, the time of flight, the LLO
//! angles, the TCM epochs and the nominal TCM impulses chosen together,
//! with the TCMs' stochastic cost in the objective,
//!
//! ```text
//! J = ‖Δv_SMIM‖ + ‖Δv⁰_TCM1‖ + ‖Δv⁰_TCM2‖ + ‖Δv_HIM‖ + Σ_j Q(0.99, ‖δv_j‖)
//! subject to P(distance to the quasi-halo at arrival ≤ R) ≥ p,
//! ```
//!
//! `Δv⁰_j` the nominal impulses, `δv_j` the corrections DG computes on
//! board about the nominal, `Q` the kernel quantile estimate over a
//! campaign of the point and `P` the kernel estimate of the arrival
//! distance's CDF ([`Cost`]), Monte Carlo on common random numbers as the
//! tour's schedule optimisation ([`crate::optimise::run`]).
//!
//! **A point** `u ∈ [0, 1]¹⁴` is, about the designed transfer: the
//! departure and arrival epochs within ± their windows (hours), the
//! angles (i, Ω, ω, ν) within ± theirs (degrees), TCM1's day in its
//! bounds (2–8 d after the SMIM), TCM2's day between 5.5 d after TCM1 and
//! 3 d before the HIM (so that every point meets the timeline's rules by
//! construction), and the two impulses' components within ± theirs (m/s).
//! The centre of the angle, epoch and impulse windows is the designed
//! transfer. The transfer at a point is [`shaped`]: `Δv_HIM` fixed by
//! position continuity at the LLO (by continuation from the designed
//! transfer at every point, so that an evaluation depends on its point
//! alone and a resumed run sees the same values), `Δv_SMIM` what leaves
//! the LLO there. A point where continuity cannot be met, or whose
//! timeline does not fit, is an infeasible evaluation of objective
//! [`REFUSED_MPS`] (a constant, not the worst seen, so that a resumed run,
//! which replays rather than evaluates, sees the same values).

use crate::campaign::earth_moon::{FlownTransfer, OpenedDesign};
use crate::campaign::scenario::Scenario;
use crate::campaign::stats::{kqe, paired_bootstrap_ci, sorted};
use crate::campaign::store::Record;
use crate::campaign::summary::ArrivalSummary;
use crate::campaign::{in_process, Campaign, CampaignError};
use crate::input::MissionKind;
use crate::libration::flow::Impulse;
use crate::libration::llo::LloAngles;
use crate::libration::transfer::{shaped, Transfer};
use crate::libration::uplink::{timeline, TcmDays, LAST_TCM_BEFORE_HIM_D};
use crate::optimise::driver::{convergence, Entry, Evaluation, Finished, Problem, Settings};
use crate::optimise::objective::{norm, Cost};
use crate::physics::ephemeris::DAY_S;
use crate::physics::time::iso_tdb;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The level of the TCMs' quantiles in J: the thesis's 99 %.
pub const LEVEL: f64 = 0.99;

/// The objective of a point that could not be flown, m/s: above any
/// transfer of the kind (LUMIO's cost about 130 m/s).
pub const REFUSED_MPS: f64 = 1e3;

/// The decision vector's length: two epochs, four angles, two TCM days,
/// two impulses of three components.
pub const DIM: usize = 14;

const HOUR_S: f64 = 3_600.0;
const DEG: f64 = core::f64::consts::PI / 180.0;

/// A point of the decision vector, in physical units.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The SMIM's epoch.
    pub departure: Epoch,
    /// The HIM's epoch.
    pub arrival: Epoch,
    /// The LLO angles at the departure.
    pub angles: LloAngles,
    /// TCM1's and TCM2's days after the SMIM.
    pub days: TcmDays,
    /// The nominal impulses at TCM1 and TCM2, km/s.
    pub impulses_kms: [[f64; 3]; 2],
}

impl Point {
    /// The impulses at their TCMs' epochs.
    pub fn impulses(&self) -> Vec<Impulse> {
        self.days
            .0
            .iter()
            .zip(&self.impulses_kms)
            .map(|(&d, dv)| Impulse { epoch: Epoch(self.departure.0 + d * DAY_S), dv_kms: *dv })
            .collect()
    }
}

/// The box about a designed transfer (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransferBox {
    /// The designed transfer, the box's centre.
    pub base: Transfer,
    /// ± the departure, h.
    pub departure_h: f64,
    /// ± the arrival, h.
    pub arrival_h: f64,
    /// ± each angle, degrees.
    pub angle_deg: f64,
    /// ± each component of TCM1's and TCM2's impulses, m/s.
    pub impulse_mps: [f64; 2],
}

/// `2u − 1`: the centre of a symmetric window at `u = ½`, exactly zero.
fn signed(u: f64) -> f64 {
    2.0 * u - 1.0
}

impl TransferBox {
    /// The point `u`.
    pub fn decode(&self, u: &[f64]) -> Point {
        let at = |k: usize| u.get(k).copied().unwrap_or(0.5);
        let b = &self.base;
        let departure = Epoch(b.departure.0 + signed(at(0)) * self.departure_h * HOUR_S);
        let arrival = Epoch(b.arrival.0 + signed(at(1)) * self.arrival_h * HOUR_S);
        let a = b.angles.to_array();
        let angles = LloAngles::from_array(core::array::from_fn(|k| a[k] + signed(at(2 + k)) * self.angle_deg * DEG));
        let [lo, hi] = TcmDays::TCM1_BOUNDS_D;
        let t1 = lo + at(6) * (hi - lo);
        let tof = (arrival.0 - departure.0) / DAY_S;
        let t2_lo = t1 + TcmDays::TCM2_AFTER_TCM1_D;
        let t2 = t2_lo + at(7) * (tof - LAST_TCM_BEFORE_HIM_D - t2_lo);
        let impulses_kms = core::array::from_fn(|j| core::array::from_fn(|c| 1e-3 * signed(at(8 + 3 * j + c)) * self.impulse_mps[j]));
        Point { departure, arrival, angles, days: TcmDays([t1, t2]), impulses_kms }
    }

    /// The point of the designed transfer with its TCMs on `days` and no
    /// impulse (clamped to the box where `days` are outside it).
    pub fn start(&self, days: &TcmDays) -> Vec<f64> {
        let [lo, hi] = TcmDays::TCM1_BOUNDS_D;
        let [t1, t2] = days.0;
        let t2_lo = t1 + TcmDays::TCM2_AFTER_TCM1_D;
        let span = self.base.time_of_flight_d() - LAST_TCM_BEFORE_HIM_D - t2_lo;
        let mut u = vec![0.5; DIM];
        u[6] = ((t1 - lo) / (hi - lo)).clamp(0.0, 1.0);
        u[7] = if span > 0.0 { ((t2 - t2_lo) / span).clamp(0.0, 1.0) } else { 0.0 };
        u
    }
}

/// Why Problem 1 cannot start.
#[derive(Debug, thiserror::Error)]
pub enum TransferOptimiseError {
    /// The campaign scenario or its design.
    #[error("{0}")]
    Campaign(Box<CampaignError>),
    /// Not a campaign of the Earth–Moon kind.
    #[error("the transfer optimisation is the earth-moon kind's; this scenario is a tour's")]
    Kind,
}

impl From<CampaignError> for TransferOptimiseError {
    fn from(e: CampaignError) -> Self {
        TransferOptimiseError::Campaign(Box::new(e))
    }
}

/// What an evaluation tells of its point (an entry's `detail`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detail {
    /// SMIM epoch, ISO TDB.
    pub departure_tdb: String,
    /// HIM epoch, ISO TDB.
    pub arrival_tdb: String,
    /// Time of flight, days.
    pub time_of_flight_d: f64,
    /// The LLO angles (i, Ω, ω, ν), degrees.
    pub angles_deg: [f64; 4],
    /// TCM1's and TCM2's days after the SMIM.
    pub tcm_days: [f64; 2],
    /// The nominal impulses at TCM1 and TCM2, m/s.
    pub impulses_mps: [[f64; 3]; 2],
    /// `‖Δv_SMIM‖`, m/s (absent when continuity was not met).
    pub smim_mps: Option<f64>,
    /// `‖Δv_HIM‖`, m/s.
    pub him_mps: Option<f64>,
    /// The cost (absent when the point was not flown).
    pub cost: Option<Cost>,
    /// Why the point could not be flown.
    pub refused: Option<String>,
}

impl Detail {
    fn of(p: &Point, tr: Option<&Transfer>) -> Detail {
        Detail {
            departure_tdb: iso_tdb(p.departure),
            arrival_tdb: iso_tdb(p.arrival),
            time_of_flight_d: (p.arrival.0 - p.departure.0) / DAY_S,
            angles_deg: p.angles.to_array().map(|a| a / DEG),
            tcm_days: p.days.0,
            impulses_mps: p.impulses_kms.map(|v| v.map(|c| 1e3 * c)),
            smim_mps: tr.map(|t| t.smim_m_s()),
            him_mps: tr.map(|t| t.him_m_s()),
            cost: None,
            refused: None,
        }
    }
}

/// Problem 1 ready to run on one designed transfer.
pub struct TransferRun {
    /// The campaign scenario as given.
    pub scenario: Scenario,
    /// The scenario of an evaluation: `optimise.samples` in one part.
    pub eval: Scenario,
    /// The design, its kernel opened over the box.
    pub design: OpenedDesign,
    /// The box.
    pub bounds: TransferBox,
    /// The start: the designed transfer on the scenario's TCM days.
    pub start: Vec<f64>,
}

impl TransferRun {
    /// Open the scenario's design with its kernel over the box, and lay
    /// out the decision vector about its transfer.
    pub fn prepare(scenario: Scenario) -> Result<TransferRun, TransferOptimiseError> {
        if scenario.kind != MissionKind::EarthMoon {
            return Err(TransferOptimiseError::Kind);
        }
        let o = &scenario.optimise;
        o.check().map_err(|(key, value, why)| {
            CampaignError::Scenario(crate::campaign::scenario::ScenarioError::Value {
                key: format!("optimise.{key}"),
                value: value.to_string(),
                why,
            })
        })?;
        let margin_d = o.departure_window_h.max(o.arrival_window_h) / 24.0;
        let design = OpenedDesign::open(&scenario, margin_d)?;
        let bounds = TransferBox {
            base: design.transfer.clone(),
            departure_h: o.departure_window_h,
            arrival_h: o.arrival_window_h,
            angle_deg: o.angle_window_deg,
            impulse_mps: o.impulse_window_mps,
        };
        let days = scenario.earth_moon.as_ref().map_or_else(TcmDays::default, |em| em.tcm_days);
        let start = bounds.start(&days);
        let eval = Scenario { samples: o.samples, part_size: o.samples, ..scenario.clone() };
        // The start must fly: its refusals are the scenario's.
        FlownTransfer::on(&eval, &design, &design.transfer, days)?;
        Ok(TransferRun { scenario, eval, design, bounds, start })
    }

    /// What makes two runs the same run: the evaluation scenario, the box
    /// (with its transfer), the driver's settings.
    pub fn identity(&self, settings: &Settings) -> serde_json::Value {
        serde_json::json!({ "scenario": self.eval, "box": self.bounds, "driver": settings })
    }

    /// The bound of the arrival's distance, km.
    pub fn within_km(&self) -> f64 {
        self.scenario.earth_moon.as_ref().map_or(f64::NAN, |em| em.within_km)
    }

    /// The point `u`, and its transfer or why it has none.
    pub fn transfer_at(&self, u: &[f64]) -> (Point, Result<Transfer, String>) {
        let p = self.bounds.decode(u);
        if let Err(e) = timeline(p.departure, p.arrival, &p.days) {
            return (p, Err(e.to_string()));
        }
        let d = &self.design;
        let tr = shaped(&d.dynamics(), &d.quasi_halo, &d.llo, &self.bounds.base, (p.departure, p.arrival), &p.angles, &p.impulses());
        (p, tr.map_err(|e| e.to_string()))
    }

    /// What the point `u` is, and the campaign of scenario `s` there or
    /// why it has none.
    pub fn campaign_at(&self, s: &Scenario, u: &[f64]) -> (Detail, Result<Campaign, String>) {
        let (p, tr) = self.transfer_at(u);
        match tr {
            Err(why) => (Detail::of(&p, None), Err(why)),
            Ok(tr) => {
                let campaign = FlownTransfer::on(s, &self.design, &tr, p.days).map(|f| Campaign::of_transfer(s.clone(), f));
                (Detail::of(&p, Some(&tr)), campaign.map_err(|e| e.to_string()))
            }
        }
    }

    /// The evaluation at `u` on seed `seed`.
    pub fn evaluate_with_seed(&self, u: &[f64], seed: u64) -> Result<Evaluation, String> {
        let s = Scenario { seed, ..self.eval.clone() };
        let p = self.scenario.optimise.final_probability;
        let (mut detail, campaign) = self.campaign_at(&s, u);
        let campaign = match campaign {
            Ok(c) => c,
            Err(why) => {
                detail.refused = Some(why);
                // Worse than any flown point: P̂ = 0 gives −p/(1 − p).
                return Ok(Evaluation {
                    objective: REFUSED_MPS,
                    constraint: -p / (1.0 - p) - 1.0,
                    detail: serde_json::to_value(detail).unwrap_or_default(),
                });
            }
        };
        let records = campaign.fly_all(&in_process, &|_| {}).map_err(|e| e.to_string())?;
        let cost = Cost::of(&records, &campaign.deterministic_dv_mps(), LEVEL, self.within_km());
        let (objective, constraint) = (cost.j_mps, (cost.final_within - p) / (1.0 - p));
        detail.cost = Some(cost);
        Ok(Evaluation { objective, constraint, detail: serde_json::to_value(detail).unwrap_or_default() })
    }
}

impl Problem for TransferRun {
    fn evaluate(&self, u: &[f64]) -> Result<Evaluation, String> {
        self.evaluate_with_seed(u, self.eval.seed)
    }
}

/// One point's fresh-sample figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flown {
    /// The decision vector there.
    pub point: Detail,
    /// `Δv_D` (SMIM, impulses, HIM), m/s.
    pub dv_deterministic_mps: f64,
    /// The campaign's arrival summary: Δv_D+S with its interval,
    /// P(≤ R) with its interval, each TCM's cost.
    pub arrival: ArrivalSummary,
    /// Q(0.99) (KQE) of TCM1's and TCM2's corrections, m/s.
    pub tcm_q99_mps: Vec<f64>,
}

/// The verification of Problem 1 on fresh samples: the first guess and
/// the optimum flown on the same draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verified {
    /// Paired samples (both flown).
    pub samples: usize,
    /// The first guess.
    pub first_guess: Flown,
    /// The optimum.
    pub optimised: Flown,
    /// Reduction of Δv_D+S, m/s, and its paired bootstrap 95 % interval.
    pub reduction_mps: f64,
    /// See `reduction_mps`.
    pub reduction_ci: [f64; 2],
}

/// `Δv_D + Σ_j Q(0.99, ‖δv_j‖)` over the samples `idx` of `r`.
fn dv_ds(r: &[&Record], idx: &[usize], dv_d: f64) -> f64 {
    let tcms = r.first().map_or(0, |x| x.tcm_dv_mps.len());
    dv_d + (0..tcms)
        .map(|k| {
            kqe(&sorted(&idx.iter().filter_map(|&i| r.get(i)).map(|x| x.tcm_dv_mps.get(k).map_or(0.0, norm)).collect::<Vec<_>>()), LEVEL)
        })
        .sum::<f64>()
}

/// Verify on the records of two campaigns flown on the same seed: the
/// first guess `a` and the optimum `b`, each with its point, `Δv_D` and
/// summary; `resamples` for the paired interval, from `seed`.
pub fn verify(a: (&[Record], Flown), b: (&[Record], Flown), resamples: usize, seed: u64) -> Verified {
    let by = |rs: &[Record]| -> BTreeMap<u64, Record> { rs.iter().map(|r| (r.sample, r.clone())).collect() };
    let (ma, mb) = (by(a.0), by(b.0));
    let paired: Vec<(&Record, &Record)> =
        ma.iter().filter_map(|(i, x)| mb.get(i).map(|y| (x, y))).filter(|(x, y)| x.error.is_empty() && y.error.is_empty()).collect();
    let (ra, rb): (Vec<&Record>, Vec<&Record>) = paired.into_iter().unzip();
    let all: Vec<usize> = (0..ra.len()).collect();
    let (da, db) = (a.1.dv_deterministic_mps, b.1.dv_deterministic_mps);
    Verified {
        samples: ra.len(),
        reduction_mps: dv_ds(&ra, &all, da) - dv_ds(&rb, &all, db),
        reduction_ci: paired_bootstrap_ci(ra.len(), resamples, seed, |i| dv_ds(&ra, i, da) - dv_ds(&rb, i, db)),
        first_guess: a.1,
        optimised: b.1,
    }
}

/// Everything the report shows.
pub struct Reported<'a> {
    /// The run.
    pub run: &'a TransferRun,
    /// The run as the driver finished it.
    pub done: Finished<'a>,
    /// The verification on fresh samples.
    pub verified: Option<&'a Verified>,
}

fn detail(e: &Entry) -> Option<Detail> {
    serde_json::from_value(e.value.detail.clone()).ok()
}

/// The report (Markdown): the decision vector and J's parts at the first
/// guess and the optimum, the verification, the convergence.
pub fn report(r: &Reported) -> String {
    let run = r.run;
    let o = &run.scenario.optimise;
    let transfer = run.scenario.earth_moon.as_ref().map_or(0, |em| em.transfer);
    let mut t = String::new();
    let _ = writeln!(t, "# Problem 1: {}, transfer {transfer}\n", run.scenario.name);
    let _ = writeln!(
        t,
        "Objective J = ‖Δv_SMIM‖ + Σ‖Δv⁰_TCM‖ + ‖Δv_HIM‖ + Σ_j Q(0.99, ‖δv_j‖) (kernel quantile), Monte Carlo on common random numbers: {} samples of seed {} at every point. \
         Constraint: P(arrival within {} km of the quasi-halo) ≥ {} (kernel estimate). {}, at most {} evaluations; {} made in {:.0} s on {} threads. Stopped: {}.\n",
        run.eval.samples, run.eval.seed, run.within_km(), o.final_probability, r.done.settings.method, r.done.settings.max_evaluations,
        r.done.outcome.entries.len(), r.done.wall_s, r.done.threads, r.done.outcome.status
    );
    let (Some(first), Some(best)) = (r.done.outcome.entries.first().and_then(detail), detail(&r.done.outcome.best)) else {
        return t;
    };
    if !r.done.outcome.best.feasible() {
        let _ = writeln!(t, "**No evaluated point meets the constraint**: \"optimised\" below is the least infeasible.\n");
    }
    let _ = writeln!(t, "## Decision vector\n\n| | first guess | optimised |\n|---|---|---|");
    let _ = writeln!(t, "| departure (SMIM), TDB | {} | {} |", first.departure_tdb, best.departure_tdb);
    let _ = writeln!(t, "| arrival (HIM), TDB | {} | {} |", first.arrival_tdb, best.arrival_tdb);
    let _ = writeln!(t, "| time of flight, d | {:.4} | {:.4} |", first.time_of_flight_d, best.time_of_flight_d);
    for (k, name) in ["i", "Ω", "ω", "ν"].iter().enumerate() {
        let _ = writeln!(t, "| LLO {name}, deg | {:.4} | {:.4} |", first.angles_deg[k], best.angles_deg[k]);
    }
    for k in 0..2 {
        let _ = writeln!(t, "| TCM{}, days after the SMIM | {:.4} | {:.4} |", k + 1, first.tcm_days[k], best.tcm_days[k]);
        let v = |d: &Detail| d.impulses_mps[k].map(|c| format!("{c:+.3}")).join(", ");
        let _ = writeln!(t, "| nominal TCM{} impulse, m/s (ICRF) | {} | {} |", k + 1, v(&first), v(&best));
    }
    if let (Some(c0), Some(c1)) = (&first.cost, &best.cost) {
        let _ = writeln!(t, "\n## J and its parts, m/s (the optimisation's samples)\n\n| | first guess | optimised |\n|---|---:|---:|");
        let names = ["‖Δv_SMIM‖", "‖Δv⁰ TCM1‖", "‖Δv⁰ TCM2‖", "‖Δv_HIM‖"];
        for (k, (a, b)) in c0.maneuvers_mps.iter().zip(&c1.maneuvers_mps).enumerate() {
            let _ = writeln!(t, "| {} | {a:.3} | {b:.3} |", names.get(k).unwrap_or(&"maneuver"));
        }
        for (k, (a, b)) in c0.tcm_quantile_mps.iter().zip(&c1.tcm_quantile_mps).enumerate() {
            let _ = writeln!(t, "| Q(0.99) TCM{} | {a:.3} | {b:.3} |", k + 1);
        }
        let _ = writeln!(t, "| **J = Δv_D+S** | **{:.3}** | **{:.3}** |", c0.j_mps, c1.j_mps);
        let _ = writeln!(t, "| P(arrival ≤ {} km) | {:.4} | {:.4} |", run.within_km(), c0.final_within, c1.final_within);
        let _ = writeln!(t, "| failed samples | {} | {} |", c0.failed, c1.failed);
    }
    if let Some(v) = r.verified {
        let _ = writeln!(t, "\n## Verification: {} fresh samples on each\n\n| | first guess | optimised |\n|---|---:|---:|", v.samples);
        let (a, b) = (&v.first_guess, &v.optimised);
        let _ = writeln!(t, "| Δv_D, m/s | {:.3} | {:.3} |", a.dv_deterministic_mps, b.dv_deterministic_mps);
        for k in 0..a.tcm_q99_mps.len().min(b.tcm_q99_mps.len()) {
            let _ = writeln!(t, "| Q(0.99) TCM{}, m/s | {:.3} | {:.3} |", k + 1, a.tcm_q99_mps[k], b.tcm_q99_mps[k]);
        }
        let ci = |s: &ArrivalSummary| {
            format!(
                "{:.3} [{:.3}, {:.3}]",
                s.dv_deterministic_stochastic_mps, s.dv_deterministic_stochastic_ci[0], s.dv_deterministic_stochastic_ci[1]
            )
        };
        let _ = writeln!(t, "| Δv_D+S, m/s [95 % CI] | {} | {} |", ci(&a.arrival), ci(&b.arrival));
        let p = |s: &ArrivalSummary| format!("{:.4} [{:.4}, {:.4}]", s.p_within, s.p_within_ci[0], s.p_within_ci[1]);
        let _ = writeln!(t, "| P(arrival ≤ {} km) [95 % CI] | {} | {} |", run.within_km(), p(&a.arrival), p(&b.arrival));
        let _ = writeln!(t, "| arrival distance p99, km | {:.3} | {:.3} |", a.arrival.distance_km.p99, b.arrival.distance_km.p99);
        let _ = writeln!(
            t,
            "\nReduction of Δv_D+S: {:.3} m/s [{:.3}, {:.3}] (paired bootstrap 95 %).",
            v.reduction_mps, v.reduction_ci[0], v.reduction_ci[1]
        );
    }
    t.push_str(&convergence(&r.done.outcome.entries, "m/s"));
    t
}
