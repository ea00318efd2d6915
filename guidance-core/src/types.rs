//! Physical quantities with their units in the type or the name.

use serde::{Deserialize, Serialize};

/// An epoch: TDB seconds past J2000 (2000-01-01T12:00:00 TDB).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize, Default)]
pub struct Epoch(pub f64);

impl Epoch {
    /// TDB seconds past J2000.
    pub const fn tdb_seconds(self) -> f64 {
        self.0
    }
    /// `true` when the number is finite.
    pub fn is_finite(self) -> bool {
        self.0.is_finite()
    }
    /// Seconds from `self` to `later` (positive when `later` is later).
    pub fn seconds_to(self, later: Epoch) -> f64 {
        later.0 - self.0
    }
}

/// A state deviation from the nominal, `δx = [δr (km); δv (km/s)]`.
pub type StateDev = [f64; 6];

/// An impulsive velocity change in the inertial frame, km/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct DeltaV(pub [f64; 3]);

impl DeltaV {
    /// Zero impulse.
    pub const ZERO: DeltaV = DeltaV([0.0; 3]);
    /// Magnitude, km/s.
    pub fn norm_kms(&self) -> f64 {
        libm::sqrt(dot3(&self.0, &self.0))
    }
    /// Components in m/s.
    pub fn mps(&self) -> [f64; 3] {
        self.0.map(|c| c * 1.0e3)
    }
    /// `true` when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|c| c.is_finite())
    }
}

/// A 6×6 state transition matrix Φ(a, b), row-major, mapping a deviation at
/// epoch `a` to epoch `b`: `δx(b) = Φ δx(a)`. Blocks: `[[Φrr, Φrv], [Φvr, Φvv]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stm(pub [[f64; 6]; 6]);

impl Default for Stm {
    fn default() -> Self {
        Stm::IDENTITY
    }
}

impl Stm {
    /// The identity, Φ(a, a).
    pub const IDENTITY: Stm = Stm([
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    ]);

    /// As an nalgebra matrix.
    pub fn matrix(&self) -> nalgebra::Matrix6<f64> {
        nalgebra::Matrix6::from_fn(|i, j| self.0.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN))
    }

    /// From an nalgebra matrix.
    pub fn from_matrix(m: &nalgebra::Matrix6<f64>) -> Stm {
        let mut out = [[0.0; 6]; 6];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = m.get((i, j)).copied().unwrap_or(f64::NAN);
            }
        }
        Stm(out)
    }

    /// `true` when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().flatten().all(|v| v.is_finite())
    }

    /// `Φ δx`.
    pub fn apply(&self, dx: &StateDev) -> StateDev {
        self.0.map(|row| dot6(&row, dx))
    }
}

/// Dot product of two 3-vectors.
pub fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Dot product of two 6-vectors, summed left to right.
pub fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y)
}
