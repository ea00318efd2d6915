//! Lambert's problem for a central body: the conic from `r₁` to `r₂` in
//! time `Δt`, zero revolutions, prograde about a given axis. Universal
//! variables with Stumpff functions (Bate, Mueller & White §5.3; Curtis,
//! *Orbital Mechanics for Engineering Students*, Alg. 5.2), the universal
//! variable `z` found by bisection (the time of flight increases
//! monotonically with `z` on the zero-revolution branch).

use crate::physics::vec3::{cross, dot};

/// Stumpff `C(z) = (1 − cos √z)/z` and `S(z) = (√z − sin √z)/√z³`, with
/// their hyperbolic and series forms.
fn stumpff(z: f64) -> (f64, f64) {
    if z > 1e-6 {
        let s = z.sqrt();
        ((1.0 - s.cos()) / z, (s - s.sin()) / (s * s * s))
    } else if z < -1e-6 {
        let s = (-z).sqrt();
        ((s.cosh() - 1.0) / -z, (s.sinh() - s) / (s * s * s))
    } else {
        (0.5 - z / 24.0 + z * z / 720.0, 1.0 / 6.0 - z / 120.0 + z * z / 5040.0)
    }
}

/// Why Lambert's problem has no answer here.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LambertError {
    /// Non-positive time of flight or degenerate geometry (r₁ ∥ r₂).
    #[error("degenerate Lambert geometry or time of flight")]
    Degenerate,
    /// The bisection bracket holds no solution.
    #[error("no zero-revolution solution for this time of flight")]
    NoSolution,
}

/// Velocities `(v₁, v₂)` of the zero-revolution conic from `r1` to `r2`
/// in `dt` seconds under `mu`, moving prograde about `axis`.
pub fn lambert(mu: f64, r1: &[f64; 3], r2: &[f64; 3], dt: f64, axis: &[f64; 3]) -> Result<([f64; 3], [f64; 3]), LambertError> {
    let (n1, n2) = (dot(r1, r1).sqrt(), dot(r2, r2).sqrt());
    if !(dt > 0.0 && n1 > 0.0 && n2 > 0.0) {
        return Err(LambertError::Degenerate);
    }
    let cos_t = (dot(r1, r2) / (n1 * n2)).clamp(-1.0, 1.0);
    let mut theta = cos_t.acos();
    if dot(&cross(r1, r2), axis) < 0.0 {
        theta = 2.0 * std::f64::consts::PI - theta;
    }
    let a = theta.sin() * (n1 * n2 / (1.0 - cos_t)).sqrt();
    if !a.is_finite() || a == 0.0 {
        return Err(LambertError::Degenerate);
    }
    let y = |z: f64| {
        let (c, s) = stumpff(z);
        n1 + n2 + a * (z * s - 1.0) / c.sqrt()
    };
    let tof = |z: f64| {
        let (c, s) = stumpff(z);
        let yz = y(z);
        if yz < 0.0 {
            return f64::NEG_INFINITY;
        }
        ((yz / c).powf(1.5) * s + a * yz.sqrt()) / mu.sqrt()
    };
    // Bracket on the zero-revolution branch: z < 4π² (one revolution).
    // For transfers beyond 180° (A < 0) y(z) is negative below some z;
    // the bracket starts where y turns positive, found by a scan.
    // (Closer to 4π² than 1e-3, C(z) loses all its digits to cancellation.)
    let hi0 = 4.0 * std::f64::consts::PI.powi(2) - 1e-3;
    let (mut lo, mut hi) = (-400.0, hi0);
    while y(lo) < 0.0 && lo < hi {
        lo += 0.01;
    }
    if !(tof(lo) <= dt && tof(hi) >= dt) {
        return Err(LambertError::NoSolution);
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if tof(mid) < dt {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-14 * hi.abs().max(1.0) {
            break;
        }
    }
    let yz = y(0.5 * (lo + hi));
    let f = 1.0 - yz / n1;
    let g = a * (yz / mu).sqrt();
    let gdot = 1.0 - yz / n2;
    let v1 = [0, 1, 2].map(|k| (r2[k] - f * r1[k]) / g);
    let v2 = [0, 1, 2].map(|k| (gdot * r2[k] - r1[k]) / g);
    Ok((v1, v2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::dop853::{integrate, Control, Ode, Tolerances};

    struct TwoBody(f64);
    impl Ode<6> for TwoBody {
        type Error = ();
        fn rhs(&self, _t: f64, y: &[f64; 6], dy: &mut [f64; 6]) -> Result<(), ()> {
            let r3 = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).powf(1.5);
            *dy = [y[3], y[4], y[5], -self.0 * y[0] / r3, -self.0 * y[1] / r3, -self.0 * y[2] / r3];
            Ok(())
        }
    }

    /// The Lambert velocity, propagated numerically, arrives at r₂ with v₂.
    #[test]
    fn solutions_reach_their_target() {
        let mu = 126_686_534.9;
        let z = [0.0, 0.0, 1.0];
        for (r2, days) in [([-1.0e6, 3.0e5, 1.0e4], 12.0), ([2.0e5, -9.0e5, 0.0], 9.0), ([6.0e5, 6.0e5, 5.0e4], 3.0)] {
            let r1 = [1.07e6, 0.0, 0.0];
            let dt = days * 86_400.0;
            let (v1, v2) = lambert(mu, &r1, &r2, dt, &z).unwrap_or_else(|e| panic!("{days} d: {e}"));
            let y0 = [r1[0], r1[1], r1[2], v1[0], v1[1], v1[2]];
            let tol = Tolerances { rtol: 1e-13, atol: 1e-13, ..Tolerances::default() };
            let (_, y, _) = integrate(&TwoBody(mu), 0.0, &y0, dt, &tol, |_| Control::Continue).unwrap();
            let miss = ((y[0] - r2[0]).powi(2) + (y[1] - r2[1]).powi(2) + (y[2] - r2[2]).powi(2)).sqrt();
            let dv = ((y[3] - v2[0]).powi(2) + (y[4] - v2[1]).powi(2) + (y[5] - v2[2]).powi(2)).sqrt();
            assert!(miss < 1e-3 && dv < 1e-9, "{days} d: miss {miss} km, {dv} km/s");
            // Prograde about z.
            assert!(r1[0] * v1[1] - r1[1] * v1[0] > 0.0);
        }
    }
}
