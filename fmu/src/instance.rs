//! One FMU instance, independent of the FMI version: the variables, the
//! call-sequence state machine, the executive, its saved states.
//!
//! A step from `t` to `t + h` takes the inputs that are new (a
//! measurement whose `meas.epoch` or `meas.type` differs from the last
//! delivered one, then a fix whose `fix.epoch` does), each at its own
//! epoch, which may lie anywhere up to `t + h`; then it advances the
//! executive to `t + h`. An input the executive refuses is logged and
//! counted (`count.refused_inputs`); the step still completes with a
//! warning, and the executive's state is as before that input (it never
//! half-applies one).
//!
//! No master's step loses a TCM. A TCM is computed at its cut-off: with
//! the on-board filter by a tick at the cut-off when a step passes it,
//! with ground fixes when the fix arrives, for the arc stays open until
//! it does (however late: the TCM is then commanded after its epoch, and
//! that is logged as a warning, as is a TCM whose epoch passes while its
//! fix is awaited). A command stays out (`cmd.valid`) until the master
//! starts a step at or after its epoch, so a master on a fixed grid sees
//! it at least once; one it sees only after its epoch is logged.
//!
//! The `uplink` input carries the ground's updates as frames back to back
//! (FMI 3.0 Binary; FMI 2.0 the same bytes in hexadecimal in a String).
//! When its content is new, a step applies its frames in order before any
//! other input: a reference update re-centres the chain, a guidance update
//! replaces the TCM's linearisation. A frame that does not decode or that
//! the executive refuses is logged and counted like any refused input, and
//! changes nothing. A saved FMU state holds the executive's whole memory
//! (legs and updates included) and the last uplink delivered.

use crate::variables::{vr, Causality, Start, Ty, VARIABLES};
use guidance_core::exec::{Executive, Input, ManeuverCommand, Memory, NavFix};
use guidance_core::frame::frame_len;
use guidance_core::od::{Measurement, NavState, Observable, Observer};
use guidance_core::plan::{GuidanceLaw, NavSource, Plan, MAX_NODES, MAX_ROWS, MAX_TCMS};
use guidance_core::tg::TgSettings;
use guidance_core::uplink::Standby;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A variable's value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Value {
    /// Real.
    Real(f64),
    /// Integer.
    Integer(i32),
    /// Boolean.
    Boolean(bool),
    /// String.
    String(String),
    /// Binary.
    Binary(Vec<u8>),
}

/// Where the instance is in the co-simulation call sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// After instantiate: parameters and inputs may be set.
    Instantiated,
    /// Between enter and exit initialisation.
    Initialization,
    /// Stepping.
    StepComplete,
    /// After terminate.
    Terminated,
    /// After an error: only reset and free.
    Error,
}

/// Severity of a log message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Information.
    Ok,
    /// A warning.
    Warning,
    /// An error.
    Error,
}

/// Why a call was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum CallError {
    /// Not allowed in the current mode.
    Sequence(String),
    /// A bad argument (value reference, type, value).
    Argument(String),
    /// The plan could not be loaded.
    Plan(String),
}

impl core::fmt::Display for CallError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CallError::Sequence(m) | CallError::Argument(m) | CallError::Plan(m) => f.write_str(m),
        }
    }
}

/// The log sink: `(level, category, message)`.
pub type Logger = std::rc::Rc<dyn Fn(Level, &str, &str)>;

/// Everything a saved FMU state holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// The interface it was saved by ([`crate::variables::guid`]).
    guid: String,
    mode: Mode,
    values: Vec<Value>,
    exec: Option<Memory<MAX_TCMS, MAX_ROWS, MAX_NODES>>,
    time: f64,
    last_fix: Option<f64>,
    last_meas: Option<(f64, i32)>,
    last_uplink: Option<Value>,
    overdue: Option<u8>,
    plan_file: String,
    plan_crc: u32,
}

/// What the executive's steps within one communication step came to.
#[derive(Debug, Clone, Copy, Default)]
struct StepSum {
    /// Their status words, or-ed.
    status: u32,
    /// The first command.
    command: Option<ManeuverCommand>,
    /// The last estimate.
    estimate: Option<NavState>,
}

/// Magic of a serialised FMU state. 5: a CRC-32 trailer.
const STATE_MAGIC: &[u8; 8] = b"GCFMUST5";

