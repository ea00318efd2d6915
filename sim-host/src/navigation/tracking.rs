//! Tracking simulation: an Earth ground station's two-way range and
//! range-rate (docs/METHODS.md §3), and an on-board camera's line of sight to
//! the target moon (the autonomous-navigation option).
//!
//! Model, and what it leaves out:
//! * The station sits on the WGS-84 ellipsoid at its geodetic latitude,
//!   longitude and height; the Earth turns about the pole of date by the
//!   Greenwich mean sidereal time (IAU 1982, with UT1 = TDB − 69.184 s, a
//!   constant UT1 − UTC = 0), and the mean equator of date is brought to
//!   ICRF axes by the IAU 1976 precession. Nutation (≤ 17″), polar motion
//!   and the frame bias are left out.
//! * The geocentre is the ephemeris's Earth–Moon barycentre (4 700 km
//!   off, 8 µrad seen from Jupiter).
//! * Light time and aberration are ignored: a measurement is the
//!   instantaneous geometry at its epoch. Simulator and filter use the same
//!   observer states, so this is a simplification of the world, not an
//!   error of the filter.
//! * Visibility: station elevation of the spacecraft at or above the mask,
//!   and the Sun–Earth–probe angle at or above the exclusion angle.
//!
//! The ground knows the schedule in advance: [`Schedule::along`] lists the
//! epochs of every arc at which a measurement is planned and the nominal is
//! visible; the uplink builder puts a chain node at each of them, and the
//! simulator measures the truth there.

use crate::physics::body::Body;
use crate::physics::ephemeris::{Ephemeris, EphemerisError};
use crate::physics::vec3::{dot, norm};
use crate::rng::Stream;
use guidance_core::od::{Measurement, Observable, Observer};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// Earth's rotation rate relative to inertial space, rad/s (IERS): the
/// rate of [`gmst_rad`] less the general precession in right ascension
/// (4612″ per century), so that `Pᵀ (ω ẑ × r)` is the station's inertial
/// velocity in the turning, precessing frame.
pub const EARTH_ROTATION_RADS: f64 = 7.292_115_146_706_979e-5;
/// WGS-84 equatorial radius, km.
const WGS84_A_KM: f64 = 6378.137;
/// WGS-84 flattening.
const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// TDB − UT1, s: TT − TAI (32.184 s) + TAI − UTC (37 s), with UT1 = UTC.
pub const TDB_MINUS_UT1_S: f64 = 69.184;
const ARCSEC: f64 = core::f64::consts::PI / (180.0 * 3600.0);

/// A ground station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Station {
    /// Name.
    pub name: String,
    /// Geodetic latitude, degrees north.
    pub latitude_deg: f64,
    /// Longitude, degrees east.
    pub longitude_deg: f64,
    /// Height above the ellipsoid, m.
    pub height_m: f64,
}

impl Station {
    /// ESA's 35 m deep-space antenna DSA 3 at Malargüe, Argentina.
    pub fn malargue() -> Station {
        Station { name: "Malargue DSA 3".into(), latitude_deg: -35.776, longitude_deg: -69.398, height_m: 1550.0 }
    }

    /// ESA's 35 m deep-space antenna DSA 1 at New Norcia, Australia,
    /// M-ARGO's station (docs/scenarios/margo.md): 31.048225° S,
    /// 116.1915° E, 252.3 m.
    pub fn new_norcia() -> Station {
        Station { name: "New Norcia DSA 1".into(), latitude_deg: -31.048_225, longitude_deg: 116.1915, height_m: 252.3 }
    }

    /// This station moved by `east_m`, `north_m` and `up_m` (on a sphere of
    /// the ellipsoid's equatorial radius: a metre's error in the
    /// geodetic coordinates is a metre to 0.3 %).
    pub fn moved(&self, east_m: f64, north_m: f64, up_m: f64) -> Station {
        let r_m = WGS84_A_KM * 1e3;
        Station {
            name: self.name.clone(),
            latitude_deg: self.latitude_deg + (north_m / r_m).to_degrees(),
            longitude_deg: self.longitude_deg + (east_m / (r_m * self.latitude_deg.to_radians().cos())).to_degrees(),
            height_m: self.height_m + up_m,
        }
    }

