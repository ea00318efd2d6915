//! The optimiser driver: a maintained NLopt algorithm (COBYLA or SLSQP,
//! from the pure-Rust ports `cobyla` and `slsqp`) minimising an objective
//! over the box `[0, 1]ⁿ` under one inequality constraint `c(u) ≥ 0`,
//! with every evaluation written to a log on disk as it is made.
//!
//! - **COBYLA** (Powell 1994) builds linear models of the objective and
//!   the constraint from `n + 1` points and needs no derivative.
//! - **SLSQP** (Kraft 1988) is given forward differences of step
//!   `fd_step` (backward at an upper bound), `n` more evaluations per
//!   gradient.
//!
//! The log (JSON lines: a header naming the run, then one
//! [`Entry`] per evaluation, each flushed and synced) makes a run
//! resumable: a run started on an existing log of the same run replays its
//! entries (an optimiser is deterministic given the values it sees, so it
//! asks for the same points again) and evaluates only past its end. A
//! point that differs from the log's is refused (the log is of another
//! run); a last line cut by a kill is dropped. The optimisers cannot be
//! stopped from inside: after a stop (an error, the evaluation budget) the
//! objective answers every further call with the last value at once.

use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::{HashMap, VecDeque};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// COBYLA: linear models of objective and constraint, no derivatives.
    Cobyla,
    /// SLSQP on forward-difference gradients.
    Slsqp,
}

impl core::fmt::Display for Method {
    /// Its name in the literature: "COBYLA", "SLSQP".
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Method::Cobyla => "COBYLA",
            Method::Slsqp => "SLSQP",
        })
    }
}

/// One evaluation's values: the objective, the constraint (feasible at
/// `≥ 0`) and what the problem tells of the point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The objective.
    pub objective: f64,
    /// The constraint, feasible at ≥ 0.
    pub constraint: f64,
    /// The problem's account of the point.
    pub detail: serde_json::Value,
}

/// A logged evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// 1-based, in order of evaluation.
    pub index: usize,
    /// The point.
    pub u: Vec<f64>,
    /// Its values.
    #[serde(flatten)]
    pub value: Evaluation,
}

impl Entry {
    /// Feasible: the constraint met.
    pub fn feasible(&self) -> bool {
        self.value.constraint >= 0.0
    }
}

/// A problem the driver minimises.
pub trait Problem {
    /// The values at `u ∈ [0, 1]ⁿ`; an error stops the run (an interrupt,
    /// a lost flight link). A point the problem cannot realise (no design)
    /// is an infeasible evaluation, not an error.
    fn evaluate(&self, u: &[f64]) -> Result<Evaluation, String>;
}

/// How the driver runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// The algorithm.
    pub method: Method,
    /// Evaluations at most (finite-difference ones included).
    pub max_evaluations: usize,
    /// COBYLA's initial trust radius, in the box's units.
    pub rho_begin: f64,
    /// Stop when a step changes every component by less than this.
    pub x_tol: f64,
    /// SLSQP's finite-difference step, in the box's units.
    pub fd_step: f64,
}

/// Why a run ended without an answer.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The log file.
    #[error("{path}: {why}")]
    Log {
        /// The log.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The problem stopped the run.
    #[error("evaluation {index}: {why}")]
    Stopped {
        /// The evaluation that stopped it.
        index: usize,
        /// The problem's reason.
        why: String,
    },
    /// No evaluation was made.
    #[error("the optimiser made no evaluation")]
    Empty,
}

/// A run's result.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The best evaluation: the feasible one of least objective, or the
    /// least infeasible if none is feasible.
    pub best: Entry,
    /// Every evaluation, in order.
    pub entries: Vec<Entry>,
    /// How many came from the log.
    pub replayed: usize,
    /// Why the optimiser stopped.
    pub status: String,
}

