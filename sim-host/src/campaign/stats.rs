//! Campaign statistics (docs/METHODS.md §5): moments, percentiles, a bootstrap
//! interval on a percentile, the Gaussian kernel density and kernel
//! quantile estimates, and a maximum-likelihood gamma fit.

use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// Sample mean.
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample standard deviation with the `n − 1` divisor (0 for one value).
pub fn std(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// Percentile `p ∈ [0, 1]` of an ascending `sorted` sample, linear
/// between order statistics at rank `h = (n − 1)p` (Hyndman & Fan type 7,
/// numpy's default).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    let (a, b) = (sorted[lo], sorted[hi]);
    a + (h - lo as f64) * (b - a)
}

/// Ascending copy of `x` (NaNs last).
pub fn sorted(x: &[f64]) -> Vec<f64> {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// Percentile bootstrap 95 % interval of the `p` percentile: `resamples`
/// draws of `n` values with replacement from `x`, each resample's
/// percentile, then their 2.5 and 97.5 percentiles. The resampling stream
/// is `(seed, u64::MAX)`, apart from every sample's stream.
pub fn bootstrap_ci(x: &[f64], p: f64, resamples: usize, seed: u64) -> [f64; 2] {
    let [ci] = bootstrap_cis(x, [p], resamples, seed);
    ci
}

/// [`bootstrap_ci`] of each percentile of `ps` on the same resamples (each
/// interval the one [`bootstrap_ci`] gives alone).
pub fn bootstrap_cis<const N: usize>(x: &[f64], ps: [f64; N], resamples: usize, seed: u64) -> [[f64; 2]; N] {
    let n = x.len();
    if n == 0 {
        return [[f64::NAN; 2]; N];
    }
    let mut s = Stream::new(seed, u64::MAX);
    let mut est: [Vec<f64>; N] = core::array::from_fn(|_| Vec::with_capacity(resamples));
    let mut r = vec![0.0; n];
    for _ in 0..resamples {
        for v in r.iter_mut() {
            // Lemire's multiply-shift maps 64 random bits to [0, n).
            let k = ((u128::from(s.next_u64()) * n as u128) >> 64) as usize;
            *v = x[k];
        }
        r.sort_by(f64::total_cmp);
        for (e, &p) in est.iter_mut().zip(&ps) {
            e.push(percentile(&r, p));
        }
    }
    est.map(|mut e| {
        e.sort_by(f64::total_cmp);
        [percentile(&e, 0.025), percentile(&e, 0.975)]
    })
}

/// Percentile bootstrap 95 % interval of a statistic of `n` paired
/// samples (several campaigns flown on the same draws, sample `i` of each
/// on draw `i`): each resample draws `n` indices with replacement, the
/// same for every campaign, and `stat` computes the statistic on them.
/// Stream `(seed, u64::MAX − 1)`.
pub fn paired_bootstrap_ci(n: usize, resamples: usize, seed: u64, mut stat: impl FnMut(&[usize]) -> f64) -> [f64; 2] {
    if n == 0 {
        return [f64::NAN; 2];
    }
    let mut s = Stream::new(seed, u64::MAX - 1);
    let mut idx = vec![0; n];
    let mut est = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        for k in idx.iter_mut() {
            *k = ((u128::from(s.next_u64()) * n as u128) >> 64) as usize;
        }
        est.push(stat(&idx));
    }
    est.sort_by(f64::total_cmp);
    [percentile(&est, 0.025), percentile(&est, 0.975)]
}

/// Silverman's rule of thumb `h = (4σ̂⁵ / 3n)^{1/5}`.
pub fn silverman(x: &[f64]) -> f64 {
    (4.0 * std(x).powi(5) / (3.0 * x.len() as f64)).powf(0.2)
}

fn phi(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * core::f64::consts::PI).sqrt()
}

fn big_phi(z: f64) -> f64 {
    0.5 * libm::erfc(-z / core::f64::consts::SQRT_2)
}

/// Kernel density `ρ̂(q) = (1/nh) Σ K((q − q_j)/h)`, Gaussian `K`.
pub fn kde_pdf(x: &[f64], h: f64, q: f64) -> f64 {
    x.iter().map(|&v| phi((q - v) / h)).sum::<f64>() / (x.len() as f64 * h)
}

