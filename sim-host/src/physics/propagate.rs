//! Spacecraft propagation in the full model: impulsive maneuvers at
//! epochs, states (and the STM) recorded at requested epochs, and closest
//! approaches to bodies located on the dense output.
//!
//! A closest approach to body `b` is a root of
//! `g(t) = (r − r_b)·(v − v_b) = ½ d|r − r_b|²/dt` crossing from negative
//! to positive (a local minimum of the distance) within
//! [`ApproachSpec::max_distance_km`]; it is bracketed by the signs of `g`
//! at the ends of an accepted step and located by the Illinois variant of
//! regula falsi on the step's 7th-order interpolant to 0.1 ms.

use crate::physics::body::{Body, R_JUPITER_KM};
use crate::physics::dop853::{integrate, Control, DenseStep, IntegrationError, Ode, Stats, Tolerances};
use crate::physics::dynamics::Dynamics;
use crate::physics::ephemeris::{BodyState, EphemerisError};
use guidance_core::{Epoch, Stm};
use serde::{Deserialize, Serialize};

/// An impulsive maneuver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Maneuver {
    /// Epoch of the impulse.
    pub epoch: Epoch,
    /// Velocity change, km/s, inertial.
    pub dv_kms: [f64; 3],
}

/// Which closest approaches to look for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ApproachSpec {
    /// The body.
    pub body: Body,
    /// Minima of the distance farther than this are not flybys, km.
    pub max_distance_km: f64,
}

/// A located closest approach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Approach {
    /// The body.
    pub body: Body,
    /// Epoch of the minimum distance.
    pub epoch: Epoch,
    /// Spacecraft state there, Jupiter-centred.
    pub state: [f64; 6],
    /// The body's state there, Jupiter-centred.
    pub body_state: BodyState,
    /// `Φ(t₀, epoch)` from the start of the propagation, when the STM is
    /// integrated (from the step's interpolant, as the state).
    pub stm: Option<Stm>,
}

impl Approach {
    /// State relative to the body.
    pub fn relative(&self) -> [f64; 6] {
        core::array::from_fn(|i| self.state[i] - self.body_state[i])
    }
}

/// A recorded state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Epoch.
    pub epoch: Epoch,
    /// State, km and km/s (after any maneuver at this epoch).
    pub state: [f64; 6],
    /// `Φ(t₀, epoch)` when the STM is integrated.
    pub stm: Option<Stm>,
}

/// The result of a propagation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// States at the requested epochs, in order of travel.
    pub samples: Vec<Sample>,
    /// Closest approaches found, in order of travel.
    pub approaches: Vec<Approach>,
    /// Integrator statistics.
    pub stats: Stats,
}

/// Why a propagation failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PropagationError {
    /// The initial state is not finite.
    #[error("initial state has a non-finite component")]
    NonFiniteState,
    /// A requested epoch lies before the start (or after it, backward).
    #[error("epoch {0} s is not ahead of the start in the direction of travel")]
    EpochBehind(f64),
    /// A maneuver with a non-finite Δv or epoch.
    #[error("maneuver at {0} s has a non-finite component")]
    BadManeuver(f64),
    /// The state is inside Jupiter (below its reference radius) at the
    /// start or at the end of an integration step.
    #[error("the state at {} is inside Jupiter: {distance_km:.1} km from its centre, its radius {radius_km} km", crate::physics::time::iso_tdb(Epoch(*.epoch_s)))]
    InsideJupiter {
        /// When, s TDB past J2000.
        epoch_s: f64,
        /// Its distance from Jupiter's centre, km.
        distance_km: f64,
        /// Jupiter's radius, km.
        radius_km: f64,
    },
    /// The integrator stopped.
    #[error("integration: {0}")]
    Integration(#[from] IntegrationError<EphemerisError>),
    /// An ephemeris lookup failed while locating an event.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] EphemerisError),
}

/// The full-model propagator.
#[derive(Clone, Copy)]
pub struct Propagator<'e> {
    /// Force model.
    pub dynamics: Dynamics<'e>,
    /// Integrator settings.
    pub tol: Tolerances,
}

/// Access to the spacecraft part of an integrated state.
trait Augmented<const N: usize> {
    fn start(x: &[f64; 6]) -> [f64; N];
    fn stm(y: &[f64; N]) -> Option<Stm>;
}

