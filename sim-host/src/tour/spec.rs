//! A tour as designed from: its flybys, their targets, its maneuvers and
//! the design's limits.

use crate::physics::body::Body;
use crate::physics::propagate::ApproachSpec;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// A C/A quantity a guidance target row drives to its nominal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetQuantity {
    /// Altitude above the mean radius.
    Altitude,
    /// Latitude on the body's orbit plane.
    Latitude,
}

/// A flyby of the tour and its targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlybySpec {
    /// Label, e.g. "6E1".
    pub label: String,
    /// The flyby body.
    pub body: Body,
    /// Planned C/A epoch: the design's first guess.
    pub epoch_guess: Epoch,
    /// C/A altitude, km: met by construction.
    pub altitude_km: f64,
    /// C/A latitude, degrees: met by construction when given.
    pub latitude_deg: Option<f64>,
    /// C/A longitude from the sub-Jovian meridian, east, degrees: met by
    /// construction when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub longitude_deg: Option<f64>,
    /// The quantities guidance targets at this flyby by default.
    pub targets: Vec<TargetQuantity>,
}

/// A deterministic maneuver of the tour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManeuverSpec {
    /// Label, e.g. "EU1".
    pub label: String,
    /// The leg it sits on: after flyby `leg`, before flyby `leg + 1`.
    pub leg: usize,
    /// Its epoch (fixed).
    pub epoch: Epoch,
    /// A Δv given by the tour, km/s ICRF; `None`: designed by the shooting.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_dv_kms: Option<[f64; 3]>,
}

/// What a designed tour must not exceed, or its design is refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DesignLimits {
    /// Largest shift of a C/A from its planned epoch, days.
    pub max_ca_shift_days: f64,
    /// Largest designed maneuver, m/s.
    pub max_maneuver_mps: f64,
}

impl Default for DesignLimits {
    fn default() -> Self {
        DesignLimits { max_ca_shift_days: 2.0, max_maneuver_mps: 100.0 }
    }
}

/// The tour to design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TourSpec {
    /// Its name, for reports.
    pub name: String,
    /// The spacecraft (the OEM's OBJECT_NAME).
    pub spacecraft: String,
    /// Start of the phase.
    pub start: Epoch,
    /// End of the phase.
    pub end: Epoch,
    /// Flybys in time order.
    pub flybys: Vec<FlybySpec>,
    /// Deterministic maneuvers in time order, at most one per leg.
    pub maneuvers: Vec<ManeuverSpec>,
    /// Limits on the designed solution.
    pub limits: DesignLimits,
}

/// One approach spec per flyby body of `spec`: minima of the distance
/// within `max_distance_km` count as flybys.
pub fn approach_specs(spec: &TourSpec, max_distance_km: f64) -> Vec<ApproachSpec> {
    let mut v: Vec<ApproachSpec> = Vec::new();
    for f in &spec.flybys {
        if !v.iter().any(|s| s.body == f.body) {
            v.push(ApproachSpec { body: f.body, max_distance_km });
        }
    }
    v
}

impl TourSpec {
    /// The reference case: 5G5, 6E1, EU1, 7E2, 8C1 (docs/scenarios/juice-europa.md),
    /// as the shipped tour file gives it ([`crate::tour::file::EUROPA_TOML`]).
    pub fn europa_phase() -> TourSpec {
        crate::tour::file::europa_phase()
    }

    /// The maneuvers on leg `leg` (flyby `leg` to `leg + 1`).
    pub fn maneuver_on(&self, leg: usize) -> Option<usize> {
        self.maneuvers.iter().position(|m| m.leg == leg)
    }
}
