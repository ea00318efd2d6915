//! Small dense kernels on slices, shared by the guidance solvers.
//!
//! Every routine works on the leading `m` rows/columns of storage sized at
//! compile time. Access goes through iterators and `get`, so an index that
//! is out of range (impossible when the caller respects `m ≤ capacity`)
//! reads as NaN and is caught by the callers' finiteness checks instead of
//! panicking.

/// `Σ aᵢ bᵢ` over the common length, summed left to right.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y)
}

/// `y ← y + α x` over the common length.
pub fn axpy(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Euclidean norm.
pub fn norm(a: &[f64]) -> f64 {
    libm::sqrt(dot(a, a))
}

/// Read `a[i]`, NaN when out of range.
pub fn at(a: &[f64], i: usize) -> f64 {
    a.get(i).copied().unwrap_or(f64::NAN)
}

/// A Cholesky factorisation stopped at a pivot that is not safely positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PivotTooSmall {
    /// Row of the failing pivot.
    pub index: usize,
    /// The pivot divided by the original diagonal entry (1 for an
    /// orthogonal row, 0 for a row in the span of the previous ones).
    pub ratio: f64,
}

/// In-place Cholesky `G = L Lᵀ` of the leading `m × m` block (lower triangle
/// read and overwritten; Golub & Van Loan Alg. 4.2.1, row-oriented).
///
/// Pivot check: the pivot of row `i` is `dᵢ = Gᵢᵢ − Σₖ Lᵢₖ²`. For a Gram
/// matrix `G = AAᵀ`, `dᵢ / Gᵢᵢ = sin²θᵢ`, θᵢ the angle between row `i` of
/// `A` and the span of the rows before it. A ratio below `pivot_tol` (or a
/// non-finite pivot) stops the factorisation: the system is numerically
/// rank deficient or too ill-conditioned for the normal-equation path.
pub fn cholesky<const R: usize>(g: &mut [[f64; R]; R], m: usize, pivot_tol: f64) -> Result<(), PivotTooSmall> {
    for i in 0..m.min(R) {
        let (prev, rest) = g.split_at_mut(i);
        let Some(row_i) = rest.first_mut() else {
            break;
        };
        for (j, prev_j) in prev.iter().enumerate() {
            let lij = (row_i.get(j).copied().unwrap_or(f64::NAN) - dot(row_i.get(..j).unwrap_or(&[]), prev_j.get(..j).unwrap_or(&[])))
                / prev_j.get(j).copied().unwrap_or(f64::NAN);
            if let Some(slot) = row_i.get_mut(j) {
                *slot = lij;
            }
        }
        let head = row_i.get(..i).unwrap_or(&[]);
        let gii = row_i.get(i).copied().unwrap_or(f64::NAN);
        let d = gii - dot(head, head);
        let ratio = d / gii;
        if !(ratio.is_finite() && ratio > pivot_tol && gii > 0.0) {
            return Err(PivotTooSmall { index: i, ratio });
        }
        if let Some(slot) = row_i.get_mut(i) {
            *slot = libm::sqrt(d);
        }
    }
    Ok(())
}

/// Solve `L y = b` in place (forward substitution) with `L` the lower
/// triangle of the leading `m × m` block.
pub fn solve_lower<const R: usize>(l: &[[f64; R]; R], m: usize, b: &mut [f64]) {
    for (i, row) in l.iter().enumerate().take(m) {
        let (done, rest) = b.split_at_mut(i);
        if let Some(bi) = rest.first_mut() {
            *bi = (*bi - dot(row.get(..i).unwrap_or(&[]), done)) / at(row, i);
        }
    }
}

/// Solve `Lᵀ x = y` in place (back substitution) with `L` as in
/// [`solve_lower`].
pub fn solve_lower_transposed<const R: usize>(l: &[[f64; R]; R], m: usize, y: &mut [f64]) {
    for i in (0..m.min(R)).rev() {
        let mut s = at(y, i);
        for (k, lk) in l.iter().enumerate().take(m).skip(i + 1) {
            s -= at(lk, i) * at(y, k);
        }
        let lii = l.get(i).map_or(f64::NAN, |r| at(r, i));
        if let Some(yi) = y.get_mut(i) {
            *yi = s / lii;
        }
    }
}

/// A Householder reflector `H = I − τ v vᵀ`, `v = [1; tail]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflector {
    /// `τ = 2 / (vᵀv)`, 0 for the identity.
    pub tau: f64,
    /// `H x = α e₀`, `α = ‖x‖ ≥ 0`.
    pub alpha: f64,
}

