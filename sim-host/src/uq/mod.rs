//! Uncertainty quantification without Monte Carlo (docs/METHODS.md §6): the
//! CUT quadrature points ([`cut`]), the Hermite chaos basis
//! ([`hermite`]), expansions fitted by quadrature or least squares
//! ([`pce`]), and the run that flies the points through a campaign's
//! sample machinery and samples the surrogate ([`run`]).

pub mod cut;
pub mod hermite;
pub mod pce;
pub mod report;
pub mod run;

/// Every multi-index `α ∈ ℕᵈ` with `|α| ≤ order`, graded: by total
/// degree, and within one degree with the first input's exponent
/// highest first (graded reverse-lexicographic).
pub fn multi_indices(dim: usize, order: usize) -> Vec<Vec<u8>> {
    fn of_degree(dim: usize, degree: usize, prefix: &mut Vec<u8>, out: &mut Vec<Vec<u8>>) {
        if dim == 1 {
            prefix.push(degree as u8);
            out.push(prefix.clone());
            prefix.pop();
            return;
        }
        for first in (0..=degree).rev() {
            prefix.push(first as u8);
            of_degree(dim - 1, degree - first, prefix, out);
            prefix.pop();
        }
    }
    let mut out = Vec::new();
    if dim == 0 {
        return vec![Vec::new()];
    }
    for degree in 0..=order {
        of_degree(dim, degree, &mut Vec::with_capacity(dim), &mut out);
    }
    out
}
