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
//! ([`sample`]), the scenario files ([`scenario`]), the stored parts
//! ([`store`]), the statistics ([`stats`]), the
//! summary ([`summary`]), the report ([`report`]) and side-by-side
//! comparison ([`compare`]).

pub mod compare;
pub mod figure;
pub mod interrupt;
pub mod progress;
pub mod report;
pub mod sample;
pub mod scenario;
pub mod stats;
pub mod store;
pub mod summary;

use crate::campaign::sample::{Draws, SampleError, SampleResult, Setup, TcmGuidance, Tracking, Uncertain};
use crate::campaign::scenario::{NavMode, Scenario, ScenarioError};
use crate::campaign::store::{
    history_row, knowledge_row, read_metadata, read_part, write_part, GuidanceColumns, Layout, Record, StoreError, HISTORY, KNOWLEDGE,
};
use crate::links::{FlightLink, InProcess, LinkError};
use crate::navigation::tracking::{Schedule, TrackingSettings};
use crate::physics::body::Body;
use crate::physics::chebyshev::ChebyshevEphemeris;
use crate::physics::choice::{ChoiceError, ChosenEphemeris};
use crate::physics::dynamics::Dynamics;
use crate::physics::ephemeris::{Ephemeris, DAY_S};
use crate::physics::propagate::Propagator;
use crate::physics::time::iso_tdb;
use crate::tour::nominal::{Nominal, Shooting, TourSpec};
use crate::tour::uplink::{
    build_plan, default_targets, timeline, Law, NominalFlow, Opportunity, Target, TargetQuantity, UplinkError, UplinkSettings,
};
use guidance_core::exec::Executive;
use guidance_core::plan::Plan;
use guidance_core::Epoch;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a campaign could not run or merge.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The scenario is invalid.
    #[error("scenario: {0}")]
    Scenario(#[from] ScenarioError),
    /// The scenario's ephemeris could not be opened.
    #[error("scenario: {0}")]
    Ephemeris(Box<ChoiceError>),
    /// The nominal could not be loaded.
    #[error("nominal {path}: {message}")]
    Nominal {
        /// Where from.
        path: String,
        /// What failed.
        message: String,
    },
    /// The plans could not be built.
    #[error("uplink: {0}")]
    Uplink(#[from] UplinkError),
    /// A stored part.
    #[error("{0}")]
    Store(#[from] StoreError),
    /// Other I/O.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The output directory holds another campaign.
    #[error("{dir} holds a different campaign ({found}); this one is {expected}{}: choose another --out", differs_text(.differs))]
    Mismatch {
        /// Directory.
        dir: PathBuf,
        /// Its fingerprint.
        found: String,
        /// Ours.
        expected: String,
        /// The settings that differ, "key: stored → this one's".
        differs: Vec<String>,
    },
    /// Merge before every shard finished.
    #[error("{dir}: {missing} of {parts} parts not finished yet (first missing: part {first})")]
    Incomplete {
        /// Directory.
        dir: PathBuf,
        /// How many missing.
        missing: usize,
        /// Of how many.
        parts: u64,
        /// The first missing part.
        first: u64,
    },
    /// A stop was requested ([`interrupt`]): the part in flight was
    /// dropped, the parts stored before it are kept.
    #[error("interrupted")]
    Interrupted,
    /// `--shard /N` without the scheduler's index.
    #[error("shard {0}: \"/N\" takes K from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX, and neither is set; give K/N")]
    ShardIndexUnset(String),
    /// A directory argument that is not a campaign's.
    #[error("{0} is not a campaign directory: it has no campaign.json (`sim-host campaign --out DIR` makes one)")]
    NotACampaign(PathBuf),
    /// `--out` names a file.
    #[error("--out {0} is a file; it must name a directory")]
    NotADirectory(PathBuf),
    /// A bad `--shard`.
    #[error("shard {0}: expected K/N with 0 ≤ K < N (\"/N\" takes K from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX)")]
    Shard(String),
    /// A sample of the campaign is in no part.
    #[error("{dir}: sample {sample} ({law}) is missing from part {part}")]
    MissingSample {
        /// Directory.
        dir: PathBuf,
        /// The sample.
        sample: u64,
        /// Its law.
        law: &'static str,
        /// The part that should hold it.
        part: u64,
    },
    /// A sample stored twice, or in a part that is not its own.
    #[error("{dir}: sample {sample} ({law}) is stored {count} times (parts {parts:?}); it belongs to part {part} only")]
    DuplicateSample {
        /// Directory.
        dir: PathBuf,
        /// The sample.
        sample: u64,
        /// Its law.
        law: &'static str,
        /// How many records it has.
        count: usize,
        /// The parts holding it.
        parts: Vec<u64>,
        /// The part that should hold it.
        part: u64,
    },
    /// A record that is not of this campaign (sample index or law).
    #[error("{path}: holds sample {sample} ({law}), which this campaign does not fly")]
    ForeignSample {
        /// The part file.
        path: PathBuf,
        /// The sample.
        sample: u64,
        /// Its law.
        law: &'static str,
    },
    /// The flight software could not be set up.
    #[error("flight link: {0}")]
    Link(String),
    /// The thread pool.
    #[error("threads: {0}")]
    Threads(String),
}

/// One slice of a campaign: shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, 0-based.
    pub index: u64,
    /// N.
    pub count: u64,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// The shard index a batch scheduler gives this task: Slurm's
    /// `SLURM_ARRAY_TASK_ID` (a job array `--array=0-(N-1)`), else
    /// Kubernetes' `JOB_COMPLETION_INDEX` (an Indexed Job).
    pub fn index_from_env() -> Option<String> {
        ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"].iter().find_map(|v| std::env::var(v).ok())
    }

    /// `"K/N"`, or `"/N"` with K from `env_index` ([`Shard::index_from_env`]).
    pub fn parse(s: &str, env_index: Option<&str>) -> Result<Shard, CampaignError> {
        let bad = || CampaignError::Shard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k = if k.is_empty() { env_index.ok_or_else(|| CampaignError::ShardIndexUnset(s.to_string()))? } else { k };
        let (index, count) = (k.trim().parse::<u64>().map_err(|_| bad())?, n.trim().parse::<u64>().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// Makes the flight software for a law's plan, once per worker thread and
/// part (the link never moves between threads).
pub type LinkFactory<'a> = dyn Fn(Law, &Plan) -> Result<Box<dyn FlightLink>, String> + Sync + 'a;

/// The in-process executive.
pub fn in_process(_law: Law, plan: &Plan) -> Result<Box<dyn FlightLink>, String> {
    Executive::new(plan.clone()).map(|e| Box::new(InProcess(e)) as Box<dyn FlightLink>).map_err(|e| e.to_string())
}

/// A campaign's description, stored beside its parts as `campaign.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Fingerprint of the scenario and nominal.
    pub fingerprint: String,
    /// The scenario, as run.
    pub scenario: Scenario,
    /// The ephemeris flown on, as [`Ephemeris::describe`] says it.
    #[serde(default)]
    pub ephemeris: String,
    /// The samples' inputs when they are a design's points, not draws.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<String>,
    /// TCMs per sample.
    pub tcms: usize,
    /// The timeline.
    pub timeline: Vec<TimelineRow>,
    /// The flybys.
    pub flybys: Vec<FlybyRow>,
    /// Parts of `part_size` samples.
    pub parts: u64,
    /// With the filter: the epochs of the knowledge history (the slots of
    /// the tracking schedule); empty with the surrogate.
    #[serde(default)]
    pub history: Vec<HistoryEpoch>,
}

/// An epoch of the knowledge history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryEpoch {
    /// TDB.
    pub epoch_tdb: String,
    /// Days from the phase start.
    pub day: f64,
    /// The OD arc (TCM index, from 0).
    pub arc: usize,
}

/// A row of the timeline table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimelineRow {
    /// OD arc start, TDB.
    pub od_start_tdb: String,
    /// Cut-off, TDB.
    pub od_end_tdb: String,
    /// TCM, TDB.
    pub tcm_tdb: String,
    /// The flyby it prepares.
    pub before: String,
}

/// A flyby of the nominal and which of its quantities are targeted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlybyRow {
    /// Label.
    pub label: String,
    /// Nominal C/A, TDB.
    pub epoch_tdb: String,
    /// Nominal altitude, km.
    pub altitude_km: f64,
    /// Nominal latitude, degrees.
    pub latitude_deg: f64,
    /// Altitude is a guidance target.
    pub altitude_targeted: bool,
    /// Latitude is a guidance target.
    pub latitude_targeted: bool,
}