/// One instance.
pub struct Instance {
    /// Instance name (for logs).
    pub name: String,
    resources: PathBuf,
    mode: Mode,
    values: Vec<Value>,
    plan: Box<Plan>,
    plan_file: String,
    plan_crc: u32,
    exec: Option<Box<Executive>>,
    time: f64,
    last_fix: Option<f64>,
    /// Epoch and type of the last measurement delivered.
    last_meas: Option<(f64, i32)>,
    /// The `uplink` value last delivered.
    last_uplink: Option<Value>,
    /// The TCM whose epoch passed without its fix, once logged.
    overdue: Option<u8>,
    /// Where uplink frames are decoded.
    standby: Box<Standby<MAX_TCMS, MAX_ROWS, MAX_NODES>>,
    logger: Logger,
    /// Log informational messages too.
    pub debug_logging: bool,
    /// The C strings last handed out by a string getter (valid until the
    /// next call, as both FMI versions specify).
    pub string_buffer: Vec<std::ffi::CString>,
    /// The bytes last handed out by the Binary getter, likewise.
    pub binary_buffer: Vec<Vec<u8>>,
}

fn load_plan(resources: &Path, file: &str) -> Result<(Box<Plan>, u32), CallError> {
    let path = resources.join(file);
    let bytes = std::fs::read(&path).map_err(|e| CallError::Plan(format!("plan {}: {e}", path.display())))?;
    let mut plan = Box::new(Plan::empty());
    plan.decode_into(&bytes).map_err(|e| CallError::Plan(format!("plan {}: {e}", path.display())))?;
    Ok((plan, plan_crc(&bytes)))
}

const PLAN_FILE: u32 = vr("plan_file");
const PLAN: u32 = vr("plan");

/// Where a plan set through the `plan` parameter came from, as a saved
/// state names it (a resource's name otherwise).
const PLAN_PARAMETER: &str = "(the plan parameter)";

/// FNV-1a, 32 bit, of a plan's frame.
fn plan_crc(bytes: &[u8]) -> u32 {
    bytes.iter().fold(0x811c_9dc5u32, |h, &b| (h ^ u32::from(b)).wrapping_mul(0x0100_0193))
}
const LAW: u32 = vr("law");
const DG_Q: u32 = vr("dg_q");
const GATE: u32 = vr("gate_nis");
const FIX_VALID: u32 = vr("fix.valid");
const FIX_EPOCH: u32 = vr("fix.epoch");
const FIX_DX: u32 = vr("fix.dx");
const FIX_VAR: u32 = vr("fix.var_x");
const MEAS_VALID: u32 = vr("meas.valid");
const MEAS_TYPE: u32 = vr("meas.type");
const MEAS_EPOCH: u32 = vr("meas.epoch");
const MEAS_VALUE: u32 = vr("meas.value");
const MEAS_SIGMA: u32 = vr("meas.sigma");
const MEAS_OBS: u32 = vr("meas.obs_x");
const UPLINK: u32 = vr("uplink");
const CMD_VALID: u32 = vr("cmd.valid");
const CMD_TCM: u32 = vr("cmd.tcm");
const CMD_EPOCH: u32 = vr("cmd.epoch");
const CMD_DV: u32 = vr("cmd.dv_x");
const CMD_DV_NORM: u32 = vr("cmd.dv");
const CMD_DV_KMS: u32 = vr("cmd.dv_x_kms");
const EST_EPOCH: u32 = vr("est.epoch");
const EST_DX: u32 = vr("est.dx");
const EST_SIGMA: u32 = vr("est.sigma_r");
/// The first of the 21 covariance outputs (upper triangle, row by row).
const EST_P: u32 = vr("est.P11");
const STATUS: u32 = vr("status");
const NEXT_CUTOFF: u32 = vr("next_cutoff");
const COUNT_USED: u32 = vr("count.measurements_used");
const COUNT_REFUSED: u32 = vr("count.refused_inputs");
const COUNT_UPDATES: u32 = vr("count.updates");
const TIME: u32 = vr("time");

fn start_values() -> Vec<Value> {
    VARIABLES
        .iter()
        .map(|v| match v.start {
            Start::Real(x) => Value::Real(x),
            Start::Integer(x) => Value::Integer(x),
            Start::Boolean(x) => Value::Boolean(x),
            Start::String(x) => Value::String(x.to_string()),
            Start::Binary => Value::Binary(Vec::new()),
        })
        .collect()
}

