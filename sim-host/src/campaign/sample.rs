//! One Monte Carlo sample: the truth flown in full nonlinear dynamics from
//! a dispersed start, the executive in the loop through a [`FlightLink`],
//! the error models of docs/scenarios/juice-europa.md ("Uncertainties") and
//! docs/METHODS.md §3–4.
//!
//! Draws are made up front in a fixed order (initial state, EU1, then the
//! OD and execution errors of every TCM slot), so that target and
//! differential guidance see the same random numbers for the same sample.

use crate::ground::filter::{Burn, Ground, RecentreError};
use crate::ground::guidance::{GuidanceGround, Planned, TgSolve};
use crate::libration::arrival::ArrivalError;
use crate::libration::flow::FlowError;
use crate::links::{FlightLink, LinkError};
use crate::navigation::knowledge::{rtn, ArcEnd, Axes, Knowledge};
use crate::navigation::tracking::{Made, Schedule, TrackingSettings};
use crate::physics::ephemeris::{Ephemeris, EphemerisError};
use crate::physics::propagate::{PropagationError, Propagator};
use crate::physics::vec3::{cross, unit};
use crate::rng::Stream;
use crate::tour::nominal::Nominal;
use crate::tour::MANEUVERS;
use guidance_core::exec::{Input, NavFix};
use guidance_core::od::NavState;
use guidance_core::plan::{Plan, MAX_TCMS};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

mod flight;

/// 1σ of the error models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorModel {
    /// Initial position, each axis, km.
    pub initial_position_km: f64,
    /// Initial velocity, each axis, km/s.
    pub initial_velocity_kms: f64,
    /// Deterministic maneuvers' (EU1's) magnitude, fraction.
    pub eu1_magnitude: f64,
    /// Their pointing, each of two axes, degrees.
    pub eu1_pointing_deg: f64,
    /// OD position error along the Earth line of sight, km.
    pub od_radial_km: f64,
    /// OD velocity error along the line of sight, km/s.
    pub od_radial_kms: f64,
    /// OD position error along- and cross-track, km.
    pub od_transverse_km: f64,
    /// OD velocity error along- and cross-track, km/s.
    pub od_transverse_kms: f64,
    /// TCM execution magnitude error, fraction (0: off).
    pub tcm_magnitude: f64,
    /// TCM execution pointing error, degrees (0: off).
    pub tcm_pointing_deg: f64,
}

impl ErrorModel {
    /// The paper's table 3: 5 km, 0.01 m/s, EU1 1 % and 0.5°, OD 1 km and
    /// 1 mm/s along the line of sight, 4 km and 4 mm/s across it; TCMs
    /// executed without error.
    pub const REFERENCE: ErrorModel = ErrorModel {
        initial_position_km: 5.0,
        initial_velocity_kms: 1e-5,
        eu1_magnitude: 0.01,
        eu1_pointing_deg: 0.5,
        od_radial_km: 1.0,
        od_radial_kms: 1e-6,
        od_transverse_km: 4.0,
        od_transverse_kms: 4e-6,
        tcm_magnitude: 0.0,
        tcm_pointing_deg: 0.0,
    };

    /// Every error zero.
    pub const NONE: ErrorModel = ErrorModel {
        initial_position_km: 0.0,
        initial_velocity_kms: 0.0,
        eu1_magnitude: 0.0,
        eu1_pointing_deg: 0.0,
        od_radial_km: 0.0,
        od_radial_kms: 0.0,
        od_transverse_km: 0.0,
        od_transverse_kms: 0.0,
        tcm_magnitude: 0.0,
        tcm_pointing_deg: 0.0,
    };
}

/// Capacity of TCM slots drawn per sample (the plan's capacity).
pub(crate) const SLOTS: usize = MAX_TCMS;

/// A sample's standard-normal draws, in their fixed order: the initial
/// state, the first maneuver, the OD errors, the TCMs, then the later
/// maneuvers (after the rest, so that a tour's first maneuver draws as
/// the single-maneuver Europa phase always has).
#[derive(Debug, Clone, PartialEq)]
pub struct Draws {
    initial: [f64; 6],
    maneuvers: [[f64; 3]; MANEUVERS],
    od: [[f64; 6]; SLOTS],
    tcm: [[f64; 3]; SLOTS],
}

