//! Monte Carlo navigation campaigns: every sample flown with every law on
//! the same random draws (common random numbers), in parallel, stored in
//! parts that survive a killed run, merged into one summary.
//!
//! Reproducibility: sample `i` draws from the stream `(seed, i)` alone
//! ([`Draws::new`]), and the flight software is reset before each flight,
//! so a sample's record does not depend on the thread that flew it, the
//! shard, or the order. The campaign is cut into parts of `part_size`
//! consecutive samples, stored as `samples/part-NNNNN.parquet`; shard `K`
//! of `N` flies the parts `p ≡ K (mod N)`. The parts do not depend on the
//! sharding, so a sharded campaign and an unsharded one write the same
//! files, and the merged summary is computed from them alone.
//!
//! The campaign layer, below this module: one sample's flight
//! ([`sample`]), the scenario files ([`scenario`]), the nominal as flown
//! (`flown`), the directory's manifest and parts (`manifest`), the slices
//! (`shard`), the errors (`error`), the stored parts' columns ([`store`]),
//! the statistics ([`stats`]), the summary ([`summary`]), the report
//! ([`report`]) and side-by-side comparison ([`compare`]).

pub mod compare;
pub mod earth_moon;
mod error;
pub mod figure;
mod flown;
pub mod interrupt;
mod lock;
mod manifest;
pub mod progress;
pub mod report;
pub mod sample;
pub mod scenario;
mod shard;
pub mod stats;
pub mod store;
pub mod summary;

use crate::campaign::earth_moon::FlownTransfer;
use crate::campaign::sample::{Draws, SampleError, SampleResult, Setup, TcmGuidance, Tracking, Uncertain};
use crate::campaign::scenario::{NavMode, Scenario};
use crate::campaign::store::{history_row, knowledge_row, write_part, GuidanceColumns, Layout, Record, HISTORY, KNOWLEDGE};
use crate::input::MissionKind;
pub use crate::links::{in_process, LinkFactory};
use crate::links::{FlightLink, LinkError};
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
use rayon::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

pub use error::CampaignError;
pub use flown::FlownNominal;
use flown::{flown_on, NominalSource};
pub use lock::DirLock;
pub(crate) use manifest::differences;
pub use manifest::{part_path, write_atomic, ArrivalRow, FlybyRow, HistoryEpoch, Manifest, PartsStatus, TimelineRow};
use manifest::{range_text, remove_leftovers};
pub use shard::Shard;
/// FNV-1a, 64 bit, of `bytes`, as hex.
fn fingerprint(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    format!("{h:016x}")
}

/// A campaign ready to fly.
pub struct Campaign {
    /// The manifest.
    pub manifest: Manifest,
    /// With the filter in the loop: the tracking schedule.
    pub schedule: Option<Schedule>,
    /// Per law: its plan and the plan's id.
    plans: Vec<(Law, Plan, u32)>,
    kind: Kind,
    design: Design,
    /// Fall-backs to the nominal rows told on stderr so far.
    fallbacks_told: AtomicU64,
}

/// What a campaign flies, by mission kind.
enum Kind {
    /// The Jovian tour.
    Tour(Box<Tour>),
    /// A designed Earth–Moon transfer.
    EarthMoon(Box<FlownTransfer>),
}

/// What the tour's samples share.
struct Tour {
    /// The nominal as flown.
    nominal: Nominal,
    /// Its state at the phase end.
    end_state: [f64; 6],
    /// The ephemeris tabulated over the phase.
    eph: ChebyshevEphemeris<ChosenEphemeris>,
}

/// Fall-backs to the nominal rows a campaign lists on stderr; the rest are
/// counted in its summary only (a tour beyond TG's linear domain falls
/// back thousands of times).
const FALLBACKS_LISTED: u64 = 20;

/// Where each sample's standard-normal inputs come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Design {
    /// Sample `i` draws from the stream `(seed, i)` ([`Draws::new`]).
    Random,
    /// Sample `i` is point `i`: `points[i][k]` at `inputs[k]`, every other
    /// draw zero ([`Draws::at`]), e.g. a quadrature rule's points.
    Points {
        /// The inputs the points set.
        inputs: Vec<Uncertain>,
        /// The points.
        points: Vec<Vec<f64>>,
    },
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

