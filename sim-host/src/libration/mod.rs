//! Libration-point transfers, the Earth–Moon mission kind's design
//! (docs/scenarios/lumio.md): halo orbits of the CR3BP by differential
//! correction and continuation, the flow of the ephemeris model, and the
//! quasi-halo there by multiple shooting.

pub mod flow;
pub mod halo;
pub mod quasi_halo;
