//! Why a campaign could not run or merge.

use crate::campaign::scenario::ScenarioError;
use crate::campaign::store::StoreError;
use crate::links::{LinkError, OpenError};
use crate::physics::choice::ChoiceError;
use crate::tour::uplink::UplinkError;
use std::path::{Path, PathBuf};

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
    /// An Earth–Moon campaign's transfer could not be opened or prepared:
    /// the `[earth_moon]` key at fault.
    #[error("earth_moon.{key}: {message}")]
    EarthMoon {
        /// The key (`scenario`, `design`, `transfer`, …).
        key: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A low-thrust campaign's design or process noise, named by its
    /// `[low_thrust]` key.
    #[error("low_thrust.{key}: {message}")]
    LowThrust {
        /// The key (`scenario`, `design`, `process_noise`, …).
        key: &'static str,
        /// What is wrong.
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
    /// The output directory holds a campaign of another scenario (found
    /// before the design).
    #[error("{dir} holds a campaign of another scenario ({found}){}: choose another --out", differs_text(.differs))]
    OtherScenario {
        /// Directory.
        dir: PathBuf,
        /// Its fingerprint.
        found: String,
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
    /// A stop was requested ([`crate::campaign::interrupt`]): the part in flight was
    /// dropped, the parts stored before it are kept.
    #[error("interrupted")]
    Interrupted,
    /// `--shard /N` without the scheduler's index.
    #[error("shard {0}: \"/N\" takes K from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX, and neither is set; give K/N")]
    ShardIndexUnset(String),
    /// A directory argument that is not a campaign's.
    #[error("{0} is not a campaign directory: it has no campaign.json (`sim-host campaign --out DIR` makes one)")]
    NotACampaign(PathBuf),
    /// The output directory could not be made.
    #[error("cannot create the campaign directory {dir}: {source}")]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Another run holds the directory ([`super::DirLock`]).
    #[error("{dir} is in use by another campaign run{}; wait for it, or choose another --out", holders_text(.holders))]
    Locked {
        /// The directory.
        dir: PathBuf,
        /// The holders' pids, as their lock files name them.
        holders: Vec<u32>,
    },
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
    Link(#[from] OpenError),
    /// The flight software was lost in a sample and could not be restarted.
    #[error("flight link: sample {sample}: {why} ({restart})")]
    Lost {
        /// The sample.
        sample: u64,
        /// How it was lost.
        why: String,
        /// Why the last restart failed.
        restart: LinkError,
    },
    /// The thread pool.
    #[error("threads: {0}")]
    Threads(String),
}

/// The map of an I/O error on `path` to [`CampaignError::Io`].
pub(super) fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CampaignError + '_ {
    move |source| CampaignError::Io { path: path.to_path_buf(), source }
}

/// ` (pid 12, 13)`, or nothing when no lock file names its holder.
fn holders_text(pids: &[u32]) -> String {
    match pids {
        [] => String::new(),
        [one] => format!(" (pid {one})"),
        many => format!(" (pids {})", many.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// `; they differ in …`, the manifests' differences in a clash, or nothing.
fn differs_text(differs: &[String]) -> String {
    if differs.is_empty() {
        String::new()
    } else {
        format!("; they differ in {}", differs.join(", "))
    }
}
