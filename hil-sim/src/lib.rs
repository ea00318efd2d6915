//! The guidance executive as a flight-software process, in lockstep with
//! the simulator over iceoryx2 shared memory.
//!
//! This library holds what both sides must agree on: the message types
//! ([`TickRequest`], [`TickResponse`]: session id, schema version and tick
//! counter in every message), their conversion from and to the
//! executive's inputs and outputs, and [`Channel`], the one builder of the
//! iceoryx2 configuration and services, so that both sides open them with
//! identical names and QoS. The simulator is the client of a
//! request-response service (one request in flight), each side wakes the
//! other through an event service, and waits block (no busy polling).
//!
//! Time belongs to the simulator: the flight process never reads a clock
//! for its logic, only to notice a silent peer.

pub mod flight;

use core::time::Duration;
use guidance_core::exec::{Input, NavFix};
use guidance_core::od::{Measurement, Observable, Observer};
use guidance_core::Epoch;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;

/// Version of the message layout; a peer with another one is refused.
/// 3: uplink chunks (the ground's update frames).
pub const SCHEMA_VERSION: u32 = 3;

/// What a request asks.
pub mod kind {
    /// Advance to the epoch.
    pub const TICK: u32 = 0;
    /// Deliver the fix, then advance.
    pub const FIX: u32 = 1;
    /// Deliver the measurement, then advance.
    pub const MEASUREMENT: u32 = 2;
    /// Back to the plan's initial state.
    pub const RESET: u32 = 3;
    /// Exit cleanly.
    pub const SHUTDOWN: u32 = 4;
    /// The next [`super::UPLINK_CHUNK`] bytes (at most) of the ground's
    /// update frames; the last chunk of a frame applies it.
    pub const UPLINK: u32 = 5;
}

/// Bytes of update frame one request carries: an 86 kB reference update
/// of 256 legs is 84 requests.
pub const UPLINK_CHUNK: usize = 1024;

/// The longest frame a flight process assembles from chunks.
pub const UPLINK_MAX: usize = 1 << 18;

/// How a request went.
pub mod outcome {
    /// Done; the reply fields hold.
    pub const OK: u32 = 0;
    /// The executive refused the input (its state is unchanged).
    pub const REFUSED: u32 = 1;
    /// The message itself was wrong (schema, session, kind, values).
    pub const MALFORMED: u32 = 2;
}

/// Simulator → flight: one tick.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("GuidanceTickRequestV3")]
#[repr(C)]
pub struct TickRequest {
    /// Session id (the simulator's choice, echoed).
    pub session: u64,
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// One of [`kind`].
    pub kind: u32,
    /// Tick counter, echoed.
    pub tick: u64,
    /// Step epoch, TDB s past J2000.
    pub epoch: f64,
    /// Fix epoch.
    pub fix_epoch: f64,
    /// Fix deviation, km and km/s.
    pub fix_dx: [f64; 6],
    /// Fix variances.
    pub fix_var: [f64; 6],
    /// Measurement type: 1 range, 2 range rate, 3 right ascension, 4 declination.
    pub meas_type: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// Measurement epoch.
    pub meas_epoch: f64,
    /// Measured value.
    pub meas_value: f64,
    /// Its 1σ.
    pub meas_sigma: f64,
    /// Observer state, km and km/s.
    pub observer: [f64; 6],
    /// Bytes used in `uplink`.
    pub uplink_len: u32,
    /// 1 on the last chunk of a frame.
    pub uplink_last: u32,
    /// A chunk of an update frame.
    pub uplink: [u8; UPLINK_CHUNK],
}

/// Bytes of a [`TickRequest`] in shared memory.
pub const REQUEST_BYTES: usize = 8 + 4 + 4 + 8 + 8 + 8 + 48 + 48 + 4 + 4 + 8 + 8 + 8 + 48 + 4 + 4 + UPLINK_CHUNK;

/// Longest reason carried by a response.
pub const MESSAGE_BYTES: usize = 160;

/// Flight → simulator: the reply to one tick.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("GuidanceTickResponseV3")]
#[repr(C)]
pub struct TickResponse {
    /// Session id of the request.
    pub session: u64,
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// One of [`outcome`].
    pub outcome: u32,
    /// Tick counter of the request.
    pub tick: u64,
    /// Time the flight process took from taking the request to having this
    /// reply ready, ns (diagnostics for the round-trip bench; nothing
    /// decides on it).
    pub service_ns: u64,
    /// Executive status word.
    pub status: u32,
    /// 1 when a maneuver was commanded in this tick.
    pub cmd_valid: u32,
    /// Its TCM index.
    pub cmd_tcm: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// Its execution epoch.
    pub cmd_epoch: f64,
    /// Its impulse, km/s (the executive's bits).
    pub cmd_dv_kms: [f64; 3],
    /// Epoch of the executive's estimate after the tick.
    pub est_epoch: f64,
    /// Its deviation from the nominal, km and km/s.
    pub est_dx: [f64; 6],
    /// Its covariance, row-major, km², km²/s, km²/s².
    pub est_p: [[f64; 6]; 6],
    /// Bytes used in `message`.
    pub message_len: u32,
    /// Why, when not OK (UTF-8).
    pub message: [u8; MESSAGE_BYTES],
}

