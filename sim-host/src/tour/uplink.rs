//! The uplink builder: the navigation timeline from the scenario's rules,
//! and the [`guidance_core::plan::Plan`] the executive flies, computed
//! along the nominal (docs/scenarios/juice-europa.md, "Navigation timeline
//! rules"; docs/METHODS.md §1–§3).
//!
//! Timeline, for every interval between consecutive events (the phase
//! start, the flybys, the end): the last TCM at `C/A − tcm_before_ca`
//! (or, with [`BeforeCa::OdEnd`], the last cut-off there and its TCM
//! `cutoff` later), then every `cycle` earlier while their OD arc still
//! fits after `previous C/A + od_after_ca`; with `early_tcm`, also a TCM
//! as soon as the first arc after a flyby (`min_arc` long) and its
//! cut-off allow, when it keeps `min_arc + cutoff` from the next. Each arc
//! runs from its start (or the previous TCM) to its cut-off
//! `TCM − cutoff`.
//!
//! The nominal is the shooting's, leg by leg: each leg starts from its
//! periapsis (the first from the start state), and [`NominalFlow::flow`]
//! restarts at each periapsis it crosses, composing the STMs, so that the
//! chaotic amplification of the flybys never acts on a whole-phase
//! propagation.

use crate::physics::dynamics::Dynamics;
use crate::physics::ephemeris::{Ephemeris, DAY_S};
use crate::physics::propagate::{Maneuver, PropagationError, Propagator};
use crate::tour::flyby_rows::{flyby_gradients, flyby_rates, row_times};
use crate::tour::nominal::Nominal;
use guidance_core::plan::{Event, EventKind, GuidanceLaw, NavSource, Node, Plan, PlanError, RowKind, TargetRowSpec, TcmSlot, PLAN_VERSION};
use guidance_core::tg::TgSettings;
use guidance_core::{Epoch, Stm};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What sits `tcm_before_ca_days` before a C/A: the paper's table puts
/// the last TCM there, its text the last OD session (cut-off).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeforeCa {
    /// The last TCM.
    #[default]
    Tcm,
    /// The last cut-off; its TCM follows `cutoff_days` later.
    OdEnd,
}

/// A guidance target: an event's C/A quantity driven to its nominal.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Target {
    /// Event label, e.g. `6E1`.
    pub event: String,
    /// The quantity.
    pub quantity: TargetQuantity,
}

pub use crate::tour::nominal::TargetQuantity;

impl core::str::FromStr for Target {
    type Err = String;
    /// `"<event>.altitude"` or `"<event>.latitude"`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (event, q) = s.rsplit_once('.').ok_or_else(|| format!("target {s:?}: expected <event>.altitude or <event>.latitude"))?;
        let quantity = match q {
            "altitude" => TargetQuantity::Altitude,
            "latitude" => TargetQuantity::Latitude,
            _ => return Err(format!("target {s:?}: unknown quantity {q:?} (altitude, latitude)")),
        };
        Ok(Target { event: event.to_string(), quantity })
    }
}

/// The tour's default targets, flyby by flyby (for the Europa phase the
/// paper's table 5: every altitude, and 6E1's latitude).
pub fn default_targets(n: &Nominal) -> Vec<Target> {
    n.spec.flybys.iter().flat_map(|f| f.targets.iter().map(|&quantity| Target { event: f.label.clone(), quantity })).collect()
}

