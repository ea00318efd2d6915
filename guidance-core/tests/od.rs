//! The linear OD filter against batch weighted least squares, its
//! covariance over many updates, gating, and the measurement partials.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;
use guidance_core::fixtures::{oscillator_stm, reference_filter, DAY};
use guidance_core::od::{process_noise, Measurement, NavState, Observable, Observer, OdError, UpdateOutcome};
use guidance_core::{Epoch, StateDev};
use nalgebra::{Matrix6, Vector6};

fn gauss(rng: &mut SplitMix64) -> f64 {
    // Sum of 12 uniforms on [−1, 1): variance 4, so scale by ½.
    (0..12).map(|_| rng.uniform()).sum::<f64>() * 0.5
}

fn random_row(rng: &mut SplitMix64) -> [f64; 6] {
    [0, 1, 2, 3, 4, 5].map(|i| rng.uniform() * if i < 3 { 1.0 } else { 1e5 })
}

#[test]
fn sequential_filter_equals_batch_least_squares() {
    let mut rng = SplitMix64(21);
    let var0 = [25.0, 25.0, 25.0, 1e-10, 1e-10, 1e-10];
    let x_true: StateDev = [3.0, -4.0, 1.0, 5e-6, -2e-6, 1e-6];
    let mut nav = NavState::with_variances(Epoch(0.0), [0.0; 6], var0);
    // Batch: information matrix and vector about the epoch-0 state.
    let mut info = Matrix6::<f64>::from_diagonal(&Vector6::from_iterator(var0.iter().map(|v| 1.0 / v)));
    let mut rhs = Vector6::<f64>::zeros();
    let mut phi_total = Matrix6::<f64>::identity();
    let dt = 0.25 * DAY;
    for step in 1..=40 {
        let phi = oscillator_stm(dt).matrix();
        phi_total = phi * phi_total;
        nav.propagate(Epoch(step as f64 * dt), &phi, &Matrix6::zeros()).unwrap();
        let xt = phi_total * Vector6::from_column_slice(&x_true);
        for _ in 0..2 {
            let h = random_row(&mut rng);
            let sigma = 0.1 + rng.uniform().abs();
            let hv = Vector6::from_column_slice(&h);
            let z = hv.dot(&xt) + sigma * gauss(&mut rng);
            let nu = z - hv.dot(&Vector6::from_column_slice(&nav.dx));
            assert!(matches!(nav.update(&h, nu, sigma * sigma, 1e9).unwrap(), UpdateOutcome::Accepted { .. }));
            let hx0 = phi_total.transpose() * hv;
            info += hx0 * hx0.transpose() / (sigma * sigma);
            rhs += hx0 * z / (sigma * sigma);
        }
    }
    let chol = info.cholesky().unwrap();
    let x0 = chol.solve(&rhs);
    let p0 = chol.inverse();
    let x_ref = phi_total * x0;
    let p_ref = phi_total * p0 * phi_total.transpose();
    for i in 0..6 {
        let s = p_ref[(i, i)].sqrt();
        // Both are exact in exact arithmetic; the estimates agree to a
        // small fraction of their own 1σ, the covariances to 1e-8 relative.
        assert!((nav.dx[i] - x_ref[i]).abs() <= 1e-6 * s, "dx[{i}]: {} vs {}", nav.dx[i], x_ref[i]);
        for j in 0..6 {
            let scale = (p_ref[(i, i)] * p_ref[(j, j)]).sqrt();
            assert!((nav.p[i][j] - p_ref[(i, j)]).abs() <= 1e-8 * scale, "P[{i}][{j}]");
        }
    }
}

#[test]
fn covariance_stays_symmetric_positive_definite_over_ten_thousand_updates() {
    let mut rng = SplitMix64(22);
    let mut nav = NavState::with_variances(Epoch(0.0), [0.0; 6], [100.0, 100.0, 100.0, 1e-8, 1e-8, 1e-8]);
    for step in 0..10_000 {
        if step % 10 == 0 {
            let dt = DAY * (0.1 + rng.uniform().abs());
            let e = nav.epoch.0 + dt;
            nav.propagate(Epoch(e), &oscillator_stm(dt).matrix(), &process_noise(1e-18, dt)).unwrap();
        }
        let h = random_row(&mut rng);
        // Very precise measurements now and then stress the update.
        let sigma = 10f64.powf(-4.0 + 4.0 * rng.uniform().abs());
        let _ = nav.update(&h, sigma * gauss(&mut rng), sigma * sigma, 1e12).unwrap();
        let p = Matrix6::from_fn(|i, j| nav.p[i][j]);
        assert_eq!(p, p.transpose(), "step {step}: not symmetric");
        assert!(p.cholesky().is_some(), "step {step}: not positive definite");
    }
}