impl TickRequest {
    /// A request of `kind` at `epoch` with no input.
    pub fn new(session: u64, tick: u64, kind: u32, epoch: Epoch) -> TickRequest {
        TickRequest {
            session,
            schema: SCHEMA_VERSION,
            kind,
            tick,
            epoch: epoch.0,
            fix_epoch: 0.0,
            fix_dx: [0.0; 6],
            fix_var: [0.0; 6],
            meas_type: 0,
            reserved: 0,
            meas_epoch: 0.0,
            meas_value: 0.0,
            meas_sigma: 0.0,
            observer: [0.0; 6],
            uplink_len: 0,
            uplink_last: 0,
            uplink: [0; UPLINK_CHUNK],
        }
    }

    /// The requests that carry `frame`, chunk by chunk.
    pub fn uplink(session: u64, frame: &[u8]) -> impl Iterator<Item = TickRequest> + '_ {
        let chunks = frame.len().div_ceil(UPLINK_CHUNK).max(1);
        (0..chunks).map(move |k| {
            let part = frame.get(k * UPLINK_CHUNK..((k + 1) * UPLINK_CHUNK).min(frame.len())).unwrap_or_default();
            let mut r = TickRequest::new(session, 0, kind::UPLINK, Epoch(0.0));
            r.uplink[..part.len()].copy_from_slice(part);
            r.uplink_len = part.len() as u32;
            r.uplink_last = u32::from(k + 1 == chunks);
            r
        })
    }

    /// The request that steps to `epoch` with `input`.
    pub fn step(session: u64, tick: u64, epoch: Epoch, input: &Input) -> TickRequest {
        match input {
            Input::Tick => TickRequest::new(session, tick, kind::TICK, epoch),
            Input::Fix(f) => {
                TickRequest { fix_epoch: f.epoch.0, fix_dx: f.dx, fix_var: f.var, ..TickRequest::new(session, tick, kind::FIX, epoch) }
            }
            Input::Measurement(m) => TickRequest {
                meas_type: match m.kind {
                    Observable::Range => 1,
                    Observable::RangeRate => 2,
                    Observable::RightAscension => 3,
                    Observable::Declination => 4,
                },
                meas_epoch: m.epoch.0,
                meas_value: m.value,
                meas_sigma: m.sigma,
                observer: [m.observer.r[0], m.observer.r[1], m.observer.r[2], m.observer.v[0], m.observer.v[1], m.observer.v[2]],
                ..TickRequest::new(session, tick, kind::MEASUREMENT, epoch)
            },
        }
    }

    /// The request as written by [`TickRequest::step`], [`TickRequest::new`]
    /// or [`TickRequest::uplink`] from what it carries: every field its
    /// kind does not use zero (a reset's and shutdown's epoch too).
    pub fn canonical(&self) -> Result<TickRequest, String> {
        let epoch = Epoch(self.epoch);
        match self.kind {
            kind::TICK | kind::FIX | kind::MEASUREMENT => Ok(TickRequest::step(self.session, self.tick, epoch, &self.input()?)),
            kind::RESET | kind::SHUTDOWN => Ok(TickRequest::new(self.session, self.tick, self.kind, Epoch(0.0))),
            kind::UPLINK => {
                let n = (self.uplink_len as usize).min(UPLINK_CHUNK);
                let mut r = TickRequest::new(self.session, self.tick, kind::UPLINK, Epoch(0.0));
                r.uplink[..n].copy_from_slice(&self.uplink[..n]);
                r.uplink_len = self.uplink_len;
                r.uplink_last = u32::from(self.uplink_last != 0);
                Ok(r)
            }
            k => Err(format!("request kind {k} (0..5)")),
        }
    }

    /// The request's image in shared memory: `repr(C)`, fields in order,
    /// little-endian, no padding ([`REQUEST_BYTES`]).
    pub fn to_bytes(&self) -> [u8; REQUEST_BYTES] {
        let mut out = [0u8; REQUEST_BYTES];
        let mut at = 0;
        let mut put = |b: &[u8]| {
            out[at..at + b.len()].copy_from_slice(b);
            at += b.len();
        };
        put(&self.session.to_le_bytes());
        put(&self.schema.to_le_bytes());
        put(&self.kind.to_le_bytes());
        put(&self.tick.to_le_bytes());
        for v in [self.epoch, self.fix_epoch].iter().chain(&self.fix_dx).chain(&self.fix_var) {
            put(&v.to_le_bytes());
        }
        put(&self.meas_type.to_le_bytes());
        put(&self.reserved.to_le_bytes());
        for v in [self.meas_epoch, self.meas_value, self.meas_sigma].iter().chain(&self.observer) {
            put(&v.to_le_bytes());
        }
        put(&self.uplink_len.to_le_bytes());
        put(&self.uplink_last.to_le_bytes());
        put(&self.uplink);
        out
    }

    /// The request whose image is `b` ([`TickRequest::to_bytes`]); every
    /// image is some request.
    pub fn from_bytes(b: &[u8; REQUEST_BYTES]) -> TickRequest {
        let mut at = 0;
        let mut take = |n: usize| {
            let s = &b[at..at + n];
            at += n;
            s
        };
        let mut u64_ = || u64::from_le_bytes(take(8).try_into().unwrap_or_default());
        let (session, schema_kind) = (u64_(), u64_());
        let tick = u64_();
        let mut f = || f64::from_bits(u64_());
        let (epoch, fix_epoch) = (f(), f());
        let fix_dx = core::array::from_fn(|_| f());
        let fix_var = core::array::from_fn(|_| f());
        let types = u64_();
        let mut f = || f64::from_bits(u64_());
        let (meas_epoch, meas_value, meas_sigma) = (f(), f(), f());
        let observer = core::array::from_fn(|_| f());
        let lens = u64_();
        let mut uplink = [0u8; UPLINK_CHUNK];
        uplink.copy_from_slice(&b[REQUEST_BYTES - UPLINK_CHUNK..]);
        let lo = |v: u64| v as u32;
        let hi = |v: u64| (v >> 32) as u32;
        TickRequest {
            session,
            schema: lo(schema_kind),
            kind: hi(schema_kind),
            tick,
            epoch,
            fix_epoch,
            fix_dx,
            fix_var,
            meas_type: lo(types),
            reserved: hi(types),
            meas_epoch,
            meas_value,
            meas_sigma,
            observer,
            uplink_len: lo(lens),
            uplink_last: hi(lens),
            uplink,
        }
    }

    /// The executive input of a tick, fix or measurement request.
    pub fn input(&self) -> Result<Input, String> {
        match self.kind {
            kind::TICK => Ok(Input::Tick),
            kind::FIX => Ok(Input::Fix(NavFix { epoch: Epoch(self.fix_epoch), dx: self.fix_dx, var: self.fix_var })),
            kind::MEASUREMENT => {
                let kind = match self.meas_type {
                    1 => Observable::Range,
                    2 => Observable::RangeRate,
                    3 => Observable::RightAscension,
                    4 => Observable::Declination,
                    t => return Err(format!("measurement type {t} (1..4)")),
                };
                let o = self.observer;
                Ok(Input::Measurement(Measurement {
                    epoch: Epoch(self.meas_epoch),
                    kind,
                    value: self.meas_value,
                    sigma: self.meas_sigma,
                    observer: Observer { r: [o[0], o[1], o[2]], v: [o[3], o[4], o[5]] },
                }))
            }
            k => Err(format!("request kind {k} carries no input")),
        }
    }
}

