//! The decision vector of the schedule optimisation (docs/METHODS.md §8): the
//! TCM epochs within their windows and the epochs of the tour's designed
//! maneuvers (EU1), as a point `u ∈ [0, 1]ⁿ` of a box.
//!
//! The timeline rules make each interval between events a window
//! `[e, l]` ([`tcm_windows`]) whose `m` TCMs keep `d = cutoff + min_arc`
//! apart. The box maps onto exactly that set, TCM by TCM in time order:
//!
//! ```text
//! t₁ ∈ [e, l − (m−1)d],   tᵢ ∈ [tᵢ₋₁ + d, l − (m−i)d],   tᵢ = (1 − uᵢ)·loᵢ + uᵢ·hiᵢ
//! ```
//!
//! so every point an optimiser may try within its bounds is a timeline the
//! rules accept, and the rules' own schedule (first TCM as early, last as
//! late as allowed) is a corner. The windows are those of the candidate
//! nominal itself: moving EU1 moves every C/A by minutes.
//!
//! A maneuver's window is its tour epoch ± `maneuver_window_days`, no
//! sooner than `maneuver_after_ca_days` after the C/A that opens its leg
//! and no later than the first OD arc after that C/A opens, so that the
//! arc sees the maneuver executed.

use crate::campaign::scenario::OptimiseSettings;
use crate::physics::ephemeris::DAY_S;
use crate::physics::time::iso_tdb;
use crate::tour::nominal::Nominal;
use crate::tour::uplink::{tcm_windows, Opportunity, UplinkSettings, EPOCH_SLACK_S};
use guidance_core::Epoch;

/// The TCMs of one interval: `count` consecutive TCMs from `first`
/// (0-based), all before the event `before`.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The event that ends the interval.
    pub before: String,
    /// The first TCM of the group, 0-based.
    pub first: usize,
    /// How many.
    pub count: usize,
}

/// Where a designed maneuver may move.
#[derive(Debug, Clone, PartialEq)]
pub struct ManeuverWindow {
    /// Its label (`EU1`).
    pub label: String,
    /// Its epoch in the tour.
    pub nominal: Epoch,
    /// The window.
    pub earliest: Epoch,
    /// The window.
    pub latest: Epoch,
}

/// A schedule that leaves nothing to choose, or no room.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// An interval's TCMs do not fit their window.
    #[error(
        "TCM {tcm}: the {count} TCM(s) before {before} need {need:.3} days between the earliest ({earliest}) and the latest ({latest}) the rules allow, which are {have:.3} days apart"
    )]
    NoWindow {
        /// The last TCM of the interval, 1-based.
        tcm: usize,
        /// The interval's event.
        before: String,
        /// TCMs in it.
        count: usize,
        /// Days the spacing needs.
        need: f64,
        /// Days the window has.
        have: f64,
        /// ISO TDB.
        earliest: String,
        /// ISO TDB.
        latest: String,
    },
    /// A maneuver's window is empty.
    #[error("maneuver {label}: no room to move it: {why}")]
    NoManeuverWindow {
        /// The maneuver.
        label: String,
        /// Why.
        why: String,
    },
    /// No TCM at all.
    #[error("the timeline has no TCM to schedule")]
    NoTcm,
}

/// The decision vector's layout: TCMs first (in time order), then the
/// designed maneuvers.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// The TCMs, interval by interval.
    pub groups: Vec<Group>,
    /// The designed maneuvers that move.
    pub maneuvers: Vec<ManeuverWindow>,
    settings: UplinkSettings,
}

impl Schedule {
    /// The layout of the timeline `start` of nominal `n` under the rules of
    /// `s`: its TCMs keep their intervals; the windows of the maneuvers
    /// follow `o`. Refused, naming the TCM or maneuver, if one has no room.
    pub fn new(n: &Nominal, s: &UplinkSettings, start: &[Opportunity], o: &OptimiseSettings) -> Result<Schedule, ScheduleError> {
        if start.is_empty() {
            return Err(ScheduleError::NoTcm);
        }
        let mut groups: Vec<Group> = Vec::new();
        for (k, opp) in start.iter().enumerate() {
            match groups.last_mut() {
                Some(g) if g.before == opp.before => g.count += 1,
                _ => groups.push(Group { before: opp.before.clone(), first: k, count: 1 }),
            }
        }
        let mut maneuvers = Vec::new();
        for (m, epoch) in n.spec.maneuvers.iter().zip(n.maneuvers.iter().map(|x| x.epoch)) {
            if m.fixed_dv_kms.is_some() {
                continue;
            }
            let ca = n.events.get(m.leg).map_or(n.spec.start.0, |e| e.epoch.0);
            let (lo, hi) = (
                (epoch.0 - o.maneuver_window_days * DAY_S).max(ca + o.maneuver_after_ca_days * DAY_S),
                (epoch.0 + o.maneuver_window_days * DAY_S).min(ca + s.od_after_ca_days * DAY_S),
            );
            if lo > hi {
                return Err(ScheduleError::NoManeuverWindow {
                    label: m.label.clone(),
                    why: format!(
                        "{} ± {} days, at least {} days after the C/A before it and before the OD arc {} days after it, is empty",
                        iso_tdb(epoch),
                        o.maneuver_window_days,
                        o.maneuver_after_ca_days,
                        s.od_after_ca_days
                    ),
                });
            }
            maneuvers.push(ManeuverWindow { label: m.label.clone(), nominal: epoch, earliest: Epoch(lo), latest: Epoch(hi) });
        }
        let out = Schedule { groups, maneuvers, settings: s.clone() };
        out.bounds(n)?;
        Ok(out)
    }

