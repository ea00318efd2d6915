//! The report's section of the Earth–Moon kind: the transfer's cost as the
//! thesis's Problem 1 counts it (the SMIM and the HIM of the nominal, each
//! TCM's 99 % quantile, their sum `Δv_D+S`), the arrival on the quasi-halo
//! (its distance and `P(distance ≤ within_km)`, the HIM flown), and the
//! figures: the CDFs of each TCM and of the HIM, the CDF of the arrival
//! distance against its limit, and the arrival's dispersion on the
//! synodic axes.

use super::{color, column, empirical_cdf, law_label, light, lines_table};
use crate::campaign::figure::{figure, Series};
use crate::campaign::stats::{sorted, Cost};
use crate::campaign::store::Record;
use crate::campaign::summary::{ArrivalSummary, LawSummary, Summary};
use crate::campaign::ArrivalRow;
use plotters::style::RGBColor;
use std::fmt::Write as _;

/// The cost lines: (name, value) of `a` and `l` for `row`, m/s.
fn cost_lines(row: &ArrivalRow, l: &LawSummary, a: &ArrivalSummary) -> Vec<(String, String)> {
    let mut v =
        vec![("SMIM (nominal)".to_string(), format!("{:.2}", row.smim_mps)), ("HIM (nominal)".into(), format!("{:.2}", row.him_mps))];
    for (k, m) in row.impulses_mps.iter().enumerate() {
        v.push((format!("TCM{} impulse (nominal)", k + 1), format!("{m:.3}")));
    }
    for (k, c) in l.dv_per_tcm_mps.iter().enumerate() {
        v.push((
            format!("Q99 TCM{} (KQE; empirical p99 [95 % CI])", k + 1),
            format!("{:.2} ({:.2} [{:.2}, {:.2}])", c.kqe_p99, c.p99, c.p99_ci[0], c.p99_ci[1]),
        ));
    }
    v.push(("Δv_D".into(), format!("{:.2}", a.dv_deterministic_mps)));
    v.push((
        "Δv_D+S [95 % CI]".into(),
        format!(
            "{:.2} [{:.2}, {:.2}]",
            a.dv_deterministic_stochastic_mps, a.dv_deterministic_stochastic_ci[0], a.dv_deterministic_stochastic_ci[1]
        ),
    ));
    v
}

/// `mean ± σ, p95, p99` of a cost.
fn cost_text(c: &Cost) -> String {
    format!("{:.3} ± {:.3}, p95 {:.3}, p99 {:.3}", c.mean, c.std, c.p95, c.p99)
}

/// The arrival lines: (name, value).
fn arrival_lines(a: &ArrivalSummary) -> Vec<(String, String)> {
    vec![
        ("HIM flown, m/s".into(), cost_text(&a.him_mps)),
        ("distance to the quasi-halo, km".into(), cost_text(&a.distance_km)),
        ("arrival epoch − nominal, s".into(), format!("{:.1} ± {:.1}", a.epoch_s.mean, a.epoch_s.std)),
        (
            format!("P(distance ≤ {} km)", a.within_km),
            format!("{:.4} [{:.4}, {:.4}] (Wilson 95 %)", a.p_within, a.p_within_ci[0], a.p_within_ci[1]),
        ),
    ]
}

/// The section as plain text, for the CLI's table; empty for the tour.
pub fn text(s: &Summary) -> String {
    let Some(row) = &s.campaign.arrival else { return String::new() };
    let mut t = format!(
        "\n\ntransfer {}: SMIM {}, arrival {} after {:.2} d",
        row.transfer, row.departure_tdb, row.arrival_tdb, row.time_of_flight_d
    );
    for (k, l) in s.laws.iter().rev() {
        let Some(a) = &l.arrival else { continue };
        for (name, value) in cost_lines(row, l, a).into_iter().chain(arrival_lines(a)) {
            let _ = write!(t, "\n{} {name:<40}{value:>44}", law_label(k));
        }
    }
    t
}