    /// ASI's 64 m Sardinia Deep Space Antenna, LUMIO's station
    /// (docs/scenarios/lumio.md): 39.493028° N, 9.245111° E, 206.4 m.
    pub fn sardinia() -> Station {
        Station { name: "Sardinia DSA".into(), latitude_deg: 39.493_028, longitude_deg: 9.245_111, height_m: 206.4 }
    }

    /// Position on the Earth-fixed axes, km: the WGS-84 geodetic to
    /// Cartesian formula, `N = a / √(1 − e² sin²φ)`,
    /// `r = ((N + h) cos φ cos λ, (N + h) cos φ sin λ, (N(1 − e²) + h) sin φ)`.
    pub fn fixed_position_km(&self) -> [f64; 3] {
        let (phi, lam) = (self.latitude_deg.to_radians(), self.longitude_deg.to_radians());
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let n = WGS84_A_KM / (1.0 - e2 * phi.sin().powi(2)).sqrt();
        let h = self.height_m * 1e-3;
        [(n + h) * phi.cos() * lam.cos(), (n + h) * phi.cos() * lam.sin(), (n * (1.0 - e2) + h) * phi.sin()]
    }

    /// The local vertical (ellipsoid normal) on the Earth-fixed axes.
    pub fn fixed_up(&self) -> [f64; 3] {
        let (phi, lam) = (self.latitude_deg.to_radians(), self.longitude_deg.to_radians());
        [phi.cos() * lam.cos(), phi.cos() * lam.sin(), phi.sin()]
    }

    /// Geocentric state on ICRF axes at `epoch`, km and km/s, and the local
    /// vertical: with `M = Pᵀ R₃(−θ)` (Earth-fixed → ICRF),
    /// `r = M r_fixed`, `v = M (ω ẑ × r_fixed)` (R₃ turns about ẑ, so the
    /// cross product may be taken on the fixed axes), `up = M up_fixed`.
    pub fn geocentric_state(&self, epoch: Epoch) -> ([f64; 6], [f64; 3]) {
        let m = earth_fixed_to_icrf(epoch);
        let rf = self.fixed_position_km();
        let r = mul(&m, &rf);
        let v = mul(&m, &[-EARTH_ROTATION_RADS * rf[1], EARTH_ROTATION_RADS * rf[0], 0.0]);
        ([r[0], r[1], r[2], v[0], v[1], v[2]], mul(&m, &self.fixed_up()))
    }
}

/// Greenwich mean sidereal time, rad (IAU 1982, Aoki et al. 1982, as in
/// Vallado's *Fundamentals of Astrodynamics* eq. 3-45):
/// `θ = 280.46061837° + 360.98564736629° d + 0.000387933° T² − T³/38710000°`,
/// `d` days of UT1 past J2000, `T = d / 36525`.
pub fn gmst_rad(epoch: Epoch) -> f64 {
    let d = (epoch.0 - TDB_MINUS_UT1_S) / 86_400.0;
    let t = d / 36_525.0;
    let deg = 280.460_618_37 + 360.985_647_366_29 * d + 0.000_387_933 * t * t - t * t * t / 38_710_000.0;
    deg.rem_euclid(360.0).to_radians()
}

/// IAU 1976 precession (Lieske et al. 1977), ICRF (J2000 mean) → mean of
/// date: `P = R₃(−z) R₂(θ) R₃(−ζ)`, with `T` Julian centuries of TDB past J2000,
/// `ζ = 2306.2181″T + 0.30188″T² + 0.017998″T³`,
/// `z = 2306.2181″T + 1.09468″T² + 0.018203″T³`,
/// `θ = 2004.3109″T − 0.42665″T² − 0.041833″T³`.
pub fn precession(epoch: Epoch) -> [[f64; 3]; 3] {
    let t = epoch.0 / (86_400.0 * 36_525.0);
    let zeta = (2306.2181 * t + 0.30188 * t * t + 0.017998 * t * t * t) * ARCSEC;
    let z = (2306.2181 * t + 1.09468 * t * t + 0.018203 * t * t * t) * ARCSEC;
    let theta = (2004.3109 * t - 0.42665 * t * t - 0.041833 * t * t * t) * ARCSEC;
    let (cz, sz, ct, st, cx, sx) = (z.cos(), z.sin(), theta.cos(), theta.sin(), zeta.cos(), zeta.sin());
    [
        [cz * ct * cx - sz * sx, -cz * ct * sx - sz * cx, -cz * st],
        [sz * ct * cx + cz * sx, -sz * ct * sx + cz * cx, -sz * st],
        [st * cx, -st * sx, ct],
    ]
}

