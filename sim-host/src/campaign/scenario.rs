//! A campaign scenario as a TOML file: campaign size and seed, the error
//! models' 1σ, the navigation timeline rules, the guidance targets and
//! the ephemeris.
//! Every key is optional (the built-in Europa phase of
//! docs/scenarios/juice-europa.md fills the gaps), unknown keys are refused, and
//! [`Scenario::validate`] checks every value against the tour before any
//! sample runs.
//!
//! Units in the file are the analyst's: km, m/s, percent, degrees, days;
//! [`Scenario::errors`] converts to the simulator's km and km/s.

use crate::campaign::sample::ErrorModel;
use crate::ground::guidance::TgSolve;
use crate::input::{InputError, MissionKind};
use crate::navigation::tracking::TrackingSettings;
use crate::physics::choice::{EphemerisChoice, Source};
use crate::tour::nominal::{Nominal, TourSpec};
use crate::tour::uplink::{check_targets, BeforeCa, FreeTimes, Law, Target, UplinkSettings};
use guidance_core::plan::NavSource;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The reference campaign, as shipped (also the defaults of every key).
pub const REFERENCE_TOML: &str = include_str!("../../data/europa-reference.toml");

/// A campaign scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// The mission kind: a campaign flies the Jovian tour's (the key is
    /// left out of written files).
    #[serde(skip_serializing_if = "MissionKind::is_jovian_tour")]
    pub kind: MissionKind,
    /// A name for the report.
    pub name: String,
    /// Campaign seed: sample `i` draws from the stream `(seed, i)` alone.
    pub seed: u64,
    /// Samples per law.
    pub samples: u64,
    /// Samples per stored part (`samples/part-NNNNN.parquet`).
    pub part_size: u64,
    /// Laws flown on every sample.
    pub laws: Vec<Law>,
    /// Nominal file (`None`: the built-in Europa phase, or `tour`).
    pub nominal: Option<String>,
    /// Tour file ([`crate::tour::file`]) whose nominal the campaign
    /// designs and flies, instead of `nominal`; a relative path is taken
    /// from the scenario file's directory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tour: Option<String>,
    /// 1σ of the error models.
    pub errors: Sigmas,
    /// Timeline rules.
    pub timeline: Timeline,
    /// Guidance targets, `"<event>.altitude"` / `"<event>.latitude"`
    /// (empty: the tour's defaults).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub targets: Vec<String>,
    /// Bootstrap resamples for the percentile confidence intervals.
    pub bootstrap: usize,
    /// Navigation: `"surrogate"` (the OD error model at each cut-off) or
    /// `"filter"` (the on-board filter fed by simulated tracking).
    pub nav: NavMode,
    /// Tracking, with `nav = "filter"`.
    pub tracking: TrackingSettings,
    /// The on-board filter, with `nav = "filter"`.
    pub filter: FilterSettings,
    /// What each law is linearised about.
    pub guidance: GuidanceSettings,
    /// Where each group of bodies' ephemeris comes from (left out of the
    /// file and of the campaign's identity when all embedded, as before
    /// there was a choice).
    #[serde(skip_serializing_if = "EphemerisChoice::is_embedded")]
    pub ephemeris: EphemerisChoice,
    /// The schedule optimisation (`sim-host optimise`; left out of the
    /// file and of a campaign's identity when at its defaults).
    #[serde(skip_serializing_if = "OptimiseSettings::is_default")]
    pub optimise: OptimiseSettings,
    /// With `kind = "earth-moon"`: the designed transfer the campaign flies
    /// (absent, and left out of written files, for the tour).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub earth_moon: Option<EarthMoonSource>,
    /// With `kind = "low-thrust"`: the designed transfer the campaign flies
    /// and its process noise (absent, and left out of written files, for
    /// the other kinds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub low_thrust: Option<LowThrustSource>,
}

/// `[low_thrust]`: which design a low-thrust campaign flies, its TCMs'
/// cold gas and OD arcs, and the process noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowThrustSource {
    /// The design's scenario file (`kind = "low-thrust"`: the truth's force
    /// model and spacecraft; its `dynamics.kernel` the kernel unless
    /// `ephemeris.planets` names one); relative to this file.
    pub scenario: String,
    /// The `design.json` that `sim-host nominal --design` wrote for it
    /// (its nodes and TCM epochs); relative to this file.
    pub design: String,
    /// The TCMs' cold-gas specific impulse, s.
    #[serde(default = "cold_gas_isp_s")]
    pub cold_gas_isp_s: f64,
    /// Each TCM's OD arc, days of tracking before its cut-off.
    #[serde(default = "arc_days")]
    pub arc_days: f64,
    /// Cut-off: the arc's end, days before its TCM.
    #[serde(default = "cutoff_days")]
    pub cutoff_days: f64,
    /// The Gauss–Markov processes flown in the truth
    /// (`[low_thrust.process_noise]`; default the thesis's).
    #[serde(default)]
    pub process_noise: crate::low_thrust::process_noise::ProcessNoise,
    /// With the filter: where each OD arc after the first starts from.
    #[serde(default)]
    pub a_priori: ArcAPriori,
}

