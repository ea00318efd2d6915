//! Polynomial chaos expansions of outputs, `y(ξ) ≈ Σ_α c_α ψ_α(ξ)`
//! (docs/METHODS.md §6), fitted two ways:
//!
//! - by quadrature on a CUT rule, `c_α = Σ_q w_q y(ξ_q) ψ_α(ξ_q)`: exact
//!   for a polynomial `y` of degree ≤ p when the rule integrates degree
//!   2p, so CUT4 (degree 5) allows p ≤ 2 and CUT6 (degree 7) p ≤ 3;
//! - by least squares on sampled inputs, `min ‖Ψc − y‖` with
//!   `Ψ_{nα} = ψ_α(ξ_n)`, through the SVD of Ψ, whose condition number is
//!   reported.
//!
//! Mean `c₀`, variance `Σ_{α≠0} c_α²` (the basis is orthonormal).

use crate::uq::cut::CutRule;
use crate::uq::hermite::Basis;
use nalgebra::{DMatrix, DVector};

/// Why an expansion cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PceError {
    /// The rule does not integrate `ψ_α ψ_β` of this order exactly.
    #[error("PCE order {order} is too high for CUT{rule}: its coefficients need exact integration to degree {need}, CUT{rule} is exact to degree {has}, so at most order {max}")]
    OrderTooHigh {
        /// p asked.
        order: usize,
        /// The rule's order.
        rule: u32,
        /// 2p.
        need: usize,
        /// The rule's exact degree.
        has: usize,
        /// The highest p allowed.
        max: usize,
    },
    /// Fewer regression samples than terms.
    #[error("least squares needs at least as many samples as terms: {samples} samples for {terms} terms (order {order} in {dim} inputs); give at least {terms}, better twice that")]
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// Terms L.
        terms: usize,
        /// p.
        order: usize,
        /// d.
        dim: usize,
    },
    /// The regression matrix has no full rank.
    #[error("the regression matrix is rank-deficient (condition number {0:.3e})")]
    Singular(f64),
    /// Inputs and outputs do not pair.
    #[error("{outputs} output rows for {inputs} input points")]
    Mismatch {
        /// Output rows.
        outputs: usize,
        /// Input points.
        inputs: usize,
    },
}

/// One output's expansion on a [`Basis`].
#[derive(Debug, Clone, PartialEq)]
pub struct Expansion {
    /// `c_α` in the basis' order.
    pub coeffs: Vec<f64>,
}

/// Refuse an order the rule cannot integrate.
pub fn check_order(rule_order: u32, rule_degree: usize, order: usize) -> Result<(), PceError> {
    if 2 * order > rule_degree {
        return Err(PceError::OrderTooHigh { order, rule: rule_order, need: 2 * order, has: rule_degree, max: rule_degree / 2 });
    }
    Ok(())
}

/// Expansions of every output column of `ys` (one row per point of
/// `rule`) by quadrature.
pub fn quadrature(basis: &Basis, rule: &CutRule, ys: &[Vec<f64>]) -> Result<Vec<Expansion>, PceError> {
    check_order(rule.order, rule.exact_degree(), basis.order)?;
    if ys.len() != rule.points.len() {
        return Err(PceError::Mismatch { outputs: ys.len(), inputs: rule.points.len() });
    }
    let outputs = ys.first().map_or(0, Vec::len);
    let mut c = vec![vec![0.0; basis.len()]; outputs];
    let mut psi = vec![0.0; basis.len()];
    for ((xi, w), y) in rule.points.iter().zip(&rule.point_weights).zip(ys) {
        basis.eval_into(xi, &mut psi);
        for (co, yo) in c.iter_mut().zip(y) {
            for (ca, pa) in co.iter_mut().zip(&psi) {
                *ca += w * yo * pa;
            }
        }
    }
    Ok(c.into_iter().map(|coeffs| Expansion { coeffs }).collect())
}

/// Expansions fitted by least squares, and the condition number of Ψ.
#[derive(Debug, Clone, PartialEq)]
pub struct Regression {
    /// Per output.
    pub expansions: Vec<Expansion>,
    /// `σ_max/σ_min` of Ψ.
    pub condition: f64,
}

/// Expansions of every output column of `ys` on the samples `xi`.
pub fn least_squares(basis: &Basis, xi: &[Vec<f64>], ys: &[Vec<f64>]) -> Result<Regression, PceError> {
    if ys.len() != xi.len() {
        return Err(PceError::Mismatch { outputs: ys.len(), inputs: xi.len() });
    }
    if xi.len() < basis.len() {
        return Err(PceError::TooFewSamples { samples: xi.len(), terms: basis.len(), order: basis.order, dim: basis.dim });
    }
    let (n, l) = (xi.len(), basis.len());
    let mut psi = DMatrix::zeros(n, l);
    let mut row = vec![0.0; l];
    for (i, x) in xi.iter().enumerate() {
        basis.eval_into(x, &mut row);
        for (j, v) in row.iter().enumerate() {
            psi[(i, j)] = *v;
        }
    }
    let svd = psi.svd(true, true);
    let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
    let condition = smax / smin;
    if !(condition.is_finite() && condition < 1e12) {
        return Err(PceError::Singular(condition));
    }
    let outputs = ys.first().map_or(0, Vec::len);
    let mut expansions = Vec::with_capacity(outputs);
    for o in 0..outputs {
        let y = DVector::from_iterator(n, ys.iter().map(|r| r[o]));
        let c = svd.solve(&y, 0.0).map_err(|_| PceError::Singular(condition))?;
        expansions.push(Expansion { coeffs: c.iter().copied().collect() });
    }
    Ok(Regression { expansions, condition })
}