struct Plain;
impl Augmented<6> for Plain {
    fn start(x: &[f64; 6]) -> [f64; 6] {
        *x
    }
    fn stm(_: &[f64; 6]) -> Option<Stm> {
        None
    }
}

struct WithStm;
impl Augmented<42> for WithStm {
    fn start(x: &[f64; 6]) -> [f64; 42] {
        crate::physics::dynamics::with_identity(x)
    }
    fn stm(y: &[f64; 42]) -> Option<Stm> {
        Some(crate::physics::dynamics::stm_of(y))
    }
}

/// [`PropagationError::InsideJupiter`] where `x` at `t` (s TDB past
/// J2000) lies within Jupiter's reference radius.
fn inside_jupiter(t: f64, x: &[f64; 6]) -> Result<(), PropagationError> {
    let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    if r < R_JUPITER_KM {
        return Err(PropagationError::InsideJupiter { epoch_s: t, distance_km: r, radius_km: R_JUPITER_KM });
    }
    Ok(())
}

fn head<const N: usize>(y: &[f64; N]) -> [f64; 6] {
    core::array::from_fn(|i| y[i])
}

impl Propagator<'_> {
    /// Propagate `x0` from `t0` through `stops` (sorted in the direction of
    /// travel; the last one is the end), applying `maneuvers` at their
    /// epochs (undone when travelling backward) and locating `approaches`.
    pub fn propagate(
        &self,
        t0: Epoch,
        x0: &[f64; 6],
        stops: &[Epoch],
        maneuvers: &[Maneuver],
        approaches: &[ApproachSpec],
        with_stm: bool,
    ) -> Result<Trajectory, PropagationError> {
        if with_stm {
            self.run::<42, WithStm>(t0, x0, stops, maneuvers, approaches)
        } else {
            self.run::<6, Plain>(t0, x0, stops, maneuvers, approaches)
        }
    }

    fn run<const N: usize, S: Augmented<N>>(
        &self,
        t0: Epoch,
        x0: &[f64; 6],
        stops: &[Epoch],
        maneuvers: &[Maneuver],
        specs: &[ApproachSpec],
    ) -> Result<Trajectory, PropagationError>
    where
        for<'a> Dynamics<'a>: Ode<N, Error = EphemerisError>,
    {
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(PropagationError::NonFiniteState);
        }
        inside_jupiter(t0.0, x0)?;
        for m in maneuvers {
            if !(m.epoch.is_finite() && m.dv_kms.iter().all(|v| v.is_finite())) {
                return Err(PropagationError::BadManeuver(m.epoch.0));
            }
        }
        let end = stops.last().map_or(t0.0, |e| e.0);
        let dir = if end >= t0.0 { 1.0 } else { -1.0 };
        // Segment ends: the stops and the maneuvers strictly ahead of t0.
        let mut bounds: Vec<f64> = Vec::with_capacity(stops.len() + maneuvers.len());
        let mut prev = t0.0;
        for s in stops {
            if !s.is_finite() || dir * (s.0 - prev) < 0.0 {
                return Err(PropagationError::EpochBehind(s.0));
            }
            prev = s.0;
            bounds.push(s.0);
        }
        bounds.extend(maneuvers.iter().map(|m| m.epoch.0).filter(|&e| dir * (e - t0.0) > 0.0 && dir * (end - e) >= 0.0));
        bounds.sort_by(|a, b| (dir * a).total_cmp(&(dir * b)));
        bounds.dedup();
        let mut y = S::start(x0);
        // A maneuver at t0 itself applies before departure (forward only).
        if dir > 0.0 {
            self.apply(&mut y, t0.0, maneuvers, dir);
        }
        let mut out = Trajectory { samples: Vec::with_capacity(stops.len()), approaches: Vec::new(), stats: Stats::default() };
        let mut t = t0.0;
        for &b in &bounds {
            let mut g_prev: Vec<f64> = specs.iter().map(|s| self.g(s.body, t, &head(&y))).collect::<Result<_, _>>()?;
            let mut failure: Option<EphemerisError> = None;
            let mut impact: Option<PropagationError> = None;
            let (t_end, y_end, stats) = integrate(&self.dynamics, t, &y, b, &self.tol, |d: &DenseStep<N>| {
                if let Err(e) = inside_jupiter(d.t_end(), &head(&d.state_at(d.t_end()))) {
                    impact = Some(e);
                    return Control::Stop;
                }
                for (i, spec) in specs.iter().enumerate() {
                    match self.check_approach::<N, S>(spec, d, g_prev[i]) {
                        Ok((g_end, hit)) => {
                            g_prev[i] = g_end;
                            out.approaches.extend(hit);
                        }
                        Err(e) => {
                            failure = Some(e);
                            return Control::Stop;
                        }
                    }
                }
                Control::Continue
            })?;
            if let Some(e) = failure {
                return Err(e.into());
            }
            if let Some(e) = impact {
                return Err(e);
            }
            out.stats.steps += stats.steps;
            out.stats.rejected += stats.rejected;
            out.stats.evaluations += stats.evaluations;
            t = t_end;
            y = y_end;
            self.apply(&mut y, t, maneuvers, dir);
            if stops.iter().any(|s| s.0 == t) {
                out.samples.push(Sample { epoch: Epoch(t), state: head(&y), stm: S::stm(&y) });
            }
        }
        Ok(out)
    }

    /// Add (forward) or remove (backward) the impulses at epoch `t`.
    fn apply<const N: usize>(&self, y: &mut [f64; N], t: f64, maneuvers: &[Maneuver], dir: f64) {
        for m in maneuvers.iter().filter(|m| m.epoch.0 == t) {
            for k in 0..3 {
                y[3 + k] += dir * m.dv_kms[k];
            }
        }
    }

    /// `g = (r − r_b)·(v − v_b)`.
    fn g(&self, body: Body, t: f64, x: &[f64; 6]) -> Result<f64, EphemerisError> {
        let b = self.dynamics.ephemeris.state(body, Epoch(t))?;
        Ok((0..3).map(|k| (x[k] - b[k]) * (x[3 + k] - b[3 + k])).sum())
    }

    /// The sign of `g` at the step end, and the approach if one lies in
    /// the step.
    fn check_approach<const N: usize, S: Augmented<N>>(
        &self,
        spec: &ApproachSpec,
        d: &DenseStep<N>,
        g0: f64,
    ) -> Result<(f64, Option<Approach>), EphemerisError> {
        let (ta, tb) = (d.t, d.t_end());
        let gb = self.g(spec.body, tb, &head(&d.state_at(tb)))?;
        // A minimum of distance in time order: g goes − → + forward,
        // + → − when the step runs backward.
        let crossing = if d.h > 0.0 { g0 < 0.0 && gb >= 0.0 } else { g0 > 0.0 && gb <= 0.0 };
        if !crossing {
            return Ok((gb, None));
        }
        let f = |t: f64| self.g(spec.body, t, &head(&d.state_at(t)));
        let tc = illinois(f, ta, g0, tb, gb, 1e-4)?;
        let y = d.state_at(tc);
        let x = head(&y);
        let body_state = self.dynamics.ephemeris.state(spec.body, Epoch(tc))?;
        let dist = (0..3).map(|k| (x[k] - body_state[k]).powi(2)).sum::<f64>().sqrt();
        let hit =
            (dist <= spec.max_distance_km).then_some(Approach { body: spec.body, epoch: Epoch(tc), state: x, body_state, stm: S::stm(&y) });
        Ok((gb, hit))
    }
}

/// A root of `f` in `[a, b]` with `f(a) fa < 0`-type bracket, by the
/// Illinois method (Dowell & Jarratt 1971): regula falsi that halves the
/// retained end's value when the same end is kept twice; superlinear and
/// never leaves the bracket. Stops when the bracket is below `tol`.
pub(crate) fn illinois<E>(f: impl Fn(f64) -> Result<f64, E>, mut a: f64, mut fa: f64, mut b: f64, mut fb: f64, tol: f64) -> Result<f64, E> {
    if fa == 0.0 {
        return Ok(a);
    }
    let mut side = 0;
    for _ in 0..200 {
        if (b - a).abs() <= tol || fb == 0.0 {
            break;
        }
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = f(c)?;
        if (fc > 0.0) == (fb > 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
        if fc == 0.0 {
            return Ok(c);
        }
    }
    Ok(if fa.abs() < fb.abs() { a } else { b })
}
