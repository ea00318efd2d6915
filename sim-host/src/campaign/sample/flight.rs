//! One sample flown: the truth from its dispersed start through every
//! TCM's OD arc (the filter on simulated tracking, or the OD surrogate),
//! the guidance, the executed burn, and the flyby errors at the end.
//!
//! [`Voyage`] is the sample's state as it flies (the truth, the ground's
//! knowledge of the burns, what is recorded); [`Setup::fly`] walks it
//! through the plan's TCMs, one [`Voyage::od_arc`] and one
//! [`Voyage::burn`] each.

use super::{
    estimate_error, executed, recentre, surrogate_fix, Draws, SampleError, SampleResult, Setup, TcmGuidance, TrackingCounts, SLOTS,
};
use crate::campaign::sample::{FlybyError, Tracking};
use crate::ground::filter::{Burn, Ground};
use crate::ground::guidance::Planned;
use crate::links::{FlightLink, Reply};
use crate::navigation::knowledge::{line_of_sight, rtn, ArcEnd, Knowledge};
use crate::navigation::tracking::TrackingNoise;
use crate::physics::body::Body;
use crate::physics::propagate::{Approach, ApproachSpec, Maneuver};
use crate::physics::vec3::{cross, unit};
use guidance_core::exec::Input;
use guidance_core::od::NavState;
use guidance_core::plan::TcmSlot;
use guidance_core::{DeltaV, Epoch};

const DEG: f64 = core::f64::consts::PI / 180.0;

/// A sample as it flies.
struct Voyage {
    /// The true state at `t`.
    x: [f64; 6],
    t: Epoch,
    /// The tour's deterministic maneuvers as executed in this sample.
    deterministic: Vec<Maneuver>,
    /// The flybys looked for on the truth, and those found.
    specs: Vec<ApproachSpec>,
    approaches: Vec<Approach>,
    /// What the ground knows of the maneuvers: the tour's and every
    /// commanded TCM, with their execution 1σ.
    burns: Vec<Burn>,
    /// The anchor of the next arc's reference: (node, estimated state).
    anchor: (usize, [f64; 6]),
    /// The filter's tracking noise stream: `Some` exactly when the setup
    /// has tracking (the filter in the loop).
    noise: Option<TrackingNoise>,
    latest: Option<NavState>,
    planned: Planned,
    counts: TrackingCounts,
    arc_ends: Vec<ArcEnd>,
    history: Vec<Knowledge>,
    tcm_dv: Vec<[f64; 3]>,
    status: Vec<u32>,
    guidance: Vec<TcmGuidance>,
}

impl Setup<'_> {
    /// Fly sample `draws` with `link` (reset first).
    pub fn fly(&self, link: &mut dyn FlightLink, index: u64, draws: &Draws) -> Result<SampleResult, SampleError> {
        link.reset()?;
        let mut v = Voyage::start(self, index, draws);
        for (k, slot) in self.plan.tcms.iter().enumerate() {
            let out = match &self.tracking {
                Some(tr) => v.filter_arc(self, link, k, slot, tr)?,
                None => v.surrogate_arc(self, link, k, slot, draws)?,
            };
            v.burn(self, k, slot, &out, draws)?;
        }
        let n = self.nominal;
        v.fly_through(self, &[n.spec.end], None)?;
        let flybys = v.flyby_errors(self)?;
        let total = v.tcm_dv.iter().map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).sum();
        let x = v.x;
        Ok(SampleResult {
            index,
            tcm_dv_mps: v.tcm_dv,
            total_dv_mps: total,
            flybys,
            final_position_error_km: (0..3).map(|k| (x[k] - self.end_state[k]).powi(2)).sum::<f64>().sqrt(),
            final_velocity_error_mps: 1e3 * (3..6).map(|k| (x[k] - self.end_state[k]).powi(2)).sum::<f64>().sqrt(),
            status: v.status,
            arc_ends: v.arc_ends,
            history: v.history,
            tracking: v.counts,
            guidance: v.guidance,
        })
    }

    /// The plan's nominal state at `epoch`, if it is a node.
    fn nominal_at(&self, epoch: Epoch) -> Option<[f64; 6]> {
        self.plan.node_at(epoch).and_then(|i| self.plan.nodes.get(i)).map(|nd| nd.nominal)
    }
}