/// The rotation from Earth-fixed to ICRF axes: `Pᵀ R₃(−θ)`.
fn earth_fixed_to_icrf(epoch: Epoch) -> [[f64; 3]; 3] {
    let theta = gmst_rad(epoch);
    let (c, s) = (theta.cos(), theta.sin());
    let r3 = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    let p = precession(epoch);
    core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| p[k][i] * r3[k][j]).sum()))
}

fn mul(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    core::array::from_fn(|i| (0..3).map(|k| m[i][k] * v[k]).sum())
}

/// The figures of the tracking (docs/METHODS.md §3 defaults), in analyst units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingSettings {
    /// The ground station.
    pub station: Station,
    /// Ground tracking on (range and range-rate).
    pub ground: bool,
    /// Elevation mask, degrees.
    pub elevation_mask_deg: f64,
    /// Sun–Earth–probe exclusion angle, degrees.
    pub sun_exclusion_deg: f64,
    /// Range cadence, minutes.
    pub range_step_min: f64,
    /// Range noise 1σ, m.
    pub range_sigma_m: f64,
    /// Range-rate cadence, minutes.
    pub range_rate_step_min: f64,
    /// Range-rate noise 1σ, mm/s.
    pub range_rate_sigma_mmps: f64,
    /// Range bias 1σ, m, drawn once per sample (0: none).
    pub range_bias_m: f64,
    /// Range-rate bias 1σ, mm/s, drawn once per sample (0: none).
    pub range_rate_bias_mmps: f64,
    /// Camera line-of-sight cadence to the next flyby's moon, minutes (0: off).
    pub optical_step_min: f64,
    /// Camera angle noise 1σ, µrad.
    pub optical_sigma_urad: f64,
    /// Probability that a measurement is an outlier (0: none).
    pub outlier_probability: f64,
    /// An outlier's error, in its σ.
    pub outlier_sigmas: f64,
    /// The station's horizontal position error 1σ per axis (east, north),
    /// m, drawn once per sample: the truth is measured from the moved
    /// station, the filter models the nominal one (0: none; left out of
    /// written files then).
    #[serde(skip_serializing_if = "is_zero")]
    pub station_horizontal_m: f64,
    /// Its vertical position error 1σ, m.
    #[serde(skip_serializing_if = "is_zero")]
    pub station_vertical_m: f64,
    /// Ranges per pass (0: on the range grid): with 2, one at the first
    /// and one at the last scheduled epoch of each pass, a pass being a
    /// run of visible epochs of the range-rate grid.
    #[serde(skip_serializing_if = "is_zero_count")]
    pub ranges_per_pass: u32,
    /// One pass in every span of this many days from each arc's start
    /// (0: every visible epoch is tracked).
    #[serde(skip_serializing_if = "is_zero")]
    pub pass_every_d: f64,
    /// A kept pass's length at most, hours (0: the whole visibility).
    #[serde(skip_serializing_if = "is_zero")]
    pub pass_hours: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_zero_count(v: &u32) -> bool {
    *v == 0
}

impl Default for TrackingSettings {
    fn default() -> Self {
        TrackingSettings {
            station: Station::malargue(),
            ground: true,
            elevation_mask_deg: 15.0,
            sun_exclusion_deg: 0.5,
            range_step_min: 60.0,
            range_sigma_m: 130.0,
            range_rate_step_min: 20.0,
            range_rate_sigma_mmps: 0.2,
            range_bias_m: 0.0,
            range_rate_bias_mmps: 0.0,
            optical_step_min: 0.0,
            optical_sigma_urad: 10.0,
            outlier_probability: 0.0,
            outlier_sigmas: 20.0,
            station_horizontal_m: 0.0,
            station_vertical_m: 0.0,
            ranges_per_pass: 0,
            pass_every_d: 0.0,
            pass_hours: 0.0,
        }
    }
}

