//! The physics layer: bodies and their constants, the analytic ephemeris
//! and SPICE kernels (behind `spice`) chosen per group of bodies, time scales, the force model with its
//! Jacobian, the DOP853 integrator with dense output, and propagation with
//! maneuvers, the STM and closest-approach events.

pub mod body;
pub mod chebyshev;
pub mod choice;
pub mod cr3bp;
pub mod dop853;
pub mod dynamics;
pub mod earth_moon;
pub mod ephemeris;
pub mod gauss_markov;
pub mod heliocentric;
pub mod jet;
pub mod propagate;
#[cfg(feature = "spice")]
pub mod spice;
pub mod synodic;
pub mod thruster;
pub mod time;
pub mod vec3;
