//! Differential guidance against a numerical minimiser of its cost.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;
use guidance_core::dg::{solve, DgError};
use guidance_core::fixtures::{oscillator_stm, reference_dg, DAY};
use guidance_core::{DeltaV, StateDev, Stm};

/// `J(Δv) = ‖δr₁‖² + q‖δv₁‖²` with `δx₁ = Φ (δx + [0; Δv])`.
fn cost(dx: &StateDev, stm: &Stm, q: f64, u: &[f64; 3]) -> f64 {
    let mut x = *dx;
    for i in 0..3 {
        x[3 + i] += u[i];
    }
    let x1 = stm.apply(&x);
    x1[..3].iter().map(|v| v * v).sum::<f64>() + q * x1[3..].iter().map(|v| v * v).sum::<f64>()
}

/// Minimise `J` by conjugate gradients (Fletcher–Reeves) with a
/// central-difference gradient and an exact line search along each
/// direction fitted from three samples. `J` is quadratic, so central
/// differences have no truncation error and CG ends in three steps; a few
/// restarts clean up rounding.
fn minimise(dx: &StateDev, stm: &Stm, q: f64, scale: f64) -> [f64; 3] {
    let f = |u: &[f64; 3]| cost(dx, stm, q, u);
    let grad = |u: &[f64; 3]| {
        let h = 1e-3 * scale;
        [0, 1, 2].map(|i| {
            let (mut a, mut b) = (*u, *u);
            a[i] += h;
            b[i] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        })
    };
    let mut u = [0.0; 3];
    for _restart in 0..4 {
        let mut g = grad(&u);
        let mut d = g.map(|v| -v);
        for _ in 0..3 {
            let dn = norm(&d);
            if dn == 0.0 {
                break;
            }
            let s = scale / dn;
            let at = |t: f64| f(&[0, 1, 2].map(|i| u[i] + t * d[i]));
            let (f0, fp, fm) = (at(0.0), at(s), at(-s));
            let t = s * (fm - fp) / (2.0 * (fp - 2.0 * f0 + fm));
            u = [0, 1, 2].map(|i| u[i] + t * d[i]);
            let g1 = grad(&u);
            let beta = g1.iter().map(|v| v * v).sum::<f64>() / g.iter().map(|v| v * v).sum::<f64>().max(f64::MIN_POSITIVE);
            d = [0, 1, 2].map(|i| -g1[i] + beta * d[i]);
            g = g1;
        }
    }
    u
}

fn random_stm(rng: &mut SplitMix64) -> Stm {
    // A real STM (symplectic) with some coupling: the oscillator over a
    // random 2–20 days, its velocity columns perturbed by 10 %.
    let mut s = oscillator_stm((2.0 + 18.0 * 0.5 * (1.0 + rng.uniform())) * DAY);
    for row in s.0.iter_mut() {
        for v in row.iter_mut() {
            *v *= 1.0 + 0.1 * rng.uniform();
        }
    }
    s
}

#[test]
fn dg_is_the_minimiser_of_its_cost() {
    let mut rng = SplitMix64(11);
    for trial in 0..50 {
        let stm = random_stm(&mut rng);
        let dx: StateDev = [0, 1, 2, 3, 4, 5].map(|i| if i < 3 { 10.0 } else { 1e-4 } * rng.uniform());
        let q = 10f64.powf(6.0 + 6.0 * rng.uniform());
        let dv = solve(&dx, &stm, q).unwrap();
        let u_ref = minimise(&dx, &stm, q, 1e-3);
        // Rounding in the differences is ~ε J / h, far below 1e-6.
        assert!(dist(&dv.0, &u_ref) <= 1e-6 * norm(&u_ref), "trial {trial}: {:?} vs {:?}", dv.0, u_ref);
        // And no nearby impulse is cheaper.
        let j = cost(&dx, &stm, q, &dv.0);
        for i in 0..3 {
            for e in [1e-7, -1e-7] {
                let mut u = dv.0;
                u[i] += e;
                assert!(cost(&dx, &stm, q, &u) >= j);
            }
        }
    }
}

#[test]
fn dg_reference_case_matches_the_minimiser() {
    let (dx, stm, q) = reference_dg();
    let dv = solve(&dx, &stm, q).unwrap();
    let u_ref = minimise(&dx, &stm, q, 1e-3);
    assert!(dist(&dv.0, &u_ref) <= 1e-6 * norm(&u_ref));
}

#[test]
fn q_zero_nulls_the_position_deviation() {
    let mut rng = SplitMix64(12);
    for _ in 0..100 {
        let stm = random_stm(&mut rng);
        let dx: StateDev = [0, 1, 2, 3, 4, 5].map(|i| if i < 3 { 10.0 } else { 1e-4 } * rng.uniform());
        let dv = solve(&dx, &stm, 0.0).unwrap();
        let mut x = dx;
        for i in 0..3 {
            x[3 + i] += dv.0[i];
        }
        let x1 = stm.apply(&x);
        // Rounding scale: the largest term of Φrr δr + Φrv (δv + Δv).
        let size = stm.apply(&[dx[0], dx[1], dx[2], 0.0, 0.0, 0.0])[..3].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(norm(&x1[..3]) <= 1e-12 * size, "{:?}", &x1[..3]);
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (dx, stm, q) = reference_dg();
    assert_eq!(solve(&dx, &stm, -1.0), Err(DgError::BadWeight));
    assert_eq!(solve(&dx, &stm, f64::NAN), Err(DgError::BadWeight));
    let mut bad = dx;
    bad[4] = f64::NAN;
    assert_eq!(solve(&bad, &stm, q), Err(DgError::NonFiniteInput));
    let mut s = stm;
    s.0[2][5] = f64::INFINITY;
    assert_eq!(solve(&dx, &s, q), Err(DgError::NonFiniteInput));
    // Φrv = 0 with q = 0: no impulse moves the position, M is singular.
    let mut s = Stm::IDENTITY;
    s.0[0][0] = 2.0;
    assert!(matches!(solve(&dx, &s, 0.0), Err(DgError::Singular { .. })));
    assert_eq!(DeltaV::ZERO.norm_kms(), 0.0);
}
