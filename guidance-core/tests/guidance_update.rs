//! The ground's guidance update: about the nominal it changes no bit of
//! any command; about another reference it solves the system its terms
//! define (checked against independent solvers); its frame round-trips
//! and every corruption is refused; every bad update is refused by name
//! and leaves the executive as it was.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::needless_range_loop)]

mod common;
use common::{kkt_min_norm, normal_equations, SplitMix64};
use guidance_core::exec::{solve_tcm, status, Executive, Guidance, Input, NavFix, Solution};
use guidance_core::fixtures::{oscillator_stm, reference_plan};
use guidance_core::frame::{FrameError, MessageError};
use guidance_core::guidance_update::{GuidanceError, LawUpdate, UPDATE_VERSION};
use guidance_core::od::NavState;
use guidance_core::plan::{GuidanceLaw, NavSource, Plan};
use guidance_core::reference::Leg;
use guidance_core::tg::{TgProblem, TgSettings};
use guidance_core::{DeltaV, StateDev, Stm};

fn tg() -> GuidanceLaw {
    GuidanceLaw::Target(TgSettings::default())
}

fn dg() -> GuidanceLaw {
    GuidanceLaw::Differential { q_s2: 1.0e10 }
}

/// A deviation of the scenario's size, different per TCM.
fn deviation(rng: &mut SplitMix64) -> StateDev {
    core::array::from_fn(|i| (rng.uniform() - 0.5) * if i < 3 { 10.0 } else { 2e-5 })
}

fn fix(plan: &Plan, k: usize, dx: StateDev) -> NavFix {
    NavFix { epoch: plan.tcms[k].od_end, dx, var: [1.0, 16.0, 16.0, 1e-12, 16e-12, 16e-12] }
}

/// The commands and status words of the plan's timeline flown with a fix
/// at each cut-off, with (or without) the update about the nominal
/// uplinked before each.
fn commands(law: GuidanceLaw, with_update: bool) -> Vec<(DeltaV, u32)> {
    let plan = reference_plan(law, NavSource::GroundFix);
    let mut exec = Executive::new(plan.clone()).unwrap();
    let mut rng = SplitMix64(7);
    let mut out = Vec::new();
    for k in 0..plan.tcms.len() {
        if with_update {
            let u = Guidance::nominal(&plan, k as u8).unwrap();
            exec.update_guidance(&u).unwrap();
        }
        let o = exec.step(plan.tcms[k].od_end, &Input::Fix(fix(&plan, k, deviation(&mut rng)))).unwrap();
        out.push((o.command.unwrap().dv, o.status));
    }
    out
}

#[test]
fn an_update_about_the_nominal_changes_no_bit_of_any_command() {
    for law in [tg(), dg()] {
        let (plain, updated) = (commands(law, false), commands(law, true));
        assert_eq!(plain.len(), 8);
        for ((a, sa), (b, sb)) in plain.iter().zip(&updated) {
            assert_eq!(a.0.map(f64::to_bits), b.0.map(f64::to_bits), "{law:?}");
            assert_eq!(sa & status::RECENTRED, 0);
            assert_eq!(sb & !status::RECENTRED, *sa, "only the RECENTRED bit differs");
            assert_ne!(sb & status::RECENTRED, 0);
        }
    }
}

