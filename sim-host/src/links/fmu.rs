//! The flight software as an FMI 3.0 co-simulation FMU, imported with the
//! `fmi` crate: a [`FlightLink`] the campaign drives exactly as it drives
//! the in-process executive (`sim-host campaign --link fmu=PATH`).
//!
//! A step to epoch `t` with an input sets the FMU's `fix.*` or `meas.*`
//! inputs and calls `doStep` from the FMU's time to `t` (the FMU takes an
//! input at its own epoch, here `t`); the reply is read from `cmd.*` (the
//! impulse in km/s, the executive's own bits; the FMU keeps a command out
//! until its epoch, and the link reports it once), `status`
//! and the estimate (`est.epoch`, `est.dx` … `est.dvz`, the covariance
//! `est.Pij`). A refused input shows as a new `count.refused_inputs`. The
//! campaign's plan is one the FMU carries among its resources (`plan.gcpl`,
//! `plan-filter.gcpl`; compared on loading, the one found is set as
//! `plan_file`) or, any other (another scenario's, another mission
//! kind's), uplinked as its binary frame through the FMU's `plan`
//! parameter before each initialisation; its law and DG weight are set
//! per link from the law flown.
//!
//! The ground's updates are encoded as their frames and set, back to back,
//! as the FMU's Binary `uplink` input of the next step, which applies them
//! before that step's input: a guidance update sent before a fix serves
//! the fix's TCM, as in process.
//!
//! The filter's re-centring passes fly an arc again from a saved state:
//! the FMU's own, serialised (`fmi3GetFMUState`, `fmi3SerializeFMUState`,
//! and back), which holds the executive's whole memory. `fmi` 0.8 compiles
//! those calls out of its instance type, so the link makes its calls on
//! the FMU's raw C API ([`crate::links::fmi3`]).

use crate::ground::filter::Update;
use crate::links::fmi3::{CallError, Instance};
use crate::links::{send_update, FlightLink, GuidanceFrame, LinkError, Mark, Reply, Snapshot, Uplink};
use crate::tour::uplink::Law;
use fmi::fmi3::import::Fmi3Import;
use fmi::traits::FmiImport;
use guidance_core::exec::{Input, ManeuverCommand};
use guidance_core::od::{NavState, Observable};
use guidance_core::plan::{GuidanceLaw, Plan};
use guidance_core::{DeltaV, Epoch};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Value references of the variables the link uses, by name from the
/// FMU's model description.
#[derive(Debug, Clone, Copy)]
struct Refs {
    law: u32,
    dg_q: u32,
    fix_valid: u32,
    fix: [u32; 13],
    meas_valid: u32,
    meas_type: u32,
    meas: [u32; 9],
    cmd_valid: u32,
    cmd_tcm: u32,
    cmd: [u32; 4],
    status: u32,
    refused: u32,
    time: u32,
    uplink: u32,
    plan_file: u32,
    /// The `plan` parameter (absent from an FMU built before it).
    plan: Option<u32>,
    est: [u32; 7],
    est_p: [u32; 21],
}

const EST: [&str; 7] = ["est.epoch", "est.dx", "est.dy", "est.dz", "est.dvx", "est.dvy", "est.dvz"];

/// The plan resources a `cargo fmu` archive carries.
const PLAN_FILES: [&str; 2] = ["plan.gcpl", "plan-filter.gcpl"];

/// `(i, j)` of the 21 covariance outputs `est.P{i+1}{j+1}`, `i ≤ j`.
fn upper() -> impl Iterator<Item = (usize, usize)> {
    (0..6).flat_map(|i| (i..6).map(move |j| (i, j)))
}

const FIX: [&str; 13] = [
    "fix.epoch",
    "fix.dx",
    "fix.dy",
    "fix.dz",
    "fix.dvx",
    "fix.dvy",
    "fix.dvz",
    "fix.var_x",
    "fix.var_y",
    "fix.var_z",
    "fix.var_vx",
    "fix.var_vy",
    "fix.var_vz",
];
const MEAS: [&str; 9] =
    ["meas.epoch", "meas.value", "meas.sigma", "meas.obs_x", "meas.obs_y", "meas.obs_z", "meas.obs_vx", "meas.obs_vy", "meas.obs_vz"];
const CMD: [&str; 4] = ["cmd.epoch", "cmd.dv_x_kms", "cmd.dv_y_kms", "cmd.dv_z_kms"];

/// A loaded FMU, shared by the links of every worker thread.
pub struct FmuImport {
    import: Arc<Fmi3Import>,
    refs: Refs,
    plan: Plan,
    plan_file: std::ffi::CString,
    /// The plan's frame for the `plan` parameter, when no resource is it.
    frame: Option<Vec<u8>>,
}

