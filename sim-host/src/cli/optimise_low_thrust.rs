//! `sim-host optimise` on a low-thrust campaign scenario: the transfer's
//! departure, time of flight and TCM schedule with the stochastic
//! propellant in the objective ([`sim_host::optimise::low_thrust`]),
//! resumed from its log, then the first guess and the optimum flown on
//! fresh samples.

use crate::cli::error::{json, write};
use crate::cli::fly::Flight;
use crate::cli::optimise::{drive, fly_verification, resuming, write_result};
use crate::cli::Error;
use sim_host::campaign::interrupt;
use sim_host::campaign::scenario::Scenario;
use sim_host::optimise::driver::{Entry, Finished, Log, Settings};
use sim_host::optimise::low_thrust::{report as low_thrust_report, verify, Flown, LowThrustRun, Reported, Verified};
use sim_host::tour::uplink::Law;
use std::process::ExitCode;
use std::time::Instant;

/// An evaluation's `J` and its stochastic part, kg.
fn kg(e: &Entry) -> String {
    let at = |k: &str| e.value.detail.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
    format!(
        "J {:.4} kg (stochastic {:.4}, median {:.4}, {} lost)",
        e.value.objective,
        at("stochastic_kg"),
        at("stochastic_median_kg"),
        at("lost")
    )
}

/// Optimise `sc`'s transfer with `settings`, logging to `fly.out`; with
/// `fresh = (samples, seed)`, verify on fresh samples.
pub fn optimise(sc: Scenario, settings: &Settings, fresh: Option<(u64, u64)>, fly: &Flight) -> Result<ExitCode, Error> {
    let t0 = Instant::now();
    let out = fly.out;
    let run = LowThrustRun::prepare(sc)?;
    std::fs::create_dir_all(out).map_err(|source| Error::Write { path: out.to_path_buf(), source })?;
    let log_path = out.join("evaluations.jsonl");
    let mut log = Log::open(&log_path, &run.identity(settings))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(fly.threads.unwrap_or(0)).build()?;
    let threads = pool.current_num_threads();
    let b = &run.bounds;
    eprintln!(
        "optimise {}: departure ± {} h, time of flight {:.3} ± {} d, first TCM {}–{} d after departure; \
         {} samples of seed {} per evaluation, {}, at most {} evaluations{}",
        run.scenario.name,
        b.departure_h,
        b.time_of_flight_d,
        b.time_of_flight_window_d,
        b.first_tcm_days[0],
        b.first_tcm_days[1],
        run.eval.samples,
        run.eval.seed,
        settings.method,
        settings.max_evaluations,
        resuming(&log)
    );
    interrupt::install();
    let t1 = Instant::now();
    let Some(outcome) = drive(&pool, &run, &run.start, settings, &mut log, &kg)? else {
        return Ok(ExitCode::from(interrupt::exit_status()));
    };
    let wall_s = t1.elapsed().as_secs_f64();
    let start = outcome.entries.first().cloned().ok_or_else(|| Error::Refused("no evaluation".into()))?;
    let best = run.bounds.decode(&outcome.best.u);
    let design = run.design_at(&best).map_err(|why| Error::Refused(format!("the best point: {why}")))?;
    write(&out.join("design.json"), json("the optimised design", &design)?)?;
    let mut reported = Reported { run: &run, done: Finished { settings, outcome: &outcome, wall_s, threads }, verified: None };
    write(&out.join("report.md"), low_thrust_report(&reported))?;
    eprintln!(
        "optimised in {:.0} s ({:.0} s with the checks), {} evaluations ({} from the log): {} → {}; wrote {}/design.json, report.md",
        wall_s,
        t0.elapsed().as_secs_f64(),
        outcome.entries.len(),
        outcome.replayed,
        kg(&start),
        kg(&outcome.best),
        out.display()
    );
    let mut checked: Option<Verified> = None;
    if let Some((samples, seed)) = fresh {
        let s = Scenario { samples, seed, ..run.scenario.clone() };
        let mut flown = Vec::new();
        for (name, e) in [("first-guess", &start), ("optimised", &outcome.best)] {
            let dir = out.join("verify").join(name);
            let (point, campaign) = run.campaign_at(&s, &e.u);
            let campaign = campaign.map_err(|why| Error::Refused(format!("verification, {name}: {why}")))?;
            eprintln!("verification, {name}: {samples} fresh samples of seed {seed} in {}", dir.display());
            let (records, summary) = match fly_verification(&campaign, &dir, fly)? {
                Ok(flown) => flown,
                Err(code) => return Ok(code),
            };
            let propellant = summary
                .laws
                .get(Law::Dg.name())
                .and_then(|l| l.propellant.clone())
                .ok_or_else(|| Error::Refused(format!("verification, {name}: no propellant summary")))?;
            flown.push((records, Flown { point, propellant }));
        }
        let mut it = flown.into_iter();
        if let (Some((ra, fa)), Some((rb, fb))) = (it.next(), it.next()) {
            let v = verify((&ra, fa), (&rb, fb), run.scenario.bootstrap, seed);
            let (a, c) = (&v.first_guess.propellant, &v.optimised.propellant);
            println!(
                "stochastic {:.4} [{:.4}, {:.4}] → {:.4} [{:.4}, {:.4}] kg, reduction {:.4} [{:.4}, {:.4}]; deterministic {:.4} → {:.4}; total {:.4} → {:.4}, reduction {:.4} [{:.4}, {:.4}] kg ({} fresh samples)",
                a.stochastic_kg.mean,
                a.stochastic_mean_ci[0],
                a.stochastic_mean_ci[1],
                c.stochastic_kg.mean,
                c.stochastic_mean_ci[0],
                c.stochastic_mean_ci[1],
                v.stochastic_reduction_kg,
                v.stochastic_reduction_ci[0],
                v.stochastic_reduction_ci[1],
                a.deterministic_kg,
                c.deterministic_kg,
                a.total_kg,
                c.total_kg,
                v.total_reduction_kg,
                v.total_reduction_ci[0],
                v.total_reduction_ci[1],
                v.samples
            );
            checked = Some(v);
        }
        reported.verified = checked.as_ref();
        write(&out.join("report.md"), low_thrust_report(&reported))?;
    }
    write_result(out, &reported.done, &start, serde_json::json!({ "verification": checked }))?;
    Ok(ExitCode::SUCCESS)
}
