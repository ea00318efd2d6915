//! The decoders under test, each with valid inputs built from the
//! reference scenario's own plans and the checks of what it did with a
//! mutated one:
//!
//! | target | input | decoder |
//! |---|---|---|
//! | `plan` | a plan frame (TG, DG, TG with the filter) | `Plan::decode_into` |
//! | `reference` | a reference-update frame | `Executive::uplink` |
//! | `guidance-tg`, `guidance-dg` | a guidance-update frame | `Executive::uplink` |
//! | `ipc` | a request's image in shared memory | `hil_sim::flight::Flight::answer` |
//! | `fmu-state` | a serialised FMU state | `Snapshot::from_bytes`, `Instance::restore` |
//!
//! Every target checks: an input refused by its envelope (or by the
//! executive) changes nothing; an accepted input re-encodes to itself; an
//! accepted input that was not resealed and is not a valid input of the
//! corpus passed its CRC by collision (checked, and counted).

use crate::fuzz::{Target, Verdict};
use crate::mutate::Shape;
use guidance_core::crc::crc32;
use guidance_core::exec::{Executive, Input, NavFix};
use guidance_core::frame::{FrameError, MessageError};
use guidance_core::guidance_update::{GuidanceUpdate, LawUpdate};
use guidance_core::plan::{DecodeError, Plan, MAX_NODES, MAX_ROWS, MAX_TCMS};
use guidance_core::reference::{Leg, ReferenceUpdate};
use guidance_core::uplink::{Standby, UplinkError};
use guidance_core::Epoch;
use guidance_executive::instance::{Instance, Snapshot, Value};
use guidance_executive::variables::{vr, Ty};
use hil_sim::flight::Flight;
use hil_sim::{kind, outcome, TickRequest, MESSAGE_BYTES, REQUEST_BYTES, SCHEMA_VERSION};
use sim_host::campaign::scenario::{NavMode, Scenario};
use sim_host::campaign::Campaign;
use sim_host::tour::uplink::Law;
use std::path::{Path, PathBuf};

/// The names of the targets, in the order a full run takes them.
pub const NAMES: [&str; 6] = ["plan", "reference", "guidance-tg", "guidance-dg", "ipc", "fmu-state"];

/// The reference scenario's plans: TG, DG (surrogate) and TG with the filter.
pub struct Plans {
    /// Target guidance, surrogate navigation.
    pub tg: Plan,
    /// Differential guidance, surrogate navigation.
    pub dg: Plan,
    /// Target guidance with the filter in the loop.
    pub tg_filter: Plan,
}

impl Plans {
    /// Built by the campaign's uplink builder from the stored nominal.
    pub fn reference() -> Result<Plans, String> {
        let surrogate = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).map_err(|e| e.to_string())?;
        let filter = Campaign::new(Scenario { samples: 1, nav: NavMode::Filter, ..Scenario::reference() }).map_err(|e| e.to_string())?;
        let plan = |c: &Campaign, law| c.plan(law).cloned().ok_or_else(|| "the campaign has no plan".to_string());
        Ok(Plans { tg: plan(&surrogate, Law::Tg)?, dg: plan(&surrogate, Law::Dg)?, tg_filter: plan(&filter, Law::Tg)? })
    }
}

fn encoded(f: impl FnOnce(&mut [u8]) -> Option<usize>) -> Vec<u8> {
    let mut buf = vec![0u8; 1 << 18];
    let n = f(&mut buf).unwrap_or(0);
    buf.truncate(n);
    buf
}

/// Seal an uplink frame: the length field (with `length`) and the CRC.
pub fn seal_frame(v: &mut [u8], length: bool) -> bool {
    let n = v.len();
    if n < 14 {
        return false;
    }
    if length {
        v[6..10].copy_from_slice(&((n - 14) as u32).to_le_bytes());
    }
    let crc = crc32(&v[..n - 4]);
    v[n - 4..].copy_from_slice(&crc.to_le_bytes());
    true
}

/// Whether the trailer of `v` is the CRC of the rest.
fn crc_holds(v: &[u8]) -> bool {
    v.len() >= 4 && crc32(&v[..v.len() - 4]).to_le_bytes() == v[v.len() - 4..]
}

/// The uplink frame's envelope: a u32 length at byte 6.
pub const FRAME: Shape = Shape { length_at: Some(6), fixed_size: false };

