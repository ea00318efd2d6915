//! Kills at seeded random instants, and what must survive them.
//!
//! - [`flight`]: a campaign through flight processes (`--link ipc
//!   --restart`) whose flight processes are SIGKILLed, some SIGSTOPped
//!   (hung), at random instants; every sample must finish, the summary
//!   must equal the uninterrupted campaign's, and no shared-memory file of
//!   the campaign may be left.
//! - [`campaign`]: the campaign process itself SIGKILLed at random
//!   instants (half of the kills aimed at a part being written) and rerun
//!   until it completes; the summary must equal the uninterrupted one,
//!   `status` must report every temporary left and say every part done
//!   (the summary itself refuses a sample stored twice).
//!
//! The instants come from a generator of the seed; where they land (which
//! tick, which write) depends on the machine's timing, and the result must
//! not.

use crate::mutate::below;
use guidance_core::fixtures::SplitMix64;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What both drivers take.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Kills to deliver.
    #[arg(long, default_value_t = 20)]
    pub kills: u32,
    /// Of them, flight processes SIGSTOPped instead (kill-flight only).
    #[arg(long, default_value_t = 2)]
    pub stops: u32,
    /// Samples per law of the campaign.
    #[arg(long, default_value_t = 40)]
    pub samples: u64,
    /// Samples per part.
    #[arg(long, default_value_t = 4)]
    pub part_size: u64,
    /// Seed of the instants.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Mean time between flight-process kills, ms (kill-flight; the
    /// campaign's own kills fall anywhere in what is left of it): a
    /// few samples' flights through the link (at 400 ms one sample in 400
    /// lost its flight process 9 times running and was given up).
    #[arg(long, default_value_t = 1000)]
    pub gap_ms: u64,
    /// The sim-host binary (default: beside this one; hil-sim beside it).
    #[arg(long)]
    pub sim_host: Option<PathBuf>,
    /// Where to run (default: a temporary directory, removed on success).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

struct Setup {
    sim_host: PathBuf,
    dir: PathBuf,
    scenario: PathBuf,
    temporary: bool,
}

fn setup(a: &Args, what: &str) -> Result<Setup, String> {
    let sim_host = match &a.sim_host {
        Some(p) => p.clone(),
        None => std::env::current_exe().map_err(|e| e.to_string())?.with_file_name("sim-host"),
    };
    if !sim_host.exists() {
        return Err(format!(
            "{} not found (cargo build --release -p sim-host --features ipc-link -p hil-sim, or --sim-host PATH)",
            sim_host.display()
        ));
    }
    let (dir, temporary) = match &a.dir {
        Some(d) => (d.clone(), false),
        None => (std::env::temp_dir().join(format!("faults-{what}-{}", std::process::id())), true),
    };
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let scenario = dir.join("scenario.toml");
    let text = format!("samples = {}\npart_size = {}\nbootstrap = 200\n", a.samples, a.part_size);
    std::fs::write(&scenario, text).map_err(|e| format!("{}: {e}", scenario.display()))?;
    Ok(Setup { sim_host, dir, scenario, temporary })
}

impl Setup {
    fn campaign(&self, out: &str, extra: &[&str]) -> Command {
        let mut c = Command::new(&self.sim_host);
        c.args(["campaign", "--threads", "2", "--progress-every", "3600", "--scenario"])
            .arg(&self.scenario)
            .arg("--out")
            .arg(self.dir.join(out));
        c.args(extra).stdin(Stdio::null());
        c
    }

    /// The uninterrupted campaign, in process: its summary and wall time.
    fn reference(&self) -> Result<(Vec<u8>, Duration), String> {
        let t0 = Instant::now();
        let out = self.campaign("reference", &[]).output().map_err(|e| e.to_string())?;
        if !out.status.success() {
            return Err(format!("the uninterrupted campaign failed: {}", String::from_utf8_lossy(&out.stderr)));
        }
        Ok((read(&self.dir.join("reference/summary.json"))?, t0.elapsed()))
    }

    fn done(self, clean: bool) {
        if clean && self.temporary {
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            println!("kept {}", self.dir.display());
        }
    }
}

fn read(p: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))
}

fn signal(pid: u32, sig: i32) -> bool {
    // SAFETY: kill(2) with a pid and a signal number has no memory effects.
    unsafe { libc::kill(pid as libc::pid_t, sig) == 0 }
}

/// How long process `pid` has run (from /proc: its start in clock ticks
/// since boot, against the uptime).
fn age(pid: u32) -> Duration {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let start = stat.rsplit(')').next().and_then(|rest| rest.split_whitespace().nth(19)).and_then(|t| t.parse::<f64>().ok());
    let up = std::fs::read_to_string("/proc/uptime").ok().and_then(|u| u.split_whitespace().next().and_then(|t| t.parse::<f64>().ok()));
    // SAFETY: sysconf has no memory effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    match (start, up) {
        (Some(s), Some(u)) if hz > 0.0 => Duration::from_secs_f64((u - s / hz).max(0.0)),
        _ => Duration::ZERO,
    }
}

