//! The low-thrust kind's integrated approach on DE440 (features `spice`
//! and `ipopt`): a design re-solved from a neighbour's moved to new
//! epochs is the one solved cold there; the optimiser's first guess is the
//! campaign's total to the bit, its points decode to their epochs and TCM
//! schedules, and a run resumed from its log makes no new evaluation.
#![cfg(all(feature = "spice", feature = "ipopt"))]

use crate::low_thrust_campaign::{design, shipped};
use crate::spice::de440;
use guidance_core::Epoch;
use sim_host::campaign::scenario::{OptimiseSettings, Scenario};
use sim_host::campaign::stats::mean;
use sim_host::campaign::{in_process, Campaign};
use sim_host::low_thrust::asteroid::Asteroid;
use sim_host::low_thrust::design::{design as solve, design_from, DesignNode};
use sim_host::low_thrust::scenario::LowThrustScenario;
use sim_host::low_thrust::transfer::moved_guess;
use sim_host::optimise::driver::{minimise, Log, Method, Settings};
use sim_host::optimise::low_thrust::LowThrustRun;
use sim_host::physics::ephemeris::DAY_S;
use sim_host::physics::heliocentric::{open_solar_kernel, SolarBody};
use sim_host::physics::time::parse_epoch;
use std::path::Path;

/// The baseline's design scenario on the short design's mesh (40
/// segments, one refinement), its time of flight `days`.
fn coarse(days: f64) -> LowThrustScenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/margo-baseline.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("segments = 80", "segments = 40")
        .replace("max_refinements = 6", "max_refinements = 1");
    let mut s = LowThrustScenario::parse(&text, &path.display().to_string()).unwrap();
    let t = &mut s.transfer;
    (t.min_time_of_flight_d, t.max_time_of_flight_d, t.time_of_flight_guess_d) = (days, days, days);
    s
}

fn nodes() -> Vec<DesignNode> {
    let d: serde_json::Value = serde_json::from_slice(&std::fs::read(design()).unwrap()).unwrap();
    serde_json::from_value(d["nodes"].clone()).unwrap()
}

