//! The uplinked plan: the navigation timeline, the guidance law and the
//! precomputed sensitivities, validated when loaded.
//!
//! The ground segment computes everything that needs the nominal
//! trajectory's dynamics: the TG sensitivity rows `c Φ(tⱼ, tₑ)` for every
//! TCM `j` and row `c`, the DG STMs `Φ(tₖ, tₖ₊₁)`, and the chain of nominal
//! states and STMs the filter propagates along. On board nothing is
//! integrated.
//!
//! Binary frame ([`Plan::encode`]): `"GCPL"`, format version (u16 LE),
//! payload length (u32 LE), postcard payload, CRC-32 (u32 LE) of all the
//! bytes before it. The same [`Plan`] also (de)serialises with any serde
//! format (JSON on the ground).

use crate::frame::{self, FrameError, Reader};
use crate::tg::{FreeTime, TgProblem, TgRow, TgSettings};
use crate::types::{Epoch, StateDev, Stm};
use core::fmt;
use serde::{Deserialize, Serialize};

/// Version of the plan format this software reads and writes.
pub const PLAN_VERSION: u16 = 4;
/// Leading bytes of a plan frame.
pub const MAGIC: [u8; 4] = *b"GCPL";

/// The guidance law and its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum GuidanceLaw {
    /// Target guidance (docs/METHODS.md §2).
    Target(TgSettings),
    /// Differential guidance with velocity weight `q_s2` (s²).
    Differential {
        /// Weight of `‖δv‖²` against `‖δr‖²`, s².
        q_s2: f64,
    },
}

/// Where the navigation solution at each arc end comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NavSource {
    /// The ground's OD solution, uplinked as a fix at the arc end.
    GroundFix,
    /// The on-board filter, fed with measurements during the arc.
    OnboardFilter,
}

/// One TCM opportunity: its OD arc, its epoch and the DG STM.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TcmSlot {
    /// Start of the OD arc.
    pub od_start: Epoch,
    /// End of the OD arc (data cut-off); the TCM is computed here.
    pub od_end: Epoch,
    /// Execution epoch of the TCM.
    pub epoch: Epoch,
    /// Φ(tₖ, tₖ₊₁) to the next guidance epoch (next TCM or end of phase).
    pub dg_stm: Stm,
}

/// What kind of event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EventKind {
    /// A flyby: its epoch floats with the periapsis trigger.
    Flyby,
    /// A fixed epoch (e.g. the end state): no trigger.
    FixedEpoch,
}

/// A targeted event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Short name, e.g. `"6E1"`.
    pub label: heapless::String<8>,
    /// Nominal epoch `tₑ`.
    pub epoch: Epoch,
    /// Flyby or fixed epoch.
    pub kind: EventKind,
    /// A flyby's C/A epoch is free within `± free_time_s` of `tₑ` (0:
    /// fixed at `tₑ` by its trigger row): its shift `τ` is an unknown of
    /// the TG problem, eliminated by the trigger row
    /// ([`crate::tg`], "Free target times"). (Format version 4.)
    pub free_time_s: f64,
}

/// What a target row constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RowKind {
    /// The periapsis trigger `(r − r_b)·(v − v_b)`, km²/s.
    Trigger,
    /// C/A altitude, km.
    Altitude,
    /// C/A latitude, rad.
    Latitude,
    /// Component `i` (0..6) of the state at a fixed epoch, km or km/s.
    State(u8),
}

/// A target or trigger row with its sensitivities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetRowSpec<const T: usize> {
    /// Index into [`Plan::events`].
    pub event: u8,
    /// What the row constrains.
    pub kind: RowKind,
    /// `1 / tolerance` of the row, > 0.
    pub weight: f64,
    /// The rate of the row's quantity along the nominal at `tₑ`, row
    /// units per second: `ġ = |v_rel|² − μ_b/|r_rel|` for a trigger (> 0
    /// where the event's time is free), `r̂·v_rel` for an altitude,
    /// `∇_r lat · v_rel` for a latitude, 0 for a state row. The column of
    /// the event's C/A shift `τ` (format version 4).
    pub rate: f64,
    /// `c Φ(tⱼ, tₑ)` for each TCM `j` (one per [`Plan::tcms`] entry);
    /// entries with `tⱼ ≥ tₑ` are not used.
    pub sens: heapless::Vec<[f64; 6], T>,
}

