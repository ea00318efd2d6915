//! What the FMI 2.0 and 3.0 C ABIs share: the instance handle, panic
//! fencing, status codes (numerically the same in both versions), slices
//! from C pointers, and the FMU-state functions.

use crate::instance::{CallError, Instance, Level, Snapshot, Value};
use crate::variables::Ty;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// `fmi2OK` / `fmi3OK`.
pub const OK: c_int = 0;
/// `fmi2Warning` / `fmi3Warning`.
pub const WARNING: c_int = 1;
/// `fmi2Error` / `fmi3Error`.
pub const ERROR: c_int = 3;
/// `fmi2Fatal` / `fmi3Fatal`.
pub const FATAL: c_int = 4;

/// The status code of a log level.
pub fn status_of(level: Level) -> c_int {
    match level {
        Level::Ok => OK,
        Level::Warning => WARNING,
        Level::Error => ERROR,
    }
}

/// Run `f`, answering `fallback` if it panics: no unwinding crosses C.
pub fn guard<T>(fallback: T, f: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(fallback)
}

/// A new handle for `inner`.
pub fn into_handle(inner: Instance) -> *mut c_void {
    Box::into_raw(Box::new(inner)) as *mut c_void
}

/// Free a handle.
///
/// # Safety
/// `h` is null or came from [`into_handle`] and is not used again.
pub unsafe fn free_handle(h: *mut c_void) {
    guard((), || {
        if !h.is_null() {
            drop(unsafe { Box::from_raw(h as *mut Instance) });
        }
    })
}

/// Run `f` on the instance behind `h`, logging a refused call as an error.
///
/// # Safety
/// `h` is null or a live handle from [`into_handle`].
pub unsafe fn with(h: *mut c_void, f: impl FnOnce(&mut Instance) -> Result<c_int, CallError>) -> c_int {
    guard(FATAL, || {
        if h.is_null() {
            return ERROR;
        }
        let me = unsafe { &mut *(h as *mut Instance) };
        match f(me) {
            Ok(s) => s,
            Err(e) => {
                me.log(Level::Error, "logStatusError", &e.to_string());
                ERROR
            }
        }
    })
}

/// Refuse a function of a capability this FMU does not declare.
///
/// # Safety
/// As [`with`].
pub unsafe fn refuse(h: *mut c_void, why: &'static str) -> c_int {
    unsafe { with(h, |_| Err(CallError::Sequence(why.into()))) }
}

/// `n` elements at `p` (empty for zero); a null `p` with `n > 0` is an
/// argument error, not an empty array.
///
/// # Safety
/// `p` points to `n` valid elements when non-null.
pub unsafe fn slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], CallError> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(null_array(n))
    } else {
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// As [`slice()`], writable.
///
/// # Safety
/// As [`slice()`], and the elements are not aliased.
pub unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Result<&'a mut [T], CallError> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(null_array(n))
    } else {
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null_array(n: usize) -> CallError {
    CallError::Argument(format!("a null array where {n} elements were promised"))
}

/// A C string as `&str` (`""` for null or invalid UTF-8).
///
/// # Safety
/// `s` is null or NUL-terminated.
pub unsafe fn str_of<'a>(s: *const c_char) -> &'a str {
    if s.is_null() {
        ""
    } else {
        unsafe { CStr::from_ptr(s) }.to_str().unwrap_or("")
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

/// A log message as C strings: the category, and the message with `%`
/// escaped (FMI 2.0 loggers read it as a format string).
pub fn c_message(category: &str, message: &str, escape_percent: bool) -> (CString, CString) {
    let m = message.replace('\0', " ");
    let m = if escape_percent { m.replace('%', "%%") } else { m };
    (CString::new(category).unwrap_or_default(), CString::new(m).unwrap_or_default())
}

/// Read `n` variables of type `ty` into `out` through `conv`.
///
/// # Safety
/// `vr` and `out` point to `n` elements.
pub unsafe fn get_values<T>(h: *mut c_void, vr: *const u32, n: usize, out: *mut T, ty: Ty, conv: impl Fn(Value) -> Option<T>) -> c_int {
    unsafe {
        with(h, |me| {
            let vals = me.get(slice(vr, n)?, ty)?;
            for (o, v) in slice_mut(out, n)?.iter_mut().zip(vals) {
                *o = conv(v).ok_or_else(|| CallError::Argument("type mismatch".into()))?;
            }
            Ok(OK)
        })
    }
}

/// Write `n` variables from `vals` through `conv`.
///
/// # Safety
/// `vr` and `vals` point to `n` elements.
pub unsafe fn set_values<T: Copy>(h: *mut c_void, vr: *const u32, n: usize, vals: *const T, conv: impl Fn(T) -> Value) -> c_int {
    unsafe { with(h, |me| me.set(slice(vr, n)?, slice(vals, n)?.iter().map(|&v| conv(v)).collect()).map(|_| OK)) }
}

/// Read strings: the pointers stay valid until the next call.
///
/// # Safety
/// `vr` and `out` point to `n` elements.
pub unsafe fn get_strings(h: *mut c_void, vr: *const u32, n: usize, out: *mut *const c_char) -> c_int {
    unsafe {
        with(h, |me| {
            let vals = me.get(slice(vr, n)?, Ty::String)?;
            me.string_buffer = vals
                .into_iter()
                .map(|x| if let Value::String(s) = x { CString::new(s).unwrap_or_default() } else { CString::default() })
                .collect();
            for (o, s) in slice_mut(out, n)?.iter_mut().zip(&me.string_buffer) {
                *o = s.as_ptr();
            }
            Ok(OK)
        })
    }
}

/// Save the state into `*state` (a new one if null, else overwritten).
///
/// # Safety
/// `state` is null or points to null or to a state of this FMU.
pub unsafe fn get_state(h: *mut c_void, state: *mut *mut c_void) -> c_int {
    unsafe {
        with(h, |me| {
            if state.is_null() {
                return Err(CallError::Argument("null FMU state pointer".into()));
            }
            let snap = me.snapshot();
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snap)) as *mut c_void;
            } else {
                *(*state as *mut Snapshot) = snap;
            }
            Ok(OK)
        })
    }
}

