//! Host timings of the flight entry points on the reference inputs (the
//! same ones the firmware image measures in instructions on the target).
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use guidance_core::dg;
use guidance_core::exec::{Executive, Input};
use guidance_core::fixtures::{self, DAY};
use guidance_core::od::process_noise;
use guidance_core::plan::{GuidanceLaw, NavSource, Plan};
use guidance_core::tg::{self, TgSettings};
use std::hint::black_box;

fn entry_points(c: &mut Criterion) {
    let problem = fixtures::reference_tg_problem();
    let settings = TgSettings::default();
    c.bench_function("tg_solve_8tcm_15rows", |b| b.iter(|| tg::solve(black_box(&problem), &settings)));

    let (dx, stm, q) = fixtures::reference_dg();
    c.bench_function("dg_solve", |b| b.iter(|| dg::solve(black_box(&dx), &stm, q)));

    let (nav0, stm, nominal, m) = fixtures::reference_filter();
    let (phi, qn) = (stm.matrix(), process_noise(1e-18, 0.25 * DAY));
    c.bench_function("filter_step_propagate_and_range", |b| {
        b.iter(|| {
            let mut nav = black_box(nav0);
            nav.propagate(m.epoch, &phi, &qn).and_then(|()| nav.measure(&nominal, &m, 25.0))
        })
    });

    let plan = fixtures::reference_plan(GuidanceLaw::Target(settings), NavSource::GroundFix);
    let mut buf = vec![0u8; 1 << 16];
    let frame = plan.encode(&mut buf).map(<[u8]>::to_vec).unwrap_or_default();
    c.bench_function("plan_decode_and_validate", |b| b.iter(|| Plan::<12, 24, 64>::decode(black_box(&frame))));

    if let Ok(exec) = Executive::new(plan) {
        let fix = fixtures::reference_fix(exec.plan());
        c.bench_function("exec_step_cutoff_with_tg", |b| {
            b.iter_batched_ref(|| exec.clone(), |e| e.step(fix.epoch, &Input::Fix(fix)), BatchSize::SmallInput)
        });
    }
}

criterion_group!(benches, entry_points);
criterion_main!(benches);
