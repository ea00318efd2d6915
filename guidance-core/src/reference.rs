//! The reference the filter's time update is linearised about, and the
//! ground's updates that re-centre it on the estimate.
//!
//! The plan's chain linearises the flow about the nominal `x*`:
//! `δx(n) = Φ*(n) δx(n−1)` over leg `n` (chain node `n−1` → `n`). Far from
//! the nominal (a dispersed flyby puts the truth thousands of km off) that
//! misses the truth at second order in `δx`. The ground re-centres: it
//! flies a reference `x_r` through the current estimate and uplinks, for
//! each leg, the STM `Φ_r(n)` along the reference and the jump
//!
//! ```text
//!   j(n) = (x_r(n) − x*(n)) − Φ_r(n) (x_r⁺(n−1) − x*(n−1))
//! ```
//!
//! (`x_r⁺` after any impulse at node `n−1`; `x_r(n)` before the impulse at
//! node `n`). The executive then time-updates
//!
//! ```text
//!   δx(n) = Φ_r(n) δx(n−1) + j(n),     P(n) = Φ_r(n) P(n−1) Φ_r(n)ᵀ + Q
//! ```
//!
//! which is the flow linearised about `x_r`,
//! `x(n) ≈ x_r(n) + Φ_r(n) (x(n−1) − x_r⁺(n−1))`, written for the
//! deviation from the nominal: the guidance, the fixes and the outputs keep
//! their meaning. The plan's own legs are `Φ_r = Φ*`, `j = 0`.
//!
//! An update also carries one covariance that the ground adds at one node:
//! the execution errors of maneuvers between the anchor and that node,
//! mapped to it (`Φ G Σ Gᵀ Φᵀ`), which the linear chain cannot know.
//!
//! It names the plan it re-centres ([`crate::plan::Plan::id`]) and travels
//! in the plan's frame ([`ReferenceUpdate::encode`]): `"GCRU"`, version
//! [`REFERENCE_VERSION`].

use crate::frame::{self, BufferTooSmall, MessageError, Reader};
use crate::types::{StateDev, Stm};
use core::fmt;
use serde::{Deserialize, Serialize};

/// One leg of the chain: node `n−1` → node `n`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Leg {
    /// `Φ_r(n)`, the STM along the reference over the leg.
    pub stm: Stm,
    /// `j(n)`, km and km/s.
    pub jump: StateDev,
}

impl Leg {
    /// The plan's leg: the nominal's STM, no jump.
    pub const fn nominal(stm: Stm) -> Leg {
        Leg { stm, jump: [0.0; 6] }
    }

    /// `true` when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.stm.is_finite() && self.jump.iter().all(|v| v.is_finite())
    }

    /// A deviation carried over the leg, `Φ_r δx + j`: the same
    /// operations, in the same order, as the executive's time update of
    /// its estimate ([`crate::od::NavState::propagate`] then `shift`), so
    /// that the ground predicts the executive's `δx̃` bit for bit.
    pub fn carry(&self, dx: &StateDev) -> StateDev {
        let m = self.stm.matrix() * nalgebra::Vector6::from_column_slice(dx);
        let mut out = [0.0; 6];
        for ((o, v), j) in out.iter_mut().zip(m.iter()).zip(&self.jump) {
            *o = *v;
            *o += j;
        }
        out
    }
}

/// Version of the reference-update format this software reads and writes.
pub const REFERENCE_VERSION: u16 = 1;
/// Leading bytes of a reference-update frame.
pub const REFERENCE_MAGIC: [u8; 4] = *b"GCRU";

/// A re-centred stretch of the chain, as the ground uplinks it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceUpdate<const K: usize> {
    /// [`crate::plan::Plan::id`] of the plan whose chain it re-centres.
    pub plan_id: u32,
    /// Chain node at which the first leg ends (≥ 1).
    pub first: u16,
    /// Legs ending at nodes `first`, `first + 1`, …
    pub legs: heapless::Vec<Leg, K>,
    /// Node at whose arrival [`ReferenceUpdate::noise`] is added; must end
    /// one of the legs.
    pub noise_node: u16,
    /// Covariance added there, km², km²/s, km²/s² (symmetric, diagonal
    /// ≥ 0; zeros: none).
    pub noise: [[f64; 6]; 6],
}