impl Expansion {
    /// `E[y] = c₀`.
    pub fn mean(&self) -> f64 {
        self.coeffs.first().copied().unwrap_or(0.0)
    }

    /// `σ = √(Σ_{α≠0} c_α²)`.
    pub fn std(&self) -> f64 {
        self.coeffs.iter().skip(1).map(|c| c * c).sum::<f64>().sqrt()
    }

    /// `Σ c_α ψ_α` for the basis values `psi`.
    pub fn value(&self, psi: &[f64]) -> f64 {
        self.coeffs.iter().zip(psi).map(|(c, p)| c * p).sum()
    }

    /// Per order k = 1…p: `√(Σ_{|α|=k} c_α²) / σ`, the share of the
    /// standard deviation each order carries (the convergence check: it
    /// should fall with k).
    pub fn decay(&self, basis: &Basis) -> Vec<f64> {
        let s = self.std();
        (1..=basis.order)
            .map(|k| {
                let e: f64 = self.coeffs.iter().enumerate().filter(|(j, _)| basis.degree(*j) == k).map(|(_, c)| c * c).sum();
                if s > 0.0 {
                    e.sqrt() / s
                } else {
                    0.0
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    /// A polynomial of degree 3 in 6 inputs, written in monomials.
    fn cubic(x: &[f64]) -> f64 {
        1.5 + 2.0 * x[0] - 0.5 * x[1] * x[2] + 0.25 * x[3].powi(3) + x[4] * x[4] - 0.75 * x[0] * x[5] * x[5]
    }

    /// Its exact mean and variance under N(0, I), from its Hermite form
    /// (x³ = √6ψ₃ + 3x, x² = √2ψ₂ + 1): the constant 2.5 and the terms
    /// 1.25x₀, −0.5x₁x₂, 0.75x₃, 0.25√6ψ₃(x₃), √2ψ₂(x₄), −0.75√2x₀ψ₂(x₅),
    /// whose squared coefficients sum to the variance, 5.875.
    fn exact_moments() -> (f64, f64) {
        (2.5, 5.875)
    }

    #[test]
    fn a_polynomial_map_is_recovered_exactly_by_quadrature_and_by_least_squares() {
        let (mean, var) = exact_moments();
        let basis = Basis::new(6, 3);
        // CUT6 needs d ≥ 6 for a positive solution; order 3 needs degree 6.
        let rule = CutRule::new(6, 6).unwrap();
        let ys: Vec<Vec<f64>> = rule.points.iter().map(|x| vec![cubic(x)]).collect();
        let e = &quadrature(&basis, &rule, &ys).unwrap()[0];
        assert!((e.mean() - mean).abs() < 1e-12, "{}", e.mean());
        assert!((e.std() * e.std() - var).abs() < 1e-11, "{} against {var}", e.std() * e.std());
        // The expansion reproduces the map anywhere.
        let x = [0.3, -1.2, 0.8, 2.0, -0.4, 1.1];
        assert!((e.value(&basis.eval(&x)) - cubic(&x)).abs() < 1e-11);
        // Least squares on random inputs recovers the same coefficients.
        let mut s = Stream::new(7, 0);
        let xi: Vec<Vec<f64>> = (0..200).map(|_| (0..6).map(|_| s.normal()).collect()).collect();
        let ys: Vec<Vec<f64>> = xi.iter().map(|x| vec![cubic(x)]).collect();
        let r = least_squares(&basis, &xi, &ys).unwrap();
        for (a, b) in r.expansions[0].coeffs.iter().zip(&e.coeffs) {
            assert!((a - b).abs() < 1e-9, "{a} against {b}");
        }
        assert!(r.condition > 1.0 && r.condition < 1e3, "{}", r.condition);
        // All of the variance is in orders 1 and 3 and 2: nothing beyond.
        let d = e.decay(&basis);
        assert!((d.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_basis_is_orthonormal_under_the_rule_up_to_its_exact_degree() {
        for (order, dim) in [(4, 6), (6, 9)] {
            let rule = CutRule::new(order, dim).unwrap();
            let p = rule.exact_degree();
            let basis = Basis::new(dim, p);
            let vals: Vec<Vec<f64>> = rule.points.iter().map(|x| basis.eval(x)).collect();
            let mut worst: f64 = 0.0;
            for a in 0..basis.len() {
                for b in a..basis.len() {
                    if basis.degree(a) + basis.degree(b) > p {
                        continue;
                    }
                    let g: f64 = vals.iter().zip(&rule.point_weights).map(|(v, w)| w * v[a] * v[b]).sum();
                    worst = worst.max((g - if a == b { 1.0 } else { 0.0 }).abs());
                }
            }
            assert!(worst < 1e-12, "CUT{order} d = {dim}: {worst:e}");
        }
    }

    #[test]
    fn orders_and_sample_counts_that_cannot_work_are_refused() {
        let rule = CutRule::new(4, 6).unwrap();
        let e = quadrature(&Basis::new(6, 3), &rule, &[]).unwrap_err();
        assert_eq!(e, PceError::OrderTooHigh { order: 3, rule: 4, need: 6, has: 5, max: 2 });
        let xi = vec![vec![0.0; 6]; 10];
        let e = least_squares(&Basis::new(6, 2), &xi, &vec![vec![1.0]; 10]).unwrap_err();
        assert!(e.to_string().contains("10 samples for 28 terms"), "{e}");
        let e = least_squares(&Basis::new(2, 1), &vec![vec![0.0, 0.0]; 5], &vec![vec![1.0]; 5]).unwrap_err();
        assert!(matches!(e, PceError::Singular(_)), "{e}");
    }
}