impl Instance {
    /// A new instance reading its plan from `resources` (the default
    /// `plan_file`); fails, with the reason, if the plan is missing or
    /// corrupt.
    pub fn new(name: &str, resources: &Path, logger: Logger) -> Result<Instance, CallError> {
        let values = start_values();
        let file = match &values[PLAN_FILE as usize] {
            Value::String(s) => s.clone(),
            _ => String::new(),
        };
        let (plan, plan_crc) = load_plan(resources, &file)?;
        let mut me = Instance {
            name: name.to_string(),
            resources: resources.to_path_buf(),
            mode: Mode::Instantiated,
            values,
            plan,
            plan_file: file,
            plan_crc,
            exec: None,
            time: 0.0,
            last_fix: None,
            last_meas: None,
            last_uplink: None,
            overdue: None,
            standby: Box::new(Standby::new()),
            logger,
            debug_logging: false,
            string_buffer: Vec::new(),
            binary_buffer: Vec::new(),
        };
        me.time = me.plan.start.0;
        me.set_real(TIME, me.time);
        Ok(me)
    }

    /// Log through the master's callback.
    pub fn log(&self, level: Level, category: &str, message: &str) {
        if level != Level::Ok || self.debug_logging {
            (self.logger)(level, category, message);
        }
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Enter the error mode (after a refused call the standard declares
    /// fatal to the step).
    pub fn fail(&mut self) {
        self.mode = Mode::Error;
    }

    fn sequence(&self, what: &str, allowed: &[Mode]) -> Result<(), CallError> {
        if allowed.contains(&self.mode) {
            Ok(())
        } else {
            Err(CallError::Sequence(format!("{what} is not allowed in mode {:?}", self.mode)))
        }
    }

    /// The plan's start epoch (the default start time).
    pub fn plan_start(&self) -> f64 {
        self.plan.start.0
    }

    /// The plan's end epoch.
    pub fn plan_end(&self) -> f64 {
        self.plan.end.0
    }

    /// Setup: the start time must lie within the plan.
    pub fn setup(&mut self, start_time: f64) -> Result<(), CallError> {
        self.sequence("setting up the experiment", &[Mode::Instantiated])?;
        self.select_plan()?;
        if !(start_time >= self.plan.start.0 && start_time <= self.plan.end.0) {
            return Err(CallError::Argument(format!(
                "start time {start_time} s is outside the plan [{}, {}] s (FMU time is TDB s past J2000)",
                self.plan.start.0, self.plan.end.0
            )));
        }
        self.time = start_time;
        self.set_real(TIME, start_time);
        Ok(())
    }

    /// Enter initialisation.
    pub fn enter_initialization(&mut self) -> Result<(), CallError> {
        self.sequence("entering initialization mode", &[Mode::Instantiated])?;
        self.mode = Mode::Initialization;
        Ok(())
    }

    /// Exit initialisation: apply the parameters, build the executive.
    pub fn exit_initialization(&mut self) -> Result<(), CallError> {
        self.sequence("exiting initialization mode", &[Mode::Initialization])?;
        self.exec = Some(self.build_executive()?);
        self.refresh_outputs(None);
        self.mode = Mode::StepComplete;
        Ok(())
    }

    /// The plan the parameters name, loaded when they changed: the `plan`
    /// frame if one is set, else `plan_file`'s resource. A frame that does
    /// not decode is refused with the decoder's reason.
    fn select_plan(&mut self) -> Result<(), CallError> {
        let frame = match self.values.get(PLAN as usize) {
            Some(Value::Binary(b)) => b.clone(),
            Some(Value::String(s)) => unhex(s).map_err(|why| CallError::Plan(format!("plan: {why}")))?,
            _ => Vec::new(),
        };
        if frame.is_empty() {
            let file = self.string(PLAN_FILE);
            if file != self.plan_file {
                (self.plan, self.plan_crc) = load_plan(&self.resources, &file)?;
                self.plan_file = file;
            }
            return Ok(());
        }
        let crc = plan_crc(&frame);
        if self.plan_file != PLAN_PARAMETER || crc != self.plan_crc {
            let mut plan = Box::new(Plan::empty());
            plan.decode_into(&frame).map_err(|e| CallError::Plan(format!("plan: {e}")))?;
            (self.plan, self.plan_crc, self.plan_file) = (plan, crc, PLAN_PARAMETER.into());
        }
        Ok(())
    }

    /// The executive for the current parameters (reloading the plan if
    /// they name another one).
    fn build_executive(&mut self) -> Result<Box<Executive>, CallError> {
        self.select_plan()?;
        let mut plan = self.plan.clone();
        match self.integer(LAW) {
            0 => {}
            1 => plan.law = GuidanceLaw::Target(TgSettings::default()),
            2 => plan.law = GuidanceLaw::Differential { q_s2: 0.0 },
            other => return Err(CallError::Argument(format!("law = {other}: expected 0 (plan), 1 (TG) or 2 (DG)"))),
        }
        let q = self.real(DG_Q);
        if let GuidanceLaw::Differential { q_s2 } = &mut plan.law {
            if q >= 0.0 {
                *q_s2 = q;
            }
        }
        let gate = self.real(GATE);
        if gate > 0.0 {
            plan.gate_nis = gate;
        }
        Executive::new(*plan).map(Box::new).map_err(|e| CallError::Plan(format!("plan with these parameters: {e}")))
    }

    /// Terminate.
    pub fn terminate(&mut self) -> Result<(), CallError> {
        self.sequence("terminate", &[Mode::StepComplete])?;
        self.mode = Mode::Terminated;
        Ok(())
    }

    /// Back to the state after instantiation.
    pub fn reset(&mut self) -> Result<(), CallError> {
        self.values = start_values();
        self.exec = None;
        self.time = self.plan.start.0;
        self.set_real(TIME, self.time);
        self.last_fix = None;
        self.last_meas = None;
        self.last_uplink = None;
        self.overdue = None;
        self.mode = Mode::Instantiated;
        Ok(())
    }

    fn check_vr(&self, r: u32, ty: Ty, setting: bool) -> Result<(), CallError> {
        let v = VARIABLES.get(r as usize).ok_or_else(|| CallError::Argument(format!("no variable with value reference {r}")))?;
        // FMI 2.0 reads and writes a Binary variable as a String.
        if v.start.ty() != ty && !(v.start.ty() == Ty::Binary && ty == Ty::String) {
            return Err(CallError::Argument(format!("{} (vr {r}) is {:?}, not {ty:?}", v.name, v.start.ty())));
        }
        if setting {
            let ok = match v.causality {
                Causality::Parameter => matches!(self.mode, Mode::Instantiated | Mode::Initialization),
                Causality::Input => matches!(self.mode, Mode::Instantiated | Mode::Initialization | Mode::StepComplete),
                Causality::Output => false,
            };
            if !ok {
                return Err(CallError::Sequence(format!("{} ({:?}) cannot be set in mode {:?}", v.name, v.causality, self.mode)));
            }
        } else if matches!(self.mode, Mode::Instantiated) {
            return Err(CallError::Sequence(format!("{} cannot be read before initialization mode", v.name)));
        }
        Ok(())
    }

    /// Read variables of type `ty`.
    pub fn get(&self, vrs: &[u32], ty: Ty) -> Result<Vec<Value>, CallError> {
        self.sequence("get", &[Mode::Instantiated, Mode::Initialization, Mode::StepComplete, Mode::Terminated, Mode::Error])?;
        vrs.iter()
            .map(|&r| {
                self.check_vr(r, ty, false)?;
                Ok(match (&self.values[r as usize], ty) {
                    (Value::Binary(b), Ty::String) => Value::String(hex(b)),
                    (v, _) => v.clone(),
                })
            })
            .collect()
    }

    /// Write variables of the values' type; nothing changes on an error.
    pub fn set(&mut self, vrs: &[u32], values: Vec<Value>) -> Result<(), CallError> {
        for (&r, v) in vrs.iter().zip(&values) {
            let ty = match v {
                Value::Real(x) => {
                    if x.is_nan() && VARIABLES.get(r as usize).is_some_and(|v| v.causality == Causality::Parameter) {
                        return Err(CallError::Argument(format!("vr {r}: NaN parameter")));
                    }
                    Ty::Real
                }
                Value::Integer(_) => Ty::Integer,
                Value::Boolean(_) => Ty::Boolean,
                Value::String(_) => Ty::String,
                Value::Binary(_) => Ty::Binary,
            };
            self.check_vr(r, ty, true)?;
        }
        for (&r, v) in vrs.iter().zip(values) {
            self.values[r as usize] = v;
        }
        Ok(())
    }

    fn real(&self, r: u32) -> f64 {
        match self.values.get(r as usize) {
            Some(Value::Real(x)) => *x,
            _ => f64::NAN,
        }
    }
    fn integer(&self, r: u32) -> i32 {
        match self.values.get(r as usize) {
            Some(Value::Integer(x)) => *x,
            _ => 0,
        }
    }
    fn boolean(&self, r: u32) -> bool {
        matches!(self.values.get(r as usize), Some(Value::Boolean(true)))
    }
    fn string(&self, r: u32) -> String {
        match self.values.get(r as usize) {
            Some(Value::String(s)) => s.clone(),
            _ => String::new(),
        }
    }
    fn set_real(&mut self, r: u32, x: f64) {
        if let Some(v) = self.values.get_mut(r as usize) {
            *v = Value::Real(x);
        }
    }
    fn set_integer(&mut self, r: u32, x: i32) {
        if let Some(v) = self.values.get_mut(r as usize) {
            *v = Value::Integer(x);
        }
    }
    fn reals<const N: usize>(&self, first: u32) -> [f64; N] {
        core::array::from_fn(|k| self.real(first + k as u32))
    }

    /// The current FMU time.
    pub fn time(&self) -> f64 {
        self.time
    }

    fn refresh_outputs(&mut self, step: Option<&StepSum>) {
        let Some(exec) = &self.exec else { return };
        let st = exec.state();
        let nav = step.and_then(|s| s.estimate).unwrap_or(st.nav);
        let next = exec.next_cutoff().map_or(exec.plan().end.0, |e| e.0);
        let c = st.counters;
        self.set_real(EST_EPOCH, nav.epoch.0);
        for k in 0..6 {
            self.set_real(EST_DX + k as u32, nav.dx[k]);
        }
        self.set_real(EST_SIGMA, (nav.p[0][0] + nav.p[1][1] + nav.p[2][2]).sqrt());
        let upper = (0..6).flat_map(|i| (i..6).map(move |j| (i, j)));
        for (k, (i, j)) in upper.enumerate() {
            self.set_real(EST_P + k as u32, nav.p[i][j]);
        }
        self.set_real(NEXT_CUTOFF, next);
        let counts = [c.measurements_used, c.measurements_rejected, c.fixes, c.commands, c.solve_failures];
        for (k, n) in counts.iter().enumerate() {
            self.set_integer(COUNT_USED + k as u32, i32::try_from(*n).unwrap_or(i32::MAX));
        }
        self.set_real(TIME, self.time);
        let Some(step) = step else { return };
        self.set_integer(STATUS, step.status as i32);
        if let Some(cmd) = step.command {
            self.values[CMD_VALID as usize] = Value::Boolean(true);
            let dv = cmd.dv.mps();
            self.set_integer(CMD_TCM, i32::from(cmd.tcm));
            self.set_real(CMD_EPOCH, cmd.epoch.0);
            for (k, v) in dv.iter().enumerate() {
                self.set_real(CMD_DV + k as u32, *v);
            }
            self.set_real(CMD_DV_NORM, (dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]).sqrt());
            for (k, v) in cmd.dv.0.iter().enumerate() {
                self.set_real(CMD_DV_KMS + k as u32, *v);
            }
        }
    }

    /// Step from `t` by `h`; `Ok(true)` when an input was refused (a
    /// warning), `Ok(false)` when all went well.
    ///
    /// In order: a command whose epoch the master has reached (`t ≥
    /// cmd.epoch`) is withdrawn; new uplink frames are applied; each new
    /// input takes effect at its own epoch (`meas.epoch`, `fix.epoch`),
    /// after the cut-offs before it have been closed; then the executive
    /// is advanced to `t + h` (`Instance::advance`).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<bool, CallError> {
        self.sequence("doStep", &[Mode::StepComplete])?;
        if !(h >= 0.0 && h.is_finite()) {
            return Err(CallError::Argument(format!("communication step {h} s")));
        }
        // The master's time may differ from ours by its own rounding: a few
        // ulp of the epoch (1e-7 s near 1e9 s) or a microsecond.
        if (t - self.time).abs() > 1e-6 + 4.0 * f64::EPSILON * self.time.abs() {
            return Err(CallError::Argument(format!("communication point {t} s is not the FMU's time {} s", self.time)));
        }
        let end = Epoch(t + h);
        if self.boolean(CMD_VALID) && self.real(CMD_EPOCH) <= t {
            self.values[CMD_VALID as usize] = Value::Boolean(false);
        }
        let refused_before = self.integer(COUNT_REFUSED);
        self.deliver_uplink(end);
        let mut step = StepSum::default();
        let mut input_at_end = false;
        for (at, input) in self.new_inputs() {
            if at > end {
                self.refuse(&format!("at {} s: {input:?} refused: its epoch {} s is after the step's end", end.0, at.0));
                continue;
            }
            self.close_arcs_before(at, &mut step);
            input_at_end |= self.run(at, &input, &mut step) && at == end;
        }
        // An input taken at the step's end is the executive's step there.
        if !input_at_end {
            self.advance(end, &mut step);
        }
        self.time = end.0;
        if let Some(cmd) = step.command {
            if cmd.epoch.0 < end.0 {
                self.log(
                    Level::Warning,
                    "logStatusWarning",
                    &format!(
                        "TCM {} is commanded for {} s, which the master has passed (its step ends at {} s): \
                         step to cmd.epoch to execute it on time",
                        cmd.tcm, cmd.epoch.0, end.0
                    ),
                );
            }
        }
        self.refresh_outputs(Some(&step));
        Ok(self.integer(COUNT_REFUSED) != refused_before)
    }

