//! The objective and the constraint of the schedule optimisation, from a
//! campaign's records (docs/METHODS.md §8):
//!
//! ```text
//! J = Σ_m ‖Δv_m‖ + Σ_k Q(q, ‖Δv_k‖)          F̂_d(R) = (1/n) Σ_j Φ((R − e_j)/h) ≥ p
//! ```
//!
//! with `Δv_m` the designed maneuvers of the nominal (the tour's EU1; an
//! Earth–Moon transfer's SMIM, nominal TCM impulses and HIM), `Q` the
//! kernel quantile estimate at level `q` (0.95 on the tour, the thesis's
//! 0.99 on an Earth–Moon transfer) of each TCM's ‖Δv‖ over the samples
//! ([`kqe`]), and
//! `F̂_d` the kernel estimate of the probability that the final position
//! error `e` is within `R`. Both are smooth functions of the samples, so on
//! common random numbers they are smooth in the decision vector wherever
//! each sample's flight is. The final error's tail is heavy (the phase ends
//! after a flyby), so `h` is Silverman's robust rule
//! `0.9 min(σ̂, IQR/1.34) n^{−1/5}` (Silverman 1986, eq. 3.31), not the
//! σ-based one that a few far samples would widen. A sample that failed
//! counts as outside `R` and is left out of `Q`.

use crate::campaign::stats::{kde_cdf, kqe, percentile, sorted, std};
use crate::campaign::store::Record;
use serde::{Deserialize, Serialize};

/// J and its parts at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// ‖Δv‖ of each designed maneuver, m/s.
    pub maneuvers_mps: Vec<f64>,
    /// The level `q` of the TCMs' quantiles.
    pub level: f64,
    /// Q(q) of each TCM's ‖Δv‖, m/s.
    pub tcm_quantile_mps: Vec<f64>,
    /// J, m/s.
    pub j_mps: f64,
    /// F̂_d(R): the probability that the final position is within R.
    pub final_within: f64,
    /// Samples flown.
    pub samples: usize,
    /// Of which failed.
    pub failed: usize,
}

/// Silverman's robust bandwidth `0.9 min(σ̂, IQR/1.34) n^{−1/5}` (σ̂ alone
/// if the IQR is zero).
pub fn robust_bandwidth(x: &[f64]) -> f64 {
    let s = sorted(x);
    let iqr = percentile(&s, 0.75) - percentile(&s, 0.25);
    let sigma = std(x);
    let spread = if iqr > 0.0 { sigma.min(iqr / 1.34) } else { sigma };
    0.9 * spread * (x.len() as f64).powf(-0.2)
}

impl Cost {
    /// The cost of `records` (one law's) with the nominal's maneuvers
    /// `maneuvers_mps`, the TCMs' quantiles at `level`, the final-position
    /// bound `bound_km`.
    pub fn of<'a>(records: impl IntoIterator<Item = &'a Record>, maneuvers_mps: &[f64], level: f64, bound_km: f64) -> Cost {
        let records: Vec<&Record> = records.into_iter().collect();
        let ok: Vec<&Record> = records.iter().copied().filter(|r| r.error.is_empty()).collect();
        let tcm_quantile_mps = tcm_quantile_mps(&ok, level);
        let errors: Vec<f64> = ok.iter().map(|r| r.final_position_error_km).collect();
        let final_within = if errors.is_empty() {
            0.0
        } else {
            let h = robust_bandwidth(&errors).max(1e-6 * bound_km);
            kde_cdf(&errors, h, bound_km) * errors.len() as f64 / records.len() as f64
        };
        Cost {
            j_mps: maneuvers_mps.iter().sum::<f64>() + tcm_quantile_mps.iter().sum::<f64>(),
            maneuvers_mps: maneuvers_mps.to_vec(),
            level,
            tcm_quantile_mps,
            final_within,
            samples: records.len(),
            failed: records.len() - ok.len(),
        }
    }
}

