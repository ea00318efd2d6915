//! `hil-sim`: the flight process. Loads the plan, opens the link's
//! services, and answers the simulator's ticks with the executive until it
//! is told to shut down, is terminated (SIGTERM/SIGINT), or the simulator
//! falls silent for `--timeout-ms`.
//!
//! ```text
//! hil-sim --plan PLAN.gcpl --prefix gc123_0_ --root /tmp/gc123 --session 42 [--timeout-ms 10000] [--echo]
//! ```
//!
//! `--echo` answers every request with an empty OK reply and never calls
//! the executive: the bare link, the round-trip bench's baseline.
//!
//! Exit status: 0 shut down or terminated, 2 bad arguments or plan,
//! 3 simulator silent, 4 link failure.

use core::time::Duration;
use guidance_core::plan::Plan;
use hil_sim::flight::Flight;
use hil_sim::{kind, outcome, Channel, Names, TickRequest, TickResponse};
use std::process::ExitCode;
use std::time::Instant;

/// The flight process's command line.
#[derive(clap::Parser)]
#[command(
    name = "hil-sim",
    version,
    about = "The flight process: the guidance executive answering the simulator's ticks over iceoryx2 shared memory, in lockstep",
    after_help = "Started by `sim-host campaign --link ipc`, one process per link.\n\n\
Exit status: 0 shut down or terminated, 2 bad arguments or plan, 3 simulator silent, 4 link failure."
)]
struct Args {
    /// The plan to fly: its binary frame (`sim-host uplink` writes one).
    #[arg(long, value_name = "FILE")]
    plan: String,
    /// The prefix of the link's iceoryx2 services.
    #[arg(long)]
    prefix: String,
    /// The folder of the link's files.
    #[arg(long)]
    root: String,
    /// The session every message carries.
    #[arg(long)]
    session: u64,
    /// Exit when the simulator is silent this long, ms.
    #[arg(long, default_value_t = 10_000)]
    timeout_ms: u64,
    /// Answer every request with an empty OK reply, never calling the
    /// executive (the bare link, the round-trip bench's baseline).
    #[arg(long)]
    echo: bool,
}

fn run(a: Args) -> Result<ExitCode, (u8, String)> {
    let names = Names { prefix: a.prefix.clone(), root: a.root.clone() };
    let timeout = Duration::from_millis(a.timeout_ms);
    let bytes = std::fs::read(&a.plan).map_err(|e| (2, format!("{}: {e}", a.plan)))?;
    let plan = Plan::decode(&bytes).map_err(|e| (2, format!("{}: {e}", a.plan)))?;
    let mut flight = Flight::new(plan, a.session).map_err(|e| (2, format!("{}: {e}", a.plan)))?;
    let ch = Channel::open(&names, "flight").map_err(|e| (4, e))?;
    // iceoryx2 installs its SIGTERM/SIGINT handlers at the first query,
    // not when the node is made: query before the server appears, so a
    // simulator that sees the server may already terminate the process.
    if ch.terminated() {
        return Ok(ExitCode::SUCCESS);
    }
    let ports = ch.flight_ports().map_err(|e| (4, e))?;
    let mut last = Instant::now();
    loop {
        if ch.terminated() {
            return Ok(ExitCode::SUCCESS);
        }
        // Block until woken (or a slice passes, to watch for signals).
        let _ = ports.woken.timed_wait(|_| {}, Duration::from_millis(200));
        let mut served = false;
        while let Some(req) = ports.server.receive().map_err(|e| (4, format!("receive: {e:?}")))? {
            let t0 = Instant::now();
            let payload: TickRequest = *req;
            let mut r = if a.echo { TickResponse::to(&payload, outcome::OK, "") } else { flight.answer(&payload) };
            r.service_ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
            req.send_copy(r).map_err(|e| (4, format!("respond: {e:?}")))?;
            drop(req);
            ports.wake_sim.notify().map_err(|e| (4, format!("notify: {e:?}")))?;
            served = true;
            if payload.kind == kind::SHUTDOWN && r.outcome == outcome::OK {
                return Ok(ExitCode::SUCCESS);
            }
        }
        if served {
            last = Instant::now();
        } else if last.elapsed() > timeout {
            ch.cleanup_dead();
            eprintln!("hil-sim: the simulator was silent for {timeout:?}; exiting");
            return Ok(ExitCode::from(3));
        }
    }
}

fn main() -> ExitCode {
    // clap's own refusals exit with status 2, as a bad argument should.
    match run(<Args as clap::Parser>::parse()) {
        Ok(code) => code,
        Err((code, e)) => {
            eprintln!("hil-sim: {e}");
            ExitCode::from(code)
        }
    }
}