/// `[low_thrust] a_priori`: each OD arc's a priori after the first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArcAPriori {
    /// The last arc's solution carried through its TCM
    /// ([`crate::campaign::low_thrust::Handover`]).
    #[default]
    Carried,
    /// The departure's 1σ about the nominal, each arc alone.
    Departure,
}

fn cold_gas_isp_s() -> f64 {
    40.0
}
fn arc_days() -> f64 {
    28.0
}
fn cutoff_days() -> f64 {
    1.0
}

/// `[earth_moon]`: which designed transfer an Earth–Moon campaign flies,
/// and what its arrival must meet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EarthMoonSource {
    /// The design's scenario file (`kind = "earth-moon"`, its `[dynamics]`
    /// the truth's force model; its `dynamics.kernel` the kernel unless
    /// `ephemeris.planets` names one); relative to this file.
    pub scenario: String,
    /// The `design.json` that `sim-host nominal --design` wrote for it;
    /// relative to this file.
    pub design: String,
    /// The transfer flown, numbered from 1 as the design's table numbers
    /// them (cheapest first).
    pub transfer: usize,
    /// The arrival's allowed distance from the quasi-halo, km: the
    /// summary's `P(distance ≤ within_km)`.
    pub within_km: f64,
    /// TCM1's and TCM2's epochs, days after the SMIM (default the rules'
    /// 2 and 8; TCM1 within 2–8 d, TCM2 at least 5.5 d after it and 3 d
    /// before the HIM), each after its day of tracking and of cut-off.
    #[serde(default)]
    pub tcm_days: crate::libration::uplink::TcmDays,
}

/// The TCM-schedule optimisation of `sim-host optimise` (docs/METHODS.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimiseSettings {
    /// Samples per evaluation of the objective, per law: the same draws
    /// (common random numbers) at every point.
    pub samples: u64,
    /// Evaluations at most.
    pub max_evaluations: usize,
    /// Each maneuver within this of the tour's epoch for it, days ...
    pub maneuver_window_days: f64,
    /// ... at least this after the C/A that opens its leg, and before the
    /// first OD arc after that C/A opens, days.
    pub maneuver_after_ca_days: f64,
    /// The final-dispersion constraint: the final position within this
    /// of its nominal, km ...
    pub final_position_km: f64,
    /// ... with at least this probability (on an Earth–Moon transfer the
    /// bound is `earth_moon.within_km`).
    pub final_probability: f64,
    /// An Earth–Moon transfer's box (Problem 1, docs/METHODS.md §9.8),
    /// where continuity at the LLO is still reached from the designed
    /// transfer (LUMIO's: an hour of departure costs 20 m/s, 2.4 h of
    /// arrival no longer meets the LLO, a degree of inclination 90 m/s):
    /// the departure within this of the designed one, hours ...
    pub departure_window_h: f64,
    /// ... the arrival within this of the designed one, hours ...
    pub arrival_window_h: f64,
    /// ... each LLO angle (i, Ω, ω, ν) within this of the designed one,
    /// degrees ...
    pub angle_window_deg: f64,
    /// ... and each component of the nominal TCM1 and TCM2 impulses
    /// within these of zero, m/s. A low-thrust transfer's box (its
    /// integrated approach, docs/METHODS.md §10.7): the departure within
    /// `departure_window_h` of the designed one, ...
    pub impulse_window_mps: [f64; 2],
    /// ... the time of flight within this of the designed one, days ...
    pub time_of_flight_window_d: f64,
    /// ... and the first TCM within these days after the departure (the
    /// others every `[plan] interval_d` after it).
    pub first_tcm_days: [f64; 2],
}

impl Default for OptimiseSettings {
    fn default() -> Self {
        OptimiseSettings {
            samples: 200,
            max_evaluations: 100,
            maneuver_window_days: 3.0,
            maneuver_after_ca_days: 1.0,
            final_position_km: 10.0,
            final_probability: 0.99,
            departure_window_h: 1.0,
            arrival_window_h: 2.0,
            angle_window_deg: 1.0,
            impulse_window_mps: [10.0, 5.0],
            time_of_flight_window_d: 3.0,
            first_tcm_days: [10.0, 40.0],
        }
    }
}

impl OptimiseSettings {
    /// At the defaults.
    pub fn is_default(&self) -> bool {
        *self == OptimiseSettings::default()
    }