/// An update with its own sensitivities and constants: the executive
/// solves `B Δv = −B₀ δx̃ + κ` at minimum norm, as an independent KKT
/// solve of the system assembled from the update says.
#[test]
fn target_guidance_about_a_reference_solves_the_system_of_its_terms() {
    let plan = reference_plan(tg(), NavSource::GroundFix);
    let k = 2;
    let mut u = Guidance::nominal(&plan, k as u8).unwrap();
    let mut rng = SplitMix64(11);
    let LawUpdate::Target { rows } = &mut u.law else { panic!() };
    // Perturb every sensitivity by a few per cent and give each row a
    // constant of its tolerance's size.
    for (i, row) in rows.iter_mut().enumerate() {
        for s in row.sens.iter_mut().flatten() {
            *s *= 1.0 + 0.05 * (rng.uniform() - 0.5);
        }
        let w = plan.rows[plan.rows_ahead(k).nth(i).unwrap()].weight;
        row.constant = (rng.uniform() - 0.5) / w;
    }
    let dx = deviation(&mut rng);
    let mut scratch = TgProblem::new();
    let Solution::Target(sol) = solve_tcm(&plan, k, &dx, Some(&u), &mut scratch).unwrap() else { panic!() };
    // The same system, built here from the update alone.
    let LawUpdate::Target { rows } = &u.law else { panic!() };
    let t_k = plan.tcms[k].epoch;
    let n = 3 * (plan.tcms.len() - k);
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (row, i) in rows.iter().zip(plan.rows_ahead(k)) {
        let spec = &plan.rows[i];
        let t_e = plan.events[usize::from(spec.event)].epoch;
        let mut line = vec![0.0; n];
        for (j, s) in row.sens.iter().enumerate() {
            if plan.tcms[k + j].epoch < t_e && plan.tcms[k + j].epoch >= t_k {
                line[3 * j..3 * j + 3].copy_from_slice(&s[3..]);
            }
        }
        let b0: f64 = row.sens[0].iter().zip(&dx).map(|(p, q)| p * q).sum();
        // Weighted, as the solver equilibrates: W B Δv = W (−B₀δx̃ + κ).
        a.push(line.iter().map(|v| v * spec.weight).collect::<Vec<_>>());
        b.push(spec.weight * (row.constant - b0));
    }
    let x = kkt_min_norm(&a, &b);
    let got: Vec<f64> = sol.dv[..n / 3].iter().flat_map(|d| d.0).collect();
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (g, e) in got.iter().zip(&x) {
        assert!((g - e).abs() <= 1e-9 * scale, "{g} against {e}");
    }
}

/// DG about a reference minimises `‖δr‖² + q‖δv‖²` of `Φ(δx̃ + I_v Δv) + e`:
/// the same as an independent least-squares solve of the stacked system.
#[test]
fn differential_guidance_about_a_reference_is_the_least_squares_solution() {
    use guidance_core::dg::solve_about;
    let mut rng = SplitMix64(3);
    let phi = oscillator_stm(5.0 * 86_400.0);
    for q in [0.0, 1.0e10] {
        let dx = deviation(&mut rng);
        let e: StateDev = core::array::from_fn(|i| (rng.uniform() - 0.5) * if i < 3 { 50.0 } else { 1e-4 });
        let dv = solve_about(&dx, &phi, &e, q).unwrap();
        // Rows [Φrv; √q Φvv] u = −(Φ δx̃ + e) (position rows, then √q × velocity rows).
        let base: Vec<f64> = (0..6).map(|i| (0..6).map(|j| phi.0[i][j] * dx[j]).sum::<f64>() + e[i]).collect();
        let mut a = Vec::new();
        let mut b = Vec::new();
        for i in 0..6 {
            let s = if i < 3 { 1.0 } else { q.sqrt() };
            a.push((0..3).map(|j| s * phi.0[i][3 + j]).collect::<Vec<_>>());
            b.push(-s * base[i]);
        }
        let u = normal_equations(&a, &b);
        for j in 0..3 {
            assert!((dv.0[j] - u[j]).abs() <= 1e-9 * u[j].abs().max(1e-9), "q {q}: {} against {}", dv.0[j], u[j]);
        }
        // With e = 0 it is the plain law, bit for bit.
        let plain = guidance_core::dg::solve(&dx, &phi, q).unwrap();
        assert_eq!(plain, solve_about(&dx, &phi, &[0.0; 6], q).unwrap());
    }
}