/// A flight process in flight has run this long: younger ones are still
/// starting (a kill then is a failed restart, not a lost sample).
const IN_FLIGHT: Duration = Duration::from_millis(100);

/// Running processes whose command line contains `needle`, oldest first
/// (not zombies, and not stopped ones: a stopped process is left for the
/// link's timeout to find).
fn processes(needle: &str) -> Vec<u32> {
    let mut pids: Vec<u32> = std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str().and_then(|s| s.parse().ok()))
        .filter(|pid| {
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            let state = stat.rsplit(')').next().and_then(|rest| rest.split_whitespace().next()).unwrap_or("");
            cmd.contains(needle) && !matches!(state, "Z" | "T" | "t" | "X")
        })
        .collect();
    pids.sort();
    pids
}

/// A wait of `mean` on average, uniform on [0, 2·mean).
fn gap(r: &mut SplitMix64, mean: Duration) -> Duration {
    mean.mul_f64(r.uniform() + 1.0)
}

fn wait_exit(child: &mut Child) -> Option<std::process::ExitStatus> {
    child.try_wait().ok().flatten()
}

/// The flight-process driver; `Ok(true)` when everything survived.
pub fn flight(a: &Args) -> Result<bool, String> {
    let s = setup(a, "flight")?;
    let (want, wall) = s.reference()?;
    println!("uninterrupted campaign, {} samples per law, in process: {:.1} s", a.samples, wall.as_secs_f64());
    let mut r = SplitMix64(a.seed ^ 0xF11E);
    // Which of the kills are stops.
    let mut stops: Vec<usize> = Vec::new();
    while stops.len() < a.stops.min(a.kills) as usize {
        let k = below(&mut r, a.kills as usize);
        if !stops.contains(&k) {
            stops.push(k);
        }
    }
    let t0 = Instant::now();
    let mut child = s
        .campaign("killed", &["--link", "ipc", "--restart", "--link-timeout-ms", "3000"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    let needle = format!("--prefix gc{}_", child.id());
    let stderr = child.stderr.take();
    let log = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut e) = stderr {
            let _ = std::io::Read::read_to_string(&mut e, &mut text);
        }
        text
    });
    let (mut killed, mut stopped, mut missed, mut vanished) = (0u32, 0u32, 0u32, 0u32);
    for k in 0..a.kills as usize {
        std::thread::sleep(gap(&mut r, Duration::from_millis(a.gap_ms)));
        if wait_exit(&mut child).is_some() {
            break;
        }
        let stop = stops.contains(&k);
        // The first instant from here with a flight process in flight
        // (links come and go between parts, and restart).
        let in_flight = || processes(&needle).into_iter().filter(|&p| age(p) >= IN_FLIGHT).collect::<Vec<u32>>();
        let mut live = in_flight();
        while live.is_empty() && wait_exit(&mut child).is_none() {
            missed += 1;
            std::thread::sleep(Duration::from_millis(5));
            live = in_flight();
        }
        // A stop goes to the youngest one in flight, which has samples
        // ahead of it: it is ticked again, so the hang is seen.
        let pick = if stop { live.len().saturating_sub(1) } else { below(&mut r, live.len()) };
        let Some(&victim) = live.get(pick) else { break };
        if signal(victim, if stop { libc::SIGSTOP } else { libc::SIGKILL }) {
            if stop {
                stopped += 1;
            } else {
                killed += 1;
            }
        } else {
            vanished += 1;
        }
    }
    let status = child.wait().map_err(|e| e.to_string())?;
    let log = log.join().unwrap_or_default();
    let _ = std::fs::write(s.dir.join("killed.log"), &log);
    let wall = t0.elapsed();
    let restarts = log.lines().filter(|l| l.contains("flight software restarted")).count();
    let hung = log.lines().filter(|l| l.contains("restarted") && l.contains("hung")).count();
    let got = read(&s.dir.join("killed/summary.json")).unwrap_or_default();
    let pid = child.id();
    let shm: Vec<String> = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!("gc{pid}_")))
        .collect();
    let root_left = Path::new(&format!("/tmp/gc{pid}")).exists();
    let orphans = processes(&needle).len();
    println!(
        "through flight processes, {:.1} s: {killed} SIGKILLs and {stopped} SIGSTOPs delivered (waiting {missed} × 5 ms for a flight process in flight, {vanished} gone before the signal); \
         the campaign restarted its flight software {restarts} times ({hung} of them found hung; a stopped process not ticked again ends with its link)",
        wall.as_secs_f64()
    );
    let checks = [
        (status.success(), format!("the campaign exited {status}")),
        (got == want, "summary.json equals the uninterrupted one".to_string()),
        // A process killed between its last sample and its shutdown costs
        // no restart: nothing of a sample was lost.
        (restarts as u32 <= killed + stopped, format!("a restart for a signal, none without ({restarts} ≤ {})", killed + stopped)),
        (shm.is_empty(), format!("no shared-memory file of the campaign left ({shm:?})")),
        (!root_left, format!("no /tmp/gc{pid} left")),
        (orphans == 0, format!("no flight process left ({orphans})")),
    ];
    let clean = report(&checks);
    s.done(clean);
    Ok(clean)
}

