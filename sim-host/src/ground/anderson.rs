//! Anderson acceleration of a fixed-point iteration (Anderson 1965;
//! Walker & Ni 2011, "Anderson acceleration for fixed-point iterations",
//! SIAM J. Numer. Anal. 49(4)), as the ground's multiple shooting uses it
//! on the minimum-norm iteration's linear tail ([`super::shooting`]).

/// Anderson acceleration (Anderson 1965; Walker & Ni 2011, type II) of the
/// fixed-point iteration `Δv ← F(Δv)` (`F` the minimum-norm solution of
/// the rows linearised at `Δv`): with the last iterates `uⱼ` and their
/// residuals `rⱼ = F(uⱼ) − uⱼ`, `γ` minimises `‖r − ΔR γ‖` over the
/// residuals' differences and the step is `r − (ΔU + ΔR) γ`. On a linear
/// map it is GMRES on `(I − M)`: it converges where the plain iteration
/// crawls (spectral radius of `M` near 1) or diverges (above 1).
pub fn anderson(history: &[(Vec<f64>, Vec<f64>)], u: &[f64], r: &[f64]) -> Option<Vec<[f64; 3]>> {
    let cols = history.len();
    if cols == 0 {
        return None;
    }
    let n = r.len();
    let dr = nalgebra::DMatrix::from_fn(n, cols, |i, j| r[i] - history[j].1[i]);
    let du = nalgebra::DMatrix::from_fn(n, cols, |i, j| u[i] - history[j].0[i]);
    let gamma = dr.clone().svd(true, true).solve(&nalgebra::DVector::from_column_slice(r), 1e-12 * dr.norm()).ok()?;
    let step = nalgebra::DVector::from_column_slice(r) - (du + dr) * gamma;
    if !step.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(step.as_slice().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

#[cfg(test)]
mod tests {
    use super::anderson;
    use nalgebra::{Matrix3, Vector3};

    /// On a linear map `F(u) = M u + c` whose plain iteration diverges
    /// (an eigenvalue 1.05: a saddle's) and crawls (0.9), Anderson's
    /// step is GMRES on `(I − M) u = c`: with a memory of the dimension it
    /// reaches the fixed point `(I − M)⁻¹ c`, solved here by LU, in at
    /// most four steps, where the plain iteration has moved away.
    #[test]
    fn anderson_reaches_the_fixed_point_of_a_linear_map_the_plain_iteration_leaves() {
        let q = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let m: Matrix3<f64> = q * Matrix3::from_diagonal(&Vector3::new(1.05, 0.9, -0.6)) * q.transpose();
        let c = Vector3::new(1e-3, -2e-3, 5e-4);
        let fixed = (Matrix3::identity() - m).lu().solve(&c).unwrap();
        let f = |u: &Vector3<f64>| m * u + c;
        let (mut u, mut plain) = (Vector3::zeros(), Vector3::zeros());
        let mut history: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for _ in 0..4 {
            let r = f(&u) - u;
            let step = anderson(&history, u.as_slice(), r.as_slice()).map_or(r, |s| Vector3::from_column_slice(&s[0]));
            history.push((u.as_slice().to_vec(), r.as_slice().to_vec()));
            u += step;
            plain = f(&plain);
        }
        let scale = fixed.norm();
        assert!((u - fixed).norm() < 1e-10 * scale, "Anderson: {:e} of the fixed point's norm off", (u - fixed).norm() / scale);
        assert!((plain - fixed).norm() > 0.5 * scale, "the plain iteration: {:e}", (plain - fixed).norm() / scale);
    }
}
