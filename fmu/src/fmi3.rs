//! The FMI 3.0 co-simulation C ABI over [`crate::instance::Instance`]:
//! every function of the standard's `fmi3Functions.h`. Variables are
//! `Float64`, `Int32`, `Boolean`, `String` and `Binary` scalars (the table
//! of [`crate::variables`]); the getters and setters of the other types
//! answer OK for no value references and refuse any other. Model
//! exchange, scheduled execution, event mode, clocks and derivatives are
//! not provided: their functions exist and refuse.
//!
//! # Safety
//! Every exported function trusts its arguments as the FMI 3.0 standard
//! specifies them (live instance handles, arrays of the given lengths,
//! NUL-terminated strings); null pointers are refused.

#![allow(non_snake_case, non_camel_case_types, clippy::missing_safety_doc)]

use crate::abi::{self, c_message, get_strings, get_values, refuse, set_values, slice, slice_mut, str_of, with, OK, WARNING};
use crate::instance::{CallError, Level, Value};
use crate::variables::Ty;
use std::ffi::{c_char, c_int, c_void};

/// `fmi3Status`.
pub type fmi3Status = c_int;
/// `fmi3Instance`.
pub type fmi3Instance = *mut c_void;
/// `fmi3InstanceEnvironment`.
pub type fmi3InstanceEnvironment = *mut c_void;
/// `fmi3FMUState`.
pub type fmi3FMUState = *mut c_void;
/// `fmi3ValueReference`.
pub type fmi3ValueReference = u32;
/// `fmi3Boolean` (C `bool`).
pub type fmi3Boolean = bool;
/// `fmi3String`.
pub type fmi3String = *const c_char;
/// `fmi3Byte`.
pub type fmi3Byte = u8;

/// `fmi3LogMessageCallback`.
pub type fmi3LogMessageCallback = Option<unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String)>;
/// `fmi3IntermediateUpdateCallback` (unused: no intermediate update).
pub type fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(fmi3InstanceEnvironment, f64, fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean, *mut fmi3Boolean, *mut f64),
>;

/// `"3.0"`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// Log categories: each must be declared; `on` turns debug logging on.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(i: fmi3Instance, on: fmi3Boolean, n: usize, cats: *const fmi3String) -> fmi3Status {
    unsafe { abi::set_debug_logging(i, on, cats, n) }
}

/// Refused: model exchange is not provided.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _name: fmi3String,
    _token: fmi3String,
    _resources: fmi3String,
    _visible: fmi3Boolean,
    _logging_on: fmi3Boolean,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
) -> fmi3Instance {
    unsafe { no_instance(env, log, "model exchange is not provided") }
}

/// Instantiate for co-simulation: checks the token and the plan.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    name: fmi3String,
    token: fmi3String,
    resources: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    early_return_allowed: fmi3Boolean,
    _required_intermediate: *const fmi3ValueReference,
    _n_required_intermediate: usize,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    abi::guard(std::ptr::null_mut(), || {
        let env_addr = env as usize;
        let log = move |level: Level, cat: &str, msg: &str| {
            let Some(f) = log_message else { return };
            let (cat, msg) = c_message(cat, msg, false);
            unsafe { f(env_addr as *mut c_void, abi::status_of(level), cat.as_ptr(), msg.as_ptr()) };
        };
        if event_mode_used || early_return_allowed {
            log(Level::Error, "logStatusError", "event mode and early return are not provided (hasEventMode is false)");
            return std::ptr::null_mut();
        }
        let res = unsafe { str_of(resources) };
        if res.is_empty() {
            log(Level::Error, "logStatusError", "no resource path: the plan is read from resources/");
            return std::ptr::null_mut();
        }
        abi::instantiate(unsafe { str_of(name) }, unsafe { str_of(token) }, std::path::Path::new(res), logging_on, std::rc::Rc::new(log))
    })
}

unsafe fn no_instance(env: fmi3InstanceEnvironment, log: fmi3LogMessageCallback, why: &str) -> fmi3Instance {
    abi::guard(std::ptr::null_mut(), || {
        if let Some(f) = log {
            let (cat, msg) = c_message("logStatusError", why, false);
            unsafe { f(env, abi::status_of(Level::Error), cat.as_ptr(), msg.as_ptr()) };
        }
        std::ptr::null_mut()
    })
}