/// Q(`level`) of each TCM's ‖Δv‖ over `flown` (samples that succeeded),
/// the kernel quantile estimate, m/s.
pub fn tcm_quantile_mps(flown: &[&Record], level: f64) -> Vec<f64> {
    let tcms = flown.first().map_or(0, |r| r.tcm_dv_mps.len());
    (0..tcms)
        .map(|k| {
            let dv: Vec<f64> = flown.iter().map(|r| r.tcm_dv_mps.get(k).map_or(0.0, norm)).collect();
            kqe(&sorted(&dv), level)
        })
        .collect()
}

/// ‖Δv‖ of a record's TCM, in its units.
pub fn norm(d: &[f64; 3]) -> f64 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tour::uplink::Law;

    fn record(i: u64, dv: [[f64; 3]; 2], final_km: f64) -> Record {
        Record {
            sample: i,
            law: Law::Dg,
            error: String::new(),
            total_dv_mps: 0.0,
            tcm_dv_mps: dv.to_vec(),
            tcm_status: vec![0; 2],
            flybys: Vec::new(),
            final_position_error_km: final_km,
            final_velocity_error_mps: 0.0,
            knowledge: Vec::new(),
            tracking: [0; 4],
            history: Vec::new(),
            guidance: Default::default(),
            arrival: None,
            propellant: None,
        }
    }

    /// J of a uniform sample: the KQE of 1..=n at 0.95 is the interpolated
    /// quantile within its bandwidth (√(p(1−p)/n) of rank), and the
    /// constraint of errors all far inside R is 1, all far outside 0; a
    /// failed sample counts outside.
    #[test]
    fn cost_of_known_samples() {
        let n = 400;
        let recs: Vec<Record> = (0..n).map(|i| record(i, [[(i + 1) as f64, 0.0, 0.0], [0.0, 3.0, 4.0]], 1.0)).collect();
        let c = Cost::of(&recs, &[28.0], 0.95, 10.0);
        // The weights are symmetric about rank 0.95 n = 380 (bar the
        // cut tail at 400, 4.4 bandwidths away): Q = 380 within 0.5.
        assert!((c.tcm_quantile_mps[0] - 380.0).abs() < 0.5, "{:?}", c.tcm_quantile_mps);
        assert!((c.tcm_quantile_mps[1] - 5.0).abs() < 1e-12);
        assert!((c.j_mps - (28.0 + c.tcm_quantile_mps[0] + 5.0)).abs() < 1e-12);
        assert_eq!(c.final_within, 1.0);
        let mut far = recs.clone();
        for (k, r) in far.iter_mut().enumerate() {
            r.final_position_error_km = 1e3 + k as f64;
        }
        assert!(Cost::of(&far, &[], 0.95, 10.0).final_within < 1e-12);
        let mut failed = recs;
        failed[0].error = "lost".into();
        let c = Cost::of(&failed, &[], 0.95, 10.0);
        assert_eq!((c.samples, c.failed), (400, 1));
        assert!((c.final_within - 399.0 / 400.0).abs() < 1e-12);
    }

    /// The robust bandwidth of a standard normal sample is 0.9 n^{−1/5}
    /// within its sampling error (σ̂ and IQR/1.34 both within 5 % at
    /// n = 4000, 3σ of their sampling error), and with a far outlier it
    /// stays there (IQR/1.34 moves by a rank) where the σ-based rule grows
    /// 16-fold.
    #[test]
    fn robust_bandwidth_ignores_a_far_tail() {
        let n = 4000;
        let mut s = crate::rng::Stream::new(7, 0);
        let x: Vec<f64> = (0..n).map(|_| s.normal()).collect();
        let h = robust_bandwidth(&x);
        assert!((h / (0.9 * (n as f64).powf(-0.2)) - 1.0).abs() < 0.05, "{h}");
        let mut tail = x.clone();
        tail[0] = 1e3;
        assert!((robust_bandwidth(&tail) / (0.9 * (n as f64).powf(-0.2)) - 1.0).abs() < 0.05);
        assert!(crate::campaign::stats::silverman(&tail) > 10.0 * crate::campaign::stats::silverman(&x));
    }
}
