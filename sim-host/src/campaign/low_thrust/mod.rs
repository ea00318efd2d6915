//! One sample of the low-thrust kind: the design's control flown open
//! loop from a dispersed departure under the sample's Gauss–Markov
//! process noise, each TCM computed on board by the executive from its
//! own plan (DG on the nominal STM, [`crate::low_thrust::uplink`]) and the
//! filter's estimate on New Norcia's range and Doppler (or the ground's
//! fix by the OD surrogate), burnt by cold gas with its propellant taken
//! from the truth's mass, to the arrival (docs/scenarios/margo.md,
//! "Navigation").
//!
//! The sample's randomness: its initial state from [`Draws::initial`]
//! (`σ_r`, `σ_v` per axis), and from its own streams `(seed, sample)` the
//! noise path (the seven processes in turn, on a grid of
//! [`NOISE_STEP_S`]), the tracking ([`TrackingNoise`]) and, with the
//! surrogate, each arc's OD error.

pub mod a_priori;
mod flown;

pub use a_priori::Handover;
pub use flown::FlownLowThrust;

use crate::campaign::sample::{estimate_error, surrogate_fix, Draws, ErrorModel, SampleError, TrackingCounts};
use crate::campaign::scenario::ArcAPriori;
use crate::links::{FlightLink, Reply};
use crate::low_thrust::process_noise::{NoisePath, ProcessNoise, Truth};
use crate::low_thrust::uplink::{arcs, burnt, cold_gas_kg, tcm_plan, FilterTuning, FlownNominal, Timeline, UplinkError, FLIGHT};
use crate::navigation::knowledge::{line_of_sight, rtn, ArcEnd, Knowledge};
use crate::navigation::tracking::{Schedule, TrackingNoise, TrackingSettings};
use crate::physics::body::Body;
use crate::physics::ephemeris::EphemerisError;
use crate::physics::heliocentric::{HeliocentricDynamics, SolarBody, SunCentred};
use crate::rng::Stream;
use guidance_core::exec::Input;
use guidance_core::plan::Plan;
use guidance_core::{DeltaV, Epoch};
use serde::{Deserialize, Serialize};

/// The noise path's grid, s: τ/12 for τ = 1 day, where linear
/// interpolation between exact samples keeps the variance of the
/// integrated process within 1 % ([`crate::physics::gauss_markov`]).
pub const NOISE_STEP_S: f64 = 7200.0;

/// The flights of one design: what every sample shares.
pub struct LowThrustFlights {
    /// The nominal as flown.
    pub nominal: FlownNominal,
    /// One plan per TCM.
    pub plans: Vec<Plan>,
    /// With the filter: the tracking and its schedule (every arc's slots).
    pub filter: Option<(TrackingSettings, Schedule)>,
    /// The initial state's 1σ and, with the surrogate, the OD error.
    pub errors: ErrorModel,
    /// The process noise.
    pub noise: ProcessNoise,
    /// With the filter and carried a priori: what carries each arc's
    /// solution to the next arc's start ([`a_priori`]); empty otherwise.
    pub handovers: Vec<Handover>,
}

/// What one sample of this kind measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LowThrustSample {
    /// Sample index.
    pub index: u64,
    /// The correction commanded at each TCM (on top of its nominal
    /// impulse), m/s.
    pub tcm_dv_mps: Vec<[f64; 3]>,
    /// The executive's status word after each cut-off.
    pub status: Vec<u32>,
    /// The knowledge at each arc's end.
    pub arc_ends: Vec<ArcEnd>,
    /// What the tracking did.
    pub tracking: TrackingCounts,
    /// The filter's knowledge after each scheduled slot.
    pub history: Vec<Knowledge>,
    /// The cold gas the corrections burnt (the stochastic propellant), kg.
    pub propellant_kg: f64,
    /// The truth less the nominal at arrival: position km, velocity m/s.
    pub arrival_error: [f64; 6],
    /// The final mass, kg.
    pub final_mass_kg: f64,
}

