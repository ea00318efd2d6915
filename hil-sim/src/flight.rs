//! The flight software behind the link: the executive, the slots its
//! update frames are decoded into, and the frame being assembled from
//! uplink chunks; [`Flight::answer`] is its reply to one request, whatever
//! bytes the request holds.
//!
//! A request is taken only in its canonical form ([`TickRequest::canonical`]):
//! the fields its kind does not use are zero, so that one message has one
//! image in shared memory and every accepted request re-encodes to itself.

use crate::{kind, outcome, TickRequest, TickResponse, SCHEMA_VERSION, UPLINK_CHUNK, UPLINK_MAX};
use guidance_core::exec::Executive;
use guidance_core::plan::{Plan, MAX_NODES, MAX_ROWS, MAX_TCMS};
use guidance_core::uplink::Standby;

/// The flight software of one process.
#[derive(Debug, Clone)]
pub struct Flight {
    /// The executive.
    pub exec: Executive,
    standby: Box<Standby<MAX_TCMS, MAX_ROWS, MAX_NODES>>,
    frame: Vec<u8>,
    session: u64,
}

impl Flight {
    /// The flight software serving `session` with `plan`.
    pub fn new(plan: Plan, session: u64) -> Result<Flight, String> {
        let exec = Executive::new(plan).map_err(|e| e.to_string())?;
        Ok(Flight { exec, standby: Box::new(Standby::new()), frame: Vec::new(), session })
    }

    /// Bytes of update frame assembled so far.
    pub fn assembling(&self) -> usize {
        self.frame.len()
    }

    /// The reply to `req`. A malformed request (schema, session, kind, a
    /// non-canonical image, a chunk too long) changes nothing but the frame
    /// being assembled, which a bad chunk abandons; one the executive
    /// refuses changes nothing.
    pub fn answer(&mut self, req: &TickRequest) -> TickResponse {
        if req.schema != SCHEMA_VERSION {
            return TickResponse::to(
                req,
                outcome::MALFORMED,
                &format!("schema {} (this flight process speaks {SCHEMA_VERSION})", req.schema),
            );
        }
        if req.session != self.session {
            return TickResponse::to(
                req,
                outcome::MALFORMED,
                &format!("session {} (this flight process serves {})", req.session, self.session),
            );
        }
        if req.kind == kind::UPLINK {
            return self.chunk(req);
        }
        match req.canonical() {
            Ok(c) if c.to_bytes() == req.to_bytes() => {}
            Ok(_) => {
                return TickResponse::to(
                    req,
                    outcome::MALFORMED,
                    &format!("request kind {}: a field it does not use is not zero", req.kind),
                )
            }
            Err(e) => return TickResponse::to(req, outcome::MALFORMED, &e),
        }
        match req.kind {
            kind::RESET => {
                self.exec.reset();
                self.frame.clear();
                return TickResponse::to(req, outcome::OK, "");
            }
            kind::SHUTDOWN => return TickResponse::to(req, outcome::OK, ""),
            _ => {}
        }
        let input = match req.input() {
            Ok(i) => i,
            Err(e) => return TickResponse::to(req, outcome::MALFORMED, &e),
        };
        match self.exec.step(guidance_core::Epoch(req.epoch), &input) {
            Ok(out) => {
                let mut r = TickResponse::to(req, outcome::OK, "");
                r.status = out.status;
                r.est_epoch = out.estimate.epoch.0;
                r.est_dx = out.estimate.dx;
                r.est_p = out.estimate.p;
                if let Some(c) = out.command {
                    r.cmd_valid = 1;
                    r.cmd_tcm = u32::from(c.tcm);
                    r.cmd_epoch = c.epoch.0;
                    r.cmd_dv_kms = c.dv.0;
                }
                r
            }
            Err(e) => TickResponse::to(req, outcome::REFUSED, &e.to_string()),
        }
    }

    /// One uplink chunk: appended; the last applies the frame.
    fn chunk(&mut self, req: &TickRequest) -> TickResponse {
        let n = req.uplink_len as usize;
        if n > UPLINK_CHUNK || self.frame.len() + n > UPLINK_MAX {
            self.frame.clear();
            return TickResponse::to(
                req,
                outcome::MALFORMED,
                &format!("uplink chunk of {n} bytes: a chunk holds {UPLINK_CHUNK}, a frame {UPLINK_MAX}"),
            );
        }
        match req.canonical() {
            Ok(c) if c.to_bytes() == req.to_bytes() => {}
            _ => {
                self.frame.clear();
                return TickResponse::to(
                    req,
                    outcome::MALFORMED,
                    "uplink chunk: a byte past its length, its epoch or its last flag is not canonical",
                );
            }
        }
        self.frame.extend_from_slice(req.uplink.get(..n).unwrap_or_default());
        if req.uplink_last == 0 {
            return TickResponse::to(req, outcome::OK, "");
        }
        let frame = std::mem::take(&mut self.frame);
        match self.exec.uplink(&frame, &mut self.standby) {
            Ok(_) => TickResponse::to(req, outcome::OK, ""),
            Err(e) => TickResponse::to(req, outcome::REFUSED, &e.to_string()),
        }
    }
}
