//! The executive: closed-loop runs of the reference timeline, refused
//! inputs that leave the state unchanged, and a step fuzz.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::SplitMix64;
use guidance_core::exec::{status, Executive, Input, NavFix, StepError, TcmOutcome};
use guidance_core::fixtures::{reference_fix, reference_plan};
use guidance_core::od::{Measurement, Observable, Observer, OdError};
use guidance_core::plan::{GuidanceLaw, NavSource, Plan};
use guidance_core::tg::TgSettings;
use guidance_core::{DeltaV, Epoch, StateDev, Stm};

const X0: StateDev = [4.0, -5.0, 3.0, 1.0e-5, -0.7e-5, 0.4e-5];

fn tg() -> GuidanceLaw {
    GuidanceLaw::Target(TgSettings::default())
}

/// Fly the plan's chain with linear truth `δx`, feeding the executive
/// `inputs(node, δx)` at each node and applying every command at its
/// epoch. Returns the truth before each TCM and the commands.
fn fly(exec: &mut Executive, mut inputs: impl FnMut(usize, &StateDev) -> Vec<Input>) -> (Vec<StateDev>, Vec<DeltaV>, u32) {
    let plan = exec.plan().clone();
    let mut x = X0;
    let mut before = Vec::new();
    let mut pending: Vec<(Epoch, DeltaV)> = Vec::new();
    let mut commands = Vec::new();
    let mut all_status = 0;
    for (i, node) in plan.nodes.iter().enumerate() {
        if i > 0 {
            x = node.stm.apply(&x);
        }
        if let Some(k) = plan.tcms.iter().position(|s| s.epoch == node.epoch) {
            before.push(x);
            let (_, dv) = pending.iter().find(|(e, _)| *e == node.epoch).copied().unwrap_or((node.epoch, DeltaV::ZERO));
            assert_eq!(commands.len(), k + 1, "TCM {k} not commanded before its epoch");
            for j in 0..3 {
                x[3 + j] += dv.0[j];
            }
        }
        let mut ins = inputs(i, &x);
        ins.push(Input::Tick);
        for input in ins {
            let out = exec.step(node.epoch, &input).unwrap();
            all_status |= out.status;
            if let Some(c) = out.command {
                assert_eq!(c.epoch, plan.tcms[usize::from(c.tcm)].epoch);
                pending.push((c.epoch, c.dv));
                commands.push(c.dv);
            }
        }
    }
    (before, commands, all_status)
}

/// Linear miss of every row after the maneuvers: `sens₀·δx(t₀) + Σⱼ
/// sensⱼ,ᵥ·Δvⱼ` over the TCMs before the event, with the size of the
/// terms for a relative tolerance.
fn misses(plan: &Plan, x_tcm0: &StateDev, dv: &[DeltaV]) -> Vec<(f64, f64)> {
    plan.rows
        .iter()
        .map(|row| {
            let t_e = plan.events[usize::from(row.event)].epoch;
            let free = row.sens[0].iter().zip(x_tcm0).map(|(c, x)| c * x).sum::<f64>();
            let (mut miss, mut size) = (free, free.abs());
            for (j, slot) in plan.tcms.iter().enumerate() {
                if slot.epoch < t_e {
                    let t: f64 = (0..3).map(|i| row.sens[j][3 + i] * dv[j].0[i]).sum();
                    miss += t;
                    size += t.abs();
                }
            }
            (miss, size)
        })
        .collect()
}

