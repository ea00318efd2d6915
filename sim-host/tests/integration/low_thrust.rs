//! The low-thrust kind on DE440: the target's ephemeris from its elements
//! against an independent integration, and a short M-ARGO design by the
//! command line (features `spice` and `ipopt`).
#![cfg(all(feature = "spice", feature = "ipopt"))]

use crate::common::design_of;
use crate::spice::de440;
use guidance_core::Epoch;
use sim_host::low_thrust::asteroid::Asteroid;
use sim_host::low_thrust::scenario::LowThrustScenario;
use sim_host::physics::ephemeris::DAY_S;
use sim_host::physics::heliocentric::SolarBody;
use sim_host::physics::spice::SolarKernel;
use sim_host::physics::time::parse_epoch;
use std::path::Path;
use std::process::Command;

#[test]
fn the_target_propagated_from_its_elements_agrees_with_an_independent_integration() {
    let s = LowThrustScenario::margo().unwrap();
    let w = s.window().unwrap();
    let (from, to) = w.span();
    let kernel = SolarKernel::open(&de440(), from, to, &SolarBody::ALL).unwrap();
    let target = Asteroid::propagate(&s.target.elements, w.elements_epoch, &kernel, &SolarBody::ALL, from, to).unwrap();
    // The thesis's departure and arrival, 15.5 and 17.7 years after the elements.
    let epochs = [parse_epoch("2023-11-09T00:00:00").unwrap(), Epoch(parse_epoch("2023-11-09T00:00:00").unwrap().0 + 796.0 * DAY_S)];
    let el = &s.target.elements;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/heliocentric_reference.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(de440())
        .arg(format!("{:?}", w.elements_epoch.0))
        .args([el.a_au, el.e, el.i_deg, el.raan_deg, el.argp_deg, el.mean_anomaly_deg].iter().map(|v| format!("{v:?}")))
        .args(epochs.iter().map(|t| format!("{:?}", t.0)))
        .output()
        .expect("python3 with numpy, scipy and jplephem (scripts/test-all.sh installs them)");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<Vec<f64>> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| l.split_whitespace().map(|c| c.parse().unwrap()).collect()).collect();
    for (t, line) in epochs.iter().zip(&lines) {
        let x = target.state(*t).unwrap();
        let dr = (0..3).map(|i| (x[i] - line[i]).powi(2)).sum::<f64>().sqrt();
        let dv = (3..6).map(|i| (x[i] - line[i]).powi(2)).sum::<f64>().sqrt();
        eprintln!("{}: {dr:.2e} km, {:.2e} mm/s from the independent integration", sim_host::physics::time::iso_tdb(*t), 1e6 * dv);
        // Two integrators at rtol 10⁻¹³ over 15 and 18 years (1.5·10⁹ km
        // of arc), two readers of the kernel: measured 0.10 and 0.14 m,
        // 2·10⁻⁵ mm/s. Ten metres holds a hundredfold margin and still
        // fails on a wrong μ, a missing planet or the ecliptic's rotation
        // (each kilometres or more).
        assert!(dr < 1e-2 && dv < 1e-8, "{dr} km, {dv} km/s");
    }
}

/// The shipped scenario on a coarse mesh, designed by the command line
/// into `dir`.
fn short_design(dir: &Path) -> serde_json::Value {
    let path = design_of(dir, "margo.toml", &[("segments = 80", "segments = 40"), ("max_refinements = 4", "max_refinements = 1")]);
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn a_design_spends_its_propellant_monotonically_and_reflown_meets_its_nodes_and_the_target() {
    let dir = std::env::temp_dir().join(format!("sim-host-low-thrust-{}", std::process::id()));
    let d = short_design(&dir);
    let nodes = d["nodes"].as_array().unwrap();
    let mass: Vec<f64> = nodes.iter().map(|n| n["state"][6].as_f64().unwrap()).collect();
    // The mass never increases (to the NLP's feasibility, 10⁻⁹ wet masses).
    assert!(mass.windows(2).all(|m| m[1] <= m[0] + 22.6e-9), "{mass:?}");
    assert_eq!(mass[0], 22.6);
    let propellant = d["propellant_kg"].as_f64().unwrap();
    assert!((propellant - (mass[0] - mass[mass.len() - 1])).abs() < 1e-12);
    let last = d["rounds"].as_array().unwrap().last().unwrap().clone();
    assert!(last["max_segment_error"].as_f64().unwrap() < 1e-5, "{last}");
    // Re-flown with the controls interpolated from day 100 on (past the L2
    // point's instability), the arc meets the target: measured 9–11·10³ km
    // and 1.9–2.5 m/s on this 80-node mesh (0.5–0.9·10³ km, 0.13–0.23 m/s
    // on the shipped 176 nodes); a wrong control interpolation or time
    // scale misses by 10⁵ km or more.
    for r in d["reflown"].as_array().unwrap().iter().filter(|r| r["from_d"].as_f64().unwrap() >= 100.0) {
        assert!(r["miss_km"].as_f64().unwrap() < 2e4 && r["miss_m_s"].as_f64().unwrap() < 5.0, "{r}");
    }
    // Thrust never exceeds what the arrays power allows.
    for n in nodes {
        let t = n["thrust_n"].as_f64().unwrap();
        assert!((0.0..=1.895e-3 * 1.6).contains(&t), "{t}");
    }
    for file in ["nominal.oem", "thrust.csv", "thrust.svg", "report.md"] {
        assert!(dir.join("design").join(file).exists(), "{file}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scenarios_are_refused_by_name_and_a_failed_solve_names_its_constraint() {
    let dir = std::env::temp_dir().join(format!("sim-host-low-thrust-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/margo.toml")).unwrap();
    let cases = [
        (base.replace("e = 0.0669419", "e = 1.2"), "target.e"),
        (base.replace("max_time_of_flight_d = 1095.75", "max_time_of_flight_d = 300"), "transfer.max_time_of_flight_d"),
        // DE440 ends in 2650: a window there is refused with the span it covers.
        (base.replace("departure_to = \"2024-12-31T00:00:00\"", "departure_to = \"2649-12-31T00:00:00\""), "covers"),
        // And a solve that runs out of iterations names the constraint it missed.
        (base.replace("max_iterations = 3000", "max_iterations = 5"), "could not meet"),
    ];
    for (k, (text, named)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad-{k}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
            .args(["nominal", "--design", "--scenario"])
            .arg(&path)
            .args(["--spk", &de440(), "--out-dir"])
            .arg(dir.join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(named), "{named}: {err}");
        assert!(!dir.join("out").exists(), "{named}: wrote a design");
    }
    std::fs::remove_dir_all(&dir).ok();
}
