//! Campaign statistics against closed forms and against numpy/scipy
//! (`stats_reference.py`, run by the test).

use sim_host::campaign::stats::{bootstrap_ci, kde_cdf, kde_pdf, kqe, percentile, silverman, sorted, Cost, Gamma};
use sim_host::rng::Stream;
use std::process::Command;

/// `n` draws of a gamma(k, θ) with integer k: −θ Σ ln U (a sum of k
/// exponentials).
fn gamma_sample(k: usize, theta: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut s = Stream::new(seed, 0);
    (0..n).map(|_| -theta * (0..k).map(|_| (1.0 - s.uniform()).ln()).sum::<f64>()).collect()
}

#[test]
fn percentiles_interpolate_between_order_statistics() {
    let x = sorted(&[4.0, 1.0, 3.0, 2.0, 5.0]);
    assert_eq!(percentile(&x, 0.0), 1.0);
    assert_eq!(percentile(&x, 1.0), 5.0);
    assert_eq!(percentile(&x, 0.5), 3.0);
    // Rank (n−1)p = 3.8: 4 + 0.8·(5 − 4).
    assert!((percentile(&x, 0.95) - 4.8).abs() < 1e-15);
}

#[test]
fn gamma_cdf_and_fit_match_closed_forms() {
    // k = 1 is the exponential: F = 1 − e^{−x/θ}; k = 2: 1 − e^{−z}(1 + z).
    for x in [0.01, 0.5, 1.0, 3.0, 10.0, 40.0] {
        let e = Gamma { shape: 1.0, scale: 2.0 };
        assert!((e.cdf(x) - (1.0 - (-x / 2.0f64).exp())).abs() < 1e-14, "k=1 x={x}");
        let z = x / 3.0;
        let g = Gamma { shape: 2.0, scale: 3.0 };
        assert!((g.cdf(x) - (1.0 - (-z).exp() * (1.0 + z))).abs() < 1e-14, "k=2 x={x}");
        assert!((g.pdf(x) - x * (-z).exp() / 9.0).abs() < 1e-15, "pdf k=2 x={x}");
    }
    // The MLE recovers the generating shape within its standard error
    // √(k/(n(kψ′(k) − 1))) ≈ √(2k²/n) for k = 3, n = 20 000: 0.030; 4σ.
    let x = gamma_sample(3, 12.0, 20_000, 5);
    let g = Gamma::fit(&x).unwrap();
    assert!((g.shape - 3.0).abs() < 0.12, "{g:?}");
    assert!((g.shape * g.scale - sim_host::campaign::stats::mean(&x)).abs() < 1e-9 * g.shape * g.scale);
    assert!(Gamma::fit(&[0.0, 1.0, 2.0]).is_none());
}

#[test]
fn kernel_quantiles_of_a_large_normal_sample_are_its_quantiles() {
    let mut s = Stream::new(11, 0);
    let x = sorted(&(0..100_000).map(|_| s.normal()).collect::<Vec<_>>());
    // Φ⁻¹(0.95) = 1.644854, Φ⁻¹(0.99) = 2.326348; the empirical quantile's
    // standard error is √(p(1−p)/n)/φ(z): 0.0067 and 0.0125; 4σ.
    assert!((kqe(&x, 0.95) - 1.644_854).abs() < 0.027, "{}", kqe(&x, 0.95));
    assert!((kqe(&x, 0.99) - 2.326_348).abs() < 0.05, "{}", kqe(&x, 0.99));
    let h = silverman(&x);
    // Smoothing N(0,1) with N(0,h²) gives N(0, 1 + h²): exact density and CDF.
    let sd = (1.0 + h * h).sqrt();
    for q in [-2.0, -0.5, 0.0, 1.0, 2.5] {
        let pdf = (-0.5 * (q / sd) * (q / sd)).exp() / (sd * (2.0 * core::f64::consts::PI).sqrt());
        assert!((kde_pdf(&x, h, q) - pdf).abs() < 0.01, "pdf at {q}");
        let cdf = 0.5 * libm::erfc(-q / sd / core::f64::consts::SQRT_2);
        assert!((kde_cdf(&x, h, q) - cdf).abs() < 0.005, "cdf at {q}");
    }
}

#[test]
fn statistics_agree_with_numpy_and_scipy() {
    let x = gamma_sample(2, 25.0, 1000, 3);
    let srt = sorted(&x);
    let h = silverman(&x);
    let grid: Vec<f64> = (0..25).map(|i| 10.0 * i as f64).collect();
    let c = Cost::of(&x, 2000, 99);
    let g = c.gamma.unwrap();
    let json = serde_json::json!({
        "x": x,
        "percentiles": ([0.025, 0.5, 0.95, 0.975, 0.99].map(|p| [p, percentile(&srt, p)])),
        "h": h,
        "grid": grid,
        "pdf": grid.iter().map(|&q| kde_pdf(&x, h, q)).collect::<Vec<_>>(),
        "cdf": grid.iter().map(|&q| kde_cdf(&x, h, q)).collect::<Vec<_>>(),
        "kqe": [[0.95, c.kqe_p95], [0.99, c.kqe_p99]],
        "gamma": [g.shape, g.scale],
        "p95_ci": bootstrap_ci(&x, 0.95, 2000, 99),
        "mean": c.mean, "std": c.std,
    });
    let path = std::env::temp_dir().join(format!("sim-host-stats-{}.json", std::process::id()));
    std::fs::write(&path, json.to_string()).unwrap();
    let dir = env!("CARGO_MANIFEST_DIR");
    let out = Command::new("python3").arg(format!("{dir}/tests/stats_reference.py")).arg(&path).output().expect("python3 runs");
    let _ = std::fs::remove_file(&path);
    assert!(
        out.status.success(),
        "stats_reference.py failed (./scripts/test-all.sh installs numpy and scipy):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{}", String::from_utf8_lossy(&out.stdout));
}