impl Voyage {
    /// The dispersed start: the initial state and the tour's maneuvers as
    /// this sample's draws execute them.
    fn start(s: &Setup, index: u64, draws: &Draws) -> Voyage {
        let e = &s.errors;
        let n = s.nominal;
        let sig = [
            e.initial_position_km,
            e.initial_position_km,
            e.initial_position_km,
            e.initial_velocity_kms,
            e.initial_velocity_kms,
            e.initial_velocity_kms,
        ];
        let deterministic = n
            .maneuvers
            .iter()
            .zip(&draws.maneuvers)
            .map(|(m, d)| Maneuver {
                epoch: m.epoch,
                dv_kms: executed(&m.dv_kms, e.eu1_magnitude * d[0], e.eu1_pointing_deg * DEG * d[1], e.eu1_pointing_deg * DEG * d[2]),
            })
            .collect();
        Voyage {
            x: core::array::from_fn(|k| n.start_state[k] + sig[k] * draws.initial[k]),
            t: n.spec.start,
            deterministic,
            // Wider than the design's 2e4 km: dispersed flybys pass farther.
            specs: crate::tour::nominal::approach_specs(&n.spec, 5e4),
            approaches: Vec::new(),
            burns: n
                .maneuvers
                .iter()
                .map(|&maneuver| Burn {
                    maneuver,
                    nominal_kms: [0.0; 3],
                    magnitude: e.eu1_magnitude,
                    pointing_rad: e.eu1_pointing_deg * DEG,
                })
                .collect(),
            anchor: (0, s.plan.nodes.first().map_or(n.start_state, |nd| nd.nominal)),
            noise: s.tracking.as_ref().map(|tr| TrackingNoise::new(tr.settings, tr.seed, index)),
            latest: None,
            planned: Planned::default(),
            counts: TrackingCounts::default(),
            arc_ends: Vec::new(),
            history: Vec::new(),
            tcm_dv: Vec::new(),
            status: Vec::new(),
            guidance: Vec::new(),
        }
    }

    /// Fly the truth to the last of `to` (in order) with the
    /// deterministic maneuvers and `extra` on the way; the state at each.
    fn fly_through(&mut self, s: &Setup, to: &[Epoch], extra: Option<Maneuver>) -> Result<Vec<[f64; 6]>, SampleError> {
        let end = to.last().copied().unwrap_or(self.t);
        let mut mans = self.deterministic.clone();
        mans.extend(extra);
        let t = self.t;
        let mans: Vec<Maneuver> = mans.into_iter().filter(|m| m.epoch.0 > t.0 && m.epoch.0 <= end.0).collect();
        let tr = s.prop.propagate(self.t, &self.x, to, &mans, &self.specs, false)?;
        self.approaches.extend(tr.approaches);
        let states: Vec<[f64; 6]> = tr.samples.iter().map(|s| s.state).collect();
        self.x = states.last().copied().unwrap_or(self.x);
        self.t = end;
        Ok(states)
    }

    /// TCM `k`'s OD arc with the filter in the loop: every scheduled
    /// measurement of the arc (after the ground's re-centring passes),
    /// the guidance update, then a tick at the cut-off that closes it.
    fn filter_arc(&mut self, s: &Setup, link: &mut dyn FlightLink, k: usize, slot: &TcmSlot, tr: &Tracking) -> Result<Reply, SampleError> {
        let earth = |epoch| s.ephemeris.state(Body::Earth, epoch);
        let slots: Vec<_> = tr.schedule.slots.iter().filter(|sl| sl.arc == k).collect();
        let mut epochs: Vec<Epoch> = slots.iter().map(|sl| sl.epoch).collect();
        epochs.push(slot.od_end);
        let states = self.fly_through(s, &epochs, None)?;
        let mut arc_data = Vec::with_capacity(slots.len());
        if let Some(noise) = self.noise.as_mut() {
            for (sl, xs) in slots.iter().zip(&states) {
                arc_data.push((sl.epoch, noise.measure(tr.settings, s.ephemeris, sl, xs)?));
            }
        }
        if tr.recentre_passes > 0 {
            let to = s.plan.node_at(slot.epoch).unwrap_or(self.anchor.0);
            let ground = Ground { prop: &s.prop, plan: s.plan, plan_id: s.plan_id };
            recentre(s.plan, link, &ground, (self.anchor.0, &self.anchor.1), to, &arc_data, tr.recentre_passes, &self.burns)?;
        }
        for ((sl, xs), (_, made)) in slots.iter().zip(&states).zip(arc_data) {
            let mut last = None;
            for made in made {
                let reply = link.step(sl.epoch, &Input::Measurement(made.measurement))?;
                self.counts.count(reply.status, made.outlier);
                last = reply.estimate;
                self.latest = reply.estimate.or(self.latest);
            }
            self.history.push(match (last, s.nominal_at(sl.epoch)) {
                (Some(est), Some(nom)) if est.epoch == sl.epoch => Knowledge::on(&rtn(&nom), &estimate_error(&est, xs, &nom), &est.p),
                _ => Knowledge::UNKNOWN,
            });
        }
        let estimate = self.latest.and_then(|est| Some((s.plan.node_at(est.epoch)?, est.dx)));
        self.guidance.push(s.guide(link, k, estimate, &mut self.planned)?);
        let out = link.step(slot.od_end, &Input::Tick)?;
        let end = match (out.estimate, s.nominal_at(slot.od_end)) {
            (Some(est), Some(nom)) if est.epoch == slot.od_end => {
                if let Some(node) = s.plan.node_at(slot.od_end) {
                    self.anchor = (node, core::array::from_fn(|i| nom[i] + est.dx[i]));
                }
                let e = estimate_error(&est, &self.x, &nom);
                ArcEnd {
                    rtn: Knowledge::on(&rtn(&nom), &e, &est.p),
                    los: Knowledge::on(&line_of_sight(&nom, &earth(slot.od_end)?), &e, &est.p),
                }
            }
            _ => ArcEnd::UNKNOWN,
        };
        self.arc_ends.push(end);
        Ok(out)
    }