/// A campaign ready to fly.
pub struct Campaign {
    /// The manifest.
    pub manifest: Manifest,
    /// With the filter in the loop: the tracking schedule.
    pub schedule: Option<Schedule>,
    nominal: Nominal,
    /// Per law: its plan and the plan's id.
    plans: Vec<(Law, Plan, u32)>,
    end_state: [f64; 6],
    eph: ChebyshevEphemeris<ChosenEphemeris>,
    design: Design,
    /// Fall-backs to the nominal rows told on stderr so far.
    fallbacks_told: AtomicU64,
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

fn differs_text(differs: &[String]) -> String {
    if differs.is_empty() {
        String::new()
    } else {
        format!("; they differ in {}", differs.join(", "))
    }
}

/// Where `found` and `ours` differ, as `path: found → ours` with dotted
/// paths below `path` (objects key by key; arrays and values whole).
pub(crate) fn differences(found: &serde_json::Value, ours: &serde_json::Value, path: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match (found, ours) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                differences(a.get(k).unwrap_or(&Value::Null), b.get(k).unwrap_or(&Value::Null), &sub, out);
            }
        }
        (a, b) if a != b => {
            let short = |v: &Value| {
                let t = v.to_string();
                if t.chars().count() > 40 {
                    format!("{}…", t.chars().take(40).collect::<String>())
                } else {
                    t
                }
            };
            out.push(format!("{path}: {} → {}", short(a), short(b)));
        }
        _ => {}
    }
}

