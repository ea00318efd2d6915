//! One sample of the Earth–Moon kind: a designed transfer flown from its
//! dispersed departure through TCM1 and TCM2, each computed on board by
//! the executive from its uplinked plan and either the ground's fix at the
//! arc's cut-off (the OD surrogate on the Earth line of sight) or its own
//! filter on the station's range and range-rate, to its arrival on the
//! quasi-halo, where the HIM is what puts the truth onto it
//! (docs/scenarios/lumio.md, "Navigation").
//!
//! The departure's dispersion is the scenario's folded one: the initial
//! state's 1σ (`σ_r`, `σ_v` per axis) and the SMIM's execution error
//! (magnitude `σ_m`, pointing `σ_p` per axis) in one 6-D covariance,
//!
//! `P₀ = diag(σ_r² I, σ_v² I) + [[0, 0], [0, ‖Δv_S‖² (σ_m² ŝŝᵀ + σ_p² (I − ŝŝᵀ))]]`,
//!
//! `ŝ` the SMIM's direction, the small-angle linearisation of the
//! execution model ([`super::sample::executed`]); a sample's departure is
//! `x_S + L ξ` with `L Lᵀ = P₀` and `ξ` its six initial draws, so that
//! Monte Carlo and a quadrature in those six inputs (PCE-CUT4 with d = 6)
//! see the same distribution.

mod flown;

pub use flown::{FlownTransfer, OpenedDesign};

use super::sample::{estimate_error, executed, recentre, surrogate_fix, Draws, ErrorModel, SampleError, Tracking, TrackingCounts, SLOTS};
use crate::ground::filter::{Burn, Ground};
use crate::libration::arrival::{halo_arrival, ArrivalError, HaloArrival, HaloTrack};
use crate::libration::flow::{flow, flow_with, FlowError};
use crate::libration::quasi_halo::QuasiHalo;
use crate::libration::transfer::Transfer;
use crate::libration::uplink::{dg_plan, timeline, EarthMoonUplinkError, FilterPlan, TcmDays};
use crate::links::FlightLink;
use crate::links::Reply;
use crate::navigation::knowledge::{line_of_sight, rtn, ArcEnd, Knowledge};
use crate::navigation::tracking::{Schedule, TrackingNoise, TrackingSettings};
use crate::physics::body::Body;
use crate::physics::earth_moon::{EarthMoonDynamics, Geocentric};
use crate::physics::ephemeris::EphemerisError;
use crate::physics::propagate::Maneuver;
use guidance_core::exec::Input;
use guidance_core::plan::{Plan, TcmSlot};
use guidance_core::{DeltaV, Epoch};
use serde::{Deserialize, Serialize};

const DEG: f64 = core::f64::consts::PI / 180.0;

/// The folded departure covariance `P₀` of `errors` about the SMIM
/// `dv_smim_kms` (module documentation), km², km²/s².
pub fn departure_covariance(errors: &ErrorModel, dv_smim_kms: &[f64; 3]) -> [[f64; 6]; 6] {
    let (sr, sv) = (errors.initial_position_km, errors.initial_velocity_kms);
    let n2: f64 = dv_smim_kms.iter().map(|v| v * v).sum();
    let mut p = [[0.0; 6]; 6];
    for i in 0..3 {
        p[i][i] = sr * sr;
        p[3 + i][3 + i] = sv * sv;
    }
    if n2 > 0.0 {
        let s = dv_smim_kms.map(|v| v / n2.sqrt());
        let (m2, p2) = (errors.eu1_magnitude.powi(2), (errors.eu1_pointing_deg * DEG).powi(2));
        for i in 0..3 {
            for j in 0..3 {
                let ss = s[i] * s[j];
                let eye = if i == j { 1.0 } else { 0.0 };
                p[3 + i][3 + j] += n2 * (m2 * ss + p2 * (eye - ss));
            }
        }
    }
    p
}

