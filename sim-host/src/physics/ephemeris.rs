//! Ephemerides: where the bodies are, Jupiter-centred, ICRF axes, km and
//! km/s, at TDB epochs.
//!
//! [`AnalyticEphemeris`] is the embedded default of docs/scenarios/juice-europa.md ("The embedded ephemeris"): the
//! Galilean moons as precessing ellipses on their local Laplace planes
//! (JPL SSD planetary-satellite mean elements), Jupiter and the Earth–Moon
//! barycentre heliocentric from JPL's "Approximate Positions of the
//! Planets" (1800–2050). Every velocity is the exact time derivative of
//! the position, element rates included: positions are evaluated on
//! [`Jet`]s.

use crate::physics::body::Body;
use crate::physics::jet::{rot_x, rot_z, rotate, rotate_const, Jet, Scalar};
use core::f64::consts::PI;
use guidance_core::Epoch;
use std::sync::OnceLock;

/// Seconds per day.
pub const DAY_S: f64 = 86_400.0;
/// Days per Julian year.
const YEAR_D: f64 = 365.25;
/// Days per Julian century.
const CENTURY_D: f64 = 36_525.0;
/// Astronomical unit, km.
pub const AU_KM: f64 = 149_597_870.7;
/// Obliquity of the J2000 ecliptic, degrees.
const OBLIQUITY_DEG: f64 = 23.439_28;

/// A body state: position km, velocity km/s.
pub type BodyState = [f64; 6];

/// Why an ephemeris gave no state.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EphemerisError {
    /// The epoch is NaN or infinite.
    #[error("epoch {0} s TDB is not finite")]
    NonFiniteEpoch(f64),
    /// The epoch is outside the ephemeris' validity.
    #[error("epoch {epoch_s} s TDB past J2000 is outside the ephemeris validity [{from_s}, {to_s}] s")]
    OutsideValidity {
        /// Epoch asked, s TDB past J2000.
        epoch_s: f64,
        /// First valid epoch.
        from_s: f64,
        /// Last valid epoch.
        to_s: f64,
    },
    /// The ephemeris has no data for this body.
    #[error("no ephemeris data for {0:?}")]
    UnknownBody(Body),
    /// An SPK kernel, checked over the phase when opened, gave no state.
    #[error("the SPK kernel gave no state of {body:?} at {epoch_s} s TDB past J2000")]
    Kernel {
        /// The body asked.
        body: Body,
        /// The epoch asked, s TDB past J2000.
        epoch_s: f64,
    },
}

/// Positions and velocities of bodies relative to Jupiter.
pub trait Ephemeris: Sync {
    /// State of `body` relative to Jupiter's centre at `epoch`.
    fn state(&self, body: Body, epoch: Epoch) -> Result<BodyState, EphemerisError>;

    /// Position only (what the force model needs); by default from
    /// [`Ephemeris::state`].
    fn position(&self, body: Body, epoch: Epoch) -> Result<[f64; 3], EphemerisError> {
        self.state(body, epoch).map(|s| [s[0], s[1], s[2]])
    }

    /// Positions of `bodies` at one epoch into `out` (what the force model
    /// asks at every evaluation); by default one [`Ephemeris::position`]
    /// each, and an implementation must give the same bits.
    fn positions(&self, bodies: &[Body], epoch: Epoch, out: &mut [[f64; 3]]) -> Result<(), EphemerisError> {
        bodies.iter().zip(out.iter_mut()).try_for_each(|(b, o)| self.position(*b, epoch).map(|x| *o = x))
    }

    /// What this ephemeris is, as the outputs that used it state it.
    fn describe(&self) -> String;
}

/// Mean elements of a Galilean moon on its Laplace plane (docs/scenarios/juice-europa.md ("The embedded ephemeris")).
#[derive(Debug, Clone, Copy)]
struct MoonElements {
    a_km: f64,
    e: f64,
    omega0_deg: f64,
    m0_deg: f64,
    i_deg: f64,
    node0_deg: f64,
    n_deg_day: f64,
    p_omega_yr: f64,
    p_node_yr: f64,
    pole_ra_deg: f64,
    pole_dec_deg: f64,
}

