//! The designed control as the flight flies it: the collocation's node
//! controls `w_k = [û_k; s_k]`, linear in time between nodes and held
//! outside them (the collocation's own interpolation, docs/METHODS.md
//! §10.3), and the spacecraft flown open loop on it.
//!
//! The flight commands the design's thrust *acceleration*, not its
//! thrust: a spacecraft of mass `m` at `t` throttles to
//! `s' = s(t) m / m*(t)`, `m*` the design's mass (linear between nodes),
//! so that `s' T_max / m = s T_max / m*` whatever the TCMs' cold gas took
//! (the executive knows what it burnt). On the design `m = m*` and the law
//! is the design's control; off it the trajectory does not depend on the
//! mass (`∂v̇/∂m = 0`), which is what lets a six-state filter and DG on
//! the position and velocity navigate it (§10.6). The throttle may pass
//! 1 by the ratio of the nominal impulses' cold gas to the mass
//! (≈ 4·10⁻⁵ on the baseline).

use crate::physics::dop853::Ode;
use crate::physics::heliocentric::{HeliocentricDynamics, SolarError};
use crate::physics::thruster::operating_point;

/// Where `x` falls on the first `n` points of the ascending `grid`: the
/// points `(k − 1, k)` around it and the weight `s ∈ [0, 1]` of point `k`
/// (held at the ends: `s` 0 before the first point, 1 past the last).
fn bracket(grid: &[f64], n: usize, x: f64) -> (usize, usize, f64) {
    if n < 2 || x <= grid[0] {
        return (0, 0, 0.0);
    }
    if x >= grid[n - 1] {
        return (n - 1, n - 1, 0.0);
    }
    let k = grid[..n].partition_point(|&g| g <= x).clamp(1, n - 1);
    let (a, b) = (grid[k - 1], grid[k]);
    (k - 1, k, if b > a { (x - a) / (b - a) } else { 0.0 })
}

/// `values` at `x` on the ascending `grid`, linear between its points,
/// held outside.
pub fn interpolate<const M: usize>(grid: &[f64], values: &[[f64; M]], x: f64) -> [f64; M] {
    let n = grid.len().min(values.len());
    if n == 0 {
        return [0.0; M];
    }
    let (i, k, s) = bracket(grid, n, x);
    core::array::from_fn(|j| (1.0 - s) * values[i][j] + s * values[k][j])
}

/// A node of a design as `design.json` holds it: epoch, state, control
/// and the thrust it gives.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DesignNode {
    /// Epoch, s TDB past J2000.
    pub epoch_s: f64,
    /// Position km, velocity km/s, mass kg.
    pub state: [f64; 7],
    /// The throttle vector `u` (fraction of the largest thrust).
    pub throttle: [f64; 3],
    /// The control `w = [û; s]` as collocated (the flight interpolates it
    /// linearly between nodes).
    pub control: [f64; 4],
    /// Thrust, N.
    pub thrust_n: f64,
    /// Power at the arrays, W.
    pub power_w: f64,
}

impl DesignNode {
    /// The node at `epoch_s` in `state` with the control `w`: its throttle
    /// `s û`, thrust `s T_max(r)` and power `P(r)`.
    pub fn new(epoch_s: f64, state: [f64; 7], w: [f64; 4]) -> DesignNode {
        let op = operating_point((state[0] * state[0] + state[1] * state[1] + state[2] * state[2]).sqrt());
        DesignNode {
            epoch_s,
            state,
            throttle: [w[3] * w[0], w[3] * w[1], w[3] * w[2]],
            control: w,
            thrust_n: op.max_thrust_n * w[3],
            power_w: op.power_w,
        }
    }
}

/// The node controls of a design on their epochs, with its masses.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControlProfile {
    /// Node epochs, s TDB past J2000, ascending.
    pub epochs: Vec<f64>,
    /// `w_k = [û; s]` at each.
    pub controls: Vec<[f64; 4]>,
    /// The design's mass `m*_k` at each, kg.
    pub masses: Vec<f64>,
}

impl ControlProfile {
    /// The controls of a design's `nodes`.
    pub fn of(nodes: &[DesignNode]) -> ControlProfile {
        ControlProfile {
            epochs: nodes.iter().map(|n| n.epoch_s).collect(),
            controls: nodes.iter().map(|n| n.control).collect(),
            masses: nodes.iter().map(|n| n.state[6]).collect(),
        }
    }

    /// The design's control at `t` (linear between nodes, held outside).
    pub fn at(&self, t: f64) -> [f64; 4] {
        interpolate(&self.epochs, &self.controls, t)
    }

    /// The design's mass `m*(t)`, kg (linear between nodes, held outside).
    pub fn mass_at(&self, t: f64) -> f64 {
        let n = self.epochs.len().min(self.masses.len());
        if n == 0 {
            return 0.0;
        }
        let (i, k, s) = bracket(&self.epochs, n, t);
        (1.0 - s) * self.masses[i] + s * self.masses[k]
    }

    /// The control flown at `t` by a spacecraft of mass `m_kg`: the
    /// design's direction at the design's thrust acceleration,
    /// `[û; s m / m*(t)]` (module documentation). `∂s'/∂m = s'/m`.
    pub fn flown(&self, t: f64, m_kg: f64) -> [f64; 4] {
        let mut w = self.at(t);
        let reference = self.mass_at(t);
        if reference > 0.0 {
            w[3] *= m_kg / reference;
        }
        w
    }
}

/// The spacecraft `[r; v; m]` flown open loop on a control profile.
pub struct OpenLoop<'a> {
    /// The force model.
    pub dynamics: &'a HeliocentricDynamics<'a>,
    /// The control.
    pub profile: &'a ControlProfile,
}

impl Ode<7> for OpenLoop<'_> {
    type Error = SolarError;
    fn rhs(&self, t: f64, y: &[f64; 7], dy: &mut [f64; 7]) -> Result<(), SolarError> {
        *dy = self.dynamics.rhs(t, y, &self.profile.flown(t, y[6]))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_is_linear_between_nodes_and_held_outside() {
        let p = ControlProfile {
            epochs: vec![0.0, 10.0, 30.0],
            controls: vec![[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.5]],
            masses: vec![22.0, 21.0, 20.0],
        };
        assert_eq!(p.at(-5.0), p.controls[0]);
        assert_eq!(p.at(40.0), p.controls[2]);
        assert_eq!(p.at(10.0), p.controls[1]);
        let mid = p.at(20.0);
        assert!((mid[1] - 0.5).abs() < 1e-15 && (mid[2] - 0.5).abs() < 1e-15 && (mid[3] - 0.75).abs() < 1e-15);
        assert!((p.at(2.5)[0] - 0.75).abs() < 1e-15);
        // The flown throttle keeps the design's thrust acceleration.
        assert!((p.mass_at(20.0) - 20.5).abs() < 1e-15 && p.mass_at(-1.0) == 22.0 && p.mass_at(31.0) == 20.0);
        let w = p.flown(20.0, 20.0);
        assert!((w[3] - 0.75 * 20.0 / 20.5).abs() < 1e-15 && w[..3] == mid[..3]);
    }
}
