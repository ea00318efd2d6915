//! The report's section of the low-thrust kind: the propellant as the
//! thesis counts it (the deterministic, the design's and the nominal
//! impulses'; the stochastic, the cold gas of the TCMs' corrections, with
//! its kernel quantiles and bootstrap intervals; the total), the arrival's
//! dispersion, and the figures: the CDF of the stochastic propellant and
//! each TCM's mean and 95th percentile along the transfer.

use super::{color, column, empirical_cdf, law_label, lines_table};
use crate::campaign::figure::{figure, Series};
use crate::campaign::stats::sorted;
use crate::campaign::store::Record;
use crate::campaign::summary::{LawSummary, PropellantSummary, Summary};
use crate::campaign::PropellantRow;
use std::fmt::Write as _;

/// The lines: (name, value).
fn lines(row: &PropellantRow, l: &LawSummary, p: &PropellantSummary) -> Vec<(String, String)> {
    let c = &p.stochastic_kg;
    vec![
        ("design (electric), kg".into(), format!("{:.4}", row.design_kg)),
        ("nominal impulses (cold gas), kg".into(), format!("{:.5}", row.impulses_kg)),
        ("deterministic, kg".into(), format!("{:.4}", p.deterministic_kg)),
        (
            "stochastic mean ± σ [95 % CI], kg".into(),
            format!("{:.4} ± {:.4} [{:.4}, {:.4}]", c.mean, c.std, p.stochastic_mean_ci[0], p.stochastic_mean_ci[1]),
        ),
        ("stochastic p95 [95 % CI], kg".into(), format!("{:.4} [{:.4}, {:.4}]", c.p95, c.p95_ci[0], c.p95_ci[1])),
        (
            "stochastic KQE 95 % / 99 % [95 % CIs], kg".into(),
            format!(
                "{:.4} [{:.4}, {:.4}] / {:.4} [{:.4}, {:.4}]",
                c.kqe_p95,
                p.stochastic_kqe_ci[0][0],
                p.stochastic_kqe_ci[0][1],
                c.kqe_p99,
                p.stochastic_kqe_ci[1][0],
                p.stochastic_kqe_ci[1][1]
            ),
        ),
        ("stochastic / deterministic".into(), format!("{:.1} %", 100.0 * p.stochastic_fraction)),
        (
            "process noise in flight: rms δv, m/s (its cold gas, kg)".into(),
            format!("{:.3} ({:.4})", row.noise_velocity_rms_mps, row.noise_floor_kg),
        ),
        ("total [95 % CI], kg".into(), format!("{:.4} [{:.4}, {:.4}]", p.total_kg, p.total_ci[0], p.total_ci[1])),
        ("TCM corrections Σ‖Δv‖ mean ± σ, m/s".into(), format!("{:.3} ± {:.3}", l.dv_total_mps.mean, l.dv_total_mps.std)),
        (
            "arrival: position, km / velocity, m/s (mean ± σ)".into(),
            format!(
                "{:.1} ± {:.1} / {:.3} ± {:.3}",
                l.final_position_error_km.mean,
                l.final_position_error_km.std,
                l.final_velocity_error_mps.mean,
                l.final_velocity_error_mps.std
            ),
        ),
    ]
}

/// The section as plain text, for the CLI's table; empty for other kinds.
pub fn text(s: &Summary) -> String {
    let Some(row) = &s.campaign.propellant else { return String::new() };
    let mut t = format!(
        "\n\nlow-thrust transfer: departure {}, rendezvous {} after {:.2} d; cold gas at Isp {} s",
        row.departure_tdb, row.arrival_tdb, row.time_of_flight_d, row.cold_gas_isp_s
    );
    for (k, l) in s.laws.iter().rev() {
        let Some(p) = &l.propellant else { continue };
        for (name, value) in lines(row, l, p) {
            let _ = write!(t, "\n{} {name:<48}{value:>56}", law_label(k));
        }
    }
    t
}

/// The section in HTML (table and figures); empty for other kinds.
pub fn html(s: &Summary, records: &[Record]) -> String {
    let Some(row) = &s.campaign.propellant else { return String::new() };
    let mut h = format!(
        "<h2>Propellant</h2>\n<p>Departure {}, rendezvous {} after {:.2} d. Deterministic: the design's electric propellant and the cold gas of the nominal impulses (the nominal as flown re-aimed at each TCM); stochastic: the cold gas (Isp {} s, Tsiolkovsky) of the TCMs' corrections, from the truth's mass at each burn.</p>\n",
        row.departure_tdb, row.arrival_tdb, row.time_of_flight_d, row.cold_gas_isp_s
    );
    let laws: Vec<(&String, &LawSummary)> = s.laws.iter().rev().filter(|(_, l)| l.propellant.is_some()).collect();
    let table: Vec<Vec<(String, String)>> = laws.iter().filter_map(|(_, l)| l.propellant.as_ref().map(|p| lines(row, l, p))).collect();
    h.push_str(&lines_table(&laws.iter().map(|(k, _)| *k).collect::<Vec<_>>(), &table));
    h.push_str("<div class=\"figs\">");
    let (mut cdf, mut per_tcm) = (Vec::new(), Vec::new());
    for (key, l) in &laws {
        let c = color(key);
        let name = law_label(key);
        let kg = column(records, key, |r| r.propellant.map_or(f64::NAN, |p| p.stochastic_kg));
        cdf.push(empirical_cdf(format!("{name} stochastic propellant"), c, &sorted(&kg)));
        let days: Vec<f64> = s
            .campaign
            .timeline
            .iter()
            .map(|t| crate::physics::time::parse_epoch(&t.tcm_tdb).map_or(f64::NAN, |e| e.0))
            .map(|t| (t - crate::physics::time::parse_epoch(&row.departure_tdb).map_or(f64::NAN, |e| e.0)) / 86_400.0)
            .collect();
        let points = |f: fn(&crate::campaign::stats::Cost) -> f64| days.iter().zip(&l.dv_per_tcm_mps).map(|(d, c)| (*d, f(c))).collect();
        per_tcm.push(Series { name: format!("{name} mean ‖TCM‖"), color: c, points: points(|c| c.mean), dashed: false });
        per_tcm.push(Series { name: format!("{name} p95 ‖TCM‖"), color: c, points: points(|c| c.p95), dashed: true });
    }
    h.push_str(&figure("CDF of the stochastic propellant", "cold gas, kg", "probability (dimensionless)", &cdf, false, &[]));
    h.push_str(&figure("The TCMs along the transfer", "TCM epoch, days from departure", "‖Δv‖, m/s", &per_tcm, false, &[]));
    h.push_str("</div>\n");
    h
}
