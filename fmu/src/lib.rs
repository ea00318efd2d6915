//! The on-board guidance executive ([`guidance_core::exec::Executive`])
//! behind the FMI co-simulation interface.
//!
//! One table of variables ([`variables::VARIABLES`]) makes the instance
//! storage ([`instance`]), the C ABIs of FMI 2.0 ([`fmi2`]) and FMI 3.0
//! ([`fmi3`]), which share [`abi`], and both model descriptions
//! ([`model_description`]); one shared library exports both ABIs. The shared library is named after
//! the FMU's `modelIdentifier`, `guidance_executive`; `cargo fmu` packs it
//! with the reference plan into `target/fmu/*.fmu`.

pub mod abi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod model_description;
pub mod variables;

/// The FMU's model identifier (the shared library's name).
pub const MODEL_IDENTIFIER: &str = "guidance_executive";

/// Log categories and what each carries.
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    ("logStatusWarning", "Inputs the executive refused, and other warnings"),
    ("logStatusError", "Refused calls: illegal call sequence, bad arguments, plan errors"),
    ("logEvents", "Informational messages (debug logging)"),
];
