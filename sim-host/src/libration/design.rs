//! The Earth–Moon kind's nominal design, end to end (docs/scenarios/lumio.md):
//! the CR3BP halo at the asked Jacobi constant, the quasi-halo in the
//! ephemeris model, the stable manifold's legs at every arrival of a
//! window, the guesses patched on the LLO grid, and the transfers
//! optimised from those within the patching distance. Read from the
//! `[design]` part of an `kind = "earth-moon"` scenario file
//! (docs/REFERENCE.md, "Earth–Moon scenarios").

use crate::libration::arrival::{halo_arrival, ArrivalError, HaloArrival, HaloTrack};
use crate::libration::flow::flow;
use crate::libration::halo::{halo_with_jacobi, Branch, Halo, HaloError};
use crate::libration::llo::LloShape;
use crate::libration::manifold::{leg, ManifoldLeg};
use crate::libration::quasi_halo::{quasi_halo, QuasiHalo, QuasiHaloError};
use crate::libration::transfer::{optimise, patch, Guess, PatchGrid, Transfer};
use crate::physics::cr3bp::{Collinear, Cr3bp};
use crate::physics::earth_moon::{EarthMoonDynamics, LunarEphemeris, LunarForces, SRP_GAMMA0_KM3_S2};
use crate::physics::ephemeris::DAY_S;
use crate::physics::synodic::{time_unit_s, MU};
use crate::physics::time::parse_epoch;
use guidance_core::Epoch;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The shipped LUMIO scenario.
pub const LUMIO_TOML: &str = include_str!("../../data/lumio.toml");

/// An Earth–Moon scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EarthMoonScenario {
    /// `"earth-moon"`.
    pub kind: crate::input::MissionKind,
    /// A name for the outputs.
    pub name: String,
    /// The force model.
    pub dynamics: DynamicsSpec,
    /// The operative orbit.
    pub halo: HaloSpec,
    /// The manifold's legs.
    pub manifold: ManifoldSpec,
    /// The departure orbit.
    pub llo: LloShape,
    /// The patching.
    pub patching: PatchingSpec,
    /// The optimisation.
    pub transfer: TransferSpec,
}

/// `[dynamics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsSpec {
    /// The SPK kernel with the Moon and the Sun (DE440); a relative path
    /// is taken from the scenario file's directory; `--spk` overrides.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<String>,
    /// Terms on.
    pub forces: LunarForces,
    /// SRP's reflectivity coefficient `c_r`.
    pub c_r: f64,
    /// Area to mass, m²/kg.
    pub area_to_mass_m2_kg: f64,
}

impl DynamicsSpec {
    /// `Γ = γ₀ c_r (A/m)`, km³/s².
    pub fn srp_km3_s2(&self) -> f64 {
        SRP_GAMMA0_KM3_S2 * self.c_r * self.area_to_mass_m2_kg
    }
}

/// `[halo]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HaloSpec {
    /// The CR3BP Jacobi constant.
    pub jacobi: f64,
    /// Which branch of the L2 family.
    pub branch: Branch,
    /// The quasi-halo's first node, ISO TDB.
    pub from: String,
    /// Its last, ISO TDB.
    pub to: String,
    /// Multiple-shooting nodes per revolution.
    pub nodes_per_revolution: usize,
}

/// `[manifold]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifoldSpec {
    /// First arrival on the quasi-halo, ISO TDB.
    pub arrival_from: String,
    /// Last arrival, ISO TDB.
    pub arrival_to: String,
    /// Between arrivals, hours.
    pub arrival_step_h: f64,
    /// The velocity displacement along the stable direction, m/s.
    pub dv_m_s: f64,
    /// The span of the Cauchy–Green tensor, days.
    pub stretch_horizon_d: f64,
    /// How far back each leg is flown, days.
    pub max_time_of_flight_d: f64,
}

/// `[patching]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchingSpec {
    /// The LLO orientations tried.
    #[serde(flatten)]
    pub grid: PatchGrid,
    /// Guesses nearer than this are optimised, km.
    pub within_km: f64,
}

/// `[transfer]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferSpec {
    /// How far the epochs may move from the guess's, days.
    pub epoch_bound_d: f64,
    /// SLSQP's evaluations per transfer.
    pub max_evaluations: usize,
    /// The transfers reported as solutions cost less than this, m/s.
    pub keep_under_m_s: f64,
}

