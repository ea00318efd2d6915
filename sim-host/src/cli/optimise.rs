//! `sim-host optimise`: the TCM epochs and the designed maneuvers'
//! epochs of a scenario optimised for one law's stochastic cost, resumed
//! from its log, then verified on fresh samples; on an Earth–Moon
//! scenario, Problem 1 on its transfer ([`crate::cli::optimise_transfer`]).

use crate::cli::args::{at_least_one, positive, RunArgs, ScenarioArgs, ScenarioFile, TransferArgs};
use crate::cli::error::{json, write};
use crate::cli::fly::{fly_parts, Flight};
use crate::cli::Error;
use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::store::Record;
use sim_host::campaign::summary::Summary;
use sim_host::campaign::{interrupt, report, Campaign, Shard};
use sim_host::links::{LinkOptions, LinkSpec};
use sim_host::optimise::driver::{minimise, DriverError, Entry, Finished, Log, Method, Outcome, Problem, Settings};
use sim_host::optimise::run::{report, verify as verified, Noise, Reported, Run};
use sim_host::tour::oem::nominal_kvn;
use sim_host::tour::uplink::Law;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The law whose cost is optimised (a tour's; an earth-moon
    /// transfer's is DG).
    #[arg(long, value_enum)]
    law: Option<Law>,
    #[command(flatten)]
    transfer: TransferArgs,
    /// The optimiser.
    #[arg(long, value_enum, default_value = "cobyla")]
    method: Method,
    /// Samples per evaluation (overrides optimise.samples; the
    /// reference scenario's: 200).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
    samples: Option<u64>,
    /// Evaluations at most (overrides optimise.max_evaluations; the
    /// reference scenario's: 100).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
    max_evaluations: Option<u64>,
    /// Seed of the evaluations' samples (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// The final-dispersion bound R, km (overrides
    /// optimise.final_position_km; the reference scenario's: 10 km, with
    /// p = 0.99, which no schedule of the reference tour meets: the run
    /// then minimises the constraint's violation and says so).
    #[arg(long, allow_negative_numbers = true, value_parser = positive)]
    final_position_km: Option<f64>,
    /// COBYLA's initial step, as a fraction of each window (default a
    /// quarter on a tour, a tenth on an earth-moon transfer, whose cost
    /// is steep in its epochs and angles).
    #[arg(long, allow_negative_numbers = true, value_parser = positive)]
    rho_begin: Option<f64>,
    /// Stop when a step moves every epoch by less than this fraction of its window.
    #[arg(long, default_value = "0.002", allow_negative_numbers = true, value_parser = positive)]
    x_tol: f64,
    /// SLSQP's finite-difference step, as a fraction of each window.
    #[arg(long, default_value = "0.02", allow_negative_numbers = true, value_parser = positive)]
    fd_step: f64,
    /// Before optimising, J at the start on this many seeds (the
    /// estimator's noise; 0: not measured).
    #[arg(long, default_value_t = 0)]
    noise_seeds: u64,
    /// Fresh samples per law of each verification campaign (0: none).
    #[arg(long, default_value_t = 1000)]
    verify_samples: u64,
    /// Seed of the verification campaigns (default: the evaluations' seed + 1).
    #[arg(long)]
    verify_seed: Option<u64>,
    /// Output directory (default: optimise-europa for the reference
    /// scenario, optimise-STEM for a scenario file STEM.toml,
    /// optimise-STEM-transfer-N for an earth-moon one's transfer N).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    let mut sc = args.scenario.load()?;
    args.transfer.over(&mut sc)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = ScenarioFile::default_out(args.scenario.file.as_ref(), "optimise");
        match &sc.earth_moon {
            Some(em) => PathBuf::from(format!("{}-transfer-{}", stem.display(), em.transfer)),
            None => stem,
        }
    });
    sc.seed = args.seed.unwrap_or(sc.seed);
    sc.optimise.samples = args.samples.unwrap_or(sc.optimise.samples);
    sc.optimise.max_evaluations = args.max_evaluations.map_or(sc.optimise.max_evaluations, |n| n as usize);
    sc.optimise.final_position_km = args.final_position_km.unwrap_or(sc.optimise.final_position_km);
    let settings = Settings {
        method: args.method,
        max_evaluations: sc.optimise.max_evaluations,
        rho_begin: args.rho_begin.unwrap_or(if sc.earth_moon.is_some() { 0.1 } else { 0.25 }),
        x_tol: args.x_tol,
        fd_step: args.fd_step,
    };
    let verify = (args.verify_samples > 0).then(|| (args.verify_samples, args.verify_seed.unwrap_or(sc.seed.wrapping_add(1))));
    let fly = Flight {
        threads: args.run.threads,
        out: &out,
        link: &LinkSpec::InProcess,
        options: LinkOptions::default(),
        every: args.run.every(),
    };
    if sc.low_thrust.is_some() {
        if args.law.is_some_and(|l| l != Law::Dg) {
            return Err(Error::Refused("a low-thrust transfer flies DG alone: --law dg, or no --law".into()));
        }
        #[cfg(feature = "ipopt")]
        return crate::cli::optimise_low_thrust::optimise(sc, &settings, verify, &fly);
        #[cfg(not(feature = "ipopt"))]
        return Err(Error::Refused(
            "the low-thrust optimisation re-solves each point's design by IPOPT: build with --features spice,ipopt \
             (Debian: apt-get install coinor-libipopt-dev)"
                .into(),
        ));
    }
    if sc.earth_moon.is_some() {
        if args.law.is_some_and(|l| l != Law::Dg) {
            return Err(Error::Refused("an earth-moon transfer flies DG alone: --law dg, or no --law".into()));
        }
        return crate::cli::optimise_transfer::optimise(sc, &settings, verify, &fly);
    }
    let law = args.law.ok_or_else(|| Error::Refused("--law: the law whose cost the tour's schedule is optimised for (tg or dg)".into()))?;
    optimise(sc, law, &settings, args.noise_seeds, verify, &fly)
}

