//! Target guidance against independent derivations: the KKT system, the
//! weighted normal equations and null-space perturbations.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;
use guidance_core::fixtures::{reference_plan, reference_tg_problem};
use guidance_core::plan::{GuidanceLaw, NavSource, PlanError, RowKind, TargetRowSpec};
use guidance_core::tg::{solve, SolveCase, SolveMethod, TgError, TgProblem, TgRow, TgSettings};

type Problem = TgProblem<24, 12>;

/// A random problem: `m` rows, `tcms` TCMs, row scales spread over six
/// decades with matching weights (as real rows in km, rad and km²/s are),
/// and each row's later TCMs zeroed with probability ½ (causality).
fn random_problem(rng: &mut SplitMix64, m: usize, tcms: usize, causal: bool) -> Problem {
    let mut p = Problem { tcms, ..Problem::new() };
    for _ in 0..m {
        let scale = 10f64.powf(3.0 * rng.uniform());
        let last = if causal && rng.uniform() > 0.0 { 1 + (rng.next_u64() as usize) % tcms } else { tcms };
        let mut row = TgRow { b: [[0.0; 3]; 12], rhs: scale * rng.uniform(), weight: 1.0 / scale };
        for blk in row.b.iter_mut().take(last) {
            *blk = [0, 1, 2].map(|_| scale * 1e5 * rng.uniform());
        }
        p.rows.push(row).unwrap();
    }
    p
}

/// `W B` and `W rhs` of a problem as dense matrices.
fn weighted(p: &Problem) -> (Mat, Vec<f64>) {
    let n = 3 * p.tcms;
    let a = p.rows.iter().map(|r| r.b.as_flattened()[..n].iter().map(|v| v * r.weight).collect()).collect();
    let b = p.rows.iter().map(|r| r.rhs * r.weight).collect();
    (a, b)
}

fn flat_dv(sol: &guidance_core::tg::TgSolution<24, 12>, tcms: usize) -> Vec<f64> {
    sol.dv.iter().take(tcms).flat_map(|d| d.0).collect()
}

#[test]
fn exact_case_equals_the_kkt_solution_and_meets_every_row() {
    let mut rng = SplitMix64(1);
    let mut kept = 0;
    for trial in 0..300 {
        let tcms = 1 + (rng.next_u64() as usize) % 12;
        let m = 1 + (rng.next_u64() as usize) % (3 * tcms).min(24);
        let p = random_problem(&mut rng, m, tcms, false);
        let sol = solve(&p, &TgSettings::default()).unwrap();
        assert_eq!(sol.case, SolveCase::Exact, "trial {trial}");
        let (a, b) = weighted(&p);
        // Well posed: κ(W B) ≤ 300. The Cholesky path solves with
        // W B Bᵀ W, whose forward error bound is ~κ²·ε ≈ 1e-11, so 1e-10
        // is a bound it must meet (Higham, *Accuracy and Stability*, §21).
        if condition(&a) > 300.0 {
            continue;
        }
        kept += 1;
        let x_ref = kkt_min_norm(&a, &b);
        let x = flat_dv(&sol, tcms);
        assert!(dist(&x, &x_ref) <= 1e-10 * norm(&x_ref), "trial {trial}: {} vs {}", dist(&x, &x_ref), norm(&x_ref));
        // Every row met: residual relative to the row's own size.
        for (i, row) in p.rows.iter().enumerate() {
            let size = row.rhs.abs().max(
                row.b.as_flattened().iter().zip(x.iter().chain(std::iter::repeat(&0.0))).map(|(c, v)| (c * v).abs()).fold(0.0, f64::max),
            );
            assert!(sol.residuals[i].abs() <= 1e-12 * size, "trial {trial} row {i}: {}", sol.residuals[i]);
        }
        assert!(sol.dv.iter().skip(tcms).all(|d| d.0 == [0.0; 3]));
    }
    assert!(kept > 200, "only {kept} well-posed trials");
}