const MOON_ELEMENTS: [MoonElements; 4] = [
    MoonElements {
        a_km: 421_800.0,
        e: 0.0041,
        omega0_deg: 84.129,
        m0_deg: 342.021,
        i_deg: 0.036,
        node0_deg: 43.977,
        n_deg_day: 203.488_958_3,
        p_omega_yr: 1.625,
        p_node_yr: 7.420,
        pole_ra_deg: 268.057,
        pole_dec_deg: 64.495,
    },
    MoonElements {
        a_km: 671_100.0,
        e: 0.0094,
        omega0_deg: 88.970,
        m0_deg: 171.016,
        i_deg: 0.466,
        node0_deg: 219.106,
        n_deg_day: 101.374_724_2,
        p_omega_yr: 1.394,
        p_node_yr: 30.184,
        pole_ra_deg: 268.084,
        pole_dec_deg: 64.506,
    },
    MoonElements {
        a_km: 1_070_400.0,
        e: 0.0013,
        omega0_deg: 192.417,
        m0_deg: 317.540,
        i_deg: 0.177,
        node0_deg: 63.552,
        n_deg_day: 50.317_607_2,
        p_omega_yr: 63.549,
        p_node_yr: 132.654,
        pole_ra_deg: 268.168,
        pole_dec_deg: 64.543,
    },
    MoonElements {
        a_km: 1_882_700.0,
        e: 0.0074,
        omega0_deg: 52.643,
        m0_deg: 181.408,
        i_deg: 0.192,
        node0_deg: 298.848,
        n_deg_day: 21.571_072_8,
        p_omega_yr: 205.75,
        p_node_yr: 338.82,
        pole_ra_deg: 268.639,
        pole_dec_deg: 64.749,
    },
];

/// Epoch of the moons' mean elements: 1997-01-16 00:00 TT (JD 2450464.5),
/// s past J2000 (JD 2451545.0).
pub const MOON_ELEMENTS_EPOCH_S: f64 = (2_450_464.5 - 2_451_545.0) * DAY_S;

/// Keplerian elements and rates per Julian century (JPL approximate
/// planetary positions, 1800–2050): a (au), e, I, L, ϖ, Ω (degrees).
#[derive(Debug, Clone, Copy)]
struct PlanetElements {
    a: [f64; 2],
    e: [f64; 2],
    i: [f64; 2],
    l: [f64; 2],
    varpi: [f64; 2],
    node: [f64; 2],
}

const EARTH_MOON_BARYCENTRE: PlanetElements = PlanetElements {
    a: [1.000_002_61, 0.000_005_62],
    e: [0.016_711_23, -0.000_043_92],
    i: [-0.000_015_31, -0.012_946_68],
    l: [100.464_571_66, 35_999.372_449_81],
    varpi: [102.937_681_93, 0.323_273_64],
    node: [0.0, 0.0],
};

const JUPITER: PlanetElements = PlanetElements {
    a: [5.202_887_00, -0.000_116_07],
    e: [0.048_386_24, -0.000_132_53],
    i: [1.304_396_95, -0.001_837_14],
    l: [34.396_440_51, 3_034.746_127_75],
    varpi: [14.728_479_83, 0.212_526_68],
    node: [100.473_909_09, 0.204_691_06],
};

/// Validity of the planetary table: 1800-01-01 to 2050-12-31, s past J2000.
pub const VALIDITY_S: (f64, f64) = ((2_378_496.5 - 2_451_545.0) * DAY_S, (2_470_171.5 - 2_451_545.0) * DAY_S);

fn deg<S: Scalar>(x: S) -> S {
    x.scale(PI / 180.0)
}

/// Solve Kepler's equation `E − e sin E = M` by Newton's method from
/// `E₀ = M + e sin M`, whose error is below e²; convergence is quadratic,
/// so four iterations reach rounding for e < 0.05 (e^32 ≪ ε), the jet's
/// derivative converging with it.
fn eccentric_anomaly<S: Scalar>(m: S, e: S) -> S {
    let mut ea = m + e * m.sin_cos().0;
    for _ in 0..4 {
        let (s, c) = ea.sin_cos();
        ea = ea - (ea - e * s - m) / (S::constant(1.0) - e * c);
    }
    ea
}

/// Position on an ellipse in its perifocal frame: `a (cos E − e)`,
/// `a √(1−e²) sin E`.
fn perifocal<S: Scalar>(a: S, e: S, m: S) -> [S; 3] {
    let (s, c) = eccentric_anomaly(m, e).sin_cos();
    let b = a * (S::constant(1.0) - e * e).sqrt();
    [a * (c - e), b * s, S::constant(0.0)]
}

/// `Rz(Ω) Rx(i) Rz(ω) r_pf`.
fn orient<S: Scalar>(node: S, incl: S, argp: S, pf: &[S; 3]) -> [S; 3] {
    rotate(&rot_z(node), &rotate(&rot_x(incl), &rotate(&rot_z(argp), pf)))
}

/// `Rz(α) Rx(β)` as plain numbers, degrees.
fn const_rotation(z_deg: f64, x_deg: f64) -> [[f64; 3]; 3] {
    let (z, x) = (rot_z(z_deg.to_radians()), rot_x(x_deg.to_radians()));
    core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| z[i][k] * x[k][j]).sum()))
}

