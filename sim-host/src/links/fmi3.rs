//! The FMI 3.0 co-simulation calls the FMU link makes, on the raw C API of
//! an FMU imported by `fmi` (its `fmi::fmi3::binding`): the FMU's state
//! included, which `fmi` 0.8 compiles out of its instance type.
//!
//! An [`Instance`] owns one `fmi3Instance` and frees it when dropped. The
//! FMU's log messages of warning level and above are kept: a failed call
//! carries them ([`CallError::said`]), and [`Instance::take_messages`]
//! gives those of a step that refused an input (a warning, not a failure). A saved state is
//! serialised at once (`fmi3SerializeFMUState`), so that it is plain bytes
//! that outlive nothing of the FMU's.

use fmi::fmi3::binding::{self, fmi3Instance, fmi3Status, fmi3String, Fmi3Binding};
use fmi::fmi3::import::Fmi3Import;
use fmi::traits::FmiImport;
use std::cell::RefCell;
use std::ffi::{CStr, CString};

/// A call that did not return OK or Warning: which call, its status, and
/// what the FMU logged about it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{call}: status {status}: {said}")]
pub struct CallError {
    /// The FMI function.
    pub call: &'static str,
    /// Its status (2 discard, 3 error, 4 fatal).
    pub status: u32,
    /// The FMU's messages since the last take, joined.
    pub said: String,
}

/// The FMU's messages of warning level and above since the last take.
type Messages = RefCell<Vec<String>>;

/// The log callback: `environment` is the instance's [`Messages`].
unsafe extern "C" fn keep_message(environment: *mut core::ffi::c_void, status: fmi3Status, _category: fmi3String, message: fmi3String) {
    if status == binding::fmi3Status_fmi3OK || environment.is_null() || message.is_null() {
        return;
    }
    // SAFETY: the environment is the boxed `Messages` of the instance that
    // is logging, which frees the FMU instance before the box; the FMU
    // calls back on the calling thread, within a call of that instance.
    let messages = unsafe { &*(environment as *const Messages) };
    let text = unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned();
    if let Ok(mut m) = messages.try_borrow_mut() {
        m.push(text);
    }
}

/// One co-simulation instance.
pub struct Instance {
    binding: Fmi3Binding,
    ptr: fmi3Instance,
    messages: Box<Messages>,
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `ptr` came from this binding's instantiate and is freed
        // once, here, before `messages` (which the FMU may log into).
        unsafe { self.binding.fmi3FreeInstance(self.ptr) }
    }
}

