//! Faults and bad input at scale, with counts: the decoders under seeded
//! mutation ([`fuzz`], [`targets`], [`mutate`]), and flight processes and
//! campaigns killed at seeded random instants ([`kill`]). The `faults`
//! binary runs them at any count.

pub mod fuzz;
pub mod kill;
pub mod mutate;
pub mod targets;
