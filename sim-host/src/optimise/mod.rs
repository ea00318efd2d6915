//! The integrated approach (docs/METHODS.md §8): the TCM schedule and the epochs
//! of the tour's designed maneuvers chosen with the stochastic cost in the
//! objective. The decision vector and its box ([`schedule`]), the
//! objective and constraint from a campaign's records ([`objective`]), the
//! optimiser with its resumable log ([`driver`]), and the run on a
//! scenario with its report and verification ([`run`]); beside it, the
//! Earth–Moon kind's Problem 1 (docs/METHODS.md §9.8): a transfer's
//! departure, time of flight, LLO angles, TCM epochs and nominal TCM
//! impulses ([`transfer`]); and the low-thrust kind's: a transfer's
//! departure, time of flight and TCM schedule with its stochastic
//! propellant (`low_thrust`, feature `ipopt`: each point's design is
//! re-solved).

pub mod driver;
#[cfg(feature = "ipopt")]
pub mod low_thrust;
pub mod objective;
pub mod run;
pub mod schedule;
pub mod transfer;