/// The timeline rules (the paper's table 4) and the plan's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UplinkSettings {
    /// Last TCM (or cut-off, see `before_ca`) before a C/A, days before it.
    pub tcm_before_ca_days: f64,
    /// What `tcm_before_ca_days` places.
    #[serde(default)]
    pub before_ca: BeforeCa,
    /// Also a TCM as early as the first OD arc after a flyby allows.
    #[serde(default)]
    pub early_tcm: bool,
    /// Guidance targets (`None`: the paper's table 5).
    #[serde(default)]
    pub targets: Option<Vec<Target>>,
    /// TCM epochs given explicitly instead of by the rules; the rules'
    /// constraints still apply ([`check_timeline`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcm_epochs: Option<Vec<Epoch>>,
    /// First OD after a C/A, days after it.
    pub od_after_ca_days: f64,
    /// Cut-off: end of an OD arc to its TCM, days.
    pub cutoff_days: f64,
    /// Duty cycle between TCMs, days.
    pub cycle_days: f64,
    /// Shortest OD arc, days.
    pub min_arc_days: f64,
    /// Measurement cadence inside arcs (chain nodes), days.
    pub measurement_step_days: f64,
    /// Target the state at the end of the phase too.
    pub target_end_state: bool,
    /// TG's target horizon ([`Plan::horizon`]): the first this many events
    /// after each TCM; 0, every event ahead.
    #[serde(default)]
    pub tg_horizon: u8,
    /// Free target times ([`guidance_core::plan::Event::free_time_s`]): the
    /// half-width of each named flyby's C/A window, s; a flyby not named
    /// keeps its C/A at the nominal epoch.
    #[serde(default, skip_serializing_if = "FreeTimes::is_none")]
    pub free_time_s: FreeTimes,
    /// Row tolerances: trigger (km²/s), altitude (km), latitude (deg),
    /// end position (km), end velocity (km/s).
    pub tolerances: RowTolerances,
    /// DG velocity weight q, s².
    pub dg_q_s2: f64,
    /// Navigation source of the plan.
    pub nav: NavSource,
    /// Gate on the normalised innovation squared.
    pub gate_nis: f64,
    /// Filter prior variances at the start (km², km²/s²).
    pub prior_var: [f64; 6],
    /// Variances added at each OD arc's first measurement (km², km²/s²).
    #[serde(default)]
    pub arc_prior_var: [f64; 6],
    /// The epochs of the tracking schedule: with the on-board filter, the
    /// arcs' chain nodes (instead of the `measurement_step_days` grid).
    #[serde(skip)]
    pub measurement_epochs: Option<Vec<Epoch>>,
    /// White-acceleration process noise PSD, km²/s³.
    pub process_noise_psd: f64,
}

/// Free target times: the half-width of each flyby's C/A window about its
/// nominal epoch ([`guidance_core::plan::Event::free_time_s`]), in the
/// units of the settings that hold it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FreeTimes {
    /// The same window for every flyby.
    Every(f64),
    /// Per flyby label; a flyby not named keeps its C/A at the nominal
    /// epoch.
    PerFlyby(BTreeMap<String, f64>),
}

impl Default for FreeTimes {
    /// Every C/A at its nominal epoch.
    fn default() -> Self {
        FreeTimes::PerFlyby(BTreeMap::new())
    }
}

impl FreeTimes {
    /// Every C/A at its nominal epoch.
    pub fn is_none(&self) -> bool {
        *self == FreeTimes::default()
    }

    /// The window of flyby `label` (0: none).
    pub fn of(&self, label: &str) -> f64 {
        match self {
            FreeTimes::Every(w) => *w,
            FreeTimes::PerFlyby(m) => m.get(label).copied().unwrap_or(0.0),
        }
    }

    /// Every window times `factor` (minutes to seconds: 60).
    pub fn scaled(&self, factor: f64) -> FreeTimes {
        match self {
            FreeTimes::Every(w) => FreeTimes::Every(factor * w),
            FreeTimes::PerFlyby(m) => FreeTimes::PerFlyby(m.iter().map(|(l, w)| (l.clone(), factor * w)).collect()),
        }
    }
}

/// Tolerances of the target rows; each row's weight is 1/tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RowTolerances {
    /// Trigger `(r − r_b)·(v − v_b)`, km²/s (≈ 1 s of C/A timing at 4 km/s is 16).
    pub trigger_km2_s: f64,
    /// C/A altitude, km.
    pub altitude_km: f64,
    /// C/A latitude, degrees.
    pub latitude_deg: f64,
    /// End position, km.
    pub end_position_km: f64,
    /// End velocity, km/s.
    pub end_velocity_kms: f64,
}