impl Draws {
    /// The draws of sample `index` of campaign `seed`.
    pub fn new(seed: u64, index: u64) -> Draws {
        let mut s = Stream::new(seed, index);
        let mut n = || s.normal();
        let initial = core::array::from_fn(|_| n());
        let mut maneuvers = [[0.0; 3]; MANEUVERS];
        maneuvers[0] = core::array::from_fn(|_| n());
        let od = core::array::from_fn(|_| core::array::from_fn(|_| n()));
        let tcm = core::array::from_fn(|_| core::array::from_fn(|_| n()));
        for m in maneuvers.iter_mut().skip(1) {
            *m = core::array::from_fn(|_| n());
        }
        Draws { initial, maneuvers, od, tcm }
    }

    /// Draws with `xi[k]` at `inputs[k]` and zero elsewhere: a quadrature
    /// point flown through the same error models.
    pub fn at(inputs: &[Uncertain], xi: &[f64]) -> Draws {
        let mut d = Draws { initial: [0.0; 6], maneuvers: [[0.0; 3]; MANEUVERS], od: [[0.0; 6]; SLOTS], tcm: [[0.0; 3]; SLOTS] };
        for (input, x) in inputs.iter().zip(xi) {
            if let Some(slot) = d.slot(*input) {
                *slot = *x;
            }
        }
        d
    }

    /// The six initial-state draws.
    pub fn initial(&self) -> [f64; 6] {
        self.initial
    }

    /// The OD draws of TCM slot `k` (zero beyond the slots).
    pub fn od_at(&self, k: usize) -> [f64; 6] {
        self.od.get(k).copied().unwrap_or([0.0; 6])
    }

    /// The execution draws of TCM slot `k` (zero beyond the slots).
    pub fn tcm_at(&self, k: usize) -> [f64; 3] {
        self.tcm.get(k).copied().unwrap_or([0.0; 3])
    }

    /// The values of `inputs`.
    pub fn inputs(&self, inputs: &[Uncertain]) -> Vec<f64> {
        let mut d = self.clone();
        inputs.iter().map(|i| d.slot(*i).map_or(0.0, |x| *x)).collect()
    }

    fn slot(&mut self, input: Uncertain) -> Option<&mut f64> {
        match input {
            Uncertain::Initial(a) => self.initial.get_mut(a as usize),
            Uncertain::Maneuver { index, axis } => self.maneuvers.get_mut(index as usize)?.get_mut(axis as usize),
            Uncertain::Od { slot, axis } => self.od.get_mut(slot as usize)?.get_mut(axis as usize),
            Uncertain::Tcm { slot, axis } => self.tcm.get_mut(slot as usize)?.get_mut(axis as usize),
        }
    }
}

/// One standard-normal input of a sample: a component of its [`Draws`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Uncertain {
    /// Initial state, axis 0–5 (position x, y, z, velocity x, y, z).
    Initial(u8),
    /// Execution of the tour's deterministic maneuver `index` (EU1 is 0):
    /// axis 0 magnitude, 1 and 2 pointing.
    Maneuver {
        /// The maneuver, in the tour's order.
        index: u8,
        /// Axis.
        axis: u8,
    },
    /// The OD error at cut-off `slot`, axis 0–5 (line-of-sight frame).
    Od {
        /// TCM slot.
        slot: u8,
        /// Axis.
        axis: u8,
    },
    /// The execution error of TCM `slot`: 0 magnitude, 1 and 2 pointing.
    Tcm {
        /// TCM slot.
        slot: u8,
        /// Axis.
        axis: u8,
    },
}

impl Uncertain {
    /// Its name in tables: `initial.3`, `maneuver0.1`, `od2.5`, `tcm1.0`.
    pub fn name(self) -> String {
        match self {
            Uncertain::Initial(a) => format!("initial.{a}"),
            Uncertain::Maneuver { index, axis } => format!("maneuver{index}.{axis}"),
            Uncertain::Od { slot, axis } => format!("od{slot}.{axis}"),
            Uncertain::Tcm { slot, axis } => format!("tcm{slot}.{axis}"),
        }
    }
}

