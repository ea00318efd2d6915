//! The embedded ephemeris against another one (a kernel) over a tour's
//! phase, and what the difference does: to the bodies themselves, to the
//! Sun's pull on the spacecraft, to a propagation of the phase, and to the
//! station's range and range-rate.
//!
//! The Sun's pull is its third-body acceleration relative to Jupiter,
//! `a = μ☉ ((r☉ − r)/|r☉ − r|³ − r☉/|r☉|³)`, at the nominal's states.
//! The station's observables are geometric, `ρ = |r − r_st|`,
//! `ρ̇ = (r − r_st)·(v − v_st)/ρ`, with the station on the Earth of each
//! ephemeris ([`crate::navigation::tracking::geometry`]).

use crate::navigation::tracking::{geometry, TrackingSettings};
use crate::physics::body::{Body, MOONS};
use crate::physics::ephemeris::{Ephemeris, DAY_S};
use crate::physics::propagate::Propagator;
use crate::physics::time::iso_tdb;
use crate::physics::vec3::{cross, dot, norm, sub};
use crate::tour::nominal::Nominal;
use crate::tour::uplink::NominalFlow;
use guidance_core::Epoch;
use serde::Serialize;

/// Step of the comparison grid, s.
pub const STEP_S: f64 = 6.0 * 3600.0;

/// One body's difference over the phase.
#[derive(Debug, Clone, Serialize)]
pub struct BodyDifference {
    /// The body.
    pub body: String,
    /// Largest position difference, km.
    pub max_km: f64,
    /// RMS position difference, km.
    pub rms_km: f64,
    /// Largest angle between the two directions seen from Jupiter, arcsec.
    pub max_angle_arcsec: f64,
    /// Largest velocity difference, m/s.
    pub max_mps: f64,
}

/// The propagation of the phase on each ephemeris.
#[derive(Debug, Clone, Serialize)]
pub struct PropagationDifference {
    /// Leg by leg from the nominal's periapses (no flyby amplifies the
    /// difference): the largest position difference on any leg, km.
    pub legs_max_km: f64,
    /// The first leg, to the first C/A (no flyby crossed), km at its end.
    pub first_leg_km: f64,
    /// One propagation of the whole phase from the start state, with the
    /// deterministic maneuver: the position difference at each C/A and at
    /// the end, km.
    pub whole_phase_km: Vec<(String, f64)>,
}

/// The comparison.
#[derive(Debug, Clone, Serialize)]
pub struct EphemerisComparison {
    /// The reference, as it describes itself.
    pub reference: String,
    /// The compared ephemeris.
    pub compared: String,
    /// First and last epoch, ISO TDB.
    pub span_tdb: (String, String),
    /// Grid points.
    pub points: usize,
    /// Per body.
    pub bodies: Vec<BodyDifference>,
    /// The Sun's third-body acceleration along the nominal: its largest
    /// size and the largest difference, km/s².
    pub sun_acceleration_max_kms2: f64,
    /// Largest difference of it, km/s².
    pub sun_acceleration_difference_max_kms2: f64,
    /// The propagations.
    pub propagation: PropagationDifference,
    /// Largest range difference from the station, m.
    pub range_difference_max_m: f64,
    /// Largest range-rate difference, mm/s.
    pub range_rate_difference_max_mmps: f64,
    /// The station's noise 1σ: range m, range-rate mm/s.
    pub noise_sigma: (f64, f64),
}

/// Why a comparison failed.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// An ephemeris or propagation failed.
    #[error("{0}")]
    Failed(String),
}

fn failed(e: impl std::fmt::Display) -> CompareError {
    CompareError::Failed(e.to_string())
}

/// The Sun's third-body acceleration on `r`, km/s².
fn sun_pull(sun: &[f64; 3], r: &[f64; 3]) -> [f64; 3] {
    let mu = Body::Sun.mu_km3_s2();
    let d = sub(sun, r);
    let (d3, s3) = (norm(&d).powi(3), norm(sun).powi(3));
    core::array::from_fn(|k| mu * (d[k] / d3 - sun[k] / s3))
}

