//! The Jovian tour's campaign: its nominal as flown on the ephemeris
//! tabulated over the phase, its plans per law, its manifest (timeline,
//! flybys and their targets, the tracking schedule's history), each
//! sample's setup and its record.

use super::flown::{flown_on, NominalSource};
use super::{fingerprint, Campaign, CampaignError, Design, FlownNominal, Kind, FALLBACKS_LISTED};
use crate::campaign::manifest::{FlybyRow, HistoryEpoch, Manifest, TimelineRow};
use crate::campaign::sample::{SampleResult, Setup, TcmGuidance, Tracking};
use crate::campaign::scenario::{NavMode, Scenario};
use crate::campaign::store::{history_row, knowledge_row, GuidanceColumns, Record};
use crate::input::MissionKind;
use crate::navigation::tracking::{Schedule, TrackingSettings};
use crate::physics::body::Body;
use crate::physics::chebyshev::ChebyshevEphemeris;
use crate::physics::choice::ChosenEphemeris;
use crate::physics::dynamics::Dynamics;
use crate::physics::ephemeris::{Ephemeris, DAY_S};
use crate::physics::propagate::Propagator;
use crate::physics::time::iso_tdb;
use crate::tour::nominal::Nominal;
use crate::tour::uplink::{build_plan, default_targets, timeline, Law, NominalFlow, Opportunity, Target, TargetQuantity, UplinkSettings};
use guidance_core::plan::Plan;
use guidance_core::Epoch;
use std::sync::atomic::{AtomicU64, Ordering};

/// What the tour's samples share.
pub(super) struct Tour {
    /// The nominal as flown.
    pub(super) nominal: Nominal,
    /// Its state at the phase end.
    pub(super) end_state: [f64; 6],
    /// The ephemeris tabulated over the phase.
    pub(super) eph: ChebyshevEphemeris<ChosenEphemeris>,
}

/// The tracking schedule of the timeline of `settings` along the nominal:
/// every candidate epoch of every arc at which the nominal is visible; the
/// camera looks at the moon of the flyby the arc prepares.
fn tracking_schedule(
    n: &Nominal,
    eph: &dyn Ephemeris,
    settings: &UplinkSettings,
    tracking: &TrackingSettings,
) -> Result<Schedule, CampaignError> {
    let arcs: Vec<(Epoch, Epoch, Body)> = timeline(n, settings)
        .iter()
        .map(|o| (o.od_start, o.od_end, n.events.iter().find(|e| e.label == o.before).map_or(Body::Europa, |e| e.body)))
        .collect();
    let candidates = Schedule::candidates(tracking, &arcs);
    let epochs: Vec<Epoch> = candidates.iter().map(|c| c.epoch).collect();
    let states = NominalFlow::new(n, eph)?.states(&epochs)?;
    Schedule::along(tracking, eph, candidates, &states)
        .map_err(|e| CampaignError::Nominal { path: "ephemeris".into(), message: e.to_string() })
}

impl Campaign {
    /// The nominal `scenario` flies: its stored nominal or its tour
    /// designed, each maneuver of `timeline.maneuver_epochs` moved and the
    /// nominal designed again from the stored one (its Δv the one that
    /// keeps the flyby targets, within the tour's design limits), on the
    /// ephemeris tabulated over the phase.
    pub fn flown_nominal(scenario: &Scenario) -> Result<FlownNominal, CampaignError> {
        if scenario.kind != MissionKind::JovianTour {
            return Err(CampaignError::EarthMoon {
                key: "scenario",
                message: "a campaign of this kind flies a designed transfer, not a tour's nominal".into(),
            });
        }
        let from = NominalSource::of(scenario)?;
        let moved = !scenario.timeline.maneuver_epochs.is_empty();
        if let (NominalSource::Stored(n), false) = (&from, moved) {
            scenario.validate(n)?;
        }
        let spec = scenario.moved_maneuvers(from.spec())?;
        // Every trajectory of the campaign flies within the phase: the
        // ephemeris tabulated over it, with a margin for the flyby searches.
        let margin = 2.0 * DAY_S;
        let span = (Epoch(spec.start.0 - margin), Epoch(spec.end.0 + margin));
        let source = scenario.ephemeris.open(span.0, span.1).map_err(|e| CampaignError::Ephemeris(Box::new(e)))?;
        let nominal = from.nominal(spec, &source)?;
        let eph = ChebyshevEphemeris::fit(source, span.0, span.1)
            .map_err(|e| CampaignError::Nominal { path: "ephemeris".into(), message: e.to_string() })?;
        let moved: Vec<&str> = scenario.timeline.maneuver_epochs.keys().map(String::as_str).collect();
        let nominal = flown_on(nominal, &eph, &moved)?;
        Ok(FlownNominal { nominal, eph, made_for: FlownNominal::key(scenario) })
    }

