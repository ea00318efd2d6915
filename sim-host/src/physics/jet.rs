//! First-order jets (dual numbers) `v + d ε`, `ε² = 0`: evaluating a smooth
//! function on `Jet { v: t, d: 1 }` gives its value and its exact
//! derivative in one pass (forward-mode automatic differentiation). The
//! ephemeris uses them so that every velocity is the exact time derivative
//! of the analytic position, element rates included.

use core::ops::{Add, Div, Mul, Neg, Sub};

/// A value and its derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// Value.
    pub v: f64,
    /// Derivative.
    pub d: f64,
}

impl Jet {
    /// A constant (zero derivative).
    pub const fn constant(v: f64) -> Jet {
        Jet { v, d: 0.0 }
    }

    /// The independent variable at `v` (unit derivative).
    pub const fn variable(v: f64) -> Jet {
        Jet { v, d: 1.0 }
    }

    /// `√u`, with `d√u = du / (2√u)`.
    pub fn sqrt(self) -> Jet {
        let s = libm::sqrt(self.v);
        Jet { v: s, d: self.d / (2.0 * s) }
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, o: Jet) -> Jet {
        Jet { v: self.v + o.v, d: self.d + o.d }
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        Jet { v: self.v - o.v, d: self.d - o.d }
    }
}

impl Mul for Jet {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        Jet { v: self.v * o.v, d: self.d * o.v + self.v * o.d }
    }
}

impl Div for Jet {
    type Output = Jet;
    fn div(self, o: Jet) -> Jet {
        Jet { v: self.v / o.v, d: (self.d * o.v - self.v * o.d) / (o.v * o.v) }
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        Jet { v: -self.v, d: -self.d }
    }
}

impl Mul<Jet> for f64 {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        Jet { v: self * o.v, d: self * o.d }
    }
}

impl Add<f64> for Jet {
    type Output = Jet;
    fn add(self, o: f64) -> Jet {
        Jet { v: self.v + o, d: self.d }
    }
}

/// The arithmetic the ephemeris is written in: plain `f64` (positions
/// only, the force model's hot path) or [`Jet`] (positions and their exact
/// time derivatives).
pub trait Scalar: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    /// A constant.
    fn constant(v: f64) -> Self;
    /// `k · self`.
    fn scale(self, k: f64) -> Self;
    /// `(sin, cos)` together.
    fn sin_cos(self) -> (Self, Self);
    /// `√self`.
    fn sqrt(self) -> Self;
    /// The value part.
    fn value(self) -> f64;
}

impl Scalar for f64 {
    fn constant(v: f64) -> f64 {
        v
    }
    fn scale(self, k: f64) -> f64 {
        k * self
    }
    fn sin_cos(self) -> (f64, f64) {
        libm::sincos(self)
    }
    fn sqrt(self) -> f64 {
        libm::sqrt(self)
    }
    fn value(self) -> f64 {
        self
    }
}

impl Scalar for Jet {
    fn constant(v: f64) -> Jet {
        Jet::constant(v)
    }
    fn scale(self, k: f64) -> Jet {
        k * self
    }
    fn sin_cos(self) -> (Jet, Jet) {
        let (s, c) = libm::sincos(self.v);
        (Jet { v: s, d: c * self.d }, Jet { v: c, d: -s * self.d })
    }
    fn sqrt(self) -> Jet {
        Jet::sqrt(self)
    }
    fn value(self) -> f64 {
        self.v
    }
}

/// `m v` for a 3 × 3 matrix and a 3-vector of scalars.
pub fn rotate<S: Scalar>(m: &[[S; 3]; 3], v: &[S; 3]) -> [S; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

/// `m v` for a constant matrix.
pub fn rotate_const<S: Scalar>(m: &[[f64; 3]; 3], v: &[S; 3]) -> [S; 3] {
    [0, 1, 2].map(|i| v[0].scale(m[i][0]) + v[1].scale(m[i][1]) + v[2].scale(m[i][2]))
}

/// Active rotation about z by `a`: `[[c, −s, 0], [s, c, 0], [0, 0, 1]]`.
pub fn rot_z<S: Scalar>(a: S) -> [[S; 3]; 3] {
    let ((s, c), o, l) = (a.sin_cos(), S::constant(0.0), S::constant(1.0));
    [[c, -s, o], [s, c, o], [o, o, l]]
}

/// Active rotation about x by `a`: `[[1, 0, 0], [0, c, −s], [0, s, c]]`.
pub fn rot_x<S: Scalar>(a: S) -> [[S; 3]; 3] {
    let ((s, c), o, l) = (a.sin_cos(), S::constant(0.0), S::constant(1.0));
    [[l, o, o], [o, c, -s], [o, s, c]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_closed_forms() {
        // f(t) = sin(t)·√t / (1 + cos t), f' by the quotient and product rules.
        let t = 0.7;
        let x = Jet::variable(t);
        let (sin, cos) = x.sin_cos();
        let f = sin * x.sqrt() / (cos + 1.0);
        let (s, c, r) = (t.sin(), t.cos(), t.sqrt());
        let num = s * r;
        let dnum = c * r + s / (2.0 * r);
        let expect = (dnum * (1.0 + c) + num * s) / ((1.0 + c) * (1.0 + c));
        assert!((f.v - num / (1.0 + c)).abs() < 1e-15);
        assert!((f.d - expect).abs() < 1e-14);
    }
}