/// Why an update was refused; the executive's reference is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReferenceError {
    /// Made for another plan.
    WrongPlan {
        /// The update's plan id.
        found: u32,
        /// The id of the plan flown.
        expected: u32,
    },
    /// No legs, or a first leg ending at node 0 (the start has none).
    Empty,
    /// The legs run past the chain.
    PastChain {
        /// Node the last leg would end at.
        last: u16,
        /// Nodes in the chain.
        nodes: u16,
    },
    /// A leg with a NaN or an infinity.
    NonFiniteLeg {
        /// Node the leg ends at.
        node: u16,
    },
    /// The noise is not finite, not symmetric, has a negative variance,
    /// or its node ends no leg of the update.
    BadNoise,
}

impl fmt::Display for ReferenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReferenceError::WrongPlan { found, expected } => {
                write!(f, "reference update for plan {found:#010x}, the plan flown is {expected:#010x}")
            }
            ReferenceError::Empty => write!(f, "reference update has no leg after the start"),
            ReferenceError::PastChain { last, nodes } => {
                write!(f, "reference update ends at node {last}, the chain has {nodes} nodes")
            }
            ReferenceError::NonFiniteLeg { node } => write!(f, "reference leg to node {node} is not finite"),
            ReferenceError::BadNoise => {
                write!(f, "reference noise is not a finite symmetric covariance at a node of the update")
            }
        }
    }
}

impl core::error::Error for ReferenceError {}

impl<const K: usize> ReferenceUpdate<K> {
    /// An update with nothing in it: the storage a frame is decoded into.
    pub fn empty() -> Self {
        ReferenceUpdate { plan_id: 0, first: 0, legs: heapless::Vec::new(), noise_node: 0, noise: [[0.0; 6]; 6] }
    }

    /// Check the update against the plan `plan_id` of a chain of `nodes`
    /// nodes.
    pub fn check(&self, plan_id: u32, nodes: usize) -> Result<(), ReferenceError> {
        if self.plan_id != plan_id {
            return Err(ReferenceError::WrongPlan { found: self.plan_id, expected: plan_id });
        }
        if self.first == 0 || self.legs.is_empty() {
            return Err(ReferenceError::Empty);
        }
        let last = usize::from(self.first).saturating_add(self.legs.len()).saturating_sub(1);
        if last >= nodes {
            let clip = |v: usize| u16::try_from(v).unwrap_or(u16::MAX);
            return Err(ReferenceError::PastChain { last: clip(last), nodes: clip(nodes) });
        }
        for (n, leg) in (self.first..).zip(&self.legs) {
            if !leg.is_finite() {
                return Err(ReferenceError::NonFiniteLeg { node: n });
            }
        }
        let q = &self.noise;
        let finite = q.iter().flatten().all(|v| v.is_finite());
        let symmetric = (0..6).all(|i| (0..6).all(|j| cell(q, i, j) == cell(q, j, i)));
        let variances = (0..6).all(|i| cell(q, i, i) >= 0.0);
        let at_leg = self.noise_node >= self.first && usize::from(self.noise_node) <= last;
        if !(finite && symmetric && variances && at_leg) {
            return Err(ReferenceError::BadNoise);
        }
        Ok(())
    }
}

impl<const K: usize> ReferenceUpdate<K> {
    /// Write the binary frame into `buf`; returns the bytes written.
    pub fn encode<'a>(&self, buf: &'a mut [u8]) -> Result<&'a [u8], BufferTooSmall> {
        frame::encode(REFERENCE_MAGIC, REFERENCE_VERSION, self, buf)
    }

    /// Read a binary frame into `self`, leg by leg. A frame whose envelope
    /// fails changes nothing; one that passes its CRC but holds a bad
    /// payload leaves `self` partly written: decode into a standby slot
    /// and apply it only once it decodes.
    pub fn decode_into(&mut self, bytes: &[u8]) -> Result<(), MessageError> {
        frame::decode_with(REFERENCE_MAGIC, REFERENCE_VERSION, bytes, self, |u, r: &mut Reader<'_>| {
            u.plan_id = r.take()?;
            u.first = r.take()?;
            r.list(&mut u.legs)?;
            u.noise_node = r.take()?;
            u.noise = r.take()?;
            Ok(())
        })
    }
}

fn cell(q: &[[f64; 6]; 6], i: usize, j: usize) -> f64 {
    q.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN)
}
