//! Libration-point transfers, the Earth–Moon mission kind's design
//! (docs/scenarios/lumio.md): halo orbits of the CR3BP by differential
//! correction and continuation.

pub mod halo;
