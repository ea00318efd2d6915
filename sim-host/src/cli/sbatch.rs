//! `sim-host campaign --emit-sbatch`: the campaign as a Slurm job array,
//! one task per shard, written as a batch script that is the whole
//! description of the run.

use crate::cli::error::write;
use crate::cli::Error;
use sim_host::campaign::scenario::Scenario;
use sim_host::links::LinkSpec;
use sim_host::physics::choice::Source;
use std::path::Path;

/// What `--emit-sbatch` needs besides the scenario.
pub struct SbatchJob<'a> {
    pub scenario: Option<&'a Path>,
    pub tasks: u64,
    pub threads: usize,
    pub time: &'a str,
    pub mem: &'a str,
    pub partition: Option<&'a str>,
    pub out: &'a Path,
    pub link: &'a LinkSpec,
}

/// Write a Slurm batch script that flies the campaign `sc` as a job array
/// of `job.tasks` tasks, task K running shard K/N into `job.out`; the task
/// that stores the last part writes the summary. Paths are made absolute
/// (a task runs where Slurm starts it) and every scenario override is
/// spelled out, so the script is the whole description of the run.
pub fn emit_sbatch_script(sc: &Scenario, job: &SbatchJob, file: &Path) -> Result<(), Error> {
    let abs = |p: &Path| std::path::absolute(p).map_err(|source| Error::Read { path: p.to_path_buf(), source });
    let exe = std::env::current_exe().map_err(|e| Error::Refused(format!("the sim-host executable: {e}")))?;
    let out = abs(job.out)?;
    let logs = out.join("slurm");
    std::fs::create_dir_all(&logs).map_err(|source| Error::Write { path: logs.clone(), source })?;
    let quote = |s: &str| format!("'{}'", s.replace('\'', "'\\''"));
    let path_arg = |p: &Path| quote(&p.to_string_lossy());
    let laws: Vec<&str> = sc.laws.iter().map(|&l| l.name()).collect();
    let mut cmd = vec![path_arg(&exe), "campaign".into()];
    if let Some(p) = job.scenario {
        cmd.extend(["--scenario".into(), path_arg(&abs(p)?)]);
    }
    cmd.extend(["--samples".into(), sc.samples.to_string(), "--seed".into(), sc.seed.to_string()]);
    cmd.extend(["--laws".into(), laws.join(","), "--nav".into(), sc.nav.name().into()]);
    cmd.extend(["--recentre-passes".into(), sc.filter.recentre_passes.to_string(), "--out".into(), path_arg(&out)]);
    let guidance = format!("tg={},dg={}", sc.guidance.tg.name(), sc.guidance.dg.name());
    cmd.extend(["--guidance".into(), guidance, "--guidance-passes".into(), sc.guidance.passes.to_string()]);
    cmd.extend(["--shard".into(), format!("/{}", job.tasks), "--threads".into(), "\"${SLURM_CPUS_PER_TASK}\"".into()]);
    cmd.extend(["--link".into(), quote(&job.link.to_string())]);
    for (flag, source) in [("--planets", &sc.ephemeris.planets), ("--moons", &sc.ephemeris.moons)] {
        let arg = match source {
            Source::Embedded => "embedded".into(),
            Source::Spk(p) => path_arg(&abs(Path::new(p))?),
        };
        cmd.extend([flag.into(), arg]);
    }
    if let Some(em) = &sc.earth_moon {
        cmd.extend(["--design".into(), path_arg(&abs(Path::new(&em.design))?), "--transfer".into(), em.transfer.to_string()]);
    }
    let partition = job.partition.map_or(String::new(), |p| format!("#SBATCH --partition={p}\n"));
    let script = format!(
        "#!/bin/bash\n\
         # Campaign {name}: {samples} samples x {nlaws} laws, seed {seed}, as a Slurm job array\n\
         # of {n} tasks; task K flies shard K/{n} (the parts p = K mod {n}) into\n\
         # {out}.\n\
         # Submit:   sbatch {file}\n\
         # A task that was cancelled or failed is flown again by resubmitting its index\n\
         # (sbatch --array=K {file}); finished parts are skipped. The task that stores\n\
         # the last part writes summary.json; else: sim-host merge {out}.\n\
         # Progress: sim-host status {out} --shards {n}\n\
         #SBATCH --job-name=gc-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task={threads}\n\
         #SBATCH --mem={mem}\n\
         #SBATCH --time={time}\n\
         {partition}\
         #SBATCH --output={logs}/%A_%a.log\n\
         #SBATCH --open-mode=append\n\
         set -euo pipefail\n\
         exec {cmd}\n",
        name = sc.name.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' }).collect::<String>(),
        samples = sc.samples,
        nlaws = sc.laws.len(),
        seed = sc.seed,
        n = job.tasks,
        last = job.tasks.saturating_sub(1),
        out = out.display(),
        file = file.display(),
        threads = job.threads.max(1),
        mem = job.mem,
        time = job.time,
        logs = logs.display(),
        cmd = cmd.join(" "),
    );
    write(file, script)?;
    eprintln!("wrote {}: {} array tasks; submit with: sbatch {}", file.display(), job.tasks, file.display());
    Ok(())
}