impl TrackingSettings {
    /// Every figure finite and in range; the name of the first that is not.
    pub fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        let s = &self.station;
        let checks: [(&'static str, f64, bool, &'static str); 19] = [
            ("station.latitude_deg", s.latitude_deg, s.latitude_deg.abs() <= 90.0, "must be in [-90, 90]"),
            ("station.longitude_deg", s.longitude_deg, s.longitude_deg.abs() <= 360.0, "must be in [-360, 360]"),
            ("station.height_m", s.height_m, s.height_m.abs() < 1e5, "must be within 100 km of the ellipsoid"),
            ("elevation_mask_deg", self.elevation_mask_deg, (-90.0..90.0).contains(&self.elevation_mask_deg), "must be in [-90, 90)"),
            ("sun_exclusion_deg", self.sun_exclusion_deg, (0.0..180.0).contains(&self.sun_exclusion_deg), "must be in [0, 180)"),
            ("range_step_min", self.range_step_min, self.range_step_min > 0.0, "must be > 0"),
            ("range_sigma_m", self.range_sigma_m, self.range_sigma_m > 0.0, "must be > 0"),
            ("range_rate_step_min", self.range_rate_step_min, self.range_rate_step_min > 0.0, "must be > 0"),
            ("range_rate_sigma_mmps", self.range_rate_sigma_mmps, self.range_rate_sigma_mmps > 0.0, "must be > 0"),
            ("range_bias_m", self.range_bias_m, self.range_bias_m >= 0.0, "must be ≥ 0"),
            ("range_rate_bias_mmps", self.range_rate_bias_mmps, self.range_rate_bias_mmps >= 0.0, "must be ≥ 0"),
            ("optical_step_min", self.optical_step_min, self.optical_step_min >= 0.0, "must be ≥ 0 (0: off)"),
            ("optical_sigma_urad", self.optical_sigma_urad, self.optical_sigma_urad > 0.0, "must be > 0"),
            ("outlier_probability", self.outlier_probability, (0.0..=1.0).contains(&self.outlier_probability), "must be in [0, 1]"),
            ("station_horizontal_m", self.station_horizontal_m, self.station_horizontal_m >= 0.0, "must be ≥ 0"),
            ("station_vertical_m", self.station_vertical_m, self.station_vertical_m >= 0.0, "must be ≥ 0"),
            ("pass_every_d", self.pass_every_d, self.pass_every_d >= 0.0, "must be ≥ 0 (0: every visible epoch)"),
            ("pass_hours", self.pass_hours, self.pass_hours >= 0.0, "must be ≥ 0 (0: the whole visibility)"),
            (
                "ranges_per_pass",
                f64::from(self.ranges_per_pass),
                matches!(self.ranges_per_pass, 0 | 2),
                "must be 0 (the range grid) or 2 (a pass's first and last epochs)",
            ),
        ];
        for (name, v, ok, why) in checks {
            if !(v.is_finite() && ok) {
                return Err((name, v, why));
            }
        }
        if !(self.outlier_sigmas.is_finite() && self.outlier_sigmas > 0.0) {
            return Err(("outlier_sigmas", self.outlier_sigmas, "must be > 0"));
        }
        if (self.pass_every_d > 0.0 || self.ranges_per_pass > 0) && self.optical_step_min > 0.0 {
            return Err((
                "pass_every_d",
                self.pass_every_d,
                "passes (pass_every_d, ranges_per_pass) select ground epochs only: turn the camera (optical_step_min) off",
            ));
        }
        if !self.ground && self.optical_step_min == 0.0 {
            return Err(("ground", 0.0, "no measurement at all: turn ground tracking or the camera (optical_step_min) on"));
        }
        Ok(())
    }

    /// 1σ of each observable in filter units (km, km/s, rad).
    pub fn sigma(&self, kind: Observable) -> f64 {
        match kind {
            Observable::Range => self.range_sigma_m * 1e-3,
            Observable::RangeRate => self.range_rate_sigma_mmps * 1e-6,
            Observable::RightAscension | Observable::Declination => self.optical_sigma_urad * 1e-6,
        }
    }
}

/// The geometry of the spacecraft from the station.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Elevation above the station's horizon (ellipsoid normal), degrees.
    pub elevation_deg: f64,
    /// Sun–Earth–probe angle, degrees.
    pub sun_earth_probe_deg: f64,
    /// The station's state on ICRF axes, Jupiter-centred, km and km/s.
    pub station: [f64; 6],
}

