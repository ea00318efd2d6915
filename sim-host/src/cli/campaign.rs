//! `sim-host campaign`: a Monte Carlo navigation campaign of a scenario,
//! with the command line's overrides, flown (or written as a Slurm job
//! array) into a directory its shards share.

use crate::cli::args::{at_least_one, guidance_mode, LinkArgs, RunArgs, ScenarioArgs, ScenarioFile, TransferArgs};
use crate::cli::fly::{announce, fly_parts, merge, Flight};
use crate::cli::sbatch::{emit_sbatch_script, SbatchJob};
use crate::cli::Error;
use sim_host::campaign::scenario::NavMode;
use sim_host::campaign::{Campaign, CampaignError, DirLock, Manifest, Shard};
use sim_host::ground::guidance::TgSolve;
use sim_host::tour::uplink::{FreeTimes, Law};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Samples per law (overrides the scenario's; the reference
    /// scenario's: 1000).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
    samples: Option<u64>,
    /// Campaign seed (overrides the scenario's; the reference
    /// scenario's: 20300901).
    #[arg(long)]
    seed: Option<u64>,
    /// Laws to fly, e.g. tg,dg (overrides the scenario).
    #[arg(long, value_enum, value_delimiter = ',')]
    laws: Option<Vec<Law>>,
    /// Navigation: the OD surrogate, or the on-board filter fed by
    /// simulated tracking (overrides the scenario).
    #[arg(long, value_enum)]
    nav: Option<NavMode>,
    /// With the filter: ground re-centring passes per OD arc, 0 for
    /// the plan's nominal chain (overrides filter.recentre_passes).
    #[arg(long, value_name = "N")]
    recentre_passes: Option<u32>,
    /// What the laws are linearised about: "nominal" (the plan's rows),
    /// "recentred" (the ground's guidance update about a reference
    /// through the navigation solution at each cut-off), or per law,
    /// "tg=recentred,dg=nominal" (overrides [guidance]).
    #[arg(long, value_name = "MODE", value_parser = guidance_mode)]
    guidance: Option<String>,
    /// With re-centred guidance: the ground's passes per TCM, 1 to 8
    /// (overrides guidance.passes).
    #[arg(long, value_name = "N")]
    guidance_passes: Option<u32>,
    /// With re-centred TG: the ground's solve, the single-shooting
    /// passes or multiple shooting across the flybys (overrides
    /// guidance.tg_solve; default single).
    #[arg(long, value_enum)]
    tg_solve: Option<TgSolve>,
    /// TG's free target times: every flyby's C/A may fall within this many
    /// minutes of its nominal epoch (overrides guidance.free_time_min).
    #[arg(long, value_name = "MIN")]
    free_time_min: Option<f64>,
    #[command(flatten)]
    transfer: TransferArgs,
    #[command(flatten)]
    run: RunArgs,
    /// Run slice K of N ("K/N"; "/N" takes K from SLURM_ARRAY_TASK_ID,
    /// else JOB_COMPLETION_INDEX).
    #[arg(long)]
    shard: Option<String>,
    /// Instead of running: write a Slurm batch script that runs this
    /// campaign as a job array of N tasks (N from --shard, default 1),
    /// one task per shard, --threads CPUs each (default 1).
    #[arg(long, value_name = "FILE")]
    emit_sbatch: Option<PathBuf>,
    /// With --emit-sbatch: wall-time limit of one task.
    #[arg(long, default_value = "01:00:00")]
    sbatch_time: String,
    /// With --emit-sbatch: memory of one task.
    #[arg(long, default_value = "2G")]
    sbatch_mem: String,
    /// With --emit-sbatch: the partition (default: the cluster's).
    #[arg(long)]
    sbatch_partition: Option<String>,
    /// Output directory, shared by all shards of a campaign (default:
    /// campaign-europa for the reference scenario, campaign-STEM for a
    /// scenario file STEM.toml).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    link: LinkArgs,
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    let out = args.out.clone().unwrap_or_else(|| ScenarioFile::default_out(args.scenario.file.as_ref(), "campaign"));
    let mut sc = args.scenario.load()?;
    sc.samples = args.samples.unwrap_or(sc.samples);
    sc.seed = args.seed.unwrap_or(sc.seed);
    if let Some(l) = args.laws {
        sc.laws = l;
    }
    sc.nav = args.nav.unwrap_or(sc.nav);
    sc.filter.recentre_passes = args.recentre_passes.unwrap_or(sc.filter.recentre_passes);
    if let Some(g) = &args.guidance {
        sc.guidance.set(g).map_err(Error::Refused)?;
    }
    sc.guidance.passes = args.guidance_passes.unwrap_or(sc.guidance.passes);
    sc.guidance.tg_solve = args.tg_solve.unwrap_or(sc.guidance.tg_solve);
    if let Some(min) = args.free_time_min {
        sc.guidance.free_time_min = FreeTimes::Every(min);
    }
    sc.check_passes()?;
    args.transfer.over(&mut sc)?;
    if let Some(file) = args.emit_sbatch {
        let tasks = match &args.shard {
            Some(s) => Shard::parse(s, Some("0"))?.count,
            None => 1,
        };
        let job = SbatchJob {
            scenario: args.scenario.file.as_ref().and_then(ScenarioFile::path),
            tasks,
            threads: args.run.threads.unwrap_or(1),
            time: &args.sbatch_time,
            mem: &args.sbatch_mem,
            partition: args.sbatch_partition.as_deref(),
            out: &out,
            link: &args.link.link,
        };
        emit_sbatch_script(&sc, &job, &file)?;
        return Ok(ExitCode::SUCCESS);
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s, Shard::index_from_env().as_deref())?,
        None => Shard::ALL,
    };
    let fly = Flight { threads: args.run.threads, out: &out, link: &args.link.link, options: args.link.options(), every: args.run.every() };
    // Before the design: the directory ours alone, and not another
    // scenario's campaign.
    let _lock = DirLock::acquire(&out, shard)?;
    Manifest::check_scenario(&out, &sc)?;
    let t0 = Instant::now();
    let campaign = Campaign::new(sc)?;
    announce(&campaign, shard, t0);
    if let Some(code) = fly_parts(&campaign, shard, &fly)? {
        return Ok(code);
    }
    match merge(&campaign.manifest, &out) {
        Ok(()) => {}
        Err(CampaignError::Incomplete { missing, parts, .. }) => {
            eprintln!("{missing} of {parts} parts are still to fly in other shards; then: sim-host merge {}", out.display());
        }
        Err(e) => return Err(e.into()),
    }
    Ok(ExitCode::SUCCESS)
}