    /// TCM `k`'s OD arc by the surrogate: the truth to the cut-off, and a
    /// navigation fix there with the surrogate's error in the
    /// line-of-sight frame (docs/METHODS.md §3), after the guidance update.
    fn surrogate_arc(
        &mut self,
        s: &Setup,
        link: &mut dyn FlightLink,
        k: usize,
        slot: &TcmSlot,
        draws: &Draws,
    ) -> Result<Reply, SampleError> {
        let e = &s.errors;
        self.fly_through(s, &[slot.od_end], None)?;
        let x = self.x;
        let node = s.nominal_at(slot.od_end).unwrap_or(x);
        let earth = s.ephemeris.state(Body::Earth, slot.od_end)?;
        let (fix, end) = surrogate_fix(e, &line_of_sight(&x, &earth), slot.od_end, &x, &node, &draws.od[k % SLOTS]);
        self.arc_ends.push(end);
        self.guidance.push(s.guide(link, k, s.plan.node_at(slot.od_end).map(|a| (a, fix.dx)), &mut self.planned)?);
        Ok(link.step(slot.od_end, &Input::Fix(fix))?)
    }

    /// TCM `k` as commanded in `out`, recorded, known to the ground with
    /// its execution 1σ, and flown with this sample's execution errors.
    fn burn(&mut self, s: &Setup, k: usize, slot: &TcmSlot, out: &Reply, draws: &Draws) -> Result<(), SampleError> {
        let e = &s.errors;
        self.status.push(out.status);
        let dv = out.command.map_or(DeltaV::ZERO, |c| c.dv);
        self.tcm_dv.push(dv.mps());
        self.burns.push(Burn {
            maneuver: Maneuver { epoch: slot.epoch, dv_kms: dv.0 },
            nominal_kms: [0.0; 3],
            magnitude: e.tcm_magnitude,
            pointing_rad: e.tcm_pointing_deg * DEG,
        });
        let z = &draws.tcm[k % SLOTS];
        let burn = Maneuver {
            epoch: slot.epoch,
            dv_kms: executed(&dv.0, e.tcm_magnitude * z[0], e.tcm_pointing_deg * DEG * z[1], e.tcm_pointing_deg * DEG * z[2]),
        };
        self.fly_through(s, &[slot.epoch], Some(burn))?;
        Ok(())
    }

    /// Each nominal flyby's errors on the truth: C/A epoch, altitude and
    /// latitude (about the moon's orbit normal) against the nominal's.
    fn flyby_errors(&self, s: &Setup) -> Result<Vec<FlybyError>, SampleError> {
        let mut flybys = Vec::new();
        for ev in &s.nominal.events {
            let ca = self
                .approaches
                .iter()
                .filter(|a| a.body == ev.body && (a.epoch.0 - ev.epoch.0).abs() < 86_400.0)
                .min_by(|a, b| (a.epoch.0 - ev.epoch.0).abs().total_cmp(&(b.epoch.0 - ev.epoch.0).abs()))
                .ok_or_else(|| SampleError::FlybyLost(ev.label.clone()))?;
            let rel = ca.relative();
            let rn = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
            let b = ca.body_state;
            let h = unit(&cross(&[b[0], b[1], b[2]], &[b[3], b[4], b[5]]));
            let lat = ((h[0] * rel[0] + h[1] * rel[1] + h[2] * rel[2]) / rn).clamp(-1.0, 1.0).asin().to_degrees();
            flybys.push(FlybyError {
                epoch_s: ca.epoch.0 - ev.epoch.0,
                altitude_km: rn - ev.body.radius_km() - ev.altitude_km,
                latitude_deg: lat - ev.latitude_deg,
            });
        }
        Ok(flybys)
    }
}
