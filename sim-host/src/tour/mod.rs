//! Tour design and uplink: tours from TOML files, the nominal by multiple shooting (Lambert
//! seeds), the navigation timeline and the plan the executive flies, and
//! the CCSDS OEM export.

pub mod file;
pub mod flyby_rows;
pub mod lambert;
pub mod nominal;
pub mod oem;
pub mod periapsis;
pub mod shooting;
pub mod spec;
pub mod uplink;

/// Deterministic maneuvers a tour may hold: a campaign's sample draws the
/// execution errors of this many, in a fixed order.
pub const MANEUVERS: usize = 4;
