//! A campaign directory on disk: its manifest (`campaign.json`), the
//! state of its parts, and the atomic writes that keep them whole.

use super::error::{io_err, CampaignError};
use crate::campaign::scenario::Scenario;
use crate::campaign::store::{read_metadata, read_part, Layout, Record};
use crate::tour::uplink::Law;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A campaign's description, stored beside its parts as `campaign.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Fingerprint of the scenario and nominal.
    pub fingerprint: String,
    /// The scenario, as run.
    pub scenario: Scenario,
    /// The ephemeris flown on, as [`crate::physics::ephemeris::Ephemeris::describe`] says it.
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
    /// The Earth–Moon kind: the transfer flown and its nominal arrival
    /// (absent for the tour).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arrival: Option<ArrivalRow>,
    /// The low-thrust kind: the transfer flown and its deterministic
    /// propellant (absent for the other kinds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub propellant: Option<PropellantRow>,
}

/// The low-thrust transfer a campaign flies, as designed and as flown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PropellantRow {
    /// Departure, TDB.
    pub departure_tdb: String,
    /// Arrival (the rendezvous), TDB.
    pub arrival_tdb: String,
    /// Time of flight, days.
    pub time_of_flight_d: f64,
    /// The design's electric propellant, kg.
    pub design_kg: f64,
    /// The cold gas of the nominal impulses (the re-aim at each TCM of
    /// the nominal as flown), kg.
    pub impulses_kg: f64,
    /// The deterministic propellant: the two, kg.
    pub deterministic_kg: f64,
    /// The TCMs' cold-gas specific impulse, s.
    pub cold_gas_isp_s: f64,
    /// The rms velocity error the process noise adds in flight along the
    /// design, m/s (its white limit, METHODS §10.6): what the TCMs must
    /// remove whatever the navigation.
    #[serde(default)]
    pub noise_velocity_rms_mps: f64,
    /// That velocity's cold gas from the departure mass, kg: the order of
    /// the stochastic propellant's floor.
    #[serde(default)]
    pub noise_floor_kg: f64,
}

/// The transfer an Earth–Moon campaign flies, as designed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArrivalRow {
    /// Its number in the design (from 1, cheapest first).
    pub transfer: usize,
    /// The SMIM's epoch (the departure from the LLO), TDB.
    pub departure_tdb: String,
    /// The nominal arrival on the quasi-halo, TDB.
    pub arrival_tdb: String,
    /// Time of flight, days.
    pub time_of_flight_d: f64,
    /// The nominal SMIM, m/s.
    pub smim_mps: f64,
    /// The nominal HIM, m/s.
    pub him_mps: f64,
    /// The nominal TCM impulses (the integrated approach's), m/s.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub impulses_mps: Vec<f64>,
    /// The arrival's allowed distance from the quasi-halo, km.
    pub within_km: f64,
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
pub(super) fn remove_leftovers(path: &Path) {
    for t in leftovers(path) {
        let _ = std::fs::remove_file(t);
    }
}

/// `dir/samples/part-NNNNN.parquet`.
pub fn part_path(dir: &Path, p: u64) -> PathBuf {
    dir.join("samples").join(format!("part-{p:05}.parquet"))
}

impl Manifest {
    /// The record layout.
    pub fn layout(&self) -> Layout {
        Layout {
            tcms: self.tcms,
            flybys: self.flybys.iter().map(|f| f.label.clone()).collect(),
            history: self.history.len(),
            arrival: self.arrival.is_some(),
            propellant: self.propellant.is_some(),
        }
    }

    /// Samples of part `p`.
    pub fn part_samples(&self, p: u64) -> std::ops::Range<u64> {
        let s = &self.scenario;
        (p * s.part_size).min(s.samples)..((p + 1) * s.part_size).min(s.samples)
    }

    /// Write `dir/campaign.json`, or check that the one there is ours.
    pub(super) fn write_or_check(&self, dir: &Path) -> Result<(), CampaignError> {
        let path = dir.join("campaign.json");
        if dir.exists() && !dir.is_dir() {
            return Err(CampaignError::NotADirectory(dir.to_path_buf()));
        }
        if path.exists() {
            let found = Manifest::load(dir)?;
            if found.fingerprint != self.fingerprint {
                let mut differs = scenario_differences(&found.scenario, &self.scenario);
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
        std::fs::create_dir_all(dir).map_err(|source| CampaignError::CreateDir { dir: dir.to_path_buf(), source })?;
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        write_atomic(&path, text.as_bytes())
    }

    /// Before any design: refuse `dir` when its `campaign.json` holds
    /// another scenario (the sample count aside, which a campaign grows
    /// by), naming the settings that differ. The same scenario on another
    /// nominal or build is found by `Manifest::write_or_check` once the
    /// fingerprint is known.
    pub fn check_scenario(dir: &Path, scenario: &Scenario) -> Result<(), CampaignError> {
        if !dir.join("campaign.json").is_file() {
            return Ok(());
        }
        let found = Manifest::load(dir)?;
        let differs = scenario_differences(&found.scenario, scenario);
        if differs.is_empty() {
            return Ok(());
        }
        Err(CampaignError::OtherScenario { dir: dir.to_path_buf(), found: found.fingerprint, differs })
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
    pub(super) fn part_done(&self, path: &Path, p: u64) -> bool {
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

    /// How many of this campaign's parts are stored whole in `dir`, from
    /// the files there (not probed part by part: it costs what is stored,
    /// whatever the campaign's size).
    pub fn stored_parts(&self, dir: &Path) -> usize {
        let part = |e: &std::fs::DirEntry| {
            let name = e.file_name();
            let p = name.to_string_lossy().strip_prefix("part-")?.strip_suffix(".parquet")?.parse::<u64>().ok()?;
            // Only a name part_path gives, and a part whose file is whole.
            (p < self.parts && e.path() == part_path(dir, p) && self.part_done(&e.path(), p)).then_some(p)
        };
        std::fs::read_dir(dir.join("samples")).into_iter().flatten().flatten().filter_map(|e| part(&e)).count()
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

/// The settings in which two scenarios differ, "key: stored → this
/// one's", the sample count aside.
fn scenario_differences(stored: &Scenario, ours: &Scenario) -> Vec<String> {
    let json = |s: &Scenario| serde_json::to_value(s).unwrap_or_default();
    let mut differs = Vec::new();
    differences(&json(stored), &json(ours), "", &mut differs);
    differs.retain(|d| !d.starts_with("samples:"));
    differs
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
pub(super) fn range_text(r: &std::ops::Range<u64>) -> String {
    format!("{}..{}", r.start, r.end)
}
