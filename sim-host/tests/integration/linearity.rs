//! The TG matrices against the nonlinear truth: with only an initial
//! dispersion, the 6E1 altitude and C/A-epoch errors predicted before the
//! first TCM by its rows (`B₀ δx`) are the nonlinear ones to first order;
//! and target guidance with perfect knowledge drives the targets it
//! controls far inside their uncontrolled spread; and the chain of the
//! filter's STMs over the first OD arc misses the truth at second order,
//! which is what bounds a filter linear about the nominal.

use guidance_core::plan::RowKind;
use guidance_core::Epoch;
use sim_host::campaign::scenario::{GuidanceSettings, Scenario, Sigmas};
use sim_host::campaign::{in_process, Campaign};
use sim_host::physics::body::Body;
use sim_host::physics::dynamics::Dynamics;
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris};
use sim_host::physics::propagate::Propagator;
use sim_host::rng::Stream;
use sim_host::tour::uplink::{build_plan, Law, NominalFlow};

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `(predicted, nonlinear)` 6E1 (altitude km, C/A epoch s) errors of
/// `samples` uncorrected flights from a start dispersed by `scale` × the
/// reference 1σ.
fn predicted_and_flown(scale: f64, samples: u64) -> Vec<([f64; 2], Option<[f64; 2]>)> {
    let n = sim_host::tour::nominal::builtin().unwrap();
    let eph = AnalyticEphemeris;
    let settings = Scenario::reference().uplink().unwrap();
    let (plan, _) = build_plan(&n, &eph, Law::Tg, &settings).unwrap();
    let flow = NominalFlow::new(&n, &eph).unwrap();
    let e = n.events.iter().position(|e| e.label == "6E1").unwrap();
    let ev = &n.events[e];
    let row = |k: RowKind| plan.rows.iter().find(|r| usize::from(r.event) == e && r.kind == k).unwrap();
    let (alt, trig) = (row(RowKind::Altitude), row(RowKind::Trigger));
    // ġ at the nominal C/A by central differences of g = (r − r_b)·(v − v_b).
    let g = |t: f64| {
        let x = flow.states(&[Epoch(t)]).unwrap()[0];
        let b = eph.state(Body::Europa, Epoch(t)).unwrap();
        let d: Vec<f64> = (0..6).map(|k| x[k] - b[k]).collect();
        dot(&d[..3], &d[3..])
    };
    let g_dot = (g(ev.epoch.0 + 5.0) - g(ev.epoch.0 - 5.0)) / 10.0;
    let tcm1 = plan.tcms[0].epoch;
    let x_nom = flow.states(&[tcm1]).unwrap()[0];
    let prop = Propagator { dynamics: Dynamics::new(&eph, n.forces), tol: n.tolerances };
    let specs = sim_host::tour::nominal::approach_specs(&n.spec, 5e4);
    let sigma = [5.0, 5.0, 5.0, 1e-5, 1e-5, 1e-5];
    (0..samples)
        .map(|i| {
            let mut s = Stream::new(17, i);
            let x0: [f64; 6] = core::array::from_fn(|k| n.start_state[k] + scale * sigma[k] * s.normal());
            let at_tcm = prop.propagate(n.spec.start, &x0, &[tcm1], &[], &specs, false).unwrap().samples[0].state;
            let dx: [f64; 6] = core::array::from_fn(|k| at_tcm[k] - x_nom[k]);
            let predicted = [dot(&alt.sens[0], &dx), -dot(&trig.sens[0], &dx) / g_dot];
            let tr = prop.propagate(tcm1, &at_tcm, &[Epoch(ev.epoch.0 + 86_400.0)], &[], &specs, false).unwrap();
            let flown = tr.approaches.iter().find(|a| a.body == Body::Europa && (a.epoch.0 - ev.epoch.0).abs() < 3600.0).map(|ca| {
                let r = ca.relative();
                [dot(&r[..3], &r[..3]).sqrt() - Body::Europa.radius_km() - ev.altitude_km, ca.epoch.0 - ev.epoch.0]
            });
            (predicted, flown)
        })
        .collect()
}

#[test]
fn the_tg_rows_predict_the_uncorrected_flyby_to_first_order() {
    // Relative residual |flown − predicted| / |predicted| at two dispersion
    // scales: first order means it shrinks in proportion to the scale.
    let worst = |scale: f64| -> [f64; 2] {
        let mut w = [0.0f64; 2];
        for (p, f) in predicted_and_flown(scale, 6) {
            let f = f.unwrap();
            for q in 0..2 {
                w[q] = w[q].max((f[q] - p[q]).abs() / p[q].abs().max(1e-9));
            }
            println!("scale {scale}: predicted {p:?}, flown {f:?}");
        }
        w
    };
    let (big, small) = (worst(0.01), worst(0.002));
    println!("worst relative residual: scale 0.01 {big:?}, scale 0.002 {small:?}");
    // Measured: altitude 7.7 % → 1.5 % (ratio 5.1, the scale ratio 5: the
    // residual is second order); C/A epoch 1.5e-4 → 6.5e-5, i.e. 33 ms →
    // 2 ms, down to the event location's precision.
    assert!(big[0] < 0.15 && small[0] < big[0] / 4.0, "altitude: {big:?} → {small:?}");
    assert!(big[1] < 1e-3 && small[1] < 1e-3, "C/A epoch: {big:?} → {small:?}");
}