/// The station's view of `x` (Jupiter-centred) at `epoch`.
pub fn geometry(eph: &dyn Ephemeris, station: &Station, epoch: Epoch, x: &[f64; 6]) -> Result<Geometry, EphemerisError> {
    let earth = eph.state(Body::Earth, epoch)?;
    let sun = eph.state(Body::Sun, epoch)?;
    let (g, up) = station.geocentric_state(epoch);
    let st: [f64; 6] = core::array::from_fn(|k| earth[k] + g[k]);
    let los = [x[0] - st[0], x[1] - st[1], x[2] - st[2]];
    let elevation_deg = (dot(&los, &up) / norm(&los)).clamp(-1.0, 1.0).asin().to_degrees();
    let to_sun = [sun[0] - earth[0], sun[1] - earth[1], sun[2] - earth[2]];
    let to_probe = [x[0] - earth[0], x[1] - earth[1], x[2] - earth[2]];
    let sep = (dot(&to_sun, &to_probe) / (norm(&to_sun) * norm(&to_probe))).clamp(-1.0, 1.0).acos().to_degrees();
    Ok(Geometry { elevation_deg, sun_earth_probe_deg: sep, station: st })
}

impl Geometry {
    /// Above the mask and outside the Sun exclusion.
    pub fn visible(&self, s: &TrackingSettings) -> bool {
        self.elevation_deg >= s.elevation_mask_deg && self.sun_earth_probe_deg >= s.sun_exclusion_deg
    }
}

/// What is planned at a scheduled epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Planned {
    /// Two-way range.
    pub range: bool,
    /// Two-way range-rate.
    pub range_rate: bool,
    /// Camera right ascension and declination of the moon.
    pub optical: bool,
}

/// One scheduled epoch of an OD arc.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Slot {
    /// Epoch.
    pub epoch: Epoch,
    /// The arc (TCM index).
    pub arc: usize,
    /// What is measured.
    pub planned: Planned,
    /// The body the camera looks at.
    pub moon: Body,
}

impl Slot {
    /// Measurements at this slot, in a fixed order.
    pub fn kinds(&self) -> impl Iterator<Item = Observable> + '_ {
        let p = self.planned;
        [
            (p.range, Observable::Range),
            (p.range_rate, Observable::RangeRate),
            (p.optical, Observable::RightAscension),
            (p.optical, Observable::Declination),
        ]
        .into_iter()
        .filter_map(|(on, k)| on.then_some(k))
    }
}

/// The tracking schedule of a tour: every planned measurement epoch.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Schedule {
    /// Slots in time order.
    pub slots: Vec<Slot>,
}

impl Schedule {
    /// The candidate epochs of the arcs `(od_start, od_end, moon)`: the
    /// range, range-rate and camera grids from each arc start, strictly
    /// before its end.
    pub fn candidates(s: &TrackingSettings, arcs: &[(Epoch, Epoch, Body)]) -> Vec<Slot> {
        let mut out = Vec::new();
        let steps = [
            if s.ground { s.range_step_min * 60.0 } else { 0.0 },
            if s.ground { s.range_rate_step_min * 60.0 } else { 0.0 },
            s.optical_step_min * 60.0,
        ];
        for (arc, &(a, b, moon)) in arcs.iter().enumerate() {
            let mut ts: Vec<f64> = Vec::new();
            for step in steps.into_iter().filter(|&d| d > 0.0) {
                let n = ((b.0 - a.0) / step).ceil() as u64;
                ts.extend((0..n).map(|j| a.0 + j as f64 * step).filter(|&t| t < b.0));
            }
            ts.sort_by(f64::total_cmp);
            ts.dedup();
            let on_grid = |t: f64, step: f64| step > 0.0 && ((t - a.0) / step - ((t - a.0) / step).round()).abs() < 1e-9;
            for t in ts {
                let planned = Planned { range: on_grid(t, steps[0]), range_rate: on_grid(t, steps[1]), optical: on_grid(t, steps[2]) };
                out.push(Slot { epoch: Epoch(t), arc, planned, moon });
            }
        }
        out
    }

