//! Independent reference algorithms for the tests: plain dense linear
//! algebra on `Vec`s, written for clarity rather than speed, sharing no
//! code with the flight library.
#![allow(dead_code, clippy::needless_range_loop, clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub use guidance_core::fixtures::SplitMix64;

/// Dense matrix as rows.
pub type Mat = Vec<Vec<f64>>;

/// Solve `a x = b` by Gaussian elimination with partial pivoting
/// (Golub & Van Loan Alg. 3.4.1). Panics on an exactly singular matrix.
pub fn gauss_solve(mut a: Mat, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs())).unwrap();
        a.swap(k, p);
        b.swap(k, p);
        assert!(a[k][k] != 0.0, "singular reference system");
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            for j in k..n {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - s) / a[k][k];
    }
    x
}

pub fn matvec(a: &Mat, x: &[f64]) -> Vec<f64> {
    a.iter().map(|r| r.iter().zip(x).map(|(p, q)| p * q).sum()).collect()
}

pub fn transpose(a: &Mat) -> Mat {
    let (m, n) = (a.len(), a.first().map_or(0, Vec::len));
    (0..n).map(|j| (0..m).map(|i| a[i][j]).collect()).collect()
}

pub fn matmul(a: &Mat, b: &Mat) -> Mat {
    let bt = transpose(b);
    a.iter().map(|r| bt.iter().map(|c| r.iter().zip(c).map(|(p, q)| p * q).sum()).collect()).collect()
}

pub fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

pub fn dist(x: &[f64], y: &[f64]) -> f64 {
    norm(&x.iter().zip(y).map(|(a, b)| a - b).collect::<Vec<_>>())
}

/// Minimum-norm solution of `a x = b` (full row rank) from the KKT system
/// `[[αI, aᵀ], [a, 0]] [x; λ] = [0; b]`. Any `α > 0` gives the same `x`
/// (`x = −aᵀλ/α`); `α = max |aᵢⱼ|` balances the blocks (Björck,
/// *Numerical Methods for Least Squares Problems*, §2.5.3).
pub fn kkt_min_norm(a: &Mat, b: &[f64]) -> Vec<f64> {
    let (m, n) = (a.len(), a[0].len());
    let alpha = a.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    let mut k = vec![vec![0.0; n + m]; n + m];
    for i in 0..n {
        k[i][i] = alpha;
    }
    for (r, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            k[j][n + r] = *v;
            k[n + r][j] = *v;
        }
    }
    let mut rhs = vec![0.0; n + m];
    rhs[n..].copy_from_slice(b);
    gauss_solve(k, rhs)[..n].to_vec()
}

/// Least-squares solution of `a x ≈ b` (full column rank) from the normal
/// equations `aᵀa x = aᵀb`.
pub fn normal_equations(a: &Mat, b: &[f64]) -> Vec<f64> {
    let at = transpose(a);
    gauss_solve(matmul(&at, a), matvec(&at, b))
}

/// 2-norm condition number of a full-row-rank `a` from the extreme
/// eigenvalues of `a aᵀ` (power and inverse iteration, 200 steps each):
/// `κ(a) = √(λmax/λmin)`. An estimate good to a few per cent, enough to
/// tell well-posed test problems from ill-posed ones.
pub fn condition(a: &Mat) -> f64 {
    let g = matmul(a, &transpose(a));
    let m = g.len();
    let mut v = vec![1.0; m];
    let mut w = vec![1.0; m];
    let (mut big, mut small) = (0.0, 0.0);
    for _ in 0..200 {
        let gv = matvec(&g, &v);
        big = norm(&gv) / norm(&v);
        v = gv.iter().map(|x| x / norm(&gv)).collect();
        let gw = gauss_solve(g.clone(), w.clone());
        small = norm(&w) / norm(&gw);
        w = gw.iter().map(|x| x / norm(&gw)).collect();
    }
    (big / small).sqrt()
}