    /// The measurement and the fix the master set since the last step
    /// (new epoch, or new type for a measurement), in that order, each
    /// with its own epoch.
    fn new_inputs(&mut self) -> Vec<(Epoch, Input)> {
        let mut inputs = Vec::new();
        // A measurement is new when its epoch or its type is (range and
        // range rate share their epochs).
        let meas = (self.real(MEAS_EPOCH), self.integer(MEAS_TYPE));
        if self.boolean(MEAS_VALID) && self.last_meas != Some(meas) {
            self.last_meas = Some(meas);
            let kind = match self.integer(MEAS_TYPE) {
                1 => Some(Observable::Range),
                2 => Some(Observable::RangeRate),
                3 => Some(Observable::RightAscension),
                4 => Some(Observable::Declination),
                _ => None,
            };
            match kind {
                Some(kind) => {
                    let obs: [f64; 6] = self.reals(MEAS_OBS);
                    let epoch = Epoch(self.real(MEAS_EPOCH));
                    inputs.push((
                        epoch,
                        Input::Measurement(Measurement {
                            epoch,
                            kind,
                            value: self.real(MEAS_VALUE),
                            sigma: self.real(MEAS_SIGMA),
                            observer: Observer { r: [obs[0], obs[1], obs[2]], v: [obs[3], obs[4], obs[5]] },
                        }),
                    ));
                }
                None => self.refuse(&format!("meas.type = {}: expected 1..4", self.integer(MEAS_TYPE))),
            }
        }
        if self.boolean(FIX_VALID) && self.last_fix != Some(self.real(FIX_EPOCH)) {
            self.last_fix = Some(self.real(FIX_EPOCH));
            let epoch = Epoch(self.real(FIX_EPOCH));
            inputs.push((epoch, Input::Fix(NavFix { epoch, dx: self.reals(FIX_DX), var: self.reals(FIX_VAR) })));
        }
        inputs
    }