/// Why the flights could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum LowThrustFlightsError {
    /// The nominal or a plan.
    #[error(transparent)]
    Uplink(#[from] UplinkError),
    /// The tracking geometry.
    #[error("the tracking schedule: {0}")]
    Schedule(#[from] EphemerisError),
}

impl LowThrustFlights {
    /// The flights of `nominal` under `errors` and `noise`, each TCM's arc
    /// on `timeline`, navigated by the filter on `tracking` (with its
    /// tuning; each arc after the first starting from `a_priori`) or,
    /// without, by the surrogate.
    pub fn new(
        dynamics: &HeliocentricDynamics,
        nominal: FlownNominal,
        timeline: &Timeline,
        errors: ErrorModel,
        noise: ProcessNoise,
        tracking: Option<(TrackingSettings, FilterTuning)>,
        a_priori: ArcAPriori,
    ) -> Result<LowThrustFlights, LowThrustFlightsError> {
        let arcs = arcs(nominal.departure, &nominal.tcms, timeline);
        let (filter, tuning) = match tracking {
            None => (None, None),
            Some((settings, tuning)) => {
                let list: Vec<_> = arcs.iter().map(|&(a, b)| (a, b, Body::Earth)).collect();
                let mut candidates = Schedule::candidates(&settings, &list);
                // A carried a priori enters its arc's chain on the first leg
                // (the reference update's jump and noise at node 1,
                // [`a_priori::a_priori_update`]): a measurement at the arc's
                // first epoch would meet the plan's own prior alone, a zero
                // mean of metres, and be gated out or pull the estimate
                // there. The first arc starts from its own prior.
                if a_priori == ArcAPriori::Carried {
                    candidates.retain(|c| c.arc == 0 || arcs.get(c.arc).is_none_or(|&(start, _)| c.epoch.0 > start.0));
                }
                let epochs: Vec<f64> = candidates.iter().map(|c| c.epoch.0).collect();
                let states: Vec<[f64; 6]> = nominal.states(dynamics, &epochs)?.iter().map(|x| core::array::from_fn(|i| x[i])).collect();
                let schedule = Schedule::along(&settings, &SunCentred(dynamics.ephemeris), candidates, &states)?;
                (Some((settings, schedule)), Some(tuning))
            }
        };
        let mut plans = Vec::with_capacity(arcs.len());
        for (k, arc) in arcs.iter().enumerate() {
            let epochs: Vec<Epoch> =
                filter.as_ref().map_or_else(Vec::new, |(_, s)| s.slots.iter().filter(|sl| sl.arc == k).map(|sl| sl.epoch).collect());
            plans.push(tcm_plan(dynamics, &nominal, &noise, *arc, k, &epochs, tuning)?);
        }
        let mut handovers = Vec::new();
        if filter.is_some() && a_priori == ArcAPriori::Carried {
            for k in 1..plans.len() {
                let dt = plans[k].start.0 - plans[k - 1].tcms.first().map_or(plans[k].start.0, |s| s.od_end.0);
                plans[k].prior_var = a_priori::handover_variances(&plans[k], dt, &plans[0].prior_var);
                plans[k].validate().map_err(|error| UplinkError::Plan { index: k + 1, error })?;
                handovers.push(Handover::between(dynamics, &nominal, &noise, k - 1, &plans[k - 1], &plans[k])?);
            }
        }
        Ok(LowThrustFlights { nominal, plans, filter, errors, noise, handovers })
    }

    /// Fly sample `index` of campaign `seed` with `draws`, TCM `k` through
    /// `links[k]` (each reset first, flying its own plan).
    pub fn fly(
        &self,
        dynamics: &HeliocentricDynamics,
        links: &mut [Box<dyn FlightLink>],
        seed: u64,
        index: u64,
        draws: &Draws,
    ) -> Result<LowThrustSample, SampleError> {
        let nom = &self.nominal;
        let (sr, sv) = (self.errors.initial_position_km, self.errors.initial_velocity_kms);
        let xi = draws.initial();
        let mut x = nom.starts[0];
        for i in 0..3 {
            x[i] += sr * xi[i];
            x[3 + i] += sv * xi[3 + i];
        }
        let mut stream = Stream::new(seed ^ 0x6761_7573_736d_6172, index); // "gaussmar"
        let path = NoisePath::draw(&self.noise, nom.departure.0, nom.arrival.0, NOISE_STEP_S, || stream.normal());
        let mut od = Stream::new(seed ^ 0x6c6f_772d_7468_7275, index); // "low-thru"
        let truth = Truth { dynamics, profile: &nom.profile, noise: &path };
        let view = SunCentred(dynamics.ephemeris);
        let mut noise = self.filter.as_ref().map(|(s, _)| TrackingNoise::new(s, seed, index));
        let mut t = nom.departure.0;
        let fly_to = |x: &mut [f64; 7], t: &mut f64, to: f64| -> Result<(), SampleError> {
            *x = truth.flow(*t, x, to, &FLIGHT).map_err(|e| SampleError::LowThrust(e.to_string()))?;
            *t = to;
            Ok(())
        };
        let mut out = LowThrustSample {
            index,
            tcm_dv_mps: Vec::new(),
            status: Vec::new(),
            arc_ends: Vec::new(),
            tracking: TrackingCounts::default(),
            history: Vec::new(),
            propellant_kg: 0.0,
            arrival_error: [0.0; 6],
            final_mass_kg: 0.0,
        };
        // The departure's a priori, the first plan's.
        let departure_cov = self.plans.first().map_or_else(nalgebra::Matrix6::zeros, |p| {
            nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::from_column_slice(&p.prior_var))
        });
        let mut carried: Option<(guidance_core::od::NavState, DeltaV)> = None;
        for (k, plan) in self.plans.iter().enumerate() {
            let link = links.get_mut(k).ok_or_else(|| SampleError::LowThrust(format!("no link for TCM {}", k + 1)))?;
            link.reset()?;
            if let Some(h) = k.checked_sub(1).and_then(|j| self.handovers.get(j)) {
                let (mean, cov) = carried.as_ref().map_or(([0.0; 6], departure_cov), |(est, dv)| h.carry(est, dv));
                let update = a_priori::a_priori_update(plan, &mean, &cov)
                    .ok_or_else(|| SampleError::LowThrust(format!("TCM {}: the a priori update does not fit its plan", k + 1)))?;
                link.update_reference(&update)?;
            }
            let Some(slot) = plan.tcms.first() else { continue };
            let known = |reply: &Reply, t: f64, x: &[f64; 7]| -> ArcEnd {
                let node = plan.node_at(Epoch(t)).and_then(|i| plan.nodes.get(i)).map(|n| n.nominal);
                match (reply.estimate, node) {
                    (Some(est), Some(nom6)) if est.epoch.0 == t => {
                        let x6 = core::array::from_fn(|i| x[i]);
                        let err = estimate_error(&est, &x6, &nom6);
                        let earth = dynamics.ephemeris.state(SolarBody::Earth, Epoch(t)).unwrap_or([0.0; 6]);
                        ArcEnd {
                            rtn: Knowledge::on(&rtn(&nom6), &err, &est.p),
                            los: Knowledge::on(&line_of_sight(&nom6, &earth), &err, &est.p),
                        }
                    }
                    _ => ArcEnd::UNKNOWN,
                }
            };
            let reply = match &self.filter {
                Some((settings, schedule)) => {
                    for sl in schedule.slots.iter().filter(|sl| sl.arc == k) {
                        fly_to(&mut x, &mut t, sl.epoch.0)?;
                        let x6: [f64; 6] = core::array::from_fn(|i| x[i]);
                        let made = match noise.as_mut() {
                            Some(n) => n.measure(settings, &view, sl, &x6)?,
                            None => heapless::Vec::new(),
                        };
                        let mut last = None;
                        for m in made {
                            let reply = link.step(sl.epoch, &Input::Measurement(m.measurement))?;
                            out.tracking.count(reply.status, m.outlier);
                            last = Some(reply);
                        }
                        out.history.push(last.map_or(Knowledge::UNKNOWN, |r| known(&r, sl.epoch.0, &x).rtn));
                    }
                    fly_to(&mut x, &mut t, slot.od_end.0)?;
                    let reply = link.step(slot.od_end, &Input::Tick)?;
                    out.arc_ends.push(known(&reply, t, &x));
                    reply
                }
                None => {
                    fly_to(&mut x, &mut t, slot.od_end.0)?;
                    let x6: [f64; 6] = core::array::from_fn(|i| x[i]);
                    let node = plan.node_at(slot.od_end).and_then(|i| plan.nodes.get(i)).map_or(x6, |n| n.nominal);
                    let earth = dynamics.ephemeris.state(SolarBody::Earth, slot.od_end).unwrap_or([0.0; 6]);
                    let z: [f64; 6] = core::array::from_fn(|_| od.normal());
                    let (fix, end) = surrogate_fix(&self.errors, &line_of_sight(&x6, &earth), slot.od_end, &x6, &node, &z);
                    out.arc_ends.push(end);
                    link.step(slot.od_end, &Input::Fix(fix))?
                }
            };
            out.status.push(reply.status);
            let dv = reply.command.map_or(DeltaV::ZERO, |c| c.dv);
            carried = reply.estimate.filter(|e| e.epoch == slot.od_end).map(|e| (e, dv));
            out.tcm_dv_mps.push(dv.mps());
            fly_to(&mut x, &mut t, slot.epoch.0)?;
            let nominal = nom.impulses_kms.get(k).copied().unwrap_or([0.0; 3]);
            out.propellant_kg += cold_gas_kg(x[6], &dv.0, nom.cold_gas_isp_s);
            let total: [f64; 3] = core::array::from_fn(|i| nominal[i] + dv.0[i]);
            x = burnt(&x, &total, nom.cold_gas_isp_s);
        }
        fly_to(&mut x, &mut t, nom.arrival.0)?;
        out.arrival_error = core::array::from_fn(|i| if i < 3 { x[i] - nom.end[i] } else { 1e3 * (x[i] - nom.end[i]) });
        out.final_mass_kg = x[6];
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::links::in_process;
    use crate::low_thrust::profile::{ControlProfile, DesignNode, OpenLoop};
    use crate::navigation::tracking::Station;
    use crate::physics::dop853::integrate;
    use crate::physics::ephemeris::DAY_S;
    use crate::physics::heliocentric::CircularPlanets;
    use crate::tour::uplink::Law;

    const BODIES: [SolarBody; 1] = [SolarBody::Earth];

    fn planets() -> CircularPlanets {
        CircularPlanets { orbits: vec![(SolarBody::Earth, 1.496e8, 0.3)] }
    }

    /// A 120-day design that thrusts for its first 40 days and coasts,
    /// 2·10⁶ km behind the test Earth: its nodes every 5 days taken from
    /// an open-loop flight, so that it is its own re-flight (flown three
    /// times, each on the masses of the last: the flown throttle follows
    /// `m / m*`, and `m*` linear between nodes is 10⁻¹⁰ off the flight's).
    fn design(dynamics: &HeliocentricDynamics) -> Vec<DesignNode> {
        let t0 = 7.5e8;
        let e = dynamics.ephemeris.state(SolarBody::Earth, Epoch(t0)).unwrap();
        let x0 = [e[0] + 1.2e6, e[1] - 1.6e6, e[2] + 1e5, e[3] - 0.3, e[4] - 0.25, e[5], 22.6];
        let epochs: Vec<f64> = (0..=24).map(|k| t0 + 5.0 * DAY_S * k as f64).collect();
        let controls: Vec<[f64; 4]> =
            epochs.iter().map(|&t| if t < t0 + 40.0 * DAY_S { [0.0, 0.6, 0.8, 1.0] } else { [0.0, 0.6, 0.8, 0.0] }).collect();
        let mut masses = vec![x0[6]; epochs.len()];
        let mut nodes = Vec::new();
        for _ in 0..3 {
            let profile = ControlProfile { epochs: epochs.clone(), controls: controls.clone(), masses: masses.clone() };
            let ol = OpenLoop { dynamics, profile: &profile };
            let mut x = x0;
            nodes.clear();
            for (k, &t) in epochs.iter().enumerate() {
                if k > 0 {
                    x = integrate(&ol, epochs[k - 1], &x, t, &FLIGHT, |_| crate::physics::dop853::Control::Continue).unwrap().1;
                }
                nodes.push(DesignNode::new(t, x, controls[k]));
            }
            masses = nodes.iter().map(|n| n.state[6]).collect();
        }
        nodes
    }

    /// [`design`] flown with TCMs on days 15, 45, 75 and 105.
    fn nominal(dynamics: &HeliocentricDynamics) -> FlownNominal {
        let nodes = design(dynamics);
        let tcms: Vec<Epoch> = [15.0, 45.0, 75.0, 105.0].map(|d| Epoch(nodes[0].epoch_s + d * DAY_S)).to_vec();
        FlownNominal::new(dynamics, &nodes, &tcms, 40.0).unwrap()
    }

    /// The flights of [`nominal`] by the filter on [`tracking`] under the
    /// thesis's process noise, each arc's a priori carried.
    fn filtered(dynamics: &HeliocentricDynamics) -> LowThrustFlights {
        let timeline = Timeline { arc_d: 28.0, cutoff_d: 1.0 };
        let tuning = FilterTuning { gate_nis: 25.0, prior_var: [1e6, 1e6, 1e6, 1e-6, 1e-6, 1e-6] };
        let nav = Some((tracking(), tuning));
        LowThrustFlights::new(dynamics, nominal(dynamics), &timeline, ErrorModel::NONE, ProcessNoise::default(), nav, ArcAPriori::Carried)
            .unwrap()
    }

    fn tracking() -> TrackingSettings {
        TrackingSettings {
            station: Station::new_norcia(),
            range_step_min: 10.0,
            range_rate_step_min: 10.0,
            range_sigma_m: 200.0,
            range_rate_sigma_mmps: 0.3,
            ranges_per_pass: 2,
            pass_every_d: 7.0,
            pass_hours: 4.0,
            ..TrackingSettings::default()
        }
    }

    /// With every error and the process noise zero, the flights fly the
    /// nominal: each TCM's correction below 1 mm/s, the arrival on the
    /// nominal's within 1 km and 1 mm/s, no cold gas beyond 10⁻⁵ kg (the
    /// 5·10⁻⁶ of 1 mm/s at Isp 40 s), by the surrogate and by the filter
    /// on tracking without noise or bias.
    #[test]
    fn with_every_error_zero_the_flights_fly_the_nominal() {
        let eph = planets();
        let dynamics = HeliocentricDynamics { ephemeris: &eph, bodies: &BODIES, srp_km3_s2: 1.7e6 };
        let nominal = nominal(&dynamics);
        // The design is its own flight: the nominal impulses vanish.
        for dv in &nominal.impulses_kms {
            assert!(dv.iter().all(|v| v.abs() < 1e-8), "{dv:?}");
        }
        let timeline = Timeline { arc_d: 28.0, cutoff_d: 1.0 };
        // Noise of 1 m and 1 µm/s (the filter needs a positive variance):
        // errors of that order move a TCM by nanometres per second.
        let exact = TrackingSettings { range_sigma_m: 1.0, range_rate_sigma_mmps: 1e-3, ..tracking() };
        let tuning = FilterTuning { gate_nis: 25.0, prior_var: [1.0, 1.0, 1.0, 1e-6, 1e-6, 1e-6] };
        for nav in [None, Some((exact, tuning))] {
            let filter = nav.is_some();
            let flights =
                LowThrustFlights::new(&dynamics, nominal.clone(), &timeline, ErrorModel::NONE, ProcessNoise::OFF, nav, ArcAPriori::Carried)
                    .unwrap();
            let mut links: Vec<_> = flights.plans.iter().map(|p| in_process(Law::Dg, p).unwrap()).collect();
            let s = flights.fly(&dynamics, &mut links, 1, 0, &Draws::at(&[], &[])).unwrap();
            assert_eq!(s.tcm_dv_mps.len(), 4);
            for dv in &s.tcm_dv_mps {
                assert!(dv.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-3, "filter {filter}: {:?}", s.tcm_dv_mps);
            }
            let (r, v) = (
                s.arrival_error[..3].iter().map(|x| x * x).sum::<f64>().sqrt(),
                s.arrival_error[3..].iter().map(|x| x * x).sum::<f64>().sqrt(),
            );
            assert!(r < 1.0 && v < 1e-3, "filter {filter}: arrival {r} km, {v} m/s off the nominal");
            assert!(s.propellant_kg < 1e-5, "{}", s.propellant_kg);
            if filter {
                assert!(s.tracking.used > 0 && s.tracking.rejected == 0, "{:?}", s.tracking);
            }
        }
    }

    /// The carried a priori against the flow: a deviation at TCM 1's
    /// cut-off and a correction at TCM 1, flown in the dynamics to arc 2's
    /// start, ±, half the difference (central: the second order cancels)
    /// against the handover's `Φ_h (Φ_c δx̂ + [0; Δv])`, to 10⁻⁶ of the
    /// deviation (the third order of 10 km over 10⁸ km, and the flights'
    /// rtol 10⁻¹²); its covariance is `Φ P Φᵀ` of the same product.
    #[test]
    fn the_carried_a_priori_is_the_flow_linearised_through_the_tcm() {
        let eph = planets();
        let dynamics = HeliocentricDynamics { ephemeris: &eph, bodies: &BODIES, srp_km3_s2: 1.7e6 };
        let flights = filtered(&dynamics);
        let nominal = &flights.nominal;
        assert_eq!(flights.handovers.len(), 3);
        let (plan, next) = (&flights.plans[0], &flights.plans[1]);
        let slot = plan.tcms[0];
        let dx = [10.0, -6.0, 4.0, 1e-5, -2e-5, 5e-6];
        let dv = DeltaV([1e-5, 2e-5, -1e-5]);
        let est = guidance_core::od::NavState::with_variances(slot.od_end, dx, [4.0, 4.0, 4.0, 1e-8, 1e-8, 1e-8]);
        let (mean, cov) = flights.handovers[0].carry(&est, &dv);
        let ol = OpenLoop { dynamics: &dynamics, profile: &nominal.profile };
        let fly = |a: f64, x: &[f64; 7], b: f64| integrate(&ol, a, x, b, &FLIGHT, |_| crate::physics::dop853::Control::Continue).unwrap().1;
        let at_cutoff = nominal.state(&dynamics, slot.od_end.0).unwrap();
        let at_start = fly(slot.epoch.0, &nominal.starts[1], next.start.0);
        let flown = |sign: f64| {
            let mut x = at_cutoff;
            for i in 0..6 {
                x[i] += sign * dx[i];
            }
            let mut y = burnt(&fly(slot.od_end.0, &x, slot.epoch.0), &nominal.impulses_kms[0], 40.0);
            for i in 0..3 {
                y[3 + i] += sign * dv.0[i];
            }
            fly(slot.epoch.0, &y, next.start.0)
        };
        let (plus, minus) = (flown(1.0), flown(-1.0));
        for i in 0..6 {
            let central = 0.5 * (plus[i] - minus[i]);
            let scale = if i < 3 { 10.0 } else { 1e-5 };
            assert!((central - mean[i]).abs() < 1e-6 * scale, "{i}: flown {central:e}, carried {:e}", mean[i]);
            // The deviation did grow (the check is not of zero against zero).
            assert!((plus[i] - at_start[i]).abs() > 1e-3 * scale, "{i}");
        }
        assert!((0..6).all(|i| (0..6).all(|j| (cov[(i, j)] - cov[(j, i)]).abs() <= 1e-12 * cov[(i, i)].max(cov[(j, j)]))));
        assert!((0..6).all(|i| cov[(i, i)] > 0.0));
    }

    /// With the a priori carried, no arc after the first is tracked at its
    /// first epoch (where the carried a priori has not yet entered the
    /// chain): with the TCMs moved hour by hour until a later arc starts
    /// with the station seeing the nominal, that arc's first slot is a
    /// range-rate step (10 min) or more after its start.
    #[test]
    fn a_carried_arc_is_not_tracked_before_its_a_priori_enters() {
        let eph = planets();
        let dynamics = HeliocentricDynamics { ephemeris: &eph, bodies: &BODIES, srp_km3_s2: 1.7e6 };
        let nodes = design(&dynamics);
        let timeline = Timeline { arc_d: 28.0, cutoff_d: 1.0 };
        let tuning = FilterTuning { gate_nis: 25.0, prior_var: [1e6, 1e6, 1e6, 1e-6, 1e-6, 1e-6] };
        let every = TrackingSettings { pass_every_d: 0.0, pass_hours: 0.0, ranges_per_pass: 0, ..tracking() };
        let mut checked = 0;
        for hour in 0..24 {
            let tcms: Vec<Epoch> = [15.0, 45.0, 75.0, 105.0].map(|d| Epoch(nodes[0].epoch_s + d * DAY_S + hour as f64 * 3600.0)).to_vec();
            let nominal = FlownNominal::new(&dynamics, &nodes, &tcms, 40.0).unwrap();
            let nav = Some((tracking(), tuning));
            let flights =
                LowThrustFlights::new(&dynamics, nominal, &timeline, ErrorModel::NONE, ProcessNoise::default(), nav, ArcAPriori::Carried)
                    .unwrap();
            let (_, schedule) = flights.filter.as_ref().unwrap();
            for (k, plan) in flights.plans.iter().enumerate().skip(1) {
                let start = Schedule::candidates(&every, &[(plan.start, Epoch(plan.start.0 + 1.0), Body::Earth)]);
                let state = flights.nominal.states(&dynamics, &[plan.start.0]).unwrap();
                let x6: [f64; 6] = core::array::from_fn(|i| state[0][i]);
                if Schedule::along(&every, &SunCentred(&eph), start, &[x6]).unwrap().slots.is_empty() {
                    continue;
                }
                let first = schedule.slots.iter().find(|s| s.arc == k).map(|s| s.epoch.0);
                assert!(
                    first.is_some_and(|t| t >= plan.start.0 + 600.0 - 1e-6),
                    "arc {}: tracked at {first:?}, its start {}",
                    k + 1,
                    plan.start.0
                );
                checked += 1;
            }
        }
        assert!(checked > 0, "no later arc started in view");
    }

    /// The executive's TCM is the ground's, bit for bit: the ground
    /// carries the downlinked estimate at the cut-off over the plan's leg
    /// to the TCM and solves the plan's DG ([`solve_tcm`], the executive's
    /// own function). The arc starts from a carried a priori (a mean of
    /// 300 km and 0.3 m/s) so that the command is not zero; it is not
    /// small either (checked), and the plan's DG nulls the position at the
    /// next TCM to first order (against the plan's own STM).
    #[test]
    fn the_executives_tcm_is_the_grounds_bit_for_bit() {
        use guidance_core::exec::{solve_tcm, Guidance};
        use guidance_core::plan::{MAX_ROWS, MAX_TCMS};
        use guidance_core::reference::Leg;
        use guidance_core::tg::TgProblem;
        let eph = planets();
        let dynamics = HeliocentricDynamics { ephemeris: &eph, bodies: &BODIES, srp_km3_s2: 1.7e6 };
        let flights = filtered(&dynamics);
        for (k, plan) in flights.plans.iter().enumerate().skip(1) {
            let mut link = in_process(Law::Dg, plan).unwrap();
            let mean = [300.0, -200.0, 100.0, 3e-4, -2e-4, 1e-4];
            let cov = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::new(100.0, 100.0, 100.0, 1e-8, 1e-8, 1e-8));
            link.update_reference(&a_priori::a_priori_update(plan, &mean, &cov).unwrap()).unwrap();
            let slot = plan.tcms[0];
            let reply = link.step(slot.od_end, &Input::Tick).unwrap();
            let (est, command) = (reply.estimate.unwrap(), reply.command.unwrap().dv);
            assert_eq!(est.epoch, slot.od_end);
            let tk = plan.node_at(slot.epoch).unwrap();
            let dx_k = Leg::nominal(plan.nodes[tk].stm).carry(&est.dx);
            let ground = solve_tcm(plan, 0, &dx_k, None::<&Guidance<MAX_TCMS, MAX_ROWS>>, &mut TgProblem::new()).unwrap().now();
            assert_eq!(command.0.map(f64::to_bits), ground.0.map(f64::to_bits), "TCM {}", k + 1);
            assert!(command.mps().iter().map(|v| v * v).sum::<f64>().sqrt() > 0.1, "TCM {}: {:?}", k + 1, command.mps());
            let m = slot.dg_stm.matrix();
            let after: [f64; 6] = core::array::from_fn(|i| dx_k[i] + if i >= 3 { command.0[i - 3] } else { 0.0 });
            let at_next = m * nalgebra::Vector6::from_column_slice(&after);
            assert!((0..3).all(|i| at_next[i].abs() < 1e-6), "TCM {}: {at_next:?}", k + 1);
        }
    }

    /// Tsiolkovsky: 1 m/s from 22 kg at Isp 40 s is 22 (1 − e^{−1/392.27}) kg.
    #[test]
    fn a_cold_gas_impulse_burns_tsiolkovskys_propellant() {
        let kg = cold_gas_kg(22.0, &[6e-4, 0.0, 8e-4], 40.0);
        assert!((kg - 22.0 * (1.0 - (-1.0f64 / (40.0 * 9.80665)).exp())).abs() < 1e-15);
        let after = burnt(&[0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 22.0], &[6e-4, 0.0, 8e-4], 40.0);
        assert_eq!(after[3], 1.0006);
        assert!((after[6] - (22.0 - kg)).abs() < 1e-15);
    }
}
