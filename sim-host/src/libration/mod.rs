//! Libration-point transfers, the Earth–Moon mission kind's design
//! (docs/scenarios/lumio.md): halo orbits of the CR3BP by differential
//! correction and continuation, the flow of the ephemeris model, the
//! quasi-halo there by multiple shooting, its stable manifold, the low
//! lunar orbit, the transfers patched and optimised between them, the
//! DG plan along a transfer, and the arrival on the quasi-halo.

pub mod arrival;
pub mod design;
pub mod flow;
pub mod halo;
pub mod llo;
pub mod manifold;
pub mod quasi_halo;
pub mod transfer;
pub mod uplink;