/// Why the design stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A value out of its domain, named by its key.
    #[error("{key} = {value}: {why}")]
    Value {
        /// The key, dotted.
        key: &'static str,
        /// The value.
        value: String,
        /// What it must be.
        why: &'static str,
    },
    /// The halo family does not give the orbit.
    #[error("halo: {0}")]
    Halo(#[from] HaloError),
    /// The quasi-halo did not converge.
    #[error("quasi-halo: {0}")]
    QuasiHalo(#[from] QuasiHaloError),
    /// The halo-arrival event on a re-flown transfer failed.
    #[error("arrival: {0}")]
    Arrival(#[from] ArrivalError),
    /// A transfer could not be flown forward from its departure.
    #[error("the transfer from {departure} flown forward: {error}")]
    Reflown {
        /// Its departure, ISO TDB.
        departure: String,
        /// Why.
        error: crate::libration::flow::FlowError,
    },
}

/// The design's epochs, parsed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// The quasi-halo's span.
    pub halo: (Epoch, Epoch),
    /// The arrivals' span.
    pub arrivals: (Epoch, Epoch),
    /// Every epoch the ephemeris must cover.
    pub ephemeris: (Epoch, Epoch),
}

impl EarthMoonScenario {
    /// Parse `text` (named `path` in messages).
    pub fn parse(text: &str, path: &str) -> Result<EarthMoonScenario, crate::input::InputError> {
        crate::input::parse(text, path)
    }

    /// The shipped LUMIO scenario.
    pub fn lumio() -> Result<EarthMoonScenario, crate::input::InputError> {
        EarthMoonScenario::parse(LUMIO_TOML, "lumio.toml")
    }

    /// Check every value and parse the epochs, before anything is flown.
    pub fn window(&self) -> Result<Window, DesignError> {
        let epoch = |key: &'static str, text: &str| {
            parse_epoch(text).map_err(|_| DesignError::Value { key, value: text.into(), why: "not an ISO TDB epoch (2024-01-01T00:00:00)" })
        };
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(DesignError::Value { key, value: v.to_string(), why: "must be a finite number > 0" })
            }
        };
        let (h0, h1) = (epoch("halo.from", &self.halo.from)?, epoch("halo.to", &self.halo.to)?);
        let (a0, a1) =
            (epoch("manifold.arrival_from", &self.manifold.arrival_from)?, epoch("manifold.arrival_to", &self.manifold.arrival_to)?);
        if h1.0 <= h0.0 {
            return Err(DesignError::Value { key: "halo.to", value: self.halo.to.clone(), why: "must be after halo.from" });
        }
        if a1.0 < a0.0 {
            return Err(DesignError::Value {
                key: "manifold.arrival_to",
                value: self.manifold.arrival_to.clone(),
                why: "must not be before arrival_from",
            });
        }
        positive("halo.jacobi", self.halo.jacobi)?;
        positive("manifold.arrival_step_h", self.manifold.arrival_step_h)?;
        positive("manifold.dv_m_s", self.manifold.dv_m_s)?;
        positive("manifold.stretch_horizon_d", self.manifold.stretch_horizon_d)?;
        positive("manifold.max_time_of_flight_d", self.manifold.max_time_of_flight_d)?;
        positive("llo.a_km", self.llo.a_km)?;
        positive("patching.within_km", self.patching.within_km)?;
        positive("transfer.epoch_bound_d", self.transfer.epoch_bound_d)?;
        positive("transfer.keep_under_m_s", self.transfer.keep_under_m_s)?;
        if !(self.llo.e >= 0.0 && self.llo.e < 1.0) {
            return Err(DesignError::Value { key: "llo.e", value: self.llo.e.to_string(), why: "an ellipse: 0 ≤ e < 1" });
        }
        if self.llo.periselene_km() <= crate::physics::earth_moon::R_MOON_KM {
            return Err(DesignError::Value {
                key: "llo.a_km",
                value: self.llo.a_km.to_string(),
                why: "the periselene a(1 − e) is inside the Moon",
            });
        }
        if self.halo.nodes_per_revolution < 2 {
            return Err(DesignError::Value {
                key: "halo.nodes_per_revolution",
                value: self.halo.nodes_per_revolution.to_string(),
                why: "at least 2",
            });
        }
        for (key, axis) in [
            ("patching.i_deg", self.patching.grid.i_deg),
            ("patching.raan_deg", self.patching.grid.raan_deg),
            ("patching.argp_deg", self.patching.grid.argp_deg),
        ] {
            if !(axis.iter().all(|v| v.is_finite()) && axis[2] > 0.0 && axis[1] >= axis[0]) {
                return Err(DesignError::Value { key, value: format!("{axis:?}"), why: "[from, to, step] with to ≥ from and step > 0" });
            }
        }
        if !(self.dynamics.c_r.is_finite()
            && self.dynamics.c_r >= 0.0
            && self.dynamics.area_to_mass_m2_kg.is_finite()
            && self.dynamics.area_to_mass_m2_kg >= 0.0)
        {
            return Err(DesignError::Value {
                key: "dynamics.c_r",
                value: self.dynamics.c_r.to_string(),
                why: "c_r and area_to_mass_m2_kg finite and ≥ 0",
            });
        }
        let horizon = self.manifold.stretch_horizon_d * DAY_S;
        if a0.0 < h0.0 || a1.0 + horizon > h1.0 {
            return Err(DesignError::Value {
                key: "manifold.arrival_from",
                value: format!("{} … {}", self.manifold.arrival_from, self.manifold.arrival_to),
                why: "the arrivals and stretch_horizon_d after them must lie within halo.from … halo.to",
            });
        }
        let back = (self.manifold.max_time_of_flight_d + self.transfer.epoch_bound_d + 1.0) * DAY_S;
        let first = Epoch(h0.0.min(a0.0 - back));
        Ok(Window { halo: (h0, h1), arrivals: (a0, a1), ephemeris: (first, Epoch(h1.0 + DAY_S)) })
    }
}