/// "; resuming: N evaluations in LOG" when `log` holds some, else "".
pub fn resuming(log: &Log) -> String {
    match log.to_replay() {
        0 => String::new(),
        n => format!("; resuming: {n} evaluations in {}", log.path().display()),
    }
}

/// Fly a verification campaign into `dir` and write its report: its
/// records and summary, or the exit code of an interrupted flight.
pub fn fly_verification(campaign: &Campaign, dir: &Path, fly: &Flight) -> Result<Result<(Vec<Record>, Summary), ExitCode>, Error> {
    if let Some(code) = fly_parts(campaign, Shard::ALL, &Flight { out: dir, ..*fly })? {
        return Ok(Err(code));
    }
    let records = campaign.manifest.read_all(dir)?;
    let summary = Summary::of(&campaign.manifest, &records);
    report::write(dir, &summary, &records, true)?;
    Ok(Ok((records, summary)))
}

/// Write `result.json` of the run `done` from `start`: its status, size,
/// wall time and threads, the start, the best, then `more` (the
/// verification, and what else the kind adds).
pub fn write_result(out: &Path, done: &Finished, start: &Entry, more: serde_json::Value) -> Result<(), Error> {
    let o = done.outcome;
    let mut result = serde_json::json!({
        "status": o.status, "evaluations": o.entries.len(), "wall_s": done.wall_s, "threads": done.threads,
        "start": start, "best": o.best,
    });
    if let (Some(r), serde_json::Value::Object(more)) = (result.as_object_mut(), more) {
        r.extend(more);
    }
    write(&out.join("result.json"), json("the result", &result)?)?;
    eprintln!("wrote {}/report.md and result.json", out.display());
    Ok(())
}

/// An evaluation's `J`, m/s, and its probability of `bound`.
pub fn mps_within(bound: &str) -> impl Fn(&Entry) -> String + Sync + '_ {
    move |e: &Entry| {
        let within = e.value.detail.pointer("/cost/final_within").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        format!("J {:.3} m/s, P({bound}) {within:.4}", e.value.objective)
    }
}

