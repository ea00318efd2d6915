//! # guidance-core: the flight code
//!
//! On-board guidance and navigation for a spacecraft on a multi-flyby tour,
//! written as it would fly: `#![no_std]`, no heap, no panics, every buffer
//! sized at compile time by const generics, `f64` throughout.
//!
//! | module | what it holds | reference |
//! |---|---|---|
//! | [`types`] | epochs, state deviations, STMs, Δv | units: km, km/s, s (TDB) |
//! | [`dense`] | the small dense kernels the solvers share (Cholesky, Householder) | Golub & Van Loan, *Matrix Computations*, §4.2, §5.1–5.5 |
//! | [`tg`] | target guidance: minimum-norm Δv meeting linearised flyby targets | docs/METHODS.md §2 |
//! | [`dg`] | differential guidance, the classic TCM law | docs/METHODS.md §1 |
//! | [`od`] | linear orbit-determination filter and measurement models | docs/METHODS.md §3 |
//! | [`plan`] | the uplinked plan, its validation and its encodings | docs/ARCHITECTURE.md |
//! | [`reference`](mod@reference) | the filter's linearisation: the chain's legs, re-centred by the ground | docs/METHODS.md §3 |
//! | [`guidance_update`] | the guidance's linearisation moved to a reference through the navigation solution | docs/METHODS.md §7 |
//! | [`frame`] | the envelope of every uplinked message (magic, version, length, CRC) | docs/ARCHITECTURE.md |
//! | [`exec`] | the executive: the navigation timeline as a state machine | docs/ARCHITECTURE.md |
//! | [`uplink`] | the ground's update frames into the executive, for every link | docs/ARCHITECTURE.md |
//!
//! The state is the deviation from the nominal trajectory, `δx = x − x*`,
//! `x = [r; v]` in a Jupiter-centred inertial frame, km and km/s. Epochs are
//! TDB seconds past J2000. Δv is in km/s inside the library; reports convert
//! to m/s.
//!
//! Determinism: every computation is a fixed sequence of IEEE-754 operations
//! (no fused multiply-add is introduced by `rustc`, the transcendental
//! functions come from `libm`'s portable implementations), so the same
//! inputs give the same bits on the host and on the Cortex-M targets.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Range checks are written `!(x > 0.0)` on purpose: a NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic))]

pub mod crc;
pub mod dense;
pub mod dg;
pub mod exec;
pub mod frame;
pub mod guidance_update;
pub mod od;
pub mod plan;
pub mod reference;
pub mod tg;
pub mod types;
pub mod uplink;

#[cfg(feature = "fixtures")]
pub mod fixtures;

pub use types::{DeltaV, Epoch, StateDev, Stm};
