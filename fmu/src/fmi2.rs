//! The FMI 2.0 co-simulation C ABI over [`Instance`]: every function of
//! the standard's `fmi2Functions.h` (model-exchange ones answer
//! `fmi2Error`: this FMU is co-simulation only), with `#[repr(C)]` types
//! written after `fmi2FunctionTypes.h` / `fmi2TypesPlatform.h`. No panic
//! crosses the boundary: each entry point catches unwinding and answers
//! `fmi2Fatal`. Refused calls log why through the master's logger.

#![allow(non_snake_case, non_camel_case_types, clippy::missing_safety_doc)]

use crate::instance::{CallError, Instance, Level, Snapshot, Value};
use crate::variables::Ty;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// `fmi2Status`.
pub type fmi2Status = c_int;
/// `fmi2OK`.
pub const OK: fmi2Status = 0;
/// `fmi2Warning`.
pub const WARNING: fmi2Status = 1;
/// `fmi2Error`.
pub const ERROR: fmi2Status = 3;
/// `fmi2Fatal`.
pub const FATAL: fmi2Status = 4;

/// `fmi2Component`.
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean`.
pub type fmi2Boolean = c_int;
/// `fmi2String`.
pub type fmi2String = *const c_char;
/// `fmi2Byte`.
pub type fmi2Byte = c_char;
/// `fmi2Type`: `fmi2ModelExchange = 0`, `fmi2CoSimulation = 1`.
pub type fmi2Type = c_int;
/// `fmi2StatusKind`.
pub type fmi2StatusKind = c_int;

/// `fmi2CallbackLogger` (variadic; called with the message as the format).
pub type fmi2CallbackLogger = Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...)>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// Logger.
    pub logger: fmi2CallbackLogger,
    /// `calloc`-like allocator (unused: the FMU allocates with Rust's).
    pub allocateMemory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// Its `free`.
    pub freeMemory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Asynchronous step notification (unused: steps are synchronous).
    pub stepFinished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    /// Passed back to the callbacks.
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// The instance behind an `fmi2Component`.
struct Fmi2 {
    inner: Instance,
}

fn status_of(level: Level) -> fmi2Status {
    match level {
        Level::Ok => OK,
        Level::Warning => WARNING,
        Level::Error => ERROR,
    }
}

/// `file:///a/b` or `file:/a/b` (percent-decoded) to a path.
pub fn path_of_uri(uri: &str) -> Option<std::path::PathBuf> {
    let rest = uri.strip_prefix("file://").or_else(|| uri.strip_prefix("file:"))?;
    let rest = rest.strip_prefix("localhost").unwrap_or(rest);
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut k = 0;
    while k < bytes.len() {
        if bytes[k] == b'%' && k + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[k + 1..k + 3]).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            k += 3;
        } else {
            out.push(bytes[k]);
            k += 1;
        }
    }
    Some(std::path::PathBuf::from(String::from_utf8(out).ok()?))
}

unsafe fn str_of<'a>(s: fmi2String) -> &'a str {
    if s.is_null() {
        ""
    } else {
        unsafe { CStr::from_ptr(s) }.to_str().unwrap_or("")
    }
}

/// Run `f`, turning a panic into `fmi2Fatal`.
fn guard(f: impl FnOnce() -> fmi2Status) -> fmi2Status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(FATAL)
}

/// Run `f` on the instance, logging and mapping a refused call.
unsafe fn with(c: fmi2Component, f: impl FnOnce(&mut Instance) -> Result<fmi2Status, CallError>) -> fmi2Status {
    guard(|| {
        if c.is_null() {
            return ERROR;
        }
        let me = unsafe { &mut *(c as *mut Fmi2) };
        match f(&mut me.inner) {
            Ok(s) => s,
            Err(e) => {
                me.inner.log(Level::Error, "logStatusError", &e.to_string());
                ERROR
            }
        }
    })
}

