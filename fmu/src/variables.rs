//! The FMU's variables: one table, from which the instance's storage, the
//! get/set functions of both FMI versions and both `modelDescription.xml`
//! files are made. The value reference of a variable is its index here.
//!
//! FMU time is TDB seconds past J2000 (the plan's epochs); the master
//! starts at the plan's start and steps to any communication point.

/// The FMI base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// `fmi2Real` / `fmi3Float64`.
    Real,
    /// `fmi2Integer` / `fmi3Int32`.
    Integer,
    /// `fmi2Boolean` / `fmi3Boolean`.
    Boolean,
    /// `fmi2String` / `fmi3String`.
    String,
    /// `fmi3Binary`; FMI 2.0, which has none, carries it as a `fmi2String`
    /// of its bytes in hexadecimal.
    Binary,
}

/// Causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialisation, fixed after.
    Parameter,
    /// Set by the master between steps.
    Input,
    /// Computed by the FMU.
    Output,
}

/// A start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// Real.
    Real(f64),
    /// Integer.
    Integer(i32),
    /// Boolean.
    Boolean(bool),
    /// String.
    String(&'static str),
    /// Binary, empty.
    Binary,
}

impl Start {
    /// Its type.
    pub fn ty(&self) -> Ty {
        match self {
            Start::Real(_) => Ty::Real,
            Start::Integer(_) => Ty::Integer,
            Start::Boolean(_) => Ty::Boolean,
            Start::String(_) => Ty::String,
            Start::Binary => Ty::Binary,
        }
    }
}

/// One variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// Structured name (`fix.dx[1]` style is avoided: FMI 2.0 scalars).
    pub name: &'static str,
    /// Causality.
    pub causality: Causality,
    /// Unit (one of [`UNITS`]), or `""`.
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
    /// Start value (also the type). Outputs start at it too but are
    /// declared `calculated`.
    pub start: Start,
}

/// Units with their SI base-unit exponents (kg, m, s) and factor.
pub const UNITS: [(&str, [i32; 3], f64); 8] = [
    ("s", [0, 0, 1], 1.0),
    ("s2", [0, 0, 2], 1.0),
    ("km", [0, 1, 0], 1000.0),
    ("km/s", [0, 1, -1], 1000.0),
    ("m/s", [0, 1, -1], 1.0),
    ("km2", [0, 2, 0], 1e6),
    ("km2/s", [0, 2, -1], 1e6),
    ("km2/s2", [0, 2, -2], 1e6),
];

const fn p(name: &'static str, unit: &'static str, description: &'static str, start: Start) -> Variable {
    Variable { name, causality: Causality::Parameter, unit, description, start }
}
const fn i(name: &'static str, unit: &'static str, description: &'static str, start: Start) -> Variable {
    Variable { name, causality: Causality::Input, unit, description, start }
}
const fn o(name: &'static str, unit: &'static str, description: &'static str, start: Start) -> Variable {
    Variable { name, causality: Causality::Output, unit, description, start }
}

use Start::{Boolean as B, Integer as I, Real as R, String as S};