/// The design's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// The CR3BP halo.
    pub halo: Halo,
    /// Its period, days.
    pub halo_period_d: f64,
    /// The quasi-halo.
    pub quasi_halo: QuasiHalo,
    /// Legs flown (two branches per arrival), and those that could not be.
    pub legs: usize,
    /// Legs that hit a primary or left the ephemeris.
    pub legs_failed: usize,
    /// Periselenes met by the legs.
    pub periselenes: usize,
    /// Each leg's best guess, nearest first.
    pub guesses: Vec<Guess>,
    /// The transfers optimised from the guesses within the patching
    /// distance, cheapest first.
    pub transfers: Vec<DesignedTransfer>,
    /// Guesses whose first meeting of the LLO failed.
    pub unmet: usize,
}

/// An optimised transfer and its check by re-propagation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignedTransfer {
    /// The solution.
    pub transfer: Transfer,
    /// The state after the SMIM flown forward to the arrival: its
    /// distance from the quasi-halo there, km.
    pub arrival_miss_km: f64,
    /// And its velocity's from the halo's less the HIM, m/s.
    pub arrival_miss_m_s: f64,
    /// The halo-arrival event on that flight, within a day of the arrival.
    pub arrival: HaloArrival,
}

/// Design every transfer of `scenario` over `ephemeris` (opened over
/// [`EarthMoonScenario::window`]'s span). `progress` is told each stage.
pub fn design(scenario: &EarthMoonScenario, ephemeris: &dyn LunarEphemeris, mut progress: impl FnMut(&str)) -> Result<Design, DesignError> {
    let window = scenario.window()?;
    let dynamics = EarthMoonDynamics { ephemeris, forces: scenario.dynamics.forces, srp_km3_s2: scenario.dynamics.srp_km3_s2() };
    let sys = Cr3bp { mu: MU };
    let (halo, _) = halo_with_jacobi(&sys, Collinear::L2, scenario.halo.branch, scenario.halo.jacobi)?;
    progress(&format!(
        "halo: C = {:.10}, period {:.3} d, Az {:.0} km",
        halo.jacobi,
        halo.period * time_unit_s() / DAY_S,
        halo.z_amplitude * 384_400.0
    ));
    let quasi = quasi_halo(&dynamics, &sys, &halo, window.halo.0, window.halo.1, scenario.halo.nodes_per_revolution)?;
    progress(&format!(
        "quasi-halo: {} nodes, {} iterations, continuity {:.1e} km {:.1e} km/s",
        quasi.nodes.len(),
        quasi.iterations,
        quasi.continuity_km,
        quasi.continuity_km_s
    ));
    let m = &scenario.manifold;
    let step = m.arrival_step_h * 3600.0;
    let arrivals = ((window.arrivals.1 .0 - window.arrivals.0 .0) / step + 1e-9).floor() as usize + 1;
    let flown: Vec<Option<ManifoldLeg>> = (0..2 * arrivals)
        .into_par_iter()
        .map(|k| {
            let t_a = Epoch(window.arrivals.0 .0 + (k / 2) as f64 * step);
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            leg(&dynamics, &quasi, t_a, sign, m.dv_m_s * 1e-3, m.stretch_horizon_d * DAY_S, m.max_time_of_flight_d * DAY_S).ok()
        })
        .collect();
    let legs_failed = flown.iter().filter(|l| l.is_none()).count();
    let legs: Vec<ManifoldLeg> = flown.into_iter().flatten().collect();
    let periselenes = legs.iter().map(|l| l.periselenes.len()).sum();
    let mut guesses = patch(&scenario.llo, &scenario.patching.grid, &legs);
    guesses.sort_by(|a, b| a.distance_km.total_cmp(&b.distance_km));
    let close: Vec<Guess> = guesses.iter().filter(|g| g.distance_km <= scenario.patching.within_km).copied().collect();
    progress(&format!(
        "manifold: {} legs ({legs_failed} failed), {periselenes} periselenes, {} guesses within {} km",
        legs.len(),
        close.len(),
        scenario.patching.within_km
    ));
    let t = &scenario.transfer;
    let solved: Vec<Option<DesignedTransfer>> = close
        .par_iter()
        .map(|g| {
            let tr = optimise(&dynamics, &quasi, &scenario.llo, g, t.epoch_bound_d, t.max_evaluations).ok()?;
            check(&dynamics, &quasi, tr).ok()
        })
        .collect();
    let unmet = solved.iter().filter(|s| s.is_none()).count();
    let mut transfers: Vec<DesignedTransfer> = solved.into_iter().flatten().collect();
    transfers.sort_by(|a, b| a.transfer.total_dv_m_s().total_cmp(&b.transfer.total_dv_m_s()));
    progress(&format!("transfers: {} optimised, {unmet} could not meet the LLO", transfers.len()));
    Ok(Design {
        halo_period_d: halo.period * time_unit_s() / DAY_S,
        halo,
        quasi_halo: quasi,
        legs: legs.len(),
        legs_failed,
        periselenes,
        guesses,
        transfers,
        unmet,
    })
}

