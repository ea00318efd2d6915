//! Free target times (docs/METHODS.md §2, "Free target times"): the flight
//! code eliminates each free C/A shift `τ` by its event's trigger row; here
//! `τ` is an explicit unknown of zero cost and the problem is solved by its
//! own KKT system, with the bound, the plan's fields and the update's.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[allow(unused_imports)]
mod common;
use common::{gauss_solve, Mat};
use guidance_core::exec::{solve_tcm, Guidance, Solution};
use guidance_core::fixtures::reference_plan;
use guidance_core::guidance_update::{GuidanceError, LawUpdate};
use guidance_core::plan::{DecodeError, EventKind, Field, GuidanceLaw, NavSource, Plan, PlanError, RowKind, PLAN_VERSION};
use guidance_core::tg::{self, SolveCase, TgProblem, TgSettings};
use guidance_core::StateDev;

/// The free events of these tests: the fixture's second and third flybys.
const FREE: [usize; 2] = [1, 2];

fn plan_with_free(bound_s: f64) -> Plan {
    let mut plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    for e in FREE {
        assert_eq!(plan.events[e].kind, EventKind::Flyby);
        plan.events[e].free_time_s = bound_s;
    }
    plan.validate().unwrap();
    plan
}

fn deviation() -> StateDev {
    [40.0, -25.0, 30.0, 2.0e-4, -1.5e-4, 0.8e-4]
}

/// TCM `k`'s problem with the free events' shifts as unknowns after the
/// impulses (`fixed`: an event whose shift is given, moved to the
/// right-hand side), each row weighted: `W [B C] [Δv; τ] = W rhs`. Then
/// `min ½‖Δv‖²` (zero cost on `τ`) by its KKT system
/// `[[H, Aᵀ], [A, 0]] [x; λ] = [0; b]`, `H = diag(1…1, 0…0)`.
fn kkt_with_times(plan: &Plan, k: usize, dx: &StateDev, fixed: &[(usize, f64)]) -> (Vec<f64>, Vec<f64>) {
    let free: Vec<usize> = FREE.iter().copied().filter(|e| plan.targets(k, *e) && !fixed.iter().any(|(f, _)| f == e)).collect();
    let n = 3 * (plan.tcms.len() - k);
    let (mut a, mut b): (Mat, Vec<f64>) = (Vec::new(), Vec::new());
    for i in plan.rows_ahead(k) {
        let spec = &plan.rows[i];
        let e = usize::from(spec.event);
        let t_e = plan.events[e].epoch;
        let mut line = vec![0.0; n + free.len()];
        for (j, s) in spec.sens[k..].iter().enumerate() {
            if plan.tcms[k + j].epoch < t_e {
                line[3 * j..3 * j + 3].copy_from_slice(&s[3..]);
            }
        }
        let mut rhs = -spec.sens[k].iter().zip(dx).map(|(p, q)| p * q).sum::<f64>();
        if let Some(c) = free.iter().position(|f| *f == e) {
            line[n + c] = spec.rate;
        }
        if let Some((_, tau)) = fixed.iter().find(|(f, _)| *f == e) {
            rhs -= spec.rate * tau;
        }
        a.push(line.iter().map(|v| v * spec.weight).collect());
        b.push(spec.weight * rhs);
    }
    let (m, nx) = (a.len(), n + free.len());
    let mut kkt = vec![vec![0.0; nx + m]; nx + m];
    for (i, row) in kkt.iter_mut().enumerate().take(n) {
        row[i] = 1.0;
    }
    for (r, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            kkt[j][nx + r] = *v;
            kkt[nx + r][j] = *v;
        }
    }
    let mut rhs = vec![0.0; nx + m];
    rhs[nx..].copy_from_slice(&b);
    let x = gauss_solve(kkt, rhs);
    (x[..n].to_vec(), x[n..nx].to_vec())
}

fn flat_dv(sol: &tg::TgSolution<24, 12>, tcms: usize) -> Vec<f64> {
    sol.dv[..tcms].iter().flat_map(|d| d.0).collect()
}

fn close(a: &[f64], b: &[f64], rel: f64) {
    let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= rel * scale, "entry {i}: {x:e} against {y:e} (scale {scale:e})");
    }
}

/// Unbounded (a window far wider than the shifts), the elimination gives
/// the impulses and the shifts of the KKT system with `τ` explicit, at
/// every TCM that has a free event ahead; the trigger rows leave the rows
/// and every remaining row is met.
#[test]
fn eliminating_a_free_time_solves_the_problem_with_the_time_as_an_unknown() {
    let plan = plan_with_free(1.0e7);
    let dx = deviation();
    let mut checked = 0;
    for k in 0..plan.tcms.len() {
        let ahead: Vec<usize> = FREE.iter().copied().filter(|e| plan.targets(k, *e)).collect();
        let mut p = TgProblem::<24, 12>::new();
        plan.tg_problem(k, &dx, &mut p);
        assert_eq!(p.times.len(), ahead.len(), "TCM {k}");
        assert_eq!(p.rows.len() + p.times.len(), plan.rows_ahead(k).count());
        let sol = tg::solve_with_times(&mut p, &TgSettings::default()).unwrap();
        if sol.case != SolveCase::Exact {
            // The last TCMs: more rows than impulses (the end state).
            assert!(p.rows.len() > 3 * p.tcms, "TCM {k}: {} rows, {} TCMs", p.rows.len(), p.tcms);
            continue;
        }
        let (dv, tau) = kkt_with_times(&plan, k, &dx, &[]);
        close(&flat_dv(&sol, plan.tcms.len() - k), &dv, 1e-8);
        close(&sol.times_s[..ahead.len()], &tau, 1e-8);
        for (r, row) in sol.residuals.iter().zip(&p.rows) {
            assert!((r * row.weight).abs() < 1e-9, "TCM {k}: residual {r:e}");
        }
        checked += usize::from(!ahead.is_empty());
    }
    assert!(checked >= 2, "{checked} TCMs with a free event ahead");
}