#[test]
fn gate_rejects_a_twenty_sigma_outlier_and_leaves_the_state() {
    let (mut nav, _, _, _) = reference_filter();
    let h = [0.6, 0.8, 0.0, 0.0, 0.0, 0.0];
    let r_var = 0.01;
    let s = h.iter().zip(&nav.p).map(|(hi, row)| hi * row.iter().zip(&h).map(|(p, hj)| p * hj).sum::<f64>()).sum::<f64>() + r_var;
    let before = nav;
    match nav.update(&h, 20.0 * s.sqrt(), r_var, 25.0).unwrap() {
        UpdateOutcome::Rejected { nis } => assert!((nis - 400.0).abs() < 1e-9),
        other => panic!("outlier accepted: {other:?}"),
    }
    assert_eq!(nav, before);
    // A 3σ innovation passes the same 5σ gate.
    assert!(matches!(nav.update(&h, 3.0 * s.sqrt(), r_var, 25.0).unwrap(), UpdateOutcome::Accepted { .. }));
}

#[test]
fn refused_inputs_are_typed_errors_and_change_nothing() {
    let (mut nav, stm, nominal, m) = reference_filter();
    let before = nav;
    let h = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(nav.update(&h, f64::NAN, 1.0, 25.0), Err(OdError::NonFiniteInput));
    assert_eq!(nav.update(&h, 1.0, 0.0, 25.0), Err(OdError::NonPositiveVariance));
    assert_eq!(nav.update(&h, 1.0, 1.0, -1.0), Err(OdError::BadGate));
    // A negative-definite direction: S = H P Hᵀ + R ≤ 0.
    let mut neg = nav;
    neg.p[0][0] = -30.0;
    assert_eq!(neg.update(&h, 1.0, 1.0, 25.0), Err(OdError::BadInnovationVariance));
    let mut bad = m;
    bad.value = f64::INFINITY;
    assert_eq!(nav.measure(&nominal, &bad, 25.0), Err(OdError::NonFiniteInput));
    let mut bad = m;
    bad.sigma = 0.0;
    assert_eq!(nav.measure(&nominal, &bad, 25.0), Err(OdError::NonPositiveVariance));
    let mut at_sc = m;
    at_sc.observer.r = [nominal[0] + nav.dx[0], nominal[1] + nav.dx[1], nominal[2] + nav.dx[2]];
    assert_eq!(nav.measure(&nominal, &at_sc, 25.0), Err(OdError::Degenerate));
    let mut s = stm.matrix();
    s[(3, 1)] = f64::NAN;
    assert_eq!(nav.propagate(Epoch(1.0), &s, &Matrix6::zeros()), Err(OdError::NonFiniteInput));
    assert_eq!(nav, before);
}

#[test]
fn measurement_partials_match_central_differences() {
    let mut rng = SplitMix64(23);
    let kinds = [Observable::Range, Observable::RangeRate, Observable::RightAscension, Observable::Declination];
    for _ in 0..50 {
        let x: StateDev = [0, 1, 2, 3, 4, 5].map(|i| if i < 3 { 1e6 } else { 10.0 } * rng.uniform());
        let obs = Observer { r: [0, 1, 2].map(|_| 1e6 * rng.uniform()), v: [0, 1, 2].map(|_| 10.0 * rng.uniform()) };
        for kind in kinds {
            let (_, h) = kind.model(&x, &obs).unwrap();
            for j in 0..6 {
                let step = if j < 3 { 1.0 } else { 1e-5 };
                let (mut a, mut b) = (x, x);
                a[j] += step;
                b[j] -= step;
                let fd = kind.innovation(kind.model(&a, &obs).unwrap().0, kind.model(&b, &obs).unwrap().0) / (2.0 * step);
                // Truncation ~ (step/‖x‖)² ≈ 1e-12 relative, rounding
                // ~ ε h / step: both far below 1e-6 of the largest partial
                // of the same block (position or velocity).
                let block = if j < 3 { &h[..3] } else { &h[3..] };
                let tol = 1e-6 * block.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                assert!((fd - h[j]).abs() <= tol.max(1e-15), "{kind:?} ∂/∂x{j}: {fd} vs {}", h[j]);
            }
        }
    }
}

#[test]
fn right_ascension_innovation_wraps() {
    let ra = Observable::RightAscension;
    let pi = std::f64::consts::PI;
    assert!((ra.innovation(pi - 0.01, -pi + 0.01) - (-0.02)).abs() < 1e-12);
    assert!((ra.innovation(-pi + 0.01, pi - 0.01) - 0.02).abs() < 1e-12);
    assert_eq!(Observable::Range.innovation(5.0, 2.0), 3.0);
}

#[test]
fn reference_range_measurement_is_used() {
    let (mut nav, stm, nominal, m) = reference_filter();
    nav.propagate(m.epoch, &stm.matrix(), &process_noise(1e-18, 0.25 * DAY)).unwrap();
    let prior = nav.sigmas();
    assert!(matches!(nav.measure(&nominal, &m, 1e9).unwrap(), UpdateOutcome::Accepted { .. }));
    // Range shrinks the uncertainty along the line of sight, never grows any.
    assert!(nav.sigmas().iter().zip(prior).all(|(a, b)| *a <= b));
    let _: Measurement = m;
}