    /// TCMs in the schedule.
    pub fn tcms(&self) -> usize {
        self.groups.iter().map(|g| g.count).sum()
    }

    /// Components of the decision vector.
    pub fn dim(&self) -> usize {
        self.tcms() + self.maneuvers.len()
    }

    /// Each group's window `[e, l]` on nominal `n`, checked.
    fn bounds(&self, n: &Nominal) -> Result<Vec<(f64, f64)>, ScheduleError> {
        let windows = tcm_windows(n, &self.settings);
        let d = self.spacing_s();
        self.groups
            .iter()
            .map(|g| {
                let w = windows.iter().find(|w| w.before == g.before).ok_or(ScheduleError::NoTcm)?;
                let (need, have) = ((g.count - 1) as f64 * d, w.latest.0 - w.earliest.0);
                if have + EPOCH_SLACK_S < need {
                    return Err(ScheduleError::NoWindow {
                        tcm: g.first + g.count,
                        before: g.before.clone(),
                        count: g.count,
                        need: need / DAY_S,
                        have: have / DAY_S,
                        earliest: iso_tdb(w.earliest),
                        latest: iso_tdb(w.latest),
                    });
                }
                Ok((w.earliest.0, w.latest.0))
            })
            .collect()
    }

    fn spacing_s(&self) -> f64 {
        (self.settings.cutoff_days + self.settings.min_arc_days) * DAY_S
    }

    /// The maneuver epochs of `u` (its last components).
    pub fn maneuver_epochs(&self, u: &[f64]) -> Vec<(String, Epoch)> {
        let tail = u.get(self.tcms()..).unwrap_or(&[]);
        self.maneuvers.iter().zip(tail).map(|(m, &x)| (m.label.clone(), Epoch(lerp(m.earliest.0, m.latest.0, x)))).collect()
    }

    /// Walk the TCMs in time order on nominal `n`: `place(k, lo, hi)`
    /// gives TCM `k`'s epoch within its bounds, which follow from the
    /// epoch of the TCM before it in the interval.
    fn walk(&self, n: &Nominal, mut place: impl FnMut(usize, f64, f64) -> f64) -> Result<(), ScheduleError> {
        let d = self.spacing_s();
        for (g, (e, l)) in self.groups.iter().zip(self.bounds(n)?) {
            let mut previous: Option<f64> = None;
            for i in 0..g.count {
                let lo = previous.map_or(e, |p| p + d);
                let hi = (l - (g.count - 1 - i) as f64 * d).max(lo);
                previous = Some(place(g.first + i, lo, hi));
            }
        }
        Ok(())
    }

    /// The TCM epochs of `u` on the candidate nominal `n` (its windows).
    pub fn tcm_epochs(&self, n: &Nominal, u: &[f64]) -> Result<Vec<Epoch>, ScheduleError> {
        let mut out = Vec::with_capacity(self.tcms());
        self.walk(n, |k, lo, hi| {
            let t = lerp(lo, hi, u.get(k).copied().unwrap_or(0.0));
            out.push(Epoch(t));
            t
        })?;
        Ok(out)
    }

    /// The point of the TCM epochs `tcms` on nominal `n` and of its
    /// maneuvers' epochs: the inverse of [`Schedule::tcm_epochs`] and
    /// [`Schedule::maneuver_epochs`], clamped to the box.
    pub fn point(&self, n: &Nominal, tcms: &[Epoch]) -> Result<Vec<f64>, ScheduleError> {
        let mut u = Vec::with_capacity(self.dim());
        self.walk(n, |k, lo, hi| {
            let t = tcms.get(k).map_or(lo, |t| t.0);
            u.push(unlerp(lo, hi, t));
            t
        })?;
        let epoch_of = |label: &str| n.spec.maneuvers.iter().position(|m| m.label == label).and_then(|k| n.maneuvers.get(k));
        for m in &self.maneuvers {
            let t = epoch_of(&m.label).map_or(m.nominal.0, |x| x.epoch.0);
            u.push(unlerp(m.earliest.0, m.latest.0, t));
        }
        Ok(u)
    }
}

