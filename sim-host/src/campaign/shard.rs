//! One slice of a campaign: shard `K` of `N` flies the parts `p ≡ K (mod N)`.

use super::error::CampaignError;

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