/// Moved to its own epochs, a design is its own nodes (to the boundary
/// tolerance, 10⁻⁹ AU: 0.15 km); moved two days longer and re-solved, it
/// is the design solved cold there: the same propellant within the short
/// mesh's own discretisation error (81 and 161 nodes differ by 3 g on the
/// baseline), departing when the cold one does.
#[test]
fn a_design_moved_to_new_epochs_and_re_solved_is_the_one_solved_cold_there() {
    let base = nodes();
    let s = coarse(798.0);
    let w = s.window().unwrap();
    let (from, to) = w.span();
    let mut bodies = s.dynamics.bodies.clone();
    bodies.extend([SolarBody::Earth, SolarBody::Moon].iter().filter(|b| !s.dynamics.bodies.contains(b)));
    let ephemeris = open_solar_kernel(&de440(), from, Epoch(to.0 + DAY_S), &bodies).unwrap();
    let target =
        Asteroid::propagate(&s.target.elements, w.elements_epoch, ephemeris.as_ref(), &s.dynamics.bodies, from, Epoch(to.0 + DAY_S))
            .unwrap();
    let (t0, tf) = (base[0].epoch_s, base[base.len() - 1].epoch_s);
    let same = moved_guess(ephemeris.as_ref(), &target, &base, Epoch(t0), tf - t0).unwrap();
    let worst =
        base.iter().zip(&same.states).map(|(n, x)| (0..3).map(|i| (n.state[i] - x[i]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
    assert!(worst < 1.0, "moved to its own epochs, a node moves {worst} km");
    assert_eq!(same.mesh.len(), base.len());
    let t = std::time::Instant::now();
    let warm = design_from(&s, ephemeris.as_ref(), Some(&base), |_| {}).unwrap();
    let warm_s = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let cold = solve(&s, ephemeris.as_ref(), |_| {}).unwrap();
    let cold_s = t.elapsed().as_secs_f64();
    eprintln!(
        "798 d: warm {:.5} kg on {} nodes in {warm_s:.1} s ({} iterations), cold {:.5} kg on {} nodes in {cold_s:.1} s ({} iterations)",
        warm.propellant_kg,
        warm.nodes.len(),
        warm.rounds.iter().map(|r| r.iterations).sum::<usize>(),
        cold.propellant_kg,
        cold.nodes.len(),
        cold.rounds.iter().map(|r| r.iterations).sum::<usize>()
    );
    assert!((warm.propellant_kg - cold.propellant_kg).abs() < 3e-3, "{} vs {} kg", warm.propellant_kg, cold.propellant_kg);
    assert!((warm.time_of_flight_d - 798.0).abs() < 1e-9 && warm.departure == cold.departure);
}

fn run_of(samples: u64) -> LowThrustRun {
    let s = shipped(samples, samples);
    let optimise = OptimiseSettings { samples, max_evaluations: 3, ..s.optimise.clone() };
    LowThrustRun::prepare(Scenario { optimise, ..s }).unwrap()
}

/// The first guess is the campaign's design flown by the campaign: J its
/// deterministic propellant plus its samples' mean stochastic, the same
/// bits; the next point (COBYLA's first step, along the departure)
/// decodes to its epochs, its TCMs from its first day every 30 d to 15 d
/// before the rendezvous; a run of two evaluations resumed from its log
/// replays them and evaluates none.
#[test]
fn the_first_guess_is_the_campaign_and_a_resumed_run_replays_its_log() {
    let run = run_of(20);
    let settings = Settings { method: Method::Cobyla, max_evaluations: 2, rho_begin: 0.25, x_tol: 1e-3, fd_step: 0.02 };
    let dir = std::env::temp_dir().join(format!("sim-host-lt-optimise-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("evaluations.jsonl");
    let first = minimise(&run, &run.start, &settings, &mut Log::open(&path, &run.identity(&settings)).unwrap(), &mut |_, _| {}).unwrap();
    assert_eq!((first.entries.len(), first.replayed), (2, 0));
    let c = Campaign::new(shipped(20, 20)).unwrap();
    let records = c.fly_all(&in_process, &|_| {}).unwrap();
    let row = c.manifest.propellant.as_ref().unwrap();
    let kg: Vec<f64> = records.iter().map(|r| r.propellant.unwrap().stochastic_kg).collect();
    let e = &first.entries[0].value;
    assert_eq!(e.objective, row.deterministic_kg + mean(&kg), "{}", e.detail);
    assert_eq!(e.detail["tcms"].as_u64(), Some(c.manifest.tcms as u64));
    let b = &run.bounds;
    let u = &first.entries[1].u;
    let p = b.decode(u);
    assert_eq!(p.departure.0, b.departure.0 + (2.0 * u[0] - 1.0) * b.departure_h * 3600.0);
    assert_eq!(p.time_of_flight_d, b.time_of_flight_d + (2.0 * u[1] - 1.0) * b.time_of_flight_window_d);
    assert!(p.departure.0 != b.departure.0, "the first step moves the departure: {u:?}");
    let d = run.design_at(&p).unwrap();
    let tcms: Vec<f64> = d.tcms.iter().map(|t| (parse_epoch(t).unwrap().0 - p.departure.0) / DAY_S).collect();
    assert!((tcms[0] - p.first_tcm_d).abs() < 1e-6, "{tcms:?}");
    assert!(tcms.windows(2).all(|w| (w[1] - w[0] - 30.0).abs() < 1e-6), "{tcms:?}");
    let last = tcms[tcms.len() - 1];
    assert!(last <= p.time_of_flight_d - 15.0 && last + 30.0 > p.time_of_flight_d - 15.0, "{tcms:?}");
    let again = minimise(&run, &run.start, &settings, &mut Log::open(&path, &run.identity(&settings)).unwrap(), &mut |_, _| {}).unwrap();
    assert_eq!((again.entries.len(), again.replayed), (2, 2));
    assert_eq!(again.best, first.best);
    let _ = std::fs::remove_dir_all(dir);
}