unsafe fn slice<'a, T>(p: *const T, n: usize) -> &'a [T] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(p, n) }
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> &'a mut [T] {
    if n == 0 || p.is_null() {
        &mut []
    } else {
        unsafe { std::slice::from_raw_parts_mut(p, n) }
    }
}

/// `"default"`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `"2.0"`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// Log categories: any of the declared ones turns debug logging on.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(c: fmi2Component, on: fmi2Boolean, n: usize, cats: *const fmi2String) -> fmi2Status {
    unsafe {
        with(c, |me| {
            for &cat in slice(cats, n) {
                let name = str_of(cat);
                if !crate::LOG_CATEGORIES.iter().any(|(c, _)| *c == name) {
                    return Err(CallError::Argument(format!("unknown log category {name:?}")));
                }
            }
            me.debug_logging = on != 0;
            Ok(OK)
        })
    }
}

/// Instantiate: checks the type, the GUID and the plan in the resources.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    name: fmi2String,
    kind: fmi2Type,
    guid: fmi2String,
    resources: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    catch_unwind(AssertUnwindSafe(|| {
        let name = unsafe { str_of(name) }.to_string();
        let cb = if functions.is_null() { None } else { Some(unsafe { *functions }) };
        let cname = CString::new(name.clone()).unwrap_or_default();
        let log = move |level: Level, cat: &str, msg: &str| {
            let Some(cb) = cb else { return };
            let Some(logger) = cb.logger else { return };
            let (cat, msg) =
                (CString::new(cat).unwrap_or_default(), CString::new(msg.replace('\0', " ").replace('%', "%%")).unwrap_or_default());
            // The message is the format string ('%' escaped), with no
            // arguments: loggers that cannot read C varargs still see it.
            unsafe { logger(cb.componentEnvironment, cname.as_ptr(), status_of(level), cat.as_ptr(), msg.as_ptr()) };
        };
        if kind != 1 {
            log(Level::Error, "logStatusError", "this FMU supports co-simulation only");
            return std::ptr::null_mut();
        }
        let want = crate::variables::guid();
        let got = unsafe { str_of(guid) };
        if got != want {
            log(Level::Error, "logStatusError", &format!("GUID {got} is not this FMU's {want}"));
            return std::ptr::null_mut();
        }
        let res = unsafe { str_of(resources) };
        let Some(dir) = path_of_uri(res) else {
            log(Level::Error, "logStatusError", &format!("resource location {res:?} is not a file URI"));
            return std::ptr::null_mut();
        };
        match Instance::new(&name, &dir, Box::new(log.clone())) {
            Ok(mut inner) => {
                inner.debug_logging = logging_on != 0;
                Box::into_raw(Box::new(Fmi2 { inner })) as fmi2Component
            }
            Err(e) => {
                log(Level::Error, "logStatusError", &format!("instantiation failed: {e}"));
                std::ptr::null_mut()
            }
        }
    }))
    .unwrap_or(std::ptr::null_mut())
}

/// Free.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = guard(|| {
        if !c.is_null() {
            drop(unsafe { Box::from_raw(c as *mut Fmi2) });
        }
        OK
    });
}

/// Setup: the start time must lie in the plan (TDB s past J2000).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _tol_defined: fmi2Boolean,
    _tol: fmi2Real,
    start: fmi2Real,
    _stop_defined: fmi2Boolean,
    _stop: fmi2Real,
) -> fmi2Status {
    unsafe { with(c, |me| me.setup(start).map(|_| OK)) }
}

/// Enter initialisation.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, |me| me.enter_initialization().map(|_| OK)) }
}

/// Exit initialisation.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, |me| me.exit_initialization().map(|_| OK)) }
}

/// Terminate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, |me| me.terminate().map(|_| OK)) }
}

/// Reset.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, |me| me.reset().map(|_| OK)) }
}

unsafe fn get_values<T>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut T,
    ty: Ty,
    conv: impl Fn(Value) -> Option<T>,
) -> fmi2Status {
    unsafe {
        with(c, |me| {
            let vals = me.get(slice(vr, n), ty)?;
            for (o, v) in slice_mut(out, n).iter_mut().zip(vals) {
                *o = conv(v).ok_or_else(|| CallError::Argument("type mismatch".into()))?;
            }
            Ok(OK)
        })
    }
}