    /// Each value in its domain: (key, value, rule) of the first that is not.
    pub fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        let o = self;
        for (key, v, ok, why) in [
            ("samples", o.samples as f64, o.samples >= 20, "needs ≥ 20 samples for a 95th percentile"),
            ("max_evaluations", o.max_evaluations as f64, o.max_evaluations >= 1, "must be ≥ 1"),
            ("maneuver_window_days", o.maneuver_window_days, o.maneuver_window_days >= 0.0, "must be finite and ≥ 0"),
            ("maneuver_after_ca_days", o.maneuver_after_ca_days, o.maneuver_after_ca_days >= 0.0, "must be finite and ≥ 0"),
            ("final_position_km", o.final_position_km, o.final_position_km > 0.0, "must be finite and > 0"),
            ("final_probability", o.final_probability, o.final_probability > 0.0 && o.final_probability < 1.0, "must lie in (0, 1)"),
            ("departure_window_h", o.departure_window_h, o.departure_window_h >= 0.0, "must be finite and ≥ 0"),
            ("arrival_window_h", o.arrival_window_h, o.arrival_window_h >= 0.0, "must be finite and ≥ 0"),
            ("angle_window_deg", o.angle_window_deg, (0.0..=90.0).contains(&o.angle_window_deg), "must lie in [0, 90]"),
            ("impulse_window_mps", o.impulse_window_mps[0], o.impulse_window_mps[0] >= 0.0, "must be finite and ≥ 0"),
            ("impulse_window_mps", o.impulse_window_mps[1], o.impulse_window_mps[1] >= 0.0, "must be finite and ≥ 0"),
            ("time_of_flight_window_d", o.time_of_flight_window_d, o.time_of_flight_window_d >= 0.0, "must be finite and ≥ 0"),
            ("first_tcm_days", o.first_tcm_days[0], o.first_tcm_days[0] > 0.0, "must be finite and > 0"),
            ("first_tcm_days", o.first_tcm_days[1], o.first_tcm_days[1] >= o.first_tcm_days[0], "must be finite and ≥ the first"),
        ] {
            if !(v.is_finite() && ok) {
                return Err((key, v, why));
            }
        }
        Ok(())
    }
}

/// What a guidance law is linearised about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Linearisation {
    /// The nominal: the plan's rows and DG STMs.
    #[default]
    Nominal,
    /// A reference through the navigation solution at each cut-off, from
    /// the ground's guidance updates ([`crate::ground::guidance`]).
    Recentred,
}

impl Linearisation {
    /// Its name in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Linearisation::Nominal => "nominal",
            Linearisation::Recentred => "recentred",
        }
    }
}

/// Most ground guidance passes per TCM a scenario may ask for.
pub const MAX_GUIDANCE_PASSES: u32 = 8;

/// The linearisation of each law and the ground's passes (docs/METHODS.md §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuidanceSettings {
    /// Target guidance.
    pub tg: Linearisation,
    /// Differential guidance.
    pub dg: Linearisation,
    /// With re-centred guidance: the ground's passes per TCM (fly the
    /// planned sequence, re-linearise, solve), 1 to 8; DG's, and TG's
    /// with `tg_solve = "single"`.
    pub passes: u32,
    /// How the ground solves re-centred TG: the `"single"`-shooting passes
    /// (the default) or `"multiple"` shooting across the flybys.
    pub tg_solve: TgSolve,
    /// TG's target horizon: each TCM targets the first this many events
    /// after it (0: every event ahead), in the plan ([`Plan::horizon`]).
    ///
    /// [`Plan::horizon`]: guidance_core::plan::Plan::horizon
    pub horizon: u8,
    /// Target the state at the end of the phase too (its six rows).
    pub end_state: bool,
    /// TG's free target times, minutes: the half-width of each flyby's
    /// C/A window about its nominal epoch, one number for every flyby
    /// (`free_time_min = 30`) or a table by label (`free_time_min = {
    /// "7E2" = 30, "8C1" = 10 }`); none: every C/A at its nominal epoch.
    #[serde(skip_serializing_if = "FreeTimes::is_none")]
    pub free_time_min: FreeTimes,
}

impl Default for GuidanceSettings {
    /// Both laws re-centred, up to 8 passes (measured: README, "Guidance
    /// about the flown trajectory").
    fn default() -> Self {
        GuidanceSettings {
            tg: Linearisation::Recentred,
            dg: Linearisation::Recentred,
            passes: 8,
            tg_solve: TgSolve::Single,
            horizon: 0,
            end_state: false,
            free_time_min: FreeTimes::PerFlyby(BTreeMap::new()),
        }
    }
}

impl GuidanceSettings {
    /// Both laws about the nominal (the plan's rows).
    pub const NOMINAL: GuidanceSettings = GuidanceSettings {
        tg: Linearisation::Nominal,
        dg: Linearisation::Nominal,
        passes: 8,
        tg_solve: TgSolve::Single,
        horizon: 0,
        end_state: false,
        free_time_min: FreeTimes::PerFlyby(BTreeMap::new()),
    };

    /// The linearisation of `law`.
    pub fn of(&self, law: Law) -> Linearisation {
        match law {
            Law::Tg => self.tg,
            Law::Dg => self.dg,
        }
    }

    /// Passes per TCM for `law`: `None` for the nominal rows.
    pub fn passes_for(&self, law: Law) -> Option<u32> {
        (self.of(law) == Linearisation::Recentred).then_some(self.passes)
    }

    /// Any law re-centred.
    pub fn any_recentred(&self) -> bool {
        self.tg == Linearisation::Recentred || self.dg == Linearisation::Recentred
    }