/// The stored sample range of a part, as its metadata says it.
fn range_text(r: &std::ops::Range<u64>) -> String {
    format!("{}..{}", r.start, r.end)
}

/// FNV-1a, 64 bit, of `bytes`, as hex.
fn fingerprint(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    format!("{h:016x}")
}

/// Where a campaign's nominal comes from: a stored nominal, or a tour to
/// design.
enum NominalSource {
    Stored(Box<Nominal>),
    Tour(String, TourSpec),
}

impl NominalSource {
    fn of(s: &Scenario) -> Result<NominalSource, CampaignError> {
        s.check_source()?;
        let bad = |path: &str, message: String| CampaignError::Nominal { path: path.into(), message };
        match (&s.tour, &s.nominal) {
            (Some(t), _) => {
                TourSpec::load(Path::new(t)).map(|spec| NominalSource::Tour(t.clone(), spec)).map_err(|e| bad(t, e.to_string()))
            }
            (None, None) => {
                crate::tour::nominal::builtin().map(|n| NominalSource::Stored(Box::new(n))).map_err(|e| bad("built-in", e.to_string()))
            }
            (None, Some(p)) => {
                let text = std::fs::read_to_string(p).map_err(|e| bad(p, e.to_string()))?;
                serde_json::from_str(&text).map(|n| NominalSource::Stored(Box::new(n))).map_err(|e| bad(p, e.to_string()))
            }
        }
    }

    fn spec(&self) -> &TourSpec {
        match self {
            NominalSource::Stored(n) => &n.spec,
            NominalSource::Tour(_, spec) => spec,
        }
    }

    /// The nominal: the stored one with the tour `spec` (its maneuvers
    /// moved, for [`flown_on`] to design again), or the tour `spec`
    /// designed on `eph` as `nominal --design` designs it, and checked
    /// against its limits.
    fn nominal(self, spec: TourSpec, eph: &dyn Ephemeris) -> Result<Nominal, CampaignError> {
        match self {
            NominalSource::Stored(n) => Ok(Nominal { spec, ..*n }),
            NominalSource::Tour(path, _) => {
                let bad = |e: crate::tour::nominal::DesignError| CampaignError::Nominal { path: path.clone(), message: e.to_string() };
                let s = Shooting::new(spec, eph, crate::tour::nominal::design_tolerances());
                let n = s.solve(|_, _| {}).and_then(|d| s.nominal(&d)).map_err(bad)?;
                s.check(&n).map_err(bad)?;
                Ok(n)
            }
        }
    }
}