/// The outcome of an accepted input and the violation, if any.
fn accepted(corpus: &[Vec<u8>], input: &[u8], sealed: bool, reencoded: &[u8]) -> Verdict {
    let outcome = if corpus.iter().any(|c| c == input) {
        "accepted: a valid input of the corpus"
    } else if sealed {
        "accepted: a new valid input (resealed)"
    } else {
        "accepted as received, not of the corpus: CRC collision"
    };
    if reencoded != input {
        return Verdict::unless(outcome, false, || format!("accepted, re-encodes to other bytes ({} vs {})", reencoded.len(), input.len()));
    }
    Verdict::unless(outcome, sealed || crc_holds(input), || "accepted with a wrong CRC".into())
}

fn frame_error(e: FrameError) -> &'static str {
    match e {
        FrameError::Truncated => "refused: truncated",
        FrameError::TrailingBytes => "refused: trailing bytes",
        FrameError::BadMagic => "refused: bad magic",
        FrameError::UnsupportedVersion { .. } => "refused: version",
        FrameError::CrcMismatch { .. } => "refused: CRC",
    }
}

/// The plan frame decoder, into a standby slot.
pub struct PlanTarget {
    corpus: Vec<Vec<u8>>,
    slot: Box<Plan>,
    witness: Box<Plan>,
}

impl PlanTarget {
    /// Frames of the three plans.
    pub fn new(plans: &Plans) -> PlanTarget {
        let corpus = [&plans.tg, &plans.dg, &plans.tg_filter].map(|p| encoded(|b| p.encode(b).ok().map(<[u8]>::len))).to_vec();
        let slot = Box::new(plans.dg.clone());
        PlanTarget { corpus, witness: slot.clone(), slot }
    }
}

impl Target for PlanTarget {
    fn corpus(&self) -> &[Vec<u8>] {
        &self.corpus
    }
    fn check(&mut self, input: &[u8], sealed: bool) -> Verdict {
        let verdict = match self.slot.decode_into(input) {
            Ok(()) => accepted(&self.corpus, input, sealed, &encoded(|b| self.slot.encode(b).ok().map(<[u8]>::len))),
            Err(e) => {
                let outcome = match e {
                    DecodeError::Truncated => "refused: truncated",
                    DecodeError::TrailingBytes => "refused: trailing bytes",
                    DecodeError::BadMagic => "refused: bad magic",
                    DecodeError::UnsupportedVersion { .. } => "refused: version",
                    DecodeError::CrcMismatch { .. } => "refused: CRC",
                    DecodeError::Payload => "refused: payload",
                    DecodeError::NonCanonical => "refused: not canonical",
                    DecodeError::Invalid(_) => "refused: invalid plan",
                };
                let envelope = !matches!(e, DecodeError::Payload | DecodeError::NonCanonical | DecodeError::Invalid(_));
                Verdict::unless(outcome, !envelope || self.slot == self.witness, || format!("{e}: the slot changed"))
            }
        };
        if self.slot != self.witness {
            self.slot.clone_from(&self.witness);
        }
        verdict
    }
}

/// Update frames through the executive's uplink handler.
pub struct UplinkTarget {
    corpus: Vec<Vec<u8>>,
    pristine: Executive,
    exec: Executive,
    standby: Box<Standby<MAX_TCMS, MAX_ROWS, MAX_NODES>>,
    /// The fix that computes TCM 1 after an accepted update.
    fix: NavFix,
}

fn uplink_error(e: &UplinkError) -> &'static str {
    match e {
        UplinkError::Decode(_, MessageError::Frame(f)) => frame_error(*f),
        UplinkError::Decode(_, MessageError::Payload) => "refused: payload",
        UplinkError::Decode(_, MessageError::NonCanonical) => "refused: not canonical",
        UplinkError::Reference(_) => "refused by the executive: reference",
        UplinkError::Guidance(_) => "refused by the executive: guidance",
        UplinkError::UnknownMagic => "refused: bad magic",
        UplinkError::Truncated => "refused: truncated",
    }
}

impl UplinkTarget {
    /// Reference updates for the TG plan: a short stretch from the start,
    /// one from TCM 1's cut-off to the chain's end with jumps and noise.
    pub fn reference(plans: &Plans) -> Result<UplinkTarget, String> {
        let plan = &plans.tg;
        let nodes = plan.nodes.len();
        let stretch = |first: usize, count: usize, jump: f64| {
            let legs =
                plan.nodes[first..first + count].iter().map(|n| Leg { stm: n.stm, jump: [jump, -jump, 0.5 * jump, 0.0, 0.0, 1e-6 * jump] });
            let mut noise = [[0.0; 6]; 6];
            for (i, row) in noise.iter_mut().enumerate() {
                row[i] = if i < 3 { 1.0 } else { 1e-12 };
            }
            ReferenceUpdate::<MAX_NODES> {
                plan_id: plan.id(),
                first: first as u16,
                legs: legs.collect(),
                noise_node: (first + count - 1) as u16,
                noise,
            }
        };
        let cut = plan.node_at(plan.tcms[1].od_end).ok_or("TCM 2's cut-off is not a node")?;
        let updates = [stretch(1, 10, 0.0), stretch(1, 10, 2.5), stretch(cut + 1, nodes - cut - 1, 0.1)];
        let corpus = updates.iter().map(|u| encoded(|b| u.encode(b).ok().map(<[u8]>::len))).collect();
        UplinkTarget::new(plan, corpus)
    }

