//! The heliocentric low-thrust mission kind's design
//! (docs/scenarios/margo.md): osculating elements and the target's
//! ephemeris propagated from them, direct collocation of the
//! minimum-propellant transfer (feature `ipopt`) with its mesh refined
//! against the re-propagation.

pub mod asteroid;
#[cfg(feature = "ipopt")]
pub mod collocation;
#[cfg(feature = "ipopt")]
pub mod design;
pub mod elements;
#[cfg(feature = "ipopt")]
pub mod orbit_raising;
pub mod process_noise;
pub mod profile;
pub mod scenario;
#[cfg(feature = "ipopt")]
pub mod transfer;
pub mod uplink;