/// Fly the transfer forward from its departure and measure the arrival.
fn check(dynamics: &EarthMoonDynamics, quasi: &QuasiHalo, transfer: Transfer) -> Result<DesignedTransfer, DesignError> {
    let end = flow(dynamics, transfer.departure, &transfer.departure_state, transfer.arrival)
        .map_err(|error| DesignError::Reflown { departure: crate::physics::time::iso_tdb(transfer.departure), error })?;
    let h = quasi.state_at(dynamics, transfer.arrival)?;
    let dr = (0..3).map(|k| (end[k] - h[k]).powi(2)).sum::<f64>().sqrt();
    let dv = (0..3).map(|k| (end[3 + k] - (h[3 + k] - transfer.dv_him_kms[k])).powi(2)).sum::<f64>().sqrt();
    let nodes = (quasi.nodes.first().map_or(transfer.arrival, |n| n.epoch), quasi.nodes.last().map_or(transfer.arrival, |n| n.epoch));
    let window = (Epoch((transfer.arrival.0 - DAY_S).max(nodes.0 .0)), Epoch((transfer.arrival.0 + DAY_S).min(nodes.1 .0)));
    let track = HaloTrack::new(dynamics, quasi, window.0, window.1)?;
    let arrival = halo_arrival(dynamics, &track, transfer.departure, &transfer.departure_state)?;
    Ok(DesignedTransfer { transfer, arrival_miss_km: dr, arrival_miss_m_s: 1e3 * dv, arrival })
}