/// Refused: scheduled execution is not provided.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _name: fmi3String,
    _token: fmi3String,
    _resources: fmi3String,
    _visible: fmi3Boolean,
    _logging_on: fmi3Boolean,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
    _clock_update: *const c_void,
    _lock: *const c_void,
    _unlock: *const c_void,
) -> fmi3Instance {
    unsafe { no_instance(env, log, "scheduled execution is not provided") }
}

/// Free.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(i: fmi3Instance) {
    unsafe { abi::free_handle(i) }
}

/// Enter initialisation at `start` (TDB s past J2000, inside the plan).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    i: fmi3Instance,
    _tol_defined: fmi3Boolean,
    _tol: f64,
    start: f64,
    _stop_defined: fmi3Boolean,
    _stop: f64,
) -> fmi3Status {
    unsafe { with(i, |me| me.setup(start).and_then(|_| me.enter_initialization()).map(|_| OK)) }
}

/// Exit initialisation (straight into step mode: no event mode).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(i: fmi3Instance) -> fmi3Status {
    unsafe { with(i, |me| me.exit_initialization().map(|_| OK)) }
}

/// Terminate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(i: fmi3Instance) -> fmi3Status {
    unsafe { with(i, |me| me.terminate().map(|_| OK)) }
}

/// Reset.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(i: fmi3Instance) -> fmi3Status {
    unsafe { with(i, |me| me.reset().map(|_| OK)) }
}

/// Run `f` when `nv` values go with `n` (scalar) value references.
unsafe fn counted(i: fmi3Instance, n: usize, nv: usize, f: impl FnOnce() -> fmi3Status) -> fmi3Status {
    if n == nv {
        f()
    } else {
        unsafe { with(i, |_| Err(CallError::Argument(format!("{nv} values for {n} scalar variables")))) }
    }
}

/// Get Float64.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(i: fmi3Instance, vr: *const fmi3ValueReference, n: usize, v: *mut f64, nv: usize) -> fmi3Status {
    unsafe { counted(i, n, nv, || get_values(i, vr, n, v, Ty::Real, |x| if let Value::Real(x) = x { Some(x) } else { None })) }
}

/// Get Int32.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetInt32(i: fmi3Instance, vr: *const fmi3ValueReference, n: usize, v: *mut i32, nv: usize) -> fmi3Status {
    unsafe { counted(i, n, nv, || get_values(i, vr, n, v, Ty::Integer, |x| if let Value::Integer(x) = x { Some(x) } else { None })) }
}

/// Get Boolean.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBoolean(
    i: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    v: *mut fmi3Boolean,
    nv: usize,
) -> fmi3Status {
    unsafe { counted(i, n, nv, || get_values(i, vr, n, v, Ty::Boolean, |x| if let Value::Boolean(x) = x { Some(x) } else { None })) }
}

/// Get String (pointers valid until the next call).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetString(
    i: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    v: *mut fmi3String,
    nv: usize,
) -> fmi3Status {
    unsafe { counted(i, n, nv, || get_strings(i, vr, n, v)) }
}

/// Set Float64.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFloat64(i: fmi3Instance, vr: *const fmi3ValueReference, n: usize, v: *const f64, nv: usize) -> fmi3Status {
    unsafe { counted(i, n, nv, || set_values(i, vr, n, v, Value::Real)) }
}

/// Set Int32.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetInt32(i: fmi3Instance, vr: *const fmi3ValueReference, n: usize, v: *const i32, nv: usize) -> fmi3Status {
    unsafe { counted(i, n, nv, || set_values(i, vr, n, v, Value::Integer)) }
}

/// Set Boolean.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBoolean(
    i: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    v: *const fmi3Boolean,
    nv: usize,
) -> fmi3Status {
    unsafe { counted(i, n, nv, || set_values(i, vr, n, v, Value::Boolean)) }
}

/// Set String.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetString(
    i: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    v: *const fmi3String,
    nv: usize,
) -> fmi3Status {
    unsafe { counted(i, n, nv, || set_values(i, vr, n, v, |s| Value::String(str_of(s).to_string()))) }
}

/// OK for no value references, refused (naming `why`) for any.
unsafe fn none_of(i: fmi3Instance, n: usize, why: &'static str) -> fmi3Status {
    unsafe {
        if n == 0 {
            with(i, |_| Ok(OK))
        } else {
            refuse(i, why)
        }
    }
}