/// The inputs the error model `e` makes uncertain (a σ above zero), for
/// `tcms` TCM slots and `maneuvers` deterministic maneuvers, in the draws'
/// fixed order.
pub fn uncertain_inputs(e: &ErrorModel, tcms: usize, maneuvers: usize) -> Vec<Uncertain> {
    let mut v = Vec::new();
    v.extend((0..3).filter(|_| e.initial_position_km > 0.0).map(Uncertain::Initial));
    v.extend((3..6).filter(|_| e.initial_velocity_kms > 0.0).map(Uncertain::Initial));
    let execution = |v: &mut Vec<Uncertain>, index: u8| {
        v.extend((0..1).filter(|_| e.eu1_magnitude > 0.0).map(|axis| Uncertain::Maneuver { index, axis }));
        v.extend((1..3).filter(|_| e.eu1_pointing_deg > 0.0).map(|axis| Uncertain::Maneuver { index, axis }));
    };
    if maneuvers > 0 {
        execution(&mut v, 0);
    }
    for slot in 0..tcms.min(SLOTS) as u8 {
        let (r, rv, t, tv) = (e.od_radial_km > 0.0, e.od_radial_kms > 0.0, e.od_transverse_km > 0.0, e.od_transverse_kms > 0.0);
        // Axes: position radial, along, cross; velocity radial, along, cross.
        for (axis, on) in [r, t, t, rv, tv, tv].into_iter().enumerate() {
            if on {
                v.push(Uncertain::Od { slot, axis: axis as u8 });
            }
        }
    }
    for slot in 0..tcms.min(SLOTS) as u8 {
        v.extend((0..1).filter(|_| e.tcm_magnitude > 0.0).map(|axis| Uncertain::Tcm { slot, axis }));
        v.extend((1..3).filter(|_| e.tcm_pointing_deg > 0.0).map(|axis| Uncertain::Tcm { slot, axis }));
    }
    for index in 1..maneuvers.min(MANEUVERS) as u8 {
        execution(&mut v, index);
    }
    v
}

/// `Δv` executed with magnitude error `m` (fraction) and pointing angles
/// `p1`, `p2` (rad) about two axes orthogonal to it (docs/METHODS.md §4), the
/// nonlinear model: with `ê₁ ⟂ Δv̂` and `ê₂ = Δv̂ × ê₁`, the direction
/// `d₁ = cos p1 Δv̂ + sin p1 ê₂` (a rotation about ê₁), then
/// `d₂ = cos p2 d₁ + sin p2 ê₁` (about `d₁ × ê₁`), magnitude `|Δv|(1 + m)`.
pub fn executed(dv: &[f64; 3], m: f64, p1: f64, p2: f64) -> [f64; 3] {
    let n = (dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]).sqrt();
    if n == 0.0 {
        return [0.0; 3];
    }
    let d = [dv[0] / n, dv[1] / n, dv[2] / n];
    let helper = if d[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let e1 = unit(&cross(&d, &helper));
    let e2 = cross(&d, &e1);
    let d1 = [0, 1, 2].map(|k| p1.cos() * d[k] + p1.sin() * e2[k]);
    let d2 = [0, 1, 2].map(|k| p2.cos() * d1[k] + p2.sin() * e1[k]);
    let mag = n * (1.0 + m);
    [mag * d2[0], mag * d2[1], mag * d2[2]]
}

/// The OD surrogate on the Earth line-of-sight axes `los` (rows: radial
/// along `r − r_Earth`, along-track the velocity's part across it,
/// cross-track; [`line_of_sight`]), per position and velocity block: the
/// error `Aᵀ (σ ⊙ ξ)` of 1σ `sd` and draws `ξ`, and the covariance
/// `Aᵀ diag(var) A`.
fn od_surrogate(los: &Axes, sd: &[f64; 6], var: &[f64; 6], xi: &[f64; 6]) -> ([f64; 6], [[f64; 6]; 6]) {
    let err = core::array::from_fn(|k| (0..3).map(|i| los[i][k % 3] * sd[k / 3 * 3 + i] * xi[k / 3 * 3 + i]).sum());
    let p = core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            let b = i / 3;
            if b == j / 3 {
                (0..3).map(|m| los[m][i % 3] * var[3 * b + m] * los[m][j % 3]).sum()
            } else {
                0.0
            }
        })
    });
    (err, p)
}

