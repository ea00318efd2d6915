//! The ground's guidance update: the TCM's linearisation moved from the
//! nominal to a reference trajectory flown through the navigation
//! solution (docs/METHODS.md §7).
//!
//! The plan linearises both laws about the nominal `x*`. Far from it (a
//! dispersed flyby puts the truth thousands of km off) the rows
//! `c Φ*(tⱼ, tₑ)` and the DG STM measure their own linearisation error. At
//! the cut-off of TCM `k` the ground flies a reference `x_ρ` from the
//! navigation solution with the impulses it plans (`Δv_pl,j`, `j ≥ k`) and
//! the nominal's deterministic maneuvers, and uplinks:
//!
//! * the **legs** from the node of the estimate to the TCM node along
//!   `x_ρ` ([`crate::reference`]), so that the executive's `δx̃ₖ` is the
//!   estimate carried along the reference, `ρₖ + Φ_ρ (δx̂ − ρ)`, with
//!   `ρ = x_ρ − x*`;
//! * for **target guidance**, per row ahead (plan order) the sensitivities
//!   `c_ρ Φ_ρ(tⱼ, t_ρ)` for `j = k, k+1, …`, with `c_ρ` the row's gradient
//!   at the reference's own closest approach `t_ρ`, and the constant
//!
//!   ```text
//!     κ = c_ρ Φ_ρ(tₖ, t_ρ) ρₖ − f(x_ρ) + Σⱼ c_ρ Φ_ρ(tⱼ, t_ρ) I_v Δv_pl,j
//!   ```
//!
//!   so that `B_ρ Δv = −B₀,ρ δx̃ₖ + κ` is §7's
//!   `B_ρ (Δv − Δv_pl) = −(B₀,ρ (x̂ₖ − x_ρ(tₖ)) + f(x_ρ))`, solved for the
//!   whole impulse by the same minimum-norm solver ([`crate::tg`]): the
//!   fixed point of the ground's iteration is a minimum-norm sequence that
//!   meets the targets in the full model, not a sum of corrections;
//! * for **differential guidance**, `Φ_ρ(tₖ, tₖ₊₁)` and the offset
//!   `e = ρₖ₊₁ − Φ_ρ (ρₖ + I_v Δv_pl)`, so that the predicted deviation at
//!   `tₖ₊₁` is `Φ_ρ (δx̃ₖ + I_v Δvₖ) + e` ([`crate::dg::solve_about`]).
//!
//! About the nominal itself (`ρ = 0`, `f = 0`, no plan) every term
//! reduces to the plan's, and so do the commands, bit for bit.
//!
//! The update is tied to one plan ([`crate::plan::Plan::id`]), one TCM and
//! its cut-off; [`GuidanceUpdate::check`] refuses a mismatched, stale or
//! malformed one by name and the executive keeps what it had.
//!
//! Binary frame ([`GuidanceUpdate::encode`]): `"GCGU"`, version
//! [`UPDATE_VERSION`], then as the plan's ([`crate::frame`]).

use crate::frame::{self, BufferTooSmall, MessageError, Reader};
use crate::plan::{GuidanceLaw, Plan, RowKind};
use crate::reference::Leg;
use crate::types::{Epoch, StateDev, Stm};
use core::fmt;
use serde::{Deserialize, Serialize};

/// Version of the guidance-update format this software reads and writes.
pub const UPDATE_VERSION: u16 = 2;
/// Leading bytes of a guidance-update frame.
pub const UPDATE_MAGIC: [u8; 4] = *b"GCGU";

/// A TG row about the reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowUpdate<const T: usize> {
    /// `c_ρ Φ_ρ(tⱼ, t_ρ)` for `j = k, k+1, …` (one per TCM from this
    /// one on); entries of TCMs at or after the event are not used.
    pub sens: heapless::Vec<[f64; 6], T>,
    /// `κ`, in the row's units.
    pub constant: f64,
    /// The rate of the row's quantity along the reference at its C/A, as
    /// [`crate::plan::TargetRowSpec::rate`] (format version 2).
    pub rate: f64,
}

/// What the update carries for the law of the plan. (The TG variant is
/// the larger by far; there is no heap on board to box it in, and an
/// update is held once.)
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LawUpdate<const T: usize, const R: usize> {
    /// Target guidance: the rows ahead of the TCM, in plan order.
    Target {
        /// One per row of the plan whose event is after the TCM.
        rows: heapless::Vec<RowUpdate<T>, R>,
    },
    /// Differential guidance.
    Differential {
        /// `Φ_ρ(tₖ, tₖ₊₁)`.
        stm: Stm,
        /// `e`, km and km/s.
        offset: StateDev,
    },
}

/// A guidance update for one TCM of one plan (capacities: `T` TCMs, `R`
/// rows, `L` legs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GuidanceUpdate<const T: usize = 12, const R: usize = 24, const L: usize = 16> {
    /// [`Plan::id`] of the plan it was built for.
    pub plan_id: u32,
    /// The TCM (index in the plan).
    pub tcm: u8,
    /// That TCM's cut-off, as the plan has it.
    pub cutoff: Epoch,
    /// Chain node at which the first leg ends (≥ 1).
    pub first: u16,
    /// Legs ending at nodes `first, first + 1, …` up to the TCM's node.
    pub legs: heapless::Vec<Leg, L>,
    /// The law's terms.
    pub law: LawUpdate<T, R>,
}

