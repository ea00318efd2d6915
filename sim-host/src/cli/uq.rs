//! `sim-host uq`: uncertainty quantification without Monte Carlo: the
//! CUT points (or random samples) flown as a campaign of the scenario,
//! polynomial chaos fitted and sampled, beside a Monte Carlo truth if
//! given.

use crate::cli::args::{at_least_one, LinkArgs, RunArgs, ScenarioArgs, ScenarioFile};
use crate::cli::fly::{announce, fly_parts, Flight};
use crate::cli::Error;
use sim_host::campaign::{Manifest, Shard};
use sim_host::tour::uplink::Law;
use sim_host::uq::run::{prepare, same_scenario, sampled_names, Method, Settings};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// The scenario; its nav must be "surrogate", and the inputs are its
    /// errors with σ > 0.
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The fit: quadrature on CUT4 or CUT6 points, or least squares.
    #[arg(long, value_enum, default_value = "pce-cut6")]
    method: Method,
    /// Total order p, at least 1 (default: 3 for pce-cut6, 2 for
    /// pce-cut4 and pce-ls).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    order: Option<u32>,
    /// With pce-ls: samples flown (default: twice the terms).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
    samples: Option<u64>,
    /// Draws of the surrogate for its statistics (seeded by the
    /// scenario's seed).
    #[arg(long, default_value_t = 100_000, allow_negative_numbers = true, value_parser = at_least_one)]
    draws: u64,
    /// Laws to fly, e.g. tg,dg (overrides the scenario).
    #[arg(long, value_enum, value_delimiter = ',')]
    laws: Option<Vec<Law>>,
    /// Seed of the surrogate's draws and of pce-ls's samples
    /// (overrides the scenario's; give one other than the Monte Carlo
    /// campaign's, so that the regression samples are not the truth's).
    #[arg(long)]
    seed: Option<u64>,
    /// A Monte Carlo campaign directory of the same scenario: its
    /// statistics as the truth, and the error of Monte Carlo with as
    /// many flights as this run.
    #[arg(long, value_name = "DIR")]
    against: Option<PathBuf>,
    /// Output directory (the flights are stored as a campaign's parts:
    /// a rerun skips the finished ones; default: uq-europa for the
    /// reference scenario, uq-STEM for a scenario file STEM.toml).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    link: LinkArgs,
}

/// Check everything (the Monte Carlo campaign compared with included),
/// fly the points, fit, sample, write uq.json and uq.html.
pub fn run(args: Args) -> Result<ExitCode, Error> {
    let out = args.out.clone().unwrap_or_else(|| ScenarioFile::default_out(args.scenario.file.as_ref(), "uq"));
    let mut sc = args.scenario.load()?;
    if let Some(l) = args.laws {
        sc.laws = l;
    }
    sc.seed = args.seed.unwrap_or(sc.seed);
    let method = args.method;
    let settings = Settings {
        method,
        order: args.order.map_or(method.default_order(), |p| p as usize),
        samples: args.samples,
        draws: args.draws as usize,
    };
    let fly = Flight { threads: args.run.threads, out: &out, link: &args.link.link, options: args.link.options(), every: args.run.every() };
    let t0 = Instant::now();
    let out = fly.out;
    let seed = sc.seed;
    let run = prepare(sc, settings)?;
    let mc = match &args.against {
        Some(dir) => {
            let m = Manifest::load(dir)?;
            same_scenario(&run.campaign.manifest, &m).map_err(|e| Error::Refused(format!("{}: {e}", dir.display())))?;
            let records = m.read_all(dir)?;
            Some((m, records))
        }
        None => None,
    };
    announce(&run.campaign, Shard::ALL, t0);
    eprintln!(
        "  {}: order {}, {} terms in {} inputs ({})",
        settings.method.name(),
        run.basis.order,
        run.basis.len(),
        run.inputs.len(),
        run.inputs.iter().map(|i| i.name()).collect::<Vec<_>>().join(" ")
    );
    if let Some(code) = fly_parts(&run.campaign, Shard::ALL, &fly)? {
        return Ok(code);
    }
    let records = run.campaign.manifest.read_all(out)?;
    let t1 = Instant::now();
    let fitted = run.fit(&records, seed, mc.as_ref().map(|(m, r)| (m, &r[..])))?;
    eprintln!("fitted and sampled {} times in {:.2} s", settings.draws, t1.elapsed().as_secs_f64());
    let names = sampled_names(&run.campaign.manifest);
    let shown: Vec<&str> = names.iter().map(String::as_str).filter(|n| !n.ends_with(".epoch_s") && !n.contains(".dv_")).collect();
    println!("{}", fitted.result.table(&shown));
    sim_host::uq::report::write(out, &fitted, &names, mc.as_ref().map(|(_, r)| &r[..]))?;
    eprintln!("wrote {} and {}", out.join("uq.json").display(), out.join("uq.html").display());
    Ok(ExitCode::SUCCESS)
}