/// Its distribution function `F̂(q) = (1/n) Σ Φ((q − q_j)/h)`.
pub fn kde_cdf(x: &[f64], h: f64, q: f64) -> f64 {
    x.iter().map(|&v| big_phi((q - v) / h)).sum::<f64>() / x.len() as f64
}

/// The kernel density of a non-negative quantity, reflected at zero
/// (Schuster 1985): `ρ̂(q) = (1/nh) Σ [K((q − q_j)/h) + K((q + q_j)/h)]`
/// for `q ≥ 0`, zero below. The plain estimate puts the mass of every
/// kernel that crosses zero below it; reflected, it integrates to one over
/// `q ≥ 0`.
pub fn kde_pdf_reflected(x: &[f64], h: f64, q: f64) -> f64 {
    if q < 0.0 {
        return 0.0;
    }
    x.iter().map(|&v| phi((q - v) / h) + phi((q + v) / h)).sum::<f64>() / (x.len() as f64 * h)
}

/// Its distribution function, `F̂(q) = (1/n) Σ [Φ((q − q_j)/h) − Φ((−q − q_j)/h)]`
/// for `q ≥ 0` (zero at zero), zero below.
pub fn kde_cdf_reflected(x: &[f64], h: f64, q: f64) -> f64 {
    if q < 0.0 {
        return 0.0;
    }
    x.iter().map(|&v| big_phi((q - v) / h) - big_phi((-q - v) / h)).sum::<f64>() / x.len() as f64
}

/// Histogram bins over `lo..hi` by the Freedman–Diaconis rule (bin width
/// `2 IQR / n^⅓`, robust to heavy tails), from 5 to 200.
pub fn freedman_diaconis_bins(sorted: &[f64], lo: f64, hi: f64) -> usize {
    let iqr = percentile(sorted, 0.75) - percentile(sorted, 0.25);
    let width = 2.0 * iqr / (sorted.len().max(1) as f64).cbrt();
    // (A NaN width or range is no more usable than a zero one.)
    if width.is_nan() || width <= 0.0 || hi.is_nan() || lo.is_nan() || hi <= lo {
        return 5;
    }
    ((hi - lo) / width).ceil().clamp(5.0, 200.0) as usize
}

/// Kernel quantile estimate `Q(p) = Σ_j w_j q̃_j / Σ_j w_j` with
/// `w_j = K((j/n − p)/h)` over the ascending sample `q̃` (docs/METHODS.md §5;
/// the weights are normalised so that a kernel cut by `j/n ≤ 1` near the
/// upper tail does not bias `Q` low). Bandwidth `h = √(p(1 − p)/n)`, the
/// standard deviation of the empirical distribution function at the
/// quantile: the scale on which the rank of the quantile is uncertain.
pub fn kqe(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len() as f64;
    let h = (p * (1.0 - p) / n).sqrt().max(1e-12);
    let (mut num, mut den) = (0.0, 0.0);
    for (j, &q) in sorted.iter().enumerate() {
        let w = phi(((j + 1) as f64 / n - p) / h);
        num += w * q;
        den += w;
    }
    num / den
}

/// A gamma distribution, density `x^{k−1} e^{−x/θ} / (Γ(k) θ^k)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gamma {
    /// Shape k.
    pub shape: f64,
    /// Scale θ (the sample's units).
    pub scale: f64,
}

/// Digamma ψ(x), x > 0: recurrence to x ≥ 6, then the asymptotic series
/// `ln x − 1/2x − Σ B₂ₖ/(2k x^{2k})` (Abramowitz & Stegun 6.3.18).
fn digamma(mut x: f64) -> f64 {
    let mut acc = 0.0;
    while x < 6.0 {
        acc -= 1.0 / x;
        x += 1.0;
    }
    let f = 1.0 / (x * x);
    acc + x.ln() - 0.5 / x - f * (1.0 / 12.0 - f * (1.0 / 120.0 - f * (1.0 / 252.0 - f * (1.0 / 240.0 - f / 132.0))))
}

/// Trigamma ψ′(x), x > 0 (A&S 6.4.12 after recurrence).
fn trigamma(mut x: f64) -> f64 {
    let mut acc = 0.0;
    while x < 6.0 {
        acc += 1.0 / (x * x);
        x += 1.0;
    }
    let f = 1.0 / (x * x);
    acc + 1.0 / x + f / 2.0 + f / x * (1.0 / 6.0 - f * (1.0 / 30.0 - f * (1.0 / 42.0 - f / 30.0)))
}

