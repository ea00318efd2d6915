//! The ground's re-centring (`recentre.rs`) against the truth: legs flown
//! near it carry its deviation from the nominal to second order in the
//! reference's offset, through 5G5, two TCMs, 6E1 and EU1; the
//! Gauss–Newton step recovers the truth's anchor; the execution covariance
//! of a burn is the spread of `sample::executed`; the curvature term is
//! of second order; and on the reference campaign the re-centred filter's
//! mean NEES at every arc end is inside its χ² bounds.

use guidance_core::plan::Plan;
use guidance_core::Epoch;
use sim_host::campaign::scenario::{GuidanceSettings, NavMode, Scenario};
use sim_host::campaign::{in_process, Campaign};
use sim_host::ground::filter::{Burn, Ground};
use sim_host::physics::body::Body;
use sim_host::physics::dynamics::Dynamics;
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris};
use sim_host::physics::propagate::{Maneuver, Propagator};
use sim_host::rng::Stream;
use sim_host::tour::uplink::Law;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

static EPH: AnalyticEphemeris = AnalyticEphemeris;

/// The truth's propagator, as the campaign's ground uses it.
fn propagator() -> Propagator<'static> {
    let n = sim_host::tour::nominal::builtin().unwrap();
    Propagator { dynamics: Dynamics::new(&EPH, n.forces), tol: n.tolerances }
}

fn filter_plan() -> Plan {
    let c =
        Campaign::new(Scenario { nav: NavMode::Filter, laws: vec![Law::Dg], guidance: GuidanceSettings::NOMINAL, ..Scenario::reference() })
            .unwrap();
    c.plan(Law::Dg).unwrap().clone()
}

/// The reference's offset at the start: `scale` × (5 km, 0.01 m/s) along
/// a fixed direction.
fn offset(scale: f64) -> [f64; 6] {
    let d = [0.6, -0.48, 0.64, 0.8, 0.36, -0.48];
    core::array::from_fn(|k| scale * d[k] * if k < 3 { 5.0 } else { 1e-5 })
}

struct Flight {
    plan: Plan,
    burns: Vec<Burn>,
    /// Node of the third TCM: the stretch covers 5G5, TCMs 1 and 2, 6E1, EU1.
    to: usize,
    x0: [f64; 6],
    /// The truth at nodes `0..=to` (after the burn at a TCM node).
    truth: Vec<[f64; 6]>,
}

fn flight() -> Flight {
    let plan = filter_plan();
    let n = sim_host::tour::nominal::builtin().unwrap();
    let prop = propagator();
    let to = plan.node_at(plan.tcms[2].epoch).unwrap();
    let tcm = |k: usize, dv: [f64; 3]| Burn {
        maneuver: Maneuver { epoch: plan.tcms[k].epoch, dv_kms: dv },
        nominal_kms: [0.0; 3],
        magnitude: 0.0,
        pointing_rad: 0.0,
    };
    let burns = vec![
        tcm(0, [4e-6, -3e-6, 2e-6]),
        tcm(1, [-1e-6, 2e-6, 5e-7]),
        Burn { maneuver: n.maneuvers[0], nominal_kms: [0.0; 3], magnitude: 0.01, pointing_rad: 0.5f64.to_radians() },
    ];
    let mut s = Stream::new(31, 0);
    let sigma = [5.0, 5.0, 5.0, 1e-5, 1e-5, 1e-5];
    let x0: [f64; 6] = core::array::from_fn(|k| n.start_state[k] + sigma[k] * s.normal());
    let epochs: Vec<Epoch> = plan.nodes[1..=to].iter().map(|nd| nd.epoch).collect();
    let mans: Vec<Maneuver> = burns.iter().map(|b| b.maneuver).collect();
    let tr = prop.propagate(n.spec.start, &x0, &epochs, &mans, &[], false).unwrap();
    let mut truth = vec![x0];
    truth.extend(tr.samples.iter().map(|s| s.state));
    assert_eq!(truth.len(), to + 1);
    Flight { plan, burns, to, x0, truth }
}

