//! The low-thrust kind's campaigns on DE440 (features `spice` and
//! `ipopt`): the shipped M-ARGO campaign on a short design of the
//! baseline's epochs, every error zero, and with every error its parts
//! and summary the same bits on one and two threads and in shards.
#![cfg(all(feature = "spice", feature = "ipopt"))]

use crate::common::design_of;
use crate::earth_moon::{fresh, merge, run};
use crate::spice::de440;
use sim_host::campaign::scenario::{NavMode, Scenario, Sigmas};
use sim_host::campaign::{in_process, part_path, Campaign, Shard};
use sim_host::low_thrust::process_noise::ProcessNoise;
use sim_host::physics::choice::Source;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The baseline's epochs on a coarse mesh (40 segments, one refinement),
/// designed once by the command line: its `design.json`.
pub fn design() -> &'static Path {
    static DESIGN: OnceLock<PathBuf> = OnceLock::new();
    DESIGN.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("sim-host-lt-campaign-{}", std::process::id()));
        design_of(&dir, "margo-baseline.toml", &[("segments = 80", "segments = 40"), ("max_refinements = 6", "max_refinements = 1")])
    })
}

/// The shipped campaign on the short design, small.
pub fn shipped(samples: u64, part_size: u64) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/margo-campaign.toml");
    let mut s = Scenario::load(&path).unwrap();
    let lt = s.low_thrust.as_mut().unwrap();
    assert!(lt.scenario.ends_with("data/margo-baseline.toml"), "{}: the design scenario is taken from the file's folder", lt.scenario);
    lt.design = design().display().to_string();
    s.ephemeris.planets = Source::Spk(de440());
    Scenario { samples, part_size, bootstrap: 200, ..s }
}

/// Every error and the process noise zero: the flights fly the nominal
/// as flown, each TCM's correction below 1 mm/s, the rendezvous on the
/// nominal's within 1 km and 1 mm/s (the truth stops at the noise path's
/// knots, the nominal does not: metres), no more stochastic propellant than
/// every TCM's 1 mm/s would burn (5.8·10⁻⁶ kg each at Isp 40 s); the deterministic
/// propellant the design's and the nominal impulses'.
#[test]
fn a_low_thrust_campaign_with_every_error_zero_flies_the_nominal_and_burns_no_cold_gas() {
    let mut sc = Scenario { errors: Sigmas::ZERO, nav: NavMode::Surrogate, ..shipped(2, 2) };
    sc.low_thrust.as_mut().unwrap().process_noise = ProcessNoise::OFF;
    let c = Campaign::new(sc).unwrap();
    let m = &c.manifest;
    let row = m.propellant.as_ref().expect("the propellant row");
    let d: serde_json::Value = serde_json::from_slice(&std::fs::read(design()).unwrap()).unwrap();
    assert_eq!(m.tcms, d["tcms"].as_array().unwrap().len());
    assert_eq!(m.timeline.len(), m.tcms);
    assert!((row.design_kg - d["propellant_kg"].as_f64().unwrap()).abs() < 1e-15);
    // The coarse mesh's defects are re-aimed by the nominal impulses: tens
    // of grams of cold gas here, under a gram on the shipped mesh.
    eprintln!("design {:.4} kg, nominal impulses {:.4} kg", row.design_kg, row.impulses_kg);
    assert!((row.deterministic_kg - row.design_kg - row.impulses_kg).abs() < 1e-15 && row.impulses_kg < 0.2);
    assert!(row.noise_velocity_rms_mps == 0.0 && row.noise_floor_kg == 0.0, "no process noise, no floor: {row:?}");
    let records = c.fly_all(&in_process, &|_| {}).unwrap();
    assert_eq!(records.len(), 2);
    for r in &records {
        assert!(r.error.is_empty(), "{}", r.error);
        let tcm = r.tcm_dv_mps.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max);
        let p = r.propellant.unwrap();
        eprintln!(
            "errors zero: largest TCM {tcm:.1e} m/s, rendezvous {:.3} km, {:.1e} m/s off, {:.1e} kg cold gas",
            r.final_position_error_km, r.final_velocity_error_mps, p.stochastic_kg
        );
        assert!(tcm < 1e-3, "{tcm} m/s");
        assert!(r.final_position_error_km < 1.0 && r.final_velocity_error_mps < 1e-3, "{r:?}");
        assert!(p.stochastic_kg < 5.8e-6 * m.tcms as f64, "{}", p.stochastic_kg);
    }
    let s = sim_host::campaign::summary::Summary::of(m, &records);
    let p = s.laws["dg"].propellant.as_ref().unwrap();
    assert!(
        (p.total_kg - row.deterministic_kg - p.stochastic_kg.mean).abs() < 1e-12 && p.stochastic_kg.mean < 5.8e-6 * m.tcms as f64,
        "{p:?}"
    );
}

