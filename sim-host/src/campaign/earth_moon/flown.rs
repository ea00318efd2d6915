//! The transfer a campaign of the Earth–Moon kind flies: the one its
//! scenario's `[earth_moon]` table names in a design (`design.json` of
//! `sim-host nominal --design`), opened with the design scenario's force
//! model on the kernel over the transfer, and what the campaign's
//! manifest and records say of it (docs/REFERENCE.md, "Earth–Moon
//! campaigns").
//!
//! The kind's rules, checked before the kernel is opened: DG is the only
//! law (the thesis's guidance: differential guidance to the nominal at the
//! next maneuver), about the plan's nominal rows; the timeline is the
//! kind's own (OD on days 0–1 and 6–7, TCM1 on day 2, TCM2 on day 8, a
//! day of cut-off each; [`crate::libration::uplink::timeline`]; the
//! table's `tcm_days` may move either TCM within the rules' bounds), so
//! the tour's timeline, targets, nominal and tour keys are refused if set.

use super::{EarthMoonFlights, EarthMoonSample, FilterNav, FlightsError};
use crate::campaign::error::CampaignError;
use crate::campaign::manifest::HistoryEpoch;
use crate::campaign::manifest::{ArrivalRow, TimelineRow};
use crate::campaign::sample::{Draws, SampleError};
use crate::campaign::scenario::{Linearisation, NavMode, Scenario, Timeline};
use crate::campaign::store::{history_row, knowledge_row, ArrivalColumns, GuidanceColumns, Record};
use crate::libration::design::{Design, EarthMoonScenario};
use crate::libration::llo::LloShape;
use crate::libration::quasi_halo::QuasiHalo;
use crate::libration::transfer::Transfer;
use crate::libration::uplink::EarthMoonUplinkError;
use crate::libration::uplink::{timeline, TcmDays};
use crate::links::FlightLink;
use crate::physics::earth_moon::{open_lunar_kernel, EarthMoonDynamics, LunarEphemeris, LunarForces};
use crate::physics::ephemeris::DAY_S;
use crate::physics::synodic::SynodicFrame;
use crate::physics::time::iso_tdb;
use crate::tour::uplink::Law;
use guidance_core::Epoch;
use std::path::Path;
use std::sync::Arc;

/// A design opened for flights: its scenario's force model on a kernel
/// over the named transfer (with a margin), the LLO, the quasi-halo and
/// the transfer, from which [`FlownTransfer::on`] prepares the flights of
/// that transfer or of one moved from it (the integrated approach's).
pub struct OpenedDesign {
    kernel: Arc<dyn LunarEphemeris>,
    forces: LunarForces,
    srp_km3_s2: f64,
    /// The design scenario's force model, as JSON (the identity's head).
    dynamics_json: Vec<u8>,
    /// The LLO's shape.
    pub llo: LloShape,
    /// The quasi-halo the transfers arrive on.
    pub quasi_halo: QuasiHalo,
    /// The transfer the scenario names.
    pub transfer: Transfer,
}

/// A designed transfer ready to fly, with its kernel.
pub struct FlownTransfer {
    kernel: Arc<dyn LunarEphemeris>,
    forces: LunarForces,
    srp_km3_s2: f64,
    seed: u64,
    /// What every flight shares (the plan, the schedule, the quasi-halo
    /// about the arrival, the departure's factor).
    pub flights: EarthMoonFlights,
    /// The manifest's row of the transfer.
    pub row: ArrivalRow,
    /// What the campaign's identity takes from the transfer: the design
    /// scenario's dynamics, the transfer and the quasi-halo, as JSON.
    pub identity: Vec<u8>,
}

/// `Err` naming `[earth_moon].key`.
fn bad(key: &'static str, message: impl Into<String>) -> CampaignError {
    CampaignError::EarthMoon { key, message: message.into() }
}