    /// The campaign of `scenario` on its nominal `flown`, as
    /// [`Campaign::flown_nominal`] made it for this scenario's source,
    /// ephemeris and maneuver epochs (refused if for another's).
    pub fn on(scenario: Scenario, flown: FlownNominal) -> Result<Campaign, CampaignError> {
        if flown.made_for != FlownNominal::key(&scenario) {
            return Err(CampaignError::Nominal {
                path: "flown nominal".into(),
                message: "made for another scenario's nominal, tour, ephemeris or maneuver epochs".into(),
            });
        }
        let FlownNominal { nominal, eph, .. } = flown;
        scenario.validate(&nominal)?;
        let mut settings = scenario.uplink()?;
        let schedule = match scenario.nav {
            NavMode::Surrogate => None,
            NavMode::Filter => Some(tracking_schedule(&nominal, &eph, &settings, &scenario.tracking)?),
        };
        settings.measurement_epochs = schedule.as_ref().map(|s| s.slots.iter().map(|x| x.epoch).collect());
        let mut plans = Vec::new();
        for &law in &scenario.laws {
            let plan = build_plan(&nominal, &eph, law, &settings)?.0;
            let id = plan.id();
            plans.push((law, plan, id));
        }
        let end_state = NominalFlow::new(&nominal, &eph)?.states(&[nominal.spec.end])?.first().copied().unwrap_or([0.0; 6]);
        let opps: Vec<Opportunity> = timeline(&nominal, &settings);
        let targets: Vec<Target> = settings.targets.clone().unwrap_or_else(|| default_targets(&nominal));
        let targeted = |l: &str, q| targets.iter().any(|t| t.event == l && t.quantity == q);
        // Every sample's draws are those of (seed, index) alone, so the
        // sample count is not part of the campaign's identity: the same
        // campaign with more samples reuses the parts it has.
        let mut ident = serde_json::to_vec(&Scenario { samples: 0, ..scenario.clone() }).unwrap_or_default();
        ident.extend(serde_json::to_vec(&nominal).unwrap_or_default());
        // Filter campaigns store a knowledge history: parts of a build
        // without it are another layout, so another campaign.
        if let Some(s) = &schedule {
            ident.extend(format!("knowledge history of {} slots", s.slots.len()).bytes());
        }
        let manifest = Manifest {
            fingerprint: fingerprint(&ident),
            ephemeris: nominal.ephemeris.clone(),
            design: None,
            tcms: opps.len(),
            timeline: opps
                .iter()
                .map(|o| TimelineRow {
                    od_start_tdb: iso_tdb(o.od_start),
                    od_end_tdb: iso_tdb(o.od_end),
                    tcm_tdb: iso_tdb(o.tcm),
                    before: o.before.clone(),
                })
                .collect(),
            flybys: nominal
                .events
                .iter()
                .map(|e| FlybyRow {
                    label: e.label.clone(),
                    epoch_tdb: e.epoch_tdb.clone(),
                    altitude_km: e.altitude_km,
                    latitude_deg: e.latitude_deg,
                    altitude_targeted: targeted(&e.label, TargetQuantity::Altitude),
                    latitude_targeted: targeted(&e.label, TargetQuantity::Latitude),
                })
                .collect(),
            parts: scenario.samples.div_ceil(scenario.part_size),
            history: schedule.as_ref().map_or_else(Vec::new, |s| {
                s.slots
                    .iter()
                    .map(|x| HistoryEpoch { epoch_tdb: iso_tdb(x.epoch), day: (x.epoch.0 - nominal.spec.start.0) / 86_400.0, arc: x.arc })
                    .collect()
            }),
            arrival: None,
            propellant: None,
            scenario,
        };
        Ok(Campaign {
            manifest,
            schedule,
            plans,
            kind: Kind::Tour(Box::new(Tour { nominal, end_state, eph })),
            design: Design::Random,
            fallbacks_told: AtomicU64::new(0),
        })
    }