/// The lower Cholesky factor `L` of `p` (`L Lᵀ = p`); `None` if `p` is not
/// positive definite (an error model with a zero 1σ is, with its zero
/// rows: those are left zero).
pub fn cholesky_lower(p: &[[f64; 6]; 6]) -> Option<[[f64; 6]; 6]> {
    let mut l = [[0.0; 6]; 6];
    for j in 0..6 {
        let d = p[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d < 0.0 || !d.is_finite() {
            return None;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..6 {
            let s = p[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            l[i][j] = if l[j][j] > 0.0 { s / l[j][j] } else { 0.0 };
        }
    }
    Some(l)
}

/// Everything a sample of this kind needs that does not change between
/// samples.
pub struct EarthMoonSetup<'e> {
    /// The truth's force model.
    pub dynamics: EarthMoonDynamics<'e>,
    /// The nominal transfer.
    pub transfer: &'e Transfer,
    /// The plan the executive flies.
    pub plan: &'e Plan,
    /// The quasi-halo about the arrival.
    pub track: &'e HaloTrack,
    /// The error models: the initial state and the SMIM (as the
    /// deterministic maneuver's execution), the OD surrogate on the Earth
    /// line of sight, the TCMs' execution.
    pub errors: ErrorModel,
    /// `L` of the folded departure covariance ([`departure_covariance`]).
    pub departure_factor: [[f64; 6]; 6],
    /// With the on-board filter: the tracking (its plan has a node at
    /// every scheduled epoch) and the ground's re-centring passes per arc
    /// ([`crate::ground::filter`]); `None`: the ground's fix by the
    /// surrogate.
    pub tracking: Option<Tracking<'e>>,
    /// [`Plan::id`] of `plan`, which the ground's updates name.
    pub plan_id: u32,
}

/// What one sample of this kind measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EarthMoonSample {
    /// Sample index.
    pub index: u64,
    /// Commanded Δv of TCM1 and TCM2, m/s (zero when none was commanded).
    pub tcm_dv_mps: Vec<[f64; 3]>,
    /// The executive's status word after each cut-off.
    pub status: Vec<u32>,
    /// The knowledge at each arc end: the fix's error and covariance, or
    /// the filter's estimate against the truth.
    pub arc_ends: Vec<ArcEnd>,
    /// With the filter: what the tracking did.
    pub tracking: TrackingCounts,
    /// With the filter: its knowledge after each scheduled slot, on the
    /// nominal's RTN axes.
    pub history: Vec<Knowledge>,
    /// The truth's arrival on the quasi-halo.
    pub arrival: HaloArrival,
    /// The HIM there: the quasi-halo's velocity less the truth's, m/s.
    pub him_mps: [f64; 3],
}

/// A sample as it flies: the truth, what the ground knows, what is
/// recorded.
struct Passage {
    /// The true state at `t`.
    x: [f64; 6],
    t: Epoch,
    /// The ground's anchor for the next arc's reference: (node, the
    /// filter's solution there).
    anchor: (usize, [f64; 6]),
    /// The TCMs commanded so far, with their execution 1σ.
    burns: Vec<Burn>,
    /// The filter's tracking noise stream.
    noise: Option<TrackingNoise>,
    counts: TrackingCounts,
    arc_ends: Vec<ArcEnd>,
    history: Vec<Knowledge>,
    tcm_dv_mps: Vec<[f64; 3]>,
    status: Vec<u32>,
}

impl EarthMoonSetup<'_> {
    /// Fly sample `index` with `draws` through `link` (reset first).
    pub fn fly(&self, link: &mut dyn FlightLink, index: u64, draws: &Draws) -> Result<EarthMoonSample, SampleError> {
        link.reset()?;
        let tr = self.transfer;
        let (xi, l) = (draws.initial(), &self.departure_factor);
        let mut p = Passage {
            x: core::array::from_fn(|i| tr.departure_state[i] + (0..6).map(|j| l[i][j] * xi[j]).sum::<f64>()),
            t: tr.departure,
            anchor: (0, self.plan.nodes.first().map_or(tr.departure_state, |n| n.nominal)),
            burns: Vec::new(),
            noise: self.tracking.as_ref().map(|tr| TrackingNoise::new(tr.settings, tr.seed, index)),
            counts: TrackingCounts::default(),
            arc_ends: Vec::new(),
            history: Vec::new(),
            tcm_dv_mps: Vec::new(),
            status: Vec::new(),
        };
        for (k, slot) in self.plan.tcms.iter().enumerate() {
            let reply = match &self.tracking {
                Some(tracking) => p.filter_arc(self, link, k, slot, tracking)?,
                None => p.surrogate_arc(self, link, k, slot, draws)?,
            };
            p.burn(self, k, slot, &reply, draws)?;
        }
        let arrival = halo_arrival(&self.dynamics, self.track, p.t, &p.x)?;
        let him_mps = [3, 4, 5].map(|i| -1e3 * arrival.relative[i]);
        let Passage { tcm_dv_mps, status, arc_ends, counts, history, .. } = p;
        Ok(EarthMoonSample { index, tcm_dv_mps, status, arc_ends, tracking: counts, history, arrival, him_mps })
    }

    /// The filter's knowledge in `reply` at the cut-off `t` against the
    /// truth `x`, on the nominal's RTN axes and the Earth line of sight.
    fn known(&self, reply: &Reply, t: Epoch, x: &[f64; 6]) -> ArcEnd {
        match (reply.estimate, self.nominal_at(t)) {
            (Some(est), Some(nom)) if est.epoch == t => {
                let err = estimate_error(&est, x, &nom);
                ArcEnd { rtn: Knowledge::on(&rtn(&nom), &err, &est.p), los: Knowledge::on(&line_of_sight(&nom, &[0.0; 6]), &err, &est.p) }
            }
            _ => ArcEnd::UNKNOWN,
        }
    }

    /// The plan's nominal state at `epoch`, if it is a node.
    fn nominal_at(&self, epoch: Epoch) -> Option<[f64; 6]> {
        self.plan.node_at(epoch).and_then(|i| self.plan.nodes.get(i)).map(|nd| nd.nominal)
    }
}

