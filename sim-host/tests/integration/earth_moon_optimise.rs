//! Problem 1 on an Earth–Moon transfer (feature `spice`): a transfer
//! moved and given nominal TCM impulses still meets the LLO, and flies
//! without a correction when nothing is dispersed; every point the
//! optimiser evaluates meets the timeline's rules; a killed run resumes
//! from its log to the same answer.
#![cfg(feature = "spice")]

use super::earth_moon::{fresh, lumio, shipped_campaign};
use sim_host::campaign::in_process;
use sim_host::campaign::scenario::{NavMode, Scenario, Sigmas};
use sim_host::libration::flow::flow_with;
use sim_host::libration::uplink::{timeline, TcmDays, LAST_TCM_BEFORE_HIM_D};
use sim_host::optimise::driver::{minimise, DriverError, Evaluation, Log, Method, Problem, Settings};
use sim_host::optimise::transfer::{TransferRun, DIM};
use sim_host::physics::ephemeris::DAY_S;
use std::cell::Cell;

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A point off the first guess: the departure 6 min later, the arrival
/// 12 min earlier, i up and ν down by 0.1°, TCM1 on day 2.6, and
/// impulses of (+2, 0, 0) m/s at TCM1 and (0, −1, 0.5) m/s at TCM2.
fn moved(start: &[f64]) -> Vec<f64> {
    let mut u = start.to_vec();
    u[0] = 0.55;
    u[1] = 0.45;
    u[2] = 0.55;
    u[5] = 0.45;
    u[6] = 0.1;
    u[8] = 0.6;
    u[12] = 0.4;
    u[13] = 0.55;
    u
}

#[test]
fn a_transfer_moved_with_nominal_impulses_meets_the_llo_and_without_errors_flies_no_correction_to_the_halo() {
    let sc = Scenario { errors: Sigmas::ZERO, nav: NavMode::Surrogate, ..shipped_campaign(3, 3) };
    let run = TransferRun::prepare(Scenario {
        optimise: sim_host::campaign::scenario::OptimiseSettings { samples: 20, ..sc.optimise.clone() },
        ..sc.clone()
    })
    .unwrap();
    let u = moved(&run.start);
    let t = std::time::Instant::now();
    let (p, tr) = run.transfer_at(&u);
    let tr = tr.unwrap();
    eprintln!("shaped in {:.2} s: {}", t.elapsed().as_secs_f64(), tr.status);
    let base = &lumio().design.transfers[0].transfer;
    // The decoding: the windows' fractions in hours, degrees and m/s.
    assert!(((p.departure.0 - base.departure.0) - 0.1 * 3600.0).abs() < 1e-6);
    assert!(((p.arrival.0 - base.arrival.0) + 0.1 * 2.0 * 3600.0).abs() < 1e-6);
    assert!(
        (p.angles.i - base.angles.i - 0.1f64.to_radians()).abs() < 1e-12
            && (p.angles.nu - base.angles.nu + 0.1f64.to_radians()).abs() < 1e-12
    );
    assert!((p.days.0[0] - 2.6).abs() < 1e-12);
    assert_eq!(tr.impulses.len(), 2);
    assert!((1e3 * tr.impulses[0].dv_kms[0] - 2.0).abs() < 1e-12 && (1e3 * tr.impulses[1].dv_kms[1] + 1.0).abs() < 1e-12);
    assert!((tr.impulses[0].epoch.0 - (tr.departure.0 + 2.6 * DAY_S)).abs() < 1e-6);
    // Continuity at the LLO met, and the forward flight through the
    // impulses lands where the backward one left the quasi-halo: within
    // the integrator's error over two flights past the Moon, which the
    // design's own re-flights put at 1–43 m (100 m allowed).
    assert!(tr.continuity_km < 1e-4, "{} km", tr.continuity_km);
    let d = run.design.dynamics();
    let end = flow_with(&d, tr.departure, &tr.departure_state, tr.arrival, &tr.impulses).unwrap();
    let h = run.design.quasi_halo.state_at(&d, tr.arrival).unwrap();
    let miss_km = norm(&[end[0] - h[0], end[1] - h[1], end[2] - h[2]]);
    let him_off = 1e3 * norm(&core::array::from_fn(|k| h[3 + k] - end[3 + k] - tr.dv_him_kms[k]));
    eprintln!(
        "moved with impulses: SMIM {:.3} m/s, HIM {:.3} m/s; re-flown arrival {:.2} m, HIM {:.1e} m/s off",
        tr.smim_m_s(),
        tr.him_m_s(),
        1e3 * miss_km,
        him_off
    );
    assert!(miss_km < 0.1 && him_off < 1e-3, "{miss_km} km, {him_off} m/s");
    // Without errors the truth flies the nominal with its impulses: DG
    // commands no correction (a chain without the impulse would see 2 m/s
    // of deviation at TCM2), and the HIM is the nominal's.
    let (detail, c) = run.campaign_at(&Scenario { samples: 3, ..sc.clone() }, &u);
    let c = c.unwrap();
    assert_eq!(detail.tcm_days, p.days.0);
    let records = c.fly_all(&in_process, &|_| {}).unwrap();
    for r in &records {
        assert!(r.error.is_empty(), "{}", r.error);
        let tcm = r.tcm_dv_mps.iter().map(norm).fold(0.0, f64::max);
        let a = r.arrival.unwrap();
        let him = norm(&core::array::from_fn(|i| a.him_mps[i] - 1e3 * tr.dv_him_kms[i]));
        eprintln!("errors zero: largest correction {tcm:.1e} m/s, arrival {:.1} m, HIM {him:.1e} m/s off", 1e3 * r.final_position_error_km);
        assert!(tcm < 1e-3 && r.final_position_error_km < 0.1 && him < 1e-2, "{r:?}");
    }
    // With the filter re-centred by the ground on Sardinia's tracking
    // (its noise the only error), the ground's reference flies the
    // impulses with the chain: the corrections stay at the knowledge's
    // level and the arrival on the halo (a reference offset by the 2 m/s
    // impulse would put it hundreds of km off).
    let cf = run.campaign_at(&Scenario { samples: 3, nav: NavMode::Filter, ..sc.clone() }, &u).1.unwrap();
    for r in cf.fly_all(&in_process, &|_| {}).unwrap() {
        assert!(r.error.is_empty(), "{}", r.error);
        let tcm = r.tcm_dv_mps.iter().map(norm).fold(0.0, f64::max);
        eprintln!("filter, tracking noise alone: largest correction {tcm:.2e} m/s, arrival {:.3} km", r.final_position_error_km);
        assert!(tcm < 0.1 && r.final_position_error_km < 1.0, "{r:?}");
    }
    let s = sim_host::campaign::summary::Summary::of(&c.manifest, &records);
    let a = s.laws["dg"].arrival.as_ref().unwrap();
    let dv_d = tr.smim_m_s() + tr.him_m_s() + 1e3 * (norm(&tr.impulses[0].dv_kms) + norm(&tr.impulses[1].dv_kms));
    assert!((a.dv_deterministic_mps - dv_d).abs() < 1e-9, "{} vs {dv_d}", a.dv_deterministic_mps);
    assert!((dv_d - tr.deterministic_dv_m_s()).abs() < 1e-9);
}