#[test]
fn reference_problem_equals_kkt() {
    let p = reference_tg_problem();
    assert_eq!((p.rows.len(), p.tcms), (15, 8));
    let sol = solve(&p, &TgSettings::default()).unwrap();
    assert_eq!((sol.case, sol.method, sol.rank), (SolveCase::Exact, SolveMethod::Cholesky, 15));
    let (a, b) = weighted(&p);
    let x_ref = kkt_min_norm(&a, &b);
    assert!(dist(&flat_dv(&sol, 8), &x_ref) <= 1e-10 * norm(&x_ref));
}

/// Project `d` on the null space of `a`: `d − aᵀ (a aᵀ)⁻¹ a d`.
fn null_projection(a: &Mat, d: &[f64]) -> Vec<f64> {
    let y = gauss_solve(matmul(a, &transpose(a)), matvec(a, d));
    let back = matvec(&transpose(a), &y);
    d.iter().zip(back).map(|(p, q)| p - q).collect()
}

#[test]
fn no_feasible_perturbation_is_smaller() {
    let mut rng = SplitMix64(2);
    for trial in 0..100 {
        let tcms = 2 + (rng.next_u64() as usize) % 10;
        let m = 1 + (rng.next_u64() as usize) % (3 * tcms - 1).min(24);
        let p = random_problem(&mut rng, m, tcms, true);
        let sol = solve(&p, &TgSettings::default()).unwrap();
        let (a, _) = weighted(&p);
        let x = flat_dv(&sol, tcms);
        for _ in 0..10 {
            let d: Vec<f64> = (0..3 * tcms).map(|_| rng.uniform()).collect();
            let z = null_projection(&a, &d);
            if norm(&z) < 1e-6 * norm(&d) {
                continue;
            }
            // Optimality: Δv ⟂ null space, so ‖Δv + εz‖² = ‖Δv‖² + ε²‖z‖².
            let cos = x.iter().zip(&z).map(|(p, q)| p * q).sum::<f64>() / (norm(&x) * norm(&z));
            assert!(cos.abs() < 1e-9, "trial {trial}: cos {cos}");
            for eps in [1e-6, 1e-3, 1.0] {
                let e = eps * norm(&x) / norm(&z);
                let moved: Vec<f64> = x.iter().zip(&z).map(|(p, q)| p + e * q).collect();
                assert!(norm(&moved) > norm(&x), "trial {trial}: perturbation {eps} is smaller");
            }
        }
    }
}

#[test]
fn over_determined_case_equals_weighted_least_squares() {
    let mut rng = SplitMix64(3);
    for trial in 0..200 {
        let tcms = 1 + (rng.next_u64() as usize) % 7;
        let n = 3 * tcms;
        let m = n + 1 + (rng.next_u64() as usize) % (24 - n);
        let p = random_problem(&mut rng, m, tcms, false);
        let sol = solve(&p, &TgSettings::default()).unwrap();
        assert_eq!((sol.case, sol.method, sol.rank), (SolveCase::LeastSquares, SolveMethod::CompleteOrthogonal, n), "trial {trial}");
        let (a, b) = weighted(&p);
        let x_ref = normal_equations(&a, &b);
        let x = flat_dv(&sol, tcms);
        // The normal equations square the condition number; the random
        // weighted systems have κ(A) ≲ 1e3, so 1e-9 leaves margin.
        assert!(dist(&x, &x_ref) <= 1e-9 * norm(&x_ref), "trial {trial}");
        // Residuals are reported in row units: B Δv − rhs.
        let r_ref: Vec<f64> = matvec(&a, &x_ref).iter().zip(&b).zip(&p.rows).map(|((ax, b), row)| (ax - b) / row.weight).collect();
        for (i, r) in r_ref.iter().enumerate() {
            assert!((sol.residuals[i] - r).abs() <= 1e-8 * r.abs().max(1e-3 / p.rows[i].weight), "trial {trial} row {i}");
        }
    }
}