/// The ground's fix at `epoch` by the OD surrogate (docs/METHODS.md §3):
/// the truth `x` less the nominal `node`, plus the surrogate's error of
/// `e` on the Earth line-of-sight axes `los` from the draws `xi`; and the
/// knowledge it gives, on the nominal's RTN axes and on `los`.
pub(crate) fn surrogate_fix(e: &ErrorModel, los: &Axes, epoch: Epoch, x: &[f64; 6], node: &[f64; 6], xi: &[f64; 6]) -> (NavFix, ArcEnd) {
    let sd = [e.od_radial_km, e.od_transverse_km, e.od_transverse_km, e.od_radial_kms, e.od_transverse_kms, e.od_transverse_kms];
    let var = sd.map(|s| (s * s).max(1e-18));
    let (err, p) = od_surrogate(los, &sd, &var, xi);
    let fix = NavFix { epoch, dx: core::array::from_fn(|i| x[i] - node[i] + err[i]), var };
    (fix, ArcEnd { rtn: Knowledge::on(&rtn(node), &err, &p), los: Knowledge::on(los, &err, &p) })
}

/// What one sample measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleResult {
    /// Sample index.
    pub index: u64,
    /// Commanded Δv of every TCM, m/s (zero when none was commanded).
    pub tcm_dv_mps: Vec<[f64; 3]>,
    /// Σ‖Δv‖ over the TCMs, m/s.
    pub total_dv_mps: f64,
    /// Located C/A of every flyby: epoch offset from the nominal (s),
    /// altitude and latitude errors from the nominal's (km, degrees).
    pub flybys: Vec<FlybyError>,
    /// Position error at the end of the phase, km.
    pub final_position_error_km: f64,
    /// Velocity error at the end of the phase, m/s.
    pub final_velocity_error_mps: f64,
    /// The executive's status word after each cut-off.
    pub status: Vec<u32>,
    /// Knowledge at each arc end (the surrogate's error and covariance, or
    /// the filter's estimate against the truth).
    pub arc_ends: Vec<ArcEnd>,
    /// With the filter: the knowledge (RTN) after the measurements of each
    /// slot of the tracking schedule, in schedule order; unknown where no
    /// measurement was made (the truth not visible) or no estimate came back.
    pub history: Vec<Knowledge>,
    /// With the filter: what the tracking did.
    pub tracking: TrackingCounts,
    /// How each TCM was linearised.
    pub guidance: Vec<TcmGuidance>,
}

/// How a TCM's guidance was linearised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TcmGuidance {
    /// About the nominal (the plan's rows), as the law is set.
    Nominal,
    /// About the reference of a ground update
    /// ([`crate::ground::guidance`]); the reference's largest miss after
    /// each pass.
    Recentred(Vec<f64>),
    /// Re-centred, but the last pass's reference did not reach these
    /// flybys: their rows kept the nominal linearisation. The misses as
    /// for `Recentred`.
    Partly(Vec<f64>, Vec<String>),
    /// Re-centred, but the solve did not converge all the way: the update
    /// uplinked is the best one it reached (single shooting: the one
    /// flown before the pass that diverged; multiple shooting: the last
    /// continuation stage that converged). The misses, and what happened.
    Stalled(Vec<f64>, String),
    /// Re-centring was asked for but no update could be built: the plan's
    /// rows were flown, for this reason.
    FellBack(String),
}

/// Measurement counts of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TrackingCounts {
    /// Measurements used by the filter.
    pub used: u32,
    /// Measurements the gate rejected.
    pub rejected: u32,
    /// Outliers planted by the simulator.
    pub outliers_planted: u32,
    /// Planted outliers the gate rejected.
    pub outliers_rejected: u32,
}