    /// One executive step, summed into `step`; `false` (logged and
    /// counted) if the executive refused it.
    fn run(&mut self, epoch: Epoch, input: &Input, step: &mut StepSum) -> bool {
        let Some(exec) = self.exec.as_mut() else { return false };
        match exec.step(epoch, input) {
            Ok(o) => {
                step.status |= o.status;
                step.command = step.command.or(o.command);
                step.estimate = Some(o.estimate);
                true
            }
            Err(e) => {
                self.refuse(&format!("at {} s: {input:?} refused: {e}", epoch.0));
                false
            }
        }
    }

    /// The next cut-off still open, the TCM it serves and that TCM's
    /// epoch.
    fn open_arc(&self) -> Option<(Epoch, u8, Epoch)> {
        let exec = self.exec.as_ref()?;
        let k = exec.state().next_tcm;
        exec.plan().tcms.get(usize::from(k)).map(|s| (s.od_end, k, s.epoch))
    }

    /// Close every arc whose cut-off lies before `at` (an input's epoch,
    /// or with the filter the step's end), each by a tick at its cut-off:
    /// with the on-board filter on its estimate; with ground fixes without
    /// a fix (the input shows it did not come), which is logged.
    fn close_arcs_before(&mut self, at: Epoch, step: &mut StepSum) {
        while let Some((cutoff, k, _)) = self.open_arc().filter(|(c, _, _)| *c < at) {
            if self.ground_fixes() {
                self.log(
                    Level::Warning,
                    "logStatusWarning",
                    &format!(
                        "TCM {k}: no fix came for its arc (cut-off {} s) before an input of {} s; it is not commanded",
                        cutoff.0, at.0
                    ),
                );
            }
            if !self.run(cutoff, &Input::Tick, step) {
                break;
            }
        }
    }