impl Default for UplinkSettings {
    fn default() -> Self {
        UplinkSettings {
            tcm_before_ca_days: 3.0,
            before_ca: BeforeCa::Tcm,
            early_tcm: false,
            targets: None,
            tcm_epochs: None,
            od_after_ca_days: 5.0,
            cutoff_days: 2.0,
            cycle_days: 7.0,
            min_arc_days: 1.0,
            measurement_step_days: 0.5,
            target_end_state: false,
            tg_horizon: 0,
            free_time_s: FreeTimes::default(),
            tolerances: RowTolerances {
                trigger_km2_s: 16.0,
                altitude_km: 1.0,
                latitude_deg: 0.01,
                end_position_km: 10.0,
                end_velocity_kms: 1e-4,
            },
            dg_q_s2: 0.0,
            nav: NavSource::GroundFix,
            gate_nis: 25.0,
            prior_var: [25.0, 25.0, 25.0, 1e-10, 1e-10, 1e-10],
            arc_prior_var: [0.0; 6],
            measurement_epochs: None,
            process_noise_psd: 0.0,
        }
    }
}

/// Which law the plan carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Target guidance.
    Tg,
    /// Differential guidance.
    Dg,
}

impl Law {
    /// Every law.
    pub const ALL: [Law; 2] = [Law::Tg, Law::Dg];

    /// The law named `name` ([`Law::name`]).
    pub fn from_name(name: &str) -> Option<Law> {
        Law::ALL.into_iter().find(|l| l.name() == name)
    }

    /// `"tg"` or `"dg"`: the name in files, columns and messages.
    pub fn name(self) -> &'static str {
        match self {
            Law::Tg => "tg",
            Law::Dg => "dg",
        }
    }
}

/// One TCM opportunity of the timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Opportunity {
    /// OD arc start.
    pub od_start: Epoch,
    /// OD arc end (cut-off).
    pub od_end: Epoch,
    /// TCM epoch.
    pub tcm: Epoch,
    /// The event it prepares (label).
    pub before: String,
}