impl Passage {
    /// The truth flown to `to`.
    fn fly_to(&mut self, s: &EarthMoonSetup, to: Epoch) -> Result<(), SampleError> {
        self.x = flow(&s.dynamics, self.t, &self.x, to)?;
        self.t = to;
        Ok(())
    }

    /// TCM `k`'s OD arc with the filter in the loop: the truth measured at
    /// every scheduled epoch of the arc, the ground's re-centring on them,
    /// the measurements to the flight software, then a tick at the
    /// cut-off, where it computes the TCM.
    fn filter_arc(
        &mut self,
        s: &EarthMoonSetup,
        link: &mut dyn FlightLink,
        k: usize,
        slot: &TcmSlot,
        tr: &Tracking,
    ) -> Result<Reply, SampleError> {
        let view = Geocentric(s.dynamics.ephemeris);
        let mut arc_data = Vec::new();
        let mut truths = Vec::new();
        for sl in tr.schedule.slots.iter().filter(|sl| sl.arc == k) {
            self.fly_to(s, sl.epoch)?;
            truths.push(self.x);
            if let Some(noise) = self.noise.as_mut() {
                arc_data.push((sl.epoch, noise.measure(tr.settings, &view, sl, &self.x)?));
            }
        }
        self.fly_to(s, slot.od_end)?;
        if tr.recentre_passes > 0 {
            let to = s.plan.node_at(slot.epoch).unwrap_or(self.anchor.0);
            let ground = Ground { prop: &s.dynamics, plan: s.plan, plan_id: s.plan_id };
            recentre(s.plan, link, &ground, (self.anchor.0, &self.anchor.1), to, &arc_data, tr.recentre_passes, &self.burns)?;
        }
        for ((epoch, made), x) in arc_data.iter().zip(&truths) {
            let mut last = None;
            for m in made {
                let reply = link.step(*epoch, &Input::Measurement(m.measurement))?;
                self.counts.count(reply.status, m.outlier);
                last = Some(reply);
            }
            self.history.push(last.map_or(Knowledge::UNKNOWN, |reply| s.known(&reply, *epoch, x).rtn));
        }
        let t = self.t;
        let reply = link.step(t, &Input::Tick)?;
        if let (Some(est), Some(node)) = (reply.estimate, s.plan.node_at(t)) {
            if est.epoch == t {
                let nom = s.plan.nodes[node].nominal;
                self.anchor = (node, core::array::from_fn(|i| nom[i] + est.dx[i]));
            }
        }
        self.arc_ends.push(s.known(&reply, t, &self.x));
        Ok(reply)
    }