    /// Guidance updates for TCM 1 of `plan`: the nominal's own, and one
    /// with offsets (TG: row constants; DG: the target offset); TCM 2's.
    pub fn guidance(plan: &Plan) -> Result<UplinkTarget, String> {
        let nominal = |tcm| GuidanceUpdate::<MAX_TCMS, MAX_ROWS, 16>::nominal(plan, tcm).ok_or("no nominal guidance update");
        let mut offset = nominal(0)?;
        match &mut offset.law {
            LawUpdate::Target { rows } => rows.iter_mut().enumerate().for_each(|(k, r)| r.constant = 0.01 * k as f64),
            LawUpdate::Differential { offset, .. } => *offset = [3.0, -2.0, 1.0, 1e-4, 0.0, -1e-4],
        }
        let corpus = [nominal(0)?, offset, nominal(1)?].iter().map(|u| encoded(|b| u.encode(b).ok().map(<[u8]>::len))).collect();
        UplinkTarget::new(plan, corpus)
    }

    fn new(plan: &Plan, corpus: Vec<Vec<u8>>) -> Result<UplinkTarget, String> {
        let exec = Executive::new(plan.clone()).map_err(|e| e.to_string())?;
        let slot = plan.tcms[0];
        let fix =
            NavFix { epoch: slot.od_end, dx: [40.0, -15.0, 8.0, 2e-5, -1e-5, 5e-6], var: [16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11] };
        Ok(UplinkTarget { corpus, pristine: exec.clone(), exec, standby: Box::new(Standby::new()), fix })
    }
}

impl Target for UplinkTarget {
    fn corpus(&self) -> &[Vec<u8>] {
        &self.corpus
    }
    fn check(&mut self, input: &[u8], sealed: bool) -> Verdict {
        let before = self.exec.memory();
        match self.exec.uplink(input, &mut self.standby) {
            Err(e) => Verdict::unless(uplink_error(&e), self.exec.memory() == before, || format!("{e}: the executive changed")),
            Ok(kind) => {
                let again = match kind {
                    guidance_core::uplink::Uplinked::Reference => encoded(|b| self.standby.reference.encode(b).ok().map(<[u8]>::len)),
                    guidance_core::uplink::Uplinked::Guidance => encoded(|b| self.standby.guidance.encode(b).ok().map(<[u8]>::len)),
                };
                let mut v = accepted(&self.corpus, input, sealed, &again);
                // The executive flies on with what it took: TCM 1 is
                // computed, or refused with a typed error.
                let _ = self.exec.step(self.fix.epoch, &Input::Fix(self.fix));
                if v.violation.is_none() && v.outcome.starts_with("accepted: a new") {
                    v.outcome = "accepted: a new valid input (resealed), flown to TCM 1";
                }
                self.exec.clone_from(&self.pristine);
                v
            }
        }
    }
}

/// The flight process's reply to a request image.
pub struct IpcTarget {
    corpus: Vec<Vec<u8>>,
    /// The flight software before each request of the script.
    states: Vec<Flight>,
}

/// The session of the script.
const SESSION: u64 = 0x5eed_0000_0001;

