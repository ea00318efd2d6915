//! `sim-host optimise` on an Earth–Moon campaign scenario: Problem 1 on
//! its transfer ([`sim_host::optimise::transfer`]), resumed from its log,
//! then the first guess and the optimum flown on fresh samples.

use crate::cli::error::{json, write};
use crate::cli::fly::Flight;
use crate::cli::optimise::{drive, fly_verification, mps_within, resuming, write_result};
use crate::cli::Error;
use sim_host::campaign::interrupt;
use sim_host::campaign::scenario::Scenario;
use sim_host::optimise::driver::{Finished, Log, Settings};
use sim_host::optimise::transfer::{report as transfer_report, verify, Flown, Reported, TransferRun, Verified};
use sim_host::tour::uplink::Law;
use std::process::ExitCode;
use std::time::Instant;

/// Run Problem 1 on `sc`'s transfer with `settings`, logging to
/// `fly.out`; with `fresh = (samples, seed)`, verify on fresh samples.
pub fn optimise(sc: Scenario, settings: &Settings, fresh: Option<(u64, u64)>, fly: &Flight) -> Result<ExitCode, Error> {
    let t0 = Instant::now();
    let out = fly.out;
    let run = TransferRun::prepare(sc)?;
    std::fs::create_dir_all(out).map_err(|source| Error::Write { path: out.to_path_buf(), source })?;
    let log_path = out.join("evaluations.jsonl");
    let mut log = Log::open(&log_path, &run.identity(settings))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(fly.threads.unwrap_or(0)).build()?;
    let threads = pool.current_num_threads();
    let b = &run.bounds;
    eprintln!(
        "optimise {} transfer {}: departure ± {} h, arrival ± {} h, LLO angles ± {}°, TCM days in their bounds, impulses ± {} / {} m/s; \
         {} samples of seed {} per evaluation, {}, at most {} evaluations{}",
        run.scenario.name,
        run.scenario.earth_moon.as_ref().map_or(0, |em| em.transfer),
        b.departure_h,
        b.arrival_h,
        b.angle_deg,
        b.impulse_mps[0],
        b.impulse_mps[1],
        run.eval.samples,
        run.eval.seed,
        settings.method,
        settings.max_evaluations,
        resuming(&log)
    );
    interrupt::install();
    let t1 = Instant::now();
    let bound = format!("arrival ≤ {} km", run.within_km());
    let Some(outcome) = drive(&pool, &run, &run.start, settings, &mut log, &mps_within(&bound))? else {
        return Ok(ExitCode::from(interrupt::exit_status()));
    };
    let wall_s = t1.elapsed().as_secs_f64();
    let start = outcome.entries.first().cloned().ok_or_else(|| Error::Refused("no evaluation".into()))?;
    let best_transfer = run.transfer_at(&outcome.best.u).1.map_err(|why| Error::Refused(format!("the best point: {why}")))?;
    write(&out.join("transfer.json"), json("the optimised transfer", &best_transfer)?)?;
    let mut reported = Reported { run: &run, done: Finished { settings, outcome: &outcome, wall_s, threads }, verified: None };
    write(&out.join("report.md"), transfer_report(&reported))?;
    eprintln!(
        "optimised in {:.0} s ({:.0} s with the checks), {} evaluations ({} from the log): J {:.3} → {:.3} m/s; wrote {}/transfer.json, report.md",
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
            "infeasible: no evaluation met P(arrival ≤ {} km) ≥ {}; the best is the one nearest the constraint, whatever its J",
            run.within_km(),
            run.scenario.optimise.final_probability
        );
    }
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
            let law = summary.laws.get(Law::Dg.name()).ok_or_else(|| Error::Refused(format!("verification, {name}: no DG summary")))?;
            let arrival = law.arrival.clone().ok_or_else(|| Error::Refused(format!("verification, {name}: no arrival summary")))?;
            let f = Flown {
                point,
                dv_deterministic_mps: arrival.dv_deterministic_mps,
                tcm_q99_mps: law.dv_per_tcm_mps.iter().map(|c| c.kqe_p99).collect(),
                arrival,
            };
            flown.push((records, f));
        }
        let mut it = flown.into_iter();
        if let (Some((ra, fa)), Some((rb, fb))) = (it.next(), it.next()) {
            let v = verify((&ra, fa), (&rb, fb), run.scenario.bootstrap, seed);
            println!(
                "Δv_D+S {:.2} [{:.2}, {:.2}] → {:.2} [{:.2}, {:.2}] m/s, reduction {:.2} [{:.2}, {:.2}]; Δv_D {:.2} → {:.2}; P(≤ {} km) {:.4} → {:.4} ({} fresh samples)",
                v.first_guess.arrival.dv_deterministic_stochastic_mps,
                v.first_guess.arrival.dv_deterministic_stochastic_ci[0],
                v.first_guess.arrival.dv_deterministic_stochastic_ci[1],
                v.optimised.arrival.dv_deterministic_stochastic_mps,
                v.optimised.arrival.dv_deterministic_stochastic_ci[0],
                v.optimised.arrival.dv_deterministic_stochastic_ci[1],
                v.reduction_mps,
                v.reduction_ci[0],
                v.reduction_ci[1],
                v.first_guess.dv_deterministic_mps,
                v.optimised.dv_deterministic_mps,
                run.within_km(),
                v.first_guess.arrival.p_within,
                v.optimised.arrival.p_within,
                v.samples
            );
            checked = Some(v);
        }
        reported.verified = checked.as_ref();
        write(&out.join("report.md"), transfer_report(&reported))?;
    }
    write_result(out, &reported.done, &start, serde_json::json!({ "verification": checked }))?;
    Ok(ExitCode::SUCCESS)
}
