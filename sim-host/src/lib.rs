//! The desktop high-fidelity simulator: Jovian dynamics, ephemeris,
//! integrator with STM and events, nominal tour design, uplink builder and
//! Monte Carlo navigation campaigns flying [`guidance_core`].
//!
//! Units: km, s, km/s; epochs are [`guidance_core::Epoch`] (TDB seconds
//! past J2000); frame: Jupiter-centred, ICRF axes.

pub mod body;
pub mod campaign;
pub mod compare;
pub mod dop853;
pub mod dynamics;
pub mod ephemeris;
#[cfg(feature = "fmu-link")]
pub mod fmu_link;
pub mod ground;
#[cfg(feature = "ipc-link")]
pub mod ipc_link;
pub mod jet;
pub mod knowledge;
pub mod lambert;
pub mod link;
pub mod nominal;
pub mod oem;
pub mod propagate;
pub mod report;
pub mod rng;
pub mod sample;
pub mod scenario;
#[cfg(feature = "spice")]
pub mod spice;
pub mod stats;
pub mod store;
pub mod summary;
pub mod time;
pub mod tracking;
pub mod uplink;
pub mod vec3;
