//! `sim-host`'s command line: one module per command, the argument
//! groups they share ([`args`]), the flying of a campaign's parts
//! ([`fly`]) and the one error every command returns ([`Error`]).

mod args;
mod campaign;
mod compare;
mod cut;
mod ephemeris;
mod error;
mod fly;
mod libration;
#[cfg(feature = "ipopt")]
mod low_thrust;
mod nominal;
mod optimise;
#[cfg(feature = "ipopt")]
mod optimise_low_thrust;
mod optimise_transfer;
mod parts;
mod propagate;
mod sbatch;
mod uplink;
mod uq;

use clap::{Parser, Subcommand};
pub use error::Error;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "sim-host",
    version,
    about = "Jovian tour simulator: nominal design, propagation, uplink and navigation campaigns",
    after_help = "Examples:\n  \
sim-host campaign                                     the reference campaign, both laws, into campaign-europa/\n  \
sim-host campaign --nav filter --samples 200 --out runs/filter\n                                                        the on-board filter in the loop, 200 samples per law\n  \
sim-host status runs/filter                           which parts are done, missing or corrupt\n  \
sim-host uq --scenario sim-host/data/europa-perfect-knowledge.toml --against truth-pk\n                                                        PCE-CUT6 on 1203 flights per law, beside a Monte Carlo truth\n  \
sim-host ephemeris compare --planets de440.bsp        the embedded ephemeris against DE440 (feature spice)\n\n\
The commands, their files and every key: docs/GUIDE.md and docs/REFERENCE.md."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per run: the size of the campaign variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Load (or design with --design) a nominal, verify it by
    /// re-propagation, print its flyby table beside the planned one.
    Nominal(nominal::Args),
    /// Build the navigation timeline and the guidance-core plan along the
    /// nominal; print the timeline, write the plan as JSON and as the
    /// binary uplink frame.
    Uplink(uplink::Args),
    /// Run a Monte Carlo navigation campaign (default: the reference
    /// campaign, both laws, 1000 samples, fixed seed), store the samples,
    /// write summary.json and report.html when every part is done.
    Campaign(campaign::Args),
    /// Merge the finished parts of a campaign directory into
    /// summary.json and report.html.
    Merge(parts::Dir),
    /// Say which parts of a campaign directory are done, missing or stale
    /// (a temporary left by a killed task), per shard with --shards. Exit
    /// status 0 when every part is done, 3 when some are not.
    Status(parts::StatusArgs),
    /// Redraw report.html of a campaign directory from its parts.
    Report(parts::Dir),
    /// Campaigns side by side (e.g. the surrogate and the filter in the
    /// loop on the same scenario): print the table, write it as HTML.
    Compare(compare::Args),
    /// Propagate a state in the full model; JSON to stdout or --out.
    Propagate(propagate::Args),
    /// The CUT quadrature rules (docs/METHODS.md §6): with --dim the
    /// rule's radii, weights, point count and largest moment residual over
    /// every monomial up to its degree; without, for which dimensions
    /// 1..=16 it has a solution with every weight positive.
    Cut(cut::Args),
    /// Uncertainty quantification without Monte Carlo (docs/METHODS.md
    /// §6): fly the CUT points (or random samples for pce-ls) as a
    /// campaign of the scenario, fit polynomial chaos expansions of every
    /// law's TCM sizes, total Δv and flyby errors, sample them, write
    /// uq.json and uq.html; with --against, beside a Monte Carlo
    /// campaign's truth.
    Uq(uq::Args),
    /// Optimise the TCM epochs and the epochs of the tour's designed
    /// maneuvers (EU1) of a scenario for one law's stochastic cost
    /// (docs/METHODS.md §8): J = Σ‖Δv_maneuver‖ + Σ_k Q(0.95, ‖Δv_k‖) on
    /// common random numbers, under P(final position within R) ≥ p
    /// ([optimise] of the scenario). Writes the optimised scenario (every
    /// epoch spelled out), its nominal (JSON, OEM), evaluations.jsonl (a
    /// rerun resumes from it) and report.md; then flies the rules' and the
    /// optimised schedule on fresh samples with every law of the scenario.
    /// On an earth-moon campaign scenario, Problem 1 on its transfer
    /// (docs/METHODS.md §9.8): departure, time of flight, LLO angles, TCM
    /// epochs and nominal TCM impulses for Δv_D + Σ_j Q(0.99, ‖δv_j‖)
    /// under P(arrival within earth_moon.within_km) ≥ p; writes
    /// transfer.json, evaluations.jsonl and report.md, then flies the
    /// first guess and the optimum on fresh samples.
    Optimise(optimise::Args),
    /// The ephemeris: `compare` puts the embedded one beside a kernel.
    Ephemeris {
        #[command(subcommand)]
        action: ephemeris::Action,
    },
}

impl Cli {
    /// Run the command; its exit status, or why it failed.
    pub fn run(self) -> Result<ExitCode, Error> {
        let done = |()| ExitCode::SUCCESS;
        match self.command {
            Command::Nominal(a) => nominal::run(a).map(done),
            Command::Uplink(a) => uplink::run(a).map(done),
            Command::Campaign(a) => campaign::run(a),
            Command::Merge(a) => parts::merge_dir(a).map(done),
            Command::Status(a) => parts::status(a),
            Command::Report(a) => parts::report(a).map(done),
            Command::Compare(a) => compare::run(a).map(done),
            Command::Propagate(a) => propagate::run(a).map(done),
            Command::Cut(a) => cut::run(a).map(done),
            Command::Uq(a) => uq::run(a),
            Command::Optimise(a) => optimise::run(a),
            Command::Ephemeris { action } => ephemeris::run(action).map(done),
        }
    }
}
