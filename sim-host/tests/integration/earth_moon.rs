//! The Earth–Moon kind's flights on DE440 (feature `spice`): the DG plan
//! of a designed transfer, one sample through TCM1 and TCM2 to the halo
//! with the surrogate and with the filter on Sardinia tracking, PCE-CUT4
//! in the six departure inputs, and campaigns of the kind through the
//! campaign machinery (every error zero; the same bits on 1 and 2 threads,
//! sharded, merged and resumed). Every test flies the one transfer that
//! [`lumio`] designs once for the test binary.
#![cfg(feature = "spice")]

use super::spice::{de440, lumio_short};
use guidance_core::Epoch;
use sim_host::libration::design::{design, Design, EarthMoonScenario};
use sim_host::physics::earth_moon::LunarForces;
use sim_host::physics::ephemeris::DAY_S;
use sim_host::physics::spice::LunarKernel;
use std::path::PathBuf;
use std::sync::OnceLock;

/// The design the tests share: the shipped LUMIO scenario with its
/// arrivals cut to six hours of 2024-03-01 (the cheapest family of the full
/// design) and SLSQP to 100 evaluations, its kernel, and a folder holding
/// the design scenario (`lumio.toml`) and the design (`design.json`) as a
/// campaign reads them.
pub(crate) struct Lumio {
    pub scenario: EarthMoonScenario,
    pub kernel: LunarKernel,
    pub design: Design,
    pub dir: PathBuf,
}