#[test]
fn target_guidance_with_perfect_fixes_meets_every_target() {
    let plan = reference_plan(tg(), NavSource::GroundFix);
    let mut exec = Executive::new(plan.clone()).unwrap();
    let (before, dv, all) = fly(&mut exec, |i, x| {
        let e = plan.nodes[i].epoch;
        if plan.tcms.iter().any(|s| s.od_end == e) {
            vec![Input::Fix(NavFix { epoch: e, dx: *x, var: [1.0, 1.0, 1.0, 1e-12, 1e-12, 1e-12] })]
        } else {
            vec![]
        }
    });
    assert_eq!(dv.len(), 8);
    assert!(all & status::TIMELINE_DONE != 0 && all & status::SOLVE_FAILED == 0);
    // The last two TCMs face more rows than unknowns (posedness), yet
    // with perfect knowledge the earlier plan still meets all of them.
    assert!(all & status::LEAST_SQUARES != 0);
    for (r, (miss, size)) in misses(&plan, &before[0], &dv).into_iter().enumerate() {
        assert!(miss.abs() <= 1e-9 * size, "row {r}: miss {miss} of {size}");
    }
    assert_eq!(exec.state().counters.commands, 8);
    assert_eq!(exec.state().counters.fixes, 8);
    // Total cost is about the size of a real clean-up sequence.
    let total: f64 = dv.iter().map(|d| d.norm_kms()).sum();
    assert!(total > 0.0 && total < 1.0, "{total} km/s");
}

#[test]
fn differential_guidance_runs_the_same_timeline() {
    let plan = reference_plan(GuidanceLaw::Differential { q_s2: 0.0 }, NavSource::GroundFix);
    let mut exec = Executive::new(plan.clone()).unwrap();
    let (before, dv, all) = fly(&mut exec, |i, x| {
        let e = plan.nodes[i].epoch;
        if plan.tcms.iter().any(|s| s.od_end == e) {
            vec![Input::Fix(NavFix { epoch: e, dx: *x, var: [1.0; 6] })]
        } else {
            vec![]
        }
    });
    assert_eq!((dv.len(), all & status::SOLVE_FAILED), (8, 0));
    // q = 0: each TCM nulls the position deviation at the next guidance
    // epoch, so δr at TCMs 2..8 is rounding.
    for x in &before[1..] {
        assert!(x[..3].iter().all(|v| v.abs() < 1e-6), "{x:?}");
    }
}

/// The onboard-filter run: range from a distant station and the direction
/// of Jupiter (the origin) at every node of every arc, with one planted
/// 20σ range outlier.
#[test]
fn onboard_filter_uses_measurements_and_gates_an_outlier() {
    let plan = reference_plan(tg(), NavSource::OnboardFilter);
    let mut exec = Executive::new(plan.clone()).unwrap();
    let station = Observer { r: [-7.4e8, 1.2e8, 4.0e7], v: [1.0, -20.0, 3.0] };
    let body = Observer::default();
    let mut rng = SplitMix64(41);
    let mut planted = false;
    let mut count = 0;
    let plan2 = plan.clone();
    let (before, dv, all) = fly(&mut exec, |i, x| {
        let node = &plan2.nodes[i];
        let in_arc = plan2.tcms.iter().any(|s| node.epoch >= s.od_start && node.epoch <= s.od_end);
        if !in_arc {
            return vec![];
        }
        let truth: StateDev = core::array::from_fn(|j| node.nominal[j] + x[j]);
        let mut v = Vec::new();
        for (kind, obs, sigma) in
            [(Observable::Range, station, 1e-3), (Observable::RightAscension, body, 1e-6), (Observable::Declination, body, 1e-6)]
        {
            let h = kind.model(&truth, &obs).unwrap().0;
            let noise = sigma * (0..12).map(|_| rng.uniform()).sum::<f64>() * 0.5;
            let outlier = if !planted && i > 20 && kind == Observable::Range { 20.0 * sigma } else { 0.0 };
            planted |= outlier != 0.0;
            v.push(Input::Measurement(Measurement { epoch: node.epoch, kind, value: h + noise + outlier, sigma, observer: obs }));
            count += 1;
        }
        v
    });
    let c = exec.state().counters;
    assert_eq!(c.measurements_rejected, 1);
    assert_eq!(c.measurements_used, count - 1);
    assert!(all & status::REJECTED != 0 && all & status::MEASUREMENT_USED != 0);
    assert_eq!((dv.len(), c.commands), (8, 8));
    // Navigated on its own data, every row lands inside its tolerance
    // (weight = 1/tolerance); the uncontrolled terms are up to 25× larger.
    for (r, (miss, _)) in misses(&plan, &before[0], &dv).into_iter().enumerate() {
        assert!((miss * plan.rows[r].weight).abs() < 1.0, "row {r}: miss {miss}");
    }
}

