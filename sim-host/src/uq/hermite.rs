//! The polynomial chaos basis of a standard normal (docs/METHODS.md §6):
//! products of normalised probabilists' Hermite polynomials,
//! `ψ_α(ξ) = Π ψ_{αᵢ}(ξᵢ)`, `ψₙ = Heₙ/√(n!)`, over the multi-indices of
//! total order `|α| ≤ p` in graded order ([`crate::uq::multi_indices`]).
//! Under the standard normal `E[ψ_α ψ_β] = δ_αβ`.

use crate::uq::multi_indices;

/// `ψ₀(x) … ψ_p(x)`, from `He₀ = 1`, `He₁ = x`,
/// `He_{n+1} = x Heₙ − n He_{n−1}`, each divided by `√(n!)`.
pub fn normalised(x: f64, p: usize) -> Vec<f64> {
    let mut he = vec![1.0; p + 1];
    if p >= 1 {
        he[1] = x;
    }
    for n in 1..p {
        he[n + 1] = x * he[n] - n as f64 * he[n - 1];
    }
    let mut fact = 1.0;
    for (n, h) in he.iter_mut().enumerate() {
        if n > 0 {
            fact *= n as f64;
        }
        *h /= fact.sqrt();
    }
    he
}

/// The basis of total order `order` in `dim` inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Basis {
    /// Inputs d.
    pub dim: usize,
    /// Total order p.
    pub order: usize,
    /// The multi-indices, graded: `(p + d)!/(p! d!)` of them.
    pub indices: Vec<Vec<u8>>,
}

impl Basis {
    /// Every `α` with `|α| ≤ order`.
    pub fn new(dim: usize, order: usize) -> Basis {
        Basis { dim, order, indices: multi_indices(dim, order) }
    }

    /// Terms L.
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// No term (never: `ψ₀` is always there).
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Every `ψ_α(ξ)`, in the basis' order, into `out`.
    pub fn eval_into(&self, xi: &[f64], out: &mut [f64]) {
        let per_axis: Vec<Vec<f64>> = xi.iter().map(|x| normalised(*x, self.order)).collect();
        for (o, alpha) in out.iter_mut().zip(&self.indices) {
            *o = alpha.iter().enumerate().map(|(i, &a)| per_axis[i][a as usize]).product();
        }
    }

    /// Every `ψ_α(ξ)`.
    pub fn eval(&self, xi: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.len()];
        self.eval_into(xi, &mut out);
        out
    }

    /// Total order of term `k`.
    pub fn degree(&self, k: usize) -> usize {
        self.indices.get(k).map_or(0, |a| a.iter().map(|x| *x as usize).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_polynomials_are_the_textbook_ones() {
        // He₂ = x² − 1, He₃ = x³ − 3x, He₄ = x⁴ − 6x² + 3.
        let x = 0.7f64;
        let p = normalised(x, 4);
        assert_eq!(p[0], 1.0);
        assert_eq!(p[1], x);
        assert!((p[2] - (x * x - 1.0) / 2f64.sqrt()).abs() < 1e-15);
        assert!((p[3] - (x.powi(3) - 3.0 * x) / 6f64.sqrt()).abs() < 1e-15);
        assert!((p[4] - (x.powi(4) - 6.0 * x * x + 3.0) / 24f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn the_basis_has_the_binomial_count_in_graded_order() {
        let b = Basis::new(9, 3);
        assert_eq!(b.len(), 220); // 12!/(3! 9!)
        assert!(b.indices.windows(2).all(|w| w[0].iter().map(|x| *x as u32).sum::<u32>() <= w[1].iter().map(|x| *x as u32).sum::<u32>()));
        assert_eq!(b.indices[0], vec![0; 9]);
        assert_eq!(b.degree(219), 3);
    }
}
