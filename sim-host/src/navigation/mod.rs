//! Navigation: the simulated tracking (station, visibility, measurements
//! with their noise) and the knowledge of an estimate against the truth.

pub mod knowledge;
pub mod tracking;