unsafe fn set_values<T: Copy>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    vals: *const T,
    conv: impl Fn(T) -> Value,
) -> fmi2Status {
    unsafe { with(c, |me| me.set(slice(vr, n), slice(vals, n).iter().map(|&v| conv(v)).collect()).map(|_| OK)) }
}

/// Get reals.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Real) -> fmi2Status {
    unsafe { get_values(c, vr, n, v, Ty::Real, |x| if let Value::Real(x) = x { Some(x) } else { None }) }
}

/// Get integers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Integer) -> fmi2Status {
    unsafe { get_values(c, vr, n, v, Ty::Integer, |x| if let Value::Integer(x) = x { Some(x) } else { None }) }
}

/// Get booleans.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Boolean) -> fmi2Status {
    unsafe { get_values(c, vr, n, v, Ty::Boolean, |x| if let Value::Boolean(x) = x { Some(c_int::from(x)) } else { None }) }
}

/// Get strings: pointers valid until the next call on this instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2String) -> fmi2Status {
    unsafe {
        with(c, |me| {
            let vals = me.get(slice(vr, n), Ty::String)?;
            me.string_buffer = vals
                .into_iter()
                .map(|x| if let Value::String(s) = x { CString::new(s).unwrap_or_default() } else { CString::default() })
                .collect();
            for (o, s) in slice_mut(v, n).iter_mut().zip(&me.string_buffer) {
                *o = s.as_ptr();
            }
            Ok(OK)
        })
    }
}

/// Set reals.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Real) -> fmi2Status {
    unsafe { set_values(c, vr, n, v, Value::Real) }
}

/// Set integers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Integer) -> fmi2Status {
    unsafe { set_values(c, vr, n, v, Value::Integer) }
}

/// Set booleans.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Boolean) -> fmi2Status {
    unsafe { set_values(c, vr, n, v, |b| Value::Boolean(b != 0)) }
}

/// Set strings.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2String) -> fmi2Status {
    unsafe { set_values(c, vr, n, v, |s| Value::String(str_of(s).to_string())) }
}

/// Save the state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with(c, |me| {
            if state.is_null() {
                return Err(CallError::Argument("null FMU state pointer".into()));
            }
            let snap = me.snapshot();
            let old = *state;
            if old.is_null() {
                *state = Box::into_raw(Box::new(snap)) as fmi2FMUstate;
            } else {
                *(old as *mut Snapshot) = snap;
            }
            Ok(OK)
        })
    }
}

/// Restore a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        with(c, |me| {
            if state.is_null() {
                return Err(CallError::Argument("null FMU state".into()));
            }
            me.restore(&*(state as *const Snapshot)).map(|_| OK)
        })
    }
}

/// Free a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with(c, |_| {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw(*state as *mut Snapshot));
                *state = std::ptr::null_mut();
            }
            Ok(OK)
        })
    }
}

/// Size of a serialised state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    unsafe {
        with(c, |_| {
            if state.is_null() || size.is_null() {
                return Err(CallError::Argument("null FMU state or size".into()));
            }
            *size = (*(state as *const Snapshot)).to_bytes().len();
            Ok(OK)
        })
    }
}

/// Serialise a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(c: fmi2Component, state: fmi2FMUstate, bytes: *mut fmi2Byte, size: usize) -> fmi2Status {
    unsafe {
        with(c, |_| {
            if state.is_null() || bytes.is_null() {
                return Err(CallError::Argument("null FMU state or buffer".into()));
            }
            let b = (*(state as *const Snapshot)).to_bytes();
            if b.len() > size {
                return Err(CallError::Argument(format!("buffer of {size} bytes for a state of {}", b.len())));
            }
            std::ptr::copy_nonoverlapping(b.as_ptr(), bytes as *mut u8, b.len());
            Ok(OK)
        })
    }
}

