//! Campaigns side by side: the summaries of several campaign directories
//! (typically the same scenario flown with the OD surrogate and with the
//! filter in the loop) in one table, a column per campaign and law: the
//! stochastic Δv, the targeted flyby errors, the end-of-phase error, and
//! the knowledge at each arc end ([`knowledge_cells`]). As text (the CLI prints it) and as a
//! self-contained `compare.html`.

use crate::campaign::report::{knowledge_cells, KNOWLEDGE_HEADS};
use crate::campaign::summary::{GuidanceSummary, LawSummary, Summary};
use std::fmt::Write as _;

/// One compared campaign: a label and its summary.
pub struct Compared {
    /// Column label, e.g. the directory and its navigation.
    pub label: String,
    /// Its `summary.json`.
    pub summary: Summary,
}

/// A table: column headers, then rows of (label, a cell per column).
struct Table {
    columns: Vec<String>,
    rows: Vec<(String, Vec<String>)>,
}

type Cell = dyn Fn(&Summary, &LawSummary) -> String;

impl Table {
    fn new(c: &[Compared]) -> Table {
        let columns =
            c.iter().flat_map(|x| x.summary.laws.keys().rev().map(move |k| format!("{} {}", x.label, k.to_uppercase()))).collect();
        Table { columns, rows: Vec::new() }
    }

    fn row(&mut self, c: &[Compared], label: impl Into<String>, cell: &Cell) {
        let cells = c.iter().flat_map(|x| x.summary.laws.values().rev().map(|l| cell(&x.summary, l))).collect();
        self.rows.push((label.into(), cells));
    }