/// Why an update was refused; the executive keeps what it had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GuidanceError {
    /// Built for another plan.
    WrongPlan {
        /// The update's plan id.
        found: u32,
        /// The plan flown.
        expected: u32,
    },
    /// No such TCM in the plan.
    NoSuchTcm {
        /// The update's TCM.
        tcm: u8,
    },
    /// The cut-off is not the TCM's.
    WrongCutoff {
        /// The update's TCM.
        tcm: u8,
    },
    /// The TCM was already computed (its cut-off has passed).
    Stale {
        /// The update's TCM.
        tcm: u8,
        /// The next TCM the executive will compute.
        next: u8,
    },
    /// TG terms for a DG plan, or the reverse.
    WrongLaw,
    /// Not one row per row ahead of the TCM.
    RowCount {
        /// Rows in the update.
        found: u16,
        /// Rows ahead.
        expected: u16,
    },
    /// A row without one sensitivity per TCM from this one on.
    SensCount {
        /// Row (among those ahead).
        row: u16,
        /// Sensitivities found.
        found: u16,
        /// TCMs from this one on.
        expected: u16,
    },
    /// A NaN or infinity in a row.
    NonFiniteRow {
        /// Row (among those ahead).
        row: u16,
    },
    /// The trigger row of an event whose time is free without a positive
    /// rate (the time is eliminated by dividing by it).
    TriggerRate {
        /// Row (among those ahead).
        row: u16,
    },
    /// A NaN or infinity in the DG terms.
    NonFiniteDifferential,
    /// The legs do not run from a node after the start to the TCM's node.
    Legs {
        /// Node the first leg ends at.
        first: u16,
        /// Node the last leg ends at.
        last: u16,
        /// The TCM's node.
        tcm_node: u16,
    },
    /// A leg with a NaN or an infinity.
    NonFiniteLeg {
        /// Node the leg ends at.
        node: u16,
    },
}

impl fmt::Display for GuidanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use GuidanceError::*;
        match self {
            WrongPlan { found, expected } => write!(f, "guidance update for plan {found:#010x}, the plan flown is {expected:#010x}"),
            NoSuchTcm { tcm } => write!(f, "guidance update for TCM {tcm}, which the plan does not have"),
            WrongCutoff { tcm } => write!(f, "guidance update for TCM {tcm} names another cut-off than the plan's"),
            Stale { tcm, next } => write!(f, "guidance update for TCM {tcm} is stale: the next TCM to compute is {next}"),
            WrongLaw => write!(f, "guidance update for another law than the plan's"),
            RowCount { found, expected } => write!(f, "guidance update has {found} rows, the TCM has {expected} ahead"),
            SensCount { row, found, expected } => {
                write!(f, "guidance update row {row} has {found} sensitivities, expected {expected}")
            }
            NonFiniteRow { row } => write!(f, "guidance update row {row} is not finite"),
            TriggerRate { row } => write!(f, "guidance update row {row} is a free time's trigger without a positive rate"),
            NonFiniteDifferential => write!(f, "guidance update's DG terms are not finite"),
            Legs { first, last, tcm_node } => {
                write!(f, "guidance update legs end at nodes {first}..={last}, they must end at the TCM's node {tcm_node}")
            }
            NonFiniteLeg { node } => write!(f, "guidance update leg to node {node} is not finite"),
        }
    }
}

impl core::error::Error for GuidanceError {}

fn clip(v: usize) -> u16 {
    u16::try_from(v).unwrap_or(u16::MAX)
}

impl<const T: usize, const R: usize, const L: usize> GuidanceUpdate<T, R, L> {
    /// An update with nothing in it: the storage a frame is decoded into.
    pub fn empty() -> Self {
        GuidanceUpdate {
            plan_id: 0,
            tcm: 0,
            cutoff: Epoch(0.0),
            first: 0,
            legs: heapless::Vec::new(),
            law: LawUpdate::Differential { stm: Stm::IDENTITY, offset: [0.0; 6] },
        }
    }

    /// The update about the nominal itself: the plan's own legs, rows and
    /// STM, with zero offsets (what the executive flies without an update).
    /// `None` when `tcm` is not a TCM of the plan or the plan exceeds the
    /// update's capacities.
    pub fn nominal<const K: usize>(plan: &Plan<T, R, K>, tcm: u8) -> Option<Self> {
        let k = usize::from(tcm);
        let slot = plan.tcms.get(k)?;
        let (cut, at) = (plan.node_at(slot.od_end)?, plan.node_at(slot.epoch)?);
        let mut legs = heapless::Vec::new();
        for node in plan.nodes.get(cut + 1..=at)? {
            legs.push(Leg::nominal(node.stm)).ok()?;
        }
        let law = match plan.law {
            GuidanceLaw::Differential { .. } => LawUpdate::Differential { stm: slot.dg_stm, offset: [0.0; 6] },
            GuidanceLaw::Target(_) => {
                let mut rows = heapless::Vec::new();
                for i in plan.rows_ahead(k) {
                    let spec = plan.rows.get(i)?;
                    let sens = spec.sens.get(k..)?;
                    rows.push(RowUpdate { sens: heapless::Vec::from_slice(sens).ok()?, constant: 0.0, rate: spec.rate }).ok()?;
                }
                LawUpdate::Target { rows }
            }
        };
        Some(GuidanceUpdate { plan_id: plan.id(), tcm, cutoff: slot.od_end, first: clip(cut + 1), legs, law })
    }

