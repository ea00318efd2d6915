//! The nominal tour as stored and uplinked from: the re-propagated
//! trajectory with its flybys, maneuvers and design report (designed by
//! [`super::shooting`]), and the built-in Europa phase.

use crate::physics::body::Body;
use crate::physics::dop853::Tolerances;
use crate::physics::dynamics::ForceSettings;
use crate::physics::propagate::Maneuver;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

pub use super::periapsis::Periapsis;
pub use super::shooting::{design_tolerances, Design, DesignError, Shooting, FIRST_START_ITERATIONS};
pub use super::spec::{approach_specs, DesignLimits, FlybySpec, ManeuverSpec, TargetQuantity, TourSpec};

/// The stored Europa-phase nominal, as built into the binary.
pub const BUILTIN_NOMINAL_JSON: &str = include_str!("../../data/nominal-europa.json");

/// The stored Europa-phase nominal.
pub fn builtin() -> Result<Nominal, serde_json::Error> {
    serde_json::from_str(BUILTIN_NOMINAL_JSON)
}

/// A flyby of the re-propagated nominal, at its located closest approach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlybyReport {
    /// Label, e.g. "6E1".
    pub label: String,
    /// Flyby body.
    pub body: Body,
    /// C/A epoch, TDB seconds past J2000.
    pub epoch: Epoch,
    /// C/A epoch, ISO.
    pub epoch_tdb: String,
    /// C/A altitude above the mean radius, km.
    pub altitude_km: f64,
    /// C/A latitude in the body frame, degrees.
    pub latitude_deg: f64,
    /// C/A longitude from the sub-Jovian meridian, east, degrees in [0, 360).
    pub longitude_deg: f64,
    /// Hyperbolic excess speed, km/s.
    pub vinf_kms: f64,
    /// Osculating Jovicentric period one day after C/A, days.
    pub period_after_days: f64,
    /// Osculating perijove one day after C/A, Jupiter radii.
    pub perijove_after_rj: f64,
    /// Osculating inclination to Jupiter's equator one day after C/A, degrees.
    pub inclination_after_deg: f64,
}

/// The designed nominal trajectory as stored and uplinked from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Nominal {
    /// Version of this file's layout.
    pub format_version: u32,
    /// The ephemeris the design was computed with.
    pub ephemeris: String,
    /// The force model.
    pub forces: ForceSettings,
    /// The integrator settings.
    pub tolerances: Tolerances,
    /// The tour spec designed for.
    pub spec: TourSpec,
    /// Start of the phase, ISO TDB.
    pub start_tdb: String,
    /// Spacecraft state at the start, km and km/s, Jupiter-centred ICRF.
    pub start_state: [f64; 6],
    /// The deterministic maneuvers, in the order of the spec.
    pub maneuvers: Vec<Maneuver>,
    /// Their sizes, m/s.
    pub maneuvers_dv_mps: Vec<f64>,
    /// The flybys, each at the C/A located on its leg.
    pub events: Vec<FlybyReport>,
    /// Target misses of one propagation of the whole phase from the start
    /// state: altitude − target (km) per flyby, then latitude − target
    /// (rad) where targeted.
    pub whole_phase_misses: Vec<f64>,
    /// The shooting's periapses (the design unknowns).
    pub periapses: Vec<Periapsis>,
    /// Shooting iterations.
    pub iterations: usize,
    /// Largest scaled match residual at the end.
    pub residual: f64,
}

impl Nominal {
    /// The design it was built from.
    pub fn design(&self) -> Design {
        Design {
            spec: self.spec.clone(),
            periapses: self.periapses.clone(),
            maneuvers_kms: self.maneuvers.iter().map(|m| m.dv_kms).collect(),
            iterations: self.iterations,
            residual: self.residual,
        }
    }
}

/// Current layout of the nominal file (2: any number of maneuvers, the
/// tour's name, longitudes, default targets and design limits).
pub const NOMINAL_FORMAT: u32 = 2;
