//! Conjugate unscented transformation (CUT) point sets for a standard
//! normal in `d` dimensions (docs/METHODS.md §6; Adurthi, Singla and Singh):
//! symmetric points with positive weights that integrate every monomial
//! up to degree 5 (CUT4) or 7 (CUT6) exactly.
//!
//! The points are the origin (weight `w₀`), `r₁(±eᵢ)` (`w₁`, 2d points),
//! `r₂(±1, …, ±1)` (`w₂`, 2ᵈ points) and, for CUT6,
//! `r₃(±eᵢ ± eⱼ ± eₖ)` over `i < j < k` (`w₃`, 8·C(d, 3) points). Their
//! symmetry makes every odd moment vanish; the even ones up to the rule's
//! order are the moment constraint equations, solved here:
//!
//! - CUT4, with `a = r₁²`, `b = r₂²`: `2ᵈ b² w₂ = 1`, `2a² w₁ = 2`
//!   (fourth moments), `2a w₁ + 2ᵈ b w₂ = 1` and the closing
//!   `2a³ w₁ + 2ᵈ b³ w₂ = 15` reduce to `b = a/(a − 2)` and
//!   `g(a) = 2a + a/(a − 2) − 15 = 0`.
//! - CUT6, with `A = 4(d−1)(d−2)`, `c = r₃⁶ w₃`, `u = r₂²`, `s = r₃²`,
//!   `W = 2ᵈ w₂`: the sixth moments give `c = 1/(4(d − 3))` and
//!   `W u³ = (d − 5)/(d − 3)`; `E[ξᵢ²ξⱼ²] = 1` gives `s` from `u`; the
//!   axis moments `mₖ = 2aᵏw₁` (k = 1, 2, 3) then follow from the first,
//!   second and fourth equations, and `u` is the root of
//!   `h(u) = m₂² − m₁m₃` (the three are one geometric sequence of ratio `a`).
//!
//! Each one-dimensional equation is scanned for every sign change and
//! each root refined by bisection to the last bit; the solution kept has
//! every weight positive and, among such, the smallest largest point norm.
//! [`CutRule::moment_residual`] then checks every monomial up to the
//! rule's exact degree, not only the equations solved.

use crate::uq::multi_indices;

/// Why no rule is given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CutError {
    /// Only CUT4 and CUT6 are offered.
    #[error("CUT order {0} is not offered: choose 4 or 6")]
    UnknownOrder(u32),
    /// No input.
    #[error("a CUT rule needs at least one dimension")]
    Dimension(usize),
    /// The equations have no solution with every weight positive.
    #[error("CUT{order} has no solution with every weight positive in {dim} dimensions (of d = 1..=16 it has one for {range})")]
    NoPositiveSolution {
        /// The rule's order.
        order: u32,
        /// The dimension asked.
        dim: usize,
        /// The dimensions that have one, e.g. "1..=11".
        range: String,
    },
}

/// A CUT rule: its parameters and its points.
#[derive(Debug, Clone, PartialEq)]
pub struct CutRule {
    /// 4 or 6.
    pub order: u32,
    /// Dimension d.
    pub dim: usize,
    /// `r₁, r₂` (and `r₃` for CUT6).
    pub radii: Vec<f64>,
    /// `w₀, w₁, w₂` (and `w₃`): the weight of each point of a family.
    pub weights: Vec<f64>,
    /// The points, row by row, the origin first.
    pub points: Vec<Vec<f64>>,
    /// The weight of each point.
    pub point_weights: Vec<f64>,
}

/// Roots of `f` on `(lo, hi)`: every sign change of a geometric grid of
/// `n` points, refined by bisection until the bracket stops shrinking.
fn roots(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let grid: Vec<f64> = (0..=n).map(|k| lo * (hi / lo).powf(k as f64 / n as f64)).collect();
    let mut out = Vec::new();
    for w in grid.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let (fa, fb) = (f(a), f(b));
        if !(fa.is_finite() && fb.is_finite()) || fa.signum() == fb.signum() {
            continue;
        }
        let neg_at_a = fa < 0.0;
        loop {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if (f(m) < 0.0) == neg_at_a {
                a = m;
            } else {
                b = m;
            }
        }
        out.push(0.5 * (a + b));
    }
    out
}

/// `n choose k`.
fn choose(n: usize, k: usize) -> usize {
    if k > n {
        return 0;
    }
    (0..k).fold(1, |acc, i| acc * (n - i) / (i + 1))
}