    /// Advance the executive to the step's end `end`. With the on-board
    /// filter each cut-off passed is closed by a tick at the cut-off
    /// itself, so that its TCM is computed before its epoch whatever the
    /// master's step; then a tick at `end` (one that ends on a cut-off
    /// closes that arc). With ground fixes an arc whose cut-off has come
    /// stays open until its fix arrives, however late: the executive is
    /// not advanced past it, and a TCM whose epoch passes without its fix
    /// is logged once.
    fn advance(&mut self, end: Epoch, step: &mut StepSum) {
        if self.ground_fixes() {
            if let Some((cutoff, k, epoch)) = self.open_arc().filter(|(c, _, _)| *c <= end) {
                if end >= epoch && self.overdue != Some(k) {
                    self.overdue = Some(k);
                    self.log(
                        Level::Warning,
                        "logStatusWarning",
                        &format!(
                            "TCM {k} (epoch {} s) is due and no fix has come for its arc (cut-off {} s): \
                             it will be commanded, late, when the fix comes",
                            epoch.0, cutoff.0
                        ),
                    );
                }
                return;
            }
        } else {
            self.close_arcs_before(end, step);
        }
        self.run(end, &Input::Tick, step);
    }

    fn ground_fixes(&self) -> bool {
        self.exec.as_ref().is_some_and(|e| e.plan().nav == NavSource::GroundFix)
    }

