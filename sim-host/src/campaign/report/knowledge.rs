//! The report's navigation knowledge: the table of each arc end (mean
//! NEES against its bounds, RMS error and 1σ per RTN axis, 1σ on the Earth
//! line of sight), and with the filter the knowledge and NEES over the
//! tracking schedule.

use super::{color, law_label};
use crate::campaign::figure::{figure, Series};
use crate::campaign::summary::{ArcKnowledge, HistoryPoint, LawSummary, Summary};
use plotters::style::{RGBColor, BLACK};
use std::fmt::Write as _;

/// The knowledge at one arc end as three cells: mean NEES [95 % bounds];
/// RMS error / mean 1σ, radial, along- and cross-track, km; 1σ on the
/// Earth line-of-sight, along and across axes, km and mm/s.
pub fn knowledge_cells(q: &ArcKnowledge) -> [String; 4] {
    let (e, s, l, v) = (q.err_rms_km, q.sigma_km, q.los_sigma_km, q.los_sigma_mps.map(|x| x * 1e3));
    [
        format!("{:.2} [{:.2}, {:.2}]", q.nees_mean, q.nees_bounds[0], q.nees_bounds[1]),
        format!("{:.2}/{:.2}, {:.2}/{:.2}, {:.2}/{:.2}", e[0], s[0], e[1], s[1], e[2], s[2]),
        format!("{:.2}, {:.1}, {:.1}", l[0], l[1], l[2]),
        format!("{:.3}, {:.3}, {:.3}", v[0], v[1], v[2]),
    ]
}

/// Column heads of [`knowledge_cells`], one unit each.
pub const KNOWLEDGE_HEADS: [&str; 4] = [
    "mean NEES [95 % bounds]",
    "RMS error / 1σ, km: R, T, N",
    "1σ, km: line of sight, along, across",
    "1σ, mm/s: line of sight, along, across",
];

/// Knowledge at each arc end ([`knowledge_cells`]) and the measurement counts.
pub(super) fn knowledge_table(s: &Summary) -> String {
    let [h0, h1, h2, h3] = KNOWLEDGE_HEADS;
    let mut t = format!("\n\n{:<16}{h0:<26}{h1:<48}{h2:<40}{h3}", "knowledge");
    for (k, l) in s.laws.iter().rev() {
        for (a, q) in l.knowledge.iter().enumerate() {
            let [nees, rtn, los_km, los_mmps] = knowledge_cells(q);
            let _ = write!(t, "\n{:<16}{nees:<26}{rtn:<48}{los_km:<40}{los_mmps}", format!("{} TCM {}:", law_label(k), a + 1));
        }
        let m = &l.tracking;
        let _ = write!(
            t,
            "\n{} measurements per sample: {:.1} used, {:.2} rejected; outliers planted {}, rejected {}, other rejections {}",
            law_label(k),
            m.used_mean,
            m.rejected_mean,
            m.outliers_planted,
            m.outliers_rejected,
            m.false_rejections
        );
    }
    t
}

/// Colours of the radial, along-track and cross-track axes.
const AXIS_COLORS: [RGBColor; 3] = [RGBColor(31, 119, 180), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];

/// `log₁₀ x`, NaN where `x` is not positive.
fn log10(x: f64) -> f64 {
    if x > 0.0 {
        x.log10()
    } else {
        f64::NAN
    }
}

/// `(day, log₁₀ f(point))` over the knowledge history, broken (a NaN
/// point) between OD arcs.
fn over_history(m: &crate::campaign::Manifest, points: &[HistoryPoint], f: impl Fn(&HistoryPoint) -> f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for (i, (e, p)) in m.history.iter().zip(points).enumerate() {
        if i > 0 && m.history[i - 1].arc != e.arc {
            out.push((f64::NAN, f64::NAN));
        }
        out.push((e.day, log10(f(p))));
    }
    out
}

/// The knowledge history of one law: RMS error (solid) and RMS 3σ
/// (dashed) per RTN axis over the timeline, position (`velocity` false,
/// km) or velocity (m/s), on a log₁₀ scale.
pub(super) fn knowledge_figure(s: &Summary, key: &str, l: &LawSummary, velocity: bool) -> String {
    let mut series = Vec::new();
    for (a, name) in ["R", "T", "N"].into_iter().enumerate() {
        type Triple = fn(&HistoryPoint) -> [f64; 3];
        let (err, sig): (Triple, Triple) = if velocity { (|p| p.err_rms_mps, |p| p.sigma_mps) } else { (|p| p.err_rms_km, |p| p.sigma_km) };
        let points = over_history(&s.campaign, &l.knowledge_history, |p| err(p)[a]);
        series.push(Series { name: format!("{name} RMS error"), color: AXIS_COLORS[a], points, dashed: false });
        let points = over_history(&s.campaign, &l.knowledge_history, |p| 3.0 * sig(p)[a]);
        series.push(Series { name: format!("{name} 3σ"), color: AXIS_COLORS[a], points, dashed: true });
    }
    let (what, unit) = if velocity { ("velocity", "m/s") } else { ("position", "km") };
    let y = format!("log₁₀ of the {what} error, {unit}");
    figure(&format!("{} {what} knowledge, RTN", law_label(key)), "days from the phase start, d", &y, &series, false, &[])
}

/// Mean NEES over the timeline for every law, with the 95 % bounds of a
/// consistent filter at each arc end (log₁₀ scale).
pub(super) fn nees_figure(s: &Summary) -> String {
    let m = &s.campaign;
    let mut series: Vec<Series> = s
        .laws
        .iter()
        .rev()
        .map(|(key, l)| Series {
            name: format!("{} mean NEES", law_label(key)),
            color: color(key),
            points: over_history(m, &l.knowledge_history, |p| p.nees_mean),
            dashed: false,
        })
        .collect();
    if let (Some(first), Some(last), Some(k)) =
        (m.history.first(), m.history.last(), s.laws.values().next().and_then(|l| l.knowledge.first()))
    {
        let [lo, hi] = k.nees_bounds.map(log10);
        let points = vec![(first.day, lo), (last.day, lo), (f64::NAN, f64::NAN), (first.day, hi), (last.day, hi)];
        series.push(Series { name: "95 % bounds, χ²(6N)/N".into(), color: BLACK, points, dashed: true });
    }
    let notes = if m.scenario.nav == crate::campaign::scenario::NavMode::Surrogate {
        vec!["With the OD surrogate the estimate and its covariance do not depend on the law.".to_string()]
    } else {
        Vec::new()
    };
    figure(
        "Filter consistency: mean NEES (6 if consistent)",
        "days from the phase start, d",
        "log₁₀ NEES (dimensionless)",
        &series,
        false,
        &notes,
    )
}
