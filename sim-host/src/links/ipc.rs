//! The flight software as its own process (`hil-sim`), in lockstep over
//! iceoryx2 shared memory: a [`FlightLink`] for `sim-host campaign --link
//! ipc` (feature `ipc-link`).
//!
//! Each link spawns one flight process with the plan it flies, under a
//! prefix of its own (`gc<pid>_<n>_`), so links, threads and parallel
//! campaigns never meet. Every tick waits, blocking, for the reply; a
//! flight process that dies is reported at once (its exit status), one
//! that stays silent after `timeout` is reported as hung, both naming the
//! tick. [`FlightLink::restart`] starts a fresh process so the campaign can
//! fly the sample again.
//!
//! The ground's updates go as their frames, in chunks of
//! [`hil_sim::UPLINK_CHUNK`] bytes; the reply to the last chunk says
//! whether the flight process applied the frame or why not. For the
//! filter's re-centring passes the link saves by counting the frames and
//! steps since the reset and restores by resetting the flight process and
//! replaying them ([`Replay`]).

use crate::ground::filter::Update;
use crate::links::{replay_to, send_update, Event, FlightLink, GuidanceFrame, LinkError, Mark, Replay, Reply, Snapshot, Uplink};
use guidance_core::exec::{Input, ManeuverCommand};
use guidance_core::od::NavState;
use guidance_core::plan::Plan;
use guidance_core::{DeltaV, Epoch};
use hil_sim::{kind, outcome, Channel, Names, SimPorts, TickRequest, SCHEMA_VERSION};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

static LINKS: AtomicU64 = AtomicU64::new(0);

/// How to start flight processes.
#[derive(Debug, Clone)]
pub struct IpcSettings {
    /// The `hil-sim` binary.
    pub binary: PathBuf,
    /// Longest wait for a reply (and, for the flight process, for a tick).
    pub timeout: Duration,
    /// Restart a dead or hung flight process when the campaign asks.
    pub restart: bool,
}

impl IpcSettings {
    /// `hil-sim` beside the running executable (or `$HIL_SIM_BIN`).
    pub fn beside_current_exe(timeout: Duration, restart: bool) -> IpcSettings {
        let binary = std::env::var_os("HIL_SIM_BIN").map(PathBuf::from).unwrap_or_else(|| {
            std::env::current_exe().ok().and_then(|p| p.parent().map(|d| d.join("hil-sim"))).unwrap_or_else(|| PathBuf::from("hil-sim"))
        });
        IpcSettings { binary, timeout, restart }
    }
}

/// One flight process and the simulator's end of its link. Fields drop
/// in order: ports, node, then the leftovers of the prefix.
pub struct IpcLink {
    settings: IpcSettings,
    names: Names,
    plan_file: PathBuf,
    session: u64,
    tick: u64,
    ports: SimPorts,
    channel: Channel,
    child: Child,
    /// The executive's estimate after the last reply (the prior after a
    /// reset).
    nav: NavState,
    prior: NavState,
    /// Every frame and step since the reset.
    history: Vec<Event>,
    _leftovers: Leftovers,
}

/// Removes, last, what a link leaves of its prefix: its plan file and the
/// files of its prefix (in /dev/shm and under the root), never another
/// prefix's, and the root's directories once they are empty.
struct Leftovers {
    names: Names,
    plan_file: PathBuf,
}

impl Drop for Leftovers {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.plan_file);
        let shm = Path::new("/dev/shm");
        for entry in std::fs::read_dir(shm).into_iter().flatten().flatten() {
            if entry.file_name().to_string_lossy().starts_with(&self.names.prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
        remove_prefixed(Path::new(&self.names.root), &self.names.prefix);
    }
}

/// Remove the files under `dir` whose names start with `prefix`, at any
/// depth (iceoryx2 keeps a dead node's files in a directory named by the
/// node's id), then the directories left empty, `dir` last. Another
/// prefix's files, and so their directories, stay: other links of this
/// process may live on.
fn remove_prefixed(dir: &Path, prefix: &str) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            remove_prefixed(&path, prefix);
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            let _ = std::fs::remove_file(path);
        }
    }
    let _ = std::fs::remove_dir(dir);
}

fn link_err(e: impl std::fmt::Display) -> LinkError {
    LinkError::Link(e.to_string())
}

