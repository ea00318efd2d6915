//! `sim-host`: the desktop simulator's command line.

use clap::{Parser, Subcommand};
use guidance_core::plan::NavSource;
use guidance_core::Epoch;
use sim_host::campaign::progress::Progress;
use sim_host::campaign::scenario::{NavMode, Scenario};
use sim_host::campaign::summary::Summary;
use sim_host::campaign::{interrupt, report};
use sim_host::campaign::{Campaign, CampaignError, LinkFactory, Manifest, Shard};
use sim_host::ground::guidance::TgSolve;
use sim_host::optimise::driver::{Method as OptimiseMethod, Settings as OptimiseSettings};
use sim_host::physics::choice::{ChosenEphemeris, EphemerisChoice, Source};
use sim_host::physics::dop853::Tolerances;
use sim_host::physics::dynamics::{Dynamics, ForceSettings};
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris};
use sim_host::physics::propagate::Propagator;
use sim_host::physics::time::{iso_tdb, parse_epoch};
use sim_host::tour::nominal::{Nominal, Shooting, TourSpec};
use sim_host::tour::uplink::{build_plan, Law, UplinkSettings};
use sim_host::uq::cut::CutRule;
use sim_host::uq::run::{Method, Settings as UqSettings};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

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
sim-host ephemeris compare --planets de440.bsp        the embedded ephemeris against DE440 (feature spice)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per run: the size of the campaign variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Load (or design with --design) a nominal, verify it by
    /// re-propagation, print its flyby table beside the planned one.
    Nominal {
        #[command(flatten)]
        ephemeris: EphemerisArgs,
        /// Design from scratch instead of loading the stored nominal.
        #[arg(long)]
        design: bool,
        /// With --design: the tour file to design (default: the built-in
        /// Europa phase, sim-host/data/tour-europa.toml).
        #[arg(long, requires = "design", value_name = "FILE")]
        tour: Option<PathBuf>,
        /// With --design: then lower |EU1| over the free parameters for at
        /// most this many iterations (moves the untargeted latitudes).
        #[arg(long, default_value_t = 0)]
        min_eu1: usize,
        /// Nominal file to load (default: the built-in one).
        #[arg(long)]
        file: Option<PathBuf>,
        /// Write the nominal as JSON here.
        #[arg(long, default_value = "nominal.json")]
        out: PathBuf,
        /// Write the trajectory as a CCSDS OEM (KVN) here.
        #[arg(long, default_value = "nominal.oem")]
        oem: PathBuf,
    },
    /// Build the navigation timeline and the guidance-core plan along the
    /// nominal; print the timeline, write the plan as JSON and as the
    /// binary uplink frame.
    Uplink {
        /// Guidance law of the plan.
        #[arg(long, value_enum)]
        law: Law,
        /// The plan a campaign of this scenario flies for --law (its
        /// nominal, timeline, navigation and targets): a scenario TOML, or
        /// "reference" for the built-in one. Without it: the default
        /// timeline on --nominal.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["nominal", "onboard", "end_state"])]
        scenario: Option<String>,
        /// Nominal file (default: the built-in one).
        #[arg(long)]
        nominal: Option<PathBuf>,
        /// Navigation on board from measurements instead of ground fixes.
        #[arg(long)]
        onboard: bool,
        /// Target the end-of-phase state too.
        #[arg(long)]
        end_state: bool,
        /// Plan JSON output.
        #[arg(long, default_value = "plan.json")]
        out: PathBuf,
        /// Binary frame output (the uplink).
        #[arg(long, default_value = "plan.gcpl")]
        frame: PathBuf,
    },
    /// Run a Monte Carlo navigation campaign (default: the reference
    /// campaign, both laws, 1000 samples, fixed seed), store the samples,
    /// write summary.json and report.html when every part is done.
    Campaign {
        /// Scenario TOML (default: the built-in reference scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        #[command(flatten)]
        ephemeris: EphemerisArgs,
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
        #[arg(long, value_name = "MODE")]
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
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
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
        /// Output directory, shared by all shards of a campaign.
        #[arg(long, default_value = "campaign-europa")]
        out: PathBuf,
        /// The flight software: "inprocess" (the executive linked in),
        /// "fmu=PATH" (an FMI 3.0 FMU; feature fmu-link) or "ipc" (hil-sim
        /// processes over iceoryx2; feature ipc-link).
        #[arg(long, default_value = "inprocess")]
        link: String,
        /// With --link ipc: restart a dead or hung flight process and fly
        /// its sample again.
        #[arg(long)]
        restart: bool,
        /// With --link ipc: longest wait for a reply, ms.
        #[arg(long, default_value_t = 5000)]
        link_timeout_ms: u64,
        /// Seconds between progress lines when stderr is not a terminal
        /// (a file, a pipe, a Slurm log); on a terminal a bar is drawn.
        #[arg(long, value_name = "SECONDS", default_value = "10", allow_negative_numbers = true, value_parser = positive)]
        progress_every: f64,
    },
    /// Merge the finished parts of a campaign directory into
    /// summary.json and report.html.
    Merge {
        /// The campaign's --out directory.
        dir: PathBuf,
    },
    /// Say which parts of a campaign directory are done, missing or stale
    /// (a temporary left by a killed task), per shard with --shards. Exit
    /// status 0 when every part is done, 3 when some are not.
    Status {
        /// The campaign's --out directory.
        dir: PathBuf,
        /// Map the parts to the shards of a K/N run.
        #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
        shards: Option<u64>,
    },
    /// Redraw report.html of a campaign directory from its parts.
    Report {
        /// The campaign's --out directory.
        dir: PathBuf,
    },
    /// Campaigns side by side (e.g. the surrogate and the filter in the
    /// loop on the same scenario): print the table, write it as HTML.
    Compare {
        /// Campaign directories with a summary.json.
        #[arg(required = true, num_args = 2..)]
        dirs: Vec<PathBuf>,
        /// HTML output.
        #[arg(long, default_value = "compare.html")]
        out: PathBuf,
    },
    /// Propagate a state in the full model; JSON to stdout or --out.
    Propagate {
        #[command(flatten)]
        ephemeris: EphemerisArgs,
        /// Start epoch, ISO (TDB unless a scale is given).
        #[arg(long)]
        from: String,
        /// End epoch, ISO; before --from, the propagation runs backwards
        /// in time.
        #[arg(long)]
        to: String,
        /// State: x,y,z,vx,vy,vz in km and km/s, Jupiter-centred ICRF.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
        state: Vec<f64>,
        /// Integrate the STM too.
        #[arg(long)]
        stm: bool,
        /// Relative and absolute tolerance.
        #[arg(long, default_value = "1e-12", allow_negative_numbers = true, value_parser = positive)]
        tol: f64,
        /// Write here instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The CUT quadrature rules (methods.md §6): with --dim the rule's
    /// radii, weights, point count and largest moment residual over every
    /// monomial up to its degree; without, for which dimensions 1..=16 it
    /// has a solution with every weight positive.
    Cut {
        /// 4 or 6.
        #[arg(long, default_value_t = 6)]
        order: u32,
        /// Dimension d.
        #[arg(long)]
        dim: Option<usize>,
    },
    /// Uncertainty quantification without Monte Carlo (methods.md §6):
    /// fly the CUT points (or random samples for pce-ls) as a campaign of
    /// the scenario, fit polynomial chaos expansions of every law's TCM
    /// sizes, total Δv and flyby errors, sample them, write uq.json and
    /// uq.html; with --against, beside a Monte Carlo campaign's truth.
    Uq {
        /// Scenario TOML (default: the built-in reference scenario);
        /// nav must be "surrogate". The inputs are its errors with σ > 0.
        #[arg(long)]
        scenario: Option<PathBuf>,
        #[command(flatten)]
        ephemeris: EphemerisArgs,
        /// The fit: quadrature on CUT4 or CUT6 points, or least squares.
        #[arg(long, value_enum, default_value = "pce-cut6")]
        method: Method,
        /// Total order p (default: 3 for pce-cut6, 2 for pce-cut4 and
        /// pce-ls).
        #[arg(long)]
        order: Option<usize>,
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
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output directory (the flights are stored as a campaign's parts:
        /// a rerun skips the finished ones).
        #[arg(long, default_value = "uq-europa")]
        out: PathBuf,
        /// The flight software, as for campaign.
        #[arg(long, default_value = "inprocess")]
        link: String,
        /// Seconds between progress lines when stderr is not a terminal.
        #[arg(long, value_name = "SECONDS", default_value = "10", allow_negative_numbers = true, value_parser = positive)]
        progress_every: f64,
    },
    /// Optimise the TCM epochs and the epochs of the tour's designed
    /// maneuvers (EU1) of a scenario for one law's stochastic cost
    /// (methods.md §8): J = Σ‖Δv_maneuver‖ + Σ_k Q(0.95, ‖Δv_k‖) on common
    /// random numbers, under P(final position within R) ≥ p ([optimise]
    /// of the scenario). Writes the optimised scenario (every epoch spelled
    /// out), its nominal (JSON, OEM), evaluations.jsonl (a rerun resumes
    /// from it) and report.md; then flies the rules' and the optimised
    /// schedule on fresh samples with every law of the scenario.
    Optimise {
        /// Scenario TOML (default: the built-in reference scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// The law whose cost is optimised.
        #[arg(long, value_enum)]
        law: Law,
        /// The optimiser.
        #[arg(long, value_enum, default_value = "cobyla")]
        method: OptimiseMethod,
        /// Samples per evaluation (overrides optimise.samples).
        #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
        samples: Option<u64>,
        /// Evaluations at most (overrides optimise.max_evaluations).
        #[arg(long, allow_negative_numbers = true, value_parser = at_least_one)]
        max_evaluations: Option<u64>,
        /// Seed of the evaluations' samples (overrides the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// The final-dispersion bound R, km (overrides optimise.final_position_km).
        #[arg(long, allow_negative_numbers = true, value_parser = positive)]
        final_position_km: Option<f64>,
        /// COBYLA's initial step, as a fraction of each window.
        #[arg(long, default_value = "0.25", allow_negative_numbers = true, value_parser = positive)]
        rho_begin: f64,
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
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output directory.
        #[arg(long, default_value = "optimise-europa")]
        out: PathBuf,
        /// Seconds between progress lines of the verification campaigns.
        #[arg(long, value_name = "SECONDS", default_value = "10", allow_negative_numbers = true, value_parser = positive)]
        progress_every: f64,
    },
    /// The ephemeris: `compare` puts the embedded one beside a kernel.
    Ephemeris {
        #[command(subcommand)]
        action: EphemerisAction,
    },
}

#[derive(Subcommand)]
enum EphemerisAction {
    /// Over the nominal's phase: the embedded Sun, Earth and moons against
    /// the chosen ephemeris (km, arcsec, m/s), the Sun's pull on the
    /// spacecraft, a propagation of the phase on each, and the station's
    /// range and range-rate.
    Compare {
        #[command(flatten)]
        ephemeris: EphemerisArgs,
        /// Nominal file (default: the built-in one).
        #[arg(long)]
        nominal: Option<PathBuf>,
        /// Also write the comparison as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Where each group of bodies' ephemeris comes from.
#[derive(clap::Args, Clone, Default)]
struct EphemerisArgs {
    /// The Sun and the Earth: "embedded" (the analytic ephemeris) or a
    /// planetary SPK kernel such as de440.bsp (feature spice; overrides
    /// the scenario's ephemeris.planets).
    #[arg(long, value_name = "embedded|FILE")]
    planets: Option<String>,
    /// The Galilean moons: "embedded" or a Jovian satellite SPK kernel
    /// such as jup365.bsp (feature spice; overrides ephemeris.moons).
    #[arg(long, value_name = "embedded|FILE")]
    moons: Option<String>,
}

impl EphemerisArgs {
    /// `c` with the flags given put over it.
    fn over(&self, mut c: EphemerisChoice) -> EphemerisChoice {
        if let Some(p) = &self.planets {
            c.planets = Source::from(p.clone());
        }
        if let Some(m) = &self.moons {
            c.moons = Source::from(m.clone());
        }
        c
    }

    /// The choice, opened over `start..end` with the campaigns' margin.
    fn open(&self, start: Epoch, end: Epoch) -> Result<ChosenEphemeris, String> {
        let margin = 2.0 * sim_host::physics::ephemeris::DAY_S;
        self.over(EphemerisChoice::default()).open(Epoch(start.0 - margin), Epoch(end.0 + margin)).map_err(|e| e.to_string())
    }
}

fn read_nominal(file: Option<&Path>) -> Result<Nominal, String> {
    let text = match file {
        Some(p) => std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?,
        None => sim_host::tour::nominal::BUILTIN_NOMINAL_JSON.to_string(),
    };
    serde_json::from_str(&text).map_err(|e| format!("nominal file: {e}"))
}

/// The planned events (scenario-juice-europa.md): label, date, altitude
/// km, v∞ km/s, latitude °, longitude °, period after (d).
const PLANNED: [(&str, &str, f64, f64, f64, f64, f64); 4] = [
    ("5G5", "2030-09-03", 1282.0, 6.5, -3.0, 273.0, 14.8),
    ("6E1", "2030-09-17", 403.0, 3.7, -47.0, 188.0, 14.2),
    ("7E2", "2030-10-01", 403.0, 3.7, 47.0, 179.0, 14.3),
    ("8C1", "2030-10-13", 412.0, 5.0, 0.0, 108.0, 19.7),
];

/// The flyby table of `n`: beside the planned table of the spec for the
/// built-in Europa phase, beside the tour file's planned epochs otherwise.
fn print_table(n: &Nominal) {
    if n.spec != TourSpec::europa_phase() {
        print_tour_table(n);
        return;
    }
    println!(
        "{:<4} {:<27} {:>9} {:>9} {:>8} {:>8} {:>8} | planned: {:<10} {:>6} {:>4} {:>5} {:>5} {:>5}",
        "", "C/A epoch", "alt km", "v∞ km/s", "lat °", "lon °", "P d", "date", "alt", "v∞", "lat", "lon", "P"
    );
    for (e, p) in n.events.iter().zip(PLANNED) {
        println!(
            "{:<4} {:<27} {:>9.3} {:>9.3} {:>8.3} {:>8.2} {:>8.2} | {:>18} {:>6.0} {:>4.1} {:>5.0} {:>5.0} {:>5.1}",
            e.label,
            e.epoch_tdb,
            e.altitude_km,
            e.vinf_kms,
            e.latitude_deg,
            e.longitude_deg,
            e.period_after_days,
            p.1,
            p.2,
            p.3,
            p.4,
            p.5,
            p.6
        );
    }
    // The design meets each altitude and 6E1's latitude by construction;
    // the other angles are free, and a reader comparing with the planned
    // table should be told.
    let off = |a: f64, b: f64| (a - b + 180.0).rem_euclid(360.0) - 180.0;
    let far: Vec<String> = n
        .events
        .iter()
        .zip(PLANNED)
        .filter(|(e, p)| off(e.longitude_deg, p.5).abs() > 10.0)
        .map(|(e, p)| format!("{} {:.0}° against {:.0}°", e.label, e.longitude_deg, p.5))
        .collect();
    if !far.is_empty() {
        println!(
            "longitudes are not design targets (each altitude and 6E1's latitude are): they fall where the feasible tour nearest \
             its Lambert-arc guess puts them, so {} differ from the planned table",
            far.join(", ")
        );
    }
    for (m, dv) in n.maneuvers.iter().zip(&n.maneuvers_dv_mps) {
        println!("EU1 at {}: {dv:.3} m/s (planned 19.452 m/s)", iso_tdb(m.epoch));
    }
    print_whole_phase(n);
}

fn print_whole_phase(n: &Nominal) {
    let m = &n.whole_phase_misses;
    println!(
        "one propagation of the whole phase from the start state misses the altitudes by {} m (the flybys amplify rounding 10³–10⁴× each)",
        m.iter().take(n.events.len()).map(|v| format!("{:.3}", 1e3 * v)).collect::<Vec<_>>().join(", ")
    );
}

/// The flyby table of a tour from a file: each C/A beside its planned
/// epoch, then the maneuvers.
fn print_tour_table(n: &Nominal) {
    println!("{}", n.spec.name);
    println!(
        "{:<6} {:<9} {:<27} {:>9} {:>9} {:>8} {:>8} {:>8} {:>10}",
        "", "moon", "C/A epoch", "alt km", "v∞ km/s", "lat °", "lon °", "P d", "shift h"
    );
    for (e, f) in n.events.iter().zip(&n.spec.flybys) {
        println!(
            "{:<6} {:<9} {:<27} {:>9.3} {:>9.3} {:>8.3} {:>8.2} {:>8.2} {:>+10.2}",
            e.label,
            f.body.name(),
            e.epoch_tdb,
            e.altitude_km,
            e.vinf_kms,
            e.latitude_deg,
            e.longitude_deg,
            e.period_after_days,
            (e.epoch.0 - f.epoch_guess.0) / 3600.0
        );
    }
    for ((m, spec), dv) in n.maneuvers.iter().zip(&n.spec.maneuvers).zip(&n.maneuvers_dv_mps) {
        let how = if spec.fixed_dv_kms.is_some() { "fixed" } else { "designed" };
        println!("{} at {}: {dv:.3} m/s ({how})", spec.label, iso_tdb(m.epoch));
    }
    print_whole_phase(n);
}

fn run(cli: Cli) -> Result<ExitCode, String> {
    let eph = AnalyticEphemeris;
    match cli.command {
        Command::Nominal { ephemeris, design, tour, min_eu1, file, out, oem } => {
            // One ephemeris, opened once, over the phase designed or stored.
            let stored = if design { None } else { Some(read_nominal(file.as_deref())?) };
            let spec = match (&stored, &tour) {
                (Some(n), _) => n.spec.clone(),
                (None, Some(p)) => TourSpec::load(p).map_err(|e| e.to_string())?,
                (None, None) => TourSpec::europa_phase(),
            };
            let eph = ephemeris.open(spec.start, spec.end)?;
            let nominal = if let Some(stored) = stored {
                let s = Shooting::new(stored.spec.clone(), &eph, stored.tolerances);
                if stored.ephemeris == eph.describe() {
                    // Verify: rebuild from the stored periapses and re-propagate.
                    let again = s.nominal(&stored.design()).map_err(|e| e.to_string())?;
                    for (a, b) in again.events.iter().zip(&stored.events) {
                        if (a.altitude_km - b.altitude_km).abs() > 1e-2 || (a.epoch.0 - b.epoch.0).abs() > 1e-2 {
                            return Err(format!(
                                "stored nominal does not re-propagate: {} at {} km vs {} km",
                                a.label, a.altitude_km, b.altitude_km
                            ));
                        }
                    }
                    again
                } else {
                    // Shot on another ephemeris: its legs meet only there.
                    let d = s.reconverge(&stored.design()).map_err(|e| {
                        format!("the stored nominal ({}) does not re-converge on {}: {e}", stored.ephemeris, eph.describe())
                    })?;
                    let again = s.nominal(&d).map_err(|e| e.to_string())?;
                    let shifts: Vec<String> = again
                        .events
                        .iter()
                        .zip(&stored.events)
                        .map(|(a, b)| format!("{} {:+.1} s", a.label, a.epoch.0 - b.epoch.0))
                        .collect();
                    eprintln!(
                        "re-converged from the stored nominal ({}) on {}: maneuvers {:.3} → {:.3} m/s ({:+.2} mm/s), C/A epochs {}",
                        stored.ephemeris,
                        again.ephemeris,
                        stored.maneuvers_dv_mps.iter().sum::<f64>(),
                        again.maneuvers_dv_mps.iter().sum::<f64>(),
                        1e3 * (again.maneuvers_dv_mps.iter().sum::<f64>() - stored.maneuvers_dv_mps.iter().sum::<f64>()),
                        shifts.join(", ")
                    );
                    again
                }
            } else {
                let s = Shooting::new(spec, &eph, sim_host::tour::nominal::design_tolerances());
                let mut d =
                    s.solve(|i, r| eprintln!("shooting iteration {i}: largest scaled residual {r:.3e}")).map_err(|e| e.to_string())?;
                if min_eu1 > 0 {
                    d = s.minimise_maneuver(&d, min_eu1, |i, v| eprintln!("|Δv| iteration {i}: {v:.4} m/s")).map_err(|e| e.to_string())?;
                }
                let n = s.nominal(&d).map_err(|e| e.to_string())?;
                s.check(&n).map_err(|e| format!("{}: {e}", n.spec.name))?;
                n
            };
            print_table(&nominal);
            let json = serde_json::to_string_pretty(&nominal).map_err(|e| e.to_string())?;
            std::fs::write(&out, json).map_err(|e| format!("{}: {e}", out.display()))?;
            let kvn = sim_host::tour::oem::nominal_kvn(&nominal, &eph)?;
            std::fs::write(&oem, kvn).map_err(|e| format!("{}: {e}", oem.display()))?;
            eprintln!("wrote {} and {}", out.display(), oem.display());
        }
        Command::Uplink { law, scenario, nominal, onboard, end_state, out, frame } => {
            let (plan, rows) = match &scenario {
                Some(file) => {
                    let sc = if file == "reference" {
                        Scenario::reference()
                    } else {
                        Scenario::load(Path::new(file)).map_err(|e| e.to_string())?
                    };
                    let c = Campaign::new(Scenario { laws: vec![law], ..sc }).map_err(|e| e.to_string())?;
                    let plan = c.plan(law).ok_or("the scenario builds no plan for this law")?.clone();
                    let rows = c
                        .manifest
                        .timeline
                        .iter()
                        .map(|t| [t.od_start_tdb.clone(), t.od_end_tdb.clone(), t.tcm_tdb.clone(), t.before.clone()])
                        .collect();
                    (plan, rows)
                }
                None => {
                    let text = match &nominal {
                        Some(p) => std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?,
                        None => sim_host::tour::nominal::BUILTIN_NOMINAL_JSON.to_string(),
                    };
                    let n: Nominal = serde_json::from_str(&text).map_err(|e| format!("nominal file: {e}"))?;
                    let settings = UplinkSettings {
                        nav: if onboard { NavSource::OnboardFilter } else { NavSource::GroundFix },
                        target_end_state: end_state,
                        ..UplinkSettings::default()
                    };
                    let (plan, opps) = build_plan(&n, &eph, law, &settings).map_err(|e| e.to_string())?;
                    let rows =
                        opps.iter().map(|o| [iso_tdb(o.od_start), iso_tdb(o.od_end), iso_tdb(o.tcm), o.before.clone()]).collect::<Vec<_>>();
                    (plan, rows)
                }
            };
            println!("{:<4} {:<31} {:<31} {:<31} before", "TCM", "OD arc start", "cut-off", "TCM epoch");
            for (k, [start, end, tcm, before]) in rows.iter().enumerate() {
                println!("{:<4} {start:<31} {end:<31} {tcm:<31} {before}", k + 1);
            }
            for k in 0..plan.tcms.len() {
                if let Some(p) = plan.posedness(k) {
                    println!(
                        "TCM {}: {} rows ahead, {} unknowns{}",
                        k + 1,
                        p.rows,
                        p.unknowns,
                        if p.over_determined() { " (least squares)" } else { "" }
                    );
                }
            }
            let json = serde_json::to_string_pretty(&plan).map_err(|e| e.to_string())?;
            std::fs::write(&out, json).map_err(|e| format!("{}: {e}", out.display()))?;
            let mut buf = vec![0u8; 1 << 17];
            let bytes = plan.encode(&mut buf).map_err(|_| "plan frame exceeds 128 KiB".to_string())?;
            std::fs::write(&frame, bytes).map_err(|e| format!("{}: {e}", frame.display()))?;
            eprintln!("wrote {} and {} ({} bytes)", out.display(), frame.display(), bytes.len());
        }
        Command::Campaign {
            scenario,
            ephemeris,
            samples,
            seed,
            laws,
            nav,
            recentre_passes,
            guidance,
            guidance_passes,
            tg_solve,
            threads,
            shard,
            emit_sbatch,
            sbatch_time,
            sbatch_mem,
            sbatch_partition,
            out,
            link,
            restart,
            link_timeout_ms,
            progress_every,
        } => {
            let mut sc = match &scenario {
                Some(p) => Scenario::load(p).map_err(|e| e.to_string())?,
                None => Scenario::reference(),
            };
            sc.ephemeris = ephemeris.over(sc.ephemeris);
            sc.samples = samples.unwrap_or(sc.samples);
            sc.seed = seed.unwrap_or(sc.seed);
            if let Some(l) = laws {
                sc.laws = l;
            }
            sc.nav = nav.unwrap_or(sc.nav);
            sc.filter.recentre_passes = recentre_passes.unwrap_or(sc.filter.recentre_passes);
            if let Some(g) = &guidance {
                sc.guidance.set(g)?;
            }
            sc.guidance.passes = guidance_passes.unwrap_or(sc.guidance.passes);
            sc.guidance.tg_solve = tg_solve.unwrap_or(sc.guidance.tg_solve);
            sc.check_passes().map_err(|e| e.to_string())?;
            if let Some(file) = emit_sbatch {
                let count = match &shard {
                    Some(s) => Shard::parse(s, Some("0")).map_err(|e| e.to_string())?.count,
                    None => 1,
                };
                let job = SbatchJob {
                    scenario: scenario.as_deref(),
                    tasks: count,
                    threads: threads.unwrap_or(1),
                    time: &sbatch_time,
                    mem: &sbatch_mem,
                    partition: sbatch_partition.as_deref(),
                    out: &out,
                    link: &link,
                };
                return emit_sbatch_script(&sc, &job, &file).map(|()| ExitCode::SUCCESS);
            }
            let shard = match &shard {
                Some(s) => Shard::parse(s, Shard::index_from_env().as_deref()).map_err(|e| e.to_string())?,
                None => Shard::ALL,
            };
            let link = LinkChoice { name: link, restart, timeout: std::time::Duration::from_millis(link_timeout_ms) };
            let every = std::time::Duration::from_secs_f64(progress_every);
            return run_campaign(sc, shard, &Flight { threads, out: &out, link: &link, every });
        }
        Command::Status { dir, shards } => {
            let m = Manifest::load(&dir).map_err(|e| e.to_string())?;
            let st = m.status(&dir);
            println!(
                "{}: campaign {} ({}), {} parts of {} samples: {} done, {} missing ({} of them corrupt, {} outdated), {} stale temporaries",
                dir.display(),
                m.scenario.name,
                m.fingerprint,
                m.parts,
                m.scenario.part_size,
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
            return Ok(if st.missing.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(3) });
        }
        Command::Merge { dir } => {
            let m = Manifest::load(&dir).map_err(|e| e.to_string())?;
            let records = m.read_all(&dir).map_err(|e| e.to_string())?;
            let summary = Summary::of(&m, &records);
            report::write(&dir, &summary, &records, true).map_err(|e| e.to_string())?;
            print_summary(&summary);
            eprintln!("wrote {} and {}", dir.join("summary.json").display(), dir.join("report.html").display());
        }
        Command::Report { dir } => {
            let m = Manifest::load(&dir).map_err(|e| e.to_string())?;
            let records = m.read_all(&dir).map_err(|e| e.to_string())?;
            report::write(&dir, &Summary::of(&m, &records), &records, false).map_err(|e| e.to_string())?;
            eprintln!("wrote {}", dir.join("report.html").display());
        }
        Command::Compare { dirs, out } => {
            let mut c = Vec::new();
            for d in &dirs {
                let path = d.join("summary.json");
                let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
                let summary: Summary = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
                let name = d.file_name().map_or_else(|| d.display().to_string(), |n| n.to_string_lossy().into_owned());
                c.push(sim_host::campaign::compare::Compared { label: name, summary });
            }
            for d in sim_host::campaign::compare::differences(&c) {
                eprintln!("note: {d}");
            }
            println!("{}", sim_host::campaign::compare::text(&c));
            std::fs::write(&out, sim_host::campaign::compare::html(&c)).map_err(|e| format!("{}: {e}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        Command::Propagate { ephemeris, from, to, state, stm, tol, out } => {
            let (t0, t1) = (parse_epoch(&from).map_err(|e| e.to_string())?, parse_epoch(&to).map_err(|e| e.to_string())?);
            let x0: [f64; 6] = state.try_into().map_err(|_| "--state needs six numbers".to_string())?;
            let eph = ephemeris.open(Epoch(t0.0.min(t1.0)), Epoch(t0.0.max(t1.0)))?;
            let prop = Propagator {
                dynamics: Dynamics::new(&eph, ForceSettings::FULL),
                tol: Tolerances { rtol: tol, atol: tol, ..Tolerances::default() },
            };
            let traj = prop.propagate(t0, &x0, &[t1], &[], &[], stm).map_err(|e| e.to_string())?;
            let s = &traj.samples[0];
            let json = serde_json::json!({
                "from_tdb": iso_tdb(t0), "to_tdb": iso_tdb(t1), "epoch_tdb_s": s.epoch.0,
                "state_km_kms": s.state, "stm": s.stm.map(|m| m.0), "stats": traj.stats, "ephemeris": eph.describe(),
            });
            let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
            match out {
                Some(p) => std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?,
                None => println!("{text}"),
            }
        }
        Command::Cut { order, dim } => match dim {
            Some(d) => {
                let r = CutRule::new(order, d).map_err(|e| e.to_string())?;
                let names = ["r1", "r2", "r3"];
                println!("CUT{order} in {d} dimensions: {} points (exact to degree {})", r.points.len(), r.exact_degree());
                for (n, x) in names.iter().zip(&r.radii) {
                    println!("  {n} = {x:.15}");
                }
                for (k, w) in r.weights.iter().enumerate() {
                    println!("  w{k} = {w:.15e}");
                }
                println!("largest moment residual over every monomial of degree ≤ {}: {:.3e}", r.exact_degree(), r.moment_residual());
            }
            None => {
                let ok = sim_host::uq::cut::positive_dimensions(order);
                if order != 4 && order != 6 {
                    return Err(sim_host::uq::cut::CutError::UnknownOrder(order).to_string());
                }
                println!("{:>3} {:>7} {:>14}", "d", "points", "w0");
                for d in 1..=16 {
                    match ok.contains(&d).then(|| CutRule::new(order, d)) {
                        Some(Ok(r)) => println!("{d:>3} {:>7} {:>14.6e}", r.points.len(), r.weights[0]),
                        _ => println!("{d:>3} {:>7} {:>14}", CutRule::expected_points(order, d), "no positive solution"),
                    }
                }
            }
        },
        Command::Uq { scenario, ephemeris, method, order, samples, draws, laws, seed, against, threads, out, link, progress_every } => {
            let mut sc = match &scenario {
                Some(p) => Scenario::load(p).map_err(|e| e.to_string())?,
                None => Scenario::reference(),
            };
            sc.ephemeris = ephemeris.over(sc.ephemeris);
            if let Some(l) = laws {
                sc.laws = l;
            }
            sc.seed = seed.unwrap_or(sc.seed);
            let settings = UqSettings { method, order: order.unwrap_or(method.default_order()), samples, draws: draws as usize };
            let link = LinkChoice { name: link, restart: false, timeout: std::time::Duration::from_millis(5000) };
            let every = std::time::Duration::from_secs_f64(progress_every);
            return run_uq(sc, settings, against.as_deref(), &Flight { threads, out: &out, link: &link, every });
        }
        Command::Optimise {
            scenario,
            law,
            method,
            samples,
            max_evaluations,
            seed,
            final_position_km,
            rho_begin,
            x_tol,
            fd_step,
            noise_seeds,
            verify_samples,
            verify_seed,
            threads,
            out,
            progress_every,
        } => {
            let mut sc = match &scenario {
                Some(p) => Scenario::load(p).map_err(|e| e.to_string())?,
                None => Scenario::reference(),
            };
            sc.seed = seed.unwrap_or(sc.seed);
            sc.optimise.samples = samples.unwrap_or(sc.optimise.samples);
            sc.optimise.max_evaluations = max_evaluations.map_or(sc.optimise.max_evaluations, |n| n as usize);
            sc.optimise.final_position_km = final_position_km.unwrap_or(sc.optimise.final_position_km);
            let settings = OptimiseSettings { method, max_evaluations: sc.optimise.max_evaluations, rho_begin, x_tol, fd_step };
            let verify = (verify_samples > 0).then(|| (verify_samples, verify_seed.unwrap_or(sc.seed.wrapping_add(1))));
            let link = LinkChoice { name: "inprocess".into(), restart: false, timeout: std::time::Duration::from_millis(5000) };
            let every = std::time::Duration::from_secs_f64(progress_every);
            let fly = Flight { threads, out: &out, link: &link, every };
            return run_optimise(sc, law, &settings, noise_seeds, verify, &fly);
        }
        Command::Ephemeris { action: EphemerisAction::Compare { ephemeris, nominal, out } } => {
            let n = read_nominal(nominal.as_deref())?;
            let other = ephemeris.open(n.spec.start, n.spec.end)?;
            let c = sim_host::studies::ephemeris::compare(&n, &ChosenEphemeris::embedded(), &other).map_err(|e| e.to_string())?;
            println!("{}", c.table());
            if let Some(p) = out {
                let json = serde_json::to_string_pretty(&c).map_err(|e| e.to_string())?;
                std::fs::write(&p, json).map_err(|e| format!("{}: {e}", p.display()))?;
                eprintln!("wrote {}", p.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// A whole number of at least 1.
fn at_least_one(text: &str) -> Result<u64, String> {
    match text.trim().parse::<i128>() {
        Ok(n) if n >= 1 => u64::try_from(n).map_err(|_| format!("{n} is too large")),
        Ok(n) => Err(format!("{n}: expected a whole number of at least 1")),
        Err(_) => Err(format!("{text:?}: expected a whole number of at least 1")),
    }
}

/// A finite number above 0.
fn positive(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("{x}: expected a number above 0")),
        Err(_) => Err(format!("{text:?}: expected a number above 0")),
    }
}

/// Fly the parts of `shard`, then merge if every part is done. On SIGINT
/// or SIGTERM: drop the part in flight, say what is stored, exit 130.
fn run_campaign(sc: Scenario, shard: Shard, fly: &Flight) -> Result<ExitCode, String> {
    let t0 = Instant::now();
    let campaign = Campaign::new(sc).map_err(|e| e.to_string())?;
    let m = &campaign.manifest;
    let out = fly.out;
    announce(&campaign, shard, t0);
    if let Some(code) = fly_parts(&campaign, shard, fly)? {
        return Ok(code);
    }
    match m.read_all(out) {
        Ok(records) => {
            let summary = Summary::of(m, &records);
            report::write(out, &summary, &records, true).map_err(|e| e.to_string())?;
            print_summary(&summary);
            eprintln!("wrote {} and {}", out.join("summary.json").display(), out.join("report.html").display());
        }
        Err(CampaignError::Incomplete { missing, parts, .. }) => {
            eprintln!("{missing} of {parts} parts are still to fly in other shards; then: sim-host merge {}", out.display());
        }
        Err(e) => return Err(e.to_string()),
    }
    Ok(ExitCode::SUCCESS)
}

/// A PCE run: check everything (the Monte Carlo campaign compared with
/// included), fly the points, fit, sample, write uq.json and uq.html.
fn run_uq(sc: Scenario, settings: UqSettings, against: Option<&Path>, fly: &Flight) -> Result<ExitCode, String> {
    let t0 = Instant::now();
    let out = fly.out;
    let seed = sc.seed;
    let run = sim_host::uq::run::prepare(sc, settings).map_err(|e| e.to_string())?;
    let mc = match against {
        Some(dir) => {
            let m = Manifest::load(dir).map_err(|e| e.to_string())?;
            sim_host::uq::run::same_scenario(&run.campaign.manifest, &m).map_err(|e| format!("{}: {e}", dir.display()))?;
            let records = m.read_all(dir).map_err(|e| e.to_string())?;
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
    if let Some(code) = fly_parts(&run.campaign, Shard::ALL, fly)? {
        return Ok(code);
    }
    let records = run.campaign.manifest.read_all(out).map_err(|e| e.to_string())?;
    let t1 = Instant::now();
    let fitted = run.fit(&records, seed, mc.as_ref().map(|(m, r)| (m, &r[..]))).map_err(|e| e.to_string())?;
    eprintln!("fitted and sampled {} times in {:.2} s", settings.draws, t1.elapsed().as_secs_f64());
    let names = sim_host::uq::run::sampled_names(&run.campaign.manifest);
    let shown: Vec<&str> = names.iter().map(String::as_str).filter(|n| !n.ends_with(".epoch_s") && !n.contains(".dv_")).collect();
    println!("{}", fitted.result.table(&shown));
    sim_host::uq::report::write(out, &fitted, &names, mc.as_ref().map(|(_, r)| &r[..])).map_err(|e| e.to_string())?;
    eprintln!("wrote {} and {}", out.join("uq.json").display(), out.join("uq.html").display());
    Ok(ExitCode::SUCCESS)
}

/// An optimisation: check everything, measure the noise if asked, run the
/// driver on its log, write the optimised scenario, nominal and report,
/// then fly the verification campaigns and complete the report.
fn run_optimise(
    sc: Scenario,
    law: Law,
    settings: &OptimiseSettings,
    noise_seeds: u64,
    verify: Option<(u64, u64)>,
    fly: &Flight,
) -> Result<ExitCode, String> {
    use sim_host::optimise::driver::{minimise, DriverError, Log};
    use sim_host::optimise::run::{report, verify as verified, Noise, Reported, Run};
    let t0 = Instant::now();
    let out = fly.out;
    let run = Run::prepare(sc, law).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let log_path = out.join("evaluations.jsonl");
    let mut log = Log::open(&log_path, &run.identity(settings)).map_err(|e| e.to_string())?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(fly.threads.unwrap_or(0)).build().map_err(|e| e.to_string())?;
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
        match log.to_replay() {
            0 => String::new(),
            n => format!("; resuming: {n} evaluations in {}", log_path.display()),
        }
    );
    interrupt::install();
    let noise = if noise_seeds > 0 {
        let seeds: Vec<u64> = (0..noise_seeds).map(|k| run.eval.seed.wrapping_add(k)).collect();
        let mut j = Vec::new();
        for &s in &seeds {
            let e = pool.install(|| run.evaluate_with_seed(&run.start, s))?;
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
    let mut on_entry = |e: &sim_host::optimise::driver::Entry, b: &sim_host::optimise::driver::Entry| {
        let within = e.value.detail.pointer("/cost/final_within").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        eprintln!(
            "evaluation {} (of at most {}): J {:.3} m/s, P(final ≤ {} km) {:.4}, {}; best {:.3} m/s (evaluation {}){}; {} elapsed",
            e.index,
            settings.max_evaluations,
            e.value.objective,
            run.scenario.optimise.final_position_km,
            within,
            if e.feasible() { "feasible" } else { "infeasible" },
            b.value.objective,
            b.index,
            if b.feasible() { "" } else { ", infeasible" },
            sim_host::campaign::progress::duration(t1.elapsed().as_secs_f64())
        );
    };
    let outcome = match pool.install(|| minimise(&run, &run.start, settings, &mut log, &mut on_entry)) {
        Err(DriverError::Stopped { .. }) if interrupt::requested() => {
            eprintln!("interrupted: the evaluations so far are in {}; the same command resumes from them", log_path.display());
            return Ok(ExitCode::from(130));
        }
        other => other.map_err(|e| e.to_string())?,
    };
    let wall_s = t1.elapsed().as_secs_f64();
    let best_scenario = run.scenario_of(&outcome.best)?;
    let toml = toml::to_string(&best_scenario).map_err(|e| e.to_string())?;
    let head = format!(
        "# {} optimised for {} by `sim-host optimise` ({} evaluations, {}).\n# J = {:.3} m/s on its {} samples; every epoch spelled out.\n\n",
        run.scenario.name,
        law.name().to_uppercase(),
        outcome.entries.len(),
        outcome.status,
        outcome.best.value.objective,
        run.eval.samples
    );
    std::fs::write(out.join("scenario.toml"), head + &toml).map_err(|e| e.to_string())?;
    let flown = Campaign::flown_nominal(&best_scenario).map_err(|e| e.to_string())?;
    let json = serde_json::to_string_pretty(flown.nominal()).map_err(|e| e.to_string())?;
    std::fs::write(out.join("nominal.json"), json).map_err(|e| e.to_string())?;
    std::fs::write(out.join("nominal.oem"), sim_host::tour::oem::nominal_kvn(flown.nominal(), flown.ephemeris())?)
        .map_err(|e| e.to_string())?;
    let start = outcome.entries.first().cloned().ok_or("no evaluation")?;
    let mut reported = Reported {
        run: &run,
        settings,
        entries: &outcome.entries,
        best: &outcome.best,
        status: &outcome.status,
        wall_s,
        threads,
        noise: noise.as_ref(),
        verified: &[],
    };
    std::fs::write(out.join("report.md"), report(&reported)).map_err(|e| e.to_string())?;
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
    let mut checks = Vec::new();
    if let Some((samples, seed)) = verify {
        let fresh = |s: &Scenario| Scenario { samples, seed, ..s.clone() };
        let mut flown = Vec::new();
        for (name, s) in [("rules", fresh(&run.scenario)), ("optimised", fresh(&best_scenario))] {
            let dir = out.join("verify").join(name);
            let campaign = Campaign::new(s).map_err(|e| e.to_string())?;
            eprintln!("verification, {name} schedule: {samples} fresh samples of seed {seed} per law in {}", dir.display());
            if let Some(code) = fly_parts(&campaign, Shard::ALL, &Flight { out: &dir, ..*fly })? {
                return Ok(code);
            }
            let records = campaign.manifest.read_all(&dir).map_err(|e| e.to_string())?;
            let summary = Summary::of(&campaign.manifest, &records);
            report::write(&dir, &summary, &records, true).map_err(|e| e.to_string())?;
            let mps: f64 = campaign.nominal().maneuvers_dv_mps.iter().sum();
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
        std::fs::write(out.join("report.md"), report(&reported)).map_err(|e| e.to_string())?;
    }
    let result = serde_json::json!({
        "law": law, "status": outcome.status, "evaluations": outcome.entries.len(), "wall_s": wall_s, "threads": threads,
        "start": start, "best": outcome.best, "noise": noise, "verification": checks,
    });
    std::fs::write(out.join("result.json"), serde_json::to_string_pretty(&result).unwrap_or_default()).map_err(|e| e.to_string())?;
    eprintln!("wrote {}/report.md and result.json", out.display());
    Ok(ExitCode::SUCCESS)
}

/// The campaign's header lines: identity, size, ephemeris, timeline.
fn announce(campaign: &Campaign, shard: Shard, t0: Instant) {
    let m = &campaign.manifest;
    eprintln!(
        "campaign {} ({}): {} samples × {} laws, seed {}, {} parts of {}, shard {}/{}, prepared in {:.1} s",
        m.scenario.name,
        m.fingerprint,
        m.scenario.samples,
        m.scenario.laws.len(),
        m.scenario.seed,
        m.parts,
        m.scenario.part_size,
        shard.index,
        shard.count,
        t0.elapsed().as_secs_f64()
    );
    eprintln!("  ephemeris: {}", m.ephemeris);
    if let Some(d) = &m.design {
        eprintln!("  samples: {d}");
    }
    for (k, t) in m.timeline.iter().enumerate() {
        eprintln!("  TCM {}: OD {} .. {}, TCM {} (before {})", k + 1, t.od_start_tdb, t.od_end_tdb, t.tcm_tdb, t.before);
    }
}

/// Fly the parts of `shard` not yet stored, with progress; on SIGINT or
/// SIGTERM drop the part in flight, say what is stored and give exit
/// status 130.
fn fly_parts(campaign: &Campaign, shard: Shard, fly: &Flight) -> Result<Option<ExitCode>, String> {
    let m = &campaign.manifest;
    let Flight { threads, out, link, every } = *fly;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.unwrap_or(0)).build().map_err(|e| e.to_string())?;
    let t1 = Instant::now();
    let factory = link_factory(campaign, link)?;
    let progress = Progress::new("samples", campaign.shard_samples(shard), every);
    interrupt::install();
    let run = pool.install(|| campaign.run(out, shard, factory.as_ref(), &|failed| progress.add(failed)));
    progress.finish();
    let (flown, found) = match run {
        Err(CampaignError::Interrupted) => {
            let st = m.status(out);
            eprintln!(
                "interrupted: {} of {} parts are stored in {} (the part in flight was dropped); the same command resumes from them",
                st.done.len(),
                m.parts,
                out.display()
            );
            return Ok(Some(ExitCode::from(130)));
        }
        other => other.map_err(|e| e.to_string())?,
    };
    let secs = t1.elapsed().as_secs_f64();
    let n = campaign.shard_samples(shard);
    eprintln!(
        "{flown} parts flown, {found} found done; {n} samples × {} laws in {secs:.2} s on {} threads ({:.1} samples/s)",
        m.scenario.laws.len(),
        pool.current_num_threads(),
        n as f64 * m.scenario.laws.len() as f64 / secs
    );
    Ok(None)
}

/// How the parts are flown: threads, directory, link, progress cadence.
#[derive(Clone, Copy)]
struct Flight<'a> {
    threads: Option<usize>,
    out: &'a Path,
    link: &'a LinkChoice,
    every: std::time::Duration,
}

/// `--link` and its options.
// Without the ipc-link feature only `name` is read.
#[cfg_attr(not(feature = "ipc-link"), allow(dead_code))]
struct LinkChoice {
    name: String,
    restart: bool,
    timeout: std::time::Duration,
}

/// The flight-software link named by `--link`.
fn link_factory(campaign: &Campaign, link: &LinkChoice) -> Result<Box<LinkFactory<'static>>, String> {
    if link.name == "inprocess" {
        return Ok(Box::new(sim_host::campaign::in_process));
    }
    if link.name == "ipc" {
        return ipc_factory(link);
    }
    let Some(path) = link.name.strip_prefix("fmu=") else {
        return Err(format!("--link {}: expected \"inprocess\", \"fmu=PATH\" or \"ipc\"", link.name));
    };
    fmu_factory(campaign, Path::new(path))
}

#[cfg(feature = "ipc-link")]
fn ipc_factory(link: &LinkChoice) -> Result<Box<LinkFactory<'static>>, String> {
    let settings = sim_host::links::ipc::IpcSettings::beside_current_exe(link.timeout, link.restart);
    Ok(Box::new(move |_law, plan: &guidance_core::plan::Plan| {
        let spawn = || sim_host::links::ipc::IpcLink::spawn(&settings, plan);
        // With --restart a flight process lost at start-up is started again.
        let link = match spawn() {
            Err(e) if settings.restart => {
                eprintln!("{e}; starting it again");
                spawn()
            }
            other => other,
        };
        link.map(|l| Box::new(l) as Box<dyn sim_host::links::FlightLink>)
    }))
}

#[cfg(not(feature = "ipc-link"))]
fn ipc_factory(_link: &LinkChoice) -> Result<Box<LinkFactory<'static>>, String> {
    Err("--link ipc: this sim-host is built without the ipc-link feature (cargo build --features ipc-link)".into())
}

#[cfg(feature = "fmu-link")]
fn fmu_factory(campaign: &Campaign, path: &Path) -> Result<Box<LinkFactory<'static>>, String> {
    let plan = campaign.manifest.scenario.laws.first().and_then(|&l| campaign.plan(l)).ok_or("no law to fly")?;
    let fmu = sim_host::links::fmu::FmuImport::load(path, plan)?;
    Ok(Box::new(move |law, plan: &guidance_core::plan::Plan| {
        fmu.link(law, plan).map(|l| Box::new(l) as Box<dyn sim_host::links::FlightLink>)
    }))
}

#[cfg(not(feature = "fmu-link"))]
fn fmu_factory(_campaign: &Campaign, path: &Path) -> Result<Box<LinkFactory<'static>>, String> {
    Err(format!("--link fmu={}: this sim-host is built without the fmu-link feature (cargo build --features fmu-link)", path.display()))
}

/// What `--emit-sbatch` needs besides the scenario.
struct SbatchJob<'a> {
    scenario: Option<&'a Path>,
    tasks: u64,
    threads: usize,
    time: &'a str,
    mem: &'a str,
    partition: Option<&'a str>,
    out: &'a Path,
    link: &'a str,
}

/// Write a Slurm batch script that flies the campaign `sc` as a job array
/// of `job.tasks` tasks, task K running shard K/N into `job.out`; the task
/// that stores the last part writes the summary. Paths are made absolute
/// (a task runs where Slurm starts it) and every scenario override is
/// spelled out, so the script is the whole description of the run.
fn emit_sbatch_script(sc: &Scenario, job: &SbatchJob, file: &Path) -> Result<(), String> {
    let abs = |p: &Path| std::path::absolute(p).map_err(|e| format!("{}: {e}", p.display()));
    let exe = std::env::current_exe().map_err(|e| format!("the sim-host executable: {e}"))?;
    let out = abs(job.out)?;
    let logs = out.join("slurm");
    std::fs::create_dir_all(&logs).map_err(|e| format!("{}: {e}", logs.display()))?;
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
    cmd.extend(["--link".into(), quote(job.link)]);
    for (flag, source) in [("--planets", &sc.ephemeris.planets), ("--moons", &sc.ephemeris.moons)] {
        let arg = match source {
            Source::Embedded => "embedded".into(),
            Source::Spk(p) => path_arg(&abs(Path::new(p))?),
        };
        cmd.extend([flag.into(), arg]);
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
    std::fs::write(file, script).map_err(|e| format!("{}: {e}", file.display()))?;
    eprintln!("wrote {}: {} array tasks; submit with: sbatch {}", file.display(), job.tasks, file.display());
    Ok(())
}

/// The summary's headline table on stdout.
fn print_summary(s: &Summary) {
    println!("{}", report::text_table(s));
}

fn main() -> ExitCode {
    sim_host::campaign::interrupt::end_on_closed_pipe();
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sim-host: {e}");
            ExitCode::FAILURE
        }
    }
}