fn link_err(what: &str) -> impl Fn(CallError) -> LinkError + '_ {
    move |e| LinkError::Link(format!("{what}: {e}"))
}

/// Why an FMU could not be imported or instantiated.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The archive could not be read or unpacked.
    #[error("{}: {source}", path.display())]
    Archive {
        /// The FMU.
        path: PathBuf,
        /// What the importer said.
        source: fmi::Error,
    },
    /// Another FMI version.
    #[error("{}: FMI {version} (the link imports FMI 3.0)", path.display())]
    Version {
        /// The FMU.
        path: PathBuf,
        /// The version of its model description.
        version: String,
    },
    /// A variable the link uses is missing.
    #[error("{}: no variable {name:?}", path.display())]
    Variable {
        /// The FMU.
        path: PathBuf,
        /// The variable.
        name: String,
    },
    /// A plan resource that does not decode.
    #[error("{}: {source}", path.display())]
    PlanResource {
        /// The resource.
        path: PathBuf,
        /// Why it does not decode.
        source: guidance_core::plan::DecodeError,
    },
    /// None of the plans carried is the campaign's, and the FMU takes no
    /// `plan` parameter to uplink it.
    #[error("{}: none of its plans ({}) is this campaign's, and it has no `plan` parameter to take it; rebuild it with `cargo fmu`", path.display(), PLAN_FILES.join(", "))]
    OtherPlan {
        /// The FMU.
        path: PathBuf,
    },
    /// A link asked for a plan of other dimensions than the one loaded.
    #[error("the FMU carries another plan than the one asked for")]
    PlanAsked,
    /// The instance could not be made.
    #[error("{0}")]
    Instance(String),
    /// The instance could not be initialised.
    #[error("{0}")]
    Initialise(LinkError),
}

impl FmuImport {
    /// Load the FMU at `path`: FMI 3.0, with every variable the link
    /// uses, flying `plan` (apart from its law) from the resource that
    /// carries it, else uplinked through the `plan` parameter.
    pub fn load(path: &Path, plan: &Plan) -> Result<FmuImport, ImportError> {
        let archive = |source| ImportError::Archive { path: path.to_path_buf(), source };
        let version = fmi::import::peek_descr_path(path).map_err(archive)?.fmi_version;
        if !version.starts_with("3.") {
            return Err(ImportError::Version { path: path.to_path_buf(), version });
        }
        let import: Fmi3Import = fmi::import::from_path(path).map_err(archive)?;
        let md = import.model_description();
        let vars: Vec<(String, u32)> = md.model_variables.iter_abstract().map(|v| (v.name().to_string(), v.value_reference())).collect();
        let find = |n: &str| {
            vars.iter()
                .find(|(m, _)| m == n)
                .map(|(_, r)| *r)
                .ok_or_else(|| ImportError::Variable { path: path.to_path_buf(), name: n.to_string() })
        };
        fn many<const N: usize>(names: &[&str; N], find: &impl Fn(&str) -> Result<u32, ImportError>) -> Result<[u32; N], ImportError> {
            let mut refs = [0u32; N];
            for (r, n) in refs.iter_mut().zip(names) {
                *r = find(n)?;
            }
            Ok(refs)
        }
        let est_names: Vec<String> = upper().map(|(i, j)| format!("est.P{}{}", i + 1, j + 1)).collect();
        let mut est_p = [0u32; 21];
        for (r, n) in est_p.iter_mut().zip(&est_names) {
            *r = find(n)?;
        }
        let refs = Refs {
            law: find("law")?,
            dg_q: find("dg_q")?,
            fix_valid: find("fix.valid")?,
            fix: many(&FIX, &find)?,
            meas_valid: find("meas.valid")?,
            meas_type: find("meas.type")?,
            meas: many(&MEAS, &find)?,
            cmd_valid: find("cmd.valid")?,
            cmd_tcm: find("cmd.tcm")?,
            cmd: many(&CMD, &find)?,
            status: find("status")?,
            refused: find("count.refused_inputs")?,
            time: find("time")?,
            uplink: find("uplink")?,
            plan_file: find("plan_file")?,
            plan: find("plan").ok(),
            est: many(&EST, &find)?,
            est_p,
        };
        // The resource that carries this campaign's plan (its law is set per link).
        let mut found = None;
        for file in PLAN_FILES {
            let path = import.resource_path().join(file);
            let Ok(bytes) = std::fs::read(&path) else { continue };
            let mut carried = Plan::decode(&bytes).map_err(|source| ImportError::PlanResource { path: path.clone(), source })?;
            carried.law = plan.law;
            if carried == *plan {
                found = Some(file);
                break;
            }
        }
        let frame = match (found, refs.plan) {
            (Some(_), _) => None,
            (None, Some(_)) => {
                let mut buf = vec![0u8; 1 << 17];
                Some(plan.encode(&mut buf).map_err(|_| ImportError::Instance("the plan's frame exceeds 128 KiB".into()))?.to_vec())
            }
            (None, None) => return Err(ImportError::OtherPlan { path: path.to_path_buf() }),
        };
        // The resource names are constants without a NUL.
        let plan_file = std::ffi::CString::new(found.unwrap_or(PLAN_FILES[0])).map_err(|e| ImportError::Instance(e.to_string()))?;
        Ok(FmuImport { import: Arc::new(import), refs, plan: plan.clone(), plan_file, frame })
    }