impl IpcTarget {
    /// The script: a reset, then per TCM a tick a day before its cut-off,
    /// the fix, a tick at the burn; a reference update in chunks; ticks to
    /// the end; a shutdown. Request `k` has tick `k`.
    pub fn new(plans: &Plans) -> Result<IpcTarget, String> {
        let plan = &plans.tg;
        let mut script = vec![TickRequest::new(SESSION, 0, kind::RESET, Epoch(0.0))];
        for (k, slot) in plan.tcms.iter().enumerate() {
            let s = k as f64 + 1.0;
            let fix =
                NavFix { epoch: slot.od_end, dx: [10.0 * s, -5.0, 2.0, 1e-6 * s, 0.0, -1e-6], var: [4.0, 4.0, 4.0, 1e-12, 1e-12, 1e-12] };
            script.push(TickRequest::step(SESSION, 0, Epoch(slot.od_end.0 - 86_400.0), &Input::Tick));
            script.push(TickRequest::step(SESSION, 0, slot.od_end, &Input::Fix(fix)));
            script.push(TickRequest::step(SESSION, 0, slot.epoch, &Input::Tick));
            if k == 0 {
                let reference = UplinkTarget::reference(plans)?;
                script.extend(TickRequest::uplink(SESSION, &reference.corpus[2]));
            }
        }
        script.push(TickRequest::step(SESSION, 0, plan.end, &Input::Tick));
        script.push(TickRequest::new(SESSION, 0, kind::SHUTDOWN, Epoch(0.0)));
        let mut flight = Flight::new(plan.clone(), SESSION)?;
        let mut states = Vec::new();
        for (k, r) in script.iter_mut().enumerate() {
            r.tick = k as u64;
            states.push(flight.clone());
            let reply = flight.answer(r);
            if reply.outcome != outcome::OK {
                return Err(format!("the script's request {k} (kind {}) was not taken: {}", r.kind, reply.message()));
            }
        }
        Ok(IpcTarget { corpus: script.iter().map(|r| r.to_bytes().to_vec()).collect(), states })
    }
}

fn malformed(message: &str) -> &'static str {
    match message.split_whitespace().next().unwrap_or("") {
        "schema" => "malformed: schema",
        "session" => "malformed: session",
        "uplink" => "malformed: uplink chunk",
        "request" if message.contains("does not use") => "malformed: not canonical",
        "request" => "malformed: kind",
        "measurement" => "malformed: measurement type",
        _ => "malformed: other",
    }
}

impl Target for IpcTarget {
    fn corpus(&self) -> &[Vec<u8>] {
        &self.corpus
    }
    fn shape(&self) -> Shape {
        // The chunk length's field (a u32 at 216) is the only length.
        Shape { length_at: Some(REQUEST_BYTES - hil_sim::UPLINK_CHUNK - 8), fixed_size: true }
    }
    fn reseal(&self, _: &mut Vec<u8>, _: bool) -> bool {
        false
    }
    fn check(&mut self, input: &[u8], _: bool) -> Verdict {
        let Ok(image) = <&[u8; REQUEST_BYTES]>::try_from(input) else {
            return Verdict::unless("not an image", false, || format!("{} bytes", input.len()));
        };
        let req = TickRequest::from_bytes(image);
        let k = (req.tick % self.states.len() as u64) as usize;
        let base = &self.states[k];
        let mut flight = base.clone();
        let reply = flight.answer(&req);
        let well_formed = reply.session == req.session
            && reply.tick == req.tick
            && reply.schema == SCHEMA_VERSION
            && reply.outcome <= outcome::MALFORMED
            && (reply.message_len as usize) <= MESSAGE_BYTES
            && core::str::from_utf8(&reply.message[..(reply.message_len as usize).min(MESSAGE_BYTES)]).is_ok();
        if !well_formed {
            return Verdict::unless("reply", false, || {
                format!("ill-formed reply (outcome {}, message {:?})", reply.outcome, reply.message())
            });
        }
        let unchanged = || flight.exec.memory() == base.exec.memory();
        match reply.outcome {
            outcome::MALFORMED => Verdict::unless(malformed(reply.message()), unchanged(), || "malformed, changed the executive".into()),
            outcome::REFUSED => {
                let canonical = req.canonical().is_ok_and(|c| c.to_bytes() == *image);
                Verdict::unless("refused by the executive", unchanged() && canonical, || {
                    format!("refused ({}), changed the executive or not canonical", reply.message())
                })
            }
            _ => {
                let canonical = req.canonical().is_ok_and(|c| c.to_bytes() == *image);
                // The oracle: the executive stepped in process with what the
                // request carries.
                let same = match req.input() {
                    Ok(input) if req.kind != kind::UPLINK => {
                        let mut exec = base.exec.clone();
                        match exec.step(Epoch(req.epoch), &input) {
                            Ok(out) => {
                                let cmd = out.command.map(|c| (c.tcm as u32, c.epoch.0.to_bits(), c.dv.0.map(f64::to_bits)));
                                let got = (reply.cmd_valid == 1)
                                    .then(|| (reply.cmd_tcm, reply.cmd_epoch.to_bits(), reply.cmd_dv_kms.map(f64::to_bits)));
                                cmd == got
                                    && out.status == reply.status
                                    && out.estimate.dx.map(f64::to_bits) == reply.est_dx.map(f64::to_bits)
                            }
                            Err(_) => false,
                        }
                    }
                    _ => true,
                };
                let outcome = if self.corpus.iter().any(|c| c[..] == image[..]) {
                    "accepted: a request of the script"
                } else {
                    "accepted: a new request"
                };
                Verdict::unless(outcome, canonical && same, || {
                    format!("accepted kind {}: canonical {canonical}, as in process {same}", req.kind)
                })
            }
        }
    }
}