/// Getters and setters of types without variables: OK for none, an
/// error naming the type for any value reference.
macro_rules! no_variables_of {
    ($($name:ident: $ty:ty, $what:literal;)*) => {$(
        #[doc = concat!("No ", $what, " variables: OK for none, refused otherwise.")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(i: fmi3Instance, _vr: *const fmi3ValueReference, n: usize, _v: $ty, _nv: usize) -> fmi3Status {
            unsafe { none_of(i, n, concat!("this FMU has no ", $what, " variables")) }
        }
    )*};
}

no_variables_of! {
    fmi3GetFloat32: *mut f32, "Float32";
    fmi3GetInt8: *mut i8, "Int8";
    fmi3GetUInt8: *mut u8, "UInt8";
    fmi3GetInt16: *mut i16, "Int16";
    fmi3GetUInt16: *mut u16, "UInt16";
    fmi3GetUInt32: *mut u32, "UInt32";
    fmi3GetInt64: *mut i64, "Int64";
    fmi3GetUInt64: *mut u64, "UInt64";
    fmi3SetFloat32: *const f32, "Float32";
    fmi3SetInt8: *const i8, "Int8";
    fmi3SetUInt8: *const u8, "UInt8";
    fmi3SetInt16: *const i16, "Int16";
    fmi3SetUInt16: *const u16, "UInt16";
    fmi3SetUInt32: *const u32, "UInt32";
    fmi3SetInt64: *const i64, "Int64";
    fmi3SetUInt64: *const u64, "UInt64";
}

/// Get Binary: sizes and pointers, valid until the next call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBinary(
    i: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    sizes: *mut usize,
    v: *mut *const u8,
    nv: usize,
) -> fmi3Status {
    unsafe {
        counted(i, n, nv, || {
            with(i, |me| {
                let vals = me.get(slice(vr, n)?, Ty::Binary)?;
                me.binary_buffer = vals.into_iter().map(|x| if let Value::Binary(b) = x { b } else { Vec::new() }).collect();
                for ((size, p), b) in slice_mut(sizes, n)?.iter_mut().zip(slice_mut(v, n)?).zip(&me.binary_buffer) {
                    *size = b.len();
                    *p = b.as_ptr();
                }
                Ok(OK)
            })
        })
    }
}

/// Set Binary.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBinary(
    i: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    sizes: *const usize,
    v: *const *const u8,
    nv: usize,
) -> fmi3Status {
    unsafe {
        counted(i, n, nv, || {
            with(i, |me| {
                let vals = slice(sizes, n)?
                    .iter()
                    .zip(slice(v, n)?)
                    .map(|(&size, &p)| slice(p, size).map(|b| Value::Binary(b.to_vec())))
                    .collect::<Result<_, _>>()?;
                me.set(slice(vr, n)?, vals).map(|_| OK)
            })
        })
    }
}

/// No clocks.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetClock(i: fmi3Instance, _vr: *const fmi3ValueReference, n: usize, _v: *mut fmi3Boolean) -> fmi3Status {
    unsafe { none_of(i, n, "this FMU has no clocks") }
}

/// No clocks.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetClock(i: fmi3Instance, _vr: *const fmi3ValueReference, n: usize, _v: *const fmi3Boolean) -> fmi3Status {
    unsafe { none_of(i, n, "this FMU has no clocks") }
}

/// Refused: dependencies are not declared (outputs depend on all inputs).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(i: fmi3Instance, _vr: fmi3ValueReference, _n: *mut usize) -> fmi3Status {
    unsafe { refuse(i, "variable dependencies are not declared") }
}

/// Refused: dependencies are not declared.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetVariableDependencies(
    i: fmi3Instance,
    _dependent: fmi3ValueReference,
    _elements_of_dependent: *mut usize,
    _independents: *mut fmi3ValueReference,
    _elements_of_independents: *mut usize,
    _kinds: *mut c_int,
    _n: usize,
) -> fmi3Status {
    unsafe { refuse(i, "variable dependencies are not declared") }
}

/// Save the state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(i: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    unsafe { abi::get_state(i, state) }
}

/// Restore a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFMUState(i: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    unsafe { abi::set_state(i, state) }
}

/// Free a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(i: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    unsafe { abi::free_state(i, state) }
}

