//! The argument groups several commands share, flattened into each, and
//! the value parsers of the command line.

use crate::cli::Error;
use guidance_core::Epoch;
use sim_host::campaign::scenario::{GuidanceSettings, Scenario};
use sim_host::links::{LinkOptions, LinkSpec};
use sim_host::physics::choice::{ChosenEphemeris, EphemerisChoice, Source};
use sim_host::physics::ephemeris::DAY_S;
use sim_host::tour::nominal::{Nominal, BUILTIN_NOMINAL_JSON};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where each group of bodies' ephemeris comes from.
#[derive(clap::Args, Clone, Default)]
pub struct EphemerisArgs {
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
    pub fn over(&self, mut c: EphemerisChoice) -> EphemerisChoice {
        if let Some(p) = &self.planets {
            c.planets = Source::from(p.clone());
        }
        if let Some(m) = &self.moons {
            c.moons = Source::from(m.clone());
        }
        c
    }

    /// The choice, opened over `start..end` with the campaigns' margin of
    /// two days each side.
    pub fn open(&self, start: Epoch, end: Epoch) -> Result<ChosenEphemeris, Error> {
        let margin = 2.0 * DAY_S;
        Ok(self.over(EphemerisChoice::default()).open(Epoch(start.0 - margin), Epoch(end.0 + margin))?)
    }
}

/// A scenario named on the command line: a TOML file, or `reference` for
/// the built-in reference scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScenarioFile {
    /// The built-in reference scenario.
    Reference,
    /// A scenario file.
    File(PathBuf),
}

impl std::str::FromStr for ScenarioFile {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(if s == "reference" { ScenarioFile::Reference } else { ScenarioFile::File(PathBuf::from(s)) })
    }
}

impl ScenarioFile {
    /// The output directory a command writes without `--out`:
    /// `{prefix}-europa` for the reference, `{prefix}-STEM` for a file
    /// `STEM.toml`, so that two scenarios never share one by default.
    pub fn default_out(file: Option<&ScenarioFile>, prefix: &str) -> PathBuf {
        let stem = file.and_then(ScenarioFile::path).and_then(Path::file_stem).map_or("europa".into(), |s| s.to_string_lossy());
        PathBuf::from(format!("{prefix}-{stem}"))
    }

    /// The file, if one is named.
    pub fn path(&self) -> Option<&Path> {
        match self {
            ScenarioFile::Reference => None,
            ScenarioFile::File(p) => Some(p),
        }
    }
}

/// The scenario a command flies, and where its bodies' ephemeris comes
/// from.
#[derive(clap::Args, Clone)]
pub struct ScenarioArgs {
    /// Scenario TOML, or "reference" (default: the built-in reference
    /// scenario).
    #[arg(long = "scenario", value_name = "FILE")]
    pub file: Option<ScenarioFile>,
    #[command(flatten)]
    pub ephemeris: EphemerisArgs,
}

impl ScenarioArgs {
    /// The scenario with the ephemeris flags put over its own.
    pub fn load(&self) -> Result<Scenario, Error> {
        let mut sc = load_scenario(self.file.as_ref())?;
        sc.ephemeris = self.ephemeris.over(sc.ephemeris);
        Ok(sc)
    }
}

/// Which designed transfer an Earth–Moon scenario flies, from the command
/// line.
#[derive(clap::Args, Clone, Default)]
pub struct TransferArgs {
    /// An earth-moon or low-thrust scenario: the design.json of `sim-host
    /// nominal --design` it flies (overrides earth_moon.design or
    /// low_thrust.design).
    #[arg(long, value_name = "FILE")]
    pub design: Option<PathBuf>,
    /// An earth-moon scenario: the transfer flown, from 1 as the design's
    /// table numbers them (overrides earth_moon.transfer).
    #[arg(long, value_name = "N")]
    pub transfer: Option<usize>,
}