/// [`Lumio`], designed on first use (about 10 s).
pub(crate) fn lumio() -> &'static Lumio {
    static LUMIO: OnceLock<Lumio> = OnceLock::new();
    LUMIO.get_or_init(|| {
        let scenario = lumio_short("2024-03-01T00:00:00", "2024-03-01T06:00:00", 100);
        let w = scenario.window().unwrap();
        let kernel = LunarKernel::open(&de440(), w.ephemeris.0, w.ephemeris.1, &LunarForces::FULL.bodies()).unwrap();
        let design = design(&scenario, &kernel, |_| ()).unwrap();
        assert!(!design.transfers.is_empty(), "no transfer from {} guesses", design.guesses.len());
        let dir = std::env::temp_dir().join(format!("sim-host-lumio-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("lumio.toml"), toml::to_string(&scenario).unwrap()).unwrap();
        std::fs::write(dir.join("design.json"), serde_json::to_string(&design).unwrap()).unwrap();
        Lumio { scenario, kernel, design, dir }
    })
}

#[test]
fn the_dg_plan_of_a_designed_transfer_steers_a_displaced_state_back_to_the_nominal_at_the_next_maneuver() {
    use sim_host::libration::flow::flow;
    use sim_host::libration::uplink::dg_plan;
    use sim_host::physics::earth_moon::EarthMoonDynamics;
    let Lumio { scenario, kernel, design: d, .. } = lumio();
    let tr = &d.transfers.first().expect("a transfer").transfer;
    let dynamics = EarthMoonDynamics { ephemeris: kernel, forces: scenario.dynamics.forces, srp_km3_s2: scenario.dynamics.srp_km3_s2() };
    let plan = dg_plan(&dynamics, tr, &sim_host::libration::uplink::TcmDays::RULES, None).unwrap();
    // The rules: TCM1 2 d and TCM2 8 d after the SMIM, their arcs' ends a
    // day before; the plan round-trips through its binary frame.
    let days = |e: Epoch| (e.0 - tr.departure.0) / DAY_S;
    assert_eq!(plan.tcms.iter().map(|s| (days(s.od_end), days(s.epoch))).collect::<Vec<_>>(), [(1.0, 2.0), (7.0, 8.0)]);
    let mut buf = vec![0u8; 1 << 17];
    let bytes = plan.encode(&mut buf).unwrap().to_vec();
    assert_eq!(guidance_core::plan::Plan::decode(&bytes).unwrap(), plan);
    // DG at TCM1 on a state 1 km and 1 cm/s off the nominal aims at the
    // nominal position at TCM2: flown in the full model the miss there is
    // second order (1 km of the first order against 0.1 % of it).
    let k1 = plan.node_at(plan.tcms[0].epoch).unwrap();
    let x1 = plan.nodes[k1].nominal;
    let dx = [1.0, -0.6, 0.4, 1e-5, -1e-5, 0.5e-5];
    let dv = guidance_core::dg::solve(&dx, &plan.tcms[0].dg_stm, 0.0).unwrap();
    let start: [f64; 6] = core::array::from_fn(|i| x1[i] + dx[i] + if i >= 3 { dv.0[i - 3] } else { 0.0 });
    let reached = flow(&dynamics, plan.tcms[0].epoch, &start, plan.tcms[1].epoch).unwrap();
    let k2 = plan.node_at(plan.tcms[1].epoch).unwrap();
    let nominal = plan.nodes[k2].nominal;
    let miss = (0..3).map(|k| (reached[k] - nominal[k]).powi(2)).sum::<f64>().sqrt();
    let undriven = flow(&dynamics, plan.tcms[0].epoch, &core::array::from_fn(|i| x1[i] + dx[i]), plan.tcms[1].epoch).unwrap();
    let drift = (0..3).map(|k| (undriven[k] - nominal[k]).powi(2)).sum::<f64>().sqrt();
    eprintln!("DG at TCM1: {miss:.2e} km left at TCM2 against {drift:.2} km uncorrected");
    assert!(miss < 1e-3 * drift, "DG leaves {miss} km at TCM2 (uncorrected {drift} km)");
}

/// A link that records every step's input and reply.
struct Recording {
    inner: Box<dyn sim_host::links::FlightLink>,
    steps: Vec<(guidance_core::exec::Input, sim_host::links::Reply)>,
}

impl sim_host::links::FlightLink for Recording {
    fn step(&mut self, epoch: Epoch, input: &guidance_core::exec::Input) -> Result<sim_host::links::Reply, sim_host::links::LinkError> {
        let reply = self.inner.step(epoch, input)?;
        self.steps.push((*input, reply));
        Ok(reply)
    }
    fn reset(&mut self) -> Result<(), sim_host::links::LinkError> {
        self.steps.clear();
        self.inner.reset()
    }
}

#[test]
fn an_earth_moon_sample_flies_dg_on_board_as_the_ground_computes_it_and_as_the_linear_covariance_predicts() {
    use guidance_core::exec::Input;
    use nalgebra::{Matrix6, Vector6};
    use rayon::prelude::*;
    use sim_host::campaign::earth_moon::{departure_covariance, EarthMoonFlights};
    use sim_host::campaign::sample::{Draws, ErrorModel};
    use sim_host::physics::earth_moon::EarthMoonDynamics;
    use sim_host::tour::uplink::Law;
    let Lumio { scenario, kernel, design: d, .. } = lumio();
    let designed = d.transfers.first().expect("a transfer");
    let tr = &designed.transfer;
    let dynamics = EarthMoonDynamics { ephemeris: kernel, forces: scenario.dynamics.forces, srp_km3_s2: scenario.dynamics.srp_km3_s2() };
    let flights = |errors: ErrorModel| {
        EarthMoonFlights::new(&dynamics, &d.quasi_halo, tr, sim_host::libration::uplink::TcmDays::RULES, errors, None).unwrap()
    };
    let quiet_flights = flights(ErrorModel::NONE);
    // The ground's fix: the plan does not depend on the error model.
    let plan = &quiet_flights.plan;
    let link = || Recording { inner: sim_host::campaign::in_process(Law::Dg, plan).unwrap(), steps: Vec::new() };
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();

    // Every error zero: no TCM to speak of, the nominal's arrival and HIM.
    let quiet = quiet_flights.setup(dynamics, 7);
    let s = quiet.fly(&mut link(), 0, &Draws::new(7, 0)).unwrap();
    let him_nominal = tr.dv_him_kms.map(|v| 1e3 * v);
    let him_off = norm(&[0, 1, 2].map(|i| s.him_mps[i] - him_nominal[i]));
    eprintln!(
        "errors zero: TCMs {:.1e} {:.1e} m/s, arrival {:.1} m, HIM {:.1e} m/s off the nominal",
        norm(&s.tcm_dv_mps[0]),
        norm(&s.tcm_dv_mps[1]),
        1e3 * s.arrival.distance_km,
        him_off
    );
    assert!(s.tcm_dv_mps.iter().all(|v| norm(v) < 1e-3), "{:?}", s.tcm_dv_mps);
    assert!(s.arrival.distance_km < 0.1 && him_off < 1e-2, "{:?}, HIM {him_off} m/s off", s.arrival);

    // The spec's dispersion and SMIM execution, the OD surrogate of 1 km and
    // 1 mm/s along the Earth line of sight, 4 km and 4 mm/s across it.
    let errors = ErrorModel {
        tcm_magnitude: 0.0,
        tcm_pointing_deg: 0.0,
        initial_position_km: 1.0,
        initial_velocity_kms: 1e-5,
        eu1_magnitude: 0.01,
        eu1_pointing_deg: 1.0,
        ..ErrorModel::REFERENCE
    };
    let dispersed_flights = flights(errors);
    assert_eq!(dispersed_flights.plan, *plan);
    let dispersed = dispersed_flights.setup(dynamics, 7);
    // The executive's TCMs are the ground's DG from the same fix, bit for
    // bit: Φ(t_k, cut-off) from the plan's chain, then guidance-core's DG.
    let mut rec = link();
    let one = dispersed.fly(&mut rec, 3, &Draws::new(7, 3)).unwrap();
    for (k, slot) in plan.tcms.iter().enumerate() {
        let (Input::Fix(fix), reply) = &rec.steps[k] else { panic!("step {k} is not a fix") };
        let node = plan.node_at(slot.epoch).unwrap();
        let dx = plan.nodes[node].stm.matrix() * Vector6::from_column_slice(&fix.dx);
        let ground = guidance_core::dg::solve(&core::array::from_fn(|i| dx[i]), &slot.dg_stm, 0.0).unwrap();
        assert_eq!(reply.command.unwrap().dv.0.map(f64::to_bits), ground.0.map(f64::to_bits), "TCM{}", k + 1);
        assert_eq!(one.tcm_dv_mps[k], ground.mps());
    }

    // TCM1 over 400 samples against the linear covariance: the truth's
    // deviation at the cut-off Φ₀ L ξ plus the fix's error, through
    // Φ(t₁, cut-off) and DG (linear in the estimate: its columns from unit
    // estimates), C = D Φ₁ (Φ₀ P₀ Φ₀ᵀ + P_OD) Φ₁ᵀ Dᵀ.
    let samples: Vec<_> = (0..400u64).into_par_iter().map(|i| dispersed.fly(&mut link(), i, &Draws::new(7, i)).unwrap()).collect();
    let slot = &plan.tcms[0];
    let (cut, tcm) = (plan.node_at(slot.od_end).unwrap(), plan.node_at(slot.epoch).unwrap());
    let phi0 = (1..=cut).fold(Matrix6::identity(), |m, k| plan.nodes[k].stm.matrix() * m);
    let phi1 = plan.nodes[tcm].stm.matrix();
    let p0 = Matrix6::from_fn(|i, j| departure_covariance(&errors, &tr.dv_smim_kms)[i][j]);
    // The surrogate's covariance on the line of sight at the cut-off (the
    // nominal's: a dispersed state's axes differ by 10⁻⁵ rad).
    let x_cut = plan.nodes[cut].nominal;
    let los = sim_host::navigation::knowledge::line_of_sight(&x_cut, &[0.0; 6]);
    let a = nalgebra::Matrix3::from_fn(|i, j| los[i][j]);
    let block = |sr: f64, st: f64| a.transpose() * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(sr * sr, st * st, st * st)) * a;
    let mut p_od = Matrix6::zeros();
    p_od.fixed_view_mut::<3, 3>(0, 0).copy_from(&block(errors.od_radial_km, errors.od_transverse_km));
    p_od.fixed_view_mut::<3, 3>(3, 3).copy_from(&block(errors.od_radial_kms, errors.od_transverse_kms));
    let mut dmat = nalgebra::Matrix3x6::zeros();
    for j in 0..6 {
        let mut e = [0.0; 6];
        e[j] = 1.0;
        let col = guidance_core::dg::solve(&e, &slot.dg_stm, 0.0).unwrap();
        for i in 0..3 {
            dmat[(i, j)] = col.0[i];
        }
    }
    let g = dmat * phi1;
    let c = g * (phi0 * p0 * phi0.transpose() + p_od) * g.transpose();
    let predicted = 1e6 * c.trace();
    let mc = samples.iter().map(|s| s.tcm_dv_mps[0].iter().map(|v| v * v).sum::<f64>()).sum::<f64>() / samples.len() as f64;
    eprintln!("TCM1: E‖Δv‖² {mc:.4} m²/s² over 400 samples, linear {predicted:.4}; 1σ {:.3} m/s", predicted.sqrt());
    // The mean square of 400 samples of a Gaussian's square norm: relative
    // error at most √(2/400) = 7 % (one direction dominating); 3σ.
    assert!((mc / predicted - 1.0).abs() < 0.21, "MC {mc}, linear {predicted}");
    let arrivals: Vec<f64> = samples.iter().map(|s| s.arrival.distance_km).collect();
    let worst = arrivals.iter().fold(0.0_f64, |m, &v| m.max(v));
    eprintln!("arrival: worst {worst:.2} km of 400, P(≤ 30 km) = {}", arrivals.iter().filter(|&&v| v <= 30.0).count() as f64 / 400.0);
}