/// Every variable; the value reference is the index.
pub const VARIABLES: [Variable; 80] = [
    // Parameters: the plan and what may override it.
    p("plan_file", "", "Plan frame (binary uplink) in resources/", S("plan.gcpl")),
    p("plan", "", "The plan's binary frame itself, uplinked by the master in place of plan_file's (FMI 2.0: in hexadecimal); empty: plan_file", Start::Binary),
    p("law", "", "Guidance law: 0 as the plan says, 1 target guidance, 2 differential guidance", I(0)),
    p("dg_q", "s2", "Differential guidance velocity weight q (used with law = 2); < 0: as the plan says", R(-1.0)),
    p("gate_nis", "", "Innovation gate on the normalised innovation squared; <= 0: as the plan says", R(0.0)),
    // Inputs: a navigation fix.
    i("fix.valid", "", "A navigation fix is present (delivered once per new fix.epoch)", B(false)),
    i("fix.epoch", "s", "Fix epoch, TDB s past J2000: the end of the open OD arc (next_cutoff); the fix takes effect at this epoch", R(0.0)),
    i("fix.dx", "km", "Estimated deviation from the nominal, x", R(0.0)),
    i("fix.dy", "km", "Estimated deviation, y", R(0.0)),
    i("fix.dz", "km", "Estimated deviation, z", R(0.0)),
    i("fix.dvx", "km/s", "Estimated velocity deviation, x", R(0.0)),
    i("fix.dvy", "km/s", "Estimated velocity deviation, y", R(0.0)),
    i("fix.dvz", "km/s", "Estimated velocity deviation, z", R(0.0)),
    i("fix.var_x", "km2", "Variance of fix.dx", R(1.0)),
    i("fix.var_y", "km2", "Variance of fix.dy", R(1.0)),
    i("fix.var_z", "km2", "Variance of fix.dz", R(1.0)),
    i("fix.var_vx", "km2/s2", "Variance of fix.dvx", R(1e-12)),
    i("fix.var_vy", "km2/s2", "Variance of fix.dvy", R(1e-12)),
    i("fix.var_vz", "km2/s2", "Variance of fix.dvz", R(1e-12)),
    // Inputs: one tracking or optical measurement.
    i("meas.valid", "", "A measurement is present (delivered once per new meas.epoch or meas.type)", B(false)),
    i("meas.type", "", "1 range (km), 2 range rate (km/s), 3 right ascension (rad), 4 declination (rad)", I(1)),
    i("meas.epoch", "s", "Measurement epoch, TDB s past J2000 (a node of the plan, at most the step's end); the measurement takes effect at this epoch", R(0.0)),
    i("meas.value", "", "Measured value, km, km/s or rad by meas.type", R(0.0)),
    i("meas.sigma", "", "Its 1-sigma noise, same unit", R(1.0)),
    i("meas.obs_x", "km", "Observer position x", R(0.0)),
    i("meas.obs_y", "km", "Observer position y", R(0.0)),
    i("meas.obs_z", "km", "Observer position z", R(0.0)),
    i("meas.obs_vx", "km/s", "Observer velocity x", R(0.0)),
    i("meas.obs_vy", "km/s", "Observer velocity y", R(0.0)),
    i("meas.obs_vz", "km/s", "Observer velocity z", R(0.0)),
    // Input: the ground's updates.
    i(
        "uplink",
        "",
        "Ground updates, frames back to back: reference updates (GCRU) and guidance updates (GCGU), applied in order at the start of \
the next step, once per new content; FMI 2.0: the bytes as a string of hexadecimal digits",
        Start::Binary,
    ),
    // Outputs: the maneuver command.
    o("cmd.valid", "", "A commanded maneuver is pending: true from the step that commanded it until a step starts at or after cmd.epoch", B(false)),
    o("cmd.tcm", "", "TCM index of the last command (0-based), -1 before any", I(-1)),
    o("cmd.epoch", "s", "Execution epoch of the last command, TDB s past J2000", R(0.0)),
    o("cmd.dv_x", "m/s", "Last commanded impulse, x (inertial)", R(0.0)),
    o("cmd.dv_y", "m/s", "Last commanded impulse, y", R(0.0)),
    o("cmd.dv_z", "m/s", "Last commanded impulse, z", R(0.0)),
    o("cmd.dv", "m/s", "Magnitude of the last commanded impulse", R(0.0)),
    o("cmd.dv_x_kms", "km/s", "The same impulse in km/s, x: the executive's own bits, for importers that fly it", R(0.0)),
    o("cmd.dv_y_kms", "km/s", "The same impulse in km/s, y", R(0.0)),
    o("cmd.dv_z_kms", "km/s", "The same impulse in km/s, z", R(0.0)),
    // Outputs: the estimate.
    o("est.epoch", "s", "Epoch of the estimate", R(0.0)),
    o("est.dx", "km", "Estimated deviation x", R(0.0)),
    o("est.dy", "km", "Estimated deviation y", R(0.0)),
    o("est.dz", "km", "Estimated deviation z", R(0.0)),
    o("est.dvx", "km/s", "Estimated velocity deviation x", R(0.0)),
    o("est.dvy", "km/s", "Estimated velocity deviation y", R(0.0)),
    o("est.dvz", "km/s", "Estimated velocity deviation z", R(0.0)),
    o("est.sigma_r", "km", "Position 1-sigma, sqrt(trace P_rr)", R(0.0)),
    // The estimate's covariance, upper triangle, row by row.
    o("est.P11", "km2", "Covariance of the estimate, element (x, x)", R(0.0)),
    o("est.P12", "km2", "Covariance of the estimate, element (x, y)", R(0.0)),
    o("est.P13", "km2", "Covariance of the estimate, element (x, z)", R(0.0)),
    o("est.P14", "km2/s", "Covariance of the estimate, element (x, vx)", R(0.0)),
    o("est.P15", "km2/s", "Covariance of the estimate, element (x, vy)", R(0.0)),
    o("est.P16", "km2/s", "Covariance of the estimate, element (x, vz)", R(0.0)),
    o("est.P22", "km2", "Covariance of the estimate, element (y, y)", R(0.0)),
    o("est.P23", "km2", "Covariance of the estimate, element (y, z)", R(0.0)),
    o("est.P24", "km2/s", "Covariance of the estimate, element (y, vx)", R(0.0)),
    o("est.P25", "km2/s", "Covariance of the estimate, element (y, vy)", R(0.0)),
    o("est.P26", "km2/s", "Covariance of the estimate, element (y, vz)", R(0.0)),
    o("est.P33", "km2", "Covariance of the estimate, element (z, z)", R(0.0)),
    o("est.P34", "km2/s", "Covariance of the estimate, element (z, vx)", R(0.0)),
    o("est.P35", "km2/s", "Covariance of the estimate, element (z, vy)", R(0.0)),
    o("est.P36", "km2/s", "Covariance of the estimate, element (z, vz)", R(0.0)),
    o("est.P44", "km2/s2", "Covariance of the estimate, element (vx, vx)", R(0.0)),
    o("est.P45", "km2/s2", "Covariance of the estimate, element (vx, vy)", R(0.0)),
    o("est.P46", "km2/s2", "Covariance of the estimate, element (vx, vz)", R(0.0)),
    o("est.P55", "km2/s2", "Covariance of the estimate, element (vy, vy)", R(0.0)),
    o("est.P56", "km2/s2", "Covariance of the estimate, element (vy, vz)", R(0.0)),
    o("est.P66", "km2/s2", "Covariance of the estimate, element (vz, vz)", R(0.0)),
    // Outputs: status and counters.
    o("status", "", "Status bits of the executive's steps within the last step, or-ed (guidance_core::exec::status)", I(0)),
    o("next_cutoff", "s", "Cut-off of the open OD arc (with ground fixes it stays open, and may lie in the past, until its fix comes), or the plan end when the timeline is done", R(0.0)),
    o("count.measurements_used", "", "Measurements used by the filter", I(0)),
    o("count.measurements_rejected", "", "Measurements rejected by the gate", I(0)),
    o("count.fixes", "", "Navigation fixes accepted", I(0)),
    o("count.commands", "", "Maneuvers commanded", I(0)),
    o("count.solve_failures", "", "Guidance solves that failed", I(0)),
    o("count.refused_inputs", "", "Inputs the executive refused (logged)", I(0)),
    o("count.updates", "", "Ground updates (uplink frames) the executive accepted", I(0)),
    o("time", "s", "The FMU's time, TDB s past J2000", R(0.0)),
];

/// The value reference of `name`.
pub const fn vr(name: &str) -> u32 {
    let mut k = 0;
    while k < VARIABLES.len() {
        if const_eq(VARIABLES[k].name, name) {
            return k as u32;
        }
        k += 1;
    }
    panic!("no such variable")
}

const fn const_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut k = 0;
    while k < a.len() {
        if a[k] != b[k] {
            return false;
        }
        k += 1;
    }
    true
}

/// A fingerprint of the interface (names, types, causalities, units):
/// the FMU's GUID / instantiation token, so that a binary and a model
/// description from different interfaces refuse each other.
pub fn guid() -> String {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |s: &str| {
        for b in s.bytes().chain([0]) {
            h = (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
        }
    };
    eat(env!("CARGO_PKG_VERSION"));
    for v in &VARIABLES {
        eat(v.name);
        eat(v.unit);
        eat(&format!("{:?}{:?}", v.causality, v.start.ty()));
    }
    format!("{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}", h >> 32, (h >> 16) & 0xffff, h & 0xffff, (h >> 48) & 0xffff, h & 0xffff_ffff_ffff)
}