/// With every error (the initial dispersion, the process noise, New
/// Norcia's tracking with its bias and station errors) and the filter:
/// the parts and the summary are the same bytes on one and two threads
/// and in two shards merged; the summary reads as the kind's.
#[test]
fn a_low_thrust_campaign_is_the_same_bits_on_one_and_two_threads_and_in_shards() {
    let c = Campaign::new(shipped(4, 2)).unwrap();
    assert!(c.schedule.as_ref().is_some_and(|s| !s.slots.is_empty()), "the filter's tracking schedule");
    let (a, b, s) = (fresh("lt-t1"), fresh("lt-t2"), fresh("lt-shards"));
    run(&c, &a, Shard::ALL, 1);
    run(&c, &b, Shard::ALL, 2);
    for k in 0..2 {
        run(&c, &s, Shard { index: k, count: 2 }, 1);
    }
    let parts = |d: &Path| (0..2).map(|p| std::fs::read(part_path(d, p)).unwrap()).collect::<Vec<_>>();
    let ((summary, sa), (_, sb), (_, ss)) = (merge(&a), merge(&b), merge(&s));
    assert_eq!(parts(&a), parts(&b), "parts differ between 1 and 2 threads");
    assert_eq!(parts(&a), parts(&s), "parts differ between one run and 2 merged shards");
    assert_eq!(sa, sb);
    assert_eq!(sa, ss);
    let l = &summary.laws["dg"];
    let p = l.propellant.as_ref().unwrap();
    eprintln!(
        "filter campaign, 4 samples: stochastic propellant {:.4} ± {:.4} kg ({:.1} % of {:.4}), NEES at TCM 2 {:.1}",
        p.stochastic_kg.mean,
        p.stochastic_kg.std,
        100.0 * p.stochastic_fraction,
        p.deterministic_kg,
        l.knowledge[1].nees_mean
    );
    assert_eq!((l.samples, l.failed), (4, 0));
    // The processes' white limit along the design (METHODS §10.6): 3.3 m/s
    // on the shipped mesh, 0.19 kg of cold gas.
    let row = c.manifest.propellant.as_ref().unwrap();
    assert!((2.5..4.5).contains(&row.noise_velocity_rms_mps) && (0.1..0.3).contains(&row.noise_floor_kg), "{row:?}");
    assert!(p.stochastic_kg.mean > 0.0 && l.tracking.used_mean > 100.0, "{p:?}");
    assert_eq!(l.knowledge_history.len(), c.schedule.as_ref().unwrap().slots.len());
    let html = std::fs::read_to_string(a.join("report.html")).unwrap();
    assert!(html.contains("<h2>Propellant</h2>") && html.contains("CDF of the stochastic propellant"));
    for d in [a, b, s] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// What the kind does not fly is refused by name before the kernel opens.
#[test]
fn a_low_thrust_campaign_refuses_what_its_kind_does_not_fly_by_name() {
    let refused = |s: Scenario| Campaign::new(s).err().map(|e| e.to_string()).unwrap_or_default();
    let mut base = shipped(2, 2);
    base.low_thrust.as_mut().unwrap().design = "/nonexistent/design.json".into();
    let tg = refused(Scenario { laws: vec![sim_host::tour::uplink::Law::Tg, sim_host::tour::uplink::Law::Dg], ..base.clone() });
    assert!(tg.contains("low_thrust.scenario") && tg.contains("DG alone"), "{tg}");
    let mut executed = base.clone();
    executed.errors.tcm_magnitude_pct = 1.0;
    let e = refused(executed);
    assert!(e.contains("errors.tcm_magnitude_pct"), "{e}");
    let mut negative = base.clone();
    negative.low_thrust.as_mut().unwrap().process_noise.thrust_pointing_deg = -1.0;
    let e = refused(negative);
    assert!(e.contains("low_thrust.process_noise") && e.contains("thrust_pointing_deg = -1"), "{e}");
    let e = refused(base);
    assert!(e.contains("low_thrust.design: /nonexistent/design.json"), "{e}");
}