    fn text(&self) -> String {
        let w = self.columns.iter().chain(self.rows.iter().flat_map(|r| r.1.iter())).map(|s| s.chars().count()).max().unwrap_or(0) + 2;
        let lw = self.rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0) + 2;
        let pad = |s: &str, n: usize| format!("{}{s}", " ".repeat(n.saturating_sub(s.chars().count())));
        let mut t = " ".repeat(lw);
        for c in &self.columns {
            t.push_str(&pad(c, w));
        }
        for (label, cells) in &self.rows {
            let _ = write!(t, "\n{label}{}", " ".repeat(lw.saturating_sub(label.chars().count())));
            for c in cells {
                t.push_str(&pad(c, w));
            }
        }
        t
    }

    fn html(&self) -> String {
        let mut h = String::from("<table><tr><th></th>");
        for c in &self.columns {
            let _ = write!(h, "<th>{}</th>", esc(c));
        }
        h.push_str("</tr>\n");
        for (label, cells) in &self.rows {
            let _ = write!(h, "<tr><td>{}</td>", esc(label));
            for c in cells {
                let _ = write!(h, "<td>{}</td>", esc(c));
            }
            h.push_str("</tr>\n");
        }
        h + "</table>\n"
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn table(c: &[Compared]) -> Table {
    let mut t = Table::new(c);
    t.row(c, "navigation", &|s, _| s.campaign.scenario.nav.name().into());
    t.row(c, "guidance linearised about", &|_, l| {
        let g = &l.guidance;
        if g.passes == 0 {
            g.linearisation.clone()
        } else if g.solve == GuidanceSummary::MULTIPLE_SHOOTING {
            format!("{} (multiple shooting; {} fall-backs, {} stalled)", g.linearisation, g.fallbacks, g.stalled_tcms)
        } else {
            format!(
                "{} (≤ {} passes; {} fall-backs, {} partly, {} stalled)",
                g.linearisation, g.passes, g.fallbacks, g.partly_recentred_tcms, g.stalled_tcms
            )
        }
    });
    t.row(c, "samples (failed)", &|_, l| format!("{} ({})", l.samples, l.failed));
    t.row(c, "Δv mean ± σ, m/s", &|_, l| format!("{:.2} ± {:.2}", l.dv_total_mps.mean, l.dv_total_mps.std));
    t.row(c, "Δv 50th percentile, m/s", &|_, l| format!("{:.2}", l.dv_total_mps.p50));
    t.row(c, "Δv 95th [95 % CI], m/s", &|_, l| {
        let d = &l.dv_total_mps;
        format!("{:.1} [{:.1}, {:.1}]", d.p95, d.p95_ci[0], d.p95_ci[1])
    });
    t.row(c, "Δv 99th percentile, m/s", &|_, l| format!("{:.2}", l.dv_total_mps.p99));
    let tcms = c.iter().flat_map(|x| x.summary.laws.values().map(|l| l.dv_per_tcm_mps.len())).max().unwrap_or(0);
    for k in 0..tcms {
        t.row(c, format!("TCM {} 95th percentile, m/s", k + 1), &move |_, l| {
            l.dv_per_tcm_mps.get(k).map_or("-".into(), |d| format!("{:.2}", d.p95))
        });
    }
    // The targeted quantities of the first campaign, in flyby order.
    let first = c.first().map(|x| &x.summary.campaign);
    for f in first.map(|m| m.flybys.as_slice()).unwrap_or_default() {
        for (q, on) in [("altitude_km", f.altitude_targeted), ("latitude_deg", f.latitude_targeted)] {
            if on {
                let key = format!("{}.{q}", f.label);
                let k = key.clone();
                t.row(c, format!("{key} mean ± σ"), &move |_, l| {
                    l.targets.get(&k).map_or("—".into(), |v| format!("{:.3} ± {:.3}", v.mean, v.std))
                });
            }
        }
    }
    t.row(c, "final position error, km", &|_, l| format!("{:.1} ± {:.1}", l.final_position_error_km.mean, l.final_position_error_km.std));
    let arcs = c.iter().map(|x| x.summary.campaign.tcms).max().unwrap_or(0);
    for a in 0..arcs {
        for (cell, head) in KNOWLEDGE_HEADS.iter().enumerate() {
            t.row(c, format!("arc {} {head}", a + 1), &move |_, l| {
                l.knowledge.get(a).map_or("—".into(), |k| knowledge_cells(k)[cell].clone())
            });
        }
    }
    t.row(c, "measurements used / rejected per sample", &|_, l| format!("{:.1} / {:.2}", l.tracking.used_mean, l.tracking.rejected_mean));
    t
}

/// The side-by-side table as text.
pub fn text(c: &[Compared]) -> String {
    table(c).text()
}

/// What each campaign after the first differs from it in (samples, seed,
/// scenario settings), one line each; empty when they agree. A reader
/// must know that 20 samples stand beside 100, or that the seeds differ.
pub fn differences(c: &[Compared]) -> Vec<String> {
    let Some(first) = c.first() else { return Vec::new() };
    let json = |x: &Compared| serde_json::to_value(&x.summary.campaign.scenario).unwrap_or_default();
    c.iter()
        .skip(1)
        .filter_map(|x| {
            let mut d = Vec::new();
            super::differences(&json(first), &json(x), "", &mut d);
            (!d.is_empty()).then(|| format!("{} differs from {} in {}", x.label, first.label, d.join(", ")))
        })
        .collect()
}

/// The side-by-side table as a self-contained HTML page.
pub fn html(c: &[Compared]) -> String {
    let mut h = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Campaigns side by side</title><style>\
body{font-family:sans-serif;max-width:1400px;margin:auto;padding:1em}table{border-collapse:collapse;margin:1em 0}\
td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}td:first-child{text-align:left}\
</style></head><body>\n<h1>Campaigns side by side</h1>\n<ul>\n",
    );
    for x in c {
        let m = &x.summary.campaign;
        let _ = writeln!(
            h,
            "<li>{}: {} ({}), {} samples, seed {}, campaign {}</li>",
            esc(&x.label),
            esc(&m.scenario.name),
            m.scenario.nav.name(),
            m.scenario.samples,
            m.scenario.seed,
            m.fingerprint
        );
    }
    h.push_str("</ul>\n");
    for d in differences(c) {
        let _ = writeln!(h, "<p><b>Note:</b> {}</p>", esc(&d));
    }
    h.push_str("<p>Knowledge rows: RMS over the samples of the estimate's true error at each arc end and the mean 1σ of its covariance (the surrogate's own covariance, or the filter's), per radial / along / cross-track axis, and the 1σ on the Earth line-of-sight axes; NEES of a consistent filter lies in its bounds.</p>\n");
    h.push_str(&table(c).html());
    h + "</body></html>\n"
}