#[test]
fn an_earth_moon_sample_with_the_filter_on_sardinia_tracking_re_centred_by_the_ground_knows_its_state_and_arrives_on_the_halo() {
    use rayon::prelude::*;
    use sim_host::campaign::earth_moon::{departure_covariance, EarthMoonFlights, EarthMoonSample, FilterNav};
    use sim_host::campaign::sample::{Draws, ErrorModel};
    use sim_host::navigation::tracking::{Station, TrackingSettings};
    use sim_host::physics::earth_moon::EarthMoonDynamics;
    use sim_host::tour::uplink::Law;
    let Lumio { scenario, kernel, design: d, .. } = lumio();
    let tr = &d.transfers.first().expect("a transfer").transfer;
    let dynamics = EarthMoonDynamics { ephemeris: kernel, forces: scenario.dynamics.forces, srp_km3_s2: scenario.dynamics.srp_km3_s2() };
    // LUMIO's tracking (docs/scenarios/lumio.md): the Sardinia antenna,
    // range hourly (130 m, and a 130 m bias), range-rate every 20 min
    // (0.2 mm/s), 15° mask, 0.5° Sun exclusion.
    let lumio = TrackingSettings { station: Station::sardinia(), range_bias_m: 130.0, ..TrackingSettings::default() };
    let errors =
        ErrorModel { initial_position_km: 1.0, initial_velocity_kms: 1e-5, eu1_magnitude: 0.01, eu1_pointing_deg: 1.0, ..ErrorModel::NONE };
    let p0 = departure_covariance(&errors, &tr.dv_smim_kms);
    let n = 200u64;
    let flights = |tracking: &TrackingSettings, recentre_passes: u32| {
        let nav = FilterNav { tracking: tracking.clone(), gate_nis: 25.0, process_noise_psd: 1e-27, recentre_passes };
        EarthMoonFlights::new(&dynamics, &d.quasi_halo, tr, sim_host::libration::uplink::TcmDays::RULES, errors, Some(nav)).unwrap()
    };
    let fly = |f: &EarthMoonFlights| -> Vec<EarthMoonSample> {
        let setup = f.setup(dynamics, 11);
        (0..n)
            .into_par_iter()
            .map(|i| setup.fly(sim_host::campaign::in_process(Law::Dg, &f.plan).unwrap().as_mut(), i, &Draws::new(11, i)).unwrap())
            .collect()
    };
    let chain = flights(&lumio, 0);
    let visible = chain.filter.as_ref().map_or(0, |(_, s)| s.slots.len());
    assert!(visible > 20, "{visible} slots");
    // The filter's plan, a node at every tracked epoch, round-trips
    // through its binary frame.
    let mut buf = vec![0u8; 1 << 17];
    let bytes = chain.plan.encode(&mut buf).unwrap().to_vec();
    assert_eq!(guidance_core::plan::Plan::decode(&bytes).unwrap(), chain.plan);
    assert_eq!(chain.plan.nodes.len(), visible + 6, "the start, two arc ends, two TCMs, the HIM and every tracked epoch");
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let mean = |samples: &[EarthMoonSample], f: &dyn Fn(&EarthMoonSample) -> f64| samples.iter().map(f).sum::<f64>() / n as f64;
    let report = |label: &str, samples: &[EarthMoonSample]| {
        let nees = [0, 1].map(|k| mean(samples, &|s| s.arc_ends[k].rtn.nees));
        let pos = [0, 1].map(|k| mean(samples, &|s| s.arc_ends[k].rtn.err_km.iter().map(|e| e * e).sum::<f64>()).sqrt());
        let vel = [0, 1].map(|k| mean(samples, &|s| s.arc_ends[k].rtn.err_mps.iter().map(|e| e * e).sum::<f64>()).sqrt());
        let tcm = [0, 1].map(|k| mean(samples, &|s| norm(&s.tcm_dv_mps[k]).powi(2)).sqrt());
        let worst = samples.iter().fold(0.0_f64, |m, s| m.max(s.arrival.distance_km));
        let used = mean(samples, &|s| f64::from(s.tracking.used));
        eprintln!(
            "{label}: {used:.0} measurements used a sample; NEES {nees:.3?}; knowledge RMS {pos:.3?} km, {vel:.5?} m/s; \
             TCM RMS {tcm:.3?} m/s; arrival worst {worst:.2} km"
        );
        (nees, pos, worst)
    };
    // The plan's chain alone: the first arc's data know the state far
    // better than the departure's covariance carried to the cut-off does
    // (Φ₀ P₀ Φ₀ᵀ, its position RMS; measured 2.9 km against 291 km), but
    // the linear filter about the nominal believes tens of metres (NEES
    // 2.5·10⁵, 1.1·10⁸ where χ²(6) has 6) and the second arc, six days of
    // linear prediction later, is lost (79 km).
    let (nees, pos, _) = report("the plan's chain", &fly(&chain));
    let plan = &chain.plan;
    let cut = plan.node_at(plan.tcms[0].od_end).unwrap();
    let phi0 = (1..=cut).fold(nalgebra::Matrix6::identity(), |m, k| plan.nodes[k].stm.matrix() * m);
    let carried = phi0 * nalgebra::Matrix6::from_fn(|i, j| p0[i][j]) * phi0.transpose();
    let prior_km = (carried[(0, 0)] + carried[(1, 1)] + carried[(2, 2)]).sqrt();
    assert!(pos[0] < 0.1 * prior_km, "{} km known against {prior_km} km carried", pos[0]);
    assert!(nees[0] > 1e3 && pos[1] > 10.0, "{nees:?}, {pos:?} km");
    // Re-centred by the ground on each arc's solution (three passes) the
    // second arc knows the state to a few hundred metres and every sample
    // arrives within the 30 km the scenario allows (measured 2.3 km at
    // worst); the NEES left (18, 24) is the unmodelled 130 m range bias:
    let recentred = fly(&flights(&lumio, 3));
    let (nees, pos, worst) = report("re-centred", &recentred);
    // The thesis's figure of merit, the TCMs' 99 % quantiles (kernel
    // estimate; its solution 53: 25.2 and 2.7 m/s).
    use sim_host::campaign::stats::{kqe, sorted};
    let q99 = [0, 1].map(|k| kqe(&sorted(&recentred.iter().map(|s| norm(&s.tcm_dv_mps[k])).collect::<Vec<_>>()), 0.99));
    let him = kqe(&sorted(&recentred.iter().map(|s| norm(&s.him_mps)).collect::<Vec<_>>()), 0.99);
    eprintln!("Q99: TCM1 {:.2} m/s, TCM2 {:.2} m/s, HIM {him:.2} m/s (nominal HIM {:.2} m/s)", q99[0], q99[1], 1e3 * norm(&tr.dv_him_kms));
    assert!(q99[0] > q99[1] && q99[0] < 60.0, "{q99:?}");
    assert!(pos[1] < 1.0 && worst < 30.0, "{pos:?} km, arrival {worst} km");
    assert!(nees.iter().all(|v| *v < 50.0), "{nees:?}");
    // without it the filter is consistent: the mean NEES of 200 samples
    // within 3σ of χ²(6)'s 6 (σ = √(12/200) = 0.24; measured 6.59, 6.69).
    let (nees, _, _) = report("re-centred, no bias", &fly(&flights(&TrackingSettings { range_bias_m: 0.0, ..lumio.clone() }, 3)));
    assert!(nees.iter().all(|v| (v - 6.0).abs() < 3.0 * (12.0_f64 / 200.0).sqrt()), "{nees:?}");
}

