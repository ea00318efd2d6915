//! The transfer a campaign of the low-thrust kind flies: the design its
//! scenario's `[low_thrust]` table names (`design.json` of `sim-host
//! nominal --design`, with its TCM epochs), flown as the nominal is
//! ([`FlownNominal`]) in the design scenario's force model on the kernel
//! over the transfer, and what the campaign's manifest and records say of
//! it (docs/REFERENCE.md, "Low-thrust campaigns").
//!
//! The kind's rules, checked before the kernel is opened: DG is the only
//! law, about the plans' nominal rows, one plan per TCM; the TCMs are
//! executed exactly (the kind's errors are the initial state's, the
//! tracking's and the process noise); the filter runs each arc on its
//! plan's nominal chain (the first from the initial 1σ, each later one
//! from `[low_thrust] a_priori`), without the ground's re-centring; the
//! tour's timeline, targets, nominal and tour keys are refused if set.

use super::{LowThrustFlights, LowThrustSample};
use crate::campaign::error::CampaignError;
use crate::campaign::manifest::{HistoryEpoch, PropellantRow, TimelineRow};
use crate::campaign::sample::{Draws, SampleError};
use crate::campaign::scenario::{Linearisation, NavMode, Scenario, Timeline as TourTimeline};
use crate::campaign::store::{history_row, knowledge_row, GuidanceColumns, PropellantColumns, Record};
use crate::links::FlightLink;
use crate::low_thrust::process_noise::velocity_variance;
use crate::low_thrust::scenario::LowThrustScenario;
use crate::low_thrust::uplink::{cold_gas_kg, DesignFile, FilterTuning, FlownNominal, Timeline};
use crate::physics::ephemeris::DAY_S;
use crate::physics::heliocentric::{open_solar_kernel, HeliocentricDynamics, SolarBody, SolarEphemeris};
use crate::physics::time::{iso_tdb, parse_epoch};
use crate::tour::uplink::Law;
use guidance_core::Epoch;
use std::path::Path;

/// A designed low-thrust transfer ready to fly, with its kernel.
pub struct FlownLowThrust {
    kernel: Box<dyn SolarEphemeris>,
    bodies: Vec<SolarBody>,
    srp_km3_s2: f64,
    seed: u64,
    /// What every flight shares (the nominal as flown, a plan per TCM, the
    /// schedule).
    pub flights: LowThrustFlights,
    /// The manifest's row of the transfer.
    pub row: PropellantRow,
    /// What the campaign's identity takes from the transfer: the design
    /// scenario's spacecraft and dynamics, the design's nodes and TCMs.
    pub identity: Vec<u8>,
}

/// `Err` naming `[low_thrust].key`.
fn bad(key: &'static str, message: impl Into<String>) -> CampaignError {
    CampaignError::LowThrust { key, message: message.into() }
}

/// The kind's rules on the campaign scenario `s` (module documentation).
fn check(s: &Scenario) -> Result<(), CampaignError> {
    s.validate_settings()?;
    let Some(lt) = &s.low_thrust else { return Err(bad("scenario", "a campaign of the low-thrust kind needs a [low_thrust] table")) };
    if s.laws != [Law::Dg] {
        return Err(bad("scenario", "the low-thrust kind flies DG alone (laws = [\"dg\"]): DG on the nominal STM at each TCM"));
    }
    if s.guidance.dg != Linearisation::Nominal {
        return Err(bad("scenario", "the low-thrust kind flies DG about the plans' nominal rows: set guidance.dg = \"nominal\""));
    }
    let e = &s.errors;
    let unused = [
        ("nominal", s.nominal.is_some()),
        ("tour", s.tour.is_some()),
        ("targets", !s.targets.is_empty()),
        ("timeline", s.timeline != TourTimeline::default()),
        ("filter.arc_prior_position_km", s.filter.arc_prior_position_km != 0.0 || s.filter.arc_prior_velocity_mps != 0.0),
        ("filter.recentre_passes", s.nav == NavMode::Filter && s.filter.recentre_passes != 0),
        ("errors.eu1_magnitude_pct", e.eu1_magnitude_pct != 0.0 || e.eu1_pointing_deg != 0.0),
        ("errors.tcm_magnitude_pct", e.tcm_magnitude_pct != 0.0 || e.tcm_pointing_deg != 0.0),
    ];
    if let Some((key, _)) = unused.iter().find(|(_, set)| *set) {
        return Err(bad(
            "scenario",
            format!("{key} is not the low-thrust kind's: its TCMs are executed exactly, its filter runs each arc on its plan's nominal chain, its timeline is [low_thrust]'s (docs/REFERENCE.md); set it to 0 or leave it out"),
        ));
    }
    lt.process_noise.check().map_err(|(key, v, why)| bad("process_noise", format!("{key} = {v}: {why}")))?;
    for (key, v) in [("cold_gas_isp_s", lt.cold_gas_isp_s), ("arc_days", lt.arc_days)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(key, format!("{v}: must be finite and > 0")));
        }
    }
    if !(lt.cutoff_days.is_finite() && lt.cutoff_days >= 0.0) {
        return Err(bad("cutoff_days", format!("{}: must be finite and ≥ 0", lt.cutoff_days)));
    }
    Ok(())
}