#[test]
fn refused_steps_are_typed_errors_and_change_nothing() {
    let plan = reference_plan(tg(), NavSource::GroundFix);
    let fix = reference_fix(&plan);
    let mut exec = Executive::new(plan.clone()).unwrap();
    exec.step(Epoch(plan.start.0 + 86_400.0), &Input::Tick).unwrap();
    let before = exec.state().clone();
    let m = Measurement { epoch: fix.epoch, kind: Observable::Range, value: 1.0, sigma: 1.0, observer: Observer::default() };
    let cases: Vec<(Epoch, Input, StepError)> = vec![
        (Epoch(f64::NAN), Input::Tick, StepError::NonFiniteEpoch),
        (Epoch(plan.end.0 + 1.0), Input::Tick, StepError::OutsidePlan { epoch: Epoch(plan.end.0 + 1.0) }),
        (plan.start, Input::Tick, StepError::OutOfOrder { epoch: plan.start, last: Epoch(plan.start.0 + 86_400.0) }),
        (fix.epoch, Input::Fix(NavFix { dx: [f64::NAN; 6], ..fix }), StepError::BadFix),
        (fix.epoch, Input::Fix(NavFix { var: [0.0; 6], ..fix }), StepError::BadFix),
        (Epoch(fix.epoch.0 - 1.0), Input::Fix(fix), StepError::FutureInput { epoch: fix.epoch }),
        (
            fix.epoch,
            Input::Fix(NavFix { epoch: Epoch(fix.epoch.0 - 60.0), ..fix }),
            StepError::FixNotExpected { epoch: Epoch(fix.epoch.0 - 60.0) },
        ),
        (fix.epoch, Input::Measurement(m), StepError::MeasurementNotExpected { epoch: fix.epoch }),
        (fix.epoch, Input::Measurement(Measurement { value: f64::NAN, ..m }), StepError::Filter(OdError::NonFiniteInput)),
    ];
    for (epoch, input, err) in cases {
        assert_eq!(exec.step(epoch, &input), Err(err));
        assert_eq!(exec.state(), &before, "{err}");
    }
    // On board, a measurement between nodes is refused the same way.
    let mut onboard = Executive::new(reference_plan(tg(), NavSource::OnboardFilter)).unwrap();
    let s0 = onboard.state().clone();
    let odd = Epoch(plan.tcms[0].od_start.0 + 1.0);
    assert_eq!(onboard.step(odd, &Input::Measurement(Measurement { epoch: odd, ..m })), Err(StepError::NotANode { epoch: odd }));
    assert_eq!(onboard.state(), &s0);
}

#[test]
fn a_failed_solve_commands_nothing() {
    // DG with q = 0 and Φrv = 0 cannot move the position: singular.
    let mut plan = reference_plan(GuidanceLaw::Differential { q_s2: 0.0 }, NavSource::GroundFix);
    plan.tcms[0].dg_stm = Stm::IDENTITY;
    let fix = reference_fix(&plan);
    let mut exec = Executive::new(plan).unwrap();
    let out = exec.step(fix.epoch, &Input::Fix(fix)).unwrap();
    assert!(out.command.is_none());
    assert_ne!(out.status & status::SOLVE_FAILED, 0);
    assert!(matches!(exec.state().outcomes[0], TcmOutcome::SolveFailed(_)));
    assert_eq!(exec.state().counters.solve_failures, 1);
}

