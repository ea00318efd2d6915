//! `faults`: bad input and faults at scale, with counts.
//!
//! ```text
//! faults fuzz [--target NAME]... [--inputs N] [--seed S] [--threads T]
//! faults kill-flight [--kills N] [--samples M] [--seed S]
//! faults kill-campaign [--kills N] [--samples M] [--seed S]
//! ```
//!
//! Exit status 0 when every property held, 1 when one broke (each named),
//! 2 on bad arguments, 3 when a decoder hung.

use clap::{Parser, Subcommand};
use faults::{fuzz, kill, targets};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "faults",
    about = "Faults and bad input at scale: seeded mutation of every decoder, flight processes and campaigns killed at random instants"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Mutated inputs through every decoder: counts per outcome, the
    /// properties broken, the slowest input.
    Fuzz {
        /// Decoders to run (default all): plan, reference, guidance-tg,
        /// guidance-dg, ipc, fmu-state.
        #[arg(long = "target")]
        targets: Vec<String>,
        /// Inputs per decoder.
        #[arg(long, default_value_t = 10_000)]
        inputs: u64,
        /// Seed of the mutations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (the counts do not depend on it).
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// A campaign through flight processes (--link ipc --restart) whose
    /// flight processes are SIGKILLed, or SIGSTOPped, at seeded random
    /// instants; its summary against the uninterrupted one.
    KillFlight(kill::Args),
    /// A campaign SIGKILLed at seeded random instants and rerun until it
    /// completes; its parts and summary against the uninterrupted one.
    KillCampaign(kill::Args),
}

fn fuzz(targets: &[String], inputs: u64, seed: u64, threads: usize) -> Result<bool, String> {
    let names: Vec<&str> = if targets.is_empty() { targets::NAMES.to_vec() } else { targets.iter().map(String::as_str).collect() };
    if let Some(bad) = names.iter().find(|n| !targets::NAMES.contains(n)) {
        return Err(format!("unknown target {bad:?} (one of {})", targets::NAMES.join(", ")));
    }
    let plans = targets::Plans::reference()?;
    // The FMU's resources, written once: workers only read them.
    let resources = targets::fmu_resources(&plans, &std::env::temp_dir().join(format!("faults-fmu-{}", std::process::id())))?;
    let mut clean = true;
    println!("seed {seed}, {inputs} inputs per decoder, {threads} threads");
    for name in names {
        // Each worker builds its own target (an FMU instance is not Send);
        // the corpus is the same for all.
        let make = |name: &str| -> Result<Box<dyn fuzz::Target>, String> {
            Ok(match name {
                "plan" => Box::new(targets::PlanTarget::new(&plans)),
                "reference" => Box::new(targets::UplinkTarget::reference(&plans)?),
                "guidance-tg" => Box::new(targets::UplinkTarget::guidance(&plans.tg)?),
                "guidance-dg" => Box::new(targets::UplinkTarget::guidance(&plans.dg)?),
                "ipc" => Box::new(targets::IpcTarget::new(&plans)?),
                _ => Box::new(targets::FmuTarget::new(&plans, &resources)?),
            })
        };
        let probe = make(name)?;
        let sizes: Vec<String> = probe.corpus().iter().map(|c| c.len().to_string()).collect();
        drop(probe);
        let factory = || make(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let progress = |done: u64, n: u64| eprintln!("  {name}: {done} of {n} inputs");
        let r = fuzz::run(name, &factory, inputs, seed, threads, &progress);
        println!(
            "\n{name}: {} inputs ({} resealed) from {} valid inputs of {} bytes, {:.1} s, {:.0} inputs/s; slowest input {} took {:.2} ms",
            r.inputs,
            r.sealed,
            sizes.len(),
            sizes.join("/"),
            r.wall.as_secs_f64(),
            r.inputs as f64 / r.wall.as_secs_f64().max(1e-9),
            r.slowest.0,
            r.slowest.1.as_secs_f64() * 1e3
        );
        for (outcome, count) in &r.outcomes {
            println!("  {count:>10}  {outcome}");
        }
        println!("  {:>10}  panics", r.panics);
        println!("  {:>10}  properties broken", r.violation_count);
        for (i, why) in &r.violations {
            println!("    input {i}: {why}");
        }
        clean &= r.violation_count == 0;
    }
    let _ = std::fs::remove_dir_all(&resources);
    Ok(clean)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fuzz { targets, inputs, seed, threads } => fuzz(&targets, inputs, seed, threads),
        Command::KillFlight(a) => kill::flight(&a),
        Command::KillCampaign(a) => kill::campaign(&a),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("faults: {e}");
            ExitCode::from(2)
        }
    }
}