/// Size of a serialised state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(i: fmi3Instance, state: fmi3FMUState, size: *mut usize) -> fmi3Status {
    unsafe { abi::state_size(i, state, size) }
}

/// Serialise a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializeFMUState(i: fmi3Instance, state: fmi3FMUState, bytes: *mut fmi3Byte, size: usize) -> fmi3Status {
    unsafe { abi::serialize_state(i, state, bytes, size) }
}

/// Deserialise a state.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    i: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe { abi::deserialize_state(i, bytes, size, state) }
}

/// Refused functions with the plain `(instance, …)` shapes.
macro_rules! refused {
    ($($name:ident($($arg:ident: $ty:ty),*) => $why:literal;)*) => {$(
        #[doc = concat!("Refused: ", $why, ".")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(i: fmi3Instance $(, $arg: $ty)*) -> fmi3Status {
            $(let _ = $arg;)*
            unsafe { refuse(i, concat!(stringify!($name), ": ", $why)) }
        }
    )*};
}

refused! {
    fmi3GetDirectionalDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, s: *const f64, ns: usize, d: *mut f64, nd: usize) => "providesDirectionalDerivatives is false";
    fmi3GetAdjointDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, s: *const f64, ns: usize, d: *mut f64, nd: usize) => "providesAdjointDerivatives is false";
    fmi3EnterConfigurationMode() => "there are no structural parameters";
    fmi3ExitConfigurationMode() => "there are no structural parameters";
    fmi3GetIntervalDecimal(vr: *const u32, n: usize, iv: *mut f64, q: *mut c_int) => "this FMU has no clocks";
    fmi3GetIntervalFraction(vr: *const u32, n: usize, c: *mut u64, r: *mut u64, q: *mut c_int) => "this FMU has no clocks";
    fmi3GetShiftDecimal(vr: *const u32, n: usize, s: *mut f64) => "this FMU has no clocks";
    fmi3GetShiftFraction(vr: *const u32, n: usize, c: *mut u64, r: *mut u64) => "this FMU has no clocks";
    fmi3SetIntervalDecimal(vr: *const u32, n: usize, iv: *const f64) => "this FMU has no clocks";
    fmi3SetIntervalFraction(vr: *const u32, n: usize, c: *const u64, r: *const u64) => "this FMU has no clocks";
    fmi3SetShiftDecimal(vr: *const u32, n: usize, s: *const f64) => "this FMU has no clocks";
    fmi3SetShiftFraction(vr: *const u32, n: usize, c: *const u64, r: *const u64) => "this FMU has no clocks";
    fmi3EvaluateDiscreteStates() => "hasEventMode is false";
    fmi3EnterEventMode() => "hasEventMode is false";
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool, e: *mut bool, t: *mut f64) => "hasEventMode is false";
    fmi3EnterStepMode() => "hasEventMode is false: initialisation leads to step mode";
    fmi3EnterContinuousTimeMode() => "model exchange is not provided";
    fmi3CompletedIntegratorStep(n: bool, e: *mut bool, t: *mut bool) => "model exchange is not provided";
    fmi3SetTime(t: f64) => "model exchange is not provided";
    fmi3SetContinuousStates(x: *const f64, n: usize) => "model exchange is not provided";
    fmi3GetContinuousStateDerivatives(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetEventIndicators(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetContinuousStates(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetNumberOfEventIndicators(n: *mut usize) => "model exchange is not provided";
    fmi3GetNumberOfContinuousStates(n: *mut usize) => "model exchange is not provided";
    fmi3GetOutputDerivatives(vr: *const u32, n: usize, o: *const i32, v: *mut f64, nv: usize) => "maxOutputDerivativeOrder is 0";
    fmi3ActivateModelPartition(clock: u32, t: f64) => "scheduled execution is not provided";
}

/// One communication step (synchronous, no event handling, no early
/// return); a refused input is a warning.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DoStep(
    i: fmi3Instance,
    t: f64,
    h: f64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut f64,
) -> fmi3Status {
    unsafe {
        with(i, |me| {
            let refused = me.do_step(t, h)?;
            for (p, v) in [(event_handling_needed, false), (terminate, me.time() >= me.plan_end()), (early_return, false)] {
                if !p.is_null() {
                    *p = v;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = me.time();
            }
            Ok(if refused { WARNING } else { OK })
        })
    }
}