impl TickResponse {
    /// The reply to `req` with `outcome` and `why`.
    pub fn to(req: &TickRequest, outcome: u32, why: &str) -> TickResponse {
        let mut message = [0u8; MESSAGE_BYTES];
        let mut n = why.len().min(MESSAGE_BYTES);
        while !why.is_char_boundary(n) {
            n -= 1;
        }
        message[..n].copy_from_slice(&why.as_bytes()[..n]);
        TickResponse {
            session: req.session,
            schema: SCHEMA_VERSION,
            outcome,
            tick: req.tick,
            service_ns: 0,
            status: 0,
            cmd_valid: 0,
            cmd_tcm: 0,
            reserved: 0,
            cmd_epoch: 0.0,
            cmd_dv_kms: [0.0; 3],
            est_epoch: 0.0,
            est_dx: [0.0; 6],
            est_p: [[0.0; 6]; 6],
            message_len: n as u32,
            message,
        }
    }

    /// The reason, as text.
    pub fn message(&self) -> &str {
        let n = (self.message_len as usize).min(MESSAGE_BYTES);
        core::str::from_utf8(&self.message[..n]).unwrap_or("(not UTF-8)")
    }
}

/// Where a link's services live: a unique prefix per link (parallel
/// campaigns never meet) and a short root directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    /// iceoryx2 prefix, e.g. `gc12345_3_`.
    pub prefix: String,
    /// Root path for iceoryx2's files (≤ 60 characters).
    pub root: String,
}

