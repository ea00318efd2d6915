//! The nominal tour's design: multiple shooting in the full model
//! (docs/scenarios/juice-europa.md, "Designing the nominal trajectory").
//!
//! Unknowns are the periapsis of every flyby, parameterised in the
//! flyby body's frame so that the altitude (and a latitude target) hold by
//! construction: epoch, latitude, longitude, azimuth and speed of the
//! velocity in the local horizontal plane; plus the deterministic maneuver
//! (three components at a fixed epoch). Each leg is propagated forward
//! from one periapsis and backward from the next to a match point (the
//! mid-epoch, or the maneuver epoch, where the velocity jump is the
//! maneuver); the residuals are the state mismatches. Levenberg–Marquardt
//! steps of minimum norm, `Δu = −Jᵀ(JJᵀ + λI)⁻¹F` on scaled unknowns, with
//! `J` from the legs' STMs, converge from Lambert-arc initial guesses.

use super::nominal::{FlybyReport, Nominal, NOMINAL_FORMAT};
use super::periapsis::{add, body_frame, hyperbola_periapsis, Periapsis};
use super::spec::{approach_specs, FlybySpec, TourSpec};
use crate::physics::body::Body;
use crate::physics::dop853::Tolerances;
use crate::physics::dynamics::{Dynamics, ForceSettings};
use crate::physics::ephemeris::{Ephemeris, EphemerisError, DAY_S};
use crate::physics::propagate::{Approach, ApproachSpec, Maneuver, PropagationError, Propagator};
use crate::physics::vec3::{cross, dot, unit, V3};
use crate::tour::lambert::{lambert, LambertError};
use guidance_core::Epoch;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Why the design failed.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The initial guess has no Lambert arc.
    #[error("initial guess: {0}")]
    Lambert(#[from] LambertError),
    /// A propagation failed.
    #[error("propagation: {0}")]
    Propagation(#[from] PropagationError),
    /// An ephemeris lookup failed.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] EphemerisError),
    /// No convergence.
    #[error("multiple shooting did not converge: residual {residual:e} after {iterations} iterations{worst}")]
    NoConvergence {
        /// Scaled residual norm reached.
        residual: f64,
        /// Iterations done.
        iterations: usize,
        /// The leg that misses most, and by how much (empty when unknown).
        worst: String,
    },
    /// A flyby of the flyby-less leg has no arc to seed its hyperbola.
    #[error("initial guess: flyby {0} has a resonant return (same moon) on both sides, so no Lambert arc to seed it")]
    NoSeed(String),
    /// The converged tour is not the one asked for.
    #[error("{entry}: {why}")]
    Refused {
        /// The flyby or maneuver at fault.
        entry: String,
        /// By how much, against which limit.
        why: String,
    },
}

impl DesignError {
    fn stalled(residual: f64, iterations: usize) -> DesignError {
        DesignError::NoConvergence { residual, iterations, worst: String::new() }
    }
}

/// Scales of the unknowns: epoch (s), angles (rad), speed (km/s), Δv (km/s).
const SCALE_T: f64 = 1e3;
const SCALE_ANGLE: f64 = 1e-2;
const SCALE_SPEED: f64 = 1e-2;
const SCALE_DV: f64 = 1e-3;
/// Scales of the residuals: position (km), velocity (km/s).
const SCALE_POS: f64 = 1e2;
const SCALE_VEL: f64 = 1e-2;

/// Convergence: every scaled residual below 1e-5, i.e. the legs meet to
/// 1 m and 0.1 mm/s (the integrator's own run-to-run noise at the match
/// points, after the flybys' amplification, is of that order).
const TOLERANCE: f64 = 1e-5;

/// Accepted when no step improves further: 5 m and 0.5 mm/s, the run-to-run
/// noise of the legs through the flybys at rtol 1e-12.
const FLOOR: f64 = 5e-5;

/// Levenberg–Marquardt iterations of a shooting at most.
const MAX_ITERATIONS: usize = 40;

/// Integrator steps a half leg of a shooting trial may take (a whole
/// Europa phase takes 426 at rtol 1e-12).
const TRIAL_STEPS: usize = 20_000;

/// Iterations the first start of a design gets before the second is tried.
pub const FIRST_START_ITERATIONS: usize = 15;

/// The designed tour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// The spec it meets.
    pub spec: TourSpec,
    /// Periapsis of every flyby.
    pub periapses: Vec<Periapsis>,
    /// The deterministic maneuvers, km/s (those fixed by the tour too).
    pub maneuvers_kms: Vec<[f64; 3]>,
    /// Iterations of the shooting.
    pub iterations: usize,
    /// Largest scaled residual at the end.
    pub residual: f64,
}

/// The integrator settings of a design: rtol = atol = 1e-12.
pub fn design_tolerances() -> Tolerances {
    Tolerances { rtol: 1e-12, atol: 1e-12, ..Tolerances::default() }
}