/// Turn `x` into a reflector (Golub & Van Loan Alg. 5.1.1): on return
/// `x[0] = α = ‖x‖` and `x[1..]` holds the tail of `v` (the leading 1 is
/// implicit), so that `(I − τ v vᵀ) x_in = α e₀`. The choice of `v₀` avoids
/// cancellation for either sign of `x₀`.
pub fn make_reflector(x: &mut [f64]) -> Reflector {
    let Some((x0, tail)) = x.split_first_mut() else {
        return Reflector { tau: 0.0, alpha: 0.0 };
    };
    let sigma = dot(tail, tail);
    if sigma == 0.0 {
        // Already a multiple of e₀; make α non-negative with a sign flip
        // (τ = 2, v = e₀) when needed.
        let r = if *x0 < 0.0 { Reflector { tau: 2.0, alpha: -*x0 } } else { Reflector { tau: 0.0, alpha: *x0 } };
        *x0 = r.alpha;
        return r;
    }
    let mu = libm::sqrt(*x0 * *x0 + sigma);
    let v0 = if *x0 <= 0.0 { *x0 - mu } else { -sigma / (*x0 + mu) };
    let tau = 2.0 * v0 * v0 / (sigma + v0 * v0);
    for t in tail.iter_mut() {
        *t /= v0;
    }
    *x0 = mu;
    Reflector { tau, alpha: mu }
}

/// Apply `H = I − τ v vᵀ`, `v = [1; v_tail]`, to `y` in place.
pub fn apply_reflector(v_tail: &[f64], tau: f64, y: &mut [f64]) {
    if tau == 0.0 {
        return;
    }
    let Some((y0, ytail)) = y.split_first_mut() else {
        return;
    };
    let w = tau * (*y0 + dot(v_tail, ytail));
    *y0 -= w;
    axpy(ytail, -w, v_tail);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_reproduces_the_matrix() {
        // G = A Aᵀ for a fixed A; L Lᵀ must give G back to rounding.
        let a = [[1.0, 2.0, 0.5, -1.0], [0.3, -1.0, 2.0, 0.0], [2.0, 0.1, 0.2, 1.5]];
        let mut g = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] = dot(&a[i], &a[j]);
            }
        }
        let g0 = g;
        assert!(cholesky(&mut g, 3, 1e-12).is_ok());
        for i in 0..3 {
            for j in 0..=i {
                let s: f64 = (0..=j).map(|k| g[i][k] * g[j][k]).sum();
                assert!((s - g0[i][j]).abs() < 1e-14 * g0[i][i].abs().max(1.0));
            }
        }
    }

    #[test]
    fn cholesky_flags_a_dependent_row() {
        let a = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]];
        let mut g = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                g[i][j] = dot(&a[i], &a[j]);
            }
        }
        let e = cholesky(&mut g, 2, 1e-10).unwrap_err();
        assert_eq!(e.index, 1);
        assert!(e.ratio < 1e-14);
    }

    #[test]
    fn triangular_solves_invert_the_factor() {
        let l = [[2.0, 0.0, 0.0], [1.0, 3.0, 0.0], [-1.0, 0.5, 4.0]];
        let x = [1.0, -2.0, 0.25];
        let mut b = [0.0; 3];
        for i in 0..3 {
            b[i] = (0..=i).map(|k| l[i][k] * x[k]).sum();
        }
        solve_lower(&l, 3, &mut b);
        assert_eq!(b, x);
        let mut c = [0.0; 3];
        for i in 0..3 {
            c[i] = (i..3).map(|k| l[k][i] * x[k]).sum();
        }
        solve_lower_transposed(&l, 3, &mut c);
        for i in 0..3 {
            assert!((c[i] - x[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn reflector_maps_x_onto_e0_and_is_orthogonal() {
        for x_in in [[3.0, 4.0, 0.0, 12.0], [-3.0, 4.0, 1.0, 0.0], [-2.0, 0.0, 0.0, 0.0], [1e-300, 1.0, 0.0, 0.0]] {
            let mut x = x_in;
            let r = make_reflector(&mut x);
            let n = norm(&x_in);
            assert!((r.alpha - n).abs() <= 1e-15 * n);
            let tail = [x[1], x[2], x[3]];
            let mut y = x_in;
            apply_reflector(&tail, r.tau, &mut y);
            assert!((y[0] - n).abs() <= 1e-15 * n);
            for v in &y[1..] {
                assert!(v.abs() <= 1e-15 * n);
            }
            // H is an involution: applying it twice returns the input.
            apply_reflector(&tail, r.tau, &mut y);
            for (a, b) in y.iter().zip(&x_in) {
                assert!((a - b).abs() <= 1e-14 * n);
            }
        }
    }
}