/// Restarts of the flight software for one sample before it is recorded
/// as failed by its link's error. A flight software that crashes on a
/// sample does so every time, and is told by 8 failures as well as by 2;
/// a process lost to something outside (a kill, the machine) may be lost
/// again within the same sample when such losses come about as often as
/// samples end (measured: `faults kill-flight`, a loss every 0.4 s, lost
/// up to 7 times in one sample of 400).
pub const RESTARTS: u32 = 8;

impl Campaign {
    /// Validate `scenario`, load its nominal (or, for the Earth–Moon kind,
    /// its designed transfer), build a plan per law.
    pub fn new(scenario: Scenario) -> Result<Campaign, CampaignError> {
        if scenario.kind == MissionKind::EarthMoon {
            return Campaign::earth_moon(scenario);
        }
        let flown = Campaign::flown_nominal(&scenario)?;
        Campaign::on(scenario, flown)
    }

    /// The campaign of an Earth–Moon `scenario`: its transfer opened
    /// ([`FlownTransfer::open`]), DG's plan, one HIM arrival row in the
    /// manifest instead of flybys.
    fn earth_moon(scenario: Scenario) -> Result<Campaign, CampaignError> {
        let flown = FlownTransfer::open(&scenario)?;
        let plan = flown.flights.plan.clone();
        let id = plan.id();
        let schedule = flown.flights.filter.as_ref().map(|(_, s)| s.clone());
        let mut ident = serde_json::to_vec(&Scenario { samples: 0, ..scenario.clone() }).unwrap_or_default();
        ident.extend(&flown.identity);
        if let Some(s) = &schedule {
            ident.extend(format!("knowledge history of {} slots", s.slots.len()).bytes());
        }
        let manifest = Manifest {
            fingerprint: fingerprint(&ident),
            ephemeris: flown.ephemeris(),
            design: None,
            tcms: plan.tcms.len(),
            timeline: flown.timeline(),
            flybys: Vec::new(),
            parts: scenario.samples.div_ceil(scenario.part_size),
            history: flown.history(),
            arrival: Some(flown.row.clone()),
            scenario,
        };
        Ok(Campaign {
            manifest,
            schedule,
            plans: vec![(Law::Dg, plan, id)],
            kind: Kind::EarthMoon(Box::new(flown)),
            design: Design::Random,
            fallbacks_told: AtomicU64::new(0),
        })
    }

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

    /// This campaign flying the points of a design named `label` (e.g.
    /// "CUT6, d = 9") instead of random draws: one sample per point, the
    /// identity and the directory its own.
    pub fn with_points(mut self, label: &str, inputs: Vec<Uncertain>, points: Vec<Vec<f64>>) -> Campaign {
        let mut ident = self.manifest.fingerprint.clone().into_bytes();
        ident.extend(label.bytes());
        ident.extend(inputs.iter().flat_map(|i| i.name().into_bytes()));
        ident.extend(points.iter().flatten().flat_map(|x| x.to_le_bytes()));
        let m = &mut self.manifest;
        m.fingerprint = fingerprint(&ident);
        m.scenario.samples = points.len() as u64;
        m.parts = m.scenario.samples.div_ceil(m.scenario.part_size);
        m.design = Some(format!("{label}: {} points in {} inputs", points.len(), inputs.len()));
        self.design = Design::Points { inputs, points };
        self
    }

    /// This campaign with `n` samples per law (the sample count is not
    /// part of its identity).
    pub fn with_samples(mut self, n: u64) -> Campaign {
        let m = &mut self.manifest;
        m.scenario.samples = n;
        m.parts = n.div_ceil(m.scenario.part_size);
        self
    }

    /// The draws of sample `i`.
    pub fn draws(&self, i: u64) -> Draws {
        match &self.design {
            Design::Random => Draws::new(self.manifest.scenario.seed, i),
            Design::Points { inputs, points } => Draws::at(inputs, points.get(i as usize).map_or(&[][..], |p| &p[..])),
        }
    }

    /// The tour's nominal flown (re-converged on the campaign's
    /// ephemeris); `None` for another mission kind.
    pub fn nominal(&self) -> Option<&Nominal> {
        match &self.kind {
            Kind::Tour(t) => Some(&t.nominal),
            Kind::EarthMoon(_) => None,
        }
    }

    /// The deterministic maneuvers' Δv, m/s: the tour's maneuvers, or the
    /// Earth–Moon transfer's SMIM and HIM.
    pub fn deterministic_dv_mps(&self) -> Vec<f64> {
        match &self.kind {
            Kind::Tour(t) => t.nominal.maneuvers_dv_mps.clone(),
            Kind::EarthMoon(f) => vec![f.row.smim_mps, f.row.him_mps],
        }
    }