/// Run the driver on `problem` from `start` in `pool`, a line per
/// evaluation on stderr (`values` tells an evaluation's objective and
/// constraint); `None` when interrupted, the evaluations so far in the log.
pub fn drive(
    pool: &rayon::ThreadPool,
    problem: &(dyn Problem + Sync),
    start: &[f64],
    settings: &Settings,
    log: &mut Log,
    values: &(dyn Fn(&Entry) -> String + Sync),
) -> Result<Option<Outcome>, Error> {
    let t1 = Instant::now();
    let log_path = log.path().to_path_buf();
    let mut on_entry = |e: &Entry, b: &Entry| {
        eprintln!(
            "evaluation {} (of at most {}): {}, {}; best {} (evaluation {}){}; {} elapsed",
            e.index,
            settings.max_evaluations,
            values(e),
            if e.feasible() { "feasible" } else { "infeasible" },
            values(b),
            b.index,
            if b.feasible() { "" } else { ", infeasible" },
            sim_host::campaign::progress::duration(t1.elapsed().as_secs_f64())
        );
    };
    match pool.install(|| minimise(problem, start, settings, log, &mut on_entry)) {
        Err(DriverError::Stopped { .. }) if interrupt::requested() => {
            eprintln!("interrupted: the evaluations so far are in {}; the same command resumes from them", log_path.display());
            Ok(None)
        }
        other => Ok(Some(other?)),
    }
}