    /// Apply the `uplink` frames if their content is new.
    fn deliver_uplink(&mut self, epoch: Epoch) {
        let Some(current) = self.values.get(UPLINK as usize) else { return };
        // Unchanged since the last step: nothing to decode (most steps).
        if self.last_uplink.as_ref() == Some(current) {
            return;
        }
        let current = current.clone();
        let bytes: Result<std::borrow::Cow<'_, [u8]>, String> = match &current {
            Value::Binary(b) => Ok(b.as_slice().into()),
            Value::String(s) => unhex(s).map(Into::into),
            _ => Ok((&[][..]).into()),
        };
        match bytes {
            Err(why) => self.refuse(&format!("at {} s: uplink refused: {why}", epoch.0)),
            Ok(bytes) => {
                let mut rest = &bytes[..];
                let mut k = 0;
                while !rest.is_empty() {
                    let n = frame_len(rest).unwrap_or(rest.len()).min(rest.len());
                    let (frame, tail) = rest.split_at(n);
                    if let Err(why) = self.apply_frame(frame) {
                        self.refuse(&format!("at {} s: uplink frame {k} refused: {why}", epoch.0));
                    } else {
                        let c = self.integer(COUNT_UPDATES).saturating_add(1);
                        self.set_integer(COUNT_UPDATES, c);
                    }
                    rest = tail;
                    k += 1;
                }
            }
        }
        self.last_uplink = Some(current);
    }

    /// One uplink frame, through the executive's own handler.
    fn apply_frame(&mut self, frame: &[u8]) -> Result<(), String> {
        let exec = self.exec.as_mut().ok_or("no executive")?;
        exec.uplink(frame, &mut self.standby).map(|_| ()).map_err(|e| e.to_string())
    }

    fn refuse(&mut self, why: &str) {
        let n = self.integer(COUNT_REFUSED).saturating_add(1);
        self.set_integer(COUNT_REFUSED, n);
        self.log(Level::Warning, "logStatusWarning", why);
    }

    /// The state to save.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            guid: crate::variables::guid(),
            mode: self.mode,
            values: self.values.clone(),
            exec: self.exec.as_ref().map(|e| e.memory()),
            time: self.time,
            last_fix: self.last_fix,
            last_meas: self.last_meas,
            last_uplink: self.last_uplink.clone(),
            overdue: self.overdue,
            plan_file: self.plan_file.clone(),
            plan_crc: self.plan_crc,
        }
    }

    /// Restore a saved state (of this plan).
    pub fn restore(&mut self, s: &Snapshot) -> Result<(), CallError> {
        let guid = crate::variables::guid();
        if s.guid != guid {
            return Err(CallError::Argument(format!("FMU state of another FMU build (interface {}, this FMU's {guid})", s.guid)));
        }
        if s.plan_file != self.plan_file || s.plan_crc != self.plan_crc {
            return Err(CallError::Argument("FMU state was saved with another plan".into()));
        }
        if s.values.len() != self.values.len() {
            return Err(CallError::Argument("FMU state has another variable table".into()));
        }
        let values = core::mem::replace(&mut self.values, s.values.clone());
        self.exec = match &s.exec {
            Some(memory) => {
                let restored = self.build_executive().and_then(|mut exec| {
                    exec.restore_memory(memory).map(|()| exec).map_err(|e| CallError::Argument(format!("FMU state: {e}")))
                });
                match restored {
                    Ok(exec) => Some(exec),
                    Err(e) => {
                        self.values = values;
                        return Err(e);
                    }
                }
            }
            None => None,
        };
        self.mode = s.mode;
        self.time = s.time;
        self.last_fix = s.last_fix;
        self.last_meas = s.last_meas;
        self.last_uplink = s.last_uplink.clone();
        self.overdue = s.overdue;
        Ok(())
    }
}