    /// Check the update against `plan` (whose id is `plan_id`) when the
    /// executive's next TCM to compute is `next_tcm`.
    pub fn check<const K: usize>(&self, plan: &Plan<T, R, K>, plan_id: u32, next_tcm: u8) -> Result<(), GuidanceError> {
        use GuidanceError::*;
        if self.plan_id != plan_id {
            return Err(WrongPlan { found: self.plan_id, expected: plan_id });
        }
        let k = usize::from(self.tcm);
        let slot = plan.tcms.get(k).ok_or(NoSuchTcm { tcm: self.tcm })?;
        if self.cutoff != slot.od_end {
            return Err(WrongCutoff { tcm: self.tcm });
        }
        if self.tcm < next_tcm {
            return Err(Stale { tcm: self.tcm, next: next_tcm });
        }
        let tcm_node = plan.node_at(slot.epoch).ok_or(NoSuchTcm { tcm: self.tcm })?;
        let last = usize::from(self.first).saturating_add(self.legs.len()).saturating_sub(1);
        if self.first == 0 || self.legs.is_empty() || last != tcm_node {
            return Err(Legs { first: self.first, last: clip(last), tcm_node: clip(tcm_node) });
        }
        for (n, leg) in (self.first..).zip(&self.legs) {
            if !leg.is_finite() {
                return Err(NonFiniteLeg { node: n });
            }
        }
        match (&self.law, plan.law) {
            (LawUpdate::Target { rows }, GuidanceLaw::Target(_)) => {
                let expected = plan.rows_ahead(k).count();
                if rows.len() != expected {
                    return Err(RowCount { found: clip(rows.len()), expected: clip(expected) });
                }
                let tcms = plan.tcms.len() - k;
                for (i, (row, spec)) in rows.iter().zip(plan.rows_ahead(k).filter_map(|s| plan.rows.get(s))).enumerate() {
                    if row.sens.len() != tcms {
                        return Err(SensCount { row: clip(i), found: clip(row.sens.len()), expected: clip(tcms) });
                    }
                    if !(row.constant.is_finite() && row.rate.is_finite() && row.sens.iter().flatten().all(|v| v.is_finite())) {
                        return Err(NonFiniteRow { row: clip(i) });
                    }
                    // A free time is eliminated by dividing by its trigger's rate.
                    let free = plan.events.get(usize::from(spec.event)).is_some_and(|e| e.free_time_s > 0.0);
                    if spec.kind == RowKind::Trigger && free && !(row.rate > 0.0) {
                        return Err(TriggerRate { row: clip(i) });
                    }
                }
                Ok(())
            }
            (LawUpdate::Differential { stm, offset }, GuidanceLaw::Differential { .. }) => {
                if stm.is_finite() && offset.iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(NonFiniteDifferential)
                }
            }
            _ => Err(WrongLaw),
        }
    }

    /// Write the binary frame into `buf`; returns the bytes written.
    pub fn encode<'a>(&self, buf: &'a mut [u8]) -> Result<&'a [u8], BufferTooSmall> {
        frame::encode(UPDATE_MAGIC, UPDATE_VERSION, self, buf)
    }

    /// Read a binary frame into `self`, element by element. A frame whose
    /// envelope fails changes nothing; one that passes its CRC but holds a
    /// bad payload leaves `self` partly written: decode into a standby
    /// slot, [`GuidanceUpdate::check`] it, and switch to it on success.
    pub fn decode_into(&mut self, bytes: &[u8]) -> Result<(), MessageError> {
        frame::decode_with(UPDATE_MAGIC, UPDATE_VERSION, bytes, self, |u, r| u.read_fields(r))
    }

    /// The postcard layout of the struct, field by field.
    fn read_fields(&mut self, r: &mut Reader<'_>) -> Result<(), ()> {
        self.plan_id = r.take()?;
        self.tcm = r.take()?;
        self.cutoff = r.take()?;
        self.first = r.take()?;
        r.list(&mut self.legs)?;
        let variant: u32 = r.take()?;
        match variant {
            0 => {
                let mut rows = heapless::Vec::new();
                r.list(&mut rows)?;
                self.law = LawUpdate::Target { rows };
            }
            1 => self.law = LawUpdate::Differential { stm: r.take()?, offset: r.take()? },
            _ => return Err(()),
        }
        Ok(())
    }
}