/// The open services of one side.
pub struct Channel {
    /// The node (also the SIGTERM/SIGINT watcher).
    pub node: Node<ipc::Service>,
    rr: iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, TickRequest, (), TickResponse, ()>,
    to_flight: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    to_sim: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
}

/// The simulator's ports.
pub struct SimPorts {
    /// Sends ticks.
    pub client: Client<ipc::Service, TickRequest, (), TickResponse, ()>,
    /// Wakes the flight process.
    pub wake_flight: Notifier<ipc::Service>,
    /// Woken by the flight process.
    pub woken: Listener<ipc::Service>,
}

/// The flight process's ports.
pub struct FlightPorts {
    /// Answers ticks.
    pub server: Server<ipc::Service, TickRequest, (), TickResponse, ()>,
    /// Wakes the simulator.
    pub wake_sim: Notifier<ipc::Service>,
    /// Woken by the simulator.
    pub woken: Listener<ipc::Service>,
}

fn err<E: core::fmt::Debug>(what: &'static str) -> impl Fn(E) -> String {
    move |e| format!("{what}: {e:?}")
}

impl Channel {
    /// The iceoryx2 configuration, built in code (no file lookup).
    pub fn config(names: &Names) -> Result<Config, String> {
        if names.root.len() > 60 {
            return Err(format!("root path {:?} is longer than 60 characters", names.root));
        }
        let mut config = Config::default();
        config.global.prefix = FileName::new(names.prefix.as_bytes()).map_err(err("prefix"))?;
        config.global.set_root_path(&Path::new(names.root.as_bytes()).map_err(err("root path"))?);
        Ok(config)
    }

    /// Create the node `name` and open (or create) the three services,
    /// with the QoS both sides must share: one request in flight, no
    /// overflow, no fire-and-forget.
    pub fn open(names: &Names, name: &str) -> Result<Channel, String> {
        std::fs::create_dir_all(&names.root).map_err(|e| format!("{}: {e}", names.root))?;
        // The configuration is built here, not read: iceoryx2's notice that
        // no config file was found is noise. Errors still show.
        set_log_level(LogLevel::Error);
        let config = Channel::config(names)?;
        let node = NodeBuilder::new()
            .config(&config)
            .name(&NodeName::new(name).map_err(err("node name"))?)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(err("node"))?;
        let service = |s: &str| ServiceName::new(s).map_err(err("service name"));
        let rr = node
            .service_builder(&service("guidance/tick")?)
            .request_response::<TickRequest, TickResponse>()
            .max_active_requests_per_client(1)
            .max_clients(1)
            .max_servers(1)
            .enable_safe_overflow_for_requests(false)
            .enable_safe_overflow_for_responses(false)
            .enable_fire_and_forget_requests(false)
            .open_or_create()
            .map_err(err("request-response service"))?;
        let event =
            |s: &str| -> Result<_, String> { node.service_builder(&service(s)?).event().open_or_create().map_err(err("event service")) };
        let to_flight = event("guidance/wake-flight")?;
        let to_sim = event("guidance/wake-sim")?;
        Ok(Channel { node, rr, to_flight, to_sim })
    }

    /// The simulator's ports. The client never blocks on a flight process
    /// that does not take its requests (a stopped or hung one: iceoryx2
    /// would retry the delivery for ever); it drops the request, and the
    /// simulator's timeout on the reply reports the process hung.
    pub fn sim_ports(&self) -> Result<SimPorts, String> {
        Ok(SimPorts {
            client: self.rr.client_builder().backpressure_strategy(BackpressureStrategy::DiscardData).create().map_err(err("client"))?,
            wake_flight: self.to_flight.notifier_builder().create().map_err(err("notifier"))?,
            woken: self.to_sim.listener_builder().create().map_err(err("listener"))?,
        })
    }

    /// The flight process's ports.
    pub fn flight_ports(&self) -> Result<FlightPorts, String> {
        Ok(FlightPorts {
            // Nor does the flight process block on a simulator gone silent.
            server: self.rr.server_builder().backpressure_strategy(BackpressureStrategy::DiscardData).create().map_err(err("server"))?,
            wake_sim: self.to_sim.notifier_builder().create().map_err(err("notifier"))?,
            woken: self.to_flight.listener_builder().create().map_err(err("listener"))?,
        })
    }

    /// Servers connected to the tick service (the flight process is up).
    pub fn servers(&self) -> usize {
        self.rr.dynamic_config().number_of_servers()
    }

    /// Whether a termination signal (SIGTERM, SIGINT) arrived.
    pub fn terminated(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// Remove what dead nodes of this prefix left behind.
    pub fn cleanup_dead(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }
}
