//! The guidance executive behind the FMI co-simulation interface.
//!
//! Planned: FMI 2.0 and 3.0 co-simulation C ABIs generated from one table of
//! variables, wrapping [`guidance_core::exec::Executive`].