#[test]
fn pce_cut4_in_the_six_departure_inputs_recovers_an_earth_moon_transfers_tcm_and_arrival_moments() {
    use rayon::prelude::*;
    use sim_host::campaign::earth_moon::{EarthMoonFlights, EarthMoonSample};
    use sim_host::campaign::sample::{Draws, ErrorModel, Uncertain};
    use sim_host::physics::earth_moon::EarthMoonDynamics;
    use sim_host::tour::uplink::Law;
    use sim_host::uq::cut::CutRule;
    use sim_host::uq::hermite::Basis;
    use sim_host::uq::pce::quadrature;
    let Lumio { scenario, kernel, design: d, .. } = lumio();
    let tr = &d.transfers.first().expect("a transfer").transfer;
    let dynamics = EarthMoonDynamics { ephemeris: kernel, forces: scenario.dynamics.forces, srp_km3_s2: scenario.dynamics.srp_km3_s2() };
    // The six departure inputs alone (the spec's folded dispersion, the
    // navigation perfect): what the thesis's PCE-CUT4 with d = 6 spans.
    let errors =
        ErrorModel { initial_position_km: 1.0, initial_velocity_kms: 1e-5, eu1_magnitude: 0.01, eu1_pointing_deg: 1.0, ..ErrorModel::NONE };
    let flights = EarthMoonFlights::new(&dynamics, &d.quasi_halo, tr, sim_host::libration::uplink::TcmDays::RULES, errors, None).unwrap();
    let setup = flights.setup(dynamics, 5);
    let fly =
        |draws: Draws, i: u64| setup.fly(sim_host::campaign::in_process(Law::Dg, &flights.plan).unwrap().as_mut(), i, &draws).unwrap();
    // Outputs: TCM1's components and magnitude, TCM2's magnitude, the HIM's
    // magnitude, m/s.
    let outputs = |s: &EarthMoonSample| {
        let n = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        vec![s.tcm_dv_mps[0][0], s.tcm_dv_mps[0][1], s.tcm_dv_mps[0][2], n(&s.tcm_dv_mps[0]), n(&s.tcm_dv_mps[1]), n(&s.him_mps)]
    };
    let names = ["TCM1 x", "TCM1 y", "TCM1 z", "‖TCM1‖", "‖TCM2‖", "‖HIM‖"];
    let rule = CutRule::new(4, 6).unwrap();
    assert_eq!(rule.points.len(), 77);
    let inputs: Vec<Uncertain> = (0..6).map(Uncertain::Initial).collect();
    let ys: Vec<Vec<f64>> = rule.points.par_iter().enumerate().map(|(i, p)| outputs(&fly(Draws::at(&inputs, p), i as u64))).collect();
    let pce = quadrature(&Basis::new(6, 2), &rule, &ys).unwrap();
    // The truth: 1000 samples; and Monte Carlo of PCE-CUT4's cost, 77.
    let mc: Vec<Vec<f64>> = (0..1000u64).into_par_iter().map(|i| outputs(&fly(Draws::new(5, i), i))).collect();
    let moments = |rows: &[Vec<f64>], k: usize| {
        let n = rows.len() as f64;
        let m = rows.iter().map(|r| r[k]).sum::<f64>() / n;
        (m, (rows.iter().map(|r| (r[k] - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
    };
    for (k, name) in names.iter().enumerate() {
        let (m, s) = moments(&mc, k);
        let (m77, s77) = moments(&mc[..77], k);
        let (mp, sp) = (pce[k].mean(), pce[k].std());
        eprintln!(
            "{name}: MC(1000) {m:.3} ± {s:.3}; PCE-CUT4 {mp:.3} ± {sp:.3} (σ {:+.1} %); MC(77) {m77:.3} ± {s77:.3} (σ {:+.1} %) m/s",
            100.0 * (sp / s - 1.0),
            100.0 * (s77 / s - 1.0)
        );
        // The components are nearly linear in the inputs: PCE's σ within
        // the truth's own sampling error, 3/√2000 = 6.7 %, and its mean
        // within 3σ/√1000 of the truth's.
        if k < 3 {
            assert!((sp / s - 1.0).abs() < 0.067 && (mp - m).abs() < 3.0 * s / 1000f64.sqrt(), "{name}: {mp} ± {sp} against {m} ± {s}");
        }
    }
}

/// The shipped LUMIO campaign (`sim-host/data/lumio-campaign.toml`) on the
/// shared design's cheapest transfer, DE440 from the test's kernel, small.
pub(crate) fn shipped_campaign(samples: u64, part_size: u64) -> sim_host::campaign::scenario::Scenario {
    use sim_host::campaign::scenario::Scenario;
    use sim_host::physics::choice::Source;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/lumio-campaign.toml");
    let mut s = Scenario::load(&path).unwrap();
    let em = s.earth_moon.as_mut().unwrap();
    em.design = lumio().dir.join("design.json").display().to_string();
    assert!(em.scenario.ends_with("data/lumio.toml"), "{}: the design scenario is taken from the file's folder", em.scenario);
    s.ephemeris.planets = Source::Spk(de440());
    Scenario { samples, part_size, bootstrap: 200, ..s }
}

/// Run `shard` of `c` into `dir` on a pool of `threads`.
pub(crate) fn run(c: &sim_host::campaign::Campaign, dir: &std::path::Path, shard: sim_host::campaign::Shard, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| c.run(dir, shard, &sim_host::campaign::in_process, &|_| {})).unwrap();
}

/// Merge `dir` as `sim-host merge` does: the summary.
pub(crate) fn merge(dir: &std::path::Path) -> (sim_host::campaign::summary::Summary, Vec<u8>) {
    use sim_host::campaign::summary::Summary;
    let m = sim_host::campaign::Manifest::load(dir).unwrap();
    let records = m.read_all(dir).unwrap();
    let s = Summary::of(&m, &records);
    sim_host::campaign::report::write(dir, &s, &records, true).unwrap();
    (s, std::fs::read(dir.join("summary.json")).unwrap())
}

pub(crate) fn fresh(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sim-host-em-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn an_earth_moon_campaign_with_every_error_zero_flies_no_tcm_and_arrives_on_the_halo() {
    use sim_host::campaign::scenario::{NavMode, Scenario, Sigmas};
    use sim_host::campaign::{in_process, Campaign};
    let sc = Scenario { errors: Sigmas::ZERO, nav: NavMode::Surrogate, ..shipped_campaign(3, 2) };
    let c = Campaign::new(sc).unwrap();
    let tr = &lumio().design.transfers[0].transfer;
    let m = &c.manifest;
    let row = m.arrival.as_ref().expect("the arrival row");
    let norm = |v: &[f64; 3]| 1e3 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    assert_eq!((m.tcms, m.flybys.len(), row.transfer), (2, 0, 1));
    assert!((row.smim_mps - norm(&tr.dv_smim_kms)).abs() < 1e-12 && (row.him_mps - norm(&tr.dv_him_kms)).abs() < 1e-12);
    let records = c.fly_all(&in_process, &|_| {}).unwrap();
    assert_eq!(records.len(), 3);
    for r in &records {
        assert!(r.error.is_empty(), "{}", r.error);
        let tcm = r.tcm_dv_mps.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max);
        // The nominal flown again: its own arrival (2 m from the quasi-halo,
        // the design's re-flight), its own HIM, and no correction.
        let a = r.arrival.unwrap();
        let him_off = (0..3).map(|i| (a.him_mps[i] - 1e3 * tr.dv_him_kms[i]).powi(2)).sum::<f64>().sqrt();
        eprintln!(
            "errors zero: largest TCM {tcm:.1e} m/s, arrival {:.1} m, {:+.2} s, HIM {him_off:.1e} m/s off",
            1e3 * r.final_position_error_km,
            a.epoch_s
        );
        assert!(tcm < 1e-3, "{tcm} m/s");
        assert!(r.final_position_error_km < 0.1 && a.epoch_s.abs() < 60.0 && him_off < 1e-2, "{r:?}");
        let s = a.synodic_km;
        assert!(
            ((s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt() - r.final_position_error_km).abs() < 1e-9,
            "a rotation keeps the distance"
        );
    }
    let s = sim_host::campaign::summary::Summary::of(m, &records);
    let a = s.laws["dg"].arrival.as_ref().unwrap();
    assert_eq!(a.p_within, 1.0);
    assert!((a.dv_deterministic_mps - tr.total_dv_m_s()).abs() < 1e-9, "{} vs {}", a.dv_deterministic_mps, tr.total_dv_m_s());
    assert!(a.dv_deterministic_stochastic_mps - a.dv_deterministic_mps < 1e-3);
}

#[test]
fn an_earth_moon_campaign_with_the_filter_is_the_same_bits_on_one_and_two_threads_sharded_merged_and_resumed() {
    use sim_host::campaign::{part_path, Campaign, Shard};
    let c = Campaign::new(shipped_campaign(6, 2)).unwrap();
    assert!(c.schedule.as_ref().is_some_and(|s| !s.slots.is_empty()), "the filter's tracking schedule");
    let (a, b, s) = (fresh("t1"), fresh("t2"), fresh("shards"));
    run(&c, &a, Shard::ALL, 1);
    run(&c, &b, Shard::ALL, 2);
    for k in 0..3 {
        run(&c, &s, Shard { index: k, count: 3 }, 2);
    }
    let parts = |d: &std::path::Path| (0..3).map(|p| std::fs::read(part_path(d, p)).unwrap()).collect::<Vec<_>>();
    let ((summary, sa), (_, sb), (_, ss)) = (merge(&a), merge(&b), merge(&s));
    assert_eq!(sa, sb, "summary.json differs between 1 and 2 threads");
    assert_eq!(sa, ss, "summary.json differs between one run and 3 merged shards");
    assert_eq!(parts(&a), parts(&b));
    assert_eq!(parts(&a), parts(&s));
    // A part lost (a run killed before it was stored) is flown again to the
    // same bytes; the others are found done.
    let before = parts(&a);
    std::fs::remove_file(part_path(&a, 1)).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let (flown, found) = pool.install(|| c.run(&a, Shard::ALL, &sim_host::campaign::in_process, &|_| {})).unwrap();
    assert_eq!((flown, found), (1, 2));
    assert_eq!(parts(&a), before);
    assert_eq!(merge(&a).1, sa);
    // The summary reads as the kind's: the filter's knowledge at both
    // cut-offs, the arrival, its probability, the cost as the thesis counts it.
    let l = &summary.laws["dg"];
    let arr = l.arrival.as_ref().unwrap();
    eprintln!(
        "filter campaign, 6 samples: NEES {:.1} / {:.1}, arrival {:.2} km mean, HIM {:.2} m/s, Δv_D+S {:.2} m/s",
        l.knowledge[0].nees_mean, l.knowledge[1].nees_mean, arr.distance_km.mean, arr.him_mps.mean, arr.dv_deterministic_stochastic_mps
    );
    assert_eq!((l.samples, l.failed), (6, 0));
    assert!(l.tracking.used_mean > 50.0, "{} measurements a sample", l.tracking.used_mean);
    assert_eq!(l.knowledge_history.len(), c.schedule.as_ref().unwrap().slots.len());
    assert!(l.knowledge_history.iter().all(|h| h.samples == 6 && h.nees_mean > 0.0), "the filter's knowledge after every slot");
    assert!(arr.p_within == 1.0 && arr.distance_km.mean < 30.0);
    let html = std::fs::read_to_string(a.join("report.html")).unwrap();
    assert!(html.contains("Transfer and arrival on the quasi-halo") && html.contains("Arrival dispersion, synodic x–y"));
    // The figure script reads the kind's parts with pandas and redraws.
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/campaign_figures.py");
    let out = std::process::Command::new("python3").arg(script).arg(&a).output().expect("python3 runs");
    assert!(out.status.success(), "campaign_figures.py: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("arrival.png, knowledge.png"), "{}", String::from_utf8_lossy(&out.stdout));
    for d in [a, b, s] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn an_earth_moon_campaign_refuses_what_its_kind_does_not_fly_by_name() {
    use sim_host::campaign::scenario::{Linearisation, Scenario};
    use sim_host::campaign::Campaign;
    use sim_host::tour::uplink::Law;
    let refused = |s: Scenario| Campaign::new(s).err().map(|e| e.to_string()).unwrap_or_default();
    let base = shipped_campaign(2, 2);
    let tg = refused(Scenario { laws: vec![Law::Tg, Law::Dg], ..base.clone() });
    assert!(tg.contains("earth_moon.scenario") && tg.contains("DG alone"), "{tg}");
    let mut recentred = base.clone();
    recentred.guidance.dg = Linearisation::Recentred;
    assert!(refused(recentred).contains("guidance.dg = \"nominal\""));
    let mut eleventh = base.clone();
    eleventh.earth_moon.as_mut().unwrap().transfer = 99;
    let e = refused(eleventh);
    assert!(e.contains("earth_moon.transfer: 99") && e.contains("transfers"), "{e}");
    let mut lost = base.clone();
    lost.earth_moon.as_mut().unwrap().design = "/nonexistent/design.json".into();
    assert!(refused(lost).contains("earth_moon.design: /nonexistent/design.json"));
    let mut not_json = base.clone();
    not_json.earth_moon.as_mut().unwrap().design = lumio().dir.join("lumio.toml").display().to_string();
    assert!(refused(not_json).contains("not a design of `sim-host nominal --design`"));
    let mut early = base.clone();
    early.earth_moon.as_mut().unwrap().tcm_days = sim_host::libration::uplink::TcmDays([1.0, 8.0]);
    let e = refused(early);
    assert!(e.contains("earth_moon.tcm_days") && e.contains("TCM1 on day 1"), "{e}");
    // Moved within the bounds: the manifest's timeline says so.
    let mut moved = base.clone();
    moved.earth_moon.as_mut().unwrap().tcm_days = sim_host::libration::uplink::TcmDays([3.0, 9.5]);
    let c = Campaign::new(moved).unwrap();
    let tr = &lumio().design.transfers[0].transfer;
    let day = |iso: &str| (sim_host::physics::time::parse_epoch(iso).unwrap().0 - tr.departure.0) / DAY_S;
    // (ISO epochs to the microsecond: 10⁻¹¹ d.)
    let t = &c.manifest.timeline;
    let got = [&t[0], &t[1]].map(|r| [day(&r.od_start_tdb), day(&r.od_end_tdb), day(&r.tcm_tdb)]);
    for (g, want) in got.iter().flatten().zip([1.0, 2.0, 3.0, 7.5, 8.5, 9.5]) {
        assert!((g - want).abs() < 1e-10, "{got:?}");
    }
    let mut far = base;
    far.earth_moon.as_mut().unwrap().within_km = f64::NAN;
    assert!(refused(far).contains("earth_moon.within_km"));
    // The design scenario itself is no campaign: refused by its kind.
    let design = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/lumio.toml");
    let e = Scenario::load(&design).err().unwrap().to_string();
    assert!(e.contains("design scenario") && e.contains("[earth_moon]"), "{e}");
}

/// `sim-host uq`'s preparation on this kind: the six departure inputs
/// (the SMIM's execution folded into the velocity draws), the CUT4 rule's
/// 77 points as the campaign's draws; and on those draws a quadratic of
/// the departure's deviation `δx = L ξ`, `y = aᵀδx + δxᵀBδx`, comes out of
/// the order-2 expansion with its closed-form moments, `E y = tr(BP₀)`,
/// `Var y = aᵀP₀a + 2 tr(BP₀BP₀)` (CUT4 integrates degree 5 exactly, the
/// products of a quadratic and the basis are of degree 4).
#[test]
fn pce_cut4_on_this_kinds_six_inputs_recovers_a_quadratic_of_the_departure_exactly() {
    use nalgebra::{Matrix6, Vector6};
    use sim_host::campaign::earth_moon::{cholesky_lower, departure_covariance};
    use sim_host::campaign::sample::Uncertain;
    use sim_host::campaign::scenario::{NavMode, Scenario};
    use sim_host::uq::hermite::Basis;
    use sim_host::uq::pce::quadrature;
    use sim_host::uq::run::{prepare, Method, Settings};
    let mut sc = Scenario { nav: NavMode::Surrogate, ..shipped_campaign(1, 50) };
    (sc.errors.od_radial_km, sc.errors.od_radial_mps, sc.errors.od_transverse_km, sc.errors.od_transverse_mps) = (0.0, 0.0, 0.0, 0.0);
    // The SMIM's execution alone, the state exact: the velocity draws are
    // still inputs, for they carry it.
    (sc.errors.initial_position_km, sc.errors.initial_velocity_mps) = (1.0, 0.0);
    let errors = sc.errors();
    let p = prepare(sc, Settings { method: Method::Cut4, order: 2, samples: None, draws: 1000 }).unwrap();
    assert_eq!(p.inputs, (0..6).map(Uncertain::Initial).collect::<Vec<_>>());
    let rule = p.rule.as_ref().unwrap();
    assert_eq!((rule.points.len(), p.campaign.manifest.scenario.samples), (77, 77));
    let tr = &lumio().design.transfers[0].transfer;
    let p0 = departure_covariance(&errors, &tr.dv_smim_kms);
    let l = Matrix6::from_fn(|i, j| cholesky_lower(&p0).unwrap()[i][j]);
    let p0 = Matrix6::from_fn(|i, j| p0[i][j]);
    // Scaled to km and m/s so that both halves weigh.
    let s = Matrix6::from_diagonal(&Vector6::new(1.0, 1.0, 1.0, 1e3, 1e3, 1e3));
    let a = s * Vector6::new(0.3, -1.1, 0.7, 2.0, -0.4, 1.3);
    let b =
        s * Matrix6::from_fn(|i, j| 0.1 * ((i + 2 * j) % 5) as f64 + 0.1 * ((j + 2 * i) % 5) as f64 + if i == j { 1.0 } else { 0.0 }) * s;
    let y = |dx: &Vector6<f64>| a.dot(dx) + (dx.transpose() * b * dx)[(0, 0)];
    let ys: Vec<Vec<f64>> = (0..77).map(|i| vec![y(&(l * Vector6::from(p.campaign.draws(i).initial())))]).collect();
    let e = &quadrature(&Basis::new(6, 2), rule, &ys).unwrap()[0];
    let bp = b * p0;
    let (mean, var) = (bp.trace(), (a.transpose() * p0 * a)[(0, 0)] + 2.0 * (bp * bp).trace());
    eprintln!("quadratic of the departure: mean {} (closed form {mean}), σ {} ({})", e.mean(), e.std(), var.sqrt());
    assert!((e.mean() - mean).abs() < 1e-9 * mean.abs().max(1.0), "{} vs {mean}", e.mean());
    assert!((e.std() - var.sqrt()).abs() < 1e-9 * var.sqrt(), "{} vs {}", e.std(), var.sqrt());
}
