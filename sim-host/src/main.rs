//! `sim-host`: the desktop simulator's command line ([`cli`]).

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    sim_host::campaign::interrupt::end_on_closed_pipe();
    match cli::Cli::parse().run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sim-host: {e}");
            ExitCode::FAILURE
        }
    }
}
