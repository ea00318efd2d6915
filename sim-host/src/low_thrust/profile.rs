//! The designed control as the flight flies it: the collocation's node
//! controls `w_k = [û_k; s_k]`, linear in time between nodes and held
//! outside them (the collocation's own interpolation, docs/METHODS.md
//! §10.3), and the spacecraft flown open loop on it.

use crate::physics::dop853::Ode;
use crate::physics::heliocentric::{HeliocentricDynamics, SolarError};
use crate::physics::thruster::operating_point;

/// `values` at `x` on the ascending `grid`, linear between its points,
/// held outside.
pub fn interpolate<const M: usize>(grid: &[f64], values: &[[f64; M]], x: f64) -> [f64; M] {
    let n = grid.len().min(values.len());
    if n == 0 {
        return [0.0; M];
    }
    if n == 1 || x <= grid[0] {
        return values[0];
    }
    if x >= grid[n - 1] {
        return values[n - 1];
    }
    let k = grid[..n].partition_point(|&g| g <= x).clamp(1, n - 1);
    let (a, b) = (grid[k - 1], grid[k]);
    let s = if b > a { (x - a) / (b - a) } else { 0.0 };
    core::array::from_fn(|j| (1.0 - s) * values[k - 1][j] + s * values[k][j])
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

/// The node controls of a design on their epochs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControlProfile {
    /// Node epochs, s TDB past J2000, ascending.
    pub epochs: Vec<f64>,
    /// `w_k = [û; s]` at each.
    pub controls: Vec<[f64; 4]>,
}

impl ControlProfile {
    /// The controls of a design's `nodes`.
    pub fn of(nodes: &[DesignNode]) -> ControlProfile {
        ControlProfile { epochs: nodes.iter().map(|n| n.epoch_s).collect(), controls: nodes.iter().map(|n| n.control).collect() }
    }

    /// The control at `t` (linear between nodes, held outside).
    pub fn at(&self, t: f64) -> [f64; 4] {
        interpolate(&self.epochs, &self.controls, t)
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
        *dy = self.dynamics.rhs(t, y, &self.profile.at(t))?;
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
        };
        assert_eq!(p.at(-5.0), p.controls[0]);
        assert_eq!(p.at(40.0), p.controls[2]);
        assert_eq!(p.at(10.0), p.controls[1]);
        let mid = p.at(20.0);
        assert!((mid[1] - 0.5).abs() < 1e-15 && (mid[2] - 0.5).abs() < 1e-15 && (mid[3] - 0.75).abs() < 1e-15);
        assert!((p.at(2.5)[0] - 0.75).abs() < 1e-15);
    }
}