/// The run's problem, stopped after `after` evaluations as a kill would.
struct Killed<'a> {
    run: &'a TransferRun,
    after: usize,
    calls: Cell<usize>,
}

impl Problem for Killed<'_> {
    fn evaluate(&self, u: &[f64]) -> Result<Evaluation, String> {
        self.calls.set(self.calls.get() + 1);
        if self.calls.get() > self.after {
            return Err("killed".into());
        }
        self.run.evaluate(u)
    }
}

#[test]
fn problem_1_evaluates_only_points_that_meet_the_timeline_rules_and_a_killed_run_resumes_to_the_same_answer() {
    let mut sc = Scenario { nav: NavMode::Surrogate, ..shipped_campaign(20, 20) };
    sc.optimise.samples = 20;
    sc.optimise.max_evaluations = 18;
    let run = TransferRun::prepare(sc).unwrap();
    let settings = Settings { method: Method::Cobyla, max_evaluations: 18, rho_begin: 0.1, x_tol: 1e-3, fd_step: 0.02 };
    let dir = fresh("problem-1");
    std::fs::create_dir_all(&dir).unwrap();
    let mut log = Log::open(&dir.join("whole.jsonl"), &run.identity(&settings)).unwrap();
    let whole = minimise(&run, &run.start, &settings, &mut log, &mut |_, _| {}).unwrap();
    assert_eq!(whole.entries.len(), 18);
    for e in &whole.entries {
        assert_eq!(e.u.len(), DIM);
        assert!(e.u.iter().all(|x| (0.0..=1.0).contains(x)), "{:?}", e.u);
        let p = run.bounds.decode(&e.u);
        let [t1, t2] = p.days.0;
        let tof = (p.arrival.0 - p.departure.0) / DAY_S;
        let [lo, hi] = TcmDays::TCM1_BOUNDS_D;
        assert!(
            (lo..=hi).contains(&t1) && t2 - t1 >= TcmDays::TCM2_AFTER_TCM1_D - 1e-12 && tof - t2 >= LAST_TCM_BEFORE_HIM_D - 1e-12,
            "{p:?}"
        );
        timeline(p.departure, p.arrival, &p.days).unwrap();
        let d = &e.value.detail;
        assert!(d["refused"].is_null(), "evaluation {}: {}", e.index, d["refused"]);
        assert_eq!(d["tcm_days"][0].as_f64(), Some(t1));
        let dv_d: f64 = d["cost"]["maneuvers_mps"].as_array().unwrap().iter().filter_map(|v| v.as_f64()).sum();
        assert!(e.value.objective.is_finite() && e.value.objective > dv_d, "{} vs Δv_D {dv_d}", e.value.objective);
    }
    // Killed after 7 evaluations, with a cut last line; the same command
    // resumes from the log and makes only the evaluations past it.
    let path = dir.join("killed.jsonl");
    let killed = Killed { run: &run, after: 7, calls: Cell::new(0) };
    let mut log = Log::open(&path, &run.identity(&settings)).unwrap();
    let e = minimise(&killed, &run.start, &settings, &mut log, &mut |_, _| {}).unwrap_err();
    assert!(matches!(e, DriverError::Stopped { index: 8, .. }), "{e}");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"index\":8,\"u\":[0.");
    std::fs::write(&path, text).unwrap();
    let mut log = Log::open(&path, &run.identity(&settings)).unwrap();
    assert_eq!(log.to_replay(), 7);
    let resumed = minimise(&run, &run.start, &settings, &mut log, &mut |_, _| {}).unwrap();
    assert_eq!(resumed.replayed, 7);
    assert_eq!(resumed.entries.len(), whole.entries.len());
    for (a, b) in resumed.entries.iter().zip(&whole.entries) {
        assert_eq!(a.u.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), b.u.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        assert_eq!(a.value.objective.to_bits(), b.value.objective.to_bits(), "evaluation {}", a.index);
    }
    assert_eq!(resumed.best.value.objective.to_bits(), whole.best.value.objective.to_bits());
    eprintln!(
        "problem 1: {} evaluations, J {:.3} → {:.3} m/s",
        whole.entries.len(),
        whole.entries[0].value.objective,
        whole.best.value.objective
    );
}