    /// Set from the command line: `"nominal"` or `"recentred"` for every
    /// law, or per law, `"tg=recentred,dg=nominal"`.
    pub fn set(&mut self, text: &str) -> Result<(), String> {
        let parse = |v: &str| match v.trim() {
            "nominal" => Ok(Linearisation::Nominal),
            "recentred" => Ok(Linearisation::Recentred),
            other => Err(format!("--guidance: {other:?} is neither \"nominal\" nor \"recentred\"")),
        };
        if !text.contains('=') {
            let l = parse(text)?;
            (self.tg, self.dg) = (l, l);
            return Ok(());
        }
        for item in text.split(',') {
            let (law, v) = item.split_once('=').ok_or_else(|| format!("--guidance: {item:?} is not LAW=MODE"))?;
            match law.trim() {
                "tg" => self.tg = parse(v)?,
                "dg" => self.dg = parse(v)?,
                other => return Err(format!("--guidance: unknown law {other:?} (tg, dg)")),
            }
        }
        Ok(())
    }
}

/// Where the navigation fix at each cut-off comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum NavMode {
    /// The true deviation plus the OD surrogate's Gaussian error.
    #[default]
    Surrogate,
    /// The executive's filter, fed with range, range-rate (and camera)
    /// measurements of the truth during each arc.
    Filter,
}

impl NavMode {
    /// Its name in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            NavMode::Surrogate => "surrogate",
            NavMode::Filter => "filter",
        }
    }
}

/// Most re-centring passes per OD arc a scenario may ask for.
pub const MAX_RECENTRE_PASSES: u32 = 8;

/// The on-board filter's tuning (analyst units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterSettings {
    /// Gate on a measurement's normalised innovation squared `ν²/S`.
    pub gate_nis: f64,
    /// White-acceleration process noise PSD, km²/s³.
    pub process_noise_km2_s3: f64,
    /// A priori 1σ added at each arc's first measurement: position, km.
    pub arc_prior_position_km: f64,
    /// The same for velocity, m/s.
    pub arc_prior_velocity_mps: f64,
    /// Ground re-centring of the filter's reference per OD arc
    /// ([`crate::ground::filter`]): 0 flies the plan's nominal chain; `p ≥ 1`
    /// re-centres on the arc's anchor estimate, then `p − 1` times on the
    /// arc's own solution, each time flying the arc's data again.
    pub recentre_passes: u32,
}

impl Default for FilterSettings {
    fn default() -> Self {
        FilterSettings {
            gate_nis: 25.0,
            process_noise_km2_s3: 1e-27,
            arc_prior_position_km: 0.0,
            arc_prior_velocity_mps: 0.0,
            recentre_passes: 3,
        }
    }
}

/// 1σ of every error source (docs/scenarios/juice-europa.md, "Uncertainties").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sigmas {
    /// Initial position, each axis, km.
    pub initial_position_km: f64,
    /// Initial velocity, each axis, m/s.
    pub initial_velocity_mps: f64,
    /// Deterministic maneuvers' (EU1's) magnitude, percent.
    pub eu1_magnitude_pct: f64,
    /// Their pointing, each of two axes, degrees.
    pub eu1_pointing_deg: f64,
    /// OD position along the Earth line of sight, km.
    pub od_radial_km: f64,
    /// OD velocity along the line of sight, m/s.
    pub od_radial_mps: f64,
    /// OD position along- and cross-track, km.
    pub od_transverse_km: f64,
    /// OD velocity along- and cross-track, m/s.
    pub od_transverse_mps: f64,
    /// TCM execution magnitude, percent (0: TCMs exact).
    pub tcm_magnitude_pct: f64,
    /// TCM execution pointing, degrees.
    pub tcm_pointing_deg: f64,
}

/// The timeline rules (the paper's table 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Timeline {
    /// The last TCM (or cut-off) before a C/A, days before it.
    pub before_ca_days: f64,
    /// What sits there: `"tcm"` (the paper's table) or `"od_end"` (its text).
    pub before_ca: BeforeCa,
    /// First OD after a C/A, days after it.
    pub od_after_ca_days: f64,
    /// Cut-off, end of OD arc to TCM, days.
    pub cutoff_days: f64,
    /// Duty cycle between TCMs, days.
    pub cycle_days: f64,
    /// Shortest OD arc, days.
    pub min_arc_days: f64,
    /// Also a TCM as soon as the first arc after a flyby allows.
    pub early_tcm: bool,
    /// TCM epochs, ISO (`"2030-09-11T02:19:12 TDB"`), in time order,
    /// instead of the rules above; each must still meet them (cut-off,
    /// `before_ca_days`, `od_after_ca_days`, `min_arc_days`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tcm_epochs: Vec<String>,
    /// Epochs of the tour's deterministic maneuvers by label, ISO
    /// (`{ EU1 = "2030-09-20T06:00:00 TDB" }`), instead of the tour's: the
    /// nominal is designed again with each moved maneuver, its Δv the one
    /// that keeps the flyby targets ([`Scenario::moved_maneuvers`]).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub maneuver_epochs: BTreeMap<String, String>,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            kind: MissionKind::JovianTour,
            name: "Europa phase, reference".into(),
            seed: 20_300_901,
            samples: 1000,
            part_size: 50,
            laws: vec![Law::Tg, Law::Dg],
            nominal: None,
            tour: None,
            errors: Sigmas::default(),
            timeline: Timeline::default(),
            targets: Vec::new(),
            bootstrap: 2000,
            nav: NavMode::Surrogate,
            tracking: TrackingSettings::default(),
            filter: FilterSettings::default(),
            guidance: GuidanceSettings::default(),
            ephemeris: EphemerisChoice::default(),
            optimise: OptimiseSettings::default(),
            earth_moon: None,
            low_thrust: None,
        }
    }
}