    pub(super) fn setup<'a>(&'a self, tour: &'a Tour, law: Law, plan: &'a Plan, plan_id: u32) -> Setup<'a> {
        Setup {
            guidance_passes: self.manifest.scenario.guidance.passes_for(law),
            tg_solve: self.manifest.scenario.guidance.tg_solve,
            plan_id,
            nominal: &tour.nominal,
            plan,
            prop: Propagator { dynamics: Dynamics::new(&tour.eph, tour.nominal.forces), tol: tour.nominal.tolerances },
            ephemeris: &tour.eph as &dyn Ephemeris,
            errors: self.manifest.scenario.errors(),
            end_state: tour.end_state,
            tracking: self.schedule.as_ref().map(|schedule| Tracking {
                settings: &self.manifest.scenario.tracking,
                schedule,
                seed: self.manifest.scenario.seed,
                recentre_passes: self.manifest.scenario.filter.recentre_passes,
            }),
        }
    }

    /// Sample `i`'s record of the tour, flown with `law`.
    pub(super) fn tour_record(law: Law, i: u64, r: SampleResult) -> Record {
        Record {
            sample: i,
            law,
            error: String::new(),
            total_dv_mps: r.total_dv_mps,
            tcm_dv_mps: r.tcm_dv_mps,
            tcm_status: r.status,
            flybys: r.flybys.iter().map(|f| [f.epoch_s, f.altitude_km, f.latitude_deg]).collect(),
            final_position_error_km: r.final_position_error_km,
            final_velocity_error_mps: r.final_velocity_error_mps,
            knowledge: r.arc_ends.iter().map(knowledge_row).collect(),
            tracking: r.tracking.columns(),
            history: r.history.iter().map(history_row).collect(),
            guidance: guidance_columns(&r.guidance),
            arrival: None,
            propellant: None,
        }
    }

    /// The first [`FALLBACKS_LISTED`] fall-backs to the nominal rows on
    /// stderr, then one line saying the summary counts the rest.
    pub(super) fn tell_fallbacks(&self, law: Law, i: u64, guidance: &[TcmGuidance]) {
        for (k, g) in guidance.iter().enumerate() {
            if let TcmGuidance::FellBack(why) = g {
                match self.fallbacks_told.fetch_add(1, Ordering::Relaxed) {
                    n if n < FALLBACKS_LISTED => eprintln!("sample {i}, TCM {} ({}): {why}; flown on the nominal rows", k + 1, law.name()),
                    FALLBACKS_LISTED => {
                        eprintln!("more TCMs fall back to the nominal rows: the summary counts them (\"fall-backs\"), they are not listed")
                    }
                    _ => {}
                }
            }
        }
    }
}

/// A sample's guidance record as stored.
fn guidance_columns(g: &[TcmGuidance]) -> GuidanceColumns {
    let mut notes = Vec::new();
    let mut out = GuidanceColumns::default();
    for (k, t) in g.iter().enumerate() {
        let (mode, misses) = match t {
            TcmGuidance::Nominal => (GuidanceColumns::NOMINAL, Vec::new()),
            TcmGuidance::Recentred(m) => (GuidanceColumns::RECENTRED, m.clone()),
            TcmGuidance::Stalled(m, why) => {
                notes.push(format!("TCM {}: {why}", k + 1));
                (GuidanceColumns::STALLED, m.clone())
            }
            TcmGuidance::Partly(m, lost) => {
                notes.push(format!("TCM {}: {} not reached by the reference, rows about the nominal", k + 1, lost.join(", ")));
                (GuidanceColumns::PARTLY, m.clone())
            }
            TcmGuidance::FellBack(why) => {
                notes.push(format!("TCM {}: {why}", k + 1));
                (GuidanceColumns::FELL_BACK, Vec::new())
            }
        };
        out.mode.push(mode);
        out.misses.push(misses);
    }
    out.notes = notes.join("; ");
    out
}
