//! The campaign report: `summary.json` and a self-contained
//! `report.html` (tables in the paper's layout, TG beside DG, and SVG
//! figures drawn with plotters): PDF and CDF of the stochastic Δv with
//! their kernel estimates and gamma fits, a histogram of every flyby
//! error (over the bulk of the sample, the count outside stated), the
//! dispersion at each flyby (the Earth–Moon kind: its transfer's cost and
//! arrival, `arrival`; the low-thrust kind: its propellant, `propellant`),
//! and with the filter the knowledge and NEES over
//! the timeline (`knowledge`). The figures themselves are
//! [`crate::campaign::figure`]'s.

use crate::campaign::figure::{figure, Series};
use crate::campaign::stats::{freedman_diaconis_bins, kde_cdf_reflected, kde_pdf_reflected, silverman, sorted, Cost, Spread};
use crate::campaign::store::Record;
use crate::campaign::summary::{GuidanceSummary, LawSummary, Summary, QUANTITIES};
use crate::campaign::{write_atomic, CampaignError, FlybyRow};
use plotters::style::RGBColor;

mod arrival;
mod knowledge;
mod propellant;

pub use knowledge::{knowledge_cells, KNOWLEDGE_HEADS};
use knowledge::{knowledge_figure, knowledge_table, nees_figure};
use std::fmt::Write as _;
use std::path::Path;

/// Write `summary.json` (if `with_summary`) and `report.html` into `dir`.
pub fn write(dir: &Path, s: &Summary, records: &[Record], with_summary: bool) -> Result<(), CampaignError> {
    if with_summary {
        write_atomic(&dir.join("summary.json"), s.to_json().as_bytes())?;
    }
    write_atomic(&dir.join("report.html"), html(s, records).as_bytes())
}

pub(crate) fn law_label(key: &str) -> &'static str {
    if key == "tg" {
        "TG"
    } else {
        "DG"
    }
}

pub(crate) fn color(key: &str) -> RGBColor {
    if key == "tg" {
        RGBColor(31, 119, 180)
    } else {
        RGBColor(214, 39, 40)
    }
}