/// The multiple-shooting problem.
pub struct Shooting<'e> {
    /// The tour.
    pub spec: TourSpec,
    /// Full-model propagator.
    pub prop: Propagator<'e>,
}

impl<'e> Shooting<'e> {
    /// The problem for `spec` in the full model over `eph`.
    pub fn new(spec: TourSpec, eph: &'e dyn Ephemeris, tol: Tolerances) -> Self {
        Shooting { spec, prop: Propagator { dynamics: Dynamics::new(eph, ForceSettings::FULL), tol } }
    }

    fn eph(&self) -> &dyn Ephemeris {
        self.prop.dynamics.ephemeris
    }

    /// Initial guess: Lambert arcs (Jupiter point mass) between the moons
    /// at the guessed epochs, each flyby's hyperbola built on the v∞ of
    /// its neighbouring arc (a resonant leg, back to the same moon, has
    /// none: its flybys take the other side's), the free maneuvers zero.
    pub fn initial_guess(&self) -> Result<(Vec<Periapsis>, Vec<[f64; 3]>), DesignError> {
        let (vin, vout) = self.lambert_asymptotes()?;
        self.seeded(&vin, &vout, false)
    }

    /// A second guess, for tours the first does not converge from: each
    /// flyby with both asymptotes known takes the hyperbola they define,
    /// `r̂ ∝ v̂∞in − v̂∞out` (the moon's pull at periapsis turns the
    /// velocity towards it), `v̂ ∝ v̂∞in + v̂∞out`; a resonant leg leaves
    /// and meets its moon with one v∞ (the moon returns to the same place),
    /// taken along the bisector of the asymptotes known on either side of
    /// it, of their mean size.
    pub fn asymptote_guess(&self) -> Result<(Vec<Periapsis>, Vec<[f64; 3]>), DesignError> {
        let (mut vin, mut vout) = self.lambert_asymptotes()?;
        let fl = &self.spec.flybys;
        for i in 0..fl.len() - 1 {
            if fl[i].body != fl[i + 1].body {
                continue;
            }
            let w = match (vin[i], vout[i + 1]) {
                (Some(a), Some(b)) => {
                    let size = 0.5 * (dot(&a, &a).sqrt() + dot(&b, &b).sqrt());
                    let d = unit(&add(&unit(&a), &unit(&b), 1.0));
                    Some(d.map(|x| x * size))
                }
                (a, b) => a.or(b),
            };
            (vout[i], vin[i + 1]) = (w, w);
        }
        self.seeded(&vin, &vout, true)
    }

    /// The v∞ of the Lambert arcs (Jupiter point mass, zero revolutions)
    /// between consecutive flybys of different moons at their planned
    /// epochs: (incoming, outgoing) at each flyby.
    #[allow(clippy::type_complexity)]
    fn lambert_asymptotes(&self) -> Result<(Vec<Option<V3>>, Vec<Option<V3>>), DesignError> {
        let eph = self.eph();
        let fl = &self.spec.flybys;
        let mu = Body::Jupiter.mu_km3_s2();
        let pole = crate::physics::dynamics::jupiter_pole(fl[0].epoch_guess.0);
        let n = fl.len();
        let mut vin: Vec<Option<V3>> = vec![None; n];
        let mut vout: Vec<Option<V3>> = vec![None; n];
        for i in 0..n - 1 {
            let (a, b) = (&fl[i], &fl[i + 1]);
            if a.body == b.body {
                continue;
            }
            let sa = eph.state(a.body, a.epoch_guess)?;
            let sb = eph.state(b.body, b.epoch_guess)?;
            let (v1, v2) = lambert(mu, &[sa[0], sa[1], sa[2]], &[sb[0], sb[1], sb[2]], b.epoch_guess.0 - a.epoch_guess.0, &pole)?;
            vout[i] = Some([v1[0] - sa[3], v1[1] - sa[4], v1[2] - sa[5]]);
            vin[i + 1] = Some([v2[0] - sb[3], v2[1] - sb[4], v2[2] - sb[5]]);
        }
        Ok((vin, vout))
    }