/// Bytes as lower-case hexadecimal digits (the FMI 2.0 carrier of
/// `uplink`).
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hexadecimal digits back to bytes; the first bad digit is named.
pub fn unhex(text: &str) -> Result<Vec<u8>, String> {
    let digits = text.as_bytes();
    if !digits.len().is_multiple_of(2) {
        return Err(format!("{} hexadecimal digits, an odd number", digits.len()));
    }
    let value = |k: usize| -> Result<u8, String> {
        let c = digits.get(k).copied().unwrap_or(b'?');
        (c as char).to_digit(16).map(|d| d as u8).ok_or_else(|| format!("{:?} at position {k} is not a hexadecimal digit", c as char))
    };
    (0..digits.len() / 2).map(|k| Ok(value(2 * k)? << 4 | value(2 * k + 1)?)).collect()
}

impl Snapshot {
    /// Bytes: a magic, the postcard encoding, and the CRC-32 (LE) of every
    /// byte before it, so that a state damaged in the importer's keeping
    /// is refused rather than restored.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut v = STATE_MAGIC.to_vec();
        v.extend(postcard::to_allocvec(self).unwrap_or_default());
        let crc = guidance_core::crc::crc32(&v);
        v.extend(crc.to_le_bytes());
        v
    }

    /// From [`Snapshot::to_bytes`]: the magic, the CRC, a payload that
    /// decodes and is the canonical encoding of what it holds.
    pub fn from_bytes(b: &[u8]) -> Result<Snapshot, SnapshotError> {
        if !b.starts_with(STATE_MAGIC) {
            return Err(SnapshotError::Magic);
        }
        let (head, tail) = b.split_at_checked(b.len().saturating_sub(4)).ok_or(SnapshotError::Truncated)?;
        let body = head.get(STATE_MAGIC.len()..).ok_or(SnapshotError::Truncated)?;
        let stored = u32::from_le_bytes(tail.try_into().map_err(|_| SnapshotError::Truncated)?);
        let computed = guidance_core::crc::crc32(head);
        if stored != computed {
            return Err(SnapshotError::Crc { computed, stored });
        }
        let snap: Snapshot = postcard::from_bytes(body).map_err(SnapshotError::Payload)?;
        if postcard::to_allocvec(&snap).ok().as_deref() != Some(body) {
            return Err(SnapshotError::NotCanonical);
        }
        Ok(snap)
    }
}

/// Why bytes are not a serialised state of this FMU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SnapshotError {
    /// Another magic: not this FMU's state, or an older format.
    Magic,
    /// Shorter than a magic and a CRC.
    Truncated,
    /// The CRC of the bytes and the one they carry differ.
    Crc {
        /// Of the bytes.
        computed: u32,
        /// As stored.
        stored: u32,
    },
    /// The payload does not decode.
    Payload(postcard::Error),
    /// The payload decodes but is not the canonical encoding of what it
    /// holds.
    NotCanonical,
}

impl core::fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SnapshotError::Magic => f.write_str("not a serialised FMU state of this FMU"),
            SnapshotError::Truncated => f.write_str("corrupt serialised FMU state: truncated"),
            SnapshotError::Crc { computed, stored } => {
                write!(f, "corrupt serialised FMU state: CRC {computed:#010x}, the state says {stored:#010x}")
            }
            SnapshotError::Payload(e) => write!(f, "corrupt serialised FMU state: {e}"),
            SnapshotError::NotCanonical => f.write_str("corrupt serialised FMU state: not the canonical encoding of what it holds"),
        }
    }
}

impl std::error::Error for SnapshotError {}

impl From<SnapshotError> for CallError {
    fn from(e: SnapshotError) -> Self {
        CallError::Argument(e.to_string())
    }
}
