//! The flight software's uplink handler: a ground update frame recognised
//! by its magic, decoded into standby storage the caller owns (an update
//! can be 86 kB: it is never on the stack), checked, and handed to the
//! executive. Every link (FMU, flight process) calls this one function, so
//! they accept and refuse exactly what the executive does.
//!
//! A frame whose envelope fails writes nothing; one whose payload fails
//! leaves the standby slot partly written, never the executive.

use crate::exec::{Executive, Guidance};
use crate::frame::{FrameError, MessageError};
use crate::guidance_update::{GuidanceError, UPDATE_MAGIC};
use crate::reference::{ReferenceError, ReferenceUpdate, REFERENCE_MAGIC};
use core::fmt;

/// Where frames are decoded before the executive takes them.
#[derive(Debug, Clone, PartialEq)]
pub struct Standby<const T: usize, const R: usize, const K: usize> {
    /// A reference update's slot.
    pub reference: ReferenceUpdate<K>,
    /// A guidance update's slot.
    pub guidance: Guidance<T, R>,
}

impl<const T: usize, const R: usize, const K: usize> Standby<T, R, K> {
    /// Empty slots.
    pub fn new() -> Self {
        Standby { reference: ReferenceUpdate::empty(), guidance: Guidance::empty() }
    }
}

impl<const T: usize, const R: usize, const K: usize> Default for Standby<T, R, K> {
    fn default() -> Self {
        Self::new()
    }
}

/// What an uplinked frame was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Uplinked {
    /// A reference update (`"GCRU"`).
    Reference,
    /// A guidance update (`"GCGU"`).
    Guidance,
}

/// Why a frame was not applied; the executive is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UplinkError {
    /// The frame does not decode as what its magic says.
    Decode(Uplinked, MessageError),
    /// The executive refused the reference update.
    Reference(ReferenceError),
    /// The executive refused the guidance update.
    Guidance(GuidanceError),
    /// Neither magic.
    UnknownMagic,
    /// Shorter than a magic.
    Truncated,
}

impl fmt::Display for UplinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UplinkError::Decode(Uplinked::Reference, e) => write!(f, "reference update: {e}"),
            UplinkError::Decode(Uplinked::Guidance, e) => write!(f, "guidance update: {e}"),
            UplinkError::Reference(e) => write!(f, "{e}"),
            UplinkError::Guidance(e) => write!(f, "{e}"),
            UplinkError::UnknownMagic => {
                write!(f, "{}: neither a reference (GCRU) nor a guidance (GCGU) update", MessageError::Frame(FrameError::BadMagic))
            }
            UplinkError::Truncated => write!(f, "{}: shorter than its magic", MessageError::Frame(FrameError::Truncated)),
        }
    }
}

impl core::error::Error for UplinkError {}

impl<const T: usize, const R: usize, const K: usize> Executive<T, R, K> {
    /// Apply one uplinked update frame through `standby`.
    pub fn uplink(&mut self, frame: &[u8], standby: &mut Standby<T, R, K>) -> Result<Uplinked, UplinkError> {
        match frame.get(..4) {
            Some(m) if m == REFERENCE_MAGIC => {
                standby.reference.decode_into(frame).map_err(|e| UplinkError::Decode(Uplinked::Reference, e))?;
                self.update_reference(&standby.reference).map_err(UplinkError::Reference)?;
                Ok(Uplinked::Reference)
            }
            Some(m) if m == UPDATE_MAGIC => {
                standby.guidance.decode_into(frame).map_err(|e| UplinkError::Decode(Uplinked::Guidance, e))?;
                self.update_guidance(&standby.guidance).map_err(UplinkError::Guidance)?;
                Ok(Uplinked::Guidance)
            }
            Some(_) => Err(UplinkError::UnknownMagic),
            None => Err(UplinkError::Truncated),
        }
    }
}
