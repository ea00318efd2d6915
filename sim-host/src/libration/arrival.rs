//! The halo-arrival event: where a trajectory comes closest to the
//! quasi-halo, both taken at the same epoch (docs/METHODS.md §9.6).
//!
//! The distance `ρ(t) = ‖r(t) − r_q(t)‖` to the quasi-halo's state at the
//! same epoch has its minima where
//!
//! `g(t) = (r − r_q)·(v − v_q) = ½ dρ²/dt`
//!
//! crosses zero from below, the flyby event's function
//! ([`crate::physics::propagate`]) with the moving target in place of a
//! body. The arrival over a window is the least `ρ` there: a root of `g`
//! found by the Illinois method on the two trajectories' dense outputs, or
//! an end of the window when `ρ` falls (or rises) across all of it.
//!
//! The quasi-halo is held over the window as its integrator's dense
//! output ([`HaloTrack`]), each segment flown from its node as
//! [`QuasiHalo::state_at`] flies it, so that the many evaluations a root
//! asks for cost no integration.

use crate::libration::flow::{flow_observed, FlowError};
use crate::libration::quasi_halo::QuasiHalo;
use crate::physics::dop853::{Control, DenseStep};
use crate::physics::earth_moon::EarthMoonDynamics;
use crate::physics::propagate::illinois;
use crate::physics::time::iso_tdb;
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// Why no arrival was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArrivalError {
    /// The window is empty, not finite or outside the quasi-halo's nodes.
    #[error("the arrival window from {from} to {to} is not inside the quasi-halo's nodes ({nodes})")]
    Window {
        /// Its start, ISO TDB.
        from: String,
        /// Its end, ISO TDB.
        to: String,
        /// The nodes' span.
        nodes: String,
    },
    /// The trajectory starts after the window ends.
    #[error("the trajectory starts at {start}, after the arrival window ends")]
    Late {
        /// Its start, ISO TDB.
        start: String,
    },
    /// The quasi-halo or the trajectory could not be flown.
    #[error("{what}: {error}")]
    Flow {
        /// Which.
        what: &'static str,
        /// Why.
        error: FlowError,
    },
}

/// The quasi-halo over a window, as dense output.
#[derive(Debug, Clone)]
pub struct HaloTrack {
    steps: Vec<DenseStep<6>>,
    from: Epoch,
    to: Epoch,
}

impl HaloTrack {
    /// The quasi-halo `quasi` over `[from, to]`, in `dynamics` (the model
    /// it was corrected in).
    pub fn new(dynamics: &EarthMoonDynamics, quasi: &QuasiHalo, from: Epoch, to: Epoch) -> Result<HaloTrack, ArrivalError> {
        let nodes = &quasi.nodes;
        let bad = || ArrivalError::Window {
            from: iso_tdb(from),
            to: iso_tdb(to),
            nodes: match (nodes.first(), nodes.last()) {
                (Some(a), Some(b)) => format!("{} to {}", iso_tdb(a.epoch), iso_tdb(b.epoch)),
                _ => "none".into(),
            },
        };
        let inside = |t: Epoch| nodes.first().is_some_and(|a| a.epoch.0 <= t.0) && nodes.last().is_some_and(|b| t.0 <= b.epoch.0);
        if !(from.is_finite() && to.is_finite() && from.0 < to.0 && inside(from) && inside(to)) {
            return Err(bad());
        }
        let mut steps = Vec::new();
        for pair in nodes.windows(2) {
            let [a, b] = pair else { continue };
            if b.epoch.0 <= from.0 || a.epoch.0 >= to.0 {
                continue;
            }
            flow_observed(dynamics, a.epoch, &a.state, b.epoch, |d| {
                if d.t_end() > from.0 && d.t < to.0 {
                    steps.push(d.clone());
                }
                Control::Continue
            })
            .map_err(|error| ArrivalError::Flow { what: "the quasi-halo", error })?;
        }
        Ok(HaloTrack { steps, from, to })
    }

    /// The window held.
    pub fn window(&self) -> (Epoch, Epoch) {
        (self.from, self.to)
    }