#[test]
fn a_leg_carries_a_deviation_as_the_filter_does() {
    let mut rng = SplitMix64(5);
    let leg =
        Leg { stm: oscillator_stm(40_000.0), jump: core::array::from_fn(|i| (rng.uniform() - 0.5) * if i < 3 { 30.0 } else { 1e-3 }) };
    let dx = deviation(&mut rng);
    let mut nav = NavState::with_variances(guidance_core::Epoch(0.0), dx, [1.0; 6]);
    nav.propagate(guidance_core::Epoch(1.0), &leg.stm.matrix(), &nalgebra::Matrix6::zeros()).unwrap();
    nav.shift(&leg.jump, &[[0.0; 6]; 6]);
    assert_eq!(leg.carry(&dx).map(f64::to_bits), nav.dx.map(f64::to_bits));
}

fn encoded(u: &Guidance<12, 24>) -> Vec<u8> {
    let mut buf = vec![0u8; 1 << 16];
    u.encode(&mut buf).unwrap().to_vec()
}

#[test]
fn the_frame_round_trips_and_every_single_bit_error_or_truncation_is_refused() {
    for law in [tg(), dg()] {
        let plan = reference_plan(law, NavSource::GroundFix);
        let u = Guidance::nominal(&plan, 3).unwrap();
        let bytes = encoded(&u);
        let mut back = Guidance::empty();
        back.decode_into(&bytes).unwrap();
        assert_eq!(back, u);
        // CRC-32 detects every single-bit error.
        for bit in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            let mut slot = u.clone();
            assert!(slot.decode_into(&b).is_err(), "bit {bit} flipped and accepted");
        }
        for len in 0..bytes.len() {
            let mut slot = u.clone();
            assert_eq!(slot.decode_into(&bytes[..len]), Err(MessageError::Frame(FrameError::Truncated)), "length {len}");
            assert_eq!(slot, u, "a truncated frame changed the slot");
        }
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(back.decode_into(&long), Err(MessageError::Frame(FrameError::TrailingBytes)));
        let mut plan_frame = vec![0u8; 1 << 17];
        let p = plan.encode(&mut plan_frame).unwrap();
        assert_eq!(back.decode_into(p), Err(MessageError::Frame(FrameError::BadMagic)), "a plan is not an update");
        let mut v = bytes.clone();
        v[4] = 9;
        assert_eq!(back.decode_into(&v), Err(MessageError::Frame(FrameError::UnsupportedVersion { found: 9, supported: UPDATE_VERSION })));
    }
}

/// The executive's next command and legs, to compare before and after a
/// refused update.
fn after(exec: &Executive, plan: &Plan) -> (DeltaV, Vec<Leg>) {
    let mut e = exec.clone();
    let o = e.step(plan.tcms[1].od_end, &Input::Fix(fix(plan, 1, [1.0, 2.0, -3.0, 1e-6, 0.0, 2e-6]))).unwrap();
    (o.command.unwrap().dv, exec.legs().to_vec())
}