    /// Periapses from the asymptotes `vin`, `vout` at each flyby: from
    /// the incoming one when known (else the outgoing) by
    /// [`hyperbola_periapsis`], or, when `both` and both are known and
    /// apart, from the pair.
    fn seeded(&self, vin: &[Option<V3>], vout: &[Option<V3>], both: bool) -> Result<(Vec<Periapsis>, Vec<[f64; 3]>), DesignError> {
        let eph = self.eph();
        let fl = &self.spec.flybys;
        let mut per = Vec::with_capacity(fl.len());
        for (i, f) in fl.iter().enumerate() {
            let rp = f.body.radius_km() + f.altitude_km;
            let pair = match (vin[i], vout[i]) {
                (Some(a), Some(b)) if both => {
                    let (a1, b1) = (unit(&a), unit(&b));
                    let rhat = add(&a1, &b1, -1.0);
                    let size = 0.5 * (dot(&a, &a).sqrt() + dot(&b, &b).sqrt());
                    let speed = (size * size + 2.0 * f.body.mu_km3_s2() / rp).sqrt();
                    (dot(&rhat, &rhat) > 1e-6).then(|| (unit(&rhat), unit(&add(&a1, &b1, 1.0)), speed))
                }
                _ => None,
            };
            let p = match (pair, vin[i], vout[i]) {
                (Some((rhat, vhat, speed)), _, _) => Periapsis::from_directions(eph, f.body, f.epoch_guess.0, &rhat, &vhat, speed)?,
                (None, Some(v), _) => hyperbola_periapsis(eph, f.body, f.epoch_guess.0, &v, true, rp, f)?,
                (None, None, Some(v)) => hyperbola_periapsis(eph, f.body, f.epoch_guess.0, &v, false, rp, f)?,
                (None, None, None) => return Err(DesignError::NoSeed(f.label.clone())),
            };
            // What the tour fixes, it fixes from the start.
            let lat = f.latitude_deg.map_or(p.lat, f64::to_radians);
            let lon = f.longitude_deg.map_or(p.lon, f64::to_radians);
            per.push(Periapsis { lat, lon, ..p });
        }
        let dvs = self.spec.maneuvers.iter().map(|m| m.fixed_dv_kms.unwrap_or([0.0; 3])).collect();
        Ok((per, dvs))
    }

    /// Whether flyby `i`'s latitude and longitude are unknowns.
    fn free_angles(&self, i: usize) -> (bool, bool) {
        let f = &self.spec.flybys[i];
        (f.latitude_deg.is_none(), f.longitude_deg.is_none())
    }

    /// Free parameters of flyby `i`: epoch, (latitude), (longitude), azimuth, speed.
    fn free(&self, i: usize) -> usize {
        let (lat, lon) = self.free_angles(i);
        3 + usize::from(lat) + usize::from(lon)
    }