impl Instance {
    /// Instantiate the FMU's co-simulation interface: no event mode, no
    /// early return, logging on.
    pub fn new(import: &Fmi3Import, name: &str) -> Result<Instance, String> {
        let md = import.model_description();
        let cs = md.co_simulation.as_ref().ok_or("the FMU has no co-simulation interface")?;
        let binding = import.binding(&cs.model_identifier).map_err(|e| format!("loading {}: {e}", cs.model_identifier))?;
        let text = |s: &str| CString::new(s).map_err(|e| e.to_string());
        let (name, token, resources) = (text(name)?, text(&md.instantiation_token)?, text(&import.canonical_resource_path_string())?);
        let messages: Box<Messages> = Box::default();
        let environment = &*messages as *const Messages as *mut core::ffi::c_void;
        // SAFETY: the strings live across the call; the environment and
        // callback are as `keep_message` requires.
        let ptr = unsafe {
            binding.fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                false,
                true,
                false,
                false,
                core::ptr::null(),
                0,
                environment,
                Some(keep_message),
                None,
            )
        };
        if ptr.is_null() {
            let why = messages.borrow().join("; ");
            return Err(format!("fmi3InstantiateCoSimulation failed: {why}"));
        }
        Ok(Instance { binding, ptr, messages })
    }

    /// The FMU's messages of warning level and above since the last call.
    pub fn take_messages(&self) -> Vec<String> {
        std::mem::take(&mut *self.messages.borrow_mut())
    }

    /// OK and Warning pass; any other status is an error with the FMU's
    /// messages.
    fn check(&self, call: &'static str, status: fmi3Status) -> Result<(), CallError> {
        if status == binding::fmi3Status_fmi3OK || status == binding::fmi3Status_fmi3Warning {
            Ok(())
        } else {
            Err(CallError { call, status, said: self.take_messages().join("; ") })
        }
    }

    /// `fmi3SetFloat64`.
    pub fn set_f64(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
        // SAFETY: both slices are valid for their lengths during the call.
        self.check("fmi3SetFloat64", unsafe {
            self.binding.fmi3SetFloat64(self.ptr, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len())
        })
    }

    /// `fmi3SetInt32`.
    pub fn set_i32(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), CallError> {
        // SAFETY: as for `set_f64`.
        self.check("fmi3SetInt32", unsafe { self.binding.fmi3SetInt32(self.ptr, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len()) })
    }

    /// `fmi3SetBoolean`.
    pub fn set_bool(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), CallError> {
        // SAFETY: as for `set_f64` (`fmi3Boolean` is `bool`).
        self.check("fmi3SetBoolean", unsafe {
            self.binding.fmi3SetBoolean(self.ptr, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len())
        })
    }

    /// `fmi3SetString`, one variable.
    pub fn set_string(&mut self, vr: u32, value: &CStr) -> Result<(), CallError> {
        let p = [value.as_ptr()];
        // SAFETY: the string lives across the call.
        self.check("fmi3SetString", unsafe { self.binding.fmi3SetString(self.ptr, &vr, 1, p.as_ptr(), 1) })
    }

    /// `fmi3SetBinary`, one variable.
    pub fn set_binary(&mut self, vr: u32, value: &[u8]) -> Result<(), CallError> {
        let (size, p) = ([value.len()], [value.as_ptr()]);
        // SAFETY: the bytes live across the call.
        self.check("fmi3SetBinary", unsafe { self.binding.fmi3SetBinary(self.ptr, &vr, 1, size.as_ptr(), p.as_ptr(), 1) })
    }

    /// `fmi3GetFloat64`.
    pub fn get_f64(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), CallError> {
        let n = vrs.len().min(values.len());
        // SAFETY: both slices hold at least `n` entries.
        self.check("fmi3GetFloat64", unsafe { self.binding.fmi3GetFloat64(self.ptr, vrs.as_ptr(), n, values.as_mut_ptr(), n) })
    }

    /// `fmi3GetInt32`.
    pub fn get_i32(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), CallError> {
        let n = vrs.len().min(values.len());
        // SAFETY: as for `get_f64`.
        self.check("fmi3GetInt32", unsafe { self.binding.fmi3GetInt32(self.ptr, vrs.as_ptr(), n, values.as_mut_ptr(), n) })
    }

    /// `fmi3GetBoolean`.
    pub fn get_bool(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), CallError> {
        let n = vrs.len().min(values.len());
        // SAFETY: as for `get_f64`.
        self.check("fmi3GetBoolean", unsafe { self.binding.fmi3GetBoolean(self.ptr, vrs.as_ptr(), n, values.as_mut_ptr(), n) })
    }

    /// `fmi3EnterInitializationMode` at `start` (no tolerance, no stop
    /// time), then `fmi3ExitInitializationMode`.
    pub fn initialise(&mut self, start: f64) -> Result<(), CallError> {
        // SAFETY: plain values.
        self.check("fmi3EnterInitializationMode", unsafe {
            self.binding.fmi3EnterInitializationMode(self.ptr, false, 0.0, start, false, 0.0)
        })?;
        // SAFETY: plain call.
        self.check("fmi3ExitInitializationMode", unsafe { self.binding.fmi3ExitInitializationMode(self.ptr) })
    }

    /// `fmi3DoStep` from `t` by `h`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), CallError> {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: the out-pointers are valid locals.
        self.check("fmi3DoStep", unsafe {
            self.binding.fmi3DoStep(self.ptr, t, h, true, &mut event, &mut terminate, &mut early, &mut last)
        })
    }

    /// `fmi3Reset`.
    pub fn reset(&mut self) -> Result<(), CallError> {
        // SAFETY: plain call.
        self.check("fmi3Reset", unsafe { self.binding.fmi3Reset(self.ptr) })
    }

    /// The FMU's whole state, serialised (`fmi3GetFMUState`,
    /// `fmi3SerializeFMUState`, then the state freed).
    pub fn save(&mut self) -> Result<Vec<u8>, CallError> {
        let mut state: binding::fmi3FMUState = core::ptr::null_mut();
        // SAFETY: `state` is a valid out-pointer; a state got is freed below.
        self.check("fmi3GetFMUState", unsafe { self.binding.fmi3GetFMUState(self.ptr, &mut state) })?;
        let mut size = 0usize;
        // SAFETY: `state` is this instance's.
        let mut done =
            self.check("fmi3SerializedFMUStateSize", unsafe { self.binding.fmi3SerializedFMUStateSize(self.ptr, state, &mut size) });
        let mut bytes = vec![0u8; size];
        if done.is_ok() {
            // SAFETY: `bytes` holds `size` bytes.
            done = self
                .check("fmi3SerializeFMUState", unsafe { self.binding.fmi3SerializeFMUState(self.ptr, state, bytes.as_mut_ptr(), size) });
        }
        // SAFETY: freed once.
        let freed = self.check("fmi3FreeFMUState", unsafe { self.binding.fmi3FreeFMUState(self.ptr, &mut state) });
        done.and(freed).map(|()| bytes)
    }

    /// Back to a state from [`Instance::save`] (`fmi3DeserializeFMUState`,
    /// `fmi3SetFMUState`, then the state freed). The FMU refuses bytes
    /// that are not its own state, and is unchanged then.
    pub fn load(&mut self, bytes: &[u8]) -> Result<(), CallError> {
        let mut state: binding::fmi3FMUState = core::ptr::null_mut();
        // SAFETY: `bytes` is valid for its length; a state made is freed below.
        self.check("fmi3DeserializeFMUState", unsafe {
            self.binding.fmi3DeserializeFMUState(self.ptr, bytes.as_ptr(), bytes.len(), &mut state)
        })?;
        // SAFETY: `state` is this instance's.
        let set = self.check("fmi3SetFMUState", unsafe { self.binding.fmi3SetFMUState(self.ptr, state) });
        // SAFETY: freed once.
        let freed = self.check("fmi3FreeFMUState", unsafe { self.binding.fmi3FreeFMUState(self.ptr, &mut state) });
        set.and(freed)
    }
}