/// A node of the nominal chain the filter propagates along.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Epoch of the node.
    pub epoch: Epoch,
    /// Nominal absolute state `x*` there, km and km/s.
    pub nominal: StateDev,
    /// Φ(previous node, this node); the identity for the first node.
    pub stm: Stm,
}

/// TCM opportunities the flight plan holds.
pub const MAX_TCMS: usize = 12;
/// Target and trigger rows (and targeted events) the flight plan holds.
pub const MAX_ROWS: usize = 24;
/// Nominal chain nodes the flight plan holds.
pub const MAX_NODES: usize = 256;

/// The uplinked plan with capacities `T` TCMs, `R` rows and events, `K`
/// chain nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan<const T: usize = MAX_TCMS, const R: usize = MAX_ROWS, const K: usize = MAX_NODES> {
    /// Format version, [`PLAN_VERSION`].
    pub version: u16,
    /// Guidance law.
    pub law: GuidanceLaw,
    /// TG's target horizon: each TCM targets the rows of the first
    /// `horizon` events after it (flybys and fixed epochs, in time order);
    /// 0 targets every event ahead. (Format version 3.)
    pub horizon: u8,
    /// Navigation source.
    pub nav: NavSource,
    /// Gating threshold on the normalised innovation squared `ν²/S`.
    pub gate_nis: f64,
    /// White-acceleration process noise PSD, km²/s³.
    pub process_noise_psd: f64,
    /// Prior variances of the filter at [`Plan::start`].
    pub prior_var: [f64; 6],
    /// A priori variances added to the filter's covariance at the first
    /// measurement of each OD arc (km², km²/s²; zeros: none). They stand
    /// for what the linear filter does not model between arcs (flybys far
    /// from the linearisation, maneuver execution), as each ground OD arc
    /// starts from a loose a priori.
    pub arc_prior_var: [f64; 6],
    /// Start of the phase.
    pub start: Epoch,
    /// End of the phase.
    pub end: Epoch,
    /// TCM opportunities in time order.
    pub tcms: heapless::Vec<TcmSlot, T>,
    /// Targeted events in time order.
    pub events: heapless::Vec<Event, R>,
    /// Target and trigger rows.
    pub rows: heapless::Vec<TargetRowSpec<T>, R>,
    /// Nominal chain: the start, every arc end and TCM epoch, and every
    /// epoch at which the filter takes a measurement.
    pub nodes: heapless::Vec<Node, K>,
}

/// The field of the plan a validation error names.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Field {
    Law,
    GateNis,
    ProcessNoisePsd,
    PriorVar,
    ArcPriorVar,
    Start,
    End,
    Tcms,
    TcmEpoch,
    OdStart,
    OdEnd,
    DgStm,
    Events,
    EventEpoch,
    EventLabel,
    EventFreeTime,
    RowEvent,
    RowKind,
    RowWeight,
    RowRate,
    RowSens,
    Nodes,
    NodeEpoch,
    NodeNominal,
    NodeStm,
}