    /// The maneuvers the shooting designs (not fixed by the tour).
    fn free_maneuvers(&self) -> impl Iterator<Item = usize> + '_ {
        self.spec.maneuvers.iter().enumerate().filter(|(_, m)| m.fixed_dv_kms.is_none()).map(|(k, _)| k)
    }

    fn pack(&self, per: &[Periapsis], dvs: &[[f64; 3]]) -> Vec<f64> {
        let mut u = Vec::new();
        for (i, p) in per.iter().enumerate() {
            let (lat, lon) = self.free_angles(i);
            u.push(p.epoch.0 / SCALE_T);
            if lat {
                u.push(p.lat / SCALE_ANGLE);
            }
            if lon {
                u.push(p.lon / SCALE_ANGLE);
            }
            u.extend([p.azimuth / SCALE_ANGLE, p.speed / SCALE_SPEED]);
        }
        for k in self.free_maneuvers() {
            u.extend(dvs[k].iter().map(|v| v / SCALE_DV));
        }
        u
    }

    fn unpack(&self, u: &[f64]) -> (Vec<Periapsis>, Vec<[f64; 3]>) {
        let mut k = 0;
        let mut next = || {
            k += 1;
            u[k - 1]
        };
        let mut per = Vec::new();
        for (i, f) in self.spec.flybys.iter().enumerate() {
            let (free_lat, free_lon) = self.free_angles(i);
            let epoch = Epoch(next() * SCALE_T);
            let lat = if free_lat { next() * SCALE_ANGLE } else { f.latitude_deg.unwrap_or(0.0).to_radians() };
            let lon = if free_lon { next() * SCALE_ANGLE } else { f.longitude_deg.unwrap_or(0.0).to_radians() };
            let azimuth = next() * SCALE_ANGLE;
            per.push(Periapsis { epoch, lat, lon, azimuth, speed: next() * SCALE_SPEED });
        }
        let dvs = self
            .spec
            .maneuvers
            .iter()
            .map(|m| m.fixed_dv_kms.unwrap_or_else(|| [next() * SCALE_DV, next() * SCALE_DV, next() * SCALE_DV]))
            .collect();
        (per, dvs)
    }

    /// Match epoch of leg `i` (flyby i → i+1): its maneuver's, else the
    /// middle.
    fn match_epoch(&self, i: usize, per: &[Periapsis]) -> f64 {
        match self.spec.maneuver_on(i) {
            Some(m) => self.spec.maneuvers[m].epoch.0,
            None => 0.5 * (per[i].epoch.0 + per[i + 1].epoch.0),
        }
    }

    /// Periapsis state of flyby `i` and its Jacobian (6 × free) in the
    /// scaled unknowns, by central differences of the (analytic)
    /// parameterisation; the epoch column is `∂x/∂t − f(x)`, the change of
    /// the propagated state, to be mapped by Φ.
    fn periapsis_jacobian(&self, i: usize, p: &Periapsis) -> Result<([f64; 6], Vec<[f64; 6]>), DesignError> {
        let f = &self.spec.flybys[i];
        let eph = self.eph();
        let x = p.state(eph, f.body, f.altitude_km)?;
        let mut cols = Vec::new();
        let diff = |q: Periapsis, r: Periapsis, h: f64| -> Result<[f64; 6], DesignError> {
            let a = q.state(eph, f.body, f.altitude_km)?;
            let b = r.state(eph, f.body, f.altitude_km)?;
            Ok(core::array::from_fn(|k| (a[k] - b[k]) / (2.0 * h)))
        };
        // Epoch: the periapsis moves with the body; the flow from a later
        // start subtracts f(x).
        let ht = 1.0;
        let dt = diff(Periapsis { epoch: Epoch(p.epoch.0 + ht), ..*p }, Periapsis { epoch: Epoch(p.epoch.0 - ht), ..*p }, ht)?;
        let acc = self.prop.dynamics.acceleration(p.epoch.0, &[x[0], x[1], x[2]], None)?;
        let fx = [x[3], x[4], x[5], acc[0], acc[1], acc[2]];
        cols.push(core::array::from_fn(|k| (dt[k] - fx[k]) * SCALE_T));
        let ha = 1e-6;
        let (free_lat, free_lon) = self.free_angles(i);
        if free_lat {
            cols.push(diff(Periapsis { lat: p.lat + ha, ..*p }, Periapsis { lat: p.lat - ha, ..*p }, ha)?.map(|v| v * SCALE_ANGLE));
        }
        if free_lon {
            cols.push(diff(Periapsis { lon: p.lon + ha, ..*p }, Periapsis { lon: p.lon - ha, ..*p }, ha)?.map(|v| v * SCALE_ANGLE));
        }
        cols.push(
            diff(Periapsis { azimuth: p.azimuth + ha, ..*p }, Periapsis { azimuth: p.azimuth - ha, ..*p }, ha)?.map(|v| v * SCALE_ANGLE),
        );
        let hs = 1e-6;
        cols.push(diff(Periapsis { speed: p.speed + hs, ..*p }, Periapsis { speed: p.speed - hs, ..*p }, hs)?.map(|v| v * SCALE_SPEED));
        Ok((x, cols))
    }

    /// Scaled residuals and, when `jac`, their Jacobian.
    fn residuals(&self, u: &[f64], jac: bool) -> Result<(DVector<f64>, Option<DMatrix<f64>>), DesignError> {
        let (per, dvs) = self.unpack(u);
        let n = per.len();
        let legs = n - 1;
        let mut f = DVector::zeros(6 * legs);
        let mut j = DMatrix::zeros(6 * legs, u.len());
        let mut offsets = Vec::new();
        let mut o = 0;
        for i in 0..n {
            offsets.push(o);
            o += self.free(i);
        }
        // Column of each maneuver's first Δv unknown, if designed.
        let mut dv_cols = Vec::new();
        for m in &self.spec.maneuvers {
            dv_cols.push(m.fixed_dv_kms.is_none().then_some(o));
            o += if m.fixed_dv_kms.is_none() { 3 } else { 0 };
        }
        let ends = per.iter().enumerate().map(|(i, p)| self.periapsis_jacobian(i, p)).collect::<Result<Vec<_>, _>>()?;
        for leg in 0..legs {
            let tm = self.match_epoch(leg, &per);
            let (xa, ca) = &ends[leg];
            let (xb, cb) = &ends[leg + 1];
            let fwd = self.prop.propagate(per[leg].epoch, xa, &[Epoch(tm)], &[], &[], jac)?;
            let bwd = self.prop.propagate(per[leg + 1].epoch, xb, &[Epoch(tm)], &[], &[], jac)?;
            let (sf, sb) = (&fwd.samples[0], &bwd.samples[0]);
            let on_leg = self.spec.maneuver_on(leg);
            let jump = on_leg.map_or([0.0; 3], |m| dvs[m]);
            for k in 0..6 {
                let extra = if k >= 3 { jump[k - 3] } else { 0.0 };
                let scale = if k < 3 { SCALE_POS } else { SCALE_VEL };
                f[6 * leg + k] = (sf.state[k] + extra - sb.state[k]) / scale;
            }
            if let (Some(pf), Some(pb)) = (sf.stm, sb.stm) {
                for k in 0..6 {
                    let scale = if k < 3 { SCALE_POS } else { SCALE_VEL };
                    for (c, col) in ca.iter().enumerate() {
                        j[(6 * leg + k, offsets[leg] + c)] = (0..6).map(|m| pf.0[k][m] * col[m]).sum::<f64>() / scale;
                    }
                    for (c, col) in cb.iter().enumerate() {
                        j[(6 * leg + k, offsets[leg + 1] + c)] = -(0..6).map(|m| pb.0[k][m] * col[m]).sum::<f64>() / scale;
                    }
                    if let (Some(col), true) = (on_leg.and_then(|m| dv_cols[m]), k >= 3) {
                        j[(6 * leg + k, col + k - 3)] = SCALE_DV / scale;
                    }
                }
            }
        }
        Ok((f, jac.then_some(j)))
    }

    /// Design the tour: the feasible point nearest (in the scaled
    /// unknowns) to the initial guess, by Levenberg–Marquardt with
    /// minimum-norm steps. `progress` hears each iteration's largest
    /// scaled residual.
    ///
    /// From [`Shooting::initial_guess`] first; a tour that has not
    /// converged from it in [`FIRST_START_ITERATIONS`] is started again
    /// from [`Shooting::asymptote_guess`] (the Europa phase converges from
    /// the first in 11), and fails with the second start's error.
    pub fn solve(&self, mut progress: impl FnMut(usize, f64)) -> Result<Design, DesignError> {
        let (per, dvs) = self.initial_guess()?;
        let (u, iterations) = match self.converge(self.pack(&per, &dvs), FIRST_START_ITERATIONS, &mut progress) {
            Err(DesignError::NoConvergence { .. }) => {
                let (per, dvs) = self.asymptote_guess()?;
                self.feasible(self.pack(&per, &dvs), &mut progress)?
            }
            other => other?,
        };
        self.design_at(&u, iterations)
    }

    fn design_at(&self, u: &[f64], iterations: usize) -> Result<Design, DesignError> {
        let (f, _) = self.residuals(u, false)?;
        let (periapses, maneuvers_kms) = self.unpack(u);
        Ok(Design { spec: self.spec.clone(), periapses, maneuvers_kms, iterations, residual: f.amax() })
    }

    /// Lower |Δv| of the designed maneuvers over the tour's free
    /// parameters, by projected gradient on the feasible set: the
    /// direction `d = −(I − Jᵀ(JJᵀ)⁻¹J) ∇q` for `q = ½Σ|Δv|²`, the step
    /// `α = −∇qᵀd / dᵀHd` that minimises q along d, feasibility restored
    /// by [`Shooting::feasible`] (α halved until the restoration succeeds
    /// and lowers |Δv|). At most `max_iterations`; stops earlier when an
    /// iteration gains less than 1e-6 of q. `progress` hears `(2q)^½` in m/s.
    ///
    /// The free parameters include the untargeted latitudes, which it
    /// moves freely: on the Europa phase 400 iterations take |EU1| from
    /// 28.7 to 18.5 m/s by turning 5G5 into a polar pass (−83°).
    pub fn minimise_maneuver(
        &self,
        d: &Design,
        max_iterations: usize,
        mut progress: impl FnMut(usize, f64),
    ) -> Result<Design, DesignError> {
        let mut u = self.pack(&d.periapses, &d.maneuvers_kms);
        let n = u.len();
        let at = n - 3 * self.free_maneuvers().count();
        let q = |u: &[f64]| 0.5 * u[at..].iter().map(|v| (v * SCALE_DV).powi(2)).sum::<f64>();
        let mut it = 0;
        while it < max_iterations && at < n {
            it += 1;
            let (f, j) = self.residuals(&u, true)?;
            let j = j.ok_or(DesignError::stalled(f.amax(), it))?;
            let mut g = DVector::zeros(n);
            for i in at..n {
                g[i] = SCALE_DV * SCALE_DV * u[i];
            }
            let jjt = &j * j.transpose();
            let ch = jjt.cholesky().ok_or(DesignError::stalled(f.amax(), it))?;
            let d = -(&g - j.transpose() * ch.solve(&(&j * &g)));
            let hd: f64 = (at..n).map(|i| SCALE_DV * SCALE_DV * d[i] * d[i]).sum();
            if hd <= 0.0 {
                break;
            }
            let mut alpha = -g.dot(&d) / hd;
            let q0 = q(&u);
            let mut moved = false;
            for _ in 0..8 {
                let trial: Vec<f64> = u.iter().zip(d.iter()).map(|(a, b)| a + alpha * b).collect();
                if let Ok((t, _)) = self.feasible(trial, |_, _| {}) {
                    if q(&t) < q0 {
                        u = t;
                        moved = true;
                        break;
                    }
                }
                alpha *= 0.5;
            }
            progress(it, (2.0 * q(&u)).sqrt() * 1e3);
            if !moved || q0 - q(&u) < 1e-6 * q0 {
                break;
            }
        }
        self.design_at(&u, d.iterations + it)
    }

    /// The design `d` (from another ephemeris or force model) converged
    /// again on this problem's, from its own periapses: a nominal is
    /// defined leg by leg and its legs meet only on the model they were
    /// shot on, since each flyby multiplies any change of the model by
    /// 10³–10⁴.
    pub fn reconverge(&self, d: &Design) -> Result<Design, DesignError> {
        let (u, it) = self.feasible(self.pack(&d.periapses, &d.maneuvers_kms), |_, _| {})?;
        self.design_at(&u, d.iterations + it)
    }

    /// The leg of the scaled residuals `f` that misses most, as text:
    /// its flybys and its position and velocity mismatch at the match point.
    fn worst_leg(&self, f: &DVector<f64>) -> String {
        let miss = |leg: usize| {
            let part = |a: usize, scale: f64| (a..a + 3).map(|k| (f[6 * leg + k] * scale).powi(2)).sum::<f64>().sqrt();
            (part(0, SCALE_POS), part(3, SCALE_VEL))
        };
        let legs = f.len() / 6;
        let worst = (0..legs).max_by(|a, b| {
            let (pa, va) = miss(*a);
            let (pb, vb) = miss(*b);
            (pa / SCALE_POS + va / SCALE_VEL).total_cmp(&(pb / SCALE_POS + vb / SCALE_VEL))
        });
        match worst {
            Some(leg) => {
                let (p, v) = miss(leg);
                let fl = &self.spec.flybys;
                format!(
                    "; worst leg {} → {}: its halves miss by {p:.3} km and {:.3} m/s at the match point",
                    fl[leg].label,
                    fl[leg + 1].label,
                    1e3 * v
                )
            }
            None => String::new(),
        }
    }

    /// Levenberg–Marquardt with minimum-norm steps from `u` to a feasible
    /// tour; `progress` hears each iteration's largest scaled residual.
    pub fn feasible(&self, u: Vec<f64>, progress: impl FnMut(usize, f64)) -> Result<(Vec<f64>, usize), DesignError> {
        self.converge(u, MAX_ITERATIONS, progress)
    }

    /// [`Shooting::feasible`] within `max_iterations`.
    fn converge(
        &self,
        mut u: Vec<f64>,
        max_iterations: usize,
        mut progress: impl FnMut(usize, f64),
    ) -> Result<(Vec<f64>, usize), DesignError> {
        // Trial steps are judged on legs of at most TRIAL_STEPS integrator
        // steps: a trial that runs into a moon would otherwise crawl to the
        // integrator's own limit; a leg that fits takes the same steps.
        let tol = Tolerances { max_steps: TRIAL_STEPS.min(self.prop.tol.max_steps), ..self.prop.tol };
        let trials = Shooting { spec: self.spec.clone(), prop: Propagator { tol, ..self.prop } };
        let (mut f, _) = self.residuals(&u, false)?;
        let mut lambda = 1e-3;
        let mut it = 0;
        while it < max_iterations {
            let norm = f.norm();
            progress(it, f.amax());
            if f.amax() < TOLERANCE {
                break;
            }
            it += 1;
            let (_, j) = self.residuals(&u, true)?;
            let j = j.ok_or(DesignError::stalled(norm, it))?;
            let jjt = &j * j.transpose();
            let mut improved = false;
            for _ in 0..12 {
                let a = &jjt + DMatrix::identity(jjt.nrows(), jjt.ncols()) * lambda;
                let Some(ch) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let step = -(j.transpose() * ch.solve(&f));
                let trial: Vec<f64> = u.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
                match trials.residuals(&trial, false) {
                    Ok((ft, _)) if ft.norm() < norm => {
                        u = trial;
                        f = ft;
                        lambda = (lambda * 0.1).max(1e-12);
                        improved = true;
                        break;
                    }
                    _ => lambda *= 10.0,
                }
            }
            if !improved {
                // At the integrator's noise floor no step improves: accept
                // within FLOOR, fail above it.
                if f.amax() < FLOOR {
                    return Ok((u, it));
                }
                return Err(DesignError::NoConvergence { residual: norm, iterations: it, worst: self.worst_leg(&f) });
            }
        }
        let residual = f.amax();
        if residual >= FLOOR {
            return Err(DesignError::NoConvergence { residual, iterations: it, worst: self.worst_leg(&f) });
        }
        Ok((u, it))
    }

    fn approach_specs(&self) -> Vec<ApproachSpec> {
        approach_specs(&self.spec, 2e4)
    }

    /// The deterministic maneuvers of a design.
    pub fn maneuvers(&self, d: &Design) -> Vec<Maneuver> {
        self.spec.maneuvers.iter().zip(&d.maneuvers_kms).map(|(m, dv)| Maneuver { epoch: m.epoch, dv_kms: *dv }).collect()
    }
}