#[test]
fn tg_with_perfect_knowledge_drives_its_targets_far_inside_the_uncontrolled_spread() {
    let reference = Sigmas::default();
    let only_initial =
        Sigmas { initial_position_km: reference.initial_position_km, initial_velocity_mps: reference.initial_velocity_mps, ..Sigmas::ZERO };
    let c = Campaign::new(Scenario {
        errors: only_initial,
        laws: vec![Law::Tg],
        samples: 6,
        bootstrap: 200,
        guidance: GuidanceSettings::NOMINAL,
        ..Scenario::reference()
    })
    .unwrap();
    let mut links = vec![in_process(Law::Tg, c.plan(Law::Tg).unwrap()).unwrap()];
    let uncontrolled: f64 = predicted_and_flown(1.0, 6).iter().map(|(p, _)| p[0] * p[0]).sum::<f64>().sqrt() / 6f64.sqrt();
    let e = c.manifest.flybys.iter().position(|f| f.label == "6E1").unwrap();
    let mut rms = 0.0;
    for i in 0..6 {
        let r = c.fly(&mut links, i).unwrap().remove(0);
        assert!(r.error.is_empty(), "{}", r.error);
        rms += r.flybys[e][1] * r.flybys[e][1] / 6.0;
    }
    let rms = rms.sqrt();
    println!("6E1 altitude: uncontrolled (linear) RMS {uncontrolled:.0} km, with TG {rms:.3} km");
    // Measured: 2.2 km against 2206 km (the rest is the linearisation's
    // second order at the last TCM, 3 days out).
    assert!(rms < 1e-2 * uncontrolled, "{rms} km against {uncontrolled} km uncontrolled");
}

#[test]
fn over_the_first_arc_the_filter_chain_misses_the_truth_at_second_order() {
    use sim_host::campaign::scenario::NavMode;
    // The plan of a filter campaign: a node (nominal state, STM from the
    // previous node) at every measurement epoch.
    let c =
        Campaign::new(Scenario { nav: NavMode::Filter, laws: vec![Law::Dg], guidance: GuidanceSettings::NOMINAL, ..Scenario::reference() })
            .unwrap();
    let plan = c.plan(Law::Dg).unwrap();
    let n = sim_host::tour::nominal::builtin().unwrap();
    let eph = AnalyticEphemeris;
    let prop = Propagator { dynamics: Dynamics::new(&eph, n.forces), tol: n.tolerances };
    let specs = sim_host::tour::nominal::approach_specs(&n.spec, 5e4);
    let arc = &plan.tcms[0];
    let nodes: Vec<_> = plan.nodes.iter().filter(|nd| nd.epoch.0 >= arc.od_start.0 && nd.epoch.0 <= arc.od_end.0).collect();
    let epochs: Vec<Epoch> = nodes.iter().map(|nd| nd.epoch).collect();
    // Worst miss over the arc (position km, line-of-sight velocity km/s) of
    // Φ-chained deviations against the truth flown from the start
    // dispersed by `scale` × the reference 1σ, and the deviation at the arc start.
    let miss = |scale: f64| -> (f64, f64, f64) {
        let mut s = Stream::new(23, 0);
        let sigma = [5.0, 5.0, 5.0, 1e-5, 1e-5, 1e-5];
        let x0: [f64; 6] = core::array::from_fn(|k| n.start_state[k] + scale * sigma[k] * s.normal());
        let truth = prop.propagate(n.spec.start, &x0, &epochs, &[], &specs, false).unwrap();
        let mut dx: [f64; 6] = core::array::from_fn(|k| truth.samples[0].state[k] - nodes[0].nominal[k]);
        let start = dot(&dx[..3], &dx[..3]).sqrt();
        let (mut pos, mut los) = (0.0f64, 0.0f64);
        for (nd, tr) in nodes.iter().zip(&truth.samples).skip(1) {
            let m = nd.stm.0;
            dx = core::array::from_fn(|a| (0..6).map(|b| m[a][b] * dx[b]).sum());
            let x = tr.state;
            let e: Vec<f64> = (0..6).map(|k| x[k] - nd.nominal[k] - dx[k]).collect();
            let earth = eph.state(Body::Earth, nd.epoch).unwrap();
            let u: Vec<f64> = (0..3).map(|k| x[k] - earth[k]).collect();
            pos = pos.max(dot(&e[..3], &e[..3]).sqrt());
            los = los.max((dot(&e[3..], &u) / dot(&u, &u).sqrt()).abs());
        }
        (start, pos, los)
    };
    let (s1, p1, v1) = miss(1.0);
    let (s2, p2, v2) = miss(0.1);
    println!(
        "arc 1 ({:.1} h, {} nodes): deviation {s1:.0} km → worst miss {p1:.3} km, {:.4} mm/s along the line of sight; \
         deviation {s2:.0} km → {p2:.5} km, {:.5} mm/s",
        (arc.od_end.0 - arc.od_start.0) / 3600.0,
        nodes.len(),
        v1 * 1e6,
        v2 * 1e6
    );
    // Second order: ten times the deviation, a hundred times the miss.
    // Measured: 3 500 km → 0.068 km, 2.79 mm/s; 352 km → 6.9e-4 km, 0.028 mm/s.
    assert!((s1 / s2 - 10.0).abs() < 0.5, "{s1} {s2}");
    for (big, small) in [(p1, p2), (v1, v2)] {
        assert!((70.0..130.0).contains(&(big / small)), "{big} / {small}");
    }
    // At the reference dispersion the miss is 15 Doppler σ (0.2 mm/s), at a
    // tenth of it a seventh of one.
    assert!(v1 > 5.0 * 2e-7 && v2 < 0.5 * 2e-7, "{v1} {v2}");
}