/// A finished run as its report shows it: the driver's settings, the
/// outcome, the wall time and the threads.
#[derive(Debug, Clone, Copy)]
pub struct Finished<'a> {
    /// The driver's settings.
    pub settings: &'a Settings,
    /// Every evaluation, the best, why the optimiser stopped.
    pub outcome: &'a Outcome,
    /// Wall time, s.
    pub wall_s: f64,
    /// Threads.
    pub threads: usize,
}

/// The evaluation log of a run.
pub struct Log {
    path: PathBuf,
    file: std::fs::File,
    replay: VecDeque<Entry>,
}

/// The header line's tag.
const LOG_TAG: &str = "sim-host optimise evaluations";

impl Log {
    /// Open the log at `path` for the run `identity`: a new log, or the
    /// entries of an existing one to replay. A log of another run is
    /// refused; a cut last line is dropped from the file.
    pub fn open(path: &Path, identity: &serde_json::Value) -> Result<Log, DriverError> {
        let bad = |why: String| DriverError::Log { path: path.to_path_buf(), why };
        let header = serde_json::json!({ "log": LOG_TAG, "identity": identity });
        let mut replay = VecDeque::new();
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(bad(e.to_string())),
        };
        let mut kept = 0;
        if !text.is_empty() {
            let mut lines = text.split_inclusive('\n');
            let first = lines.next().unwrap_or("");
            let found: serde_json::Value = serde_json::from_str(first).map_err(|e| bad(format!("not an evaluation log: {e}")))?;
            if found != header {
                let mut differs = Vec::new();
                crate::campaign::differences(&found, &header, "", &mut differs);
                return Err(bad(format!("the log of another run ({}): choose another --out", differs.join(", "))));
            }
            kept = first.len();
            for line in lines {
                // A line without its newline was cut by a kill.
                if !line.ends_with('\n') {
                    break;
                }
                let e: Entry = serde_json::from_str(line).map_err(|e| bad(format!("entry {}: {e}", replay.len() + 1)))?;
                replay.push_back(e);
                kept += line.len();
            }
        }
        let mut file =
            std::fs::OpenOptions::new().create(true).read(true).write(true).truncate(false).open(path).map_err(|e| bad(e.to_string()))?;
        file.set_len(kept as u64).map_err(|e| bad(e.to_string()))?;
        use std::io::Seek;
        file.seek(std::io::SeekFrom::End(0)).map_err(|e| bad(e.to_string()))?;
        let mut log = Log { path: path.to_path_buf(), file, replay };
        if kept == 0 {
            log.append(&header)?;
        }
        Ok(log)
    }

    /// Where the log is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Entries still to replay.
    pub fn to_replay(&self) -> usize {
        self.replay.len()
    }

    fn append(&mut self, v: &impl Serialize) -> Result<(), DriverError> {
        let bad = |e: std::io::Error| DriverError::Log { path: self.path.clone(), why: e.to_string() };
        let mut line = serde_json::to_string(v).map_err(|e| DriverError::Log { path: self.path.clone(), why: e.to_string() })?;
        line.push('\n');
        self.file.write_all(line.as_bytes()).map_err(bad)?;
        self.file.flush().map_err(bad)?;
        self.file.sync_data().map_err(bad)
    }
}

/// The driver's state across the optimiser's calls.
struct State<'a> {
    problem: &'a dyn Problem,
    log: &'a mut Log,
    max_evaluations: usize,
    memo: HashMap<Vec<u64>, Evaluation>,
    entries: Vec<Entry>,
    replayed: usize,
    stop: Option<Result<String, DriverError>>,
    on_entry: &'a mut dyn FnMut(&Entry, &Entry),
}

fn key(u: &[f64]) -> Vec<u64> {
    u.iter().map(|x| x.to_bits()).collect()
}