/// The empirical CDF of `x` as a step line.
fn cdf(name: String, c: RGBColor, x: &[f64]) -> Series {
    empirical_cdf(name, c, &sorted(x))
}

/// The section in HTML (tables and figures); empty for the tour.
pub fn html(s: &Summary, records: &[Record]) -> String {
    let Some(row) = &s.campaign.arrival else { return String::new() };
    let mut h = format!(
        "<h2>Transfer and arrival on the quasi-halo</h2>\n<p>Transfer {}: SMIM {}, arrival {} after {:.2} d. Δv<sub>D+S</sub> = SMIM + HIM (+ the nominal TCM impulses of a transfer Problem 1 moved) + Σ<sub>j</sub> Q(0.99, ‖Δv<sub>j</sub>‖), the thesis's Problem 1 cost, with the kernel quantile estimator; the arrival is the halo-arrival event (the least distance to the quasi-halo at the same epoch), the HIM what puts the truth on the quasi-halo there.</p>\n",
        row.transfer, row.departure_tdb, row.arrival_tdb, row.time_of_flight_d
    );
    let laws: Vec<(&String, &LawSummary)> = s.laws.iter().rev().filter(|(_, l)| l.arrival.is_some()).collect();
    let lines: Vec<Vec<(String, String)>> = laws
        .iter()
        .filter_map(|(_, l)| l.arrival.as_ref().map(|a| cost_lines(row, l, a).into_iter().chain(arrival_lines(a)).collect()))
        .collect();
    h.push_str(&lines_table(&laws.iter().map(|(k, _)| *k).collect::<Vec<_>>(), &lines));
    h.push_str("<div class=\"figs\">");
    let mut costs = Vec::new();
    let mut distance = Vec::new();
    let (mut xy, mut xz) = (Vec::new(), Vec::new());
    for (key, _) in &laws {
        let c = color(key);
        let name = law_label(key);
        for k in 0..s.campaign.tcms {
            let x = column(records, key, move |r| r.tcm_dv_mps.get(k).map_or(f64::NAN, |d| d.iter().map(|v| v * v).sum::<f64>().sqrt()));
            let shade = if k == 0 { c } else { light(c) };
            costs.push(cdf(format!("{name} ‖TCM{}‖", k + 1), shade, &x));
        }
        costs.push(Series { dashed: true, ..cdf(format!("{name} ‖HIM‖"), c, &column(records, key, |r| r.final_velocity_error_mps)) });
        distance.push(cdf(format!("{name} distance"), c, &column(records, key, |r| r.final_position_error_km)));
        let flown: Vec<[f64; 3]> = records
            .iter()
            .filter(|r| r.error.is_empty() && r.law.name() == key.as_str())
            .filter_map(|r| r.arrival.map(|a| a.synodic_km))
            .collect();
        xy.push(Series { name: name.into(), color: c, points: flown.iter().map(|p| (p[0], p[1])).collect(), dashed: false });
        xz.push(Series { name: name.into(), color: c, points: flown.iter().map(|p| (p[0], p[2])).collect(), dashed: false });
    }
    let limit = [format!(
        "limit {} km: P = {}",
        row.within_km,
        laws.first().and_then(|(_, l)| l.arrival.as_ref()).map_or(String::new(), |a| format!("{:.4}", a.p_within))
    )];
    h.push_str(&figure("CDF of each TCM and of the HIM flown", "‖Δv‖, m/s", "probability (dimensionless)", &costs, false, &[]));
    h.push_str(&figure(
        "CDF of the arrival's distance to the quasi-halo",
        "distance, km",
        "probability (dimensionless)",
        &distance,
        false,
        &limit,
    ));
    h.push_str(&figure("Arrival dispersion, synodic x–y", "x (Earth to Moon), km", "y, km", &xy, true, &[]));
    h.push_str(&figure("Arrival dispersion, synodic x–z", "x (Earth to Moon), km", "z (orbit normal), km", &xz, true, &[]));
    h.push_str("</div>\n");
    h
}