impl FlownLowThrust {
    /// Check `s` by the kind's rules, read its design scenario and design,
    /// open the kernel over the transfer (ten days either side) and
    /// prepare the flights: the nominal as flown, a plan per TCM.
    pub fn open(s: &Scenario) -> Result<FlownLowThrust, CampaignError> {
        check(s)?;
        let Some(lt) = &s.low_thrust else { return Err(bad("scenario", "no [low_thrust] table")) };
        let design_scenario = Self::design_scenario(s)?;
        let json = std::fs::read_to_string(&lt.design).map_err(|e| bad("design", format!("{}: {e}", lt.design)))?;
        let design: DesignFile = serde_json::from_str(&json)
            .map_err(|e| bad("design", format!("{}: not a design of `sim-host nominal --design`: {e}", lt.design)))?;
        Self::of(s, &design_scenario, &design, &lt.design)
    }

    /// The design scenario `[low_thrust] scenario` names.
    pub fn design_scenario(s: &Scenario) -> Result<LowThrustScenario, CampaignError> {
        let Some(lt) = &s.low_thrust else { return Err(bad("scenario", "a campaign of the low-thrust kind needs a [low_thrust] table")) };
        let text = crate::input::read(Path::new(&lt.scenario)).map_err(|e| bad("scenario", e.to_string()))?;
        LowThrustScenario::parse(&text, &lt.scenario).map_err(|e| bad("scenario", e.to_string()))
    }

    /// As [`FlownLowThrust::open`], on `design` of `design_scenario` (what
    /// `label` names in errors) in place of the files `s` names.
    pub fn of(
        s: &Scenario,
        design_scenario: &LowThrustScenario,
        design: &DesignFile,
        label: &str,
    ) -> Result<FlownLowThrust, CampaignError> {
        check(s)?;
        let Some(lt) = &s.low_thrust else { return Err(bad("scenario", "no [low_thrust] table")) };
        let (Some(first), Some(last)) = (design.nodes.first(), design.nodes.last()) else {
            return Err(bad("design", format!("{label}: no nodes")));
        };
        let (t0, tf) = (first.epoch_s, last.epoch_s);
        let tcms = design
            .tcms
            .iter()
            .map(|t| parse_epoch(t).map_err(|e| bad("design", format!("{label}: TCM epoch {t:?}: {e}"))))
            .collect::<Result<Vec<Epoch>, _>>()?;
        if tcms.is_empty() {
            return Err(bad("design", format!("{label}: no TCM epochs (its scenario's [plan] gives none)")));
        }
        let d = &design_scenario.dynamics;
        let kernel = s.design_kernel(&lt.scenario, d.kernel.as_deref()).map_err(|m| bad("scenario", m))?;
        // The tracking needs the Earth whether or not it pulls.
        let bodies = d.bodies.clone();
        let mut loaded = bodies.clone();
        if !loaded.contains(&SolarBody::Earth) {
            loaded.push(SolarBody::Earth);
        }
        let kernel = open_solar_kernel(&kernel, Epoch(t0 - 10.0 * DAY_S), Epoch(tf + 10.0 * DAY_S), &loaded)
            .map_err(|e| CampaignError::Ephemeris(Box::new(e)))?;
        let srp_km3_s2 = if d.srp { design_scenario.spacecraft().srp_km3_s2() } else { 0.0 };
        let dynamics = HeliocentricDynamics { ephemeris: kernel.as_ref(), bodies: &bodies, srp_km3_s2 };
        let nominal = FlownNominal::new(&dynamics, &design.nodes, &tcms, lt.cold_gas_isp_s).map_err(|e| bad("design", e.to_string()))?;
        let errors = s.errors();
        let filter = (s.nav == NavMode::Filter).then(|| {
            let (r2, v2) = (errors.initial_position_km.powi(2), errors.initial_velocity_kms.powi(2));
            (s.tracking.clone(), FilterTuning { gate_nis: s.filter.gate_nis, prior_var: [r2, r2, r2, v2, v2, v2] })
        });
        let timeline = Timeline { arc_d: lt.arc_days, cutoff_d: lt.cutoff_days };
        let flights =
            LowThrustFlights::new(&dynamics, nominal, &timeline, errors, lt.process_noise, filter, lt.a_priori).map_err(|e| match e {
                super::LowThrustFlightsError::Uplink(e) => bad("arc_days", e.to_string()),
                e => bad("design", e.to_string()),
            })?;
        let impulses_kg: f64 = flights.nominal.impulses_kg.iter().sum();
        let noise_kms = velocity_variance(&lt.process_noise, srp_km3_s2, &design.nodes).sqrt();
        let row = PropellantRow {
            departure_tdb: iso_tdb(Epoch(t0)),
            arrival_tdb: iso_tdb(Epoch(tf)),
            time_of_flight_d: (tf - t0) / DAY_S,
            design_kg: design.propellant_kg,
            impulses_kg,
            deterministic_kg: design.propellant_kg + impulses_kg,
            cold_gas_isp_s: lt.cold_gas_isp_s,
            noise_velocity_rms_mps: 1e3 * noise_kms,
            noise_floor_kg: cold_gas_kg(first.state[6], &[noise_kms, 0.0, 0.0], lt.cold_gas_isp_s),
        };
        let mut identity = serde_json::to_vec(&(&design_scenario.spacecraft, d)).unwrap_or_default();
        identity.extend(serde_json::to_vec(&(&design.tcms, &design.nodes)).unwrap_or_default());
        Ok(FlownLowThrust { kernel, bodies, srp_km3_s2, seed: s.seed, flights, row, identity })
    }