impl State<'_> {
    /// The values at `u` (clamped to the box): remembered, replayed from
    /// the log, or evaluated and logged.
    fn value(&mut self, u: &[f64]) -> Evaluation {
        let u: Vec<f64> = u.iter().map(|x| x.clamp(0.0, 1.0)).collect();
        if let Some(v) = self.memo.get(&key(&u)) {
            return v.clone();
        }
        let last = || {
            self.entries
                .last()
                .map_or(Evaluation { objective: 0.0, constraint: -1.0, detail: serde_json::Value::Null }, |e| e.value.clone())
        };
        if self.stop.is_some() {
            return last();
        }
        let index = self.entries.len() + 1;
        if index > self.max_evaluations {
            self.stop = Some(Ok(format!("the budget of {} evaluations is spent", self.max_evaluations)));
            return last();
        }
        let value = if let Some(e) = self.log.replay.pop_front() {
            if key(&e.u) != key(&u) || e.index != index {
                self.stop = Some(Err(DriverError::Log {
                    path: self.log.path.clone(),
                    why: format!("entry {} is at {:?}, the optimiser asks for {:?}: the log is of another run", e.index, e.u, u),
                }));
                return last();
            }
            self.replayed += 1;
            e.value
        } else {
            match self.problem.evaluate(&u) {
                Ok(v) => v,
                Err(why) => {
                    self.stop = Some(Err(DriverError::Stopped { index, why }));
                    return last();
                }
            }
        };
        let entry = Entry { index, u: u.clone(), value: value.clone() };
        if index > self.replayed {
            if let Err(e) = self.log.append(&entry) {
                self.stop = Some(Err(e));
                return last();
            }
        }
        self.entries.push(entry);
        if let (Some(e), Some(b)) = (self.entries.last(), best(&self.entries)) {
            (self.on_entry)(e, b);
        }
        self.memo.insert(key(&u), value.clone());
        value
    }

    /// Forward differences of `f` at `u` (backward where `u + h` leaves
    /// the box) into `g`.
    fn gradient(&mut self, u: &[f64], h: f64, f: fn(&Evaluation) -> f64, g: &mut [f64]) {
        let f0 = f(&self.value(u));
        for (i, gi) in g.iter_mut().enumerate() {
            let mut x = u.to_vec();
            let step = if x[i] + h <= 1.0 { h } else { -h };
            x[i] += step;
            *gi = (f(&self.value(&x)) - f0) / step;
        }
    }
}

/// The best of `entries`: the feasible of least objective, else the least
/// infeasible.
pub fn best(entries: &[Entry]) -> Option<&Entry> {
    let feasible = entries.iter().filter(|e| e.feasible()).min_by(|a, b| a.value.objective.total_cmp(&b.value.objective));
    feasible.or_else(|| entries.iter().max_by(|a, b| a.value.constraint.total_cmp(&b.value.constraint)))
}

/// The reports' convergence section (Markdown): each evaluation's J,
/// constraint and feasibility, and the best feasible J so far, J in
/// `unit`.
pub fn convergence(entries: &[Entry], unit: &str) -> String {
    let mut t =
        format!("\n## Convergence\n\n| evaluation | J, {unit} | constraint | feasible | best J so far |\n|---:|---:|---:|---|---:|\n");
    let mut best_j = f64::INFINITY;
    for e in entries {
        if e.feasible() {
            best_j = best_j.min(e.value.objective);
        }
        let feasible = if e.feasible() { "yes" } else { "no" };
        t.push_str(&format!("| {} | {:.4} | {:+.3} | {feasible} | {best_j:.4} |\n", e.index, e.value.objective, e.value.constraint));
    }
    t
}

