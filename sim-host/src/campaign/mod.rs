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
//! What a campaign flies is its mission kind's: the Jovian tour's nominal
//! and plans (`jovian`), or a designed Earth–Moon transfer
//! ([`earth_moon`]); the machinery here (draws, links and their restarts,
//! parts, shards) is the same for both.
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
mod jovian;
mod lock;
pub mod low_thrust;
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
use crate::campaign::low_thrust::FlownLowThrust;
use crate::campaign::sample::{Draws, SampleError, Uncertain};
use crate::campaign::scenario::Scenario;
use crate::campaign::store::{write_part, Layout, Record};
use crate::input::MissionKind;
pub use crate::links::{in_process, LinkFactory};
use crate::links::{FlightLink, LinkError};
use crate::navigation::tracking::Schedule;
use crate::tour::nominal::Nominal;
use crate::tour::uplink::Law;
use guidance_core::plan::Plan;
use jovian::Tour;
use rayon::prelude::*;
use std::path::Path;
use std::sync::atomic::AtomicU64;

pub use error::CampaignError;
pub use flown::FlownNominal;
pub use lock::DirLock;
pub(crate) use manifest::differences;
pub use manifest::{part_path, write_atomic, ArrivalRow, FlybyRow, HistoryEpoch, Manifest, PartsStatus, PropellantRow, TimelineRow};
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
    /// A designed low-thrust transfer, one plan per TCM.
    LowThrust(Box<FlownLowThrust>),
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
        if scenario.kind == MissionKind::LowThrust {
            let flown = FlownLowThrust::open(&scenario)?;
            return Ok(Campaign::of_low_thrust(scenario, flown));
        }
        let flown = Campaign::flown_nominal(&scenario)?;
        Campaign::on(scenario, flown)
    }

    /// The campaign of an Earth–Moon `scenario`: its transfer opened
    /// ([`FlownTransfer::open`]), DG's plan, one HIM arrival row in the
    /// manifest instead of flybys.
    fn earth_moon(scenario: Scenario) -> Result<Campaign, CampaignError> {
        let flown = FlownTransfer::open(&scenario)?;
        Ok(Campaign::of_transfer(scenario, flown))
    }

    /// The campaign of an Earth–Moon `scenario` flying `flown` (its
    /// transfer, or one the integrated approach moved).
    pub fn of_transfer(scenario: Scenario, flown: FlownTransfer) -> Campaign {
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
            propellant: None,
            scenario,
        };
        Campaign {
            manifest,
            schedule,
            plans: vec![(Law::Dg, plan, id)],
            kind: Kind::EarthMoon(Box::new(flown)),
            design: Design::Random,
            fallbacks_told: AtomicU64::new(0),
        }
    }

    /// The campaign of a low-thrust `scenario` flying `flown`: a DG plan
    /// per TCM (a worker holds a link for each), the propellant row in the
    /// manifest.
    pub fn of_low_thrust(scenario: Scenario, flown: FlownLowThrust) -> Campaign {
        let plans: Vec<(Law, Plan, u32)> = flown.flights.plans.iter().map(|p| (Law::Dg, p.clone(), p.id())).collect();
        let schedule = flown.flights.filter.as_ref().map(|(_, s)| s.clone());
        let mut ident = serde_json::to_vec(&Scenario { samples: 0, ..scenario.clone() }).unwrap_or_default();
        ident.extend(&flown.identity);
        for (_, _, id) in &plans {
            ident.extend(id.to_le_bytes());
        }
        let manifest = Manifest {
            fingerprint: fingerprint(&ident),
            ephemeris: flown.ephemeris(),
            design: None,
            tcms: plans.len(),
            timeline: flown.timeline(),
            flybys: Vec::new(),
            parts: scenario.samples.div_ceil(scenario.part_size),
            history: flown.history(),
            arrival: None,
            propellant: Some(flown.row.clone()),
            scenario,
        };
        Campaign {
            manifest,
            schedule,
            plans,
            kind: Kind::LowThrust(Box::new(flown)),
            design: Design::Random,
            fallbacks_told: AtomicU64::new(0),
        }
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
            Kind::EarthMoon(_) | Kind::LowThrust(_) => None,
        }
    }

    /// The deterministic maneuvers' Δv, m/s: the tour's maneuvers, or the
    /// Earth–Moon transfer's SMIM, nominal TCM impulses and HIM, or the
    /// low-thrust nominal's cold-gas impulses.
    pub fn deterministic_dv_mps(&self) -> Vec<f64> {
        match &self.kind {
            Kind::Tour(t) => t.nominal.maneuvers_dv_mps.clone(),
            Kind::EarthMoon(f) => [f.row.smim_mps].into_iter().chain(f.row.impulses_mps.iter().copied()).chain([f.row.him_mps]).collect(),
            Kind::LowThrust(f) => f.impulses_mps(),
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

    /// Fly sample `i` with every law, `links` in the order of the laws. A
    /// sample the physics or the flight software refuses is recorded as
    /// failed; a link that fails (a dead or hung flight process) and
    /// cannot restart stops the campaign with the link's error, naming
    /// the tick.
    pub fn fly(&self, links: &mut [Box<dyn FlightLink>], i: u64) -> Result<Vec<Record>, CampaignError> {
        let draws = self.draws(i);
        if let Kind::LowThrust(f) = &self.kind {
            // One flight through every TCM's link.
            let flown = self.with_restarts(links, i, |links| f.fly(links, i, &draws))?;
            return Ok(vec![flown.map_or_else(|e| Record::failed(i, Law::Dg, e.to_string(), &self.layout()), |s| f.record(Law::Dg, i, s))]);
        }
        let mut out = Vec::with_capacity(self.plans.len());
        for ((law, plan, id), link) in self.plans.iter().zip(links.iter_mut()) {
            let flown = match &self.kind {
                Kind::Tour(tour) => {
                    let setup = self.setup(tour, *law, plan, *id);
                    let result = self.with_restarts(core::slice::from_mut(link), i, |links| setup.fly(links[0].as_mut(), i, &draws))?;
                    if let Ok(r) = &result {
                        self.tell_fallbacks(*law, i, &r.guidance);
                    }
                    result.map(|r| Campaign::tour_record(*law, i, r))
                }
                Kind::EarthMoon(f) => self
                    .with_restarts(core::slice::from_mut(link), i, |links| f.fly(links[0].as_mut(), i, &draws))?
                    .map(|s| f.record(*law, i, s)),
                Kind::LowThrust(_) => continue,
            };
            out.push(flown.unwrap_or_else(|e| Record::failed(i, *law, e.to_string(), &self.layout())));
        }
        Ok(out)
    }

    /// Fly one sample with `fly` through `links`. If a link itself failed
    /// (not a refusal): restart them and fly the sample again, up to
    /// [`RESTARTS`] times (a flight process lost twice in one sample is not
    /// a reason to lose the sample; one lost every time is); a restart
    /// lost while starting is retried within the same count; if none can
    /// start, the campaign fails with the link's error.
    fn with_restarts<T>(
        &self,
        links: &mut [Box<dyn FlightLink>],
        i: u64,
        fly: impl Fn(&mut [Box<dyn FlightLink>]) -> Result<T, SampleError>,
    ) -> Result<Result<T, SampleError>, CampaignError> {
        let mut result = fly(links);
        for attempt in 1..=RESTARTS {
            let Err(SampleError::Link(LinkError::Link(why))) = &result else { break };
            match links.iter_mut().try_for_each(|l| l.restart()) {
                Ok(()) => {
                    eprintln!("sample {i}: {why}; flight software restarted, flying the sample again (attempt {attempt} of {RESTARTS})");
                    result = fly(links);
                }
                // A flight process lost while starting: start another.
                Err(e) if attempt < RESTARTS => eprintln!("sample {i}: {why}; the restart failed ({e}), starting again"),
                Err(restart) => return Err(CampaignError::Lost { sample: i, why: why.clone(), restart }),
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
        // The nominal as flown (the tour's re-converged on the campaign's
        // ephemeris), or the designed transfer.
        let (name, nominal) = match &self.kind {
            Kind::Tour(t) => ("nominal.json", serde_json::to_string_pretty(&t.nominal)),
            Kind::EarthMoon(f) => ("transfer.json", serde_json::to_string_pretty(&f.flights.transfer)),
            Kind::LowThrust(f) => ("impulses.json", serde_json::to_string_pretty(&f.flights.nominal.impulses())),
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