    /// A new instance flying `law`, initialised at the plan's start.
    pub fn link(&self, law: Law, plan: &Plan) -> Result<FmuLink, ImportError> {
        if plan.tcms != self.plan.tcms || plan.rows != self.plan.rows {
            return Err(ImportError::PlanAsked);
        }
        let inst = Instance::new(&self.import, "guidance_executive").map_err(ImportError::Instance)?;
        let q = match plan.law {
            GuidanceLaw::Differential { q_s2 } => q_s2,
            GuidanceLaw::Target(_) => -1.0,
        };
        let mut link = FmuLink {
            inst,
            refs: self.refs,
            law,
            q,
            plan_file: self.plan_file.clone(),
            frame: self.frame.clone(),
            start: plan.start.0,
            time: plan.start.0,
            refused: 0,
            commanded: None,
            pending: Vec::new(),
            _import: self.import.clone(),
        };
        link.initialise().map_err(ImportError::Initialise)?;
        Ok(link)
    }
}

/// One FMU instance as a [`FlightLink`].
pub struct FmuLink {
    inst: Instance,
    refs: Refs,
    law: Law,
    q: f64,
    plan_file: std::ffi::CString,
    frame: Option<Vec<u8>>,
    start: f64,
    time: f64,
    refused: i32,
    /// The TCM last reported as commanded since the reset.
    commanded: Option<i32>,
    /// Update frames for the next step's `uplink`.
    pending: Vec<u8>,
    _import: Arc<Fmi3Import>,
}

impl FmuLink {
    fn initialise(&mut self) -> Result<(), LinkError> {
        let law = match self.law {
            Law::Tg => 1,
            Law::Dg => 2,
        };
        let r = self.refs;
        self.inst.set_i32(&[r.law], &[law]).map_err(link_err("set law"))?;
        self.inst.set_f64(&[r.dg_q], &[self.q]).map_err(link_err("set dg_q"))?;
        self.inst.set_string(r.plan_file, &self.plan_file).map_err(link_err("set plan_file"))?;
        if let (Some(frame), Some(vr)) = (&self.frame, r.plan) {
            self.inst.set_binary(vr, frame).map_err(link_err("set plan"))?;
        }
        self.inst.initialise(self.start).map_err(link_err("initialisation"))?;
        self.time = self.start;
        self.refused = 0;
        self.commanded = None;
        self.pending.clear();
        Ok(())
    }

    /// The estimate and its covariance, from the `est.*` outputs.
    fn estimate(&mut self) -> Result<NavState, LinkError> {
        let r = self.refs;
        let (mut est, mut est_p) = ([0.0; 7], [0.0; 21]);
        self.inst.get_f64(&r.est, &mut est).map_err(link_err("get est"))?;
        self.inst.get_f64(&r.est_p, &mut est_p).map_err(link_err("get est.P"))?;
        let mut p = [[0.0; 6]; 6];
        for ((i, j), v) in upper().zip(est_p) {
            p[i][j] = v;
            p[j][i] = v;
        }
        Ok(NavState { epoch: Epoch(est[0]), dx: [est[1], est[2], est[3], est[4], est[5], est[6]], p })
    }
}

impl Uplink for FmuLink {
    /// Queue the frame for the next step's uplink.
    fn frame(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        self.pending.extend_from_slice(bytes);
        Ok(())
    }
}