/// Osculating (period s, perijove km, inclination rad to `pole`) about Jupiter.
fn osculating(x: &[f64; 6], pole: &V3) -> (f64, f64, f64) {
    let mu = Body::Jupiter.mu_km3_s2();
    let (r, v) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
    let rn = dot(&r, &r).sqrt();
    let a = 1.0 / (2.0 / rn - dot(&v, &v) / mu);
    let h = cross(&r, &v);
    let e = (1.0 - dot(&h, &h) / (mu * a)).max(0.0).sqrt();
    let period = std::f64::consts::TAU * (a * a * a / mu).sqrt();
    (period, a * (1.0 - e), (dot(&unit(&h), pole)).clamp(-1.0, 1.0).acos())
}

impl Shooting<'_> {
    /// The whole phase from `x0` at the start with the maneuvers of `d`,
    /// and the located C/A of each flyby (the one of its body nearest to
    /// the design's periapsis epoch).
    fn fly(&self, x0: &[f64; 6], d: &Design) -> Result<Vec<Approach>, DesignError> {
        let periapses = &d.periapses;
        let traj = self.prop.propagate(self.spec.start, x0, &[self.spec.end], &self.maneuvers(d), &self.approach_specs(), false)?;
        self.spec
            .flybys
            .iter()
            .zip(periapses)
            .map(|(f, p)| {
                traj.approaches
                    .iter()
                    .filter(|a| a.body == f.body)
                    .min_by(|a, b| (a.epoch.0 - p.epoch.0).abs().total_cmp(&(b.epoch.0 - p.epoch.0).abs()))
                    .copied()
                    .ok_or_else(|| no_approach(f))
            })
            .collect()
    }

    /// Target misses of a whole-phase flight: altitude − target (km) of
    /// every flyby, then latitude − target (rad) where targeted.
    fn misses(&self, cas: &[Approach]) -> Result<Vec<f64>, DesignError> {
        let mut alt = Vec::new();
        let mut lat = Vec::new();
        for (f, ca) in self.spec.flybys.iter().zip(cas) {
            let rel = ca.relative();
            let rr = [rel[0], rel[1], rel[2]];
            let rn = dot(&rr, &rr).sqrt();
            alt.push(rn - f.body.radius_km() - f.altitude_km);
            if let Some(target) = f.latitude_deg {
                let z = body_frame(self.eph(), f.body, ca.epoch.0)?[2];
                lat.push((dot(&z, &rr) / rn).clamp(-1.0, 1.0).asin() - target.to_radians());
            }
        }
        alt.extend(lat);
        Ok(alt)
    }

    /// Propagate leg `i` from periapsis `i` (with the maneuver if it sits
    /// on this leg) to an hour past periapsis `i + 1`, and return the C/A
    /// of flyby `i + 1` located on it.
    fn leg_approach(&self, d: &Design, i: usize) -> Result<Approach, DesignError> {
        let (f, next) = (&self.spec.flybys[i], &self.spec.flybys[i + 1]);
        let x = d.periapses[i].state(self.eph(), f.body, f.altitude_km)?;
        let mans: Vec<Maneuver> = self.spec.maneuver_on(i).and_then(|k| self.maneuvers(d).get(k).copied()).into_iter().collect();
        let t_end = Epoch(d.periapses[i + 1].epoch.0 + 3600.0);
        let spec = [ApproachSpec { body: next.body, max_distance_km: 2e4 }];
        let tr = self.prop.propagate(d.periapses[i].epoch, &x, &[t_end], &mans, &spec, false)?;
        tr.approaches.last().copied().ok_or_else(|| no_approach(next))
    }

    /// `n` (this problem's nominal) held against what the tour asked
    /// for, flyby by flyby on its leg: the altitude within 10 m (twice the
    /// shooting's floor), a fixed latitude or longitude within 0.001°, the
    /// C/A within `max_ca_shift_days` of its planned epoch, every designed
    /// maneuver within `max_maneuver_mps`. The first failure names its
    /// flyby or maneuver and the amount.
    pub fn check(&self, n: &Nominal) -> Result<(), DesignError> {
        let refuse = |entry: String, why: String| Err(DesignError::Refused { entry, why });
        let lim = &self.spec.limits;
        let wrap = |a: f64| (a + 180.0).rem_euclid(360.0) - 180.0;
        for (f, e) in self.spec.flybys.iter().zip(&n.events) {
            let entry = format!("flyby {}", f.label);
            let miss = e.altitude_km - f.altitude_km;
            if miss.abs() > 0.010 {
                return refuse(entry, format!("C/A altitude {:.3} km misses its {} km by {:.3} km", e.altitude_km, f.altitude_km, miss));
            }
            for (what, want, got) in [("latitude", f.latitude_deg, e.latitude_deg), ("longitude", f.longitude_deg, e.longitude_deg)] {
                if let Some(w) = want.filter(|w| wrap(got - w).abs() > 1e-3) {
                    return refuse(entry, format!("C/A {what} {got:.4}° misses its {w}° by {:.4}°", wrap(got - w)));
                }
            }
            let shift = (e.epoch.0 - f.epoch_guess.0) / DAY_S;
            if shift.abs() > lim.max_ca_shift_days {
                return refuse(
                    entry,
                    format!(
                        "C/A {} is {shift:+.2} days from its planned {} (limit design.max_ca_shift_days = {})",
                        e.epoch_tdb,
                        crate::physics::time::iso_tdb(f.epoch_guess),
                        lim.max_ca_shift_days
                    ),
                );
            }
        }
        for (m, dv) in self.spec.maneuvers.iter().zip(&n.maneuvers_dv_mps) {
            if m.fixed_dv_kms.is_none() && *dv > lim.max_maneuver_mps {
                return refuse(
                    format!("maneuver {}", m.label),
                    format!("designed at {dv:.3} m/s (limit design.max_maneuver_mps = {})", lim.max_maneuver_mps),
                );
            }
        }
        Ok(())
    }

    /// The nominal of a design. The start state is the first periapsis
    /// propagated back to the start; every flyby is reported at the C/A
    /// located on its leg, propagated from the previous periapsis (the
    /// first from the start state). One propagation of the whole phase
    /// from the start is reported too ([`Nominal::whole_phase_misses`]):
    /// each flyby multiplies a deviation by 10³–10⁴ (|Φrr| over a leg), so
    /// over three flybys rounding alone grows to kilometres, and the
    /// nominal is defined, as the shooting defines it, leg by leg.
    pub fn nominal(&self, d: &Design) -> Result<Nominal, DesignError> {
        let eph = self.eph();
        let first = &self.spec.flybys[0];
        let x_first = d.periapses[0].state(eph, first.body, first.altitude_km)?;
        let back = self.prop.propagate(d.periapses[0].epoch, &x_first, &[self.spec.start], &[], &[], false)?;
        let start_state = back.samples[0].state;
        let maneuvers = self.maneuvers(d);
        let whole = self.fly(&start_state, d)?;
        let whole_phase_misses = self.misses(&whole)?;
        let mut cas = vec![whole[0]];
        for i in 0..d.periapses.len() - 1 {
            cas.push(self.leg_approach(d, i)?);
        }
        let mut events = Vec::new();
        for (f, ca) in self.spec.flybys.iter().zip(&cas) {
            let rel = ca.relative();
            let (rr, vr) = ([rel[0], rel[1], rel[2]], [rel[3], rel[4], rel[5]]);
            let rn = dot(&rr, &rr).sqrt();
            let frame = body_frame(eph, f.body, ca.epoch.0)?;
            let l = [dot(&frame[0], &rr) / rn, dot(&frame[1], &rr) / rn, dot(&frame[2], &rr) / rn];
            let after = self.prop.propagate(ca.epoch, &ca.state, &[Epoch(ca.epoch.0 + DAY_S)], &[], &[], false)?;
            let (period, perijove, incl) = osculating(&after.samples[0].state, &crate::physics::dynamics::jupiter_pole(ca.epoch.0));
            events.push(FlybyReport {
                label: f.label.clone(),
                body: f.body,
                epoch: ca.epoch,
                epoch_tdb: crate::physics::time::iso_tdb(ca.epoch),
                altitude_km: rn - f.body.radius_km(),
                latitude_deg: l[2].clamp(-1.0, 1.0).asin().to_degrees(),
                longitude_deg: l[1].atan2(l[0]).to_degrees().rem_euclid(360.0),
                vinf_kms: (dot(&vr, &vr) - 2.0 * f.body.mu_km3_s2() / rn).max(0.0).sqrt(),
                period_after_days: period / DAY_S,
                perijove_after_rj: perijove / crate::physics::body::R_JUPITER_KM,
                inclination_after_deg: incl.to_degrees(),
            });
        }
        Ok(Nominal {
            format_version: NOMINAL_FORMAT,
            ephemeris: self.eph().describe(),
            forces: self.prop.dynamics.forces,
            tolerances: self.prop.tol,
            spec: self.spec.clone(),
            start_tdb: crate::physics::time::iso_tdb(self.spec.start),
            start_state,
            maneuvers_dv_mps: maneuvers.iter().map(|m| 1e3 * dot(&m.dv_kms, &m.dv_kms).sqrt()).collect(),
            maneuvers,
            events,
            whole_phase_misses,
            periapses: d.periapses.clone(),
            iterations: d.iterations,
            residual: d.residual,
        })
    }
}

fn no_approach(f: &FlybySpec) -> DesignError {
    DesignError::Refused { entry: format!("flyby {}", f.label), why: "no closest approach within 20 000 km of the moon on its leg".into() }
}