/// Check everything, measure the noise if asked, run the driver on its
/// log, write the optimised scenario, nominal and report, then fly the
/// verification campaigns and complete the report.
fn optimise(
    sc: Scenario,
    law: Law,
    settings: &Settings,
    noise_seeds: u64,
    verify: Option<(u64, u64)>,
    fly: &Flight,
) -> Result<ExitCode, Error> {
    let t0 = Instant::now();
    let out = fly.out;
    let run = Run::prepare(sc, law)?;
    std::fs::create_dir_all(out).map_err(|source| Error::Write { path: out.to_path_buf(), source })?;
    let log_path = out.join("evaluations.jsonl");
    let mut log = Log::open(&log_path, &run.identity(settings))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(fly.threads.unwrap_or(0)).build()?;
    let threads = pool.current_num_threads();
    eprintln!(
        "optimise {} for {}: {} epochs ({} TCMs, maneuvers {}), {} samples of seed {} per evaluation, {}, at most {} evaluations{}",
        run.scenario.name,
        law.name().to_uppercase(),
        run.schedule.dim(),
        run.schedule.tcms(),
        run.schedule.maneuvers.iter().map(|m| m.label.as_str()).collect::<Vec<_>>().join(", "),
        run.eval.samples,
        run.eval.seed,
        settings.method,
        settings.max_evaluations,
        resuming(&log)
    );
    interrupt::install();
    let noise = if noise_seeds > 0 {
        let seeds: Vec<u64> = (0..noise_seeds).map(|k| run.eval.seed.wrapping_add(k)).collect();
        let mut j = Vec::new();
        for &s in &seeds {
            let e = pool.install(|| run.evaluate_with_seed(&run.start, s)).map_err(Error::Refused)?;
            eprintln!("noise: seed {s}: J {:.3} m/s", e.objective);
            j.push(e.objective);
        }
        let n = Noise::of(seeds, j);
        eprintln!("noise: J at the start over {} seeds: {:.3} ± {:.3} m/s", n.seeds.len(), n.mean_mps, n.std_mps);
        Some(n)
    } else {
        None
    };
    let t1 = Instant::now();
    let bound = format!("final ≤ {} km", run.scenario.optimise.final_position_km);
    let Some(outcome) = drive(&pool, &run, &run.start, settings, &mut log, &mps_within(&bound))? else {
        return Ok(ExitCode::from(interrupt::exit_status()));
    };
    let wall_s = t1.elapsed().as_secs_f64();
    let best_scenario =
        run.scenario_of(&outcome.best).map_err(|source| Error::Json { what: "the best evaluation's epochs".into(), source })?;
    let toml = toml::to_string(&best_scenario)?;
    let head = format!(
        "# {} optimised for {} by `sim-host optimise` ({} evaluations, {}).\n# J = {:.3} m/s on its {} samples; every epoch spelled out.\n\n",
        run.scenario.name,
        law.name().to_uppercase(),
        outcome.entries.len(),
        outcome.status,
        outcome.best.value.objective,
        run.eval.samples
    );
    write(&out.join("scenario.toml"), head + &toml)?;
    let flown = Campaign::flown_nominal(&best_scenario)?;
    write(&out.join("nominal.json"), json("the optimised nominal", flown.nominal())?)?;
    write(&out.join("nominal.oem"), nominal_kvn(flown.nominal(), flown.ephemeris())?)?;
    let start = outcome.entries.first().cloned().ok_or_else(|| Error::Refused("no evaluation".into()))?;
    let mut reported =
        Reported { run: &run, done: Finished { settings, outcome: &outcome, wall_s, threads }, noise: noise.as_ref(), verified: &[] };
    write(&out.join("report.md"), report(&reported))?;
    eprintln!(
        "optimised in {:.0} s ({:.0} s with the checks and the noise), {} evaluations ({} from the log): J {:.3} → {:.3} m/s; wrote {}/scenario.toml, nominal.json, nominal.oem, report.md",
        wall_s,
        t0.elapsed().as_secs_f64(),
        outcome.entries.len(),
        outcome.replayed,
        start.value.objective,
        outcome.best.value.objective,
        out.display()
    );
    if !outcome.best.feasible() {
        eprintln!(
            "infeasible: no evaluation met P(final position ≤ {} km) ≥ {}; the best is the one nearest the constraint, whatever its J \
             (--final-position-km sets R)",
            run.scenario.optimise.final_position_km, run.scenario.optimise.final_probability
        );
    }
    let mut checks = Vec::new();
    if let Some((samples, seed)) = verify {
        let fresh = |s: &Scenario| Scenario { samples, seed, ..s.clone() };
        let mut flown = Vec::new();
        for (name, s) in [("rules", fresh(&run.scenario)), ("optimised", fresh(&best_scenario))] {
            let dir = out.join("verify").join(name);
            let campaign = Campaign::new(s)?;
            eprintln!("verification, {name} schedule: {samples} fresh samples of seed {seed} per law in {}", dir.display());
            let (records, _) = match fly_verification(&campaign, &dir, fly)? {
                Ok(flown) => flown,
                Err(code) => return Ok(code),
            };
            let mps: f64 = campaign.deterministic_dv_mps().iter().sum();
            flown.push((campaign.manifest.clone(), records, mps));
        }
        let (m, (r0, m0), (r1, m1)) = (&flown[0].0, (&flown[0].1, flown[0].2), (&flown[1].1, flown[1].2));
        for &l in &run.scenario.laws {
            let v = verified(l, m, (r0, m0), (r1, m1), run.scenario.optimise.final_position_km, run.scenario.bootstrap);
            println!(
                "{}: p95 of the total {:.2} → {:.2} m/s, reduction {:.2} [{:.2}, {:.2}]; J {:.2} → {:.2}, reduction {:.2} [{:.2}, {:.2}] ({} fresh samples)",
                l.name().to_uppercase(),
                v.rules.maneuvers_mps + v.rules.p95_stochastic_mps,
                v.optimised.maneuvers_mps + v.optimised.p95_stochastic_mps,
                v.p95_total_reduction_mps,
                v.p95_total_reduction_ci[0],
                v.p95_total_reduction_ci[1],
                v.rules.j_mps,
                v.optimised.j_mps,
                v.j_reduction_mps,
                v.j_reduction_ci[0],
                v.j_reduction_ci[1],
                v.samples
            );
            checks.push(v);
        }
        reported.verified = &checks;
        write(&out.join("report.md"), report(&reported))?;
    }
    write_result(out, &reported.done, &start, serde_json::json!({ "law": law, "noise": noise, "verification": checks }))?;
    Ok(ExitCode::SUCCESS)
}