/// Why a flight process could not be brought up.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The plan file (or its folder) could not be written.
    #[error("{}: {source}", path.display())]
    PlanFile {
        /// The file or folder.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The plan does not fit its frame.
    #[error("plan frame exceeds 128 KiB")]
    PlanFrame,
    /// The shared-memory services could not be opened.
    #[error("{0}")]
    Channel(String),
    /// The `hil-sim` binary could not be started.
    #[error("{}: {source} (build it: cargo build --release -p hil-sim)", binary.display())]
    Start {
        /// The binary.
        binary: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The flight process ended before it connected.
    #[error("flight process {} exited at start-up ({status})", binary.display())]
    Exited {
        /// The binary.
        binary: PathBuf,
        /// How it ended.
        status: std::process::ExitStatus,
    },
    /// The flight process did not connect in time.
    #[error("flight process did not connect within {0:?}")]
    Silent(Duration),
}

impl IpcLink {
    /// Write `plan`, open the services and start the flight process.
    pub fn spawn(settings: &IpcSettings, plan: &Plan) -> Result<IpcLink, SpawnError> {
        let n = LINKS.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let names = Names { prefix: format!("gc{pid}_{n}_"), root: format!("/tmp/gc{pid}") };
        std::fs::create_dir_all(&names.root).map_err(|source| SpawnError::PlanFile { path: PathBuf::from(&names.root), source })?;
        let plan_file = Path::new(&names.root).join(format!("plan-{n}.gcpl"));
        let mut buf = vec![0u8; 1 << 17];
        let bytes = plan.encode(&mut buf).map_err(|_| SpawnError::PlanFrame)?;
        std::fs::write(&plan_file, bytes).map_err(|source| SpawnError::PlanFile { path: plan_file.clone(), source })?;
        let channel = Channel::open(&names, "simulator").map_err(SpawnError::Channel)?;
        let ports = channel.sim_ports().map_err(SpawnError::Channel)?;
        let session = (u64::from(pid) << 32) | n;
        let child = start(settings, &names, &plan_file, session)?;
        let leftovers = Leftovers { names: names.clone(), plan_file: plan_file.clone() };
        let prior = NavState::with_variances(plan.start, [0.0; 6], plan.prior_var);
        let mut link = IpcLink {
            settings: settings.clone(),
            names,
            plan_file,
            session,
            tick: 0,
            ports,
            channel,
            child,
            nav: prior,
            prior,
            history: Vec::new(),
            _leftovers: leftovers,
        };
        link.await_server()?;
        Ok(link)
    }

    fn await_server(&mut self) -> Result<(), SpawnError> {
        let t0 = Instant::now();
        while self.channel.servers() == 0 {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Err(SpawnError::Exited { binary: self.settings.binary.clone(), status });
            }
            if t0.elapsed() > self.settings.timeout {
                return Err(SpawnError::Silent(self.settings.timeout));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    /// The flight process's pid (for tests that kill it).
    pub fn flight_pid(&self) -> u32 {
        self.child.id()
    }

    /// Send `req` and wait, blocking, for its reply.
    fn call(&mut self, mut req: TickRequest) -> Result<hil_sim::TickResponse, LinkError> {
        self.tick += 1;
        req.tick = self.tick;
        let tick = self.tick;
        let pending = self.ports.client.send_copy(req).map_err(|e| link_err(format!("tick {tick}: send: {e:?}")))?;
        self.ports.wake_flight.notify().map_err(|e| link_err(format!("tick {tick}: notify: {e:?}")))?;
        let t0 = Instant::now();
        loop {
            if let Some(resp) = pending.receive().map_err(|e| link_err(format!("tick {tick}: receive: {e:?}")))? {
                let r = *resp;
                if r.schema != SCHEMA_VERSION || r.session != self.session || r.tick != tick {
                    return Err(link_err(format!("tick {tick}: reply of schema {}, session {}, tick {}", r.schema, r.session, r.tick)));
                }
                return Ok(r);
            }
            if let Ok(Some(status)) = self.child.try_wait() {
                self.channel.cleanup_dead();
                return Err(link_err(format!("the flight process died at tick {tick} ({status})")));
            }
            if t0.elapsed() > self.settings.timeout {
                return Err(link_err(format!("the flight process is hung: no reply to tick {tick} within {:?}", self.settings.timeout)));
            }
            let _ = self.ports.woken.timed_wait(|_| {}, Duration::from_millis(20));
        }
    }

    fn stop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let req = TickRequest::new(self.session, 0, kind::SHUTDOWN, Epoch(0.0));
            let quick = Duration::from_millis(500);
            let timeout = std::mem::replace(&mut self.settings.timeout, quick);
            let _ = self.call(req);
            self.settings.timeout = timeout;
            let t0 = Instant::now();
            while matches!(self.child.try_wait(), Ok(None)) && t0.elapsed() < quick {
                std::thread::sleep(Duration::from_millis(1));
            }
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
        self.channel.cleanup_dead();
    }
}

fn start(settings: &IpcSettings, names: &Names, plan: &Path, session: u64) -> Result<Child, SpawnError> {
    Command::new(&settings.binary)
        .arg("--plan")
        .arg(plan)
        .args(["--prefix", &names.prefix, "--root", &names.root, "--session", &session.to_string()])
        .args(["--timeout-ms", &(settings.timeout.as_millis().max(1000) * 2).to_string()])
        .stdin(Stdio::null())
        .spawn()
        .map_err(|source| SpawnError::Start { binary: settings.binary.clone(), source })
}

impl FlightLink for IpcLink {
    fn step(&mut self, epoch: Epoch, input: &Input) -> Result<Reply, LinkError> {
        self.history.push(Event::Step(epoch, *input));
        let r = self.call(TickRequest::step(self.session, 0, epoch, input))?;
        match r.outcome {
            outcome::OK => {
                self.nav = NavState { epoch: Epoch(r.est_epoch), dx: r.est_dx, p: r.est_p };
                Ok(Reply {
                    command: (r.cmd_valid == 1).then(|| ManeuverCommand {
                        tcm: u8::try_from(r.cmd_tcm).unwrap_or(u8::MAX),
                        epoch: Epoch(r.cmd_epoch),
                        dv: DeltaV(r.cmd_dv_kms),
                    }),
                    status: r.status,
                    estimate: Some(self.nav),
                })
            }
            outcome::REFUSED => Err(LinkError::Refused(r.message().to_string())),
            _ => Err(link_err(format!("tick {}: the flight process refused the message: {}", r.tick, r.message()))),
        }
    }

    fn reset(&mut self) -> Result<(), LinkError> {
        self.history.clear();
        self.nav = self.prior;
        let r = self.call(TickRequest::new(self.session, 0, kind::RESET, Epoch(0.0)))?;
        if r.outcome == outcome::OK {
            Ok(())
        } else {
            Err(link_err(format!("reset: {}", r.message())))
        }
    }

    fn restart(&mut self) -> Result<(), LinkError> {
        if !self.settings.restart {
            return Err(link_err("restart is not enabled (--restart)"));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.channel.cleanup_dead();
        self.child = start(&self.settings, &self.names, &self.plan_file, self.session).map_err(link_err)?;
        self.history.clear();
        self.nav = self.prior;
        self.await_server().map_err(link_err)
    }

    fn update_reference(&mut self, update: &Update) -> Result<(), LinkError> {
        send_update(self, |buf| update.encode(buf).ok().map(<[u8]>::len))
    }

    fn update_guidance(&mut self, update: &GuidanceFrame) -> Result<(), LinkError> {
        send_update(self, |buf| update.encode(buf).ok().map(<[u8]>::len))
    }

    fn save(&mut self) -> Result<Snapshot, LinkError> {
        Ok(Snapshot { nav: self.nav, mark: Mark::Replay(self.history.len()) })
    }

    fn load(&mut self, state: &Snapshot) -> Result<(), LinkError> {
        replay_to(self, state)
    }
}

impl Replay for IpcLink {
    fn events(&mut self) -> &mut Vec<Event> {
        &mut self.history
    }
}

impl Uplink for IpcLink {
    /// Send the frame in chunks; the reply to the last one says whether
    /// the flight process applied it.
    fn frame(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        self.history.push(Event::Frame(bytes.to_vec()));
        for req in TickRequest::uplink(self.session, bytes) {
            let r = self.call(req)?;
            match r.outcome {
                outcome::OK => {}
                outcome::REFUSED => return Err(LinkError::Refused(format!("update refused: {}", r.message()))),
                _ => return Err(link_err(format!("tick {}: the flight process refused the uplink: {}", r.tick, r.message()))),
            }
        }
        Ok(())
    }
}

impl Drop for IpcLink {
    fn drop(&mut self) {
        self.stop();
    }
}
