//! Cost of the truth model: ephemeris, analytic and tabulated over the
//! phase as campaigns fly it, force model with its Jacobian, and the
//! 44-day Europa-phase nominal with and without its STM (the step and
//! evaluation counts are printed once, beside criterion's timings).
use criterion::{criterion_group, criterion_main, Criterion};
use guidance_core::Epoch;
use sim_host::physics::body::{Body, MOONS};
use sim_host::physics::chebyshev::ChebyshevEphemeris;
use sim_host::physics::dop853::Tolerances;
use sim_host::physics::dynamics::{Dynamics, ForceSettings};
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris};

use sim_host::physics::propagate::Propagator;
use std::hint::black_box;

fn truth_model(c: &mut Criterion) {
    let t = Epoch(969_143_559.0);
    let bodies = [Body::Io, Body::Europa, Body::Ganymede, Body::Callisto, Body::Sun, Body::Earth];
    c.bench_function("ephemeris_all_six_bodies", |b| b.iter(|| bodies.map(|body| AnalyticEphemeris.state(body, black_box(t)))));
    let Ok(n) = sim_host::tour::nominal::builtin() else { return };
    let (from, to) = (Epoch(n.spec.start.0 - 2.0 * 86_400.0), Epoch(n.spec.end.0 + 2.0 * 86_400.0));
    c.bench_function("ephemeris_table_fit_over_the_phase", |b| b.iter(|| ChebyshevEphemeris::fit(AnalyticEphemeris, black_box(from), to)));
    let Ok(table) = ChebyshevEphemeris::fit(AnalyticEphemeris, from, to) else { return };
    let perturbers = [MOONS[0], MOONS[1], MOONS[2], MOONS[3], Body::Sun];
    c.bench_function("ephemeris_table_five_perturbers", |b| {
        b.iter(|| {
            let mut out = [[0.0; 3]; 5];
            table.positions(&perturbers, black_box(t), &mut out).map(|()| out)
        })
    });
    let sources: [(&str, &dyn Ephemeris); 2] = [("analytic", &AnalyticEphemeris), ("table", &table)];
    for (name, eph) in sources {
        let dynamics = Dynamics::new(eph, ForceSettings::FULL);
        let r = [6.7e5, 1.0e5, 2.0e3];
        c.bench_function(&format!("acceleration_full_model_{name}"), |b| b.iter(|| dynamics.acceleration(t.0, black_box(&r), None)));
        c.bench_function(&format!("acceleration_and_jacobian_full_model_{name}"), |b| {
            b.iter(|| {
                let mut g = [[0.0; 3]; 3];
                dynamics.acceleration(t.0, black_box(&r), Some(&mut g)).map(|a| (a, g))
            })
        });
        for rtol in [1e-10, 1e-11] {
            let prop = Propagator { dynamics, tol: Tolerances { rtol, atol: rtol, ..Tolerances::default() } };
            for stm in [false, true] {
                let run = || prop.propagate(n.spec.start, &n.start_state, &[n.spec.end], &n.maneuvers, &[], stm);
                if let Ok(tr) = run() {
                    eprintln!(
                        "nominal 44 d on the {name} ephemeris, rtol {rtol:e}, stm {stm}: {} steps, {} rejected, {} evaluations",
                        tr.stats.steps, tr.stats.rejected, tr.stats.evaluations
                    );
                }
                c.bench_function(&format!("nominal_44d_{name}_rtol{rtol:e}_stm_{stm}"), |b| b.iter(run));
            }
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = truth_model
}
criterion_main!(benches);