/// A window narrower than the free solution's shift: the time is fixed at
/// the bound, and the answer is the KKT system's with that shift given.
/// With a zero window on every event the answer is the fixed-time problem.
#[test]
fn a_shift_beyond_its_window_is_held_at_the_bound() {
    let dx = deviation();
    let free = plan_with_free(1.0e7);
    let k = 0;
    let mut p = TgProblem::<24, 12>::new();
    free.tg_problem(k, &dx, &mut p);
    let unbounded = tg::solve_with_times(&mut p, &TgSettings::default()).unwrap();
    let (t1, t2) = (unbounded.times_s[0], unbounded.times_s[1]);
    assert!(t1.abs() > 1e-3 && t2.abs() > 1e-3, "shifts {t1} s, {t2} s");
    // Event 1's window at half its free shift, event 2's wide.
    let mut plan = free.clone();
    plan.events[FREE[0]].free_time_s = 0.5 * t1.abs();
    let mut p = TgProblem::<24, 12>::new();
    plan.tg_problem(k, &dx, &mut p);
    let sol = tg::solve_with_times(&mut p, &TgSettings::default()).unwrap();
    assert_eq!(sol.times_s[0], 0.5 * t1);
    assert_eq!(p.times[0].fixed_s, Some(0.5 * t1));
    assert_eq!(p.times[1].fixed_s, None);
    let (dv, tau) = kkt_with_times(&plan, k, &dx, &[(FREE[0], 0.5 * t1)]);
    close(&flat_dv(&sol, plan.tcms.len()), &dv, 1e-8);
    close(&sol.times_s[1..2], &tau, 1e-8);
    // Fixed times: the same rows, the same answer as before free times.
    let fixed = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let mut p = TgProblem::<24, 12>::new();
    fixed.tg_problem(k, &dx, &mut p);
    assert!(p.times.is_empty());
    let plain = tg::solve(&p, &TgSettings::default()).unwrap();
    assert_eq!(tg::solve_with_times(&mut p, &TgSettings::default()).unwrap(), plain);
    let (dv, _) = kkt_with_times(&fixed, k, &dx, &[(FREE[0], 0.0), (FREE[1], 0.0)]);
    close(&flat_dv(&plain, fixed.tcms.len()), &dv, 1e-8);
}

/// The plan's free times round-trip through the frame; a negative or
/// non-finite window, a window on a fixed epoch and a free event's
/// trigger without a positive rate are refused by field; a frame of the
/// previous version is refused by its version; the update about the
/// nominal gives the plan's command bit for bit, and one whose free
/// trigger has no rate is refused by row.
#[test]
fn free_times_round_trip_and_bad_ones_are_refused() {
    let plan = plan_with_free(1800.0);
    let mut buf = vec![0u8; 1 << 16];
    let bytes = plan.encode(&mut buf).unwrap().to_vec();
    assert_eq!(Plan::decode(&bytes).unwrap(), plan);
    let end = plan.events.iter().position(|e| e.kind == EventKind::FixedEpoch).unwrap();
    let trigger = plan.rows.iter().position(|r| usize::from(r.event) == FREE[0] && r.kind == RowKind::Trigger).unwrap();
    let refused = |edit: &dyn Fn(&mut Plan), field: Field, index: usize| {
        let mut p = plan.clone();
        edit(&mut p);
        assert_eq!(p.validate(), Err(PlanError::BadValue { field, index: index as u16 }));
    };
    refused(&|p| p.events[FREE[0]].free_time_s = -1.0, Field::EventFreeTime, FREE[0]);
    refused(&|p| p.events[FREE[0]].free_time_s = f64::NAN, Field::EventFreeTime, FREE[0]);
    refused(&|p| p.events[end].free_time_s = 60.0, Field::EventFreeTime, end);
    refused(&|p| p.rows[trigger].rate = 0.0, Field::RowRate, trigger);
    refused(&|p| p.rows[trigger + 1].rate = f64::INFINITY, Field::RowRate, trigger + 1);
    let mut old = bytes.clone();
    old[4..6].copy_from_slice(&(PLAN_VERSION - 1).to_le_bytes());
    assert_eq!(Plan::<12, 24, 256>::decode(&old), Err(DecodeError::UnsupportedVersion { found: PLAN_VERSION - 1 }));

    let dx = deviation();
    let u = Guidance::<12, 24>::nominal(&plan, 0).unwrap();
    u.check(&plan, plan.id(), 0).unwrap();
    let (mut s1, mut s2) = (TgProblem::new(), TgProblem::new());
    let Solution::Target(about) = solve_tcm(&plan, 0, &dx, Some(&u), &mut s1).unwrap() else { panic!() };
    let Solution::Target(own) = solve_tcm(&plan, 0, &dx, None::<&Guidance<12, 24>>, &mut s2).unwrap() else { panic!() };
    assert_eq!(about, own);
    assert_eq!(s1.times.len(), 2);
    let mut bad = u.clone();
    let LawUpdate::Target { rows } = &mut bad.law else { panic!() };
    let at = plan.rows_ahead(0).position(|i| i == trigger).unwrap();
    rows[at].rate = -1.0;
    assert_eq!(bad.check(&plan, plan.id(), 0), Err(GuidanceError::TriggerRate { row: at as u16 }));
}
