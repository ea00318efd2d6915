//! Round-trip latency of the lockstep link, blocking waits on both sides:
//! 20 000 ticks (time steps of the reference fixture plan) to a flight
//! process, then the same to a bare one (`hil-sim --echo`: the same
//! services, messages and waits, no executive), in one run. Printed per
//! phase: the whole round trip, the flight process's own time (taking
//! the request to having the reply ready, from the reply's `service_ns`)
//! and the rest (the transport: send, wake, receive both ways), as median,
//! p99, p99.9 and max, and the flight process's round trip as a ratio to
//! the bare link's.

use guidance_core::fixtures::reference_plan;
use guidance_core::plan::{GuidanceLaw, NavSource, Plan};
use guidance_core::tg::TgSettings;
use guidance_core::Epoch;
use hil_sim::{kind, outcome, Channel, Names, TickRequest};
use std::process::Command;
use std::time::{Duration, Instant};

/// Per tick, µs: the round trip and the flight process's own time.
struct Ticks {
    rtt: Vec<f64>,
    service: Vec<f64>,
}

/// Quantile `p` of sorted `v`.
fn q(v: &[f64], p: f64) -> f64 {
    v.get(((v.len().max(1) - 1) as f64 * p) as usize).copied().unwrap_or(f64::NAN)
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// `n` ticks to a flight process started with `extra` under `tag`.
fn fly(plan: &Plan, tag: &str, extra: &[&str], n: usize) -> Option<Ticks> {
    let names = Names { prefix: format!("gcb{}{tag}_", std::process::id()), root: format!("/tmp/gcb{}{tag}", std::process::id()) };
    let _ = std::fs::create_dir_all(&names.root);
    let mut buf = vec![0u8; 1 << 17];
    let file = format!("{}/plan.gcpl", names.root);
    std::fs::write(&file, plan.encode(&mut buf).ok()?).ok()?;
    let ch = Channel::open(&names, "bench-simulator").ok()?;
    let ports = ch.sim_ports().ok()?;
    let session = 1u64;
    let mut child = Command::new(env!("CARGO_BIN_EXE_hil-sim"))
        .args(["--plan", &file, "--prefix", &names.prefix, "--root", &names.root, "--session", "1"])
        .args(extra)
        .spawn()
        .ok()?;
    while ch.servers() == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let dt = (plan.end.0 - plan.start.0) / (n as f64 + 2.0);
    let mut t = Ticks { rtt: Vec::with_capacity(n), service: Vec::with_capacity(n) };
    for k in 0..=n {
        let req = TickRequest::new(session, k as u64 + 1, kind::TICK, Epoch(plan.start.0 + dt * k as f64));
        let t0 = Instant::now();
        let Ok(pending) = ports.client.send_copy(req) else { break };
        let _ = ports.wake_flight.notify();
        let reply = loop {
            if let Ok(Some(r)) = pending.receive() {
                break *r;
            }
            let _ = ports.woken.timed_wait(|_| {}, Duration::from_millis(100));
        };
        // The first tick pays for the start-up.
        if k > 0 {
            t.rtt.push(t0.elapsed().as_secs_f64() * 1e6);
            t.service.push(reply.service_ns as f64 * 1e-3);
        }
        if reply.outcome != outcome::OK {
            eprintln!("{tag} tick {k}: {}", reply.message());
            break;
        }
    }
    if let Ok(pending) = ports.client.send_copy(TickRequest::new(session, u64::MAX, kind::SHUTDOWN, Epoch(0.0))) {
        let _ = ports.wake_flight.notify();
        while !matches!(pending.receive(), Ok(Some(_)) | Err(_)) {
            let _ = ports.woken.timed_wait(|_| {}, Duration::from_millis(100));
        }
    }
    let _ = child.wait();
    drop(ports);
    drop(ch);
    let _ = std::fs::remove_dir_all(&names.root);
    Some(t)
}

fn main() {
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let n = 20_000;
    let (Some(flight), Some(bare)) = (fly(&plan, "f", &[], n), fly(&plan, "e", &["--echo"], n)) else {
        eprintln!("round_trip: a flight process did not start");
        return;
    };
    let row = |what: &str, v: Vec<f64>| {
        let v = sorted(v);
        println!("  {what:<34} median {:7.1}  p99 {:7.1}  p99.9 {:7.1}  max {:8.1} µs", q(&v, 0.5), q(&v, 0.99), q(&v, 0.999), q(&v, 1.0));
        (q(&v, 0.5), q(&v, 0.99))
    };
    let transport = |t: &Ticks| t.rtt.iter().zip(&t.service).map(|(r, s)| r - s).collect::<Vec<f64>>();
    println!("round trip over {n} ticks each, blocking waits:");
    println!("flight process (the executive steps):");
    let (m, p) = row("round trip", flight.rtt.clone());
    row("flight process's own time", flight.service.clone());
    row("transport (round trip − own time)", transport(&flight));
    println!("bare link (hil-sim --echo, no executive):");
    let (m0, p0) = row("round trip", bare.rtt.clone());
    row("flight process's own time", bare.service.clone());
    row("transport (round trip − own time)", transport(&bare));
    println!("flight process / bare link: median {:.2}x, p99 {:.2}x", m / m0, p / p0);
}