/// A plan that must not be flown, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanError {
    /// The format version is not [`PLAN_VERSION`].
    UnsupportedVersion {
        /// Version found.
        found: u16,
    },
    /// A NaN or infinity (or a value outside its physical range).
    BadValue {
        /// Field.
        field: Field,
        /// Entry index (0 for scalars).
        index: u16,
    },
    /// Epochs not strictly increasing, or outside the phase.
    NotOrdered {
        /// Field.
        field: Field,
        /// Entry index.
        index: u16,
    },
    /// A list with the wrong number of entries.
    Count {
        /// Field.
        field: Field,
        /// Entry index (of the owning row, for sensitivities).
        index: u16,
        /// Entries found.
        found: u16,
        /// Entries expected.
        expected: u16,
    },
    /// Two trigger rows for one event (would make `BBᵀ` singular).
    DuplicateTrigger {
        /// Event index.
        event: u8,
    },
    /// Two rows constraining the same quantity of one event.
    DuplicateRow {
        /// Second row's index.
        row: u16,
    },
    /// A trigger row on a fixed-epoch event.
    TriggerOnFixedEpoch {
        /// Row index.
        row: u16,
    },
    /// An arc end or TCM epoch that is not a node of the chain.
    MissingNode {
        /// Field (OdEnd or TcmEpoch).
        field: Field,
        /// TCM index.
        index: u16,
    },
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::UnsupportedVersion { found } => {
                write!(f, "plan format version {found}, this software reads {PLAN_VERSION}")
            }
            PlanError::BadValue { field, index } => write!(f, "{field:?}[{index}]: not finite or out of range"),
            PlanError::NotOrdered { field, index } => {
                write!(f, "{field:?}[{index}]: epoch out of order or outside the phase")
            }
            PlanError::Count { field, index, found, expected } => {
                write!(f, "{field:?}[{index}]: {found} entries, expected {expected}")
            }
            PlanError::DuplicateTrigger { event } => write!(f, "event {event}: more than one trigger row"),
            PlanError::DuplicateRow { row } => write!(f, "rows[{row}]: duplicates an earlier row"),
            PlanError::TriggerOnFixedEpoch { row } => write!(f, "rows[{row}]: trigger on a fixed-epoch event"),
            PlanError::MissingNode { field, index } => write!(f, "{field:?}[{index}]: epoch is not a chain node"),
        }
    }
}

impl core::error::Error for PlanError {}

/// A plan frame that cannot be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DecodeError {
    /// Fewer bytes than the frame needs.
    Truncated,
    /// More bytes than the frame holds.
    TrailingBytes,
    /// Not a plan frame.
    BadMagic,
    /// Format version not supported.
    UnsupportedVersion {
        /// Version found.
        found: u16,
    },
    /// The CRC does not match: the frame was corrupted.
    CrcMismatch {
        /// CRC stored in the frame.
        stored: u32,
        /// CRC of the bytes received.
        computed: u32,
    },
    /// The payload is not a valid plan encoding (or exceeds a capacity).
    Payload,
    /// The payload decodes, but is not the canonical encoding of the plan
    /// it holds (an over-long varint).
    NonCanonical,
    /// The plan decodes but fails validation.
    Invalid(PlanError),
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Truncated => write!(f, "plan frame truncated"),
            DecodeError::TrailingBytes => write!(f, "bytes after the end of the plan frame"),
            DecodeError::BadMagic => write!(f, "not a plan frame (bad magic)"),
            DecodeError::UnsupportedVersion { found } => {
                write!(f, "plan format version {found}, this software reads {PLAN_VERSION}")
            }
            DecodeError::CrcMismatch { stored, computed } => {
                write!(f, "plan frame corrupted: CRC {computed:#010x}, frame says {stored:#010x}")
            }
            DecodeError::Payload => write!(f, "plan payload is not a valid encoding or exceeds a capacity"),
            DecodeError::NonCanonical => write!(f, "plan payload is not the canonical encoding of the plan it holds"),
            DecodeError::Invalid(e) => write!(f, "invalid plan: {e}"),
        }
    }
}

impl core::error::Error for DecodeError {}

impl From<FrameError> for DecodeError {
    fn from(e: FrameError) -> Self {
        match e {
            FrameError::Truncated => DecodeError::Truncated,
            FrameError::TrailingBytes => DecodeError::TrailingBytes,
            FrameError::BadMagic => DecodeError::BadMagic,
            FrameError::UnsupportedVersion { found, .. } => DecodeError::UnsupportedVersion { found },
            FrameError::CrcMismatch { stored, computed } => DecodeError::CrcMismatch { stored, computed },
        }
    }
}

pub use crate::frame::BufferTooSmall;

/// How well posed each TG solve of the plan will be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Posedness {
    /// Rows ahead (events after the TCM), less the trigger rows that give
    /// a free C/A time (each eliminates its time, not an impulse).
    pub rows: u16,
    /// Unknowns: 3 × TCMs from this one on that precede the last event ahead.
    pub unknowns: u16,
}

impl Posedness {
    /// More rows than unknowns: the solve will be least squares.
    pub fn over_determined(&self) -> bool {
        self.rows > self.unknowns
    }
}