    /// TCM `k`'s OD arc by the surrogate: the truth to the cut-off and the
    /// ground's fix there, its error on the Earth line of sight
    /// (docs/METHODS.md §3).
    fn surrogate_arc(
        &mut self,
        s: &EarthMoonSetup,
        link: &mut dyn FlightLink,
        k: usize,
        slot: &TcmSlot,
        draws: &Draws,
    ) -> Result<Reply, SampleError> {
        self.fly_to(s, slot.od_end)?;
        let (t, x) = (self.t, self.x);
        let node = s.nominal_at(t).unwrap_or(x);
        let (fix, end) = surrogate_fix(&s.errors, &line_of_sight(&x, &[0.0; 6]), t, &x, &node, &draws.od_at(k % SLOTS));
        self.arc_ends.push(end);
        Ok(link.step(t, &Input::Fix(fix))?)
    }

    /// TCM `k` as commanded in `reply`: recorded (the correction), known to
    /// the ground with its execution 1σ, and flown with this sample's
    /// execution errors, on top of the transfer's nominal impulse there.
    fn burn(&mut self, s: &EarthMoonSetup, k: usize, slot: &TcmSlot, reply: &Reply, draws: &Draws) -> Result<(), SampleError> {
        let e = &s.errors;
        self.status.push(reply.status);
        let dv = reply.command.map_or(DeltaV::ZERO, |c| c.dv);
        self.tcm_dv_mps.push(dv.mps());
        self.fly_to(s, slot.epoch)?;
        let nominal = s.transfer.impulse_at(slot.epoch);
        let total: [f64; 3] = core::array::from_fn(|i| nominal[i] + dv.0[i]);
        self.burns.push(Burn {
            maneuver: Maneuver { epoch: slot.epoch, dv_kms: total },
            nominal_kms: nominal,
            magnitude: e.tcm_magnitude,
            pointing_rad: e.tcm_pointing_deg * DEG,
        });
        let z = draws.tcm_at(k % SLOTS);
        let burnt = executed(&total, e.tcm_magnitude * z[0], e.tcm_pointing_deg * DEG * z[1], e.tcm_pointing_deg * DEG * z[2]);
        for (v, b) in self.x[3..].iter_mut().zip(burnt) {
            *v += b;
        }
        Ok(())
    }
}