#[test]
fn missing_fix_and_missed_tcm_are_reported() {
    let plan = reference_plan(tg(), NavSource::GroundFix);
    let mut exec = Executive::new(plan.clone()).unwrap();
    // Arc 0 ends without a fix: no command, NO_FIX.
    let out = exec.step(plan.tcms[0].od_end, &Input::Tick).unwrap();
    assert!(out.command.is_none() && out.status & status::NO_FIX != 0);
    // Jump past TCM 1's epoch: missed.
    let out = exec.step(plan.tcms[1].epoch, &Input::Tick).unwrap();
    assert!(out.status & status::MISSED != 0);
    assert_eq!(exec.state().outcomes[..2], [TcmOutcome::NoFix, TcmOutcome::Missed]);
    let report = exec.next_cutoff();
    assert_eq!(report, Some(plan.tcms[2].od_end));
    exec.reset();
    assert_eq!(exec.next_cutoff(), Some(plan.tcms[0].od_end));
}

#[test]
fn step_never_panics_and_errors_never_change_the_state() {
    let mut rng = SplitMix64(42);
    // Steps accepted, steps refused, commands issued.
    let mut outcomes = [0usize; 3];
    for law in [tg(), GuidanceLaw::Differential { q_s2: 1e10 }] {
        for nav in [NavSource::GroundFix, NavSource::OnboardFilter] {
            let plan = reference_plan(law, nav);
            let mut exec = Executive::new(plan.clone()).unwrap();
            let span = plan.end.0 - plan.start.0;
            let pick = |rng: &mut SplitMix64| -> f64 {
                match rng.next_u64() % 6 {
                    0 => f64::NAN,
                    1 => plan.nodes[(rng.next_u64() as usize) % plan.nodes.len()].epoch.0,
                    2 => plan.tcms[(rng.next_u64() as usize) % plan.tcms.len()].od_end.0,
                    3 => 1e300 * rng.uniform(),
                    _ => plan.start.0 + span * 0.5 * (1.0 + rng.uniform()),
                }
            };
            for _ in 0..3000 {
                let epoch = Epoch(pick(&mut rng));
                let e2 = Epoch(pick(&mut rng));
                let val = |rng: &mut SplitMix64| if rng.next_u64().is_multiple_of(20) { f64::INFINITY } else { 10.0 * rng.uniform() };
                let input = match rng.next_u64() % 3 {
                    0 => Input::Tick,
                    1 => Input::Fix(NavFix {
                        epoch: e2,
                        dx: core::array::from_fn(|_| val(&mut rng)),
                        var: core::array::from_fn(|_| val(&mut rng)),
                    }),
                    _ => Input::Measurement(Measurement {
                        epoch: e2,
                        kind: [Observable::Range, Observable::RangeRate, Observable::RightAscension, Observable::Declination]
                            [(rng.next_u64() % 4) as usize],
                        value: val(&mut rng) * 1e8,
                        sigma: val(&mut rng),
                        observer: Observer { r: core::array::from_fn(|_| val(&mut rng) * 1e8), v: core::array::from_fn(|_| val(&mut rng)) },
                    }),
                };
                let before = exec.state().clone();
                match exec.step(epoch, &input) {
                    Ok(out) => {
                        assert!(out.command.is_none_or(|c| c.dv.is_finite()));
                        outcomes[0] += 1;
                        outcomes[2] += usize::from(out.command.is_some());
                    }
                    Err(_) => {
                        assert_eq!(exec.state(), &before);
                        outcomes[1] += 1;
                    }
                }
                if rng.next_u64().is_multiple_of(200) {
                    exec.reset();
                }
            }
        }
    }
    // Both paths are exercised, commands included (254, 11 746 and 38 with
    // this seed): a change that refused every step, or accepted every one,
    // would leave half of the property unchecked.
    println!("steps accepted, refused, commands: {outcomes:?}");
    assert!(outcomes[0] >= 100 && outcomes[1] >= 1000 && outcomes[2] >= 10, "{outcomes:?}");
}
