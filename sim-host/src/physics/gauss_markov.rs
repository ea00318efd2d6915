//! First-order Gauss–Markov processes: the coloured process noise of the
//! low-thrust kind (docs/METHODS.md §10.6).
//!
//! `dω = −ω/τ dt + σ √(2/τ) dW`: stationary variance `σ²`, autocorrelation
//! `E[ω(t) ω(t + Δ)] = σ² e^{−|Δ|/τ}`. Over a step `h` the exact
//! discretisation (no Euler error, any `h`) is
//!
//! `ω(t + h) = φ ω(t) + σ √(1 − φ²) z`, `φ = e^{−h/τ}`, `z ~ N(0, 1)`,
//!
//! and a path started from `σ z₀` is stationary from its first sample.
//! In the linearised dynamics the process is a state with `ω̇ = −ω/τ`
//! (the drift of the mean), its STM `φ` and its noise covariance over `h`
//! `σ² (1 − φ²)` (Maybeck, *Stochastic Models, Estimation and Control*,
//! vol. 1, §4.11).

use serde::{Deserialize, Serialize};

/// One first-order Gauss–Markov process.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaussMarkov {
    /// Stationary 1σ, in the process's unit.
    pub sigma: f64,
    /// Correlation time τ, s (> 0).
    pub tau_s: f64,
}

impl GaussMarkov {
    /// `φ = e^{−h/τ}` over `h` seconds.
    pub fn decay(&self, h_s: f64) -> f64 {
        (-h_s.abs() / self.tau_s).exp()
    }

    /// The value after `h_s` seconds from `omega`, with the standard
    /// normal deviate `z` (module documentation).
    pub fn step(&self, omega: f64, h_s: f64, z: f64) -> f64 {
        let phi = self.decay(h_s);
        phi * omega + self.sigma * (1.0 - phi * phi).max(0.0).sqrt() * z
    }

    /// The variance the process adds over `h_s` seconds, `σ² (1 − φ²)`.
    pub fn step_variance(&self, h_s: f64) -> f64 {
        let phi = self.decay(h_s);
        self.sigma * self.sigma * (1.0 - phi * phi)
    }

    /// The stationary autocorrelation at lag `lag_s`, `σ² e^{−|Δ|/τ}`.
    pub fn autocorrelation(&self, lag_s: f64) -> f64 {
        self.sigma * self.sigma * self.decay(lag_s)
    }

    /// A stationary path on the grid `t_k = k h` for `k = 0..n`, from the
    /// standard normal deviates `z` (the first sets `ω(0) = σ z₀`).
    pub fn path(&self, h_s: f64, n: usize, mut z: impl FnMut() -> f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(n);
        let mut w = self.sigma * z();
        for _ in 0..n {
            out.push(w);
            w = self.step(w, h_s, z());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    /// Over 4000 paths of 60 steps (h = τ/4), the sample variance at every
    /// step and the autocorrelation at lags 0, τ/4, τ, 3τ from the first
    /// step match `σ²` and `σ² e^{−Δ/τ}` within 5 standard errors of the
    /// estimators (a variance estimate of N normals has a relative
    /// standard error √(2/N) = 2.2 %; a product's is ≤ √((1 + ρ²)/N)).
    #[test]
    fn a_path_has_the_stated_variance_and_correlation_time() {
        let gm = GaussMarkov { sigma: 0.1, tau_s: 86_400.0 };
        let (h, n, paths) = (gm.tau_s / 4.0, 60, 4000);
        let mut s = Stream::new(7, 0);
        let all: Vec<Vec<f64>> = (0..paths).map(|_| gm.path(h, n, || s.normal())).collect();
        let var = gm.sigma * gm.sigma;
        for k in [0, 1, 10, 59] {
            let v = all.iter().map(|p| p[k] * p[k]).sum::<f64>() / paths as f64;
            assert!((v / var - 1.0).abs() < 5.0 * (2.0 / paths as f64).sqrt(), "step {k}: variance {v} against {var}");
        }
        for lag in [0, 1, 4, 12] {
            let c = all.iter().map(|p| p[0] * p[lag]).sum::<f64>() / paths as f64;
            let want = gm.autocorrelation(lag as f64 * h);
            let rho = want / var;
            let se = var * ((1.0 + rho * rho) / paths as f64).sqrt();
            assert!((c - want).abs() < 5.0 * se, "lag {lag}: {c} against {want} ± {se}");
        }
        // The closed forms themselves: φ over τ is 1/e, the step variance
        // σ²(1 − e^{−2}), and two half-steps compose to one.
        assert!((gm.decay(gm.tau_s) - (-1.0f64).exp()).abs() < 1e-15);
        assert!((gm.step_variance(gm.tau_s) - var * (1.0 - (-2.0f64).exp())).abs() < 1e-17);
        let half = gm.decay(h / 2.0);
        assert!((half * half - gm.decay(h)).abs() < 1e-15);
    }
}
