//! Ground updates: between the uplinked plan and the flight code, the
//! ground re-centres what the flight code linearises about on the latest
//! navigation solution and uplinks it as a checked message
//! (docs/ARCHITECTURE.md, "Ground updates"; docs/METHODS.md §7).
//!
//! | module | what it re-centres | message |
//! |---|---|---|
//! | [`filter`] | the on-board filter's chain of legs, per OD arc | [`guidance_core::reference::ReferenceUpdate`] |
//! | [`guidance`] | the TG rows and the DG STM, per TCM, iterated to the nonlinear solution | [`guidance_core::guidance_update::GuidanceUpdate`] |
//! | [`shooting`] | TG's nonlinear solve by multiple shooting across the flybys ahead (used by [`guidance`]; its fixed-point iteration accelerated by [`anderson`]) | the TG rows of the update |

pub mod anderson;
pub mod filter;
pub mod guidance;
pub mod shooting;