fn position_difference(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    norm(&sub(&[a[0], a[1], a[2]], &[b[0], b[1], b[2]]))
}

/// Compare `other` with `reference` over the phase of `nominal`.
pub fn compare(nominal: &Nominal, reference: &dyn Ephemeris, other: &dyn Ephemeris) -> Result<EphemerisComparison, CompareError> {
    let (t0, t1) = (nominal.spec.start.0, nominal.spec.end.0);
    let n = ((t1 - t0) / STEP_S).floor() as usize + 1;
    let grid: Vec<Epoch> = (0..n).map(|k| Epoch(t0 + k as f64 * STEP_S)).collect();
    let mut bodies = Vec::new();
    for body in [Body::Sun, Body::Earth].into_iter().chain(MOONS) {
        let (mut max_km, mut sq, mut max_angle, mut max_mps) = (0.0f64, 0.0, 0.0f64, 0.0f64);
        for &t in &grid {
            let (a, b) = (reference.state(body, t).map_err(failed)?, other.state(body, t).map_err(failed)?);
            let d = position_difference(&a, &b);
            let (ra, rb) = ([a[0], a[1], a[2]], [b[0], b[1], b[2]]);
            // atan2(|a × b|, a·b): acos would lose the small angles.
            let angle = norm(&cross(&ra, &rb)).atan2(dot(&ra, &rb));
            max_km = max_km.max(d);
            sq += d * d;
            max_angle = max_angle.max(angle);
            max_mps = max_mps.max(1e3 * norm(&sub(&[a[3], a[4], a[5]], &[b[3], b[4], b[5]])));
        }
        bodies.push(BodyDifference {
            body: body.name().into(),
            max_km,
            rms_km: (sq / n as f64).sqrt(),
            max_angle_arcsec: max_angle.to_degrees() * 3600.0,
            max_mps,
        });
    }
    // Along the nominal, leg by leg, on each ephemeris.
    let along = |eph: &dyn Ephemeris| NominalFlow::new(nominal, eph).and_then(|f| f.states(&grid)).map_err(failed);
    let (xa, xb) = (along(reference)?, along(other)?);
    let (mut a_max, mut da_max, mut legs_max, mut rho_max, mut rhodot_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let station = TrackingSettings::default().station;
    for ((&t, a), b) in grid.iter().zip(&xa).zip(&xb) {
        let r = [a[0], a[1], a[2]];
        let (sa, sb) = (reference.position(Body::Sun, t).map_err(failed)?, other.position(Body::Sun, t).map_err(failed)?);
        let (pa, pb) = (sun_pull(&sa, &r), sun_pull(&sb, &r));
        a_max = a_max.max(norm(&pa));
        da_max = da_max.max(norm(&sub(&pa, &pb)));
        legs_max = legs_max.max(position_difference(a, b));
        let (ga, gb) = (geometry(reference, &station, t, a).map_err(failed)?, geometry(other, &station, t, a).map_err(failed)?);
        let observe = |st: &[f64; 6]| {
            let d = [a[0] - st[0], a[1] - st[1], a[2] - st[2]];
            let w = [a[3] - st[3], a[4] - st[4], a[5] - st[5]];
            let rho = norm(&d);
            (rho, dot(&d, &w) / rho)
        };
        let ((ra, va), (rb, vb)) = (observe(&ga.station), observe(&gb.station));
        rho_max = rho_max.max(1e3 * (ra - rb).abs());
        rhodot_max = rhodot_max.max(1e6 * (va - vb).abs());
    }
    let first = nominal.events.first().map_or(nominal.spec.end, |e| e.epoch);
    let first_leg = |eph: &dyn Ephemeris| NominalFlow::new(nominal, eph).and_then(|f| f.states(&[first])).map_err(failed);
    let first_leg_km = position_difference(
        first_leg(reference)?.first().ok_or_else(|| failed("no first leg"))?,
        first_leg(other)?.first().ok_or_else(|| failed("no first leg"))?,
    );
    // One propagation through every flyby: what the difference grows to.
    let mut stops: Vec<(String, Epoch)> = nominal.events.iter().map(|e| (e.label.clone(), e.epoch)).collect();
    stops.push(("end".into(), nominal.spec.end));
    let epochs: Vec<Epoch> = stops.iter().map(|s| s.1).collect();
    let whole = |eph: &dyn Ephemeris| {
        let p = Propagator { dynamics: crate::physics::dynamics::Dynamics::new(eph, nominal.forces), tol: nominal.tolerances };
        p.propagate(nominal.spec.start, &nominal.start_state, &epochs, &nominal.maneuvers, &[], false).map_err(failed)
    };
    let (wa, wb) = (whole(reference)?, whole(other)?);
    let whole_phase_km = stops
        .iter()
        .zip(wa.samples.iter().zip(&wb.samples))
        .map(|((l, _), (a, b))| (l.clone(), position_difference(&a.state, &b.state)))
        .collect();
    Ok(EphemerisComparison {
        reference: reference.describe(),
        compared: other.describe(),
        span_tdb: (iso_tdb(Epoch(t0)), iso_tdb(grid.last().copied().unwrap_or(Epoch(t0)))),
        points: n,
        bodies,
        sun_acceleration_max_kms2: a_max,
        sun_acceleration_difference_max_kms2: da_max,
        propagation: PropagationDifference { legs_max_km: legs_max, first_leg_km, whole_phase_km },
        range_difference_max_m: rho_max,
        range_rate_difference_max_mmps: rhodot_max,
        noise_sigma: {
            let t = TrackingSettings::default();
            (t.range_sigma_m, t.range_rate_sigma_mmps)
        },
    })
}

impl EphemerisComparison {
    /// The comparison as a plain-text table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} against {}\nover {} .. {} ({} points, {:.0} h apart)\n\n{:<9} {:>14} {:>14} {:>14} {:>12}\n",
            self.compared,
            self.reference,
            self.span_tdb.0,
            self.span_tdb.1,
            self.points,
            STEP_S / 3600.0,
            "body",
            "max Δr km",
            "rms Δr km",
            "max angle ″",
            "max Δv m/s"
        );
        for b in &self.bodies {
            s += &format!("{:<9} {:>14.3} {:>14.3} {:>14.3} {:>12.4}\n", b.body, b.max_km, b.rms_km, b.max_angle_arcsec, b.max_mps);
        }
        let p = &self.propagation;
        s += &format!(
            "\nthe Sun's pull on the spacecraft along the nominal: up to {:.3e} km/s², differing by up to {:.3e} km/s² ({:.2e} of it)\n",
            self.sun_acceleration_max_kms2,
            self.sun_acceleration_difference_max_kms2,
            self.sun_acceleration_difference_max_kms2 / self.sun_acceleration_max_kms2
        );
        s += &format!(
            "propagation, leg by leg from the nominal's periapses: up to {:.4} km apart; at the first C/A (no flyby crossed): {:.4} km\n",
            p.legs_max_km, p.first_leg_km
        );
        s += &format!(
            "propagation of the whole phase ({:.0} days) from the start state: {}\n",
            (self.points.saturating_sub(1)) as f64 * STEP_S / DAY_S,
            p.whole_phase_km.iter().map(|(l, d)| format!("{l} {d:.3} km")).collect::<Vec<_>>().join(", ")
        );
        s += &format!(
            "station range: up to {:.4e} m apart (noise 1σ {} m); range-rate: up to {:.4e} mm/s (noise 1σ {} mm/s)\n",
            self.range_difference_max_m, self.noise_sigma.0, self.range_rate_difference_max_mmps, self.noise_sigma.1
        );
        s
    }
}
