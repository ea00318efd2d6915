//! The embedded ephemeris against independent derivations: finite
//! differences of its own positions, the closure of each moon's orbit, and
//! an independent implementation of the planetary table.

use guidance_core::Epoch;
use sim_host::physics::body::{Body, MOONS};
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris, EphemerisError, DAY_S, MOON_ELEMENTS_EPOCH_S, VALIDITY_S};
use std::process::Command;

/// 2030-09-01T00:00 TDB, s past J2000.
const START: f64 = 967_723_200.0;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn velocities_are_central_differences_of_positions() {
    let eph = AnalyticEphemeris;
    for body in [Body::Io, Body::Europa, Body::Ganymede, Body::Callisto, Body::Sun, Body::Earth] {
        for day in [0.0, 13.7, 44.0] {
            let t = START + day * DAY_S;
            let s = eph.state(body, Epoch(t)).unwrap();
            // Sixth-order central difference, error (n h)⁶/140 relative to
            // |v|. Rounding is set by the epoch itself: t ≈ 1e9 s carries
            // 1.2e-7 s of rounding, 2e-6 km of a moon's position, so the
            // step must be long: h = 600 s for the moons (n ≤ 4.1e-5 rad/s:
            // truncation 2e-12, rounding 3e-10) and one day for the planets.
            let h = if matches!(body, Body::Sun | Body::Earth) { DAY_S } else { 600.0 };
            let at = |k: f64| eph.state(body, Epoch(t + k * h)).unwrap();
            let (p1, p2, p3, m1, m2, m3) = (at(1.0), at(2.0), at(3.0), at(-1.0), at(-2.0), at(-3.0));
            let fd: Vec<f64> = (0..3).map(|k| (45.0 * (p1[k] - m1[k]) - 9.0 * (p2[k] - m2[k]) + (p3[k] - m3[k])) / (60.0 * h)).collect();
            let err = norm(&(0..3).map(|k| fd[k] - s[3 + k]).collect::<Vec<_>>());
            assert!(err <= 1e-9 * norm(&s[3..]), "{body:?} day {day}: {err} of {}", norm(&s[3..]));
        }
    }
}

#[test]
fn each_moon_orbit_closes_on_its_period_within_the_precession() {
    // Mean elements (a, e, i°, n°/d, Pω yr, PΩ yr) from docs/scenarios/juice-europa.md ("The embedded ephemeris").
    let el = [
        (421_800.0f64, 0.0041f64, 0.036f64, 203.488_958_3f64, 1.625f64, 7.420f64),
        (671_100.0, 0.0094, 0.466, 101.374_724_2, 1.394, 30.184),
        (1_070_400.0, 0.0013, 0.177, 50.317_607_2, 63.549, 132.654),
        (1_882_700.0, 0.0074, 0.192, 21.571_072_8, 205.75, 338.82),
    ];
    let eph = AnalyticEphemeris;
    for (body, (a, e, i, n, pw, pn)) in MOONS.into_iter().zip(el) {
        let period_d = 360.0 / n;
        let t = START;
        let r0 = eph.state(body, Epoch(t)).unwrap();
        let r1 = eph.state(body, Epoch(t + period_d * DAY_S)).unwrap();
        let miss = norm(&(0..3).map(|k| r1[k] - r0[k]).collect::<Vec<_>>());
        // After one sidereal period the mean longitude is back; the ellipse
        // turned by δϖ = (ω̇ + Ω̇)P in its plane and the plane by δΩ = Ω̇P,
        // moving the point by at most a(2e|δϖ| + 2 sin i |δΩ|).
        let wdot = 2.0 * std::f64::consts::PI / (pw * 365.25);
        let ndot = -2.0 * std::f64::consts::PI / (pn * 365.25);
        let bound = a * (2.0 * e * ((wdot + ndot) * period_d).abs() + 2.0 * i.to_radians().sin() * (ndot * period_d).abs());
        assert!(miss <= 1.1 * bound + 1e-6, "{body:?}: {miss} km, bound {bound}");
        // And the radius stays within the ellipse.
        assert!((norm(&r0[..3]) - a).abs() <= a * e * 1.001);
        // The orbit normal is near the Laplace pole (i < 0.5°), itself near
        // Jupiter's pole.
        let h = [r0[1] * r0[5] - r0[2] * r0[4], r0[2] * r0[3] - r0[0] * r0[5], r0[0] * r0[4] - r0[1] * r0[3]];
        let pole = sim_host::physics::dynamics::jupiter_pole(t);
        let cos = (0..3).map(|k| h[k] * pole[k]).sum::<f64>() / norm(&h);
        assert!(cos.acos().to_degrees() < 1.0, "{body:?}: normal {}° from the pole", cos.acos().to_degrees());
    }
    assert_eq!(MOON_ELEMENTS_EPOCH_S, -1080.5 * DAY_S);
}

#[test]
fn planets_agree_with_an_independent_implementation_of_the_table() {
    let epochs = [START, START + 44.0 * DAY_S, 0.0];
    let args: Vec<String> = epochs.iter().map(|t| format!("{t:?}")).collect();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/planets_reference.py");
    let out = Command::new("python3").arg(script).args(&args).output().expect("python3 runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let eph = AnalyticEphemeris;
    for (t, line) in epochs.iter().zip(text.lines()) {
        let v: Vec<f64> = line.split_whitespace().map(|x| x.parse().unwrap()).collect();
        let e = eph.state(Body::Earth, Epoch(*t)).unwrap();
        let d = norm(&e[..3]);
        assert!((d - v[0]).abs() <= 1e-9 * v[0], "t {t}: Earth–Jupiter {d} vs {}", v[0]);
        // Jupiter's heliocentric position is minus the Sun's; rotate back
        // from the equator to the ecliptic for the longitude.
        let s = eph.state(Body::Sun, Epoch(*t)).unwrap();
        let eps = 23.439_28f64.to_radians();
        let (x, y) = (-s[0], -s[1] * eps.cos() - s[2] * eps.sin());
        let lon = y.atan2(x).to_degrees().rem_euclid(360.0);
        assert!((lon - v[1]).abs() <= 1e-9 * 360.0, "t {t}: longitude {lon} vs {}", v[1]);
    }
    // At 2030-09-01 Jupiter is 4.4–6.4 au from the Earth.
    let d = norm(&eph.state(Body::Earth, Epoch(START)).unwrap()[..3]) / 149_597_870.7;
    assert!((4.0..6.5).contains(&d), "{d} au");
}

#[test]
fn epochs_outside_the_table_or_not_finite_are_errors() {
    let eph = AnalyticEphemeris;
    assert!(matches!(eph.state(Body::Europa, Epoch(VALIDITY_S.1 + 1.0)), Err(EphemerisError::OutsideValidity { .. })));
    assert!(matches!(eph.state(Body::Sun, Epoch(f64::NAN)), Err(EphemerisError::NonFiniteEpoch(_))));
    let msg = eph.state(Body::Io, Epoch(-1e12)).unwrap_err().to_string();
    assert!(msg.contains("outside the ephemeris validity"), "{msg}");
    assert_eq!(eph.state(Body::Jupiter, Epoch(START)).unwrap(), [0.0; 6]);
}