/// A serialised FMU state, decoded and restored into an instance.
pub struct FmuTarget {
    corpus: Vec<Vec<u8>>,
    instance: Instance,
    pristine: Snapshot,
}

/// The FMU's resources: the TG plan as `plan.gcpl`.
pub fn fmu_resources(plans: &Plans, dir: &Path) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let bytes = encoded(|b| plans.tg.encode(b).ok().map(<[u8]>::len));
    std::fs::write(dir.join("plan.gcpl"), bytes).map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(dir.to_path_buf())
}

impl FmuTarget {
    /// States of an instance: initialised; past TCM 1 with a fix; past
    /// TCM 2.
    pub fn new(plans: &Plans, resources: &Path) -> Result<FmuTarget, String> {
        let e = |e: guidance_executive::instance::CallError| e.to_string();
        let mut me = Instance::new("fuzz", resources, std::rc::Rc::new(|_, _, _| {})).map_err(e)?;
        me.enter_initialization().map_err(e)?;
        me.exit_initialization().map_err(e)?;
        let mut corpus = vec![me.snapshot().to_bytes()];
        for slot in plans.tg.tcms.iter().take(2) {
            me.do_step(me.time(), slot.od_end.0 - me.time()).map_err(e)?;
            let names: Vec<u32> = (0..13).map(|k| vr("fix.epoch") + k).collect();
            let fix = [slot.od_end.0, 30.0, -12.0, 4.0, 1e-5, -2e-5, 0.0, 16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11];
            me.set(&names, fix.map(Value::Real).to_vec()).map_err(e)?;
            me.set(&[vr("fix.valid")], vec![Value::Boolean(true)]).map_err(e)?;
            me.do_step(me.time(), 600.0).map_err(e)?;
            corpus.push(me.snapshot().to_bytes());
        }
        let pristine = me.snapshot();
        Ok(FmuTarget { corpus, instance: me, pristine })
    }
}

impl Target for FmuTarget {
    fn corpus(&self) -> &[Vec<u8>] {
        &self.corpus
    }
    fn shape(&self) -> Shape {
        Shape { length_at: None, fixed_size: false }
    }
    fn reseal(&self, v: &mut Vec<u8>, _: bool) -> bool {
        let n = v.len();
        if n < 12 {
            return false;
        }
        let crc = crc32(&v[..n - 4]);
        v[n - 4..].copy_from_slice(&crc.to_le_bytes());
        true
    }
    fn check(&mut self, input: &[u8], sealed: bool) -> Verdict {
        let snap = match Snapshot::from_bytes(input) {
            Ok(s) => s,
            Err(err) => {
                let m = err.to_string();
                let outcome = if m.starts_with("not a serialised") {
                    "refused: bad magic"
                } else if m.contains("CRC") {
                    "refused: CRC"
                } else if m.contains("canonical") {
                    "refused: not canonical"
                } else if m.contains("truncated") {
                    "refused: truncated"
                } else {
                    "refused: payload"
                };
                return Verdict::ok(outcome);
            }
        };
        let v = accepted(&self.corpus, input, sealed, &snap.to_bytes());
        let before = self.instance.snapshot();
        match self.instance.restore(&snap) {
            Err(_) => {
                let same = self.instance.snapshot() == before;
                let outcome = if v.outcome.starts_with("accepted: a new") { "decoded (resealed), restore refused" } else { v.outcome };
                Verdict::unless(outcome, same && v.violation.is_none(), || {
                    v.violation.clone().unwrap_or_else(|| "a refused restore changed the instance".into())
                })
            }
            Ok(()) => {
                // The instance flies on from what it took, or refuses with
                // an error: a step and a read.
                let _ = self.instance.do_step(self.instance.time(), 600.0);
                let _ = self.instance.get(&[vr("status")], Ty::Integer);
                let r = self.instance.restore(&self.pristine);
                let outcome = if v.outcome.starts_with("accepted: a new") {
                    "accepted: a new valid state (resealed), restored and stepped"
                } else {
                    v.outcome
                };
                Verdict::unless(outcome, v.violation.is_none() && r.is_ok(), || {
                    v.violation.clone().unwrap_or_else(|| "the pristine state no longer restores".into())
                })
            }
        }
    }
}