/// The candidate (radii, weights) of CUT4 in `d` dimensions.
fn cut4_candidates(d: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let g = |a: f64| 2.0 * a + a / (a - 2.0) - 15.0;
    roots(g, 2.0 + 1e-9, 1e3, 4000)
        .into_iter()
        .map(|a| {
            let b = a / (a - 2.0);
            let (w1, w2) = (1.0 / (a * a), 1.0 / (2f64.powi(d as i32) * b * b));
            let w0 = 1.0 - 2.0 * d as f64 * w1 - 2f64.powi(d as i32) * w2;
            (vec![a.sqrt(), b.sqrt()], vec![w0, w1, w2])
        })
        .collect()
}

/// The candidate (radii, weights) of CUT6 in `d` dimensions (d ≥ 4: the
/// sixth moments need four axes).
fn cut6_candidates(d: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    if d < 4 {
        return Vec::new();
    }
    let df = d as f64;
    let (c, k, big_a) = (1.0 / (4.0 * (df - 3.0)), (df - 5.0) / (df - 3.0), 4.0 * (df - 1.0) * (df - 2.0));
    // s, m₁, m₂, m₃ at u; None where s would not be positive.
    let parts = move |u: f64| -> Option<[f64; 4]> {
        let den = 1.0 - k / u;
        if den <= 0.0 {
            return None;
        }
        let s = 8.0 * (df - 2.0) * c / den;
        Some([s, 1.0 - k / (u * u) - big_a * c / (s * s), 3.0 - k / u - big_a * c / s, 15.0 - k - big_a * c])
    };
    let h = |u: f64| parts(u).map_or(f64::NAN, |[_, m1, m2, m3]| m2 * m2 - m1 * m3);
    let lo = k.max(0.0) + 1e-9;
    roots(h, lo, 1e2, 20_000)
        .into_iter()
        .filter_map(|u| {
            let [s, m1, m2, _] = parts(u)?;
            let a = m2 / m1;
            if !(a > 0.0 && u > 0.0) {
                return None;
            }
            let w1 = m1 / (2.0 * a);
            let w2 = k / (u * u * u) / 2f64.powi(d as i32);
            let w3 = c / (s * s * s);
            let w0 = 1.0 - 2.0 * df * w1 - 2f64.powi(d as i32) * w2 - 4.0 * df * (df - 1.0) * (df - 2.0) / 3.0 * w3;
            Some((vec![a.sqrt(), u.sqrt(), s.sqrt()], vec![w0, w1, w2, w3]))
        })
        .collect()
}

/// The largest point norm of a candidate.
fn reach(d: usize, radii: &[f64]) -> f64 {
    let mut r = radii[0].max(radii[1] * (d as f64).sqrt());
    if let Some(r3) = radii.get(2) {
        r = r.max(r3 * 3f64.sqrt());
    }
    r
}

/// The dimensions of 1..=16 where CUT`order` has a positive solution.
pub fn positive_dimensions(order: u32) -> Vec<usize> {
    (1..=16).filter(|&d| positive_solution(order, d).is_some()).collect()
}

fn positive_solution(order: u32, d: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    let candidates = match order {
        4 => cut4_candidates(d),
        6 => cut6_candidates(d),
        _ => return None,
    };
    candidates.into_iter().filter(|(_, w)| w.iter().all(|x| *x > 0.0)).min_by(|a, b| reach(d, &a.0).total_cmp(&reach(d, &b.0)))
}

fn range_text(ds: &[usize]) -> String {
    match (ds.first(), ds.last()) {
        (Some(a), Some(b)) if b - a + 1 == ds.len() => format!("{a}..={b}"),
        (Some(_), Some(_)) => ds.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "),
        _ => "none".into(),
    }
}

impl CutRule {
    /// CUT`order` in `dim` dimensions.
    pub fn new(order: u32, dim: usize) -> Result<CutRule, CutError> {
        if order != 4 && order != 6 {
            return Err(CutError::UnknownOrder(order));
        }
        if dim == 0 {
            return Err(CutError::Dimension(dim));
        }
        // Beyond 16 the origin's weight only falls further (and 2ᵈ points
        // are past any flight budget): not searched.
        let solution = if dim <= 16 { positive_solution(order, dim) } else { None };
        let (radii, weights) =
            solution.ok_or_else(|| CutError::NoPositiveSolution { order, dim, range: range_text(&positive_dimensions(order)) })?;
        let mut points = vec![vec![0.0; dim]];
        let mut point_weights = vec![weights[0]];
        for i in 0..dim {
            for sign in [1.0, -1.0] {
                let mut p = vec![0.0; dim];
                p[i] = sign * radii[0];
                points.push(p);
                point_weights.push(weights[1]);
            }
        }
        for m in 0..1usize << dim {
            points.push((0..dim).map(|i| if m >> i & 1 == 0 { radii[1] } else { -radii[1] }).collect());
            point_weights.push(weights[2]);
        }
        if order == 6 {
            for i in 0..dim {
                for j in i + 1..dim {
                    for k in j + 1..dim {
                        for m in 0..8 {
                            let mut p = vec![0.0; dim];
                            for (bit, axis) in [i, j, k].into_iter().enumerate() {
                                p[axis] = if m >> bit & 1 == 0 { radii[2] } else { -radii[2] };
                            }
                            points.push(p);
                            point_weights.push(weights[3]);
                        }
                    }
                }
            }
        }
        Ok(CutRule { order, dim, radii, weights, points, point_weights })
    }