impl Sigmas {
    /// No error anywhere.
    pub const ZERO: Sigmas = Sigmas {
        initial_position_km: 0.0,
        initial_velocity_mps: 0.0,
        eu1_magnitude_pct: 0.0,
        eu1_pointing_deg: 0.0,
        od_radial_km: 0.0,
        od_radial_mps: 0.0,
        od_transverse_km: 0.0,
        od_transverse_mps: 0.0,
        tcm_magnitude_pct: 0.0,
        tcm_pointing_deg: 0.0,
    };
}

impl Default for Sigmas {
    /// The paper's table 3.
    fn default() -> Self {
        let e = ErrorModel::REFERENCE;
        Sigmas {
            initial_position_km: e.initial_position_km,
            initial_velocity_mps: e.initial_velocity_kms * 1e3,
            eu1_magnitude_pct: e.eu1_magnitude * 100.0,
            eu1_pointing_deg: e.eu1_pointing_deg,
            od_radial_km: e.od_radial_km,
            od_radial_mps: e.od_radial_kms * 1e3,
            od_transverse_km: e.od_transverse_km,
            od_transverse_mps: e.od_transverse_kms * 1e3,
            tcm_magnitude_pct: 0.0,
            tcm_pointing_deg: 0.0,
        }
    }
}

impl Default for Timeline {
    fn default() -> Self {
        Timeline {
            before_ca_days: 3.0,
            before_ca: BeforeCa::Tcm,
            od_after_ca_days: 5.0,
            cutoff_days: 2.0,
            cycle_days: 7.0,
            min_arc_days: 0.5,
            early_tcm: true,
            tcm_epochs: Vec::new(),
            maneuver_epochs: BTreeMap::new(),
        }
    }
}

/// A scenario that cannot be run, with the key at fault.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read, or is not a scenario's TOML.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A design scenario of another mission kind (no `[earth_moon]` table
    /// naming a designed transfer to fly).
    #[error("{path}: kind = {kind:?} without an [earth_moon] table is a design scenario: `sim-host nominal --design --scenario {path}` designs it; a campaign of its transfers names the design in [earth_moon] (docs/REFERENCE.md, \"Earth–Moon campaigns\")")]
    Kind {
        /// The file.
        path: String,
        /// Its kind.
        kind: &'static str,
    },
    /// A low-thrust design scenario (no `[low_thrust]` table naming a
    /// design to fly).
    #[error("{path}: kind = {kind:?} without a [low_thrust] table is a design scenario: `sim-host nominal --design --scenario {path}` designs it; a campaign of its design names it in [low_thrust] (docs/REFERENCE.md, \"Low-thrust campaigns\")")]
    NoCampaign {
        /// The file.
        path: String,
        /// Its kind.
        kind: &'static str,
    },
    /// A value out of its domain.
    #[error("{key} = {value}: {why}")]
    Value {
        /// The key, dotted (`errors.od_radial_km`).
        key: String,
        /// The value as given.
        value: String,
        /// What it must be.
        why: &'static str,
    },
    /// A target that the tour cannot have.
    #[error("targets: {0}")]
    Target(String),
    /// Explicit TCM epochs that break a timeline rule, or do not parse.
    #[error("{0}")]
    Timeline(crate::tour::uplink::TimelineError),
    /// A moved maneuver the tour cannot have.
    #[error("timeline.maneuver_epochs.{label} = {value:?}: {why}")]
    Maneuver {
        /// The maneuver's label.
        label: String,
        /// The epoch as given.
        value: String,
        /// What is wrong.
        why: String,
    },
}