    /// Keep the candidates at which the nominal `states` (one per
    /// candidate) is visible from the station; the camera needs no station.
    pub fn along(
        s: &TrackingSettings,
        eph: &dyn Ephemeris,
        candidates: Vec<Slot>,
        states: &[[f64; 6]],
    ) -> Result<Schedule, EphemerisError> {
        let mut slots = Vec::new();
        for (mut slot, x) in candidates.into_iter().zip(states) {
            if (slot.planned.range || slot.planned.range_rate) && !geometry(eph, &s.station, slot.epoch, x)?.visible(s) {
                slot.planned.range = false;
                slot.planned.range_rate = false;
            }
            if slot.kinds().next().is_some() {
                slots.push(slot);
            }
        }
        if s.pass_every_d > 0.0 || s.ranges_per_pass == 2 {
            slots = Schedule::in_passes(s, slots);
        }
        Ok(Schedule { slots })
    }

    /// The station's passes among visible `slots` (runs of range-rate
    /// epochs no more than 1.5 steps apart, within one arc): with
    /// `pass_every_d`, the first pass of each span of that many days from
    /// the arc's first epoch, cut to `pass_hours` from its start; with
    /// `ranges_per_pass = 2`, a range at each kept pass's first and last
    /// epochs only.
    fn in_passes(s: &TrackingSettings, slots: Vec<Slot>) -> Vec<Slot> {
        let gap = 1.5 * s.range_rate_step_min * 60.0;
        let mut passes: Vec<Vec<Slot>> = Vec::new();
        for slot in slots.into_iter().filter(|sl| sl.planned.range_rate) {
            match passes.last_mut() {
                Some(p) if p.last().is_some_and(|l| l.arc == slot.arc && slot.epoch.0 - l.epoch.0 <= gap) => p.push(slot),
                _ => passes.push(vec![slot]),
            }
        }
        let mut kept: Vec<Vec<Slot>> = Vec::new();
        let (mut arc, mut arc_start, mut span) = (usize::MAX, 0.0, -1.0f64);
        for mut p in passes {
            let start = p[0].epoch.0;
            if p[0].arc != arc {
                (arc, arc_start, span) = (p[0].arc, start, -1.0);
            }
            if s.pass_every_d > 0.0 {
                let this = ((start - arc_start) / (s.pass_every_d * 86_400.0)).floor();
                if this <= span {
                    continue;
                }
                span = this;
                if s.pass_hours > 0.0 {
                    p.retain(|sl| sl.epoch.0 - start < s.pass_hours * 3600.0);
                }
            }
            kept.push(p);
        }
        for p in kept.iter_mut() {
            let n = p.len();
            if s.ranges_per_pass == 2 {
                for (i, sl) in p.iter_mut().enumerate() {
                    sl.planned.range = i == 0 || i + 1 == n;
                }
            }
        }
        kept.into_iter().flatten().collect()
    }

    /// Measurements per slot at most.
    pub const PER_SLOT: usize = 4;
}

/// A sample's tracking errors: biases drawn once, then for every
/// scheduled measurement a noise deviate and an outlier draw, in schedule
/// order, whether or not the truth turns out visible (so that every law
/// sees the same numbers).
pub struct TrackingNoise {
    stream: Stream,
    range_bias_km: f64,
    range_rate_bias_kms: f64,
    /// The station the truth is measured from, when it is not the
    /// nominal's (drawn from its own stream, so that the other draws are
    /// the same with or without it).
    station: Option<Station>,
}

/// A measurement the simulator made, and whether it was planted as an
/// outlier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Made {
    /// The measurement, as the flight software receives it.
    pub measurement: Measurement,
    /// Planted outlier.
    pub outlier: bool,
}

impl TrackingNoise {
    /// The tracking stream of sample `index` of campaign `seed` (its own
    /// stream, apart from the sample's other draws).
    pub fn new(s: &TrackingSettings, seed: u64, index: u64) -> TrackingNoise {
        let mut stream = Stream::new(seed ^ 0x7472_6163_6b69_6e67, index); // "tracking"
        let range_bias_km = s.range_bias_m * 1e-3 * stream.normal();
        let range_rate_bias_kms = s.range_rate_bias_mmps * 1e-6 * stream.normal();
        let station = (s.station_horizontal_m > 0.0 || s.station_vertical_m > 0.0).then(|| {
            let mut st = Stream::new(seed ^ 0x7374_6174_696f_6e00, index); // "station"
            let (e, n, u) = (st.normal(), st.normal(), st.normal());
            s.station.moved(s.station_horizontal_m * e, s.station_horizontal_m * n, s.station_vertical_m * u)
        });
        TrackingNoise { stream, range_bias_km, range_rate_bias_kms, station }
    }