/// Worst miss over the stretch (position km, velocity along the Earth line
/// of sight km/s) of `δx(n) = Φ(n) δx(n−1) + j(n)` (plus each TCM's Δv at
/// its node, as the executive adds it) from the truth's deviation at the
/// start, along legs flown from the start offset by `scale`.
fn chain_miss(f: &Flight, scale: f64) -> (f64, f64) {
    let prop = propagator();
    let ground = Ground { prop: &prop, plan: &f.plan, plan_id: f.plan.id() };
    let e = offset(scale);
    let start: [f64; 6] = core::array::from_fn(|k| f.x0[k] + e[k]);
    let r = ground.fly(0, &start, f.to, &f.burns).unwrap();
    let mut dx: [f64; 6] = core::array::from_fn(|k| f.x0[k] - f.plan.nodes[0].nominal[k]);
    let (mut pos, mut los) = (0.0f64, 0.0f64);
    for (k, leg) in r.update.legs.iter().enumerate() {
        let node = &f.plan.nodes[k + 1];
        dx = core::array::from_fn(|a| (0..6).map(|b| leg.stm.0[a][b] * dx[b]).sum::<f64>() + leg.jump[a]);
        for b in f.burns.iter().filter(|b| b.maneuver.epoch == node.epoch) {
            for i in 0..3 {
                dx[3 + i] += b.maneuver.dv_kms[i];
            }
        }
        let x = f.truth[k + 1];
        let miss: Vec<f64> = (0..6).map(|i| x[i] - node.nominal[i] - dx[i]).collect();
        let earth = EPH.state(Body::Earth, node.epoch).unwrap();
        let u: Vec<f64> = (0..3).map(|i| x[i] - earth[i]).collect();
        pos = pos.max(dot(&miss[..3], &miss[..3]).sqrt());
        los = los.max((dot(&miss[3..], &u) / dot(&u, &u).sqrt()).abs());
    }
    (pos, los)
}

#[test]
fn legs_flown_near_the_truth_carry_its_deviation_to_second_order() {
    let f = flight();
    let dev = |k: usize| -> f64 {
        let x = f.truth[k];
        let nom = f.plan.nodes[k].nominal;
        (0..3).map(|i| (x[i] - nom[i]).powi(2)).sum::<f64>().sqrt()
    };
    let worst_dev = (0..=f.to).map(dev).fold(0.0, f64::max);
    let (p0, v0) = chain_miss(&f, 0.0);
    let (p1, v1) = chain_miss(&f, 0.02);
    let (p2, v2) = chain_miss(&f, 0.002);
    println!(
        "{} legs, truth up to {worst_dev:.0} km off the nominal; worst miss along legs flown from the truth's start {p0:.2e} km, \
         {:.2e} mm/s; from 0.02 × (5 km, 1 cm/s) off {p1:.3e} km, {:.3e} mm/s; 0.002 × off {p2:.3e} km, {:.3e} mm/s",
        f.to,
        v0 * 1e6,
        v1 * 1e6,
        v2 * 1e6
    );
    // The truth is thousands of km off the nominal, where the nominal chain
    // misses by metres per second (linearity.rs).
    assert!(worst_dev > 1000.0, "{worst_dev}");
    // Legs flown from the truth's own start: only the integrator's
    // step sequences differ (the TCMs and EU1 are in the right legs).
    assert!(p0 < 1e-3 && v0 < 1e-10, "{p0} km, {v0} km/s");
    // Second order in the reference's offset: a tenth of it, a hundredth
    // of the miss.
    for (big, small) in [(p1, p2), (v1, v2)] {
        assert!((70.0..130.0).contains(&(big / small)), "{big} / {small}");
    }
}

#[test]
fn a_gauss_newton_step_brings_the_reference_onto_the_truth() {
    let f = flight();
    let prop = propagator();
    let ground = Ground { prop: &prop, plan: &f.plan, plan_id: f.plan.id() };
    // Up to the second arc's end (before 6E1): the step is taken at the
    // anchor, the start, through 5G5 and TCM 1.
    let before = &f.burns[..2];
    let m = f.plan.node_at(f.plan.tcms[1].od_end).unwrap();
    let miss_at_m = |r: &sim_host::ground::filter::Reference| -> f64 {
        let x = r.states[m - 1];
        (0..3).map(|k| (x[k] - f.truth[m][k]).powi(2)).sum::<f64>().sqrt()
    };
    let mut ratios = Vec::new();
    for scale in [0.02, 0.002] {
        let e = offset(scale);
        let start: [f64; 6] = core::array::from_fn(|k| f.x0[k] + e[k]);
        let r = ground.fly(0, &start, m, before).unwrap();
        assert_eq!(r.pivot(), 0);
        let anchor = r.step(m, &f.truth[m]).unwrap();
        let again = r.refly(&ground, &anchor, before).unwrap();
        let (was, now) = (miss_at_m(&r), miss_at_m(&again));
        println!("start offset {scale} × (5 km, 1 cm/s): reference {was:.3} km off the truth at node {m}, {now:.3e} km after one step");
        ratios.push(now / was);
    }
    // Measured: 158 km → 0.011 km and 15.8 km → 0.0012 km. The second
    // order is below what is left of the STM's precision (its ~1e-10
    // relative error times the condition of Φ through 5G5, ~1e6): one step
    // removes all but 1e-4 of the miss, whatever its size.
    assert!(ratios.iter().all(|r| *r < 1e-3), "{ratios:?}");
}