/// The kind's rules on the campaign scenario `s` (module documentation).
fn check(s: &Scenario) -> Result<(), CampaignError> {
    s.validate_settings()?;
    let Some(em) = &s.earth_moon else { return Err(bad("scenario", "a campaign of the earth-moon kind needs an [earth_moon] table")) };
    if s.laws != [Law::Dg] {
        return Err(bad(
            "scenario",
            "the earth-moon kind flies DG alone (laws = [\"dg\"]): its guidance is DG to the nominal at the next maneuver",
        ));
    }
    if s.guidance.dg != Linearisation::Nominal {
        return Err(bad("scenario", "the earth-moon kind flies DG about the plan's nominal rows: set guidance.dg = \"nominal\""));
    }
    let tour_keys = [
        ("nominal", s.nominal.is_some()),
        ("tour", s.tour.is_some()),
        ("targets", !s.targets.is_empty()),
        ("timeline", s.timeline != Timeline::default()),
        ("filter.arc_prior_position_km", s.filter.arc_prior_position_km != 0.0 || s.filter.arc_prior_velocity_mps != 0.0),
    ];
    if let Some((key, _)) = tour_keys.iter().find(|(_, set)| *set) {
        return Err(bad(
            "scenario",
            format!("{key} is the tour's; the earth-moon kind's timeline and targets are its own (docs/REFERENCE.md)"),
        ));
    }
    if em.transfer == 0 {
        return Err(bad("transfer", "0: transfers are numbered from 1, as the design's table numbers them"));
    }
    if !(em.within_km.is_finite() && em.within_km > 0.0) {
        return Err(bad("within_km", format!("{}: must be finite and > 0", em.within_km)));
    }
    Ok(())
}

impl OpenedDesign {
    /// Check `s` by the kind's rules, read its design scenario and design,
    /// and open the kernel over the transfer (a day before the departure
    /// to two after the arrival), widened by `margin_d` days each side.
    pub fn open(s: &Scenario, margin_d: f64) -> Result<OpenedDesign, CampaignError> {
        check(s)?;
        let Some(em) = &s.earth_moon else { return Err(bad("scenario", "no [earth_moon] table")) };
        let text = crate::input::read(Path::new(&em.scenario)).map_err(|e| bad("scenario", e.to_string()))?;
        let design_scenario = EarthMoonScenario::parse(&text, &em.scenario).map_err(|e| bad("scenario", e.to_string()))?;
        let json = std::fs::read_to_string(&em.design).map_err(|e| bad("design", format!("{}: {e}", em.design)))?;
        let design: Design = serde_json::from_str(&json)
            .map_err(|e| bad("design", format!("{}: not a design of `sim-host nominal --design`: {e}", em.design)))?;
        let n = design.transfers.len();
        let designed = design
            .transfers
            .get(em.transfer - 1)
            .ok_or_else(|| bad("transfer", format!("{}: the design {} has {n} transfers", em.transfer, em.design)))?;
        let tr = &designed.transfer;
        let d = &design_scenario.dynamics;
        let kernel = s.design_kernel(&em.scenario, d.kernel.as_deref()).map_err(|m| bad("scenario", m))?;
        let (from, to) = (Epoch(tr.departure.0 - (1.0 + margin_d) * DAY_S), Epoch(tr.arrival.0 + (2.0 + margin_d) * DAY_S));
        let kernel = open_lunar_kernel(&kernel, from, to, &d.forces.bodies()).map_err(|e| CampaignError::Ephemeris(Box::new(e)))?;
        Ok(OpenedDesign {
            kernel: Arc::from(kernel),
            forces: d.forces,
            srp_km3_s2: d.srp_km3_s2(),
            dynamics_json: serde_json::to_vec(d).unwrap_or_default(),
            llo: design_scenario.llo,
            quasi_halo: design.quasi_halo,
            transfer: tr.clone(),
        })
    }

    /// The design's force model.
    pub fn dynamics(&self) -> EarthMoonDynamics<'_> {
        EarthMoonDynamics { ephemeris: self.kernel.as_ref(), forces: self.forces, srp_km3_s2: self.srp_km3_s2 }
    }
}

impl FlownTransfer {
    /// The transfer `s` names, ready to fly ([`OpenedDesign::open`], then
    /// [`FlownTransfer::on`] with `earth_moon.tcm_days`).
    pub fn open(s: &Scenario) -> Result<FlownTransfer, CampaignError> {
        let design = OpenedDesign::open(s, 0.0)?;
        let days = s.earth_moon.as_ref().map_or_else(Default::default, |em| em.tcm_days);
        FlownTransfer::on(s, &design, &design.transfer, days)
    }