    /// The plan flown with `law`.
    pub fn plan(&self, law: Law) -> Option<&Plan> {
        self.plans.iter().find(|(l, _, _)| *l == law).map(|(_, p, _)| p)
    }

    /// Samples of part `p`.
    pub fn part_samples(&self, p: u64) -> std::ops::Range<u64> {
        self.manifest.part_samples(p)
    }

    fn setup<'a>(&'a self, tour: &'a Tour, law: Law, plan: &'a Plan, plan_id: u32) -> Setup<'a> {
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

    /// Fly sample `i` with every law, `links` in the order of the laws. A
    /// sample the physics or the flight software refuses is recorded as
    /// failed; a link that fails (a dead or hung flight process) and
    /// cannot restart stops the campaign with the link's error, naming
    /// the tick.
    pub fn fly(&self, links: &mut [Box<dyn FlightLink>], i: u64) -> Result<Vec<Record>, CampaignError> {
        let draws = self.draws(i);
        let mut out = Vec::with_capacity(self.plans.len());
        for ((law, plan, id), link) in self.plans.iter().zip(links.iter_mut()) {
            out.push(match &self.kind {
                Kind::Tour(tour) => {
                    let setup = self.setup(tour, *law, plan, *id);
                    let result = self.with_restarts(link.as_mut(), i, |link| setup.fly(link, i, &draws))?;
                    if let Ok(r) = &result {
                        self.tell_fallbacks(*law, i, &r.guidance);
                    }
                    self.tour_record(*law, i, result)
                }
                Kind::EarthMoon(flown) => flown.record(*law, i, self.with_restarts(link.as_mut(), i, |link| flown.fly(link, i, &draws))?),
            });
        }
        Ok(out)
    }

    /// Sample `i`'s record of the tour, flown with `law` (`result`) or failed.
    fn tour_record(&self, law: Law, i: u64, result: Result<SampleResult, SampleError>) -> Record {
        let k = self.manifest.tcms;
        let nf = self.manifest.flybys.len();
        match result {
            Ok(r) => Record {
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
                tracking: [r.tracking.used, r.tracking.rejected, r.tracking.outliers_planted, r.tracking.outliers_rejected],
                history: r.history.iter().map(history_row).collect(),
                guidance: guidance_columns(&r.guidance),
                arrival: None,
            },
            Err(e) => Record {
                sample: i,
                law,
                error: e.to_string(),
                total_dv_mps: f64::NAN,
                tcm_dv_mps: vec![[f64::NAN; 3]; k],
                tcm_status: vec![0; k],
                flybys: vec![[f64::NAN; 3]; nf],
                final_position_error_km: f64::NAN,
                final_velocity_error_mps: f64::NAN,
                knowledge: vec![[f64::NAN; KNOWLEDGE]; k],
                tracking: [0; 4],
                history: vec![[f32::NAN; HISTORY]; self.manifest.history.len()],
                guidance: GuidanceColumns::failed(k),
                arrival: None,
            },
        }
    }

    /// Fly one sample with `fly`. If the link itself failed (not a
    /// refusal): restart it and fly the sample again, up to [`RESTARTS`]
    /// times (a flight process lost twice in one sample is not a reason to
    /// lose the sample; one lost every time is); a restart lost while
    /// starting is retried within the same count; if none can start, the
    /// campaign fails with the link's error.
    fn with_restarts<T>(
        &self,
        link: &mut dyn FlightLink,
        i: u64,
        fly: impl Fn(&mut dyn FlightLink) -> Result<T, SampleError>,
    ) -> Result<Result<T, SampleError>, CampaignError> {
        let mut result = fly(link);
        for attempt in 1..=RESTARTS {
            let Err(SampleError::Link(LinkError::Link(why))) = &result else { break };
            match link.restart() {
                Ok(()) => {
                    eprintln!("sample {i}: {why}; flight software restarted, flying the sample again (attempt {attempt} of {RESTARTS})");
                    result = fly(link);
                }
                // A flight process lost while starting: start another.
                Err(e) if attempt < RESTARTS => eprintln!("sample {i}: {why}; the restart failed ({e}), starting again"),
                Err(restart) => return Err(CampaignError::Lost { sample: i, why: why.clone(), restart }),
            }
        }
        Ok(result)
    }

    /// The first [`FALLBACKS_LISTED`] fall-backs to the nominal rows on
    /// stderr, then one line saying the summary counts the rest.
    fn tell_fallbacks(&self, law: Law, i: u64, guidance: &[TcmGuidance]) {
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

    /// The record layout.
    pub fn layout(&self) -> Layout {
        self.manifest.layout()
    }

    fn links(&self, make: &LinkFactory) -> Result<Vec<Box<dyn FlightLink>>, CampaignError> {
        self.plans.iter().map(|(l, p, _)| make(*l, p).map_err(CampaignError::Link)).collect()
    }

    /// Fly part `p` in parallel on the current rayon pool; records in
    /// (sample, law) order. The part is cut into one run of consecutive
    /// samples per thread, each flown on links made once for it (a link
    /// may be a process). `tick` is called after each sample with the
    /// number of its laws that failed. A stop requested ([`interrupt`])
    /// ends the part with [`CampaignError::Interrupted`] at the next sample.
    pub fn run_part(&self, p: u64, make: &LinkFactory, tick: &(dyn Fn(u64) + Sync)) -> Result<Vec<Record>, CampaignError> {
        let samples: Vec<u64> = self.part_samples(p).collect();
        let chunk = samples.len().div_ceil(rayon::current_num_threads().max(1)).max(1);
        let runs: Vec<Result<Vec<Record>, CampaignError>> = samples
            .par_chunks(chunk)
            .map(|run| {
                let mut links = self.links(make)?;
                let mut out = Vec::with_capacity(run.len() * self.plans.len());
                for &i in run {
                    if interrupt::requested() {
                        return Err(CampaignError::Interrupted);
                    }
                    let records = self.fly(&mut links, i)?;
                    tick(records.iter().filter(|r| !r.error.is_empty()).count() as u64);
                    out.extend(records);
                }
                Ok(out)
            })
            .collect();
        let mut out = Vec::new();
        for r in runs {
            // A link lost to the signal (a flight process gets it too) is
            // the interrupt, not a failure.
            out.extend(r.map_err(|e| if interrupt::requested() { CampaignError::Interrupted } else { e })?);
        }
        Ok(out)
    }

    /// Fly every sample in memory, part by part, storing nothing; records
    /// in (sample, law) order, as the parts would hold them.
    pub fn fly_all(&self, make: &LinkFactory, tick: &(dyn Fn(u64) + Sync)) -> Result<Vec<Record>, CampaignError> {
        let mut out = Vec::new();
        for p in 0..self.manifest.parts {
            out.extend(self.run_part(p, make, tick)?);
        }
        Ok(out)
    }

    /// Fly the parts of `shard` not yet stored in `dir`, storing each as
    /// it completes. Returns (parts flown, parts found done).
    pub fn run(&self, dir: &Path, shard: Shard, make: &LinkFactory, tick: &(dyn Fn(u64) + Sync)) -> Result<(u64, u64), CampaignError> {
        self.manifest.write_or_check(dir)?;
        // The nominal as flown (the tour's re-converged on the campaign's
        // ephemeris), or the designed transfer.
        let (name, nominal) = match &self.kind {
            Kind::Tour(t) => ("nominal.json", serde_json::to_string_pretty(&t.nominal)),
            Kind::EarthMoon(f) => ("transfer.json", serde_json::to_string_pretty(&f.flights.transfer)),
        };
        write_atomic(&dir.join(name), nominal.unwrap_or_default().as_bytes())?;
        let (mut flown, mut found) = (0, 0);
        for p in (shard.index..self.manifest.parts).step_by(shard.count as usize) {
            let path = part_path(dir, p);
            remove_leftovers(&path);
            if self.manifest.part_done(&path, p) {
                found += 1;
                for _ in self.part_samples(p) {
                    tick(0);
                }
                continue;
            }
            let rows = self.run_part(p, make, tick)?;
            let meta =
                [("campaign", self.manifest.fingerprint.clone()), ("part", p.to_string()), ("samples", range_text(&self.part_samples(p)))];
            write_part(&path, &self.layout(), &rows, &meta)?;
            flown += 1;
        }
        Ok((flown, found))
    }

    /// Samples in `shard`.
    pub fn shard_samples(&self, shard: Shard) -> u64 {
        (shard.index..self.manifest.parts).step_by(shard.count as usize).map(|p| self.part_samples(p).count() as u64).sum()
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
