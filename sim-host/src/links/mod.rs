//! The link between the simulator and the flight software:
//! `step(epoch, input) -> reply`. The campaign talks only to
//! [`FlightLink`]; the in-process executive is one implementation, an FMU
//! (`links::fmu`, feature `fmu-link`) another, and a flight-software process
//! over shared memory (`links::ipc`, feature `ipc-link`) a third.

#[cfg(feature = "fmu-link")]
pub mod fmi3;
#[cfg(feature = "fmu-link")]
pub mod fmu;
#[cfg(feature = "ipc-link")]
pub mod ipc;
pub mod open;

pub use open::{in_process, LinkFactory, LinkOptions, LinkSpec, OpenError};

use crate::ground::filter::Update;
use guidance_core::exec::{Executive, Guidance, Input, ManeuverCommand, Memory};
use guidance_core::od::NavState;
use guidance_core::plan::{MAX_NODES, MAX_ROWS, MAX_TCMS};
use guidance_core::Epoch;

/// A saved state of the flight software, to fly an OD arc again from it:
/// its estimate then (whose covariance the ground reads) and the link's
/// own way back to it.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The estimate at the save.
    pub nav: NavState,
    /// How the link returns to it.
    pub mark: Mark,
}

/// How a link returns to a [`Snapshot`].
#[derive(Debug, Clone)]
pub enum Mark {
    /// The executive's whole memory (in process).
    Memory(Box<Memory<MAX_TCMS, MAX_ROWS, MAX_NODES>>),
    /// The number of steps since the reset: the link resets and replays
    /// them (the executive is deterministic, so it comes back bit for bit).
    Replay(usize),
    /// The flight software's own serialised state (an FMU's), and the
    /// update frames the link had queued for the next step.
    State {
        /// The serialised state.
        bytes: Vec<u8>,
        /// The frames queued.
        queued: Vec<u8>,
    },
}
/// A guidance update at the plan's capacities.
pub type GuidanceFrame = Guidance<MAX_TCMS, MAX_ROWS>;

/// What the flight software answers to a step: what crosses any link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reply {
    /// The maneuver commanded in this step, if any.
    pub command: Option<ManeuverCommand>,
    /// The executive's status word ([`guidance_core::exec::status`]).
    pub status: u32,
    /// The on-board estimate and its full covariance (every link carries
    /// them: in process, the FMU's `est.*` outputs, the ipc response).
    pub estimate: Option<NavState>,
}

/// A step that did not go through.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The flight software refused the input (its state is unchanged).
    #[error("refused: {0}")]
    Refused(String),
    /// The link itself failed (FMU call, transport).
    #[error("link: {0}")]
    Link(String),
}

/// The flight software as the simulator sees it.
pub trait FlightLink {
    /// Advance the flight software to `epoch` with `input`.
    fn step(&mut self, epoch: Epoch, input: &Input) -> Result<Reply, LinkError>;
    /// Back to the initial state of the plan.
    fn reset(&mut self) -> Result<(), LinkError>;
    /// After a [`LinkError::Link`]: bring up fresh flight software, so
    /// that the sample can be flown again. Links that cannot, refuse.
    fn restart(&mut self) -> Result<(), LinkError> {
        Err(LinkError::Link("this link cannot restart".into()))
    }
    /// Uplink a re-centred stretch of the filter's chain
    /// ([`guidance_core::reference`]). Links that do not carry it refuse.
    fn update_reference(&mut self, _update: &Update) -> Result<(), LinkError> {
        Err(LinkError::Link("this link carries no reference update".into()))
    }
    /// Uplink the ground's guidance update for one TCM
    /// ([`guidance_core::guidance_update`]). Links that do not carry it
    /// refuse.
    fn update_guidance(&mut self, _update: &GuidanceFrame) -> Result<(), LinkError> {
        Err(LinkError::Link("this link carries no guidance update".into()))
    }
    /// The flight software's state, to fly an OD arc again from it.
    fn save(&mut self) -> Result<Snapshot, LinkError> {
        Err(LinkError::Link("this link cannot save the flight software's state".into()))
    }
    /// Back to a state from [`FlightLink::save`] of this link, legs and
    /// updates included.
    fn load(&mut self, _state: &Snapshot) -> Result<(), LinkError> {
        Err(LinkError::Link("this link cannot restore the flight software's state".into()))
    }
}

