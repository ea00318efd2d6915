//! Three-vectors as `[f64; 3]`: the few operations the simulator's
//! geometry needs, in one place (components summed in index order, so
//! every caller gets the same bits).

/// A three-vector, km, km/s or dimensionless.
pub type V3 = [f64; 3];

/// `a · b`.
pub fn dot(a: &V3, b: &V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a × b`.
pub fn cross(a: &V3, b: &V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `a − b`.
pub fn sub(a: &V3, b: &V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `‖a‖`.
pub fn norm(a: &V3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / ‖a‖`.
pub fn unit(a: &V3) -> V3 {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cross_product_is_orthogonal_and_right_handed() {
        let (a, b) = ([1.0, 2.0, 3.0], [-4.0, 0.5, 2.0]);
        let c = cross(&a, &b);
        assert_eq!((dot(&c, &a), dot(&c, &b)), (0.0, 0.0));
        assert_eq!(cross(&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        // |a × b|² = |a|²|b|² − (a·b)² (Lagrange's identity).
        assert!((dot(&c, &c) - (dot(&a, &a) * dot(&b, &b) - dot(&a, &b).powi(2))).abs() < 1e-12);
        assert!((norm(&unit(&a)) - 1.0).abs() < 1e-15);
    }
}
