//! The guidance executive as a flight-software process, in lockstep with the
//! simulator over iceoryx2 shared memory.
//!
//! Planned: message types, the shared service builder, and the flight
//! process binary wrapping [`guidance_core::exec::Executive`].
