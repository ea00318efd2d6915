//! PCE-CUT against chaospy (`pce_reference.py`, run by the test): the
//! same order-3 expansion of a smooth nonlinear map of six standard
//! normals, ours by CUT6 quadrature, chaospy's by a Gaussian tensor rule
//! of 7⁶ points, and the statistics of both against the map's own.

use sim_host::campaign::stats::{percentile, sorted};
use sim_host::rng::Stream;
use sim_host::uq::cut::CutRule;
use sim_host::uq::hermite::Basis;
use sim_host::uq::pce::quadrature;
use std::process::Command;

/// The map (pce_reference.py has the same).
fn f(x: &[f64]) -> f64 {
    (0.15 * x[0] + 0.1 * x[1]).exp() + 0.5 * (0.4 * x[2]).sin() * x[3] + 0.2 * x[4] * x[4] * x[5] + 0.3 * x[0] * x[4]
}

#[test]
fn cut6_statistics_agree_with_chaospy() {
    let rule = CutRule::new(6, 6).unwrap();
    let basis = Basis::new(6, 3);
    let ys: Vec<Vec<f64>> = rule.points.iter().map(|x| vec![f(x)]).collect();
    let e = &quadrature(&basis, &rule, &ys).unwrap()[0];
    let mut s = Stream::new(11, 0);
    let draws: Vec<f64> = (0..100_000)
        .map(|_| {
            let x: Vec<f64> = (0..6).map(|_| s.normal()).collect();
            e.value(&basis.eval(&x))
        })
        .collect();
    let p95 = percentile(&sorted(&draws), 0.95);
    let json = serde_json::json!({ "mean": e.mean(), "std": e.std(), "p95": p95, "points": rule.points.len() });
    let path = std::env::temp_dir().join(format!("sim-host-pce-{}.json", std::process::id()));
    std::fs::write(&path, json.to_string()).unwrap();
    let dir = env!("CARGO_MANIFEST_DIR");
    let out = Command::new("python3").arg(format!("{dir}/tests/pce_reference.py")).arg(&path).output().expect("python3 runs");
    let _ = std::fs::remove_file(&path);
    assert!(
        out.status.success(),
        "pce_reference.py failed (./scripts/test-all.sh installs chaospy):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{}", String::from_utf8_lossy(&out.stdout));
}