    /// Points: `2d + 2ᵈ + 1`, plus `8·C(d, 3)` for CUT6.
    pub fn expected_points(order: u32, dim: usize) -> usize {
        2 * dim + (1 << dim) + 1 + if order == 6 { 8 * choose(dim, 3) } else { 0 }
    }

    /// The highest degree the rule integrates exactly: 5 for CUT4, 7 for
    /// CUT6 (every even moment up to 4 or 6, every odd one by symmetry).
    pub fn exact_degree(&self) -> usize {
        self.order as usize + 1
    }

    /// The largest error `|Σ w_q ξ_q^α − E[ξ^α]|` over every monomial
    /// `ξ^α` with `|α| ≤` [`CutRule::exact_degree`], the exact moment being
    /// `Π (αᵢ − 1)!!` when every `αᵢ` is even, else 0.
    pub fn moment_residual(&self) -> f64 {
        let d = self.exact_degree();
        let powers: Vec<Vec<Vec<f64>>> = self
            .points
            .iter()
            .map(|p| p.iter().map(|x| (0..=d).scan(1.0, |acc, _| Some(std::mem::replace(acc, *acc * x))).collect()).collect())
            .collect();
        multi_indices(self.dim, d)
            .iter()
            .map(|alpha| {
                let exact: f64 = alpha.iter().map(|&a| if a % 2 == 1 { 0.0 } else { double_factorial(a as i64 - 1) }).product();
                let sum: f64 = powers
                    .iter()
                    .zip(&self.point_weights)
                    .map(|(pw, w)| w * alpha.iter().enumerate().map(|(i, &a)| pw[i][a as usize]).product::<f64>())
                    .sum();
                (sum - exact).abs()
            })
            .fold(0.0, f64::max)
    }
}

/// `n!! = n (n − 2) …`, 1 for n ≤ 0.
fn double_factorial(n: i64) -> f64 {
    if n <= 0 {
        1.0
    } else {
        n as f64 * double_factorial(n - 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_rule_offered_integrates_its_monomials_with_positive_weights() {
        for order in [4, 6] {
            for d in positive_dimensions(order) {
                if (1usize << d) > 4096 {
                    continue; // 2ᵈ points: the residual sum grows past a unit test's budget
                }
                let r = CutRule::new(order, d).unwrap();
                assert_eq!(r.points.len(), CutRule::expected_points(order, d), "CUT{order} d = {d}");
                assert!(r.point_weights.iter().all(|w| *w > 0.0));
                let res = r.moment_residual();
                assert!(res < 1e-12, "CUT{order} d = {d}: residual {res:e}");
                // Symmetric: every point's mirror is a point of the same weight.
                for (p, w) in r.points.iter().zip(&r.point_weights) {
                    let m: Vec<f64> = p.iter().map(|x| -x).collect();
                    assert!(r.points.iter().zip(&r.point_weights).any(|(q, v)| *q == m && v == w));
                }
            }
        }
    }

    #[test]
    fn the_thesis_sizes_and_the_positive_ranges() {
        assert_eq!(CutRule::new(4, 6).unwrap().points.len(), 77);
        assert_eq!(CutRule::new(6, 9).unwrap().points.len(), 1203);
        assert_eq!(positive_dimensions(4), (1..=11).collect::<Vec<_>>());
        assert_eq!(positive_dimensions(6), (6..=9).collect::<Vec<_>>());
        // CUT4's closed form: a² − 9a + 15 = 0, a = (9 + √21)/2.
        let r = CutRule::new(4, 6).unwrap();
        assert!((r.radii[0] * r.radii[0] - (9.0 + 21f64.sqrt()) / 2.0).abs() < 1e-13);
    }

    #[test]
    fn rules_that_cannot_be_are_refused_by_name() {
        assert_eq!(CutRule::new(5, 3).unwrap_err(), CutError::UnknownOrder(5));
        assert_eq!(CutRule::new(4, 0).unwrap_err(), CutError::Dimension(0));
        let e = CutRule::new(6, 10).unwrap_err().to_string();
        assert!(e.contains("CUT6") && e.contains("10 dimensions") && e.contains("6..=9"), "{e}");
        assert!(CutRule::new(6, 39).unwrap_err().to_string().contains("39 dimensions"));
        assert!(CutRule::new(4, 12).unwrap_err().to_string().contains("1..=11"));
    }
}