impl TransferArgs {
    /// Put the flags over `sc`'s `[earth_moon]` or `[low_thrust]` table;
    /// refused on a tour.
    pub fn over(&self, sc: &mut Scenario) -> Result<(), Error> {
        let absolute = |d: &PathBuf| std::fs::canonicalize(d).unwrap_or_else(|_| d.clone()).display().to_string();
        match (sc.earth_moon.as_mut(), sc.low_thrust.as_mut()) {
            (Some(em), _) => {
                if let Some(d) = &self.design {
                    em.design = absolute(d);
                }
                em.transfer = self.transfer.unwrap_or(em.transfer);
                Ok(())
            }
            (None, Some(_)) if self.transfer.is_some() => {
                Err(Error::Refused("--transfer chooses among an earth-moon design's transfers; a low-thrust design has one".into()))
            }
            (None, Some(lt)) => {
                if let Some(d) = &self.design {
                    lt.design = absolute(d);
                }
                Ok(())
            }
            (None, None) if self.design.is_some() || self.transfer.is_some() => Err(Error::Refused(
                "--design and --transfer choose the transfer of an earth-moon or low-thrust scenario; this scenario is a tour's".into(),
            )),
            (None, None) => Ok(()),
        }
    }
}

/// The scenario `file` names, the reference one without it: the one
/// loader of every command.
pub fn load_scenario(file: Option<&ScenarioFile>) -> Result<Scenario, Error> {
    match file.and_then(ScenarioFile::path) {
        Some(p) => Ok(Scenario::load(p)?),
        None => Ok(Scenario::reference()),
    }
}

/// The nominal in `file`, the built-in one without it.
pub fn read_nominal(file: Option<&Path>) -> Result<Nominal, Error> {
    let (text, what) = match file {
        Some(p) => (crate::cli::error::read(p)?, format!("{}: not a nominal", p.display())),
        None => (BUILTIN_NOMINAL_JSON.to_string(), "the built-in nominal".to_string()),
    };
    serde_json::from_str(&text).map_err(|source| Error::Json { what, source })
}

/// How a command that flies samples runs them.
#[derive(clap::Args, Clone)]
pub struct RunArgs {
    /// Worker threads (default, or 0: all cores; the results are the same
    /// bits whatever the count).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seconds between progress lines when stderr is not a terminal
    /// (a file, a pipe, a Slurm log); on a terminal a bar is drawn.
    #[arg(long, value_name = "SECONDS", default_value = "10", allow_negative_numbers = true, value_parser = positive)]
    pub progress_every: f64,
}

impl RunArgs {
    /// The progress cadence.
    pub fn every(&self) -> Duration {
        Duration::from_secs_f64(self.progress_every)
    }
}

/// The flight software the samples fly.
#[derive(clap::Args, Clone)]
pub struct LinkArgs {
    /// The flight software: "inprocess" (the executive linked in),
    /// "fmu=PATH" (an FMI 3.0 FMU; feature fmu-link) or "ipc" (hil-sim
    /// processes over iceoryx2; feature ipc-link).
    #[arg(long, default_value = "inprocess")]
    pub link: LinkSpec,
    /// With --link ipc: restart a dead or hung flight process and fly
    /// its sample again.
    #[arg(long)]
    pub restart: bool,
    /// With --link ipc: longest wait for a reply, ms.
    #[arg(long, default_value_t = 5000)]
    pub link_timeout_ms: u64,
}

impl LinkArgs {
    /// The link's options.
    pub fn options(&self) -> LinkOptions {
        LinkOptions { restart: self.restart, timeout: Duration::from_millis(self.link_timeout_ms) }
    }
}

/// A whole number of at least 1.
pub fn at_least_one(text: &str) -> Result<u64, String> {
    match text.trim().parse::<i128>() {
        Ok(n) if n >= 1 => u64::try_from(n).map_err(|_| format!("{n} is too large")),
        Ok(n) => Err(format!("{n}: expected a whole number of at least 1")),
        Err(_) => Err(format!("{text:?}: expected a whole number of at least 1")),
    }
}

/// A finite number above 0.
pub fn positive(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("{x}: expected a number above 0")),
        Err(_) => Err(format!("{text:?}: expected a number above 0")),
    }
}

/// A `--guidance` value: checked here, applied with
/// [`GuidanceSettings::set`].
pub fn guidance_mode(text: &str) -> Result<String, String> {
    GuidanceSettings::default().set(text).map(|()| text.to_string())
}
