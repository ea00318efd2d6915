//! Which flight software flies a campaign, and how each link is made:
//! the `--link` of the command line parsed into a [`LinkSpec`], and the
//! [`LinkFactory`] the campaign calls once per worker thread and part.

use crate::links::{FlightLink, InProcess};
use crate::tour::uplink::Law;
use guidance_core::exec::Executive;
use guidance_core::plan::{Plan, PlanError};
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

/// Makes the flight software for a law's plan, once per worker thread and
/// part (the link never moves between threads).
pub type LinkFactory<'a> = dyn Fn(Law, &Plan) -> Result<Box<dyn FlightLink>, OpenError> + Sync + 'a;

/// The in-process executive.
pub fn in_process(_law: Law, plan: &Plan) -> Result<Box<dyn FlightLink>, OpenError> {
    Ok(Box::new(InProcess(Executive::new(plan.clone())?)))
}

/// The flight software a campaign flies: `inprocess`, `fmu=PATH` or `ipc`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSpec {
    /// The executive linked into the simulator.
    InProcess,
    /// An FMI 3.0 co-simulation FMU (feature `fmu-link`).
    Fmu(PathBuf),
    /// `hil-sim` flight processes over iceoryx2 (feature `ipc-link`).
    Ipc,
}

/// What the flight processes of [`LinkSpec::Ipc`] are allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkOptions {
    /// Restart a dead or hung flight process and fly its sample again.
    pub restart: bool,
    /// Longest wait for a reply.
    pub timeout: Duration,
}

impl Default for LinkOptions {
    fn default() -> Self {
        LinkOptions { restart: false, timeout: Duration::from_millis(5000) }
    }
}

/// A `--link` that names no link.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?}: expected \"inprocess\", \"fmu=PATH\" or \"ipc\"")]
pub struct UnknownLink(pub String);

impl FromStr for LinkSpec {
    type Err = UnknownLink;
    fn from_str(s: &str) -> Result<Self, UnknownLink> {
        match s {
            "inprocess" => Ok(LinkSpec::InProcess),
            "ipc" => Ok(LinkSpec::Ipc),
            _ => match s.strip_prefix("fmu=") {
                Some(path) if !path.is_empty() => Ok(LinkSpec::Fmu(PathBuf::from(path))),
                _ => Err(UnknownLink(s.to_string())),
            },
        }
    }
}

impl fmt::Display for LinkSpec {
    /// As it is written on the command line (a batch script repeats it).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkSpec::InProcess => f.write_str("inprocess"),
            LinkSpec::Fmu(p) => write!(f, "fmu={}", p.display()),
            LinkSpec::Ipc => f.write_str("ipc"),
        }
    }
}

/// Why a link could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The executive refused the plan.
    #[error("the executive refused the plan: {0}")]
    Plan(#[from] PlanError),
    /// The link is not built into this sim-host.
    #[error("--link {link}: this sim-host is built without the {feature} feature (cargo build --features {feature})")]
    NotBuilt {
        /// The link asked for.
        link: LinkSpec,
        /// The cargo feature that brings it.
        feature: &'static str,
    },
    /// The FMU could not be imported or instantiated.
    #[cfg(feature = "fmu-link")]
    #[error(transparent)]
    Fmu(#[from] crate::links::fmu::ImportError),
    /// A flight process could not be started.
    #[cfg(feature = "ipc-link")]
    #[error(transparent)]
    Ipc(#[from] crate::links::ipc::SpawnError),
    /// A worker panicked while it held the FMU imports.
    #[cfg(feature = "fmu-link")]
    #[error("the FMU imports were left inconsistent by a worker that panicked")]
    Poisoned,
}

impl LinkSpec {
    /// The factory of this link for a campaign whose plans are `plan`'s
    /// (an FMU is checked once, here, to carry it).
    pub fn factory(&self, plan: &Plan, options: LinkOptions) -> Result<Box<LinkFactory<'static>>, OpenError> {
        match self {
            LinkSpec::InProcess => Ok(Box::new(in_process)),
            LinkSpec::Fmu(path) => fmu_factory(self, path, plan),
            LinkSpec::Ipc => ipc_factory(self, options),
        }
    }
}

#[cfg(feature = "ipc-link")]
fn ipc_factory(_spec: &LinkSpec, options: LinkOptions) -> Result<Box<LinkFactory<'static>>, OpenError> {
    use crate::links::ipc::{IpcLink, IpcSettings};
    let settings = IpcSettings::beside_current_exe(options.timeout, options.restart);
    Ok(Box::new(move |_law, plan: &Plan| {
        let spawn = || IpcLink::spawn(&settings, plan);
        // With --restart a flight process lost at start-up is started again.
        let link = match spawn() {
            Err(e) if settings.restart => {
                eprintln!("{e}; starting it again");
                spawn()
            }
            other => other,
        };
        Ok(Box::new(link?) as Box<dyn FlightLink>)
    }))
}

#[cfg(not(feature = "ipc-link"))]
fn ipc_factory(spec: &LinkSpec, _options: LinkOptions) -> Result<Box<LinkFactory<'static>>, OpenError> {
    Err(OpenError::NotBuilt { link: spec.clone(), feature: "ipc-link" })
}

/// The FMU imported once per plan (a low-thrust campaign flies one plan
/// per TCM), `plan`'s at once so that an FMU that cannot fly it is refused
/// before any sample; the others on first use, shared by every worker.
#[cfg(feature = "fmu-link")]
fn fmu_factory(_spec: &LinkSpec, path: &std::path::Path, plan: &Plan) -> Result<Box<LinkFactory<'static>>, OpenError> {
    use crate::links::fmu::FmuImport;
    use std::sync::{Arc, Mutex};
    let path = path.to_path_buf();
    let imports = Mutex::new(vec![(plan.id(), Arc::new(FmuImport::load(&path, plan)?))]);
    Ok(Box::new(move |law, plan: &Plan| {
        let id = plan.id();
        // Held while a plan's import loads, so that each loads once.
        let mut cache = imports.lock().map_err(|_| OpenError::Poisoned)?;
        let fmu = match cache.iter().find(|(k, _)| *k == id) {
            Some((_, fmu)) => fmu.clone(),
            None => {
                let fmu = Arc::new(FmuImport::load(&path, plan)?);
                cache.push((id, fmu.clone()));
                fmu
            }
        };
        drop(cache);
        Ok(Box::new(fmu.link(law, plan)?) as Box<dyn FlightLink>)
    }))
}

#[cfg(not(feature = "fmu-link"))]
fn fmu_factory(spec: &LinkSpec, _path: &std::path::Path, _plan: &Plan) -> Result<Box<LinkFactory<'static>>, OpenError> {
    Err(OpenError::NotBuilt { link: spec.clone(), feature: "fmu-link" })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_link_spec_reads_back_as_written() {
        for text in ["inprocess", "ipc", "fmu=target/fmu/guidance_executive.fmu"] {
            let spec: LinkSpec = text.parse().unwrap();
            assert_eq!(spec.to_string(), text);
        }
        assert_eq!("fmu=a.fmu".parse::<LinkSpec>().unwrap(), LinkSpec::Fmu(PathBuf::from("a.fmu")));
    }

    #[test]
    fn a_link_spec_that_names_no_link_is_refused_by_name() {
        for text in ["", "in-process", "fmu=", "fmu", "IPC", "ipc "] {
            let err = text.parse::<LinkSpec>().unwrap_err();
            assert_eq!(err, UnknownLink(text.to_string()));
            assert!(err.to_string().contains("expected \"inprocess\", \"fmu=PATH\" or \"ipc\""));
        }
    }
}
