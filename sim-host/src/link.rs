//! The link between the simulator and the flight software:
//! `step(epoch, input) -> reply`. The campaign talks only to
//! [`FlightLink`]; the in-process executive is one implementation, an FMU
//! (`fmu_link`, feature `fmu-link`) another, and a flight-software process
//! over shared memory plugs in the same way.

use guidance_core::exec::{Executive, Input, ManeuverCommand};
use guidance_core::od::NavState;
use guidance_core::Epoch;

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
}