/// What a link that returns to a saved state by replay records since the
/// reset, in order: each update frame it uplinked and each step.
#[derive(Debug, Clone)]
pub enum Event {
    /// An update frame.
    Frame(Vec<u8>),
    /// A step to the epoch with the input.
    Step(Epoch, Input),
}

/// A link that carries the ground's updates as their encoded frames.
pub trait Uplink: FlightLink {
    /// Uplink one update frame (a link that replays records it as an
    /// [`Event::Frame`]).
    fn frame(&mut self, bytes: &[u8]) -> Result<(), LinkError>;
}

/// A link whose flight software cannot hand its state out: it saves by
/// counting [`Event`]s and restores by resetting and replaying them (the
/// executive is deterministic, so it comes back bit for bit).
pub trait Replay: Uplink {
    /// The events since the reset.
    fn events(&mut self) -> &mut Vec<Event>;
}

/// Encode an update with `encode` and uplink it through `link`.
pub fn send_update<L: Uplink + ?Sized>(link: &mut L, encode: impl FnOnce(&mut [u8]) -> Option<usize>) -> Result<(), LinkError> {
    let mut buf = vec![0u8; 1 << 20];
    let n = encode(&mut buf).ok_or_else(|| LinkError::Link("an update frame exceeds 1 MiB".into()))?;
    link.frame(buf.get(..n).unwrap_or_default())
}

/// Back to `state`, a [`Mark::Replay`] of `link`: reset, then replay the
/// events before the mark. An input or a frame refused then is refused
/// again; any other failure ends the replay.
pub fn replay_to<L: Replay + ?Sized>(link: &mut L, state: &Snapshot) -> Result<(), LinkError> {
    let Mark::Replay(n) = state.mark else { return Err(LinkError::Link("a saved state of another link".into())) };
    let mut past = std::mem::take(link.events());
    if n > past.len() {
        return Err(LinkError::Link(format!("a saved state {n} events in, the link has recorded {}", past.len())));
    }
    past.truncate(n);
    link.reset()?;
    for event in past {
        let done = match event {
            Event::Frame(bytes) => link.frame(&bytes),
            Event::Step(epoch, input) => link.step(epoch, &input).map(|_| ()),
        };
        match done {
            Ok(()) | Err(LinkError::Refused(_)) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// The executive called in process.
pub struct InProcess(pub Executive);

impl FlightLink for InProcess {
    fn step(&mut self, epoch: Epoch, input: &Input) -> Result<Reply, LinkError> {
        let out = self.0.step(epoch, input).map_err(|e| LinkError::Refused(e.to_string()))?;
        Ok(Reply { command: out.command, status: out.status, estimate: Some(out.estimate) })
    }
    fn reset(&mut self) -> Result<(), LinkError> {
        self.0.reset();
        Ok(())
    }
    fn update_reference(&mut self, update: &Update) -> Result<(), LinkError> {
        self.0.update_reference(update).map_err(|e| LinkError::Refused(e.to_string()))
    }
    fn update_guidance(&mut self, update: &GuidanceFrame) -> Result<(), LinkError> {
        self.0.update_guidance(update).map_err(|e| LinkError::Refused(e.to_string()))
    }
    fn save(&mut self) -> Result<Snapshot, LinkError> {
        Ok(Snapshot { nav: self.0.state().nav, mark: Mark::Memory(Box::new(self.0.memory())) })
    }
    fn load(&mut self, state: &Snapshot) -> Result<(), LinkError> {
        match &state.mark {
            Mark::Memory(m) => self.0.restore_memory(m).map_err(|e| LinkError::Refused(e.to_string())),
            _ => Err(LinkError::Link("a saved state of another link".into())),
        }
    }
}
