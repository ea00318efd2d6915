//! Tracking: the station's motion, the visibility windows against astropy,
//! the measurement partials at the tour's geometry against finite
//! differences, and the generated measurements against the models.

use guidance_core::od::{Observable, Observer};
use guidance_core::Epoch;
use sim_host::navigation::tracking::{geometry, Station, TrackingSettings, EARTH_ROTATION_RADS};
use sim_host::physics::body::Body;
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris};
use sim_host::tour::uplink::NominalFlow;
use std::process::Command;

fn nominal_states(epochs: &[Epoch]) -> Vec<[f64; 6]> {
    let n = sim_host::tour::nominal::builtin().unwrap();
    NominalFlow::new(&n, &AnalyticEphemeris).unwrap().states(epochs).unwrap()
}

#[test]
fn the_station_moves_with_the_earth_rotation() {
    let s = Station::malargue();
    let t = Epoch(968_000_000.0);
    let (x, _) = s.geocentric_state(t);
    // Fourth-order central difference over ±10, ±20 s: truncation
    // (ωh)⁴/30 ≈ 1e-14 relative; rounding of the sidereal angle (2e-11 rad
    // at 4e6°) ≈ 1.5e-8 km/s. Bound 3e-8 km/s (1e-7 relative).
    let h = 10.0;
    let at = |d: f64| s.geocentric_state(Epoch(t.0 + d)).0;
    let (m2, m1, p1, p2) = (at(-2.0 * h), at(-h), at(h), at(2.0 * h));
    for k in 0..3 {
        let fd = (m2[k] - 8.0 * m1[k] + 8.0 * p1[k] - p2[k]) / (12.0 * h);
        assert!((fd - x[3 + k]).abs() < 3e-8, "axis {k}: {fd} vs {}", x[3 + k]);
    }
    // |v| = ω ρ, ρ the distance from the rotation axis (of date).
    let r = s.fixed_position_km();
    let rho = (r[0] * r[0] + r[1] * r[1]).sqrt();
    let v = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]).sqrt();
    assert!((v - EARTH_ROTATION_RADS * rho).abs() < 1e-12, "{v}");
}

#[test]
fn elevations_agree_with_astropy() {
    let eph = AnalyticEphemeris;
    let s = Station::malargue();
    // Every 5 h 17 min over two days of the first arc: both sides of the mask.
    let epochs: Vec<Epoch> = (0..10).map(|i| Epoch(968_500_000.0 + f64::from(i) * 19_020.0)).collect();
    let states = nominal_states(&epochs);
    let mut cases = Vec::new();
    let mut ours = Vec::new();
    for (t, x) in epochs.iter().zip(&states) {
        let earth = eph.state(Body::Earth, *t).unwrap();
        let g = geometry(&eph, &s, *t, x).unwrap();
        ours.push(g.elevation_deg);
        let geo: Vec<f64> = (0..3).map(|k| x[k] - earth[k]).collect();
        cases.push(serde_json::json!({ "tdb_s": t.0, "geocentric_km": geo }));
    }
    let file = std::env::temp_dir().join(format!("sim-host-tracking-{}.json", std::process::id()));
    let doc = serde_json::json!({ "station": s, "cases": cases });
    std::fs::write(&file, doc.to_string()).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/tracking_reference.py");
    let out = Command::new("python3").arg(script).arg(&file).output().expect("python3 runs");
    let _ = std::fs::remove_file(&file);
    assert!(out.status.success(), "astropy (./scripts/test-all.sh installs it):\n{}", String::from_utf8_lossy(&out.stderr));
    let theirs: Vec<f64> = String::from_utf8_lossy(&out.stdout).lines().map(|l| l.trim().parse().unwrap()).collect();
    assert_eq!(theirs.len(), ours.len());
    let mask = TrackingSettings::default().elevation_mask_deg;
    let mut worst = 0.0f64;
    for (i, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        // Left out here: nutation (≤ 17″ ≈ 0.005°), the frame bias, polar
        // motion; the diurnal aberration astropy applies (0.3″). Bound
        // 0.02°, i.e. 5 s of the visibility window's edge.
        worst = worst.max((a - b).abs());
        assert!((a - b).abs() < 0.02, "case {i}: ours {a:.5}°, astropy {b:.5}°");
        if (a - mask).abs() > 0.02 {
            assert_eq!(*a >= mask, *b >= mask, "case {i}: visibility differs");
        }
    }
    assert!(ours.iter().any(|&e| e >= mask) && ours.iter().any(|&e| e < mask), "{ours:?}");
    println!("elevation vs astropy: {} epochs, largest difference {:.2e}°", ours.len(), worst);
}

#[test]
fn measurement_partials_at_the_tour_geometry_equal_finite_differences() {
    let eph = AnalyticEphemeris;
    let t = Epoch(968_600_000.0);
    let x = nominal_states(&[t])[0];
    let g = geometry(&eph, &Station::malargue(), t, &x).unwrap();
    let st = Observer { r: [g.station[0], g.station[1], g.station[2]], v: [g.station[3], g.station[4], g.station[5]] };
    let moon = eph.state(Body::Europa, t).unwrap();
    let cam = Observer { r: [moon[0], moon[1], moon[2]], v: [moon[3], moon[4], moon[5]] };
    // Steps: 1 km and 1 m/s; central differences, so the error is the
    // third derivative times h²/6 plus rounding over 2h (range 6e8 km:
    // 1e-7 km; range-rate, linear in v: 4e-15 km/s).
    let steps = [1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3];
    for (kind, obs, tol) in [
        (Observable::Range, &st, 1e-6),
        (Observable::RangeRate, &st, 1e-9),
        (Observable::RightAscension, &cam, 1e-9),
        (Observable::Declination, &cam, 1e-9),
    ] {
        let (_, h) = kind.model(&x, obs).unwrap();
        for j in 0..6 {
            let mut a = x;
            let mut b = x;
            a[j] -= steps[j];
            b[j] += steps[j];
            let fd = kind.innovation(kind.model(&b, obs).unwrap().0, kind.model(&a, obs).unwrap().0) / (2.0 * steps[j]);
            let scale = h.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!((fd - h[j]).abs() <= tol * scale, "{kind:?} ∂/∂x{j}: analytic {} vs FD {fd}", h[j]);
        }
    }
}