#[test]
fn the_curvature_covariance_is_of_second_order_in_the_spread() {
    let f = flight();
    let prop = propagator();
    let ground = Ground { prop: &prop, plan: &f.plan, plan_id: f.plan.id() };
    // The gap from the start through 5G5 to the first arc's first node.
    let trace = |from: usize, gap_end: usize, sd: f64| -> f64 {
        let r = ground.fly(from, &f.truth[from], gap_end, &f.burns[..2]).unwrap();
        let var = [sd * sd * 25.0, sd * sd * 25.0, sd * sd * 25.0, sd * sd * 1e-10, sd * sd * 1e-10, sd * sd * 1e-10];
        let spread = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { var[i] } else { 0.0 }));
        let q = ground.curvature(&r, &spread, gap_end, &f.burns[..2]).unwrap();
        (0..3).map(|i| q[i][i]).sum::<f64>()
    };
    let first = f.plan.nodes.iter().position(|nd| nd.epoch >= f.plan.tcms[0].od_start).unwrap();
    let (big, small) = (trace(0, first, 1.0), trace(0, first, 0.5));
    println!("through 5G5 from (5 km, 1 cm/s): curvature 1σ {:.1} km; at half the spread {:.2} km", big.sqrt(), small.sqrt());
    // The remainder is quadratic in the anchor error, its covariance
    // quartic: half the spread, a sixteenth.
    assert!((12.0..20.0).contains(&(big / small)), "{big} / {small}");
    assert!(big.sqrt() > 1.0, "5G5 bends a 5 km spread by more than a km: {}", big.sqrt());
}

#[test]
fn a_burns_execution_covariance_is_the_spread_of_its_executed_impulse() {
    let b = Burn {
        maneuver: Maneuver { epoch: Epoch(0.0), dv_kms: [0.012, -0.015, 0.004] },
        nominal_kms: [0.0; 3],
        magnitude: 0.01,
        pointing_rad: 0.5f64.to_radians(),
    };
    let c = b.covariance();
    let mut s = Stream::new(3, 1);
    let n = 40_000;
    let mut m = [[0.0; 3]; 3];
    for _ in 0..n {
        let d = sim_host::campaign::sample::executed(
            &b.maneuver.dv_kms,
            b.magnitude * s.normal(),
            b.pointing_rad * s.normal(),
            b.pointing_rad * s.normal(),
        );
        let e: Vec<f64> = (0..3).map(|i| d[i] - b.maneuver.dv_kms[i]).collect();
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += e[i] * e[j] / n as f64;
            }
        }
    }
    // Sampling error of a covariance element: ≈ √(2/n) = 0.7 % of the
    // diagonal scale; 4 % allows 5σ.
    let scale = (0..3).map(|i| c[i][i]).fold(0.0, f64::max);
    for i in 0..3 {
        for j in 0..3 {
            assert!((m[i][j] - c[i][j]).abs() < 0.04 * scale, "[{i}][{j}]: sampled {:e}, model {:e}", m[i][j], c[i][j]);
        }
    }
}

#[test]
fn on_the_reference_campaign_the_recentred_filter_is_consistent_at_every_arc_end() {
    let samples = 200;
    // The figures of this test were measured with the plan's nominal rows.
    let sc = Scenario {
        nav: NavMode::Filter,
        samples,
        part_size: 50,
        bootstrap: 200,
        guidance: GuidanceSettings::NOMINAL,
        ..Scenario::reference()
    };
    assert_eq!(sc.filter.recentre_passes, 3, "the reference filter re-centres");
    let c = Campaign::new(sc).unwrap();
    let dir = std::env::temp_dir().join(format!("sim-host-recentre-nees-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    c.run(&dir, sim_host::campaign::Shard::ALL, &in_process, &|_| {}).unwrap();
    let m = &c.manifest;
    let summary = sim_host::campaign::summary::Summary::of(m, &m.read_all(&dir).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
    for (law, l) in &summary.laws {
        assert_eq!(l.failed, 0, "{law}: {:?}", l.failures);
        assert_eq!(l.tracking.rejected_mean, 0.0, "{law}: no measurement of a consistent filter is gated out");
        for (k, q) in l.knowledge.iter().enumerate() {
            let [lo, hi] = q.nees_bounds;
            println!(
                "{law} arc {}: NEES {:.2} [{lo:.2}, {hi:.2}]; RMS error / 1σ R {:.2}/{:.2}, T {:.2}/{:.2}, N {:.2}/{:.2} km",
                k + 1,
                q.nees_mean,
                q.err_rms_km[0],
                q.sigma_km[0],
                q.err_rms_km[1],
                q.sigma_km[1],
                q.err_rms_km[2],
                q.sigma_km[2]
            );
            // A consistent filter: the mean NEES inside its 95 % χ² bounds.
            assert!((lo..=hi).contains(&q.nees_mean), "{law} arc {}: {} outside [{lo}, {hi}]", k + 1, q.nees_mean);
        }
    }
}