/// `(1 − u)·lo + u·hi`: exactly `lo` at 0 and `hi` at 1.
fn lerp(lo: f64, hi: f64, u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    (1.0 - u) * lo + u * hi
}

/// The `u` of `t` in `[lo, hi]`, clamped; 0 for an empty window.
fn unlerp(lo: f64, hi: f64, t: f64) -> f64 {
    if hi - lo <= EPOCH_SLACK_S {
        0.0
    } else {
        ((t - lo) / (hi - lo)).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tour::uplink::{check_timeline, timeline};

    fn reference() -> (Nominal, UplinkSettings) {
        let sc = crate::campaign::scenario::Scenario::reference();
        (crate::tour::nominal::builtin().unwrap(), sc.uplink().unwrap())
    }

    /// The rules' timeline is the point with its first TCM of each
    /// interval as early and its last as late as allowed, and maps back to
    /// the same epochs.
    #[test]
    fn the_rules_are_a_corner() {
        let (n, s) = reference();
        let start = timeline(&n, &s);
        let sched = Schedule::new(&n, &s, &start, &OptimiseSettings::default()).unwrap();
        assert_eq!(sched.tcms(), 5);
        assert_eq!(sched.dim(), 6);
        let u = sched.point(&n, &start.iter().map(|o| o.tcm).collect::<Vec<_>>()).unwrap();
        assert_eq!(&u[..5], &[0.0, 1.0, 0.0, 1.0, 1.0]);
        let back = sched.tcm_epochs(&n, &u).unwrap();
        for (a, b) in back.iter().zip(&start) {
            assert_eq!(a.0, b.tcm.0);
        }
        // EU1 (2030-09-19T12:00) in [6E1 + 1 d, 6E1 + 5 d].
        let m = &sched.maneuvers[0];
        assert_eq!(m.label, "EU1");
        let ca = n.events[1].epoch.0;
        assert_eq!((m.earliest.0 - ca, m.latest.0 - ca), (DAY_S, 5.0 * DAY_S));
        assert!((sched.maneuver_epochs(&u)[0].1 .0 - m.nominal.0).abs() < 1e-5);
    }

    /// Every point of the box is a timeline the rules accept: 2⁵ corners
    /// and 200 pseudo-random points, each checked by `check_timeline`.
    #[test]
    fn every_point_of_the_box_meets_the_rules() {
        let (n, s) = reference();
        let start = timeline(&n, &s);
        let sched = Schedule::new(&n, &s, &start, &OptimiseSettings::default()).unwrap();
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut points: Vec<Vec<f64>> = (0..32).map(|c| (0..6).map(|i| ((c >> i) & 1) as f64).collect()).collect();
        for _ in 0..200 {
            points.push(
                (0..6)
                    .map(|_| {
                        x ^= x << 13;
                        x ^= x >> 7;
                        x ^= x << 17;
                        (x >> 11) as f64 / (1u64 << 53) as f64
                    })
                    .collect(),
            );
        }
        for u in points {
            let tcms = sched.tcm_epochs(&n, &u).unwrap();
            let explicit = UplinkSettings { tcm_epochs: Some(tcms.clone()), ..s.clone() };
            let got = check_timeline(&n, &explicit).unwrap_or_else(|e| panic!("{u:?}: {e}"));
            assert_eq!(got.len(), 5);
            for (o, t) in got.iter().zip(&start) {
                assert_eq!(o.before, t.before);
            }
        }
    }

    /// Three TCMs before 6E1 cannot keep 2.5 days apart in its window.
    #[test]
    fn a_window_too_short_is_refused_naming_the_tcm() {
        let (n, s) = reference();
        let mut start = timeline(&n, &s);
        let extra = Opportunity { tcm: Epoch(start[0].tcm.0 + DAY_S), ..start[0].clone() };
        start.insert(1, extra);
        let e = Schedule::new(&n, &s, &start, &OptimiseSettings::default()).unwrap_err();
        assert!(matches!(&e, ScheduleError::NoWindow { tcm: 3, count: 3, .. }), "{e}");
        assert!(e.to_string().starts_with("TCM 3: the 3 TCM(s) before 6E1 need 5.000 days"), "{e}");
    }
}