impl FlightLink for FmuLink {
    fn step(&mut self, epoch: Epoch, input: &Input) -> Result<Reply, LinkError> {
        let r = self.refs;
        match input {
            Input::Tick => {}
            Input::Fix(f) => {
                let mut v = [0.0; 13];
                v[0] = f.epoch.0;
                v[1..7].copy_from_slice(&f.dx);
                v[7..].copy_from_slice(&f.var);
                self.inst.set_f64(&r.fix, &v).map_err(link_err("set fix"))?;
                self.inst.set_bool(&[r.fix_valid], &[true]).map_err(link_err("set fix.valid"))?;
            }
            Input::Measurement(m) => {
                let kind = match m.kind {
                    Observable::Range => 1,
                    Observable::RangeRate => 2,
                    Observable::RightAscension => 3,
                    Observable::Declination => 4,
                };
                let (o, w) = (m.observer.r, m.observer.v);
                let v = [m.epoch.0, m.value, m.sigma, o[0], o[1], o[2], w[0], w[1], w[2]];
                self.inst.set_f64(&r.meas, &v).map_err(link_err("set meas"))?;
                self.inst.set_i32(&[r.meas_type], &[kind]).map_err(link_err("set meas.type"))?;
                self.inst.set_bool(&[r.meas_valid], &[true]).map_err(link_err("set meas.valid"))?;
            }
        }
        let frames = !self.pending.is_empty();
        if frames {
            self.inst.set_binary(r.uplink, &self.pending).map_err(link_err("set uplink"))?;
        }
        self.inst.do_step(self.time, epoch.0 - self.time).map_err(link_err("doStep"))?;
        self.time = epoch.0;
        self.pending.clear();
        let mut refused = [0];
        self.inst.get_i32(&[r.refused], &mut refused).map_err(link_err("get count.refused_inputs"))?;
        let said = self.inst.take_messages();
        if refused[0] != self.refused {
            self.refused = refused[0];
            let what = if frames { "an uplinked update or " } else { "" };
            return Err(LinkError::Refused(format!("the FMU refused {what}{input:?} at {} s: {}", epoch.0, said.join("; "))));
        }
        let (mut valid, mut tcm, mut status, mut cmd) = ([false], [0], [0], [0.0; 4]);
        self.inst.get_bool(&[r.cmd_valid], &mut valid).map_err(link_err("get cmd.valid"))?;
        self.inst.get_i32(&[r.cmd_tcm], &mut tcm).map_err(link_err("get cmd.tcm"))?;
        self.inst.get_i32(&[r.status], &mut status).map_err(link_err("get status"))?;
        self.inst.get_f64(&r.cmd, &mut cmd).map_err(link_err("get cmd"))?;
        let new = valid[0] && self.commanded != Some(tcm[0]);
        if new {
            self.commanded = Some(tcm[0]);
        }
        let command = new.then(|| ManeuverCommand {
            tcm: u8::try_from(tcm[0]).unwrap_or(u8::MAX),
            epoch: Epoch(cmd[0]),
            dv: DeltaV([cmd[1], cmd[2], cmd[3]]),
        });
        Ok(Reply { command, status: status[0] as u32, estimate: Some(self.estimate()?) })
    }

    fn reset(&mut self) -> Result<(), LinkError> {
        self.inst.reset().map_err(link_err("reset"))?;
        self.initialise()
    }

    fn save(&mut self) -> Result<Snapshot, LinkError> {
        let bytes = self.inst.save().map_err(link_err("save the FMU state"))?;
        Ok(Snapshot { nav: self.estimate()?, mark: Mark::State { bytes, queued: self.pending.clone() } })
    }

    /// The FMU state back; the link's own count of refusals and of the
    /// last command reported are the FMU's outputs then.
    fn load(&mut self, state: &Snapshot) -> Result<(), LinkError> {
        let Mark::State { bytes, queued } = &state.mark else { return Err(LinkError::Link("a saved state of another link".into())) };
        self.inst.load(bytes).map_err(link_err("restore the FMU state"))?;
        let r = self.refs;
        let (mut time, mut counts) = ([0.0], [0, 0]);
        self.inst.get_f64(&[r.time], &mut time).map_err(link_err("get time"))?;
        self.inst.get_i32(&[r.refused, r.cmd_tcm], &mut counts).map_err(link_err("get count.refused_inputs"))?;
        self.time = time[0];
        self.refused = counts[0];
        self.commanded = (counts[1] >= 0).then_some(counts[1]);
        self.pending.clone_from(queued);
        Ok(())
    }

    fn update_reference(&mut self, update: &Update) -> Result<(), LinkError> {
        send_update(self, |buf| update.encode(buf).ok().map(<[u8]>::len))
    }

    fn update_guidance(&mut self, update: &GuidanceFrame) -> Result<(), LinkError> {
        send_update(self, |buf| update.encode(buf).ok().map(<[u8]>::len))
    }
}