impl TrackingCounts {
    /// Count one measurement's reply (its status word) and whether it was
    /// a planted outlier.
    pub fn count(&mut self, status: u32, outlier: bool) {
        let rejected = status & guidance_core::exec::status::REJECTED != 0;
        self.used += u32::from(status & guidance_core::exec::status::MEASUREMENT_USED != 0);
        self.rejected += u32::from(rejected);
        self.outliers_planted += u32::from(outlier);
        self.outliers_rejected += u32::from(outlier && rejected);
    }

    /// As the records' [`crate::campaign::store::TRACKING_COLUMNS`].
    pub fn columns(&self) -> [u32; 4] {
        [self.used, self.rejected, self.outliers_planted, self.outliers_rejected]
    }
}

/// The tracking a filter-in-the-loop sample flies with.
pub struct Tracking<'e> {
    /// Its figures.
    pub settings: &'e TrackingSettings,
    /// The schedule the plan's nodes were built on.
    pub schedule: &'e Schedule,
    /// The campaign seed (the tracking stream is `(seed, sample)`'s own).
    pub seed: u64,
    /// Ground re-centring passes per arc (0: the plan's nominal chain;
    /// [`crate::ground::filter`]).
    pub recentre_passes: u32,
}

/// A flyby's errors on the truth trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlybyError {
    /// C/A epoch − nominal, s.
    pub epoch_s: f64,
    /// Altitude − nominal, km.
    pub altitude_km: f64,
    /// Latitude − nominal, degrees.
    pub latitude_deg: f64,
}

