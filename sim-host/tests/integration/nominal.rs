//! The Europa-phase nominal: designed from scratch it meets its targets,
//! the stored file is exactly what the design gives, and the legs are
//! consistent under tolerance changes and time reversal.

use guidance_core::Epoch;
use sim_host::physics::dop853::Tolerances;
use sim_host::physics::dynamics::{Dynamics, ForceSettings};
use sim_host::physics::ephemeris::{AnalyticEphemeris, DAY_S};
use sim_host::physics::propagate::{ApproachSpec, Maneuver, Propagator};
use sim_host::tour::nominal::{Nominal, Shooting, TourSpec};
use std::sync::OnceLock;

fn tol() -> Tolerances {
    Tolerances { rtol: 1e-12, atol: 1e-12, ..Tolerances::default() }
}

/// The design, made once for all the tests of this file.
fn designed() -> &'static Nominal {
    static N: OnceLock<Nominal> = OnceLock::new();
    N.get_or_init(|| {
        let eph = AnalyticEphemeris;
        let s = Shooting::new(TourSpec::europa_phase(), &eph, tol());
        let d = s.solve(|_, _| {}).unwrap();
        s.nominal(&d).unwrap()
    })
}

#[test]
fn designed_nominal_meets_every_target_on_its_legs() {
    let n = designed();
    let spec = TourSpec::europa_phase();
    assert_eq!(n.events.len(), 4);
    for (e, f) in n.events.iter().zip(&spec.flybys) {
        assert!((e.altitude_km - f.altitude_km).abs() < 0.010, "{}: altitude {} km", e.label, e.altitude_km);
        if let Some(lat) = f.latitude_deg {
            assert!((e.latitude_deg - lat).abs() < 0.001, "{}: latitude {}°", e.label, e.latitude_deg);
        }
        // Near the planned dates and speeds (the spec's Lambert study).
        assert!((e.epoch.0 - f.epoch_guess.0).abs() < 2.0 * DAY_S, "{}: {}", e.label, e.epoch_tdb);
    }
    let vinf: Vec<f64> = n.events.iter().map(|e| e.vinf_kms).collect();
    for (v, planned) in vinf.iter().zip([6.5, 3.7, 3.7, 5.0]) {
        assert!((v - planned).abs() < 0.2, "v∞ {v} vs {planned}");
    }
    // The 4:1 Europa resonance between 6E1 and 7E2: about 14.2 days.
    assert!((n.events[1].period_after_days - 14.2).abs() < 0.5);
    assert!(n.maneuvers_dv_mps[0] > 1.0 && n.maneuvers_dv_mps[0] < 50.0, "EU1 {} m/s", n.maneuvers_dv_mps[0]);
    // One propagation of the whole phase holds the first two flybys to
    // 10 m; beyond, each flyby's 10³–10⁴ amplification of rounding takes over.
    assert!(n.whole_phase_misses[0].abs() < 0.010 && n.whole_phase_misses[1].abs() < 0.010, "{:?}", n.whole_phase_misses);
}

#[test]
fn minimising_the_maneuver_lowers_it_and_stays_feasible() {
    let eph = AnalyticEphemeris;
    let s = Shooting::new(TourSpec::europa_phase(), &eph, tol());
    let d = s.solve(|_, _| {}).unwrap();
    let mut seen = Vec::new();
    let m = s.minimise_maneuver(&d, 5, |_, v| seen.push(v)).unwrap();
    let norm = |v: &[f64; 3]| 1e3 * v.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        norm(&m.maneuvers_kms[0]) < norm(&d.maneuvers_kms[0]) - 0.1,
        "{} → {} m/s",
        norm(&d.maneuvers_kms[0]),
        norm(&m.maneuvers_kms[0])
    );
    assert!(seen.windows(2).all(|w| w[1] <= w[0]), "{seen:?}");
    assert!(m.residual < 5e-5, "infeasible: {}", m.residual);
    let n = s.nominal(&m).unwrap();
    assert!((n.events[1].altitude_km - 403.0).abs() < 0.010 && (n.events[1].latitude_deg + 47.0).abs() < 0.001);
}

#[test]
fn stored_nominal_is_exactly_what_the_design_gives() {
    let stored = sim_host::tour::nominal::builtin().unwrap();
    assert_eq!(
        &stored,
        designed(),
        "regenerate with: cargo run --release -p sim-host -- nominal --design --out sim-host/data/nominal-europa.json"
    );
}

