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

struct Args {
    plan: String,
    names: Names,
    session: u64,
    timeout: Duration,
    echo: bool,
}

fn args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let (mut plan, mut prefix, mut root, mut session, mut timeout_ms, mut echo) = (None, None, None, None, 10_000u64, false);
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--plan" => plan = Some(value()?),
            "--prefix" => prefix = Some(value()?),
            "--root" => root = Some(value()?),
            "--session" => session = Some(value()?.parse::<u64>().map_err(|e| format!("--session: {e}"))?),
            "--timeout-ms" => timeout_ms = value()?.parse::<u64>().map_err(|e| format!("--timeout-ms: {e}"))?,
            "--echo" => echo = true,
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    Ok(Args {
        plan: plan.ok_or("--plan is required")?,
        names: Names { prefix: prefix.ok_or("--prefix is required")?, root: root.ok_or("--root is required")? },
        session: session.ok_or("--session is required")?,
        timeout: Duration::from_millis(timeout_ms),
        echo,
    })
}

fn run(a: Args) -> Result<ExitCode, (u8, String)> {
    let bytes = std::fs::read(&a.plan).map_err(|e| (2, format!("{}: {e}", a.plan)))?;
    let plan = Plan::decode(&bytes).map_err(|e| (2, format!("{}: {e}", a.plan)))?;
    let mut flight = Flight::new(plan, a.session).map_err(|e| (2, format!("{}: {e}", a.plan)))?;
    let ch = Channel::open(&a.names, "flight").map_err(|e| (4, e))?;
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
        } else if last.elapsed() > a.timeout {
            ch.cleanup_dead();
            eprintln!("hil-sim: the simulator was silent for {:?}; exiting", a.timeout);
            return Ok(ExitCode::from(3));
        }
    }
}

fn main() -> ExitCode {
    let a = match args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("hil-sim: {e}");
            return ExitCode::from(2);
        }
    };
    match run(a) {
        Ok(code) => code,
        Err((code, e)) => {
            eprintln!("hil-sim: {e}");
            ExitCode::from(code)
        }
    }
}
