//! The FMI 2.0 co-simulation C ABI over [`crate::instance::Instance`]: every function of
//! the standard's `fmi2Functions.h` (model-exchange ones answer
//! `fmi2Error`: this FMU is co-simulation only), with `#[repr(C)]` types
//! written after `fmi2FunctionTypes.h` / `fmi2TypesPlatform.h`. No panic
//! crosses the boundary (see [`crate::abi`]); refused calls log why
//! through the master's logger and change nothing.
//!
//! # Safety
//! Every exported function trusts its arguments as the FMI 2.0 standard
//! specifies them (live instance handles, arrays of the given lengths,
//! NUL-terminated strings); null pointers are refused.

#![allow(non_snake_case, non_camel_case_types, clippy::missing_safety_doc)]

use crate::abi::{self, c_message, get_strings, get_values, path_of_uri, refuse, set_values, str_of, with, OK, WARNING};
use crate::instance::{CallError, Level, Value};
use crate::variables::Ty;
use std::ffi::{c_char, c_int, c_uint, c_void, CString};

/// `fmi2Status`.
pub type fmi2Status = c_int;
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

/// `fmi2CallbackLogger`: variadic; called with the message (`%`
/// escaped) as the format and no arguments.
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

/// Log categories: each must be declared; `on` turns debug logging on.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(c: fmi2Component, on: fmi2Boolean, n: usize, cats: *const fmi2String) -> fmi2Status {
    unsafe { crate::abi::set_debug_logging(c, on != 0, cats, n) }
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
    abi::guard(std::ptr::null_mut(), || {
        let name = unsafe { str_of(name) }.to_string();
        let cb = if functions.is_null() { None } else { Some(unsafe { *functions }) };
        let cname = CString::new(name.clone()).unwrap_or_default();
        let log = move |level: Level, cat: &str, msg: &str| {
            let Some(cb) = cb else { return };
            let Some(logger) = cb.logger else { return };
            let (cat, msg) = c_message(cat, msg, true);
            unsafe { logger(cb.componentEnvironment, cname.as_ptr(), abi::status_of(level), cat.as_ptr(), msg.as_ptr()) };
        };
        if kind != 1 {
            log(Level::Error, "logStatusError", "this FMU supports co-simulation only");
            return std::ptr::null_mut();
        }
        let Some(dir) = path_of_uri(unsafe { str_of(resources) }) else {
            log(Level::Error, "logStatusError", &format!("resource location {:?} is not a file URI", unsafe { str_of(resources) }));
            return std::ptr::null_mut();
        };
        crate::abi::instantiate(&name, unsafe { str_of(guid) }, &dir, logging_on != 0, std::rc::Rc::new(log))
    })
}

/// Free.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    unsafe { abi::free_handle(c) }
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
    unsafe { get_strings(c, vr, n, v) }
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
    unsafe { abi::get_state(c, state) }
}

/// Restore a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe { abi::set_state(c, state) }
}

/// Free a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe { abi::free_state(c, state) }
}

/// Size of a serialised state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    unsafe { abi::state_size(c, state, size) }
}

/// Serialise a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(c: fmi2Component, state: fmi2FMUstate, bytes: *mut fmi2Byte, size: usize) -> fmi2Status {
    unsafe { abi::serialize_state(c, state, bytes as *mut u8, size) }
}

/// Deserialise a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe { abi::deserialize_state(c, bytes as *const u8, size, state) }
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

/// One communication step (synchronous); a refused input is a warning.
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

/// `fmi2Terminated`: whether the plan's end is reached; other kinds refused.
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

const NO_ME: &str = "model exchange is not provided";

/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, _info: *mut c_void) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _n: fmi2Boolean,
    _e: *mut fmi2Boolean,
    _t: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, _t: fmi2Real) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetContinuousStates(c: fmi2Component, _x: *const fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDerivatives(c: fmi2Component, _d: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetEventIndicators(c: fmi2Component, _e: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetContinuousStates(c: fmi2Component, _x: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
/// Refused (model exchange).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(c: fmi2Component, _x: *mut fmi2Real, _n: usize) -> fmi2Status {
    unsafe { refuse(c, NO_ME) }
}