#[test]
fn a_nominal_file_with_a_missing_field_names_it() {
    let mut v: serde_json::Value = serde_json::from_str(sim_host::tour::nominal::BUILTIN_NOMINAL_JSON).unwrap();
    v.as_object_mut().unwrap().remove("periapses");
    let err = serde_json::from_value::<Nominal>(v).unwrap_err().to_string();
    assert!(err.contains("periapses"), "{err}");
}

/// Leg `i` from its periapsis to the next flyby's epoch + 1 h (the last
/// leg to the end of the phase), with the maneuver if it sits on it.
fn leg(n: &Nominal, i: usize) -> (Epoch, [f64; 6], Epoch, Vec<Maneuver>) {
    let eph = AnalyticEphemeris;
    let f = &n.spec.flybys[i];
    let x = n.periapses[i].state(&eph, f.body, f.altitude_km).unwrap();
    let mans: Vec<Maneuver> = n.spec.maneuver_on(i).map(|k| n.maneuvers[k]).into_iter().collect();
    let end = n.periapses.get(i + 1).map_or(n.spec.end, |p| Epoch(p.epoch.0 + 3600.0));
    (n.periapses[i].epoch, x, end, mans)
}

/// Over every leg of the 44 days, rtol 1e-10 against 1e-13: the C/A
/// altitude at the next flyby within 10 m (measured 0.6, 1.3, 0.8 m), and
/// the state at the end of the phase within 10 m. (A state just after a
/// flyby is the flyby's 10³-fold amplification of the error before it, so
/// it is not compared.) Each half leg, periapsis to match point, flown
/// forward then backward at 1e-12 returns within 1 m (measured ≤ 0.07 m).
#[test]
fn legs_converge_with_tolerance_and_return_when_reversed() {
    let n = designed();
    let eph = AnalyticEphemeris;
    let prop = |rtol: f64| Propagator {
        dynamics: Dynamics::new(&eph, ForceSettings::FULL),
        tol: Tolerances { rtol, atol: rtol, ..Tolerances::default() },
    };
    let dist = |a: &[f64; 6], b: &[f64; 6]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    for i in 0..n.periapses.len() {
        let (t0, x0, t1, mans) = leg(n, i);
        let spec: Vec<ApproachSpec> =
            n.spec.flybys.get(i + 1).map(|f| ApproachSpec { body: f.body, max_distance_km: 2e4 }).into_iter().collect();
        let tight = prop(1e-13).propagate(t0, &x0, &[t1], &mans, &spec, false).unwrap();
        let loose = prop(1e-10).propagate(t0, &x0, &[t1], &mans, &spec, false).unwrap();
        match (loose.approaches.last(), tight.approaches.last()) {
            (Some(a), Some(b)) => {
                let alt = |x: &sim_host::physics::propagate::Approach| dist(&x.relative(), &[0.0; 6]);
                assert!((alt(a) - alt(b)).abs() < 0.010, "leg {i}: C/A altitudes differ by {} km", alt(a) - alt(b));
            }
            _ => {
                let d = dist(&loose.samples[0].state, &tight.samples[0].state);
                assert!(d < 0.010, "last leg: end states differ by {d} km");
            }
        }
        let tm = Epoch(0.5 * (t0.0 + t1.0));
        let there = prop(1e-12).propagate(t0, &x0, &[tm], &mans, &[], false).unwrap();
        let back = prop(1e-12).propagate(tm, &there.samples[0].state, &[t0], &mans, &[], false).unwrap();
        let r = dist(&back.samples[0].state, &x0);
        assert!(r < 1e-3, "leg {i}: returned {r} km from the periapsis");
    }
}

/// `sim-host nominal` says why its longitudes differ from the planned
/// table: they are not design targets.
#[test]
fn the_nominal_table_explains_its_untargeted_longitudes() {
    let dir = std::env::temp_dir().join(format!("sim-host-nominal-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args(["nominal", "--out"])
        .arg(dir.join("n.json"))
        .arg("--oem")
        .arg(dir.join("n.oem"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("longitudes are not design targets") && text.contains("5G5 88° against 273°"), "{text}");
    assert!(!text.contains("6E1 185°"), "6E1 is within 10° of its planned longitude: {text}");
    let _ = std::fs::remove_dir_all(dir);
}