    /// The measurements of `slot` of the truth `x` (Jupiter-centred).
    pub fn measure(
        &mut self,
        s: &TrackingSettings,
        eph: &dyn Ephemeris,
        slot: &Slot,
        x: &[f64; 6],
    ) -> Result<heapless::Vec<Made, { Schedule::PER_SLOT }>, EphemerisError> {
        let mut out = heapless::Vec::new();
        // The observer the filter is told (the nominal station) and the one
        // the truth is measured from.
        let ground = if slot.planned.range || slot.planned.range_rate {
            let g = geometry(eph, &s.station, slot.epoch, x)?;
            match &self.station {
                Some(moved) if g.visible(s) => Some((g.station, geometry(eph, moved, slot.epoch, x)?.station)),
                _ => g.visible(s).then_some((g.station, g.station)),
            }
        } else {
            None
        };
        let moon = if slot.planned.optical { Some(eph.state(slot.moon, slot.epoch)?) } else { None };
        for kind in slot.kinds() {
            let (z, u) = (self.stream.normal(), self.stream.uniform());
            let (observer, bias) = match kind {
                Observable::Range => (ground, self.range_bias_km),
                Observable::RangeRate => (ground, self.range_rate_bias_kms),
                Observable::RightAscension | Observable::Declination => (moon.map(|m| (m, m)), 0.0),
            };
            let Some((o, truth)) = observer else { continue };
            let obs = Observer { r: [o[0], o[1], o[2]], v: [o[3], o[4], o[5]] };
            let from = Observer { r: [truth[0], truth[1], truth[2]], v: [truth[3], truth[4], truth[5]] };
            let Ok((h, _)) = kind.model(x, &from) else { continue };
            let sigma = s.sigma(kind);
            let outlier = u < s.outlier_probability;
            let spike = if outlier { s.outlier_sigmas * sigma * z.signum() } else { 0.0 };
            let mut value = h + bias + sigma * z + spike;
            if kind == Observable::RightAscension {
                value = value.rem_euclid(2.0 * core::f64::consts::PI);
            }
            let _ = out.push(Made { measurement: Measurement { epoch: slot.epoch, kind, value, sigma, observer: obs }, outlier });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ten days of a visibility from 02:00 to 11:00 every day on a
    /// 10-minute grid: one pass kept in each 7 days (days 0 and 7), cut to
    /// its first 4 hours (24 epochs), ranged at its first and last epochs.
    #[test]
    fn a_pass_a_week_cut_to_four_hours_ranged_twice() {
        let s = TrackingSettings {
            range_rate_step_min: 10.0,
            ranges_per_pass: 2,
            pass_every_d: 7.0,
            pass_hours: 4.0,
            ..TrackingSettings::default()
        };
        let planned = Planned { range: true, range_rate: true, optical: false };
        let slots: Vec<Slot> = (0..10)
            .flat_map(|d| (12..66).map(move |j| Epoch(d as f64 * 86_400.0 + j as f64 * 600.0)))
            .map(|epoch| Slot { epoch, arc: 0, planned, moon: Body::Europa })
            .collect();
        let kept = Schedule::in_passes(&s, slots);
        assert_eq!(kept.len(), 48);
        let days: Vec<f64> = kept.iter().map(|k| (k.epoch.0 / 86_400.0).floor()).collect();
        assert!(days[..24].iter().all(|&d| d == 0.0) && days[24..].iter().all(|&d| d == 7.0), "{days:?}");
        let ranged: Vec<usize> = (0..kept.len()).filter(|&i| kept[i].planned.range).collect();
        assert_eq!(ranged, [0, 23, 24, 47]);
        assert!(kept.iter().all(|k| k.planned.range_rate));
    }

    /// A metre east, north and up moves the station's Earth-fixed position
    /// by a metre in each local direction (to the sphere's 0.3 %).
    #[test]
    fn a_moved_station_is_moved_by_its_metres() {
        let st = Station::new_norcia();
        let a = st.fixed_position_km();
        for (d, axis) in [([1.0, 0.0, 0.0], 0), ([0.0, 1.0, 0.0], 1), ([0.0, 0.0, 1.0], 2)] {
            let b = st.moved(d[0], d[1], d[2]).fixed_position_km();
            let moved_m = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt() * 1e3;
            assert!((moved_m - 1.0).abs() < 4e-3, "axis {axis}: {moved_m} m");
        }
    }
}
