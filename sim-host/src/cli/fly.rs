//! Flying a campaign's parts from the command line: the header lines,
//! the progress, the link made once, an interrupt that stops cleanly,
//! and the summary printed at the end.

use crate::cli::Error;
use sim_host::campaign::progress::Progress;
use sim_host::campaign::summary::Summary;
use sim_host::campaign::{interrupt, report, Campaign, CampaignError, Manifest, Shard};
use sim_host::links::{LinkOptions, LinkSpec};
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// How the parts are flown: threads, directory, link, progress cadence.
#[derive(Clone, Copy)]
pub struct Flight<'a> {
    pub threads: Option<usize>,
    pub out: &'a Path,
    pub link: &'a LinkSpec,
    pub options: LinkOptions,
    pub every: Duration,
}

/// `n` of `noun`, in the plural unless one: "1 part", "2 parts".
pub fn counted(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// The campaign's header lines: identity, size, ephemeris, timeline.
pub fn announce(campaign: &Campaign, shard: Shard, t0: Instant) {
    let m = &campaign.manifest;
    eprintln!(
        "campaign {} ({}): {} × {}, seed {}, {} of {}, shard {}/{}, prepared in {:.1} s",
        m.scenario.name,
        m.fingerprint,
        counted(m.scenario.samples, "sample"),
        counted(m.scenario.laws.len() as u64, "law"),
        m.scenario.seed,
        counted(m.parts, "part"),
        m.scenario.part_size,
        shard.index,
        shard.count,
        t0.elapsed().as_secs_f64()
    );
    eprintln!("  ephemeris: {}", m.ephemeris);
    if let Some(a) = &m.arrival {
        eprintln!(
            "  transfer {}: SMIM {} ({:.2} m/s), arrival {} after {:.2} d (HIM {:.2} m/s), within {} km of the quasi-halo",
            a.transfer, a.departure_tdb, a.smim_mps, a.arrival_tdb, a.time_of_flight_d, a.him_mps, a.within_km
        );
    }
    if let Some(p) = &m.propellant {
        eprintln!(
            "  low-thrust transfer: departure {}, rendezvous {} after {:.2} d; deterministic propellant {:.4} kg (design {:.4}, nominal impulses {:.5})",
            p.departure_tdb, p.arrival_tdb, p.time_of_flight_d, p.deterministic_kg, p.design_kg, p.impulses_kg
        );
    }
    if let Some(d) = &m.design {
        eprintln!("  samples: {d}");
    }
    for (k, t) in m.timeline.iter().enumerate() {
        eprintln!("  TCM {}: OD {} .. {}, TCM {} (before {})", k + 1, t.od_start_tdb, t.od_end_tdb, t.tcm_tdb, t.before);
    }
}

/// Fly the parts of `shard` not yet stored, with progress. After SIGINT
/// or SIGTERM, `Some` of the signal's exit status: the part in flight
/// dropped, what is stored said.
pub fn fly_parts(campaign: &Campaign, shard: Shard, fly: &Flight) -> Result<Option<ExitCode>, Error> {
    let m = &campaign.manifest;
    let Flight { threads, out, link, options, every } = *fly;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.unwrap_or(0)).build()?;
    let t1 = Instant::now();
    let first = m.scenario.laws.first().and_then(|&l| campaign.plan(l)).ok_or_else(|| Error::Refused("no law to fly".into()))?;
    let factory = link.factory(first, options)?;
    let progress = Progress::new("samples", campaign.shard_samples(shard), every);
    interrupt::install();
    let run = pool.install(|| campaign.run(out, shard, factory.as_ref(), &|failed| progress.add(failed)));
    progress.finish();
    let (flown, found) = match run {
        Err(CampaignError::Interrupted) => {
            eprintln!(
                "interrupted: {} of {} parts are stored in {} (the part in flight was dropped); the same command resumes from them",
                m.stored_parts(out),
                m.parts,
                out.display()
            );
            return Ok(Some(ExitCode::from(interrupt::exit_status())));
        }
        other => other?,
    };
    let secs = t1.elapsed().as_secs_f64();
    let n = campaign.shard_samples(shard);
    // Per sample as the progress line counts (every law flown), and per
    // flight (one law's).
    let laws = m.scenario.laws.len();
    eprintln!(
        "{} flown, {found} found done; {} × {} in {secs:.2} s on {} ({:.1} samples/s, {:.1} flights/s)",
        counted(flown, "part"),
        counted(n, "sample"),
        counted(laws as u64, "law"),
        counted(pool.current_num_threads() as u64, "thread"),
        n as f64 / secs,
        n as f64 * laws as f64 / secs
    );
    Ok(None)
}

/// The summary's headline table on stdout.
pub fn print_summary(s: &Summary) {
    println!("{}", report::text_table(s));
}

/// Merge the parts in `dir` into summary.json and report.html and print
/// the table ([`CampaignError::Incomplete`] while parts are missing).
pub fn merge(m: &Manifest, dir: &Path) -> Result<(), CampaignError> {
    let records = m.read_all(dir)?;
    let summary = Summary::of(m, &records);
    report::write(dir, &summary, &records, true)?;
    print_summary(&summary);
    eprintln!("wrote {} and {}", dir.join("summary.json").display(), dir.join("report.html").display());
    Ok(())
}
