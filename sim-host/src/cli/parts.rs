//! The commands on a campaign directory: `status` (which parts are done,
//! missing or stale), `merge` (summary.json and report.html from the
//! parts) and `report` (report.html again).

use crate::cli::args::at_least_one;
use crate::cli::fly::{counted, merge};
use crate::cli::Error;
use sim_host::campaign::summary::Summary;
use sim_host::campaign::{report, Manifest};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Dir {
    /// The campaign's --out directory.
    dir: PathBuf,
}

#[derive(clap::Args)]
pub struct StatusArgs {
    /// The campaign's --out directory.
    dir: PathBuf,
    /// Map the parts to the shards of a K/N run.
    #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
    shards: Option<u64>,
}

/// `status`: exit status 0 when every part is done, 3 when some are not.
pub fn status(args: StatusArgs) -> Result<ExitCode, Error> {
    let StatusArgs { dir, shards } = args;
    let m = Manifest::load(&dir)?;
    let st = m.status(&dir);
    println!(
        "{}: campaign {} ({}), {} of {}: {} done, {} missing ({} of them corrupt, {} outdated), {} stale temporaries",
        dir.display(),
        m.scenario.name,
        m.fingerprint,
        counted(m.parts, "part"),
        counted(m.scenario.part_size, "sample"),
        st.done.len(),
        st.missing.len(),
        st.corrupt.len(),
        st.outdated.len(),
        st.stale.len() + st.stale_files.len()
    );
    if let Some(n) = shards {
        for k in 0..n {
            let mine = |v: &[u64]| v.iter().filter(|&&p| p % n == k).count();
            let stale = st.stale.iter().filter(|(p, _)| p % n == k).count();
            let state = match (mine(&st.done), mine(&st.missing), stale) {
                (0, 0, _) => "empty",
                (_, 0, _) => "done",
                (_, _, 0) => "missing",
                _ => "stale",
            };
            println!("shard {k}/{n}: {state} ({} of {} parts done)", mine(&st.done), mine(&st.done) + mine(&st.missing));
        }
    }
    for p in &st.missing {
        let samples = m.part_samples(*p);
        if let Some((_, why)) = st.corrupt.iter().find(|(q, _)| q == p) {
            println!("part {p}: corrupt (samples {samples:?}): {why}");
        } else if let Some((_, stored)) = st.outdated.iter().find(|(q, _)| q == p) {
            println!("part {p}: outdated (holds samples {stored}, the part is now {samples:?}; the next run flies it again)");
        } else {
            println!("part {p}: missing (samples {samples:?})");
        }
    }
    for (p, t) in &st.stale {
        println!("part {p}: stale temporary {}", t.display());
    }
    for t in &st.stale_files {
        println!("stale temporary {} (its file is whole; remove it)", t.display());
    }
    Ok(if st.missing.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(3) })
}

/// `merge`: the parts into summary.json and report.html.
pub fn merge_dir(args: Dir) -> Result<(), Error> {
    let m = Manifest::load(&args.dir)?;
    Ok(merge(&m, &args.dir)?)
}

/// `report`: report.html again from the parts.
pub fn report(args: Dir) -> Result<(), Error> {
    let dir = args.dir;
    let m = Manifest::load(&dir)?;
    let records = m.read_all(&dir)?;
    report::write(&dir, &Summary::of(&m, &records), &records, false)?;
    eprintln!("wrote {}", dir.join("report.html").display());
    Ok(())
}