impl Gamma {
    /// Maximum-likelihood fit to positive samples (location 0): the shape
    /// solves `ln k − ψ(k) = ln x̄ − mean(ln x)` (Newton from Minka's
    /// closed-form start), `θ = x̄/k`. `None` if fewer than two samples,
    /// any sample ≤ 0 or all equal.
    pub fn fit(x: &[f64]) -> Option<Gamma> {
        if x.len() < 2 || x.iter().any(|&v| !(v > 0.0 && v.is_finite())) {
            return None;
        }
        let m = mean(x);
        let s = m.ln() - x.iter().map(|v| v.ln()).sum::<f64>() / x.len() as f64;
        if s.is_nan() || s <= 1e-12 {
            return None;
        }
        let mut k = (3.0 - s + ((s - 3.0).powi(2) + 24.0 * s).sqrt()) / (12.0 * s);
        for _ in 0..50 {
            let f = k.ln() - digamma(k) - s;
            let step = f / (1.0 / k - trigamma(k));
            k = (k - step).max(k / 10.0);
            if step.abs() < 1e-14 * k {
                break;
            }
        }
        Some(Gamma { shape: k, scale: m / k })
    }

    /// Density at `x`.
    pub fn pdf(&self, x: f64) -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let (k, t) = (self.shape, self.scale);
        ((k - 1.0) * x.ln() - x / t - libm::lgamma(k) - k * t.ln()).exp()
    }

    /// Distribution function, the regularised lower incomplete gamma
    /// `P(k, x/θ)`: its power series below `k + 1`, the Legendre continued
    /// fraction (modified Lentz) above.
    pub fn cdf(&self, x: f64) -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let (a, z) = (self.shape, x / self.scale);
        let front = (a * z.ln() - z - libm::lgamma(a)).exp();
        if z < a + 1.0 {
            let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
            for _ in 0..1000 {
                ap += 1.0;
                term *= z / ap;
                sum += term;
                if term.abs() < sum.abs() * 1e-16 {
                    break;
                }
            }
            sum * front
        } else {
            let tiny = 1e-300;
            let mut b = z + 1.0 - a;
            let mut c = 1.0 / tiny;
            let mut d = 1.0 / b;
            let mut h = d;
            for i in 1..1000 {
                let an = -(i as f64) * (i as f64 - a);
                b += 2.0;
                d = an * d + b;
                d = if d.abs() < tiny { tiny } else { d };
                c = b + an / c;
                c = if c.abs() < tiny { tiny } else { c };
                d = 1.0 / d;
                let del = d * c;
                h *= del;
                if (del - 1.0).abs() < 1e-16 {
                    break;
                }
            }
            1.0 - front * h
        }
    }
}

/// The spread of one quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// 2.5th percentile.
    pub p2_5: f64,
    /// 97.5th percentile.
    pub p97_5: f64,
}

impl Spread {
    /// Of the finite values of `x` (all-NaN gives NaN fields).
    pub fn of(x: &[f64]) -> Spread {
        let v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
        let s = sorted(&v);
        Spread { mean: mean(&v), std: std(&v), p2_5: percentile(&s, 0.025), p97_5: percentile(&s, 0.975) }
    }
}

/// The statistics of a cost (Δv) sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Bootstrap 95 % interval of the 95th percentile.
    pub p95_ci: [f64; 2],
    /// 99th percentile.
    pub p99: f64,
    /// Bootstrap 95 % interval of the 99th percentile (absent from a
    /// summary written before it).
    #[serde(default = "no_interval")]
    pub p99_ci: [f64; 2],
    /// Kernel quantile estimate of the 95th percentile.
    pub kqe_p95: f64,
    /// Kernel quantile estimate of the 99th percentile.
    pub kqe_p99: f64,
    /// Gamma fit (absent when a cost is zero).
    pub gamma: Option<Gamma>,
}

/// An interval not computed.
fn no_interval() -> [f64; 2] {
    [f64::NAN; 2]
}

