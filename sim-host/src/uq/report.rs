//! The run's files: `uq.json` (the [`UqResult`]) and `uq.html`, its
//! tables and the CDFs of the sampled surrogate over the Monte Carlo ones.

use crate::campaign::figure::{figure, Series};
use crate::campaign::report::{color, esc, law_label, light};
use crate::campaign::stats::{percentile, sorted};
use crate::campaign::store::Record;
use crate::campaign::{write_atomic, CampaignError};
use crate::uq::run::{Fitted, UqResult, COMPONENTS};
use plotters::style::RGBColor;
use std::fmt::Write as _;
use std::path::Path;

/// The outputs drawn as CDFs.
pub const FIGURES: [&str; 3] = ["dv_total_mps", "6E1.latitude_deg", "7E2.altitude_km"];

/// An empirical CDF of `x` as at most 400 steps, inside `[lo, hi]`.
fn cdf(x: &[f64], (lo, hi): (f64, f64)) -> Vec<(f64, f64)> {
    let s = sorted(x);
    let n = s.len();
    let step = n.div_ceil(400).max(1);
    (0..n)
        .step_by(step)
        .chain([n.saturating_sub(1)])
        .map(|j| (s[j], (j + 1) as f64 / n as f64))
        .filter(|(v, _)| *v >= lo && *v <= hi)
        .collect()
}

/// The 0.5 % and 99.5 % points of every sample drawn: the tails of a few
/// failed re-centrings would otherwise flatten the curves.
fn window(all: &[&[f64]]) -> (f64, f64) {
    let s = sorted(&all.iter().flat_map(|x| x.iter().copied()).filter(|v| v.is_finite()).collect::<Vec<_>>());
    (percentile(&s, 0.005), percentile(&s, 0.995))
}

/// Write `uq.json` and `uq.html` into `dir`; `names` are the sampled
/// columns' ([`crate::uq::run::sampled_names`]), `mc` the Monte Carlo
/// campaign compared with, if any.
pub fn write(dir: &Path, f: &Fitted, names: &[String], mc: Option<&[Record]>) -> Result<(), CampaignError> {
    let json = serde_json::to_string_pretty(&f.result).unwrap_or_default();
    write_atomic(&dir.join("uq.json"), json.as_bytes())?;
    write_atomic(&dir.join("uq.html"), html(f, names, mc).as_bytes())
}