/// Deserialise a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with(c, |_| {
            if state.is_null() {
                return Err(CallError::Argument("null FMU state pointer".into()));
            }
            let snap = Snapshot::from_bytes(slice(bytes as *const u8, size))?;
            *state = Box::into_raw(Box::new(snap)) as fmi2FMUstate;
            Ok(OK)
        })
    }
}

/// Refused: `providesDirectionalDerivative` is false.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _u: *const fmi2ValueReference,
    _nu: usize,
    _z: *const fmi2ValueReference,
    _nz: usize,
    _dz: *const fmi2Real,
    _du: *mut fmi2Real,
) -> fmi2Status {
    unsafe { refuse(c, "fmi2GetDirectionalDerivative: providesDirectionalDerivative is false") }
}

unsafe fn refuse(c: fmi2Component, why: &'static str) -> fmi2Status {
    unsafe { with(c, |_| Err(CallError::Sequence(why.into()))) }
}

/// Refused: `canInterpolateInputs` is false.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _v: *const fmi2Real,
) -> fmi2Status {
    unsafe { refuse(c, "fmi2SetRealInputDerivatives: canInterpolateInputs is false") }
}

/// Refused: `maxOutputDerivativeOrder` is 0.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _v: *mut fmi2Real,
) -> fmi2Status {
    unsafe { refuse(c, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0") }
}

/// One communication step (synchronous).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(c: fmi2Component, t: fmi2Real, h: fmi2Real, _no_set_prior: fmi2Boolean) -> fmi2Status {
    unsafe { with(c, |me| me.do_step(t, h).map(|refused| if refused { WARNING } else { OK })) }
}

/// Refused: steps are synchronous (`canRunAsynchronuously` false).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe { refuse(c, "fmi2CancelStep: steps are synchronous") }
}

/// Refused: steps are synchronous, there is no pending status.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, _k: fmi2StatusKind, _v: *mut fmi2Status) -> fmi2Status {
    unsafe { refuse(c, "fmi2GetStatus: steps are synchronous") }
}

/// `fmi2LastSuccessfulTime` gives the FMU time; other kinds are refused.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, k: fmi2StatusKind, v: *mut fmi2Real) -> fmi2Status {
    unsafe {
        with(c, |me| {
            if k != 2 || v.is_null() {
                return Err(CallError::Argument(format!("fmi2GetRealStatus: status kind {k} (only fmi2LastSuccessfulTime = 2)")));
            }
            *v = me.time();
            Ok(OK)
        })
    }
}

/// Refused: no integer status.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: fmi2Component, _k: fmi2StatusKind, _v: *mut fmi2Integer) -> fmi2Status {
    unsafe { refuse(c, "fmi2GetIntegerStatus: no integer status") }
}

/// `fmi2Terminated`: whether the timeline is done; other kinds refused.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, k: fmi2StatusKind, v: *mut fmi2Boolean) -> fmi2Status {
    unsafe {
        with(c, |me| {
            if k != 3 || v.is_null() {
                return Err(CallError::Argument(format!("fmi2GetBooleanStatus: status kind {k} (only fmi2Terminated = 3)")));
            }
            *v = c_int::from(me.time() >= me.plan_end());
            Ok(OK)
        })
    }
}

/// Refused: no string status.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(c: fmi2Component, _k: fmi2StatusKind, _v: *mut fmi2String) -> fmi2Status {
    unsafe { refuse(c, "fmi2GetStringStatus: no string status") }
}

// Model exchange is not provided; its functions exist and refuse.

/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, _info: *mut c_void) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _n: fmi2Boolean,
    _e: *mut fmi2Boolean,
    _t: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, _t: fmi2Real) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetContinuousStates(c: fmi2Component, _x: *const fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDerivatives(c: fmi2Component, _d: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetEventIndicators(c: fmi2Component, _e: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetContinuousStates(c: fmi2Component, _x: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(c: fmi2Component, _x: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, "model exchange is not provided") }
}