/// Restore `state`.
///
/// # Safety
/// `state` is null or a state of this FMU.
pub unsafe fn set_state(h: *mut c_void, state: *mut c_void) -> c_int {
    unsafe {
        with(h, |me| {
            if state.is_null() {
                return Err(CallError::Argument("null FMU state".into()));
            }
            me.restore(&*(state as *const Snapshot)).map(|_| OK)
        })
    }
}

/// Free `*state` and null it.
///
/// # Safety
/// As [`get_state`].
pub unsafe fn free_state(h: *mut c_void, state: *mut *mut c_void) -> c_int {
    unsafe {
        with(h, |_| {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw(*state as *mut Snapshot));
                *state = std::ptr::null_mut();
            }
            Ok(OK)
        })
    }
}

/// The serialised size of `state`.
///
/// # Safety
/// `state` is a state of this FMU, `size` writable.
pub unsafe fn state_size(h: *mut c_void, state: *mut c_void, size: *mut usize) -> c_int {
    unsafe {
        with(h, |_| {
            if state.is_null() || size.is_null() {
                return Err(CallError::Argument("null FMU state or size".into()));
            }
            *size = (*(state as *const Snapshot)).to_bytes().len();
            Ok(OK)
        })
    }
}

/// Serialise `state` into `size` bytes at `bytes`.
///
/// # Safety
/// `bytes` holds `size` writable bytes.
pub unsafe fn serialize_state(h: *mut c_void, state: *mut c_void, bytes: *mut u8, size: usize) -> c_int {
    unsafe {
        with(h, |_| {
            if state.is_null() || bytes.is_null() {
                return Err(CallError::Argument("null FMU state or buffer".into()));
            }
            let b = (*(state as *const Snapshot)).to_bytes();
            if b.len() > size {
                return Err(CallError::Argument(format!("buffer of {size} bytes for a state of {}", b.len())));
            }
            std::ptr::copy_nonoverlapping(b.as_ptr(), bytes, b.len());
            Ok(OK)
        })
    }
}

/// A new state from `size` serialised bytes.
///
/// # Safety
/// `bytes` holds `size` bytes, `state` writable.
pub unsafe fn deserialize_state(h: *mut c_void, bytes: *const u8, size: usize, state: *mut *mut c_void) -> c_int {
    unsafe {
        with(h, |_| {
            if state.is_null() {
                return Err(CallError::Argument("null FMU state pointer".into()));
            }
            let snap = Snapshot::from_bytes(slice(bytes, size)?)?;
            *state = Box::into_raw(Box::new(snap)) as *mut c_void;
            Ok(OK)
        })
    }
}

/// Instantiate with the version's logger: checks the GUID /
/// instantiation token and loads the plan from `resources`.
pub fn instantiate(name: &str, token: &str, resources: &std::path::Path, logging_on: bool, log: crate::instance::Logger) -> *mut c_void {
    let want = crate::variables::guid();
    if token != want {
        log(Level::Error, "logStatusError", &format!("instantiation token {token} is not this FMU's {want}"));
        return std::ptr::null_mut();
    }
    match Instance::new(name, resources, log.clone()) {
        Ok(mut inner) => {
            inner.debug_logging = logging_on;
            into_handle(inner)
        }
        Err(e) => {
            log(Level::Error, "logStatusError", &format!("instantiation failed: {e}"));
            std::ptr::null_mut()
        }
    }
}

/// `SetDebugLogging`: every category must be declared.
///
/// # Safety
/// `h` as [`with`]; `cats` are NUL-terminated strings.
///
/// # Safety
/// `cats` points to `n` C strings when non-null.
pub unsafe fn set_debug_logging(h: *mut c_void, on: bool, cats: *const *const c_char, n: usize) -> c_int {
    unsafe {
        with(h, |me| {
            for &cat in slice(cats, n)? {
                let name = str_of(cat);
                if !crate::LOG_CATEGORIES.iter().any(|(c, _)| *c == name) {
                    return Err(CallError::Argument(format!("unknown log category {name:?}")));
                }
            }
            me.debug_logging = on;
            Ok(OK)
        })
    }
}