/// Why a sample could not be flown.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    /// The truth propagation failed.
    #[error("truth propagation: {0}")]
    Propagation(#[from] PropagationError),
    /// The ephemeris failed.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] EphemerisError),
    /// The flight software refused a step, or its link failed.
    #[error("flight software {0}")]
    Link(#[from] LinkError),
    /// A flyby was not found on the truth trajectory.
    #[error("flyby {0} not found on the truth trajectory")]
    FlybyLost(String),
    /// The ground could not re-centre the filter's reference.
    #[error("re-centring: {0}")]
    Recentre(#[from] RecentreError),
    /// The Earth–Moon kind's truth could not be flown.
    #[error("truth flight: {0}")]
    Flow(#[from] FlowError),
    /// The Earth–Moon kind's arrival on the quasi-halo was not found.
    #[error("arrival: {0}")]
    Arrival(#[from] ArrivalError),
    /// The low-thrust kind's truth could not be flown.
    #[error("truth flight: {0}")]
    LowThrust(String),
}

/// Everything a sample needs that does not change between samples.
pub struct Setup<'e> {
    /// The nominal.
    pub nominal: &'e Nominal,
    /// The plan flown.
    pub plan: &'e Plan,
    /// Truth propagator.
    pub prop: Propagator<'e>,
    /// The ephemeris (Earth for the OD frame, bodies for latitudes).
    pub ephemeris: &'e dyn Ephemeris,
    /// Error models.
    pub errors: ErrorModel,
    /// The nominal state at the end of the phase.
    pub end_state: [f64; 6],
    /// With the filter in the loop: the tracking; `None`: the surrogate.
    pub tracking: Option<Tracking<'e>>,
    /// Re-centred guidance: the ground's passes per TCM; `None`: the
    /// plan's nominal rows.
    pub guidance_passes: Option<u32>,
    /// How the ground solves re-centred TG.
    pub tg_solve: TgSolve,
    /// [`Plan::id`] of `plan`.
    pub plan_id: u32,
}

/// `δx̂ − δx` of `est` against the truth `x` about the nominal `nominal`.
pub(crate) fn estimate_error(est: &NavState, x: &[f64; 6], nominal: &[f64; 6]) -> [f64; 6] {
    core::array::from_fn(|i| est.dx[i] - (x[i] - nominal[i]))
}

impl Setup<'_> {
    /// The ground's guidance update for TCM `k` from the estimate `dx` at
    /// chain node `a` ([`crate::ground::guidance`]), uplinked; when none
    /// can be built or the flight software refuses it, the plan's rows are
    /// flown and the reason kept.
    ///
    /// `planned` carries the impulses the last update planned from this TCM
    /// on into the iteration, and takes this one's (cleared on a fall-back).
    fn guide(
        &self,
        link: &mut dyn FlightLink,
        k: usize,
        estimate: Option<(usize, [f64; 6])>,
        planned: &mut Planned,
    ) -> Result<TcmGuidance, SampleError> {
        let Some(passes) = self.guidance_passes else { return Ok(TcmGuidance::Nominal) };
        let start = core::mem::take(planned);
        let Some((a, dx)) = estimate else { return Ok(TcmGuidance::FellBack("no estimate from the flight software".into())) };
        let ground = GuidanceGround {
            prop: &self.prop,
            plan: self.plan,
            plan_id: self.plan_id,
            flybys: &self.nominal.events,
            maneuvers: &self.nominal.maneuvers,
            end_state: self.end_state,
            tg_solve: self.tg_solve,
        };
        match ground.iterate(k, a, &dx, passes, Some(&start)) {
            Ok(it) => match link.update_guidance(&it.update) {
                Ok(()) => {
                    *planned = Planned::after(&it);
                    Ok(match (it.stalled, it.lost.is_empty()) {
                        (Some(why), _) => TcmGuidance::Stalled(it.misses, why),
                        (None, true) => TcmGuidance::Recentred(it.misses),
                        (None, false) => TcmGuidance::Partly(it.misses, it.lost),
                    })
                }
                Err(LinkError::Refused(why)) => Ok(TcmGuidance::FellBack(format!("refused by the flight software: {why}"))),
                Err(e) => Err(e.into()),
            },
            Err(e) => Ok(TcmGuidance::FellBack(e.to_string())),
        }
    }
}

/// Re-centre the filter's reference for the arc ahead
/// ([`crate::ground::filter`]): from the anchor `(node, estimated state)`
/// to node `to`, then `passes − 1` times: fly the arc's measurements
/// `data` from the anchor's saved state, move the pivot so that the
/// reference passes through the solution, and re-centre on it; last,
/// add the flow's curvature over the gap before the data. The flight
/// software is left at the anchor's state on the last reference, ready
/// to take the arc's data for good.
#[allow(clippy::too_many_arguments)]
pub(crate) fn recentre(
    plan: &Plan,
    link: &mut dyn FlightLink,
    ground: &Ground,
    (from, x_from): (usize, &[f64; 6]),
    to: usize,
    data: &[(Epoch, heapless::Vec<Made, { Schedule::PER_SLOT }>)],
    passes: u32,
    burns: &[Burn],
) -> Result<(), SampleError> {
    let saved = link.save()?;
    let mut reference = ground.fly(from, x_from, to, burns)?;
    // The anchor error the flow's curvature acts on: the anchor's own
    // covariance, or, once an iteration linearises through the gap
    // about the arc's solution, the smoothed one.
    let mut spread = saved.nav.p;
    for _ in 1..passes {
        link.load(&saved)?;
        link.update_reference(&reference.update)?;
        let mut last = None;
        for (epoch, made) in data {
            for m in made {
                last = link.step(*epoch, &Input::Measurement(m.measurement))?.estimate.or(last);
            }
        }
        let Some(est) = last else { break };
        let Some(m) = plan.node_at(est.epoch) else { break };
        let nom = plan.nodes[m].nominal;
        let x_m: [f64; 6] = core::array::from_fn(|i| nom[i] + est.dx[i]);
        let Some(x_pivot) = reference.step(m, &x_m) else { break };
        if reference.pivot() == from {
            spread = reference.smoothed(m, &est.p).unwrap_or(spread);
        }
        reference = reference.refly(ground, &x_pivot, burns)?;
    }
    let first = data.first().and_then(|(epoch, _)| plan.node_at(*epoch)).filter(|&g| g > from);
    if let Some(g) = first {
        let q = ground.curvature(&reference, &spread, g, burns)?;
        reference.add_noise(g, &q)?;
    }
    link.load(&saved)?;
    link.update_reference(&reference.update)?;
    Ok(())
}
