//! Tour design and uplink: tours from TOML files, the nominal by multiple shooting (Lambert
//! seeds), the navigation timeline and the plan the executive flies, and
//! the CCSDS OEM export.

pub mod file;
pub mod lambert;
pub mod nominal;
pub mod oem;
pub mod uplink;