#[test]
fn causality_zeros_give_zero_impulses_and_are_built_from_the_plan() {
    // A TCM that no row depends on gets no impulse (minimum norm).
    let mut rng = SplitMix64(4);
    let mut p = random_problem(&mut rng, 5, 4, false);
    for row in p.rows.iter_mut() {
        row.b[3] = [0.0; 3];
    }
    let sol = solve(&p, &TgSettings::default()).unwrap();
    assert_eq!(sol.dv[3].0, [0.0; 3]);
    // The plan builds blocks only for TCMs before the row's event.
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    for k in 0..plan.tcms.len() {
        let mut prob = Problem::new();
        plan.tg_problem(k, &[1.0; 6], &mut prob);
        let ahead: Vec<&TargetRowSpec<12>> =
            plan.rows.iter().filter(|r| plan.events[r.event as usize].epoch > plan.tcms[k].epoch).collect();
        assert_eq!(prob.rows.len(), ahead.len());
        assert_eq!(prob.tcms, plan.tcms.len() - k);
        for (row, spec) in prob.rows.iter().zip(ahead) {
            let t_e = plan.events[spec.event as usize].epoch;
            for j in 0..prob.tcms {
                let before = plan.tcms[k + j].epoch < t_e;
                assert_eq!(row.b[j] != [0.0; 3], before, "tcm {k}, block {j}");
                if before {
                    assert_eq!(row.b[j], [spec.sens[k + j][3], spec.sens[k + j][4], spec.sens[k + j][5]]);
                }
            }
            assert_eq!(row.rhs, -spec.sens[k].iter().sum::<f64>());
        }
    }
}

#[test]
fn duplicated_trigger_rows_are_detected_by_plan_and_solver() {
    // In the plan: rejected on load.
    let mut plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let trigger = plan.rows.iter().find(|r| r.kind == RowKind::Trigger).unwrap().clone();
    plan.rows.push(trigger.clone()).unwrap();
    assert_eq!(plan.validate(), Err(PlanError::DuplicateTrigger { event: trigger.event }));
    // In the solver: the repeated row makes W B rank deficient; the
    // Cholesky pivot test catches it and the orthogonal path returns the
    // minimum-norm solution of the system without the copy.
    let mut rng = SplitMix64(5);
    let base = random_problem(&mut rng, 6, 4, false);
    let mut dup = base.clone();
    dup.rows.push(base.rows[2]).unwrap();
    let sol = solve(&dup, &TgSettings::default()).unwrap();
    assert_eq!((sol.case, sol.method, sol.rank), (SolveCase::LeastSquares, SolveMethod::CompleteOrthogonal, 6));
    let (a, b) = weighted(&base);
    let x_ref = kkt_min_norm(&a, &b);
    assert!(dist(&flat_dv(&sol, 4), &x_ref) <= 1e-9 * norm(&x_ref));
    // Nearly parallel rows (1e-6 rad apart) also leave the cheap path.
    let mut near = base.clone();
    let mut r = base.rows[0];
    r.b[0][0] *= 1.0 + 1e-6;
    near.rows.push(r).unwrap();
    assert_eq!(solve(&near, &TgSettings::default()).unwrap().method, SolveMethod::CompleteOrthogonal);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let mut rng = SplitMix64(6);
    let p = random_problem(&mut rng, 4, 3, false);
    let s = TgSettings::default();
    let mut q = p.clone();
    q.rows[1].b[2][1] = f64::NAN;
    assert_eq!(solve(&q, &s), Err(TgError::NonFiniteRow { row: 1 }));
    let mut q = p.clone();
    q.rows[3].rhs = f64::INFINITY;
    assert_eq!(solve(&q, &s), Err(TgError::NonFiniteRow { row: 3 }));
    let mut q = p.clone();
    q.rows[0].weight = 0.0;
    assert_eq!(solve(&q, &s), Err(TgError::BadWeight { row: 0 }));
    let mut q = p.clone();
    q.tcms = 13;
    assert_eq!(solve(&q, &s), Err(TgError::TooManyTcms { tcms: 13, capacity: 12 }));
    let mut q = p.clone();
    q.tcms = 0;
    assert_eq!(solve(&q, &s), Err(TgError::NoManeuverAhead));
    q.rows.clear();
    assert_eq!(solve(&q, &s).unwrap().method, SolveMethod::NoRows);
}