    /// The flights of `tr` (the design's transfer or one moved from it) in
    /// `design`'s force model with its TCMs on `days`, for the campaign
    /// scenario `s` (its navigation, errors and seed).
    pub fn on(s: &Scenario, design: &OpenedDesign, tr: &Transfer, days: TcmDays) -> Result<FlownTransfer, CampaignError> {
        let Some(em) = &s.earth_moon else { return Err(bad("scenario", "no [earth_moon] table")) };
        let filter = (s.nav == NavMode::Filter).then(|| FilterNav {
            tracking: s.tracking.clone(),
            gate_nis: s.filter.gate_nis,
            process_noise_psd: s.filter.process_noise_km2_s3,
            recentre_passes: s.filter.recentre_passes,
        });
        let dynamics = design.dynamics();
        let flights = EarthMoonFlights::new(&dynamics, &design.quasi_halo, tr, days, s.errors(), filter).map_err(|e| match e {
            FlightsError::Plan(e @ EarthMoonUplinkError::Bounds { .. }) => bad("tcm_days", e.to_string()),
            e => bad("transfer", e.to_string()),
        })?;
        let norm = |v: &[f64; 3]| 1e3 * v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let row = ArrivalRow {
            transfer: em.transfer,
            departure_tdb: iso_tdb(tr.departure),
            arrival_tdb: iso_tdb(tr.arrival),
            time_of_flight_d: tr.time_of_flight_d(),
            smim_mps: norm(&tr.dv_smim_kms),
            him_mps: norm(&tr.dv_him_kms),
            impulses_mps: tr.impulses_m_s(),
            within_km: em.within_km,
        };
        let mut identity = design.dynamics_json.clone();
        identity.extend(serde_json::to_vec(tr).unwrap_or_default());
        identity.extend(serde_json::to_vec(&design.quasi_halo).unwrap_or_default());
        Ok(FlownTransfer {
            kernel: Arc::clone(&design.kernel),
            forces: design.forces,
            srp_km3_s2: design.srp_km3_s2,
            seed: s.seed,
            flights,
            row,
            identity,
        })
    }

    /// The truth's force model.
    pub fn dynamics(&self) -> EarthMoonDynamics<'_> {
        EarthMoonDynamics { ephemeris: self.kernel.as_ref(), forces: self.forces, srp_km3_s2: self.srp_km3_s2 }
    }

    /// What the kernel is, as the outputs state it.
    pub fn ephemeris(&self) -> String {
        self.kernel.describe()
    }

    /// Fly sample `index` with `draws` through `link`.
    pub fn fly(&self, link: &mut dyn FlightLink, index: u64, draws: &Draws) -> Result<EarthMoonSample, SampleError> {
        self.flights.setup(self.dynamics(), self.seed).fly(link, index, draws)
    }

    /// The manifest's timeline: each TCM before the HIM.
    pub fn timeline(&self) -> Vec<TimelineRow> {
        let tr = &self.flights.transfer;
        timeline(tr.departure, tr.arrival, &self.flights.days)
            .unwrap_or_default()
            .iter()
            .map(|o| TimelineRow {
                od_start_tdb: iso_tdb(o.od_start),
                od_end_tdb: iso_tdb(o.od_end),
                tcm_tdb: iso_tdb(o.tcm),
                before: "HIM".into(),
            })
            .collect()
    }

    /// With the filter: the epochs of the knowledge history, the tracking
    /// schedule's slots, days from the departure.
    pub fn history(&self) -> Vec<HistoryEpoch> {
        let t0 = self.flights.transfer.departure.0;
        self.flights.filter.as_ref().map_or_else(Vec::new, |(_, schedule)| {
            schedule.slots.iter().map(|x| HistoryEpoch { epoch_tdb: iso_tdb(x.epoch), day: (x.epoch.0 - t0) / DAY_S, arc: x.arc }).collect()
        })
    }

    /// Sample `index`'s record, flown with `law`.
    pub fn record(&self, law: Law, index: u64, s: EarthMoonSample) -> Record {
        let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let relative = [s.arrival.relative[0], s.arrival.relative[1], s.arrival.relative[2]];
        Record {
            sample: index,
            law,
            error: String::new(),
            total_dv_mps: s.tcm_dv_mps.iter().map(norm).sum(),
            tcm_status: s.status,
            flybys: Vec::new(),
            final_position_error_km: s.arrival.distance_km,
            final_velocity_error_mps: norm(&s.him_mps),
            knowledge: s.arc_ends.iter().map(knowledge_row).collect(),
            tracking: s.tracking.columns(),
            history: s.history.iter().map(history_row).collect(),
            guidance: GuidanceColumns::nominal(s.tcm_dv_mps.len()),
            arrival: Some(ArrivalColumns {
                epoch_s: s.arrival.epoch.0 - self.flights.transfer.arrival.0,
                him_mps: s.him_mps,
                synodic_km: SynodicFrame::at(self.kernel.as_ref(), s.arrival.epoch, false)
                    .map_or([f64::NAN; 3], |f| f.rotate_in(&relative)),
            }),
            propellant: None,
            tcm_dv_mps: s.tcm_dv_mps,
        }
    }
}