    /// The truth's force model.
    pub fn dynamics(&self) -> HeliocentricDynamics<'_> {
        HeliocentricDynamics { ephemeris: self.kernel.as_ref(), bodies: &self.bodies, srp_km3_s2: self.srp_km3_s2 }
    }

    /// What the kernel is, as the outputs state it.
    pub fn ephemeris(&self) -> String {
        self.kernel.describe()
    }

    /// Fly sample `index` with `draws`, TCM `k` through `links[k]`.
    pub fn fly(&self, links: &mut [Box<dyn FlightLink>], index: u64, draws: &Draws) -> Result<LowThrustSample, SampleError> {
        self.flights.fly(&self.dynamics(), links, self.seed, index, draws)
    }

    /// The manifest's timeline: each TCM's arc, before the next TCM (the
    /// last before the rendezvous).
    pub fn timeline(&self) -> Vec<TimelineRow> {
        let n = self.flights.plans.len();
        self.flights
            .plans
            .iter()
            .enumerate()
            .filter_map(|(k, p)| p.tcms.first().map(|slot| (k, slot)))
            .map(|(k, slot)| TimelineRow {
                od_start_tdb: iso_tdb(slot.od_start),
                od_end_tdb: iso_tdb(slot.od_end),
                tcm_tdb: iso_tdb(slot.epoch),
                before: if k + 1 < n { format!("TCM{}", k + 2) } else { "rendezvous".into() },
            })
            .collect()
    }

    /// With the filter: the epochs of the knowledge history, the tracking
    /// schedule's slots, days from the departure.
    pub fn history(&self) -> Vec<HistoryEpoch> {
        let t0 = self.flights.nominal.departure.0;
        self.flights.filter.as_ref().map_or_else(Vec::new, |(_, schedule)| {
            schedule.slots.iter().map(|x| HistoryEpoch { epoch_tdb: iso_tdb(x.epoch), day: (x.epoch.0 - t0) / DAY_S, arc: x.arc }).collect()
        })
    }

    /// The nominal impulses' Δv, m/s.
    pub fn impulses_mps(&self) -> Vec<f64> {
        self.flights.nominal.impulses_kms.iter().map(|v| 1e3 * v.iter().map(|x| x * x).sum::<f64>().sqrt()).collect()
    }

    /// Sample `index`'s record, flown with `law`.
    pub fn record(&self, law: Law, index: u64, s: LowThrustSample) -> Record {
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        Record {
            sample: index,
            law,
            error: String::new(),
            total_dv_mps: s.tcm_dv_mps.iter().map(|v| norm(v)).sum(),
            tcm_status: s.status,
            flybys: Vec::new(),
            final_position_error_km: norm(&s.arrival_error[..3]),
            final_velocity_error_mps: norm(&s.arrival_error[3..]),
            knowledge: s.arc_ends.iter().map(knowledge_row).collect(),
            tracking: s.tracking.columns(),
            history: s.history.iter().map(history_row).collect(),
            guidance: GuidanceColumns::nominal(s.tcm_dv_mps.len()),
            arrival: None,
            propellant: Some(PropellantColumns { stochastic_kg: s.propellant_kg, final_mass_kg: s.final_mass_kg }),
            tcm_dv_mps: s.tcm_dv_mps,
        }
    }
}