/// Why no plan could be built.
#[derive(Debug, thiserror::Error)]
pub enum UplinkError {
    /// A propagation along the nominal failed.
    #[error("propagation: {0}")]
    Propagation(#[from] PropagationError),
    /// An ephemeris lookup failed.
    #[error("ephemeris: {0}")]
    Ephemeris(#[from] crate::physics::ephemeris::EphemerisError),
    /// The timeline does not fit the plan's capacity.
    #[error("{what}: {found} exceed the plan capacity {capacity}")]
    Capacity {
        /// What overflowed.
        what: &'static str,
        /// How many there were.
        found: usize,
        /// Capacity.
        capacity: usize,
    },
    /// The timeline has no TCM.
    #[error("the timeline rules leave no TCM opportunity")]
    NoTcm,
    /// A target names an event the tour does not have.
    #[error("target {target:?}: no event {event:?} in the tour (events: {known})")]
    UnknownEvent {
        /// The target as written.
        target: String,
        /// The missing label.
        event: String,
        /// The tour's event labels.
        known: String,
    },
    /// A free target time names no flyby of the tour, or is not a finite,
    /// non-negative number of seconds.
    #[error("free target time {event:?} = {seconds} s: {why}")]
    FreeTime {
        /// The flyby label as written.
        event: String,
        /// The window's half-width, s.
        seconds: f64,
        /// What is wrong with it.
        why: String,
    },
    /// The plan fails its own validation.
    #[error("plan: {0}")]
    Plan(PlanError),
    /// Explicit TCM epochs break a timeline rule.
    #[error("{0}")]
    Timeline(#[from] TimelineError),
}

/// An explicit TCM epoch that breaks a timeline rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("timeline.tcm_epochs: TCM {tcm} at {epoch}: {why}")]
pub struct TimelineError {
    /// The TCM, 1-based.
    pub tcm: usize,
    /// Its epoch, ISO TDB.
    pub epoch: String,
    /// The rule and by how much it is missed.
    pub why: String,
}

/// How far an explicit TCM epoch may pass a rule's bound and still meet
/// it, s: one second, so that an epoch written at a bound (the rules' own,
/// an optimised one) and rounded to the second, as scenario files write
/// them, is read back as meeting it.
pub const EPOCH_SLACK_S: f64 = 1.0;

/// A duration of `seconds` with the digits that show it: seconds below
/// an hour (`95.0 s`), else days to a thousandth (`1.061 days`).
pub fn span_text(seconds: f64) -> String {
    if seconds.abs() < 3600.0 {
        format!("{seconds:.1} s")
    } else {
        format!("{:.3} days", seconds / DAY_S)
    }
}

/// Interval boundaries of the phase: (epoch, label, is a C/A) of the
/// start, every flyby and the end.
fn marks(n: &Nominal) -> Vec<(f64, String, bool)> {
    let mut marks: Vec<(f64, String, bool)> = vec![(n.spec.start.0, "start".into(), false)];
    marks.extend(n.events.iter().map(|e| (e.epoch.0, e.label.clone(), true)));
    marks.push((n.spec.end.0, "end".into(), false));
    marks
}

/// The latest TCM of the interval that ends at `next` under the rules of
/// `s`: `before_ca_days` before a C/A (or its cut-off there, with
/// `before_ca = "od_end"`), a cut-off before the phase end.
fn latest_tcm(next: &(f64, String, bool), s: &UplinkSettings) -> f64 {
    match (next.2, s.before_ca) {
        (true, BeforeCa::Tcm) => next.0 - s.tcm_before_ca_days * DAY_S,
        (true, BeforeCa::OdEnd) => next.0 - (s.tcm_before_ca_days - s.cutoff_days) * DAY_S,
        (false, _) => next.0 - s.cutoff_days * DAY_S,
    }
}

/// The earliest start of an OD arc after `prev`: the phase start, or
/// `od_after_ca_days` after a C/A.
fn earliest_arc(prev: &(f64, String, bool), s: &UplinkSettings) -> f64 {
    if prev.2 {
        prev.0 + s.od_after_ca_days * DAY_S
    } else {
        prev.0
    }
}

/// Where a TCM may sit in one interval between events under the rules of
/// `s` ([`check_timeline`]): a single TCM within `[earliest, latest]`, and
/// consecutive TCMs of the interval at least `cutoff_days + min_arc_days`
/// apart (each TCM's OD arc starts at the previous TCM).
#[derive(Debug, Clone, PartialEq)]
pub struct TcmWindow {
    /// The event that ends the interval (its TCMs' `before`).
    pub before: String,
    /// The earliest TCM: the first OD arc's earliest start, a shortest
    /// arc and a cut-off later.
    pub earliest: Epoch,
    /// The latest TCM.
    pub latest: Epoch,
}

/// The window of each interval of `n` under the rules of `s`, in time order.
pub fn tcm_windows(n: &Nominal, s: &UplinkSettings) -> Vec<TcmWindow> {
    let lead = (s.cutoff_days + s.min_arc_days) * DAY_S;
    marks(n)
        .windows(2)
        .map(|w| TcmWindow { before: w[1].1.clone(), earliest: Epoch(earliest_arc(&w[0], s) + lead), latest: Epoch(latest_tcm(&w[1], s)) })
        .collect()
}

/// The opportunities of the explicit TCM epochs of `s`: each TCM's OD arc
/// runs from the later of the previous TCM and the earliest arc start of
/// its interval to a cut-off before it. Each epoch must be inside the
/// phase, after the previous TCM, no later than the rules' latest TCM of
/// its interval, and leave an arc of at least `min_arc_days`; the first
/// rule broken is named, with its TCM and by how much.
pub fn check_timeline(n: &Nominal, s: &UplinkSettings) -> Result<Vec<Opportunity>, TimelineError> {
    let Some(epochs) = &s.tcm_epochs else { return Ok(timeline(n, s)) };
    let marks = marks(n);
    let mut out = Vec::new();
    let mut previous: Option<f64> = None;
    for (k, t) in epochs.iter().map(|e| e.0).enumerate() {
        let fail = |why: String| TimelineError { tcm: k + 1, epoch: crate::physics::time::iso_tdb(Epoch(t)), why };
        if !t.is_finite() || t <= n.spec.start.0 || t >= n.spec.end.0 {
            return Err(fail("outside the phase".into()));
        }
        if let Some(p) = previous.filter(|&p| t <= p) {
            return Err(fail(format!("not after TCM {} ({})", k, crate::physics::time::iso_tdb(Epoch(p)))));
        }
        let i = marks.iter().rposition(|m| m.0 < t).unwrap_or(0);
        let (prev, next) = (&marks[i], &marks[(i + 1).min(marks.len() - 1)]);
        let latest = latest_tcm(next, s);
        if t > latest + EPOCH_SLACK_S {
            let rule = if next.2 {
                format!("{} days before the C/A of {}", s.tcm_before_ca_days, next.1)
            } else {
                format!("{} days (a cut-off) before the phase end", s.cutoff_days)
            };
            return Err(fail(format!("{} after the latest TCM the rules allow, {rule}", span_text(t - latest))));
        }
        let earliest = earliest_arc(prev, s);
        let arc_start = previous.map_or(earliest, |p| p.max(earliest));
        let od_end = t - s.cutoff_days * DAY_S;
        if od_end - arc_start < s.min_arc_days * DAY_S - EPOCH_SLACK_S {
            let from = if previous.is_some_and(|p| p >= earliest) {
                format!("TCM {}", k)
            } else if prev.2 {
                format!("{} days after the C/A of {} (od_after_ca_days)", s.od_after_ca_days, prev.1)
            } else {
                "the phase start".to_string()
            };
            let arc = od_end - arc_start;
            return Err(fail(format!(
                "its OD arc, from {from} to its cut-off {} days before it, is {} long, {} short of min_arc_days = {}",
                s.cutoff_days,
                span_text(arc),
                span_text(s.min_arc_days * DAY_S - arc),
                s.min_arc_days
            )));
        }
        out.push(Opportunity { od_start: Epoch(arc_start), od_end: Epoch(od_end), tcm: Epoch(t), before: next.1.clone() });
        previous = Some(t);
    }
    Ok(out)
}

/// The timeline of TCM opportunities for `n` under the rules of `s`, or
/// from its explicit TCM epochs when it has them (empty if they break a
/// rule: [`check_timeline`] says which).
pub fn timeline(n: &Nominal, s: &UplinkSettings) -> Vec<Opportunity> {
    if s.tcm_epochs.is_some() {
        return check_timeline(n, s).unwrap_or_default();
    }
    let mut out = Vec::new();
    let marks = marks(n);
    for w in marks.windows(2) {
        let (prev, next) = (&w[0], &w[1]);
        let earliest = earliest_arc(prev, s);
        let last = latest_tcm(next, s);
        let lead = (s.cutoff_days + s.min_arc_days) * DAY_S;
        let mut tcms = Vec::new();
        let mut t = last;
        while t - lead >= earliest {
            tcms.push(t);
            t -= s.cycle_days * DAY_S;
        }
        tcms.reverse();
        let first = earliest + lead;
        if s.early_tcm && prev.2 && tcms.first().is_some_and(|&t0| t0 - first >= lead) {
            tcms.insert(0, first);
        }
        let mut arc_start = earliest;
        for t in tcms {
            out.push(Opportunity {
                od_start: Epoch(arc_start),
                od_end: Epoch(t - s.cutoff_days * DAY_S),
                tcm: Epoch(t),
                before: next.1.clone(),
            });
            arc_start = t;
        }
    }
    out
}

/// The nominal flown leg by leg.
pub struct NominalFlow<'e> {
    prop: Propagator<'e>,
    /// Leg starts: (epoch, state), the phase start then every periapsis.
    starts: Vec<(Epoch, [f64; 6])>,
    maneuvers: Vec<Maneuver>,
}

impl<'e> NominalFlow<'e> {
    /// The flow of `n` over `eph` with the nominal's own force model and
    /// tolerances.
    pub fn new(n: &Nominal, eph: &'e dyn Ephemeris) -> Result<Self, UplinkError> {
        let mut starts = vec![(n.spec.start, n.start_state)];
        for (p, f) in n.periapses.iter().zip(&n.spec.flybys) {
            starts.push((p.epoch, p.state(eph, f.body, f.altitude_km)?));
        }
        Ok(NominalFlow {
            prop: Propagator { dynamics: Dynamics::new(eph, n.forces), tol: n.tolerances },
            starts,
            maneuvers: n.maneuvers.clone(),
        })
    }

    fn maneuvers_in(&self, a: f64, b: f64) -> Vec<Maneuver> {
        self.maneuvers.iter().filter(|m| m.epoch.0 > a && m.epoch.0 <= b).copied().collect()
    }

    /// Nominal states at sorted `epochs` within the phase, one propagation
    /// per leg.
    pub fn states(&self, epochs: &[Epoch]) -> Result<Vec<[f64; 6]>, UplinkError> {
        let mut out = Vec::with_capacity(epochs.len());
        for (k, &(t_leg, x_leg)) in self.starts.iter().enumerate() {
            let until = self.starts.get(k + 1).map_or(f64::INFINITY, |(e, _)| e.0);
            let stops: Vec<Epoch> = epochs.iter().copied().filter(|e| e.0 >= t_leg.0 && e.0 < until).collect();
            let Some(last) = stops.last() else { continue };
            let ahead: Vec<Epoch> = stops.iter().copied().filter(|e| e.0 > t_leg.0).collect();
            out.extend(stops.iter().take_while(|e| e.0 == t_leg.0).map(|_| x_leg));
            if !ahead.is_empty() {
                let tr = self.prop.propagate(t_leg, &x_leg, &ahead, &self.maneuvers_in(t_leg.0, last.0), &[], false)?;
                out.extend(tr.samples.iter().map(|s| s.state));
            }
        }
        Ok(out)
    }

    /// The nominal state at `to` and `Φ(from, to)`, `from ≤ to`: the
    /// state at `from` from the start of its leg, then leg by leg with the
    /// STM, restarting at each periapsis crossed.
    pub fn flow(&self, from: Epoch, to: Epoch) -> Result<([f64; 6], Stm), UplinkError> {
        let k = self.starts.iter().rposition(|(t, _)| t.0 <= from.0).unwrap_or(0);
        let (t_leg, x_leg) = self.starts[k];
        let mut x = if from.0 > t_leg.0 {
            self.prop.propagate(t_leg, &x_leg, &[from], &self.maneuvers_in(t_leg.0, from.0), &[], false)?.samples[0].state
        } else {
            x_leg
        };
        let mut phi = Stm::IDENTITY;
        let mut t = from.0;
        let mut next = k + 1;
        while t < to.0 {
            let boundary = self.starts.get(next).map_or(f64::INFINITY, |(e, _)| e.0);
            let seg_end = boundary.min(to.0);
            let seg = self.prop.propagate(Epoch(t), &x, &[Epoch(seg_end)], &self.maneuvers_in(t, seg_end), &[], true)?;
            let s = seg.samples[0];
            phi = guidance_core::Stm(mat_mul(&s.stm.unwrap_or(Stm::IDENTITY).0, &phi.0));
            x = s.state;
            t = seg_end;
            if t == boundary && t < to.0 {
                x = self.starts[next].1;
                next += 1;
            }
        }
        Ok((x, phi))
    }
}

fn mat_mul(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
    core::array::from_fn(|i| core::array::from_fn(|j| (0..6).map(|k| a[i][k] * b[k][j]).sum()))
}

/// Every free target time names a flyby of `n` and is a finite,
/// non-negative number of seconds.
fn check_free_times(n: &Nominal, free: &FreeTimes) -> Result<(), UplinkError> {
    let named: Vec<(String, f64)> = match free {
        FreeTimes::Every(w) => vec![("every flyby".into(), *w)],
        FreeTimes::PerFlyby(m) => m.iter().map(|(l, w)| (l.clone(), *w)).collect(),
    };
    for (event, seconds) in named {
        let why = if matches!(free, FreeTimes::PerFlyby(_)) && !n.events.iter().any(|e| e.label == event) {
            let known: Vec<&str> = n.events.iter().map(|e| e.label.as_str()).collect();
            format!("no such flyby in the tour (flybys: {})", known.join(", "))
        } else if !(seconds.is_finite() && seconds >= 0.0) {
            "not a finite, non-negative number of seconds".into()
        } else {
            continue;
        };
        return Err(UplinkError::FreeTime { event, seconds, why });
    }
    Ok(())
}

/// Measurement epochs every `step_s` inside each arc, from its start.
fn measurement_grid(opps: &[Opportunity], step_s: f64) -> Vec<f64> {
    let mut v = Vec::new();
    for o in opps {
        let mut t = o.od_start.0;
        while t < o.od_end.0 {
            v.push(t);
            t += step_s;
        }
    }
    v
}

/// The chain node epochs: the start, every measurement epoch, every arc
/// end and every TCM, sorted, each once.
fn node_epochs(start: Epoch, opps: &[Opportunity], measurements: &[f64]) -> Vec<f64> {
    let mut v = vec![start.0];
    v.extend_from_slice(measurements);
    for o in opps {
        v.push(o.od_end.0);
        v.push(o.tcm.0);
    }
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Every target names an event of `n`.
pub fn check_targets(n: &Nominal, targets: &[Target]) -> Result<(), UplinkError> {
    for t in targets {
        if !n.events.iter().any(|e| e.label == t.event) {
            return Err(UplinkError::UnknownEvent {
                target: format!("{}.{}", t.event, if t.quantity == TargetQuantity::Altitude { "altitude" } else { "latitude" }),
                event: t.event.clone(),
                known: n.events.iter().map(|e| e.label.as_str()).collect::<Vec<_>>().join(", "),
            });
        }
    }
    Ok(())
}

/// Build the plan for `law` along the nominal `n`.
pub fn build_plan(n: &Nominal, eph: &dyn Ephemeris, law: Law, s: &UplinkSettings) -> Result<(Plan, Vec<Opportunity>), UplinkError> {
    let opps = check_timeline(n, s)?;
    if opps.is_empty() {
        return Err(UplinkError::NoTcm);
    }
    let flow = NominalFlow::new(n, eph)?;
    let mut plan = Plan {
        version: PLAN_VERSION,
        law: match law {
            Law::Tg => GuidanceLaw::Target(TgSettings::default()),
            Law::Dg => GuidanceLaw::Differential { q_s2: s.dg_q_s2 },
        },
        horizon: s.tg_horizon,
        nav: s.nav,
        gate_nis: s.gate_nis,
        process_noise_psd: s.process_noise_psd,
        prior_var: s.prior_var,
        arc_prior_var: s.arc_prior_var,
        start: n.spec.start,
        end: n.spec.end,
        tcms: heapless::Vec::new(),
        events: heapless::Vec::new(),
        rows: heapless::Vec::new(),
        nodes: heapless::Vec::new(),
    };
    let cap = |what, found, capacity| UplinkError::Capacity { what, found, capacity };
    if opps.len() > plan.tcms.capacity() {
        return Err(cap("TCM opportunities", opps.len(), plan.tcms.capacity()));
    }
    for (k, o) in opps.iter().enumerate() {
        let next = opps.get(k + 1).map_or(n.spec.end, |p| p.tcm);
        let (_, dg_stm) = flow.flow(o.tcm, next)?;
        let _ = plan.tcms.push(TcmSlot { od_start: o.od_start, od_end: o.od_end, epoch: o.tcm, dg_stm });
    }
    // Events and rows: flybys after the first TCM (earlier ones are out of
    // reach; they are listed too, their rows are never ahead).
    let tol = &s.tolerances;
    let targets = match &s.targets {
        Some(t) => t.clone(),
        None => default_targets(n),
    };
    check_targets(n, &targets)?;
    let wants = |label: &str, q: TargetQuantity| targets.iter().any(|t| t.event == label && t.quantity == q);
    check_free_times(n, &s.free_time_s)?;
    let mut rows: Vec<(u8, RowKind, f64, f64, [f64; 6], Epoch)> = Vec::new();
    for (e, ev) in n.events.iter().enumerate() {
        let label = heapless::String::try_from(ev.label.as_str()).map_err(|_| cap("label bytes", ev.label.len(), 8))?;
        let free_time_s = s.free_time_s.of(&ev.label);
        let _ = plan.events.push(Event { label, epoch: ev.epoch, kind: EventKind::Flyby, free_time_s });
        let (x, _) = flow.flow(n.spec.start, ev.epoch)?;
        let b = eph.state(ev.body, ev.epoch)?;
        let h = {
            let (r, v) = ([b[0], b[1], b[2]], [b[3], b[4], b[5]]);
            let c = [r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2], r[0] * v[1] - r[1] * v[0]];
            let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            [c[0] / cn, c[1] / cn, c[2] / cn]
        };
        let (trig, alt, lat) = flyby_gradients(&x, &b, &h);
        let rates = flyby_rates(&x, &b, &h, ev.body.mu_km3_s2());
        let e8 = u8::try_from(e).map_err(|_| cap("events", e, 255))?;
        let (want_alt, want_lat) = (wants(&ev.label, TargetQuantity::Altitude), wants(&ev.label, TargetQuantity::Latitude));
        if want_alt || want_lat {
            rows.push((e8, RowKind::Trigger, 1.0 / tol.trigger_km2_s, rates[0], trig, ev.epoch));
        }
        if want_alt {
            rows.push((e8, RowKind::Altitude, 1.0 / tol.altitude_km, rates[1], alt, ev.epoch));
        }
        if want_lat {
            rows.push((e8, RowKind::Latitude, 1.0 / tol.latitude_deg.to_radians(), rates[2], lat, ev.epoch));
        }
    }
    if s.target_end_state {
        let e8 = u8::try_from(plan.events.len()).map_err(|_| cap("events", plan.events.len(), 255))?;
        let _ = plan.events.push(Event {
            label: heapless::String::try_from("end").unwrap_or_default(),
            epoch: n.spec.end,
            kind: EventKind::FixedEpoch,
            free_time_s: 0.0,
        });
        for i in 0..6u8 {
            let c: [f64; 6] = core::array::from_fn(|j| if j == usize::from(i) { 1.0 } else { 0.0 });
            let w = if i < 3 { 1.0 / tol.end_position_km } else { 1.0 / tol.end_velocity_kms };
            rows.push((e8, RowKind::State(i), w, 0.0, c, n.spec.end));
        }
    }
    if rows.len() > plan.rows.capacity() {
        return Err(cap("target rows", rows.len(), plan.rows.capacity()));
    }
    for (event, kind, weight, rate, c, t_e) in rows {
        let mut sens = heapless::Vec::new();
        for slot in &plan.tcms {
            let v = if slot.epoch.0 < t_e.0 { row_times(&c, &flow.flow(slot.epoch, t_e)?.1) } else { [0.0; 6] };
            let _ = sens.push(v);
        }
        let _ = plan.rows.push(TargetRowSpec { event, kind, weight, rate, sens });
    }
    let measurements = match &s.measurement_epochs {
        Some(m) => m.iter().map(|e| e.0).collect(),
        None => measurement_grid(&opps, s.measurement_step_days * DAY_S),
    };
    let epochs = node_epochs(n.spec.start, &opps, &measurements);
    if epochs.len() > plan.nodes.capacity() {
        return Err(cap("chain nodes", epochs.len(), plan.nodes.capacity()));
    }
    let mut prev = n.spec.start;
    for &t in &epochs {
        let (x, stm) = if t == prev.0 { (flow.flow(prev, prev)?.0, Stm::IDENTITY) } else { flow.flow(prev, Epoch(t))? };
        let _ = plan.nodes.push(Node { epoch: Epoch(t), nominal: x, stm });
        prev = Epoch(t);
    }
    plan.validate().map_err(UplinkError::Plan)?;
    Ok((plan, opps))
}