/// Minimise `problem` from `start` with `settings`, logging to `log`;
/// `on_entry` hears each evaluation and the best so far.
pub fn minimise(
    problem: &dyn Problem,
    start: &[f64],
    settings: &Settings,
    log: &mut Log,
    on_entry: &mut dyn FnMut(&Entry, &Entry),
) -> Result<Outcome, DriverError> {
    let bounds = vec![(0.0, 1.0); start.len()];
    let state = RefCell::new(State {
        problem,
        log,
        max_evaluations: settings.max_evaluations,
        memo: HashMap::new(),
        entries: Vec::new(),
        replayed: 0,
        stop: None,
        on_entry,
    });
    let tols = |n: usize| Some(cobyla::StopTols { xtol_abs: vec![settings.x_tol; n], ..Default::default() });
    // The optimisers' own count is of their calls; the driver's budget
    // (finite differences included) stops them first.
    let calls = 100 * settings.max_evaluations.max(1);
    let status = match settings.method {
        Method::Cobyla => {
            let f = |u: &[f64], _: &mut ()| state.borrow_mut().value(u).objective;
            let c = |u: &[f64], _: &mut ()| state.borrow_mut().value(u).constraint;
            let cons: Vec<&dyn cobyla::Func<()>> = vec![&c];
            let r = cobyla::minimize(f, start, &bounds, &cons, (), calls, cobyla::RhoBeg::All(settings.rho_begin), tols(start.len()));
            match r {
                Ok((s, _, _)) => format!("COBYLA: {s:?}"),
                Err((s, _, _)) => format!("COBYLA failed: {s:?}"),
            }
        }
        Method::Slsqp => {
            let h = settings.fd_step;
            // slsqp's constraints are met at ≤ 0.
            let f = |u: &[f64], g: Option<&mut [f64]>, _: &mut ()| {
                let mut s = state.borrow_mut();
                if let Some(g) = g {
                    s.gradient(u, h, |e| e.objective, g);
                }
                s.value(u).objective
            };
            let c = |u: &[f64], g: Option<&mut [f64]>, _: &mut ()| {
                let mut s = state.borrow_mut();
                if let Some(g) = g {
                    s.gradient(u, h, |e| -e.constraint, g);
                }
                -s.value(u).constraint
            };
            let cons: Vec<&dyn slsqp::Func<()>> = vec![&c];
            let tol = slsqp::StopTols { xtol_abs: vec![settings.x_tol; start.len()], ..Default::default() };
            match slsqp::minimize(f, start, &bounds, &cons, (), calls, Some(tol)) {
                Ok((s, _, _)) => format!("SLSQP: {s:?}"),
                Err((s, _, _)) => format!("SLSQP failed: {s:?}"),
            }
        }
    };
    let State { entries, replayed, stop, .. } = state.into_inner();
    let status = match stop {
        Some(Err(e)) => return Err(e),
        Some(Ok(why)) => why,
        None => status,
    };
    let best = best(&entries).cloned().ok_or(DriverError::Empty)?;
    Ok(Outcome { best, entries, replayed, status })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// `(u₀ − 0.3)² + (u₁ − 0.7)²` under `u₀ + u₁ ≥ 1.2`: the optimum is
    /// the projection of (0.3, 0.7) on the line, (0.4, 0.8), J = 0.02.
    /// After `fail_after` evaluations it stops the run, as a kill would.
    struct Toy {
        calls: Cell<usize>,
        fail_after: usize,
    }

    impl Problem for Toy {
        fn evaluate(&self, u: &[f64]) -> Result<Evaluation, String> {
            self.calls.set(self.calls.get() + 1);
            if self.calls.get() > self.fail_after {
                return Err("killed".into());
            }
            let objective = (u[0] - 0.3).powi(2) + (u[1] - 0.7).powi(2);
            Ok(Evaluation { objective, constraint: u[0] + u[1] - 1.2, detail: serde_json::json!({ "calls": self.calls.get() }) })
        }
    }

    fn settings(method: Method) -> Settings {
        Settings { method, max_evaluations: 200, rho_begin: 0.25, x_tol: 1e-6, fd_step: 1e-7 }
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sim-host-driver-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn run(method: Method, path: &Path, fail_after: usize) -> Result<Outcome, DriverError> {
        let toy = Toy { calls: Cell::new(0), fail_after };
        let mut log = Log::open(path, &serde_json::json!({ "toy": method })).unwrap();
        minimise(&toy, &[0.9, 0.9], &settings(method), &mut log, &mut |_, _| {})
    }

    #[test]
    fn both_methods_find_the_known_optimum_and_every_point_is_in_the_box() {
        let d = dir("optimum");
        for m in [Method::Cobyla, Method::Slsqp] {
            let out = run(m, &d.join(format!("{m:?}.jsonl")), usize::MAX).unwrap();
            let b = &out.best;
            assert!((b.u[0] - 0.4).abs() < 1e-3 && (b.u[1] - 0.8).abs() < 1e-3, "{m:?}: {:?} after {}", b.u, out.entries.len());
            assert!((b.value.objective - 0.02).abs() < 1e-4 && b.feasible(), "{m:?}: {b:?}");
            assert!(out.entries.iter().all(|e| e.u.iter().all(|x| (0.0..=1.0).contains(x))));
            assert_eq!(out.replayed, 0);
        }
    }

    /// A run killed after 7 evaluations resumes from its log (with a cut
    /// last line) and ends at the same answer, bit for bit, as a run never
    /// killed; only the evaluations past the log are made again.
    #[test]
    fn a_killed_run_resumes_from_its_log_to_the_same_answer() {
        let d = dir("resume");
        let whole = run(Method::Cobyla, &d.join("whole.jsonl"), usize::MAX).unwrap();
        let path = d.join("killed.jsonl");
        let e = run(Method::Cobyla, &path, 7).unwrap_err();
        assert!(matches!(e, DriverError::Stopped { index: 8, .. }), "{e}");
        let mut text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 1 + 7);
        text.push_str("{\"index\":8,\"u\":[0.");
        std::fs::write(&path, text).unwrap();
        let toy = Toy { calls: Cell::new(0), fail_after: usize::MAX };
        let mut log = Log::open(&path, &serde_json::json!({ "toy": Method::Cobyla })).unwrap();
        assert_eq!(log.to_replay(), 7);
        let resumed = minimise(&toy, &[0.9, 0.9], &settings(Method::Cobyla), &mut log, &mut |_, _| {}).unwrap();
        assert_eq!(resumed.replayed, 7);
        assert_eq!(toy.calls.get(), whole.entries.len() - 7);
        assert_eq!(key(&resumed.best.u), key(&whole.best.u));
        assert_eq!(resumed.best.value.objective.to_bits(), whole.best.value.objective.to_bits());
        assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 1 + whole.entries.len());
    }

    /// A log of another run is refused, and one whose points differ from
    /// what the optimiser asks is stopped at the first that differs.
    #[test]
    fn a_log_of_another_run_is_refused() {
        let d = dir("other");
        let path = d.join("log.jsonl");
        run(Method::Cobyla, &path, 5).unwrap_err();
        let e = Log::open(&path, &serde_json::json!({ "toy": Method::Slsqp })).err().unwrap();
        assert!(e.to_string().contains("the log of another run (identity.toy: \"cobyla\" → \"slsqp\")"), "{e}");
        let e = run_from(&path, &[0.5, 0.5]).unwrap_err();
        assert!(e.to_string().contains("entry 1 is at [0.9, 0.9], the optimiser asks for [0.5, 0.5]"), "{e}");
    }

    fn run_from(path: &Path, start: &[f64]) -> Result<Outcome, DriverError> {
        let toy = Toy { calls: Cell::new(0), fail_after: usize::MAX };
        let mut log = Log::open(path, &serde_json::json!({ "toy": Method::Cobyla })).unwrap();
        minimise(&toy, start, &settings(Method::Cobyla), &mut log, &mut |_, _| {})
    }

    /// The budget ends a run with its best so far.
    #[test]
    fn the_budget_ends_the_run() {
        let d = dir("budget");
        let toy = Toy { calls: Cell::new(0), fail_after: usize::MAX };
        let mut log = Log::open(&d.join("log.jsonl"), &serde_json::json!(1)).unwrap();
        let s = Settings { max_evaluations: 6, ..settings(Method::Cobyla) };
        let out = minimise(&toy, &[0.9, 0.9], &s, &mut log, &mut |_, _| {}).unwrap();
        assert_eq!((out.entries.len(), toy.calls.get()), (6, 6));
        assert_eq!(out.status, "the budget of 6 evaluations is spent");
    }
}