/// The campaign-process driver; `Ok(true)` when everything survived.
pub fn campaign(a: &Args) -> Result<bool, String> {
    let s = setup(a, "campaign")?;
    let (want, wall) = s.reference()?;
    println!("uninterrupted campaign, {} samples per law in parts of {}: {:.1} s", a.samples, a.part_size, wall.as_secs_f64());
    let mut r = SplitMix64(a.seed ^ 0xCA4F);
    let out = s.dir.join("killed");
    let (mut kills, mut at_write, mut runs, mut unreported) = (0u32, 0u32, 0u32, 0usize);
    let t0 = Instant::now();
    loop {
        runs += 1;
        let mut child = s.campaign("killed", &[]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().map_err(|e| e.to_string())?;
        let aim_at_write = kills < a.kills && r.next_u64() & 1 == 1;
        // A random instant of what is left of the campaign: its start-up,
        // and the share of the uninterrupted run's flying still to do.
        let parts = a.samples.div_ceil(a.part_size);
        let stored = std::fs::read_dir(out.join("samples"))
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
            .count() as u64;
        let left = STARTUP + wall.saturating_sub(STARTUP).mul_f64(parts.saturating_sub(stored) as f64 / parts as f64);
        let deadline = Instant::now() + left.mul_f64(0.5 * (r.uniform() + 1.0));
        let status = loop {
            if let Some(st) = wait_exit(&mut child) {
                break Some(st);
            }
            if kills < a.kills {
                let writing = aim_at_write && !temporaries(&out).is_empty();
                // An aimed kill that has seen no write by its instant
                // lands there.
                if writing || Instant::now() >= deadline {
                    let _ = child.kill();
                    let _ = child.wait();
                    kills += 1;
                    at_write += u32::from(writing);
                    break None;
                }
            }
            // An aimed kill polls without sleeping: a part's temporary
            // lives for well under a millisecond.
            if !aim_at_write {
                std::thread::sleep(Duration::from_micros(200));
            }
        };
        // After every end, status must name every temporary there is.
        if let Some(listed) = status_temporaries(&s, &out)? {
            unreported += temporaries(&out).iter().filter(|t| !listed.contains(t)).count();
        }
        match status {
            Some(st) if st.success() => break,
            Some(st) => return Err(format!("run {runs} of the campaign exited {st}")),
            None => {}
        }
    }
    let wall = t0.elapsed();
    let got = read(&out.join("summary.json")).unwrap_or_default();
    let st = Command::new(&s.sim_host).arg("status").arg(&out).output().map_err(|e| e.to_string())?;
    let status_line = String::from_utf8_lossy(&st.stdout).lines().next().unwrap_or_default().to_string();
    let parts = a.samples.div_ceil(a.part_size);
    println!(
        "{kills} SIGKILLs ({at_write} while a file was being written) over {runs} runs, {:.1} s; status after: {status_line}",
        wall.as_secs_f64()
    );
    let checks = [
        (got == want, "summary.json equals the uninterrupted one".to_string()),
        (st.status.success() && status_line.contains(&format!("{parts} done, 0 missing")), format!("status: all {parts} parts done")),
        (unreported == 0, format!("every temporary left was reported by status ({unreported} not)")),
        (kills > 0, format!("{kills} of {} kills delivered before the campaign completed, {at_write} during a write", a.kills)),
    ];
    let clean = report(&checks);
    s.done(clean);
    Ok(clean)
}

/// What a run spends before it flies (the nominal, the plans).
const STARTUP: Duration = Duration::from_millis(300);

/// Every temporary under the campaign directory (`.NAME.tmp-PID`).
fn temporaries(out: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for d in [out.to_path_buf(), out.join("samples")] {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.starts_with('.') && n.contains(".tmp-") {
                v.push(e.path());
            }
        }
    }
    v
}

/// The temporaries `sim-host status` names; `None` before campaign.json
/// is written (there is no campaign to report on yet).
fn status_temporaries(s: &Setup, out: &Path) -> Result<Option<Vec<PathBuf>>, String> {
    if !out.join("campaign.json").exists() {
        return Ok(None);
    }
    let st = Command::new(&s.sim_host).arg("status").arg(out).output().map_err(|e| e.to_string())?;
    let text = String::from_utf8_lossy(&st.stdout);
    Ok(Some(
        text.lines()
            .filter_map(|l| l.split("stale temporary ").nth(1))
            .map(|rest| PathBuf::from(rest.split(" (").next().unwrap_or(rest)))
            .collect(),
    ))
}

fn report(checks: &[(bool, String)]) -> bool {
    for (ok, what) in checks {
        println!("  {} {what}", if *ok { "ok  " } else { "FAIL" });
    }
    checks.iter().all(|(ok, _)| *ok)
}
