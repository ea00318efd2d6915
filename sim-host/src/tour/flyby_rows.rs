//! What a flyby's target rows measure: the gradients of the trigger, the
//! altitude and the latitude with respect to the state at a C/A, and their
//! rates along the trajectory (the column of a free C/A shift), as the
//! plan's rows and the ground's updates build them (docs/METHODS.md §2).

use guidance_core::Stm;

/// The row vector `c Φ`.
pub fn row_times(c: &[f64; 6], phi: &Stm) -> [f64; 6] {
    core::array::from_fn(|j| (0..6).map(|i| c[i] * phi.0[i][j]).sum())
}

/// Gradients `c = ∂f/∂x` of a flyby's rows at its nominal C/A state `x`
/// relative to the body state `b`: trigger `[v_rel; r_rel]`, altitude
/// `[d̂; 0]`, latitude `[(ẑ − (ẑ·d̂)d̂)/(|d| cos φ); 0]`.
pub fn flyby_gradients(x: &[f64; 6], b: &[f64; 6], z: &[f64; 3]) -> ([f64; 6], [f64; 6], [f64; 6]) {
    let d = [x[0] - b[0], x[1] - b[1], x[2] - b[2]];
    let v = [x[3] - b[3], x[4] - b[4], x[5] - b[5]];
    let dn = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let u = [d[0] / dn, d[1] / dn, d[2] / dn];
    let zu = z[0] * u[0] + z[1] * u[1] + z[2] * u[2];
    let cos_lat = (1.0 - zu * zu).sqrt();
    let trigger = [v[0], v[1], v[2], d[0], d[1], d[2]];
    let altitude = [u[0], u[1], u[2], 0.0, 0.0, 0.0];
    let g = [0, 1, 2].map(|k| (z[k] - zu * u[k]) / (dn * cos_lat));
    (trigger, altitude, [g[0], g[1], g[2], 0.0, 0.0, 0.0])
}

/// The rates of a flyby's rows at the C/A state `x` relative to the body
/// state `b` (the column of the C/A shift,
/// [`guidance_core::plan::TargetRowSpec::rate`]):
/// trigger `ġ = |v_rel|² − μ/|d|` (two-body: the moon's own gravity
/// dominates the relative acceleration there), altitude `d̂·v_rel`,
/// latitude `∇_r φ · v_rel` (the gradients of [`flyby_gradients`]).
pub fn flyby_rates(x: &[f64; 6], b: &[f64; 6], z: &[f64; 3], mu_km3_s2: f64) -> [f64; 3] {
    let (_, alt, lat) = flyby_gradients(x, b, z);
    let d = [x[0] - b[0], x[1] - b[1], x[2] - b[2]];
    let v = [x[3] - b[3], x[4] - b[4], x[5] - b[5]];
    let along = |g: &[f64; 6]| g[0] * v[0] + g[1] * v[1] + g[2] * v[2];
    let (v2, dn) = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2], (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
    [v2 - mu_km3_s2 / dn, along(&alt), along(&lat)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::ephemeris::{AnalyticEphemeris, Ephemeris};
    use crate::tour::uplink::NominalFlow;
    use guidance_core::Epoch;

    /// The rates against central differences of the quantities along the
    /// nominal, ten minutes before each flyby's C/A (where none of them is
    /// stationary), with the latitude's pole held fixed as the rows hold
    /// it, `h` = 1 s. The altitude and latitude rates are exact derivatives
    /// (`∇_r q · ṙ`), so what differs is the difference's truncation,
    /// `h² q‴/(6 q̇)`, 10⁻⁷ over the minutes of a flyby (measured 0.8–5·10⁻⁷):
    /// 5·10⁻⁶. The trigger's is two-body (`|v|² − μ/|d|`) while the nominal
    /// feels Jupiter and the other moons, whose tide at 10⁴ km is 10⁻⁴ of
    /// the moon's own pull (measured 1.2·10⁻⁵–1.1·10⁻⁴): 10⁻³.
    #[test]
    fn rates_are_the_derivatives_of_the_rows_along_the_trajectory() {
        let n = crate::tour::nominal::builtin().unwrap();
        let eph = AnalyticEphemeris;
        let flow = NominalFlow::new(&n, &eph).unwrap();
        for ev in &n.events {
            let t = ev.epoch.0 - 600.0;
            let h_s = 1.0;
            let xs = flow.states(&[Epoch(t - h_s), Epoch(t), Epoch(t + h_s)]).unwrap();
            let bs: Vec<[f64; 6]> = [t - h_s, t, t + h_s].iter().map(|&e| eph.state(ev.body, Epoch(e)).unwrap()).collect();
            let b = bs[1];
            let z = {
                let c = [b[1] * b[5] - b[2] * b[4], b[2] * b[3] - b[0] * b[5], b[0] * b[4] - b[1] * b[3]];
                let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                [c[0] / cn, c[1] / cn, c[2] / cn]
            };
            let quantities = |x: &[f64; 6], b: &[f64; 6]| {
                let d = [x[0] - b[0], x[1] - b[1], x[2] - b[2]];
                let v = [x[3] - b[3], x[4] - b[4], x[5] - b[5]];
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                [d[0] * v[0] + d[1] * v[1] + d[2] * v[2], r, ((z[0] * d[0] + z[1] * d[1] + z[2] * d[2]) / r).asin()]
            };
            let (before, after) = (quantities(&xs[0], &bs[0]), quantities(&xs[2], &bs[2]));
            let rates = flyby_rates(&xs[1], &b, &z, ev.body.mu_km3_s2());
            for (q, tol) in [(0, 1e-3), (1, 5e-6), (2, 5e-6)] {
                let fd = (after[q] - before[q]) / (2.0 * h_s);
                assert!((rates[q] - fd).abs() <= tol * fd.abs(), "{} quantity {q}: rate {:e}, difference {fd:e}", ev.label, rates[q]);
            }
        }
    }
}
