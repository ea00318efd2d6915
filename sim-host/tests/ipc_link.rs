//! Campaigns through hil-sim flight processes over iceoryx2: the same
//! bytes as in process, with the surrogate and with the filter in the
//! loop re-centred (its estimate and covariance, and the ground's updates,
//! cross the link); a flight process killed mid-campaign is reported
//! naming the tick, or restarted; a killed simulator leaves flight
//! processes that notice and exit; two campaigns at once do not meet.
//!
//! Needs the `hil-sim` binary beside `sim-host` (the workspace test build
//! makes both).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_sim-host")
}

fn hil_sim() -> PathBuf {
    Path::new(bin()).with_file_name("hil-sim")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ipc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn campaign(out: &Path, samples: u64, extra: &[&str]) -> Command {
    assert!(hil_sim().exists(), "{} missing (cargo build -p hil-sim)", hil_sim().display());
    let mut c = Command::new(bin());
    c.args(["campaign", "--threads", "2", "--samples", &samples.to_string(), "--out"]).arg(out).args(extra);
    // The tests of the link's own mechanics fly the plan's rows, which
    // cost least; the re-centred campaign has its test.
    if !extra.contains(&"--nav") {
        c.args(["--guidance", "nominal"]);
    }
    c
}

fn run(out: &Path, samples: u64, extra: &[&str]) -> Output {
    campaign(out, samples, extra).output().unwrap()
}

fn summary(d: &Path) -> Vec<u8> {
    std::fs::read(d.join("summary.json")).unwrap()
}

/// Flight processes whose command line names `prefix`, waiting up to 5 s
/// for one (links come and go between parts).
fn flights_some(prefix: &str) -> Vec<u32> {
    let t0 = Instant::now();
    loop {
        let v = flights(prefix);
        if !v.is_empty() || t0.elapsed() > Duration::from_secs(5) {
            return v;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Flight processes whose command line names `prefix`.
fn flights(prefix: &str) -> Vec<u32> {
    let out = Command::new("pgrep").args(["-f", "--", &format!("--prefix {prefix}")]).output().unwrap();
    String::from_utf8_lossy(&out.stdout).lines().filter_map(|l| l.trim().parse().ok()).collect()
}

fn wait_for_parts(d: &Path, n: usize, child: &mut Child) {
    let t0 = Instant::now();
    let done = || {
        std::fs::read_dir(d.join("samples"))
            .map_or(0, |r| r.filter_map(Result::ok).filter(|e| !e.file_name().to_string_lossy().starts_with('.')).count())
    };
    while done() < n {
        assert!(t0.elapsed() < Duration::from_secs(120), "no part after 120 s");
        assert!(matches!(child.try_wait(), Ok(None)), "the campaign ended early");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_campaign_through_flight_processes_equals_the_in_process_one_and_two_run_at_once() {
    let (a, b, c) = (dir("a"), dir("b"), dir("inproc"));
    // Two campaigns at once, both through flight processes.
    let ca = campaign(&a, 100, &["--link", "ipc"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let cb = run(&b, 100, &["--link", "ipc"]);
    let ea = ca.wait_with_output().unwrap();
    assert!(ea.status.success() && cb.status.success(), "{}{}", String::from_utf8_lossy(&ea.stderr), String::from_utf8_lossy(&cb.stderr));
    assert!(run(&c, 100, &[]).status.success());
    assert_eq!(summary(&a), summary(&c), "ipc vs in process");
    assert_eq!(summary(&b), summary(&c), "second ipc campaign vs in process");
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// TG by multiple shooting flies the same through flight processes as in
/// process: its updates are guidance updates like the passes'. So it does
/// with free target times, which the flight software eliminates.
#[test]
fn tg_by_multiple_shooting_flies_the_same_through_flight_processes() {
    for (tag, free) in [("ms", &[][..]), ("ms-free", &["--free-time-min", "30"][..])] {
        let (a, c) = (dir(&format!("{tag}-ipc")), dir(&format!("{tag}-inproc")));
        let args = [&["--nav", "surrogate", "--laws", "tg", "--tg-solve", "multiple"][..], free].concat();
        let ipc = run(&a, 12, &[&args[..], &["--link", "ipc"]].concat());
        assert!(ipc.status.success(), "{}", String::from_utf8_lossy(&ipc.stderr));
        assert!(run(&c, 12, &args).status.success());
        assert_eq!(summary(&a), summary(&c), "{tag}: ipc vs in process");
        for d in [a, c] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// A campaign on a tour from a file (the second shipped tour, re-centred)
/// flies the same through flight processes as in process: the tour's plans
/// reach the flight software like the built-in one's.
#[test]
fn a_tour_from_a_file_flies_the_same_through_flight_processes() {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/data/callisto-ganymede-reference.toml");
    let (a, c) = (dir("tour-ipc"), dir("tour-inproc"));
    let args = ["--scenario", scenario, "--nav", "surrogate"];
    let ipc = run(&a, 4, &[&args[..], &["--link", "ipc"]].concat());
    assert!(ipc.status.success(), "{}", String::from_utf8_lossy(&ipc.stderr));
    assert!(run(&c, 4, &args).status.success());
    assert_eq!(summary(&a), summary(&c), "ipc vs in process");
    for d in [a, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn with_the_filter_in_the_loop_the_knowledge_through_flight_processes_is_the_in_process_one() {
    let (a, c) = (dir("filter"), dir("filter-inproc"));
    // The reference filter campaign as it flies by default: the filter
    // re-centred arc by arc (the link replays the flight process back to
    // each arc's start) and both laws re-centred at every TCM, every
    // update in uplink chunks.
    let ea = run(&a, 50, &["--link", "ipc", "--nav", "filter"]);
    assert!(ea.status.success(), "{}", String::from_utf8_lossy(&ea.stderr));
    assert!(run(&c, 50, &["--nav", "filter"]).status.success());
    // The knowledge came through (NaN, stored as null, when it does not).
    let s: serde_json::Value = serde_json::from_slice(&summary(&a)).unwrap();
    for law in ["tg", "dg"] {
        assert!(s[law]["knowledge"][0]["nees_mean"].as_f64().is_some_and(|v| v > 0.0), "{law}: {}", s[law]["knowledge"][0]);
        assert!(s[law]["knowledge_history"][10]["sigma_km"][2].as_f64().is_some_and(|v| v > 0.0), "{law}: history");
    }
    assert_eq!(summary(&a), summary(&c), "ipc vs in process, filter in the loop");
    let part = |d: &Path| std::fs::read(d.join("samples").join("part-00000.parquet")).unwrap();
    assert_eq!(part(&a), part(&c), "the knowledge history columns differ");
    for d in [a, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_killed_flight_process_is_reported_or_restarted() {
    let scenario = dir("scenario").with_extension("toml");
    std::fs::write(&scenario, "part_size = 4\nbootstrap = 200\n").unwrap();
    let sc = ["--scenario", scenario.to_str().unwrap()];
    let reference = dir("ref");
    assert!(run(&reference, 24, &sc).status.success());
    for restart in [false, true] {
        let d = dir(if restart { "restart" } else { "norestart" });
        let mut args = vec!["--link", "ipc", "--link-timeout-ms", "2000"];
        args.extend(sc);
        if restart {
            args.push("--restart");
        }
        // A kill that lands on a process already shutting down at a part
        // boundary changes nothing; try again until one hits a live tick.
        let mut hit = false;
        for _attempt in 0..4 {
            let _ = std::fs::remove_dir_all(&d);
            let mut child = campaign(&d, 24, &args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
            wait_for_parts(&d, 1, &mut child);
            let prefix = format!("gc{}_", child.id());
            let victims = flights_some(&prefix);
            assert!(!victims.is_empty(), "no flight process under {prefix}");
            assert!(Command::new("kill").args(["-KILL", &victims[0].to_string()]).status().unwrap().success());
            let out = child.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr).into_owned();
            assert!(flights(&prefix).is_empty(), "flight processes left under {prefix}");
            let noticed = err.contains("the flight process died at tick") || err.contains("exited at start-up (signal: 9");
            // A campaign never finishes on a dead link without saying so.
            assert!(!out.status.success() || restart || !noticed, "{err}");
            if restart {
                assert!(out.status.success(), "{err}");
                assert_eq!(summary(&d), summary(&reference), "restarted campaign vs uninterrupted");
            } else if out.status.success() {
                assert_eq!(summary(&d), summary(&reference));
            } else {
                assert!(noticed, "{err}");
                // Rerun: the finished parts are kept, the result is the
                // uninterrupted one.
                assert!(run(&d, 24, &args).status.success());
                assert_eq!(summary(&d), summary(&reference));
            }
            if noticed {
                hit = true;
                break;
            }
        }
        assert!(hit, "no kill reached a live flight process in 4 attempts");
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_dir_all(reference);
    let _ = std::fs::remove_file(scenario);
}

#[test]
fn flight_processes_of_a_killed_simulator_exit_within_their_timeout() {
    let d = dir("simkill");
    let mut child =
        campaign(&d, 200, &["--link", "ipc", "--link-timeout-ms", "1000"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    wait_for_parts(&d, 1, &mut child);
    let prefix = format!("gc{}_", child.id());
    assert!(!flights_some(&prefix).is_empty());
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // Their timeout is twice the link's, 2 s, counted from their last tick.
    let t0 = Instant::now();
    while !flights(&prefix).is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(6), "flight processes still running under {prefix}");
        std::thread::sleep(Duration::from_millis(50));
    }
    println!("flight processes gone {:.2} s after the simulator was killed", t0.elapsed().as_secs_f64());
    // A new simulator starts at once and finishes the campaign.
    assert!(run(&d, 200, &["--link", "ipc"]).status.success());
    let _ = std::fs::remove_dir_all(d);
}

/// A stopped flight process (SIGSTOP) is reported hung at every tick
/// within the timeout, however many ticks are sent to it: the simulator
/// never blocks on a server that does not take its requests (iceoryx2
/// would otherwise retry the delivery for ever once the stopped server's
/// buffer holds a request), and a restart flies on.
#[test]
fn a_stopped_flight_process_is_reported_hung_at_every_tick_and_never_blocks_the_simulator() {
    use guidance_core::exec::Input;
    use sim_host::links::ipc::{IpcLink, IpcSettings};
    use sim_host::links::FlightLink;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let c = sim_host::campaign::Campaign::new(sim_host::campaign::scenario::Scenario {
            samples: 1,
            ..sim_host::campaign::scenario::Scenario::reference()
        })
        .unwrap();
        let plan = c.plan(sim_host::tour::uplink::Law::Tg).unwrap().clone();
        let settings = IpcSettings { binary: hil_sim(), timeout: Duration::from_millis(400), restart: true };
        let mut link = IpcLink::spawn(&settings, &plan).unwrap();
        let epoch = guidance_core::Epoch(plan.start.0 + 3600.0);
        link.step(epoch, &Input::Tick).unwrap();
        assert!(Command::new("kill").args(["-STOP", &link.flight_pid().to_string()]).status().unwrap().success());
        for k in 0..3 {
            let t0 = Instant::now();
            let e = link.step(epoch, &Input::Tick).unwrap_err().to_string();
            assert!(e.contains("hung"), "tick {k}: {e}");
            assert!(t0.elapsed() < Duration::from_secs(3), "tick {k} took {:?}", t0.elapsed());
        }
        link.restart().unwrap();
        link.step(epoch, &Input::Tick).unwrap();
        tx.send(()).unwrap();
    });
    rx.recv_timeout(Duration::from_secs(60)).expect("the simulator blocked on a stopped flight process");
}

/// A low-thrust campaign through hil-sim flight processes writes the
/// in-process bytes: a flight process per TCM plan on each worker, DG
/// computed by each from its filter on New Norcia's passes.
#[cfg(all(feature = "spice", feature = "ipopt"))]
#[test]
fn a_low_thrust_campaign_through_flight_processes_equals_the_in_process_one() {
    let (a, c, designs) = (dir("margo"), dir("margo-inproc"), dir("margo-design"));
    let args = common::margo_campaign_args(&common::short_margo_design(&designs));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let ea = run(&a, 4, &[&args[..], &["--link", "ipc"]].concat());
    assert!(ea.status.success(), "{}", String::from_utf8_lossy(&ea.stderr));
    let ec = run(&c, 4, &args);
    assert!(ec.status.success(), "{}", String::from_utf8_lossy(&ec.stderr));
    let s: serde_json::Value = serde_json::from_slice(&summary(&a)).unwrap();
    assert!(s["dg"]["propellant"]["stochastic_kg"]["mean"].as_f64().is_some_and(|v| v > 0.0), "{}", s["dg"]["propellant"]);
    assert_eq!(summary(&a), summary(&c), "ipc vs in process, the low-thrust kind");
    let part = |d: &Path| std::fs::read(d.join("samples").join("part-00000.parquet")).unwrap();
    assert_eq!(part(&a), part(&c));
    for d in [a, c, designs] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// An Earth–Moon campaign through hil-sim flight processes writes the
/// in-process bytes: DG computed by each process's executive from its plan
/// (another mission kind's, uplinked as any), the filter on Sardinia
/// tracking re-centred by the ground (saved states, reference updates and
/// measurements across the link).
#[cfg(feature = "spice")]
#[test]
fn an_earth_moon_campaign_through_flight_processes_equals_the_in_process_one() {
    let (a, c, designs) = (dir("lumio"), dir("lumio-inproc"), dir("lumio-design"));
    let args = common::lumio_campaign_args(&common::short_lumio_design(&designs));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let ea = run(&a, 16, &[&args[..], &["--link", "ipc"]].concat());
    assert!(ea.status.success(), "{}", String::from_utf8_lossy(&ea.stderr));
    let ec = run(&c, 16, &args);
    assert!(ec.status.success(), "{}", String::from_utf8_lossy(&ec.stderr));
    let s: serde_json::Value = serde_json::from_slice(&summary(&a)).unwrap();
    assert!(s["dg"]["tracking"]["used_mean"].as_f64().is_some_and(|v| v > 20.0), "{}", s["dg"]["tracking"]);
    assert_eq!(summary(&a), summary(&c), "ipc vs in process, the Earth–Moon kind");
    let part = |d: &Path| std::fs::read(d.join("samples").join("part-00000.parquet")).unwrap();
    assert_eq!(part(&a), part(&c));
    for d in [a, c, designs] {
        let _ = std::fs::remove_dir_all(d);
    }
}