    /// The quasi-halo's state at `t`, inside the window.
    pub fn state_at(&self, t: f64) -> Option<[f64; 6]> {
        if !(self.from.0 <= t && t <= self.to.0) {
            return None;
        }
        let k = self.steps.partition_point(|d| d.t_end() < t);
        self.steps.get(k).map(|d| d.state_at(t))
    }
}

/// A trajectory's arrival on the quasi-halo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HaloArrival {
    /// The epoch of least distance.
    pub epoch: Epoch,
    /// The distance then, km.
    pub distance_km: f64,
    /// The trajectory's state less the quasi-halo's then, km and km/s.
    pub relative: [f64; 6],
}

/// `(g, ρ, x − x_q)` of the state `x` at `t` against `track`.
fn against(track: &HaloTrack, t: f64, x: &[f64; 6]) -> Option<(f64, f64, [f64; 6])> {
    let q = track.state_at(t)?;
    let d: [f64; 6] = core::array::from_fn(|i| x[i] - q[i]);
    let g = d[0] * d[3] + d[1] * d[4] + d[2] * d[5];
    Some((g, (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(), d))
}

/// The arrival on `track` of the trajectory from `x0` at `t0` (before or
/// inside the window), flown in `dynamics` to the window's end: the least
/// distance to the quasi-halo over the window (module documentation).
pub fn halo_arrival(dynamics: &EarthMoonDynamics, track: &HaloTrack, t0: Epoch, x0: &[f64; 6]) -> Result<HaloArrival, ArrivalError> {
    let (from, to) = track.window();
    if t0.0 >= to.0 || !t0.is_finite() {
        return Err(ArrivalError::Late { start: iso_tdb(t0) });
    }
    let mut best: Option<HaloArrival> = None;
    let mut keep = |t: f64, rho: f64, rel: [f64; 6]| {
        if best.is_none_or(|b| rho < b.distance_km) {
            best = Some(HaloArrival { epoch: Epoch(t), distance_km: rho, relative: rel });
        }
    };
    let last = flow_observed(dynamics, t0, x0, to, |d| {
        let (a, b) = (d.t.max(from.0), d.t_end().min(to.0));
        if a > b {
            return Control::Continue;
        }
        let (Some((ga, ra, da)), Some((gb, rb, db))) = (against(track, a, &d.state_at(a)), against(track, b, &d.state_at(b))) else {
            return Control::Continue;
        };
        keep(a, ra, da);
        keep(b, rb, db);
        if ga < 0.0 && gb >= 0.0 {
            let g = |t: f64| against(track, t, &d.state_at(t)).map(|v| v.0).ok_or(());
            if let Ok(tc) = illinois(g, a, ga, b, gb, 1e-3) {
                if let Some((_, rc, dc)) = against(track, tc, &d.state_at(tc)) {
                    keep(tc, rc, dc);
                }
            }
        }
        Control::Continue
    })
    .map_err(|error| ArrivalError::Flow { what: "the trajectory", error })?;
    // A start at the window's end has no step inside it.
    if let Some((_, rho, rel)) = against(track, to.0, &last) {
        keep(to.0, rho, rel);
    }
    best.ok_or(ArrivalError::Late { start: iso_tdb(t0) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::libration::halo::{halo_with_jacobi, Branch};
    use crate::libration::quasi_halo::quasi_halo;
    use crate::physics::cr3bp::{Collinear, Cr3bp};
    use crate::physics::earth_moon::{CircularMoon, LunarForces};
    use crate::physics::ephemeris::DAY_S;
    use crate::physics::synodic::{MU, REFERENCE_DISTANCE_KM};

    const MOON: CircularMoon = CircularMoon { distance_km: REFERENCE_DISTANCE_KM, phase_rad: 0.4 };

    /// The halo of C = 3.09 as a quasi-halo on the circular Moon (where it
    /// is the periodic orbit itself) over a month from `t0`.
    fn circular_quasi_halo(dynamics: &EarthMoonDynamics, t0: f64) -> QuasiHalo {
        let sys = Cr3bp { mu: MU };
        let (halo, _) = halo_with_jacobi(&sys, Collinear::L2, Branch::Northern, 3.09).unwrap();
        quasi_halo(dynamics, &sys, &halo, Epoch(t0), Epoch(t0 + 30.0 * DAY_S), 4).unwrap()
    }

    #[test]
    fn the_track_is_the_quasi_halo_flown_from_its_nodes() {
        let dynamics = EarthMoonDynamics { ephemeris: &MOON, forces: LunarForces::EARTH_MOON, srp_km3_s2: 0.0 };
        let t0 = 7.6e8;
        let q = circular_quasi_halo(&dynamics, t0);
        let track = HaloTrack::new(&dynamics, &q, Epoch(t0 + 5.0 * DAY_S), Epoch(t0 + 12.0 * DAY_S)).unwrap();
        let mut worst = 0.0_f64;
        for k in 0..40 {
            let t = t0 + 5.0 * DAY_S + k as f64 * 0.17 * DAY_S + 101.0;
            let (a, b) = (track.state_at(t).unwrap(), q.state_at(&dynamics, Epoch(t)).unwrap());
            worst = worst.max((0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max));
        }
        // The dense output (order 7) against the integration stopped at t:
        // the same steps but the last, each accurate to 10⁻¹² of 4·10⁵ km.
        eprintln!("track against state_at: {worst:.1e} km");
        assert!(worst < 1e-5, "{worst:e} km");
        assert!(track.state_at(t0 + 4.0 * DAY_S).is_none() && track.state_at(t0 + 12.5 * DAY_S).is_none());
        // A window beyond the nodes is refused by name.
        let e = HaloTrack::new(&dynamics, &q, Epoch(t0 - DAY_S), Epoch(t0 + DAY_S)).unwrap_err().to_string();
        assert!(e.contains("not inside the quasi-halo's nodes"), "{e}");
    }

    #[test]
    fn an_arrival_in_straight_relative_motion_is_found_where_the_closed_form_puts_it() {
        let dynamics = EarthMoonDynamics { ephemeris: &MOON, forces: LunarForces::EARTH_MOON, srp_km3_s2: 0.0 };
        let t0 = 7.6e8;
        let q = circular_quasi_halo(&dynamics, t0);
        let (from, to) = (Epoch(t0 + 8.0 * DAY_S), Epoch(t0 + 10.0 * DAY_S));
        let track = HaloTrack::new(&dynamics, &q, from, to).unwrap();
        // Relative to the halo at t_m: velocity δv (10 m/s), position
        // p − δv s with p ⊥ δv. In straight-line relative motion the least
        // distance is ‖p‖ = 2 km, s = 600 s later.
        let t_m = from.0 + 0.5 * DAY_S;
        let dv = [0.006, -0.008, 0.0];
        let p = [1.6, 1.2, 0.0];
        let s = 600.0;
        let xq = track.state_at(t_m).unwrap();
        let x0: [f64; 6] = core::array::from_fn(|i| if i < 3 { xq[i] + p[i] - dv[i] * s } else { xq[i] + dv[i - 3] });
        let a = halo_arrival(&dynamics, &track, Epoch(t_m), &x0).unwrap();
        // The relative acceleration (the tidal gradient, 3·10⁻¹¹ s⁻², on
        // 6 km) bends the line by ½ a s² ≈ 4·10⁻⁵ km over the 600 s: the
        // distance to 10⁻³ km, the epoch to 0.1 s.
        eprintln!("arrival: {:.2e} km, {:.2e} s from the closed form", a.distance_km - 2.0, a.epoch.0 - t_m - s);
        assert!((a.distance_km - 2.0).abs() < 1e-3, "{} km", a.distance_km);
        assert!((a.epoch.0 - (t_m + s)).abs() < 0.1, "{} s", a.epoch.0 - t_m);
        let rel = a.relative;
        assert!((rel[0] * rel[3] + rel[1] * rel[4] + rel[2] * rel[5]).abs() < 1e-6);
        // Started on the halo itself, the arrival is on it (to the
        // integrator's agreement with the track).
        let on = halo_arrival(&dynamics, &track, Epoch(t_m), &xq).unwrap();
        assert!(on.distance_km < 1e-5, "{} km", on.distance_km);
        // A start after the window is refused.
        assert!(matches!(halo_arrival(&dynamics, &track, Epoch(to.0 + 1.0), &xq), Err(ArrivalError::Late { .. })));
    }
}