#[test]
fn every_bad_update_is_refused_by_name_and_changes_nothing() {
    let plan = reference_plan(tg(), NavSource::GroundFix);
    let dg_plan = reference_plan(dg(), NavSource::GroundFix);
    let mut exec = Executive::new(plan.clone()).unwrap();
    // TCM 0 computed: its updates are stale from now on.
    exec.step(plan.tcms[0].od_end, &Input::Fix(fix(&plan, 0, [1.0; 6].map(|v| v * 1e-3)))).unwrap();
    let good = Guidance::nominal(&plan, 1).unwrap();
    let reference = after(&exec, &plan);
    let id = exec.plan_id();
    let mut cases: Vec<(Guidance<12, 24>, GuidanceError)> = Vec::new();
    let with = |f: &dyn Fn(&mut Guidance<12, 24>)| {
        let mut u = good.clone();
        f(&mut u);
        u
    };
    cases.push((with(&|u| u.plan_id ^= 1), GuidanceError::WrongPlan { found: id ^ 1, expected: id }));
    cases.push((with(&|u| u.tcm = 40), GuidanceError::NoSuchTcm { tcm: 40 }));
    cases.push((with(&|u| u.cutoff.0 += 1.0), GuidanceError::WrongCutoff { tcm: 1 }));
    cases.push((Guidance::nominal(&plan, 0).unwrap(), GuidanceError::Stale { tcm: 0, next: 1 }));
    cases.push((
        Guidance::nominal(&dg_plan, 1)
            .map(|mut u| {
                u.plan_id = id;
                u
            })
            .unwrap(),
        GuidanceError::WrongLaw,
    ));
    cases.push((
        with(&|u| {
            if let LawUpdate::Target { rows } = &mut u.law {
                rows.pop();
            }
        }),
        GuidanceError::RowCount { found: 14, expected: 15 },
    ));
    cases.push((
        with(&|u| {
            if let LawUpdate::Target { rows } = &mut u.law {
                rows[2].sens.pop();
            }
        }),
        GuidanceError::SensCount { row: 2, found: 6, expected: 7 },
    ));
    cases.push((
        with(&|u| {
            if let LawUpdate::Target { rows } = &mut u.law {
                rows[4].constant = f64::NAN;
            }
        }),
        GuidanceError::NonFiniteRow { row: 4 },
    ));
    cases.push((
        with(&|u| {
            if let LawUpdate::Target { rows } = &mut u.law {
                rows[0].sens[1][3] = f64::INFINITY;
            }
        }),
        GuidanceError::NonFiniteRow { row: 0 },
    ));
    let tcm_node = plan.node_at(plan.tcms[1].epoch).unwrap() as u16;
    cases.push((with(&|u| u.first += 1), GuidanceError::Legs { first: good.first + 1, last: tcm_node + 1, tcm_node }));
    cases.push((
        with(&|u| {
            u.legs.clear();
        }),
        GuidanceError::Legs { first: good.first, last: good.first - 1, tcm_node },
    ));
    cases.push((with(&|u| u.legs[0].jump[2] = f64::NAN), GuidanceError::NonFiniteLeg { node: good.first }));
    assert_eq!(cases.len(), 12);
    for (u, why) in &cases {
        assert_eq!(exec.update_guidance(u), Err(*why));
        assert_eq!(after(&exec, &plan), reference, "{why:?} changed the executive");
        // The message names the number that is wrong.
        let number = match *why {
            GuidanceError::WrongPlan { found, .. } => format!("{found:#010x}"),
            GuidanceError::NoSuchTcm { tcm } | GuidanceError::WrongCutoff { tcm } | GuidanceError::Stale { tcm, .. } => {
                format!("TCM {tcm}")
            }
            GuidanceError::RowCount { found, expected } => format!("{found} rows, the TCM has {expected}"),
            GuidanceError::SensCount { row, found, .. } => format!("row {row} has {found}"),
            GuidanceError::NonFiniteRow { row } | GuidanceError::TriggerRate { row } => format!("row {row} "),
            GuidanceError::Legs { first, last, tcm_node } => format!("{first}..={last}, they must end at the TCM's node {tcm_node}"),
            GuidanceError::NonFiniteLeg { node } => format!("node {node} "),
            GuidanceError::WrongLaw => "another law".into(),
            GuidanceError::NonFiniteDifferential => "DG terms".into(),
        };
        assert!(why.to_string().contains(&number), "{why}: does not say {number}");
    }
    // A DG update's non-finite STM, on a DG executive.
    let mut dexec = Executive::new(dg_plan.clone()).unwrap();
    let mut u = Guidance::nominal(&dg_plan, 0).unwrap();
    if let LawUpdate::Differential { stm, .. } = &mut u.law {
        *stm = Stm([[f64::NAN; 6]; 6]);
    }
    assert_eq!(dexec.update_guidance(&u), Err(GuidanceError::NonFiniteDifferential));
    // And the good one is taken.
    exec.update_guidance(&good).unwrap();
}
