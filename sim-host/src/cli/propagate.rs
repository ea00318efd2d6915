//! `sim-host propagate`: one state propagated in the full model, with
//! its STM if asked, as JSON.

use crate::cli::args::{positive, EphemerisArgs};
use crate::cli::Error;
use guidance_core::Epoch;
use sim_host::physics::dop853::Tolerances;
use sim_host::physics::dynamics::{Dynamics, ForceSettings};
use sim_host::physics::ephemeris::Ephemeris;
use sim_host::physics::propagate::Propagator;
use sim_host::physics::time::{iso_tdb, parse_epoch};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { ephemeris, from, to, state, stm, tol, out } = args;
    let (t0, t1) = (parse_epoch(&from)?, parse_epoch(&to)?);
    let x0: [f64; 6] = state.try_into().map_err(|s: Vec<f64>| Error::Refused(format!("--state needs six numbers, got {}", s.len())))?;
    let eph = ephemeris.open(Epoch(t0.0.min(t1.0)), Epoch(t0.0.max(t1.0)))?;
    let prop = Propagator {
        dynamics: Dynamics::new(&eph, ForceSettings::FULL),
        tol: Tolerances { rtol: tol, atol: tol, ..Tolerances::default() },
    };
    let traj = prop.propagate(t0, &x0, &[t1], &[], &[], stm)?;
    let s = &traj.samples[0];
    let json = serde_json::json!({
        "from_tdb": iso_tdb(t0), "to_tdb": iso_tdb(t1), "epoch_tdb_s": s.epoch.0,
        "state_km_kms": s.state, "stm": s.stm.map(|m| m.0), "stats": traj.stats, "ephemeris": eph.describe(),
    });
    let text = crate::cli::error::json("the propagation", &json)?;
    match out {
        Some(p) => crate::cli::error::write(&p, text)?,
        None => println!("{text}"),
    }
    Ok(())
}