/// Laplace plane → ICRF of each moon: its node on the equator is at
/// RA_pole + 90°, its inclination to the equator 90° − Dec_pole.
fn laplace_to_icrf() -> &'static [[[f64; 3]; 3]; 4] {
    static R: OnceLock<[[[f64; 3]; 3]; 4]> = OnceLock::new();
    R.get_or_init(|| MOON_ELEMENTS.map(|el| const_rotation(el.pole_ra_deg + 90.0, 90.0 - el.pole_dec_deg)))
}

/// Ecliptic → ICRF equator: `Rx(ε)`.
fn ecliptic_to_icrf() -> &'static [[f64; 3]; 3] {
    static R: OnceLock<[[f64; 3]; 3]> = OnceLock::new();
    R.get_or_init(|| const_rotation(0.0, OBLIQUITY_DEG))
}

/// Moon `k` relative to Jupiter, ICRF, at `t` (s past J2000).
fn moon_position<S: Scalar>(k: usize, t: S) -> [S; 3] {
    let el = &MOON_ELEMENTS[k];
    let days = (t - S::constant(MOON_ELEMENTS_EPOCH_S)).scale(1.0 / DAY_S);
    let c = S::constant;
    let argp = c(el.omega0_deg) + days.scale(360.0 / (el.p_omega_yr * YEAR_D));
    let node = c(el.node0_deg) - days.scale(360.0 / (el.p_node_yr * YEAR_D));
    let lambda = c(el.omega0_deg + el.m0_deg + el.node0_deg) + days.scale(el.n_deg_day);
    let m = lambda - node - argp;
    let pf = perifocal(c(el.a_km), c(el.e), deg(m));
    rotate_const(&laplace_to_icrf()[k], &orient(deg(node), deg(c(el.i_deg)), deg(argp), &pf))
}

/// A planet's heliocentric position, ICRF (equatorial J2000), km.
fn planet_position<S: Scalar>(el: &PlanetElements, t: S) -> [S; 3] {
    let cy = t.scale(1.0 / (CENTURY_D * DAY_S));
    let at = |p: [f64; 2]| S::constant(p[0]) + cy.scale(p[1]);
    let (a, e, i, l, varpi, node) = (at(el.a), at(el.e), at(el.i), at(el.l), at(el.varpi), at(el.node));
    let pf = perifocal(a.scale(AU_KM), e, deg(l - varpi));
    rotate_const(ecliptic_to_icrf(), &orient(deg(node), deg(i), deg(varpi - node), &pf))
}

/// The embedded analytic ephemeris of docs/scenarios/juice-europa.md ("The embedded ephemeris").
#[derive(Debug, Clone, Copy, Default)]
pub struct AnalyticEphemeris;

impl AnalyticEphemeris {
    /// Position of `body` relative to Jupiter at `t`.
    fn position<S: Scalar>(body: Body, t: S) -> [S; 3] {
        let jupiter = || planet_position(&JUPITER, t);
        match body {
            Body::Jupiter => [S::constant(0.0); 3],
            Body::Io | Body::Europa | Body::Ganymede | Body::Callisto => {
                moon_position(crate::physics::body::MOONS.iter().position(|b| *b == body).unwrap_or(0), t)
            }
            Body::Sun => jupiter().map(|x| -x),
            Body::Earth => {
                let (e, j) = (planet_position(&EARTH_MOON_BARYCENTRE, t), jupiter());
                [e[0] - j[0], e[1] - j[1], e[2] - j[2]]
            }
        }
    }

    fn check(t: f64) -> Result<(), EphemerisError> {
        if !t.is_finite() {
            return Err(EphemerisError::NonFiniteEpoch(t));
        }
        if !(VALIDITY_S.0..=VALIDITY_S.1).contains(&t) {
            return Err(EphemerisError::OutsideValidity { epoch_s: t, from_s: VALIDITY_S.0, to_s: VALIDITY_S.1 });
        }
        Ok(())
    }
}

impl Ephemeris for AnalyticEphemeris {
    fn state(&self, body: Body, epoch: Epoch) -> Result<BodyState, EphemerisError> {
        Self::check(epoch.0)?;
        let p = Self::position(body, Jet::variable(epoch.0));
        Ok([p[0].v, p[1].v, p[2].v, p[0].d, p[1].d, p[2].d])
    }

    fn position(&self, body: Body, epoch: Epoch) -> Result<[f64; 3], EphemerisError> {
        Self::check(epoch.0)?;
        Ok(Self::position(body, epoch.0))
    }

    fn describe(&self) -> String {
        "embedded analytic (ephemeris-data.md)".into()
    }
}
