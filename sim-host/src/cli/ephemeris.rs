//! `sim-host ephemeris compare`: the embedded ephemeris beside a kernel
//! over the nominal's phase.

use crate::cli::args::{read_nominal, EphemerisArgs};
use crate::cli::error::{json, write};
use crate::cli::Error;
use sim_host::physics::choice::ChosenEphemeris;
use std::path::PathBuf;

#[derive(clap::Subcommand)]
pub enum Action {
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

pub fn run(action: Action) -> Result<(), Error> {
    let Action::Compare { ephemeris, nominal, out } = action;
    let n = read_nominal(nominal.as_deref())?;
    let other = ephemeris.open(n.spec.start, n.spec.end)?;
    let c = sim_host::studies::ephemeris::compare(&n, &ChosenEphemeris::embedded(), &other)?;
    println!("{}", c.table());
    if let Some(p) = out {
        write(&p, json("the comparison", &c)?)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
