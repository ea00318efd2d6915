//! Round-trip latency of the lockstep link, blocking waits on both sides:
//! 20 000 ticks to a flight process (the reference fixture plan, time
//! steps only), printed as median, p99, p99.9 and max.

use guidance_core::fixtures::reference_plan;
use guidance_core::plan::{GuidanceLaw, NavSource};
use guidance_core::tg::TgSettings;
use guidance_core::Epoch;
use hil_sim::{kind, outcome, Channel, Names, TickRequest};
use std::process::Command;
use std::time::{Duration, Instant};

fn main() {
    let names = Names { prefix: format!("gcb{}_", std::process::id()), root: format!("/tmp/gcb{}", std::process::id()) };
    let _ = std::fs::create_dir_all(&names.root);
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let mut buf = vec![0u8; 1 << 17];
    let file = format!("{}/plan.gcpl", names.root);
    let Ok(frame) = plan.encode(&mut buf) else { return };
    let _ = std::fs::write(&file, frame);
    let (Ok(ch), session) = (Channel::open(&names, "bench-simulator"), 1u64) else { return };
    let Ok(ports) = ch.sim_ports() else { return };
    let Ok(mut child) = Command::new(env!("CARGO_BIN_EXE_hil-sim"))
        .args(["--plan", &file, "--prefix", &names.prefix, "--root", &names.root, "--session", "1"])
        .spawn()
    else {
        return;
    };
    while ch.servers() == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let n = 20_000usize;
    let dt = (plan.end.0 - plan.start.0) / (n as f64 + 2.0);
    let mut rtt = Vec::with_capacity(n);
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
        if k > 0 {
            rtt.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        if reply.outcome != outcome::OK {
            eprintln!("tick {k}: {}", reply.message());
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
    rtt.sort_by(f64::total_cmp);
    let q = |p: f64| rtt.get(((rtt.len() - 1) as f64 * p) as usize).copied().unwrap_or(f64::NAN);
    println!(
        "round trip over {} ticks (blocking waits): median {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        rtt.len(),
        q(0.5),
        q(0.99),
        q(0.999),
        q(1.0)
    );
    let _ = std::fs::remove_dir_all(&names.root);
}