/// `c` halfway to white.
pub(crate) fn light(c: RGBColor) -> RGBColor {
    let f = |v: u8| ((u16::from(v) + 255) / 2) as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// A row of the Δv table: its name and how to print it from a [`Cost`].
type CostRow = (&'static str, fn(&Cost) -> String);

/// The Δv table's rows, in the paper's order.
const COST_ROWS: [CostRow; 9] = [
    ("mean", |c| format!("{:.3}", c.mean)),
    ("σ", |c| format!("{:.3}", c.std)),
    ("50th percentile", |c| format!("{:.3}", c.p50)),
    ("95th percentile", |c| format!("{:.3}", c.p95)),
    ("95 % CI of the 95th (bootstrap)", |c| format!("[{:.3}, {:.3}]", c.p95_ci[0], c.p95_ci[1])),
    ("99th percentile", |c| format!("{:.3}", c.p99)),
    ("95 % CI of the 99th (bootstrap)", |c| format!("[{:.3}, {:.3}]", c.p99_ci[0], c.p99_ci[1])),
    ("KQE 95th / 99th", |c| format!("{:.3} / {:.3}", c.kqe_p95, c.kqe_p99)),
    ("gamma fit k, θ (m/s)", |c| c.gamma.map_or("—".into(), |g| format!("{:.3}, {:.3}", g.shape, g.scale))),
];

/// A row of the end-of-phase errors: its name and the spread it shows.
type FinalRow = (&'static str, fn(&LawSummary) -> &Spread);

/// The end-of-phase rows of the error table: at the tour's end, or at
/// the Earth–Moon kind's arrival on the quasi-halo.
fn final_rows(m: &crate::campaign::Manifest) -> [FinalRow; 2] {
    if m.arrival.is_some() {
        [("arrival distance to halo, km", |l| &l.final_position_error_km), ("arrival ‖HIM‖, m/s", |l| &l.final_velocity_error_mps)]
    } else if m.propellant.is_some() {
        [("rendezvous position, km", |l| &l.final_position_error_km), ("rendezvous velocity, m/s", |l| &l.final_velocity_error_mps)]
    } else {
        [("final position, km", |l| &l.final_position_error_km), ("final velocity, m/s", |l| &l.final_velocity_error_mps)]
    }
}

/// `"<event>.<quantity>"` and `" *"` if that quantity is a guidance target.
fn target_key(f: &FlybyRow, q: &str) -> (String, &'static str) {
    let targeted = (q == "altitude_km" && f.altitude_targeted) || (q == "latitude_deg" && f.latitude_targeted);
    (format!("{}.{q}", f.label), if targeted { " *" } else { "" })
}

/// The headline table as plain text (the CLI prints it).
pub fn text_table(s: &Summary) -> String {
    let mut t = String::new();
    let laws: Vec<(&String, &LawSummary)> = s.laws.iter().rev().collect();
    let _ = write!(t, "{:<34}", "stochastic Δv, m/s");
    for (k, _) in &laws {
        let _ = write!(t, "{:>28}", law_label(k));
    }
    for (name, f) in COST_ROWS {
        let _ = write!(t, "\n{name:<34}");
        for (_, l) in &laws {
            let _ = write!(t, "{:>28}", f(&l.dv_total_mps));
        }
    }
    let _ = write!(t, "\n{:<34}", "samples (failed)");
    for (_, l) in &laws {
        let _ = write!(t, "{:>28}", format!("{} ({})", l.samples, l.failed));
    }
    let _ = write!(t, "\n\n{:<34}", "error: mean ± σ [2.5, 97.5]");
    for (k, _) in &laws {
        let _ = write!(t, "{:>36}", law_label(k));
    }
    for f in &s.campaign.flybys {
        for q in ["altitude_km", "latitude_deg", "epoch_s"] {
            let (key, mark) = target_key(f, q);
            let _ = write!(t, "\n{:<34}", format!("{key}{mark}"));
            for (_, l) in &laws {
                let _ = write!(t, "{:>36}", l.targets.get(&key).map(spread_text).unwrap_or_default());
            }
        }
    }
    for (name, get) in final_rows(&s.campaign) {
        let _ = write!(t, "\n{name:<34}");
        for (_, l) in &laws {
            let _ = write!(t, "{:>36}", spread_text(get(l)));
        }
    }
    if !s.campaign.flybys.is_empty() {
        t.push_str("\n(* a guidance target)");
    }
    if let Some(p) = &s.paired {
        let _ = write!(
            t,
            "\npaired, {} samples: Δv_TG − Δv_DG = {:.3} ± {:.3} m/s; TG cheaper on {:.1} %",
            p.samples,
            p.dv_difference_mean_mps,
            p.dv_difference_std_mps,
            100.0 * p.tg_cheaper_fraction
        );
    }
    for (k, l) in &laws {
        let g = &l.guidance;
        let _ = write!(t, "\n{} guidance about the {}", law_label(k), g.linearisation);
        if g.solve == GuidanceSummary::MULTIPLE_SHOOTING {
            let _ = write!(
                t,
                " (multiple shooting): {} TCMs re-centred, {} stalled at a continuation stage, {} fall-backs {:?}; median merit per iteration {}",
                g.recentred_tcms,
                g.stalled_tcms,
                g.fallbacks,
                g.fallbacks_per_tcm,
                g.misses_text()
            );
        } else if g.passes > 0 {
            let _ = write!(
                t,
                " ({} passes at most): {} TCMs re-centred, {} partly, {} stalled, {} fall-backs {:?}; median largest miss per pass {}",
                g.passes,
                g.recentred_tcms,
                g.partly_recentred_tcms,
                g.stalled_tcms,
                g.fallbacks,
                g.fallbacks_per_tcm,
                g.misses_text()
            );
        }
    }
    t.push_str(&arrival::text(s));
    t.push_str(&propellant::text(s));
    t.push_str(&knowledge_table(s));
    t
}

fn spread_text(s: &Spread) -> String {
    format!("{:.3} ± {:.3} [{:.3}, {:.3}]", s.mean, s.std, s.p2_5, s.p97_5)
}

/// A histogram as a density step line over `bins` equal bins of `lo..hi`.
fn histogram(x: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<(f64, f64)> {
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &v in x {
        let k = ((v - lo) / w).floor();
        if k >= 0.0 && (k as usize) < bins {
            counts[k as usize] += 1;
        } else if v == hi {
            counts[bins - 1] += 1;
        }
    }
    let n = x.len().max(1) as f64;
    let mut pts = vec![(lo, 0.0)];
    for (k, c) in counts.iter().enumerate() {
        let d = *c as f64 / (n * w);
        pts.push((lo + k as f64 * w, d));
        pts.push((lo + (k + 1) as f64 * w, d));
    }
    pts.push((hi, 0.0));
    pts
}

/// The empirical CDF of the sorted sample `srt` as a step line.
fn empirical_cdf(name: String, color: RGBColor, srt: &[f64]) -> Series {
    let n = srt.len() as f64;
    Series {
        name,
        color,
        points: srt.iter().enumerate().flat_map(|(j, &v)| [(v, j as f64 / n), (v, (j + 1) as f64 / n)]).collect(),
        dashed: false,
    }
}

fn column<'r>(records: &'r [Record], law: &'r str, f: impl Fn(&Record) -> f64 + 'r) -> Vec<f64> {
    records.iter().filter(|r| r.error.is_empty() && r.law.name() == law).map(f).filter(|v| v.is_finite()).collect()
}

fn grid(n: usize, lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
}

/// The Δv figures: PDF (histogram, KDE, gamma), CDF (empirical, KDE,
/// gamma) and the tail, `log₁₀ (1 − F)` of the empirical distribution,
/// where the laws differ most. The KDE is reflected at zero (Δv is not
/// negative) and the histogram's bins follow Freedman–Diaconis.
fn dv_figures(s: &Summary, records: &[Record]) -> [String; 3] {
    let (mut pdf, mut cdf, mut tail) = (Vec::new(), Vec::new(), Vec::new());
    let all: Vec<f64> = s.laws.keys().flat_map(|k| column(records, k, |r| r.total_dv_mps)).collect();
    let hi = all.iter().copied().fold(0.0, f64::max) * 1.05 + 1e-9;
    let bins = freedman_diaconis_bins(&sorted(&all), 0.0, hi);
    for (key, l) in s.laws.iter().rev() {
        let x = column(records, key, |r| r.total_dv_mps);
        if x.is_empty() {
            continue;
        }
        let (c, name) = (color(key), law_label(key));
        let h = silverman(&x).max(hi * 1e-4);
        pdf.push(Series {
            name: format!("{name} histogram ({bins} bins)"),
            color: light(c),
            points: histogram(&x, 0.0, hi, bins),
            dashed: false,
        });
        pdf.push(Series {
            name: format!("{name} KDE, reflected at 0"),
            color: c,
            points: grid(300, 0.0, hi).map(|q| (q, kde_pdf_reflected(&x, h, q))).collect(),
            dashed: false,
        });
        let srt = sorted(&x);
        let n = srt.len() as f64;
        cdf.push(empirical_cdf(format!("{name} empirical"), c, &srt));
        cdf.push(Series {
            name: format!("{name} KDE, reflected at 0"),
            color: light(c),
            points: grid(300, 0.0, hi).map(|q| (q, kde_cdf_reflected(&x, h, q))).collect(),
            dashed: false,
        });
        // 1 − F after the j-th smallest, down to the last sample's 1/n.
        tail.push(Series {
            name: format!("{name} empirical"),
            color: c,
            points: srt
                .iter()
                .enumerate()
                .take(srt.len().saturating_sub(1))
                .map(|(j, &v)| (v, (1.0 - (j + 1) as f64 / n).log10()))
                .collect(),
            dashed: false,
        });
        if let Some(g) = l.dv_total_mps.gamma {
            let label = format!("{name} gamma k={:.2}, θ={:.2} m/s", g.shape, g.scale);
            pdf.push(Series {
                name: label.clone(),
                color: c,
                points: grid(300, hi * 1e-3, hi).map(|q| (q, g.pdf(q))).collect(),
                dashed: true,
            });
            cdf.push(Series { name: label.clone(), color: c, points: grid(300, 0.0, hi).map(|q| (q, g.cdf(q))).collect(), dashed: true });
            let floor = (1.0 / n).log10();
            tail.push(Series {
                name: label,
                color: c,
                points: grid(300, 0.0, hi).map(|q| (q, (1.0 - g.cdf(q)).max(1e-300).log10())).filter(|p| p.1 >= floor).collect(),
                dashed: true,
            });
        }
    }
    [
        figure("PDF of the stochastic Δv", "Σ‖Δv‖, m/s", "density, 1/(m/s)", &pdf, false, &[]),
        figure("CDF of the stochastic Δv", "Σ‖Δv‖, m/s", "probability (dimensionless)", &cdf, false, &[]),
        figure("Tail of the stochastic Δv: the share of samples above", "Σ‖Δv‖, m/s", "log₁₀ (1 − F) (dimensionless)", &tail, false, &[]),
    ]
}

/// A histogram of flyby `e`'s quantity `q` for every law.
fn error_histogram(s: &Summary, records: &[Record], e: usize, q: usize) -> String {
    let label = &s.campaign.flybys[e].label;
    let get = |r: &Record| r.flybys.get(e).map_or(f64::NAN, |v| v[q]);
    let cols: Vec<(&String, Vec<f64>)> = s.laws.keys().rev().map(|k| (k, column(records, k, get))).collect();
    let all: Vec<f64> = sorted(&cols.iter().flat_map(|(_, v)| v.iter().copied()).collect::<Vec<_>>());
    if all.is_empty() {
        return String::new();
    }
    let (lo, hi) = bulk(&all);
    let inside: Vec<f64> = all.iter().copied().filter(|&v| v >= lo && v <= hi).collect();
    let bins = freedman_diaconis_bins(&inside, lo, hi);
    let series: Vec<Series> = cols
        .iter()
        .map(|(k, v)| Series { name: law_label(k).into(), color: color(k), points: histogram(v, lo, hi, bins), dashed: false })
        .collect();
    let mut notes = before_any_tcm(s, e);
    let labelled: Vec<(&str, &[f64])> = cols.iter().map(|(k, v)| (law_label(k), v.as_slice())).collect();
    notes.extend(outside_note(&labelled, lo, hi));
    notes.push(format!("{bins} bins (Freedman–Diaconis)."));
    let (what, unit) = QUANTITY_LABELS[q];
    let title = format!("{label} C/A {what} error");
    figure(&title, &format!("C/A {what} error, {unit}"), &format!("density, 1/{unit}"), &series, false, &notes)
}

/// How many samples of each law lie outside `lo..=hi`, the laws with
/// none left out: `Outside the range shown: TG 3 of 1000, DG 1 of 1000.`
fn outside_note(laws: &[(&str, &[f64])], lo: f64, hi: f64) -> Option<String> {
    let counts: Vec<String> = laws
        .iter()
        .filter_map(|(law, v)| {
            let out = v.iter().filter(|&&x| x < lo || x > hi).count();
            (out > 0).then(|| format!("{law} {out} of {}", v.len()))
        })
        .collect();
    (!counts.is_empty()).then(|| format!("Outside the range shown: {}.", counts.join(", ")))
}

/// The note of a flyby that comes before the first TCM: every law flies
/// the same trajectory to it (ISO epochs of one format compare as text).
fn before_any_tcm(s: &Summary, e: usize) -> Vec<String> {
    let m = &s.campaign;
    match (m.flybys.get(e), m.timeline.first()) {
        (Some(f), Some(t)) if s.laws.len() > 1 && f.epoch_tdb < t.tcm_tdb => {
            vec![format!("No TCM comes before {}: the laws fly the same trajectory to it.", f.label)]
        }
        _ => Vec::new(),
    }
}

/// The name and unit of each flyby quantity ([`QUANTITIES`]) for a reader.
const QUANTITY_LABELS: [(&str, &str); 3] = [("epoch", "s"), ("altitude", "km"), ("latitude", "°")];

/// The range of a heavy-tailed sample's bulk: the quartiles widened by 3
/// interquartile ranges, within the data (Tukey's far-out fences); the
/// 0.5 and 99.5 % percentiles when the quartiles coincide.
fn bulk(sorted: &[f64]) -> (f64, f64) {
    use crate::campaign::stats::percentile;
    let (q1, q3) = (percentile(sorted, 0.25), percentile(sorted, 0.75));
    let (min, max) = (sorted.first().copied().unwrap_or(0.0), sorted.last().copied().unwrap_or(0.0));
    let (lo, hi) = if q3 > q1 {
        ((q1 - 3.0 * (q3 - q1)).max(min), (q3 + 3.0 * (q3 - q1)).min(max))
    } else {
        (percentile(sorted, 0.005), percentile(sorted, 0.995))
    };
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 1e-9, hi + 1e-9)
    }
}

/// Altitude error against C/A epoch error at flyby `e`.
fn dispersion(s: &Summary, records: &[Record], e: usize) -> String {
    let label = &s.campaign.flybys[e].label;
    let series: Vec<Series> = s
        .laws
        .keys()
        .rev()
        .map(|k| Series {
            name: law_label(k).into(),
            color: color(k),
            points: records
                .iter()
                .filter(|r| r.error.is_empty() && r.law.name() == k.as_str())
                .filter_map(|r| r.flybys.get(e).map(|v| (v[0], v[1])))
                .collect(),
            dashed: false,
        })
        .collect();
    figure(&format!("{label} dispersion at C/A"), "C/A epoch error, s", "C/A altitude error, km", &series, true, &before_any_tcm(s, e))
}

/// A kind's table: a column per law (`keys`), a row per line of `lines`
/// (each law's (name, value) lines, named by the first law's).
pub(crate) fn lines_table(keys: &[&String], lines: &[Vec<(String, String)>]) -> String {
    let mut h = String::from("<table><tr><th></th>");
    for k in keys {
        let _ = write!(h, "<th>{}</th>", law_label(k));
    }
    h.push_str("</tr>\n");
    for (i, (name, _)) in lines.first().map_or(&[][..], |v| &v[..]).iter().enumerate() {
        let _ = write!(h, "<tr><td>{}</td>", esc(name));
        for l in lines {
            let _ = write!(h, "<td>{}</td>", l.get(i).map_or(String::new(), |(_, v)| esc(v)));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    h
}

pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn html(s: &Summary, records: &[Record]) -> String {
    let m = &s.campaign;
    let sc = &m.scenario;
    let laws: Vec<(&String, &LawSummary)> = s.laws.iter().rev().collect();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{0}</title><style>\
body{{font-family:sans-serif;max-width:1180px;margin:auto;padding:1em}}table{{border-collapse:collapse;margin:1em 0}}\
td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}th{{background:#eee}}td:first-child{{text-align:left}}\
.figs{{display:flex;flex-wrap:wrap;gap:8px}}</style></head><body>\n<h1>{0}</h1>\n\
<p>{1} samples per law, seed {2}, campaign {3}. Errors (1σ): initial {4} km, {5} m/s; deterministic maneuvers {6} %, {7}°; OD {8} km / {9} m/s \
along the Earth line of sight, {10} km / {11} m/s across it; TCM execution {12} %, {13}°.</p>\n",
        esc(&sc.name),
        sc.samples,
        sc.seed,
        m.fingerprint,
        sc.errors.initial_position_km,
        sc.errors.initial_velocity_mps,
        sc.errors.eu1_magnitude_pct,
        sc.errors.eu1_pointing_deg,
        sc.errors.od_radial_km,
        sc.errors.od_radial_mps,
        sc.errors.od_transverse_km,
        sc.errors.od_transverse_mps,
        sc.errors.tcm_magnitude_pct,
        sc.errors.tcm_pointing_deg,
    );
    if !m.ephemeris.is_empty() {
        let _ = writeln!(h, "<p>Ephemeris: {}.</p>", esc(&m.ephemeris));
    }
    h.push_str("<h2>Navigation timeline</h2>\n<table><tr><th>TCM</th><th>OD arc start</th><th>cut-off</th><th>TCM epoch (TDB)</th><th>before</th></tr>\n");
    for (k, t) in m.timeline.iter().enumerate() {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            k + 1,
            t.od_start_tdb,
            t.od_end_tdb,
            t.tcm_tdb,
            t.before
        );
    }
    h.push_str("</table>\n<h2>Stochastic Δv (m/s)</h2>\n<table><tr><th></th>");
    for (k, l) in &laws {
        let _ = write!(h, "<th>{} ({} samples, {} failed)</th>", law_label(k), l.samples, l.failed);
    }
    h.push_str("</tr>\n");
    for (name, f) in COST_ROWS {
        let _ = write!(h, "<tr><td>{name}</td>");
        for (_, l) in &laws {
            let _ = write!(h, "<td>{}</td>", f(&l.dv_total_mps));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n<h3>Per TCM (m/s): mean, σ, 95th percentile</h3>\n<table><tr><th>TCM</th><th>epoch</th>");
    for (k, _) in &laws {
        let _ = write!(h, "<th>{}</th>", law_label(k));
    }
    h.push_str("</tr>\n");
    for (i, t) in m.timeline.iter().enumerate() {
        let _ = write!(h, "<tr><td>{}</td><td>{}</td>", i + 1, t.tcm_tdb);
        for (_, l) in &laws {
            let _ = write!(
                h,
                "<td>{}</td>",
                l.dv_per_tcm_mps.get(i).map_or(String::new(), |c| format!("{:.3}, {:.3}, {:.3}", c.mean, c.std, c.p95))
            );
        }
        h.push_str("</tr>\n");
    }
    let errors_at = if m.flybys.is_empty() { "Errors at the arrival" } else { "Flyby errors" };
    let _ =
        write!(h, "</table>\n<h2>{errors_at}: mean, σ, [2.5, 97.5] percentile interval</h2>\n<table><tr><th>quantity (* targeted)</th>");
    for (k, _) in &laws {
        let _ = write!(h, "<th>{} mean</th><th>σ</th><th>[2.5, 97.5]</th>", law_label(k));
    }
    h.push_str("</tr>\n");
    for f in &m.flybys {
        for q in QUANTITIES {
            let (key, mark) = target_key(f, q);
            let _ = write!(h, "<tr><td>{key}{mark}</td>");
            for (_, l) in &laws {
                match l.targets.get(&key) {
                    Some(v) => {
                        let _ = write!(h, "<td>{:.4}</td><td>{:.4}</td><td>[{:.4}, {:.4}]</td>", v.mean, v.std, v.p2_5, v.p97_5);
                    }
                    None => h.push_str("<td></td><td></td><td></td>"),
                }
            }
            h.push_str("</tr>\n");
        }
    }
    for (name, get) in final_rows(m) {
        let _ = write!(h, "<tr><td>{name}</td>");
        for (_, l) in &laws {
            let v = get(l);
            let _ = write!(h, "<td>{:.3}</td><td>{:.3}</td><td>[{:.3}, {:.3}]</td>", v.mean, v.std, v.p2_5, v.p97_5);
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    if let Some(p) = &s.paired {
        let _ = writeln!(
            h,
            "<p>Paired on {} common samples: Δv<sub>TG</sub> − Δv<sub>DG</sub> = {:.3} ± {:.3} m/s; TG cheaper on {:.1} % of them.</p>",
            p.samples,
            p.dv_difference_mean_mps,
            p.dv_difference_std_mps,
            100.0 * p.tg_cheaper_fraction
        );
    }
    for l in s.laws.values() {
        for f in &l.failures {
            let _ = writeln!(h, "<p>failed: {}</p>", esc(f));
        }
    }
    h.push_str(&guidance_section(&laws));
    let [pdf, cdf, tail] = dv_figures(s, records);
    let _ = write!(h, "<h2>Stochastic Δv</h2>\n<div class=\"figs\">{pdf}{cdf}{tail}</div>\n");
    h.push_str(&arrival::html(s, records));
    h.push_str(&propellant::html(s, records));
    if !m.flybys.is_empty() {
        h.push_str("<h2>Flyby errors</h2>\n<div class=\"figs\">");
        for e in 0..m.flybys.len() {
            for q in 0..QUANTITIES.len() {
                h.push_str(&error_histogram(s, records, e, q));
            }
        }
        h.push_str("</div>\n<h2>Dispersion at each flyby</h2>\n<div class=\"figs\">");
        for e in 0..m.flybys.len() {
            h.push_str(&dispersion(s, records, e));
        }
        h.push_str("</div>\n");
    }
    h.push_str("<h2>Navigation knowledge at each cut-off</h2>\n<p>The estimate handed to guidance (the surrogate's, or the filter's) against the truth: mean NEES against the 95 % bounds of a consistent estimate, RMS error / mean 1σ per RTN axis, and 1σ on the Earth line-of-sight axes (the surrogate's frame).</p>\n<table><tr><th>arc</th>");
    for (k, _) in &laws {
        for head in KNOWLEDGE_HEADS {
            let _ = write!(h, "<th>{} {head}</th>", law_label(k));
        }
    }
    h.push_str("</tr>\n");
    for a in 0..m.tcms {
        let _ = write!(h, "<tr><td>{}</td>", a + 1);
        for (_, l) in &laws {
            let cells = l.knowledge.get(a).map_or_else(|| core::array::from_fn(|_| String::new()), knowledge_cells);
            for c in cells {
                let _ = write!(h, "<td>{}</td>", esc(&c));
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n<div class=\"figs\">");
    if !m.history.is_empty() {
        h.push_str("</div>\n<h2>Navigation knowledge over the timeline (filter in the loop)</h2>\n<p>After each tracking slot: the RMS over the samples of the estimate's true error and of the filter's 1σ × 3, radial / along-track / cross-track of the nominal; a consistent filter has its error inside 3σ and a mean NEES inside the bounds.</p>\n<div class=\"figs\">");
        h.push_str(&nees_figure(s));
        for (key, l) in &laws {
            h.push_str(&knowledge_figure(s, key, l, false));
            h.push_str(&knowledge_figure(s, key, l, true));
        }
    }
    h.push_str("</div>\n<p>Per-sample data: <code>samples/part-*.parquet</code>; <code>scripts/campaign_figures.py</code> redraws these figures with pandas and matplotlib.</p>\n</body></html>\n");
    h
}

/// What each law was linearised about; with re-centred guidance the
/// fall-backs and the reference's misses after each ground pass.
fn guidance_section(laws: &[(&String, &crate::campaign::summary::LawSummary)]) -> String {
    let mut h = String::from("<h2>Guidance linearisation</h2>\n<table><tr><th>law</th><th>about</th><th>ground solve</th><th>TCMs re-centred</th><th>partly (a flyby unreached, its rows nominal)</th><th>stalled (single shooting: the best pass before a diverging one; multiple: a continuation stage short of the deviation)</th><th>fall-backs (nominal rows)</th><th>median miss per pass or iteration</th></tr>\n");
    for (k, l) in laws {
        let g = &l.guidance;
        let solve = if g.solve == GuidanceSummary::MULTIPLE_SHOOTING {
            "multiple shooting".to_string()
        } else if g.passes > 0 {
            format!("{} passes at most", g.passes)
        } else {
            "none".to_string()
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} {:?}</td><td>{}</td></tr>",
            law_label(k),
            g.linearisation,
            solve,
            g.recentred_tcms,
            g.partly_recentred_tcms,
            g.stalled_tcms,
            g.fallbacks,
            g.fallbacks_per_tcm,
            g.misses_text()
        );
    }
    h.push_str("</table>\n<p>Misses: TG by single shooting, the largest row miss in row tolerances (1 km of altitude, 0.01° of latitude, 16 km²/s of trigger); TG by multiple shooting, the merit (the larger of the largest continuity defect, in 10 m and 1 cm/s, and the rows' weighted norm, in their tolerances); DG, the position miss at the next guidance epoch, km. A fall-back flies the plan's nominal rows for that TCM.</p>\n");
    for (_, l) in laws {
        for r in &l.guidance.notes {
            let _ = writeln!(h, "<p>guidance: {}</p>", esc(r));
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::outside_note;

    #[test]
    fn the_outside_note_counts_each_law_and_names_only_those_outside() {
        let tg = [-50.0, -1.0, 0.0, 2.0, 90.0, 120.0];
        let dg = [-1.0, 0.5, 1.0];
        assert_eq!(outside_note(&[("TG", &tg), ("DG", &dg)], -10.0, 10.0).as_deref(), Some("Outside the range shown: TG 3 of 6."));
        assert_eq!(
            outside_note(&[("TG", &tg), ("DG", &dg)], -0.5, 10.0).as_deref(),
            Some("Outside the range shown: TG 4 of 6, DG 1 of 3.")
        );
        assert_eq!(outside_note(&[("DG", &dg)], -1.0, 1.0), None);
    }
}