/// The nominal as the campaign flies it: re-converged on `eph` from its
/// stored design, since its legs meet only on the ephemeris they were
/// shot on ([`Shooting::reconverge`]). With `moved` maneuvers (their new
/// epochs in `stored.spec`) that is a new design from the stored one,
/// checked against the tour's limits.
fn flown_on(stored: Nominal, eph: &dyn Ephemeris, moved: &[&str]) -> Result<Nominal, CampaignError> {
    let path = if moved.is_empty() {
        "re-converged on the tabulated ephemeris".to_string()
    } else {
        format!("designed again with {} moved", moved.join(", "))
    };
    let bad = |e: crate::tour::nominal::DesignError| CampaignError::Nominal { path: path.clone(), message: e.to_string() };
    let shooting =
        Shooting { spec: stored.spec.clone(), prop: Propagator { dynamics: Dynamics::new(eph, stored.forces), tol: stored.tolerances } };
    let design = shooting.reconverge(&stored.design()).map_err(bad)?;
    let n = shooting.nominal(&design).map_err(bad)?;
    if !moved.is_empty() {
        shooting.check(&n).map_err(bad)?;
    }
    Ok(n)
}

/// A campaign's nominal as it is flown: loaded or designed, with the
/// scenario's moved maneuvers ([`Scenario::moved_maneuvers`]), converged on
/// the ephemeris tabulated over the phase ([`Campaign::flown_nominal`]).
pub struct FlownNominal {
    nominal: Nominal,
    eph: ChebyshevEphemeris<ChosenEphemeris>,
    /// The scenario it was made for, less what does not make a nominal.
    made_for: serde_json::Value,
}

impl FlownNominal {
    /// The nominal.
    pub fn nominal(&self) -> &Nominal {
        &self.nominal
    }

    /// The tabulated ephemeris it was converged on.
    pub fn ephemeris(&self) -> &dyn Ephemeris {
        &self.eph
    }

    /// What of `s` makes the nominal: its source, ephemeris and maneuver epochs.
    fn key(s: &Scenario) -> serde_json::Value {
        serde_json::json!([s.nominal, s.tour, s.timeline.maneuver_epochs, s.ephemeris])
    }
}

impl Campaign {
    /// Validate `scenario`, load its nominal, build a plan per law.
    pub fn new(scenario: Scenario) -> Result<Campaign, CampaignError> {
        let flown = Campaign::flown_nominal(&scenario)?;
        Campaign::on(scenario, flown)
    }

    /// The nominal `scenario` flies: its stored nominal or its tour
    /// designed, each maneuver of `timeline.maneuver_epochs` moved and the
    /// nominal designed again from the stored one (its Δv the one that
    /// keeps the flyby targets, within the tour's design limits), on the
    /// ephemeris tabulated over the phase.
    pub fn flown_nominal(scenario: &Scenario) -> Result<FlownNominal, CampaignError> {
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
            scenario,
        };
        Ok(Campaign { manifest, schedule, nominal, plans, end_state, eph, design: Design::Random, fallbacks_told: AtomicU64::new(0) })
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

    /// The nominal flown (re-converged on the campaign's ephemeris).
    pub fn nominal(&self) -> &Nominal {
        &self.nominal
    }

    /// The plan flown with `law`.
    pub fn plan(&self, law: Law) -> Option<&Plan> {
        self.plans.iter().find(|(l, _, _)| *l == law).map(|(_, p, _)| p)
    }

    /// Samples of part `p`.
    pub fn part_samples(&self, p: u64) -> std::ops::Range<u64> {
        self.manifest.part_samples(p)
    }