/// Why the flights of a transfer could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum FlightsError {
    /// The transfer's DG plan.
    #[error("the DG plan: {0}")]
    Plan(#[from] EarthMoonUplinkError),
    /// The nominal could not be flown to the tracking schedule's epochs.
    #[error("the nominal at the tracking epochs: {0}")]
    Flow(#[from] FlowError),
    /// The tracking geometry.
    #[error("the tracking schedule: {0}")]
    Schedule(#[from] EphemerisError),
    /// The quasi-halo about the arrival.
    #[error("the quasi-halo about the arrival: {0}")]
    Arrival(#[from] ArrivalError),
    /// The folded departure covariance is not positive semi-definite (a
    /// negative or non-finite 1σ).
    #[error("the departure covariance of the error model is not positive semi-definite")]
    Covariance,
}

/// The on-board filter a campaign of this kind flies: the tracking, its
/// tuning and the ground's re-centring passes per arc.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterNav {
    /// The station and its measurements.
    pub tracking: TrackingSettings,
    /// Gate on a measurement's `ν²/S`.
    pub gate_nis: f64,
    /// White-acceleration process noise PSD, km²/s³.
    pub process_noise_psd: f64,
    /// Ground re-centring passes per arc (0: the plan's chain).
    pub recentre_passes: u32,
}

/// What the flights of one designed transfer share, built once: the plan
/// (with the filter, a node at every epoch the nominal is tracked), the
/// schedule, the quasi-halo held a day either side of the arrival, the
/// departure's factor.
pub struct EarthMoonFlights {
    /// The nominal transfer.
    pub transfer: Transfer,
    /// Its TCMs' epochs, days after the SMIM.
    pub days: TcmDays,
    /// Its DG plan.
    pub plan: Plan,
    /// With the filter: the navigation and the schedule.
    pub filter: Option<(FilterNav, Schedule)>,
    /// The quasi-halo about the arrival.
    pub track: HaloTrack,
    /// The error models.
    pub errors: ErrorModel,
    /// `L` of the folded departure covariance.
    pub departure_factor: [[f64; 6]; 6],
}

impl EarthMoonFlights {
    /// The flights of `transfer` (designed on `quasi` in `dynamics`) with
    /// its TCMs on `days`, under `errors`, navigated by the ground's fix or
    /// by `filter`.
    pub fn new(
        dynamics: &EarthMoonDynamics,
        quasi: &QuasiHalo,
        transfer: &Transfer,
        days: TcmDays,
        errors: ErrorModel,
        filter: Option<FilterNav>,
    ) -> Result<EarthMoonFlights, FlightsError> {
        let p0 = departure_covariance(&errors, &transfer.dv_smim_kms);
        let departure_factor = cholesky_lower(&p0).ok_or(FlightsError::Covariance)?;
        let (plan, filter) = match filter {
            None => (dg_plan(dynamics, transfer, &days, None)?, None),
            Some(nav) => {
                let arcs: Vec<_> =
                    timeline(transfer.departure, transfer.arrival, &days)?.iter().map(|o| (o.od_start, o.od_end, Body::Earth)).collect();
                let candidates = Schedule::candidates(&nav.tracking, &arcs);
                let mut states = Vec::with_capacity(candidates.len());
                let (mut t, mut x) = (transfer.departure, transfer.departure_state);
                for c in &candidates {
                    x = flow_with(dynamics, t, &x, c.epoch, &transfer.impulses)?;
                    t = c.epoch;
                    states.push(x);
                }
                let schedule = Schedule::along(&nav.tracking, &Geocentric(dynamics.ephemeris), candidates, &states)?;
                let fp = FilterPlan {
                    measurement_epochs: schedule.slots.iter().map(|s| s.epoch).collect(),
                    gate_nis: nav.gate_nis,
                    process_noise_psd: nav.process_noise_psd,
                    prior_var: core::array::from_fn(|i| p0[i][i].max(1e-18)),
                };
                (dg_plan(dynamics, transfer, &days, Some(&fp))?, Some((nav, schedule)))
            }
        };
        let day = crate::physics::ephemeris::DAY_S;
        let track = HaloTrack::new(dynamics, quasi, Epoch(transfer.arrival.0 - day), Epoch(transfer.arrival.0 + day))?;
        Ok(EarthMoonFlights { transfer: transfer.clone(), days, plan, filter, track, errors, departure_factor })
    }

    /// A sample's setup in `dynamics` (the model the transfer was designed
    /// in), the tracking noise drawn from `seed`'s streams.
    pub fn setup<'a>(&'a self, dynamics: EarthMoonDynamics<'a>, seed: u64) -> EarthMoonSetup<'a> {
        EarthMoonSetup {
            dynamics,
            transfer: &self.transfer,
            plan: &self.plan,
            track: &self.track,
            errors: self.errors,
            departure_factor: self.departure_factor,
            tracking: self.filter.as_ref().map(|(nav, schedule)| Tracking {
                settings: &nav.tracking,
                schedule,
                seed,
                recentre_passes: nav.recentre_passes,
            }),
            plan_id: self.plan.id(),
        }
    }
}