impl Scenario {
    /// Parse `text` (named `path` in messages); a file of another mission
    /// kind is refused by its kind.
    pub fn parse(text: &str, path: &str) -> Result<Scenario, ScenarioError> {
        let kind = crate::input::kind_of(text, path)?;
        let flies = match kind {
            MissionKind::JovianTour => true,
            MissionKind::EarthMoon => toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("earth_moon")),
            MissionKind::LowThrust => {
                if !toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("low_thrust")) {
                    return Err(ScenarioError::NoCampaign { path: path.into(), kind: kind.name() });
                }
                true
            }
        };
        if !flies {
            return Err(ScenarioError::Kind { path: path.into(), kind: kind.name() });
        }
        let s: Scenario = crate::input::parse(text, path)?;
        if (s.kind == MissionKind::EarthMoon) != s.earth_moon.is_some() {
            return Err(ScenarioError::Value {
                key: "earth_moon".into(),
                value: s.kind.name().into(),
                why: "an [earth_moon] table belongs to a kind = \"earth-moon\" campaign, and only there",
            });
        }
        if (s.kind == MissionKind::LowThrust) != s.low_thrust.is_some() {
            return Err(ScenarioError::Value {
                key: "low_thrust".into(),
                value: s.kind.name().into(),
                why: "a [low_thrust] table belongs to a kind = \"low-thrust\" campaign, and only there",
            });
        }
        Ok(s)
    }

    /// Read and parse a file; its `tour`, if relative, is taken from the
    /// file's directory, and made absolute when it exists (so that the
    /// campaign is the same whatever directory it is run from).
    /// A file that sets no key is refused: it would run the reference
    /// scenario under another name.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = crate::input::read(path)?;
        if toml::from_str::<toml::Table>(&text).is_ok_and(|t| t.is_empty()) {
            return Err(ScenarioError::Input(InputError::Parse {
                path: path.display().to_string(),
                message: "sets no key: an empty scenario is the reference one (--scenario reference names it)".into(),
            }));
        }
        let mut s = Scenario::parse(&text, &path.display().to_string())?;
        let from_here = |t: &str| {
            let joined = path.parent().unwrap_or(Path::new(".")).join(t);
            std::fs::canonicalize(&joined).unwrap_or(joined).display().to_string()
        };
        s.tour = s.tour.as_deref().map(from_here);
        if let Some(em) = s.earth_moon.as_mut() {
            (em.scenario, em.design) = (from_here(&em.scenario), from_here(&em.design));
        }
        if let Some(lt) = s.low_thrust.as_mut() {
            (lt.scenario, lt.design) = (from_here(&lt.scenario), from_here(&lt.design));
        }
        Ok(s)
    }

    /// The kernel a campaign of a designed transfer flies on: the file
    /// `ephemeris.planets` names, else the design scenario's
    /// `dynamics.kernel` (`kernel`) taken from that scenario's folder
    /// (`design_scenario`); `Err` with the message when neither is set.
    pub fn design_kernel(&self, design_scenario: &str, kernel: Option<&str>) -> Result<String, String> {
        match (&self.ephemeris.planets, kernel) {
            (Source::Spk(p), _) => Ok(p.clone()),
            (Source::Embedded, Some(k)) => Ok(Path::new(design_scenario).parent().unwrap_or(Path::new(".")).join(k).display().to_string()),
            (Source::Embedded, None) => {
                Err(format!("{design_scenario} names no dynamics.kernel: set ephemeris.planets (or --planets) to DE440"))
            }
        }
    }

    /// The shipped reference scenario.
    pub fn reference() -> Scenario {
        // The shipped file is parsed by a test; fall back to the same
        // values in code if it were ever broken.
        Scenario::parse(REFERENCE_TOML, "europa-reference.toml").unwrap_or_default()
    }

    /// Check the values every mission kind's campaign has: the error
    /// models' 1σ, the campaign's size, the laws, the tracking, the filter,
    /// the optimisation's settings and the ground's passes.
    pub fn validate_settings(&self) -> Result<(), ScenarioError> {
        let bad = |key: &str, value: f64, why| Err(ScenarioError::Value { key: key.into(), value: value.to_string(), why });
        let e = &self.errors;
        for (key, v) in [
            ("errors.initial_position_km", e.initial_position_km),
            ("errors.initial_velocity_mps", e.initial_velocity_mps),
            ("errors.eu1_magnitude_pct", e.eu1_magnitude_pct),
            ("errors.eu1_pointing_deg", e.eu1_pointing_deg),
            ("errors.od_radial_km", e.od_radial_km),
            ("errors.od_radial_mps", e.od_radial_mps),
            ("errors.od_transverse_km", e.od_transverse_km),
            ("errors.od_transverse_mps", e.od_transverse_mps),
            ("errors.tcm_magnitude_pct", e.tcm_magnitude_pct),
            ("errors.tcm_pointing_deg", e.tcm_pointing_deg),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, v, "a 1σ must be finite and ≥ 0");
            }
        }
        if self.samples == 0 {
            return bad("samples", 0.0, "must be ≥ 1");
        }
        if self.part_size == 0 {
            return bad("part_size", 0.0, "must be ≥ 1");
        }
        if self.laws.is_empty() {
            return Err(ScenarioError::Target("laws: at least one of \"tg\", \"dg\"".into()));
        }
        if let Some((_, twice)) = self.laws.iter().enumerate().find(|(i, l)| self.laws[..*i].contains(l)) {
            return Err(ScenarioError::Value {
                key: "laws".into(),
                value: twice.name().into(),
                why: "is given twice: each law flies every sample once",
            });
        }
        if self.bootstrap < 100 {
            return bad("bootstrap", self.bootstrap as f64, "needs ≥ 100 resamples");
        }
        if let Err((key, value, why)) = self.tracking.check() {
            return Err(ScenarioError::Value { key: format!("tracking.{key}"), value: value.to_string(), why });
        }
        let f = &self.filter;
        for (key, v, ok, why) in [
            ("filter.gate_nis", f.gate_nis, f.gate_nis > 0.0, "must be finite and > 0"),
            ("filter.process_noise_km2_s3", f.process_noise_km2_s3, f.process_noise_km2_s3 >= 0.0, "must be finite and ≥ 0"),
            ("filter.arc_prior_position_km", f.arc_prior_position_km, f.arc_prior_position_km >= 0.0, "a 1σ must be finite and ≥ 0"),
            ("filter.arc_prior_velocity_mps", f.arc_prior_velocity_mps, f.arc_prior_velocity_mps >= 0.0, "a 1σ must be finite and ≥ 0"),
        ] {
            if !(v.is_finite() && ok) {
                return bad(key, v, why);
            }
        }
        if let Err((key, value, why)) = self.optimise.check() {
            return Err(ScenarioError::Value { key: format!("optimise.{key}"), value: value.to_string(), why });
        }
        self.check_passes()
    }

    /// Check every value, and the timeline and the targets against the
    /// tour `n`.
    pub fn validate(&self, n: &Nominal) -> Result<(), ScenarioError> {
        let bad = |key: &str, value: f64, why| Err(ScenarioError::Value { key: key.into(), value: value.to_string(), why });
        self.validate_settings()?;
        let t = &self.timeline;
        for (key, v) in [
            ("timeline.before_ca_days", t.before_ca_days),
            ("timeline.od_after_ca_days", t.od_after_ca_days),
            ("timeline.cutoff_days", t.cutoff_days),
            ("timeline.cycle_days", t.cycle_days),
            ("timeline.min_arc_days", t.min_arc_days),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, v, "must be finite and > 0");
            }
        }
        if t.cycle_days < t.cutoff_days + t.min_arc_days {
            return bad(
                "timeline.cycle_days",
                t.cycle_days,
                "must be at least cutoff_days + min_arc_days (each OD arc ends after the previous TCM)",
            );
        }
        if t.before_ca == BeforeCa::OdEnd && t.before_ca_days <= t.cutoff_days {
            return bad("timeline.before_ca_days", t.before_ca_days, "with before_ca = \"od_end\" it must exceed cutoff_days");
        }
        self.check_source()?;
        let windows: Vec<(String, f64)> = match &self.guidance.free_time_min {
            FreeTimes::Every(m) => vec![("guidance.free_time_min".into(), *m)],
            FreeTimes::PerFlyby(map) => map.iter().map(|(l, m)| (format!("guidance.free_time_min.{l}"), *m)).collect(),
        };
        for (key, minutes) in windows {
            if !(minutes.is_finite() && minutes >= 0.0) {
                return Err(ScenarioError::Value { key, value: minutes.to_string(), why: "a window must be finite and ≥ 0 minutes" });
            }
        }
        if let FreeTimes::PerFlyby(map) = &self.guidance.free_time_min {
            if let Some(label) = map.keys().find(|l| !n.events.iter().any(|e| &e.label == *l)) {
                return Err(ScenarioError::Value {
                    key: "guidance.free_time_min".into(),
                    value: label.clone(),
                    why: "names no flyby of the tour",
                });
            }
        }
        let targets = self.parsed_targets()?;
        check_targets(n, &targets).map_err(|e| ScenarioError::Target(e.to_string()))?;
        crate::tour::uplink::check_timeline(n, &self.uplink()?).map(|_| ()).map_err(ScenarioError::Timeline)
    }

    /// A nominal or a tour, not both.
    pub fn check_source(&self) -> Result<(), ScenarioError> {
        match (&self.nominal, &self.tour) {
            (Some(_), Some(t)) => {
                Err(ScenarioError::Value { key: "tour".into(), value: t.clone(), why: "give a nominal or a tour, not both" })
            }
            _ => Ok(()),
        }
    }

    /// The ground's pass counts: `filter.recentre_passes` within
    /// 0 ..= [`MAX_RECENTRE_PASSES`] per arc, `guidance.passes` within
    /// 1 ..= [`MAX_GUIDANCE_PASSES`] per TCM.
    pub fn check_passes(&self) -> Result<(), ScenarioError> {
        for (key, n, range, why) in [
            ("filter.recentre_passes", self.filter.recentre_passes, 0..=MAX_RECENTRE_PASSES, "at most 8 passes per arc"),
            ("guidance.passes", self.guidance.passes, 1..=MAX_GUIDANCE_PASSES, "from 1 to 8 passes per TCM"),
        ] {
            if !range.contains(&n) {
                return Err(ScenarioError::Value { key: key.into(), value: n.to_string(), why });
            }
        }
        Ok(())
    }

    /// The explicit TCM epochs, if any.
    fn tcm_epochs(&self) -> Result<Option<Vec<Epoch>>, ScenarioError> {
        let e = &self.timeline.tcm_epochs;
        if e.is_empty() {
            return Ok(None);
        }
        let parse = |(k, text): (usize, &String)| {
            crate::physics::time::parse_epoch(text).map_err(|err| {
                ScenarioError::Timeline(crate::tour::uplink::TimelineError { tcm: k + 1, epoch: text.clone(), why: err.to_string() })
            })
        };
        e.iter().enumerate().map(parse).collect::<Result<Vec<_>, _>>().map(Some)
    }

    /// The tour `spec` with the maneuvers of `timeline.maneuver_epochs`
    /// moved. Each must name a maneuver of the tour, parse, and stay on
    /// its leg: strictly between the planned C/As of the flybys around it.
    pub fn moved_maneuvers(&self, spec: &TourSpec) -> Result<TourSpec, ScenarioError> {
        let mut out = spec.clone();
        for (label, text) in &self.timeline.maneuver_epochs {
            let bad = |why: String| ScenarioError::Maneuver { label: label.clone(), value: text.clone(), why };
            let known = || spec.maneuvers.iter().map(|m| m.label.as_str()).collect::<Vec<_>>().join(", ");
            let Some(m) = out.maneuvers.iter_mut().find(|m| &m.label == label) else {
                return Err(bad(format!("the tour has no maneuver {label:?} (maneuvers: {})", known())));
            };
            let epoch = crate::physics::time::parse_epoch(text).map_err(|e| bad(e.to_string()))?;
            let (before, after) = (spec.flybys.get(m.leg), spec.flybys.get(m.leg + 1));
            let lo = before.map_or(spec.start, |f| f.epoch_guess);
            let hi = after.map_or(spec.end, |f| f.epoch_guess);
            if !(epoch.0 > lo.0 && epoch.0 < hi.0) {
                let name = |f: Option<&crate::tour::nominal::FlybySpec>, edge: &str| f.map_or(edge.to_string(), |f| f.label.clone());
                return Err(bad(format!(
                    "off its leg: it must lie between the C/As of {} ({}) and {} ({})",
                    name(before, "the phase start"),
                    crate::physics::time::iso_tdb(lo),
                    name(after, "the phase end"),
                    crate::physics::time::iso_tdb(hi)
                )));
            }
            m.epoch = epoch;
        }
        Ok(out)
    }

    fn parsed_targets(&self) -> Result<Vec<Target>, ScenarioError> {
        self.targets.iter().map(|s| s.parse::<Target>().map_err(ScenarioError::Target)).collect()
    }

    /// The error models in simulator units.
    pub fn errors(&self) -> ErrorModel {
        let e = &self.errors;
        ErrorModel {
            initial_position_km: e.initial_position_km,
            initial_velocity_kms: e.initial_velocity_mps * 1e-3,
            eu1_magnitude: e.eu1_magnitude_pct * 1e-2,
            eu1_pointing_deg: e.eu1_pointing_deg,
            od_radial_km: e.od_radial_km,
            od_radial_kms: e.od_radial_mps * 1e-3,
            od_transverse_km: e.od_transverse_km,
            od_transverse_kms: e.od_transverse_mps * 1e-3,
            tcm_magnitude: e.tcm_magnitude_pct * 1e-2,
            tcm_pointing_deg: e.tcm_pointing_deg,
        }
    }

    /// The uplink settings (timeline and targets) for the plans.
    pub fn uplink(&self) -> Result<UplinkSettings, ScenarioError> {
        let t = &self.timeline;
        Ok(UplinkSettings {
            tcm_before_ca_days: t.before_ca_days,
            before_ca: t.before_ca,
            early_tcm: t.early_tcm,
            od_after_ca_days: t.od_after_ca_days,
            cutoff_days: t.cutoff_days,
            cycle_days: t.cycle_days,
            min_arc_days: t.min_arc_days,
            targets: Some(self.parsed_targets()?).filter(|t| !t.is_empty()),
            tcm_epochs: self.tcm_epochs()?,
            tg_horizon: self.guidance.horizon,
            free_time_s: self.guidance.free_time_min.scaled(60.0),
            target_end_state: self.guidance.end_state,
            ..self.navigation()
        })
    }

    /// The plan's navigation settings: ground fixes, or the filter with
    /// the start's prior from the initial dispersion (floored at 1 m and
    /// 1 µm/s so that it stays positive) and the arc a priori.
    fn navigation(&self) -> UplinkSettings {
        let d = UplinkSettings::default();
        if self.nav == NavMode::Surrogate {
            return d;
        }
        let (e, f) = (&self.errors, &self.filter);
        let (p, v) = (e.initial_position_km.max(1e-3), (e.initial_velocity_mps * 1e-3).max(1e-9));
        let (ap, av) = (f.arc_prior_position_km, f.arc_prior_velocity_mps * 1e-3);
        UplinkSettings {
            nav: NavSource::OnboardFilter,
            gate_nis: f.gate_nis,
            process_noise_psd: f.process_noise_km2_s3,
            prior_var: [p * p, p * p, p * p, v * v, v * v, v * v],
            arc_prior_var: [ap * ap, ap * ap, ap * ap, av * av, av * av, av * av],
            ..d
        }
    }
}