fn idx(i: usize) -> u16 {
    u16::try_from(i).unwrap_or(u16::MAX)
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl<const T: usize, const R: usize, const K: usize> Plan<T, R, K> {
    /// Check every rule a flyable plan obeys; the first violation is
    /// returned as a typed error naming the field and entry.
    pub fn validate(&self) -> Result<(), PlanError> {
        use PlanError::*;
        if self.version != PLAN_VERSION {
            return Err(UnsupportedVersion { found: self.version });
        }
        let law_ok = match self.law {
            GuidanceLaw::Target(s) => {
                s.pivot_tol.is_finite()
                    && s.pivot_tol > 0.0
                    && s.pivot_tol < 1.0
                    && s.rank_tol.is_finite()
                    && s.rank_tol > 0.0
                    && s.rank_tol < 1.0
            }
            GuidanceLaw::Differential { q_s2 } => q_s2.is_finite() && q_s2 >= 0.0,
        };
        let scalar = |ok: bool, field: Field| if ok { Ok(()) } else { Err(BadValue { field, index: 0 }) };
        scalar(law_ok, Field::Law)?;
        scalar(self.gate_nis.is_finite() && self.gate_nis > 0.0, Field::GateNis)?;
        scalar(self.process_noise_psd.is_finite() && self.process_noise_psd >= 0.0, Field::ProcessNoisePsd)?;
        for (i, v) in self.prior_var.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(BadValue { field: Field::PriorVar, index: idx(i) });
            }
        }
        for (i, v) in self.arc_prior_var.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(BadValue { field: Field::ArcPriorVar, index: idx(i) });
            }
        }
        scalar(self.start.is_finite(), Field::Start)?;
        scalar(self.end.is_finite(), Field::End)?;
        if !(self.end > self.start) {
            return Err(NotOrdered { field: Field::End, index: 0 });
        }
        self.validate_tcms()?;
        self.validate_events_and_rows()?;
        self.validate_nodes()
    }

    fn validate_tcms(&self) -> Result<(), PlanError> {
        use PlanError::*;
        if self.tcms.is_empty() {
            return Err(Count { field: Field::Tcms, index: 0, found: 0, expected: 1 });
        }
        let mut prev = self.start;
        for (k, s) in self.tcms.iter().enumerate() {
            let i = idx(k);
            for (field, e) in [(Field::OdStart, s.od_start), (Field::OdEnd, s.od_end), (Field::TcmEpoch, s.epoch)] {
                if !e.is_finite() {
                    return Err(BadValue { field, index: i });
                }
            }
            if !s.dg_stm.is_finite() {
                return Err(BadValue { field: Field::DgStm, index: i });
            }
            if !(s.od_start >= prev) {
                return Err(NotOrdered { field: Field::OdStart, index: i });
            }
            if !(s.od_end > s.od_start) {
                return Err(NotOrdered { field: Field::OdEnd, index: i });
            }
            if !(s.epoch > s.od_end && s.epoch < self.end) {
                return Err(NotOrdered { field: Field::TcmEpoch, index: i });
            }
            prev = s.epoch;
        }
        Ok(())
    }

    fn validate_events_and_rows(&self) -> Result<(), PlanError> {
        use PlanError::*;
        let mut prev = self.start;
        for (e, ev) in self.events.iter().enumerate() {
            let i = idx(e);
            if !ev.epoch.is_finite() {
                return Err(BadValue { field: Field::EventEpoch, index: i });
            }
            if !(ev.epoch > prev && ev.epoch <= self.end) {
                return Err(NotOrdered { field: Field::EventEpoch, index: i });
            }
            if ev.label.is_empty() {
                return Err(BadValue { field: Field::EventLabel, index: i });
            }
            let fixed_epoch = ev.kind == EventKind::FixedEpoch;
            if !(ev.free_time_s.is_finite() && ev.free_time_s >= 0.0) || (fixed_epoch && ev.free_time_s != 0.0) {
                return Err(BadValue { field: Field::EventFreeTime, index: i });
            }
            prev = ev.epoch;
        }
        let tcms = self.tcms.len();
        for (r, row) in self.rows.iter().enumerate() {
            let i = idx(r);
            let Some(ev) = self.events.get(usize::from(row.event)) else {
                return Err(BadValue { field: Field::RowEvent, index: i });
            };
            if let RowKind::State(c) = row.kind {
                if c >= 6 {
                    return Err(BadValue { field: Field::RowKind, index: i });
                }
            }
            if row.kind == RowKind::Trigger && ev.kind == EventKind::FixedEpoch {
                return Err(TriggerOnFixedEpoch { row: i });
            }
            if !(row.weight.is_finite() && row.weight > 0.0) {
                return Err(BadValue { field: Field::RowWeight, index: i });
            }
            // A free time is eliminated by dividing by the trigger's rate.
            if !row.rate.is_finite() || (row.kind == RowKind::Trigger && ev.free_time_s > 0.0 && !(row.rate > 0.0)) {
                return Err(BadValue { field: Field::RowRate, index: i });
            }
            if row.sens.len() != tcms {
                return Err(Count { field: Field::RowSens, index: i, found: idx(row.sens.len()), expected: idx(tcms) });
            }
            if !row.sens.iter().all(|s| finite(s)) {
                return Err(BadValue { field: Field::RowSens, index: i });
            }
            for earlier in self.rows.iter().take(r) {
                if earlier.event == row.event && earlier.kind == row.kind {
                    return Err(if row.kind == RowKind::Trigger { DuplicateTrigger { event: row.event } } else { DuplicateRow { row: i } });
                }
            }
        }
        Ok(())
    }

    fn validate_nodes(&self) -> Result<(), PlanError> {
        use PlanError::*;
        let Some(first) = self.nodes.first() else {
            return Err(Count { field: Field::Nodes, index: 0, found: 0, expected: 1 });
        };
        if first.epoch != self.start {
            return Err(NotOrdered { field: Field::NodeEpoch, index: 0 });
        }
        let mut prev: Option<Epoch> = None;
        for (n, node) in self.nodes.iter().enumerate() {
            let i = idx(n);
            if !node.epoch.is_finite() {
                return Err(BadValue { field: Field::NodeEpoch, index: i });
            }
            if prev.is_some_and(|p| !(node.epoch > p)) || node.epoch > self.end {
                return Err(NotOrdered { field: Field::NodeEpoch, index: i });
            }
            if !finite(&node.nominal) {
                return Err(BadValue { field: Field::NodeNominal, index: i });
            }
            if !node.stm.is_finite() {
                return Err(BadValue { field: Field::NodeStm, index: i });
            }
            prev = Some(node.epoch);
        }
        for (k, s) in self.tcms.iter().enumerate() {
            if self.node_at(s.od_end).is_none() {
                return Err(MissingNode { field: Field::OdEnd, index: idx(k) });
            }
            if self.node_at(s.epoch).is_none() {
                return Err(MissingNode { field: Field::TcmEpoch, index: idx(k) });
            }
        }
        Ok(())
    }

    /// Index of the chain node at exactly `epoch`.
    pub fn node_at(&self, epoch: Epoch) -> Option<usize> {
        self.nodes.iter().position(|n| n.epoch == epoch)
    }

    /// Whether TCM `k`'s TG problem targets event `e`: the event lies after
    /// `tₖ` and, with a [`Plan::horizon`] `H > 0`, is one of the first `H`
    /// events after it (the events are in time order).
    pub fn targets(&self, k: usize, e: usize) -> bool {
        let (Some(slot), Some(ev)) = (self.tcms.get(k), self.events.get(e)) else { return false };
        ev.epoch > slot.epoch
            && (self.horizon == 0 || self.events.iter().take(e + 1).filter(|x| x.epoch > slot.epoch).count() <= usize::from(self.horizon))
    }

    /// Rows ahead and unknowns of the TG solve at TCM `k`.
    pub fn posedness(&self, k: usize) -> Option<Posedness> {
        let t_k = self.tcms.get(k)?.epoch;
        // A free time's trigger row is no constraint: it gives the time.
        let rows = self.rows_ahead(k).filter(|&i| !self.rows.get(i).is_some_and(|r| self.gives_time(r))).count();
        let targeted = self.events.iter().enumerate().filter(|(e, _)| self.targets(k, *e));
        let last_event = targeted.map(|(_, e)| e.epoch).fold(t_k, |a, b| if b > a { b } else { a });
        let tcms = self.tcms.iter().skip(k).filter(|s| s.epoch < last_event).count();
        Some(Posedness { rows: idx(rows), unknowns: idx(3 * tcms) })
    }

    /// Fill `out` with the TG problem of TCM `k` for the deviation `dx`
    /// (`δx̃ₖ` at `tₖ`, before the burn): one row per row spec of an event
    /// after `tₖ`, blocks `c Φ(tⱼ, tₑ) I_v` for `j ≥ k` with `tⱼ < tₑ` and
    /// zero otherwise (causality), right-hand side `−c Φ(tₖ, tₑ) δx̃ₖ`
    /// (docs/METHODS.md §2). `out` is left empty when `k` is not a TCM.
    pub fn tg_problem(&self, k: usize, dx: &StateDev, out: &mut TgProblem<R, T>) {
        let rows = self.rows.iter().map(|spec| (spec.sens.get(k..).unwrap_or(&[]), 0.0, spec.rate));
        self.fill_tg(k, dx, rows, out);
    }

    /// Indices of the row specs whose event TCM `k` targets
    /// ([`Plan::targets`]), in order (the rows of its TG problem).
    pub fn rows_ahead(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        self.rows.iter().enumerate().filter_map(move |(i, spec)| self.targets(k, usize::from(spec.event)).then_some(i))
    }

    /// Whether `row` is the trigger row of an event whose time is free:
    /// it gives that time's shift `τ` rather than a constraint.
    fn gives_time(&self, row: &TargetRowSpec<T>) -> bool {
        row.kind == RowKind::Trigger && self.events.get(usize::from(row.event)).is_some_and(|e| e.free_time_s > 0.0)
    }

    /// The TG problem of TCM `k` from sensitivities given per row spec
    /// (`sens` from TCM `k` on, `c Φ(tⱼ, tₑ)` for `j = k, k+1, …`), a
    /// constant `κ` and the row's rate: `rhs = −sens[0]·δx̃ₖ + κ`. The
    /// plan's own rows are `κ = 0` with the spec's rate; a ground update
    /// about another reference brings its own ([`crate::guidance_update`]).
    /// Row specs of events TCM `k` does not target are skipped together
    /// with their item of `rows`.
    ///
    /// An event with a free time ([`Event::free_time_s`]) has its shift
    /// `τ` eliminated: each of its rows `bᵢ·Δv + ċᵢ τ = rhsᵢ` less
    /// `ċᵢ/ġ` times its trigger row `b_g·Δv + ġ τ = rhs_g`, which leaves
    /// the rows and goes to [`TgProblem::times`] ([`crate::tg`], "Free
    /// target times").
    pub(crate) fn fill_tg<'a>(
        &self,
        k: usize,
        dx: &StateDev,
        rows: impl Iterator<Item = (&'a [[f64; 6]], f64, f64)>,
        out: &mut TgProblem<R, T>,
    ) {
        out.rows.clear();
        out.times.clear();
        out.tcms = self.tcms.len().saturating_sub(k);
        // Per row of `out`: its event, its rate, and whether it gives its
        // event's free time.
        let mut of_row = [(0u8, 0.0f64, false); R];
        for (spec, (sens, constant, rate)) in self.rows.iter().zip(rows) {
            let Some(t_e) = self.events.get(usize::from(spec.event)).map(|e| e.epoch) else { continue };
            if !self.targets(k, usize::from(spec.event)) {
                continue;
            }
            let mut row = TgRow::<T> { b: [[0.0; 3]; T], rhs: 0.0, weight: spec.weight };
            for ((blk, sens), slot) in row.b.iter_mut().zip(sens).zip(self.tcms.iter().skip(k)) {
                if slot.epoch < t_e {
                    *blk = [sens[3], sens[4], sens[5]];
                }
            }
            row.rhs = -sens.first().map_or(f64::NAN, |c| crate::types::dot6(c, dx)) + constant;
            if let Some(slot) = of_row.get_mut(out.rows.len()) {
                *slot = (spec.event, rate, self.gives_time(spec));
            }
            let _ = out.rows.push(row);
        }
        for (t, &(event, rate, gives)) in of_row.iter().enumerate().take(out.rows.len()) {
            let Some(&trigger) = out.rows.get(t).filter(|_| gives) else { continue };
            for (i, (row, (e, ci, _))) in out.rows.iter_mut().zip(&of_row).enumerate() {
                if *e == event && i != t {
                    let alpha = ci / rate;
                    crate::dense::axpy(row.b.as_flattened_mut(), -alpha, trigger.b.as_flattened());
                    row.rhs -= alpha * trigger.rhs;
                }
            }
            let bound_s = self.events.get(usize::from(event)).map_or(0.0, |e| e.free_time_s);
            let _ = out.times.push(FreeTime { trigger, rate, bound_s, fixed_s: None });
        }
        // The trigger rows that gave their times leave the rows.
        let mut i = 0;
        out.rows.retain(|_| {
            let gives = of_row.get(i).is_some_and(|r| r.2);
            i += 1;
            !gives
        });
    }

    /// The plan's identity: the CRC-32 of its postcard payload (the bytes
    /// between a frame's header and trailer), computed without a buffer.
    /// Ground updates name the plan they were built for by it.
    pub fn id(&self) -> u32 {
        crate::crc::crc32_of(self).unwrap_or(0)
    }

    /// Write the binary frame into `buf`; returns the bytes written.
    pub fn encode<'a>(&self, buf: &'a mut [u8]) -> Result<&'a [u8], BufferTooSmall> {
        frame::encode(MAGIC, PLAN_VERSION, self, buf)
    }

    /// A plan with nothing in it (it fails validation): the storage a
    /// frame is decoded into.
    pub fn empty() -> Self {
        Plan {
            version: PLAN_VERSION,
            law: GuidanceLaw::Target(TgSettings::default()),
            horizon: 0,
            nav: NavSource::GroundFix,
            gate_nis: 0.0,
            process_noise_psd: 0.0,
            prior_var: [0.0; 6],
            arc_prior_var: [0.0; 6],
            start: Epoch(0.0),
            end: Epoch(0.0),
            tcms: heapless::Vec::new(),
            events: heapless::Vec::new(),
            rows: heapless::Vec::new(),
            nodes: heapless::Vec::new(),
        }
    }

    /// Read and validate a binary frame into a new plan. Convenient on the
    /// ground; on board use [`Plan::decode_into`], which needs no stack
    /// space for the plan itself.
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut plan = Self::empty();
        plan.decode_into(bytes)?;
        Ok(plan)
    }

    /// Read and validate a binary frame into `self`, element by element,
    /// so that the stack holds one element at a time, never a whole plan.
    ///
    /// The frame's magic, version, length and CRC are checked before
    /// `self` is touched, so a truncated or corrupted frame changes
    /// nothing. A frame that passes its CRC but holds a bad payload or an
    /// invalid plan leaves `self` partly written and failing validation:
    /// decode into a standby slot and switch to it on success.
    pub fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let payload = frame::payload(MAGIC, PLAN_VERSION, bytes)?;
        let mut r = Reader(payload);
        self.read_fields(&mut r).map_err(|()| DecodeError::Payload)?;
        if !r.is_done() {
            return Err(DecodeError::Payload);
        }
        if !frame::encodes_to(self, payload) {
            return Err(DecodeError::NonCanonical);
        }
        self.validate().map_err(DecodeError::Invalid)
    }

    /// The postcard layout of [`Plan`]: its fields in declaration order,
    /// each list as a varint length and its elements (the same bytes
    /// `postcard::to_slice` writes for the whole struct).
    fn read_fields(&mut self, r: &mut Reader<'_>) -> Result<(), ()> {
        self.version = r.take()?;
        self.law = r.take()?;
        self.horizon = r.take()?;
        self.nav = r.take()?;
        self.gate_nis = r.take()?;
        self.process_noise_psd = r.take()?;
        self.prior_var = r.take()?;
        self.arc_prior_var = r.take()?;
        self.start = r.take()?;
        self.end = r.take()?;
        r.list(&mut self.tcms)?;
        r.list(&mut self.events)?;
        r.list(&mut self.rows)?;
        r.list(&mut self.nodes)
    }
}