fn html(f: &Fitted, names: &[String], mc: Option<&[Record]>) -> String {
    let r: &UqResult = &f.result;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{0} — {1}</title><style>\
body{{font-family:sans-serif;max-width:1180px;margin:auto;padding:1em}}table{{border-collapse:collapse;margin:1em 0}}\
td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}th{{background:#eee}}td:first-child{{text-align:left}}\
.figs{{display:flex;flex-wrap:wrap;gap:8px}}</style></head><body>\n<h1>{0}: {1}</h1>\n\
<p>Polynomial chaos of total order {2} in {3} standard-normal inputs ({4}), {5} terms, {6} flights per law; \
the surrogate sampled {7} times (seed {8}).</p>\n",
        esc(&r.scenario),
        r.method.name(),
        r.order,
        r.inputs.len(),
        esc(&r.inputs.join(", ")),
        r.terms,
        r.flights,
        r.draws,
        r.seed
    );
    if let Some(rule) = &r.rule {
        let _ = writeln!(
            h,
            "<p>CUT radii {}; weights {}; largest moment residual over every monomial up to its degree {:.2e}.</p>",
            rule.radii.iter().map(|x| format!("{x:.6}")).collect::<Vec<_>>().join(", "),
            rule.weights.iter().map(|x| format!("{x:.6e}")).collect::<Vec<_>>().join(", "),
            rule.moment_residual
        );
    }
    for (law, c) in &r.condition {
        let _ = writeln!(h, "<p>{}: condition number of the regression matrix {c:.3e}.</p>", law_label(law));
    }
    h.push_str("<h2>Statistics</h2>\n<p>PCE: mean c<sub>0</sub> and σ from the coefficients, percentiles from the sampled surrogate. Against Monte Carlo: the truth from every sample, and the ratio of the PCE's error to the RMS error of Monte Carlo with as many flights (disjoint blocks, each against the other samples); below 1 the PCE is the better use of the flights. σ unexplained: the share of the output’s σ over the flights left in the fit’s residuals, near 0 for a response the basis follows. (Columns a run has no figure for are left out: Monte Carlo's without <code>--against</code>.)</p>\n<table><tr><th>law</th><th>output</th><th>mean</th><th>σ</th><th>p95</th><th>KQE p95</th>");
    let every = || r.laws.values().flatten();
    let (with_mc, with_unexplained) = (every().any(|o| o.against.is_some()), every().any(|o| o.unexplained.is_some()));
    if with_mc {
        h.push_str("<th>MC mean</th><th>MC σ</th><th>MC p95</th><th>ratio mean</th><th>ratio σ</th><th>ratio p95</th><th>ratio KQE</th>");
    }
    h.push_str("<th>σ share per order</th>");
    if with_unexplained {
        h.push_str("<th>σ unexplained</th>");
    }
    h.push_str("</tr>\n");
    for (law, rows) in &r.laws {
        for o in rows {
            let p = o.pce;
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td>",
                law_label(law),
                esc(&o.name),
                p.mean,
                p.std,
                p.p95,
                p.kqe95
            );
            match (&o.against, with_mc) {
                (Some(a), _) => {
                    let _ = write!(
                        h,
                        "<td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td>",
                        a.truth.mean, a.truth.std, a.truth.p95, a.ratio.mean, a.ratio.std, a.ratio.p95, a.ratio.kqe95
                    );
                }
                (None, true) => h.push_str(&"<td>—</td>".repeat(7)),
                (None, false) => {}
            }
            let decay = if o.decay.is_empty() {
                "—".to_string()
            } else {
                o.decay.iter().map(|d| format!("{d:.3}")).collect::<Vec<_>>().join(" ")
            };
            let _ = write!(h, "<td>{decay}</td>");
            if with_unexplained {
                let _ = write!(h, "<td>{}</td>", o.unexplained.map_or("—".to_string(), |u| format!("{u:.3}")));
            }
            h.push_str("</tr>\n");
        }
    }
    h.push_str("</table>\n<h2>Distributions</h2>\n<div class=\"figs\">");
    for name in FIGURES {
        let Some(k) = names.iter().position(|n| n == name) else { continue };
        let from_components = names.iter().position(|n| *n == format!("{name}{COMPONENTS}")).unwrap_or(usize::MAX);
        let mut curves: Vec<(String, RGBColor, Vec<f64>, bool)> = Vec::new();
        for (law, cols) in &f.sampled {
            let c = color(law);
            if let Some(col) = cols.get(k) {
                curves.push((format!("{} PCE", law_label(law)), c, col.clone(), true));
            }
            if let Some(col) = cols.get(from_components) {
                curves.push((format!("{} PCE{COMPONENTS}", law_label(law)), light(c), col.clone(), true));
            }
            if let Some(recs) = mc {
                let x: Vec<f64> = recs
                    .iter()
                    .filter(|r| r.error.is_empty() && r.law.name() == law)
                    .filter_map(|r| crate::uq::run::record_outputs(r).get(k).copied())
                    .filter(|v| v.is_finite())
                    .collect();
                if !x.is_empty() {
                    curves.push((format!("{} Monte Carlo ({})", law_label(law), x.len()), light(c), x, false));
                }
            }
        }
        let w = window(&curves.iter().map(|c| &c.2[..]).collect::<Vec<_>>());
        let series: Vec<Series> =
            curves.into_iter().map(|(name, color, x, dashed)| Series { name, color, points: cdf(&x, w), dashed }).collect();
        let note = ["0.5–99.5 % of all samples shown".to_string()];
        h.push_str(&figure(&format!("CDF of {name}"), name, "probability (dimensionless)", &series, false, &note));
    }
    h.push_str("</div>\n</body></html>\n");
    h
}
