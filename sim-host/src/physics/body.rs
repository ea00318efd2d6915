//! The bodies of the Jovian system and their constants (docs/scenarios/juice-europa.md ("The embedded ephemeris"),
//! "Constants"; the paper's table 2).

use serde::{Deserialize, Serialize};

/// A body the simulator knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Body {
    /// The central body.
    Jupiter,
    /// Galilean moon I.
    Io,
    /// Galilean moon II.
    Europa,
    /// Galilean moon III.
    Ganymede,
    /// Galilean moon IV.
    Callisto,
    /// Third body (with the indirect term).
    Sun,
    /// Observer only (the Earth–Moon barycentre).
    Earth,
}

/// The four Galilean moons, inner to outer.
pub const MOONS: [Body; 4] = [Body::Io, Body::Europa, Body::Ganymede, Body::Callisto];

/// Jupiter's J2.
pub const J2_JUPITER: f64 = 0.014_735;
/// Jupiter's reference radius for J2, km (also R_J).
pub const R_JUPITER_KM: f64 = 71_492.0;

impl Body {
    /// Gravitational parameter μ, km³/s² (zero for the Earth: not a
    /// perturber in this model).
    pub const fn mu_km3_s2(self) -> f64 {
        match self {
            Body::Jupiter => 126_686_534.921_800_8,
            Body::Io => 5_959.916_033_410_404,
            Body::Europa => 3_202.738_774_922_892,
            Body::Ganymede => 9_887.834_453_334_144,
            Body::Callisto => 7_179.289_361_397_27,
            Body::Sun => 132_712_440_041.279_4,
            Body::Earth => 0.0,
        }
    }

    /// Mean radius, km (IAU pck00011); Jupiter's J2 reference radius.
    pub const fn radius_km(self) -> f64 {
        match self {
            Body::Jupiter => R_JUPITER_KM,
            Body::Io => 1_821.5,
            Body::Europa => 1_560.8,
            Body::Ganymede => 2_631.2,
            Body::Callisto => 2_410.3,
            Body::Sun => 695_700.0,
            Body::Earth => 6_371.0,
        }
    }

    /// Lower-case name, as in files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Body::Jupiter => "jupiter",
            Body::Io => "io",
            Body::Europa => "europa",
            Body::Ganymede => "ganymede",
            Body::Callisto => "callisto",
            Body::Sun => "sun",
            Body::Earth => "earth",
        }
    }
}
