//! sim-host's integration tests, one module per subject, in one test
//! binary: each binary links the whole simulator, so one instead of
//! eighteen saves most of the test build. `cargo test -p sim-host --test
//! integration campaign::` runs one module. The FMU and flight-process
//! links keep binaries of their own (`fmu_link`, `ipc_link`): they need
//! their features, and their timeouts should not share a process with
//! the campaigns here.

mod campaign;
// The link tests' helpers; this binary uses the design's.
#[allow(dead_code)]
#[path = "../common/mod.rs"]
mod common;
mod dynamics;
mod earth_moon;
mod earth_moon_optimise;
mod ephemeris;
mod guidance;
mod linearity;
mod low_thrust;
mod low_thrust_campaign;
mod low_thrust_optimise;
mod nominal;
mod oem;
mod optimise;
mod pce;
mod recentre;
mod sample;
mod scenario;
mod spice;
mod stats;
mod tour;
mod tracking;
mod uplink;
mod uq;