impl Cost {
    /// Of the finite values of `x`, bootstrap with `resamples` from `seed`.
    pub fn of(x: &[f64], resamples: usize, seed: u64) -> Cost {
        let v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
        let s = sorted(&v);
        let [p95_ci, p99_ci] = bootstrap_cis(&v, [0.95, 0.99], resamples, seed);
        Cost {
            mean: mean(&v),
            std: std(&v),
            p50: percentile(&s, 0.5),
            p95: percentile(&s, 0.95),
            p95_ci,
            p99: percentile(&s, 0.99),
            p99_ci,
            kqe_p95: kqe(&s, 0.95),
            kqe_p99: kqe(&s, 0.99),
            gamma: Gamma::fit(&v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p95_difference(a: &[f64], b: &[f64], idx: &[usize]) -> f64 {
        let pick = |x: &[f64]| sorted(&idx.iter().map(|&k| x[k]).collect::<Vec<_>>());
        percentile(&pick(b), 0.95) - percentile(&pick(a), 0.95)
    }

    /// The reflected KDE of an exponential sample has no mass below zero
    /// and all of it above (trapezoid over 0..20 to 10⁻⁴, its CDF there
    /// to 10⁻¹²), where the plain one loses a share near ρ(0) h/√(2π)
    /// below zero; far from zero both agree.
    #[test]
    fn the_reflected_kde_keeps_its_mass_above_zero() {
        let mut s = Stream::new(11, 0);
        let x: Vec<f64> = (0..2000).map(|_| -f64::ln(1.0 - s.uniform())).collect();
        let h = silverman(&x);
        let n = 20_000;
        let trapezoid = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
            let d = (b - a) / n as f64;
            (0..n).map(|i| 0.5 * d * (f(a + i as f64 * d) + f(a + (i + 1) as f64 * d))).sum::<f64>()
        };
        let above = trapezoid(&|q| kde_pdf_reflected(&x, h, q), 0.0, 20.0);
        assert!((above - 1.0).abs() < 1e-4, "reflected mass above zero {above}");
        assert_eq!(kde_cdf_reflected(&x, h, 0.0), 0.0);
        assert_eq!(kde_pdf_reflected(&x, h, -0.1), 0.0);
        assert!((kde_cdf_reflected(&x, h, 20.0) - 1.0).abs() < 1e-12);
        let lost = kde_cdf(&x, h, 0.0);
        assert!(lost > 0.2 * h / (2.0 * core::f64::consts::PI).sqrt(), "the plain KDE's mass below zero {lost}, h {h}");
        let far = 3.0;
        assert!((kde_pdf_reflected(&x, h, far) - kde_pdf(&x, h, far)).abs() < 1e-9);
    }

    /// Freedman–Diaconis on a standard normal sample of 1000: IQR 1.349,
    /// width 2·1.349/10 = 0.27, so 8/0.27 → 30 bins over −4..4; clamped
    /// for a tiny or a constant sample.
    #[test]
    fn freedman_diaconis_bins_follow_the_rule() {
        let mut s = Stream::new(5, 0);
        let x = sorted(&(0..1000).map(|_| s.normal()).collect::<Vec<_>>());
        let iqr = percentile(&x, 0.75) - percentile(&x, 0.25);
        let want = (8.0 / (2.0 * iqr / 10.0)).ceil() as usize;
        assert_eq!(freedman_diaconis_bins(&x, -4.0, 4.0), want);
        assert!((28..=32).contains(&want), "{want}");
        assert_eq!(freedman_diaconis_bins(&[1.0; 10], 0.0, 2.0), 5);
        assert_eq!(freedman_diaconis_bins(&x, -400.0, 400.0), 200);
    }

    /// The 95th percentile of paired samples that differ by a constant
    /// differs by that constant in every resample (the indices are
    /// shared); b = 2a gives an interval about P₉₅(a).
    #[test]
    fn paired_difference_of_percentiles() {
        let mut s = Stream::new(3, 0);
        let a: Vec<f64> = (0..500).map(|_| s.normal().abs()).collect();
        let b: Vec<f64> = a.iter().map(|x| x + 5.0).collect();
        let [lo, hi] = paired_bootstrap_ci(500, 500, 1, |i| p95_difference(&a, &b, i));
        assert!((lo - 5.0).abs() < 1e-12 && (hi - 5.0).abs() < 1e-12, "{lo} {hi}");
        let b: Vec<f64> = a.iter().map(|x| 2.0 * x).collect();
        let [lo, hi] = paired_bootstrap_ci(500, 2000, 1, |i| p95_difference(&a, &b, i));
        let p95 = percentile(&sorted(&a), 0.95);
        assert!(lo < p95 && p95 < hi && hi - lo < 0.5 * p95, "{lo} {p95} {hi}");
    }
}
