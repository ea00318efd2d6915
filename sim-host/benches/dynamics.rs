//! Cost of the truth model: ephemeris, force model with its Jacobian, and
//! the 44-day Europa-phase nominal with and without its STM (the step and
//! evaluation counts are printed once, beside criterion's timings).
use criterion::{criterion_group, criterion_main, Criterion};
use guidance_core::Epoch;
use sim_host::physics::body::Body;
use sim_host::physics::dop853::Tolerances;
use sim_host::physics::dynamics::{Dynamics, ForceSettings};
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris};

use sim_host::physics::propagate::Propagator;
use std::hint::black_box;

fn truth_model(c: &mut Criterion) {
    let eph = AnalyticEphemeris;
    let t = Epoch(969_143_559.0);
    let bodies = [Body::Io, Body::Europa, Body::Ganymede, Body::Callisto, Body::Sun, Body::Earth];
    c.bench_function("ephemeris_all_six_bodies", |b| b.iter(|| bodies.map(|body| eph.state(body, black_box(t)))));
    let dynamics = Dynamics::new(&eph, ForceSettings::FULL);
    let r = [6.7e5, 1.0e5, 2.0e3];
    c.bench_function("acceleration_full_model", |b| b.iter(|| dynamics.acceleration(t.0, black_box(&r), None)));
    c.bench_function("acceleration_and_jacobian_full_model", |b| {
        b.iter(|| {
            let mut g = [[0.0; 3]; 3];
            dynamics.acceleration(t.0, black_box(&r), Some(&mut g)).map(|a| (a, g))
        })
    });
    let Ok(n) = sim_host::tour::nominal::builtin() else { return };
    for rtol in [1e-10, 1e-11] {
        let prop = Propagator { dynamics, tol: Tolerances { rtol, atol: rtol, ..Tolerances::default() } };
        for stm in [false, true] {
            let run = || prop.propagate(n.spec.start, &n.start_state, &[n.spec.end], &[n.maneuver], &[], stm);
            if let Ok(tr) = run() {
                eprintln!(
                    "nominal 44 d, rtol {rtol:e}, stm {stm}: {} steps, {} rejected, {} evaluations",
                    tr.stats.steps, tr.stats.rejected, tr.stats.evaluations
                );
            }
            c.bench_function(&format!("nominal_44d_rtol{rtol:e}_stm_{stm}"), |b| b.iter(run));
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = truth_model
}
criterion_main!(benches);