    fn setup<'a>(&'a self, law: Law, plan: &'a Plan, plan_id: u32) -> Setup<'a> {
        Setup {
            guidance_passes: self.manifest.scenario.guidance.passes_for(law),
            tg_solve: self.manifest.scenario.guidance.tg_solve,
            plan_id,
            nominal: &self.nominal,
            plan,
            prop: Propagator { dynamics: Dynamics::new(&self.eph, self.nominal.forces), tol: self.nominal.tolerances },
            ephemeris: &self.eph as &dyn Ephemeris,
            errors: self.manifest.scenario.errors(),
            end_state: self.end_state,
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
        let k = self.manifest.tcms;
        let nf = self.manifest.flybys.len();
        let mut out = Vec::with_capacity(self.plans.len());
        for ((law, plan, id), link) in self.plans.iter().zip(links.iter_mut()) {
            out.push(match self.fly_one(*law, plan, *id, link.as_mut(), i, &draws)? {
                Ok(r) => Record {
                    sample: i,
                    law: *law,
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
                },
                Err(e) => Record {
                    sample: i,
                    law: *law,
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
                },
            });
        }
        Ok(out)
    }

    /// Fly one sample. If the link itself failed (not a refusal): restart
    /// it and fly the sample again, up to [`RESTARTS`] times (a flight
    /// process lost twice in one sample is not a reason to lose the
    /// sample; one lost every time is); a restart lost while starting is
    /// retried within the same count; if none can start, the campaign
    /// fails with the link's error.
    fn fly_one(
        &self,
        law: Law,
        plan: &Plan,
        plan_id: u32,
        link: &mut dyn FlightLink,
        i: u64,
        draws: &Draws,
    ) -> Result<Result<SampleResult, SampleError>, CampaignError> {
        let setup = self.setup(law, plan, plan_id);
        let mut result = setup.fly(link, i, draws);
        for attempt in 1..=RESTARTS {
            let Err(SampleError::Link(LinkError::Link(why))) = &result else { break };
            match link.restart() {
                Ok(()) => {
                    eprintln!("sample {i}: {why}; flight software restarted, flying the sample again (attempt {attempt} of {RESTARTS})");
                    result = setup.fly(link, i, draws);
                }
                // A flight process lost while starting: start another.
                Err(e) if attempt < RESTARTS => eprintln!("sample {i}: {why}; the restart failed ({e}), starting again"),
                Err(e) => return Err(CampaignError::Link(format!("sample {i}: {why} ({e})"))),
            }
        }
        if let Ok(r) = &result {
            for (k, g) in r.guidance.iter().enumerate() {
                if let TcmGuidance::FellBack(why) = g {
                    match self.fallbacks_told.fetch_add(1, Ordering::Relaxed) {
                        n if n < FALLBACKS_LISTED => {
                            eprintln!("sample {i}, TCM {} ({}): {why}; flown on the nominal rows", k + 1, law.name())
                        }
                        FALLBACKS_LISTED => eprintln!(
                            "more TCMs fall back to the nominal rows: the summary counts them (\"fall-backs\"), they are not listed"
                        ),
                        _ => {}
                    }
                }
            }
        }
        Ok(result)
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
        // The nominal as flown (re-converged on the campaign's ephemeris).
        let nominal = serde_json::to_string_pretty(&self.nominal).unwrap_or_default();
        write_atomic(&dir.join("nominal.json"), nominal.as_bytes())?;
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

/// The state of a campaign directory's parts ([`Manifest::status`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartsStatus {
    /// Parts stored complete, of this campaign.
    pub done: Vec<u64>,
    /// Parts not stored (or stored by another campaign, or unreadable).
    pub missing: Vec<u64>,
    /// Of the parts not stored, those whose file is there but unreadable
    /// or another campaign's: (part, why).
    pub corrupt: Vec<(u64, String)>,
    /// Of the parts not stored, those of this campaign at another sample
    /// count (the last part before it grew): (part, the range it holds).
    /// The next run flies them again.
    pub outdated: Vec<(u64, String)>,
    /// Temporaries of a writer that did not finish: (part, file). A rerun
    /// of the part's shard removes them.
    pub stale: Vec<(u64, PathBuf)>,
    /// Temporaries of the campaign's own files (`campaign.json`,
    /// `summary.json`, the report) whose writer did not finish; the files
    /// themselves are whole (they are renamed into place).
    pub stale_files: Vec<PathBuf>,
}

/// What a part's file holds.
enum PartFile {
    /// This campaign's part, complete.
    Done,
    /// No file.
    Absent,
    /// This campaign's part at another sample count: the range it holds.
    Outdated(String),
    /// Unreadable, or another campaign's: why.
    Foreign(String),
}

/// The temporaries a writer of the part file `path` left (`.NAME.tmp-PID`).
fn leftovers(path: &Path) -> Vec<PathBuf> {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else { return Vec::new() };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let entries = std::fs::read_dir(dir).into_iter().flatten().flatten();
    entries.filter(|e| e.file_name().to_string_lossy().starts_with(&prefix)).map(|e| e.path()).collect()
}

/// Remove the temporaries a killed run left for the part file `path`
/// (only this part's: other shards may be writing theirs).
fn remove_leftovers(path: &Path) {
    for t in leftovers(path) {
        let _ = std::fs::remove_file(t);
    }
}

/// Restarts of the flight software for one sample before it is recorded
/// as failed by its link's error. A flight software that crashes on a
/// sample does so every time, and is told by 8 failures as well as by 2;
/// a process lost to something outside (a kill, the machine) may be lost
/// again within the same sample when such losses come about as often as
/// samples end (measured: `faults kill-flight`, a loss every 0.4 s, lost
/// up to 7 times in one sample of 400).
pub const RESTARTS: u32 = 8;

/// `dir/samples/part-NNNNN.parquet`.
pub fn part_path(dir: &Path, p: u64) -> PathBuf {
    dir.join("samples").join(format!("part-{p:05}.parquet"))
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CampaignError + '_ {
    move |source| CampaignError::Io { path: path.to_path_buf(), source }
}

impl Manifest {
    /// The record layout.
    pub fn layout(&self) -> Layout {
        Layout { tcms: self.tcms, flybys: self.flybys.iter().map(|f| f.label.clone()).collect(), history: self.history.len() }
    }

    /// Samples of part `p`.
    pub fn part_samples(&self, p: u64) -> std::ops::Range<u64> {
        let s = &self.scenario;
        (p * s.part_size).min(s.samples)..((p + 1) * s.part_size).min(s.samples)
    }

    /// Write `dir/campaign.json`, or check that the one there is ours.
    fn write_or_check(&self, dir: &Path) -> Result<(), CampaignError> {
        let path = dir.join("campaign.json");
        if dir.exists() && !dir.is_dir() {
            return Err(CampaignError::NotADirectory(dir.to_path_buf()));
        }
        if path.exists() {
            let found = Manifest::load(dir)?;
            if found.fingerprint != self.fingerprint {
                let mut differs = Vec::new();
                let json = |s: &Scenario| serde_json::to_value(s).unwrap_or_default();
                differences(&json(&found.scenario), &json(&self.scenario), "", &mut differs);
                differs.retain(|d| !d.starts_with("samples:"));
                if differs.is_empty() {
                    differs.push("the nominal or the build (the scenarios are the same)".into());
                }
                return Err(CampaignError::Mismatch {
                    dir: dir.to_path_buf(),
                    found: found.fingerprint,
                    expected: self.fingerprint.clone(),
                    differs,
                });
            }
            if found == *self {
                return Ok(());
            }
            // The same campaign with another sample count: its parts stay,
            // the last one is flown again if its range changed.
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        write_atomic(&path, text.as_bytes())
    }

    /// Read `dir/campaign.json`.
    pub fn load(dir: &Path) -> Result<Manifest, CampaignError> {
        let path = dir.join("campaign.json");
        if !path.exists() {
            return Err(CampaignError::NotACampaign(dir.to_path_buf()));
        }
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        serde_json::from_str(&text)
            .map_err(|e| CampaignError::Io { path: path.clone(), source: std::io::Error::new(std::io::ErrorKind::InvalidData, e) })
    }

    /// What the file of part `p` holds, from its metadata alone.
    fn part_file(&self, path: &Path, p: u64) -> PartFile {
        if !path.exists() {
            return PartFile::Absent;
        }
        let kv = match read_metadata(path) {
            Ok(kv) => kv,
            Err(e) => return PartFile::Foreign(e.to_string()),
        };
        let value = |key: &str| kv.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
        if value("campaign") != Some(self.fingerprint.as_str()) || value("part") != Some(p.to_string().as_str()) {
            return PartFile::Foreign("a part of another campaign, or of another part number".into());
        }
        match value("samples") {
            Some(r) if r == range_text(&self.part_samples(p)) => PartFile::Done,
            stored => PartFile::Outdated(stored.unwrap_or("no sample range").to_string()),
        }
    }

    /// A part file is complete, belongs to this campaign and holds the
    /// part's samples.
    fn part_done(&self, path: &Path, p: u64) -> bool {
        matches!(self.part_file(path, p), PartFile::Done)
    }

    /// Every record of the campaign stored in `dir`, in (sample, law)
    /// order; an error if a part is missing or foreign.
    pub fn read_all(&self, dir: &Path) -> Result<Vec<Record>, CampaignError> {
        let missing: Vec<u64> = (0..self.parts).filter(|&p| !part_path(dir, p).exists()).collect();
        if let Some(&first) = missing.first() {
            return Err(CampaignError::Incomplete { dir: dir.to_path_buf(), missing: missing.len(), parts: self.parts, first });
        }
        let layout = self.layout();
        let mut all = Vec::new();
        for p in 0..self.parts {
            let path = part_path(dir, p);
            // A part that exists but is not ours (or not parquet) is named.
            let kv = read_metadata(&path)?;
            let value = |key: &str| kv.iter().find(|(k, _)| k == key).map_or(String::new(), |(_, v)| v.clone());
            if value("campaign") != self.fingerprint || value("part") != p.to_string() {
                return Err(CampaignError::Mismatch {
                    dir: path,
                    found: format!("{} part {}", value("campaign"), value("part")),
                    expected: self.fingerprint.clone(),
                    differs: Vec::new(),
                });
            }
            all.extend(read_part(&path, &layout)?.into_iter().map(|r| (p, r)));
        }
        self.check_samples(dir, &all)?;
        let mut all: Vec<Record> = all.into_iter().map(|(_, r)| r).collect();
        all.sort_by_key(|r| (r.sample, r.law));
        Ok(all)
    }

    /// Every (sample, law) of the campaign is stored exactly once, in its
    /// own part; `records` are (part, record).
    fn check_samples(&self, dir: &Path, records: &[(u64, Record)]) -> Result<(), CampaignError> {
        let s = &self.scenario;
        let laws = &s.laws;
        let mut seen: Vec<Vec<u64>> = vec![Vec::new(); (s.samples as usize) * laws.len()];
        for (p, r) in records {
            let slot = laws.iter().position(|l| *l == r.law).filter(|_| r.sample < s.samples);
            let Some(l) = slot else {
                return Err(CampaignError::ForeignSample { path: part_path(dir, *p), sample: r.sample, law: r.law.name() });
            };
            if let Some(v) = seen.get_mut(r.sample as usize * laws.len() + l) {
                v.push(*p);
            }
        }
        for (j, parts) in seen.into_iter().enumerate() {
            let (sample, law) = ((j / laws.len()) as u64, laws.get(j % laws.len()).copied().map_or("?", Law::name));
            let part = sample / s.part_size;
            match parts.as_slice() {
                [q] if *q == part => {}
                [] => return Err(CampaignError::MissingSample { dir: dir.to_path_buf(), sample, law, part }),
                _ => return Err(CampaignError::DuplicateSample { dir: dir.to_path_buf(), sample, law, count: parts.len(), parts, part }),
            }
        }
        Ok(())
    }

    /// Which parts of the campaign in `dir` are done, missing, or have a
    /// temporary left by a killed writer (stale).
    pub fn status(&self, dir: &Path) -> PartsStatus {
        let mut st = PartsStatus::default();
        for p in 0..self.parts {
            let path = part_path(dir, p);
            match self.part_file(&path, p) {
                PartFile::Done => st.done.push(p),
                other => {
                    st.missing.push(p);
                    match other {
                        PartFile::Foreign(why) => st.corrupt.push((p, why)),
                        PartFile::Outdated(stored) => st.outdated.push((p, stored)),
                        _ => {}
                    }
                }
            }
            st.stale.extend(leftovers(&path).into_iter().map(|t| (p, t)));
        }
        let temporary = |e: &std::fs::DirEntry| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with('.') && name.contains(".tmp-")
        };
        let mut own: Vec<PathBuf> = std::fs::read_dir(dir).into_iter().flatten().flatten().filter(temporary).map(|e| e.path()).collect();
        own.sort();
        st.stale_files = own;
        st
    }
}

/// Write `bytes` to `path` through a fsync'd temporary and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CampaignError> {
    use std::io::Write;
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{}.tmp-{}", path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(), std::process::id()));
    let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}
