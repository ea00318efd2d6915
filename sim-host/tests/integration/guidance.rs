//! The ground's guidance iteration (docs/METHODS.md §7) on dispersed states of
//! the reference timeline: each pass cuts the reference's miss by orders
//! of magnitude until the integrator's floor, the executive computes the
//! ground's command from the uplinked update bit for bit, and the command
//! flown in the full model meets what the nominal-linearised one misses.

use guidance_core::exec::{Executive, Input, NavFix};
use guidance_core::plan::Plan;
use guidance_core::DeltaV;
use sim_host::campaign::scenario::Scenario;
use sim_host::ground::guidance::{GuidanceGround, Iterated, TgSolve};
use sim_host::links::{FlightLink, InProcess};
use sim_host::physics::body::Body;
use sim_host::physics::dynamics::Dynamics;
use sim_host::physics::ephemeris::AnalyticEphemeris;
use sim_host::physics::propagate::{ApproachSpec, Maneuver, Propagator};
use sim_host::tour::nominal::Nominal;
use sim_host::tour::uplink::{build_plan, Law, NominalFlow};

struct Case {
    n: Nominal,
    plan: Plan,
    end: [f64; 6],
}

fn case(law: Law) -> Case {
    case_with(law, &Scenario::reference())
}

/// The case of `scenario`'s plan.
fn case_with(law: Law, scenario: &Scenario) -> Case {
    let n = sim_host::tour::nominal::builtin().unwrap();
    let eph = AnalyticEphemeris;
    let (plan, _) = build_plan(&n, &eph, law, &scenario.uplink().unwrap()).unwrap();
    let end = NominalFlow::new(&n, &eph).unwrap().states(&[n.spec.end]).unwrap()[0];
    Case { n, plan, end }
}

impl Case {
    fn prop(&self) -> Propagator<'static> {
        Propagator { dynamics: Dynamics::new(&AnalyticEphemeris, self.n.forces), tol: self.n.tolerances }
    }

    /// The ground's update for TCM `k` from the deviation `dx` at its
    /// cut-off, by the passes (TG by single shooting).
    fn iterate(&self, k: usize, dx: &[f64; 6], passes: u32) -> Iterated {
        self.solve(k, dx, passes, TgSolve::Single)
    }

    /// The same with TG solved by `solve`.
    fn solve(&self, k: usize, dx: &[f64; 6], passes: u32, solve: TgSolve) -> Iterated {
        let prop = self.prop();
        let ground = GuidanceGround {
            prop: &prop,
            plan: &self.plan,
            plan_id: self.plan.id(),
            flybys: &self.n.events,
            maneuvers: &self.n.maneuvers,
            end_state: self.end,
            tg_solve: solve,
        };
        let cut = self.plan.node_at(self.plan.tcms[k].od_end).unwrap();
        ground.iterate(k, cut, dx, passes, None).unwrap()
    }

    /// The executive's command for TCM `k` from the fix `dx`, after zero
    /// fixes at the earlier cut-offs, with `update` uplinked or not.
    fn executive(&self, k: usize, dx: &[f64; 6], update: Option<&Iterated>) -> DeltaV {
        let mut link = InProcess(Executive::new(self.plan.clone()).unwrap());
        let var = [1.0, 16.0, 16.0, 1e-12, 16e-12, 16e-12];
        for j in 0..k {
            let slot = &self.plan.tcms[j];
            link.step(slot.od_end, &Input::Fix(NavFix { epoch: slot.od_end, dx: [0.0; 6], var })).unwrap();
        }
        if let Some(u) = update {
            link.update_guidance(&u.update).unwrap();
        }
        let slot = &self.plan.tcms[k];
        link.step(slot.od_end, &Input::Fix(NavFix { epoch: slot.od_end, dx: *dx, var })).unwrap().command.unwrap().dv
    }

    /// Fly from the cut-off of TCM `k` (nominal + `dx`) with `dv` at the
    /// TCM (and the nominal EU1) to `to`; the state there and the
    /// approaches to `body` on the way.
    fn fly(
        &self,
        k: usize,
        dx: &[f64; 6],
        dv: DeltaV,
        to: guidance_core::Epoch,
        body: Body,
    ) -> ([f64; 6], Vec<sim_host::physics::propagate::Approach>) {
        let slot = &self.plan.tcms[k];
        let nom = self.plan.nodes[self.plan.node_at(slot.od_end).unwrap()].nominal;
        let x: [f64; 6] = core::array::from_fn(|i| nom[i] + dx[i]);
        let mut mans = vec![Maneuver { epoch: slot.epoch, dv_kms: dv.0 }];
        mans.extend(self.n.maneuvers.iter().copied().filter(|m| m.epoch.0 > slot.od_end.0 && m.epoch.0 <= to.0));
        let spec = [ApproachSpec { body, max_distance_km: 2e5 }];
        let tr = self.prop().propagate(slot.od_end, &x, &[to], &mans, &spec, false).unwrap();
        (tr.samples[0].state, tr.approaches)
    }

    /// Fly the planned `sequence` (from TCM `k` on, with the nominal's
    /// maneuvers) from the cut-off of TCM `k` (nominal + `dx`) to the end:
    /// per flyby after TCM `k`, its label, altitude error (km) and C/A
    /// epoch less the nominal's (s).
    fn flown_flybys(&self, k: usize, dx: &[f64; 6], sequence: &[DeltaV]) -> Vec<(String, f64, f64)> {
        let slot = &self.plan.tcms[k];
        let nom = self.plan.nodes[self.plan.node_at(slot.od_end).unwrap()].nominal;
        let x: [f64; 6] = core::array::from_fn(|i| nom[i] + dx[i]);
        let mut mans: Vec<Maneuver> =
            sequence.iter().zip(&self.plan.tcms[k..]).map(|(dv, s)| Maneuver { epoch: s.epoch, dv_kms: dv.0 }).collect();
        mans.extend(self.n.maneuvers.iter().copied());
        let specs: Vec<ApproachSpec> = self.n.events.iter().map(|e| ApproachSpec { body: e.body, max_distance_km: 2e5 }).collect();
        let tr = self.prop().propagate(slot.od_end, &x, &[self.n.spec.end], &mans, &specs, false).unwrap();
        let mut errors = Vec::new();
        for ev in self.n.events.iter().filter(|e| e.epoch.0 > slot.epoch.0) {
            let ca = tr
                .approaches
                .iter()
                .filter(|a| a.body == ev.body)
                .min_by(|a, b| (a.epoch.0 - ev.epoch.0).abs().total_cmp(&(b.epoch.0 - ev.epoch.0).abs()))
                .unwrap_or_else(|| panic!("{} not found", ev.label));
            let r = ca.relative();
            let alt = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt() - ev.body.radius_km() - ev.altitude_km;
            errors.push((ev.label.clone(), alt, ca.epoch.0 - ev.epoch.0));
        }
        errors
    }
}

/// Each pass cuts the miss by ≥ 100× until it is below `floor`.
fn assert_converges(misses: &[f64], floor: f64) {
    assert!(misses.len() >= 2, "{misses:?}");
    for w in misses.windows(2) {
        assert!(w[1] <= w[0] / 100.0 || w[1] < floor, "misses {misses:?}: not 100× per pass above {floor}");
    }
    assert!(*misses.last().unwrap() < floor, "misses {misses:?} end above {floor}");
}

/// DG at TCM 1 (before 6E1, the next guidance epoch is TCM 2 with no
/// flyby between) from a post-5G5 dispersion of 1 000 km and 11 m/s.
#[test]
fn differential_guidance_converges_to_the_nominal_position_and_the_executive_agrees() {
    let c = case(Law::Dg);
    let dx = [800.0, -600.0, 400.0, 8e-3, -5e-3, 6e-3];
    let it = c.iterate(0, &dx, 4);
    println!("DG TCM 1, position miss at TCM 2 after each pass, km: {:?}", it.misses);
    // The floor: the integrator's reproducibility over 3 days, 1e-6 km
    // measured; 1e-4 km leaves two decades.
    assert_converges(&it.misses, 1e-4);
    let ex = c.executive(0, &dx, Some(&it));
    assert_eq!(ex.0.map(f64::to_bits), it.command.0.map(f64::to_bits), "the executive's command is the ground's");
    let nominal = c.executive(0, &dx, None);
    let t2 = c.plan.tcms[1].epoch;
    let target = c.plan.nodes[c.plan.node_at(t2).unwrap()].nominal;
    let miss = |dv| {
        let (x, _) = c.fly(0, &dx, dv, t2, Body::Europa);
        (0..3).map(|i| (x[i] - target[i]).powi(2)).sum::<f64>().sqrt()
    };
    let (m_rec, m_nom) = (miss(it.command), miss(nominal));
    println!("position miss at TCM 2: re-centred {m_rec:.3e} km, nominal-linearised {m_nom:.3e} km");
    assert!(m_rec < 1e-3, "{m_rec} km");
    assert!(m_nom > 1e3 * m_rec && m_nom > 1.0, "the nominal-linearised law misses by {m_nom} km");
}

/// TG at TCM 5 (3 days before 8C1, its only flyby ahead) from 50 km and
/// 2.7 m/s off the nominal at the cut-off.
#[test]
fn target_guidance_converges_to_the_targets_in_the_full_model_and_the_executive_agrees() {
    let c = case(Law::Tg);
    let k = 4;
    let dx = [40.0, -30.0, 20.0, 2e-3, -1e-3, 1.5e-3];
    let it = c.iterate(k, &dx, 5);
    println!("TG TCM 5, largest weighted miss after each pass: {:?}", it.misses);
    // A thousandth of a row tolerance (1 m of altitude, 0.016 km²/s of
    // trigger) stops the passes (CONVERGED); every pass before cut the
    // miss by ≥ 100×.
    assert_converges(&it.misses, 1e-3);
    let ex = c.executive(k, &dx, Some(&it));
    assert_eq!(ex.0.map(f64::to_bits), it.command.0.map(f64::to_bits), "the executive's command is the ground's");
    let nominal = c.executive(k, &dx, None);
    let ev = c.n.events.iter().find(|e| e.label == "8C1").unwrap();
    let errors = |dv| {
        let (_, cas) = c.fly(k, &dx, dv, c.n.spec.end, Body::Callisto);
        let ca = cas.iter().min_by(|a, b| (a.epoch.0 - ev.epoch.0).abs().total_cmp(&(b.epoch.0 - ev.epoch.0).abs())).unwrap();
        let r = ca.relative();
        let alt = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt() - Body::Callisto.radius_km() - ev.altitude_km;
        (alt, ca.epoch.0 - ev.epoch.0)
    };
    let ((alt_rec, dt_rec), (alt_nom, dt_nom)) = (errors(it.command), errors(nominal));
    println!("8C1: re-centred {alt_rec:.3e} km, {dt_rec:.3e} s; nominal-linearised {alt_nom:.3e} km, {dt_nom:.3e} s");
    // Altitude to 10 m and the C/A to 0.1 s of its nominal epoch (the
    // trigger row); the nominal-linearised law misses both by far more.
    assert!(alt_rec.abs() < 1e-2 && dt_rec.abs() < 0.1, "{alt_rec} km, {dt_rec} s");
    assert!(alt_nom.abs() > 1.0, "nominal-linearised 8C1 error {alt_nom} km");
}

/// Where the single-shooting passes converge (TCM 5, one flyby ahead),
/// multiple shooting reaches the same command: both are fixed points of
/// the minimum-norm Gauss–Newton step, each stopped once its impulse steps
/// fall below about a centimetre per second (`shooting::STEP_KMS`); the
/// executive computes the multiple-shooting command bit for bit.
#[test]
fn multiple_shooting_meets_the_single_shooting_command_where_both_converge() {
    let c = case(Law::Tg);
    let k = 4;
    let dx = [40.0, -30.0, 20.0, 2e-3, -1e-3, 1.5e-3];
    let single = c.solve(k, &dx, 8, TgSolve::Single);
    let multiple = c.solve(k, &dx, 8, TgSolve::Multiple);
    println!(
        "TCM 5: single {:?} ({} passes), multiple {:?} ({} iterations, {} stages)",
        single.command.0,
        single.misses.len(),
        multiple.command.0,
        multiple.misses.len(),
        multiple.stages
    );
    let diff = (0..3).map(|i| (single.command.0[i] - multiple.command.0[i]).powi(2)).sum::<f64>().sqrt();
    assert!(diff < 2.0 * sim_host::ground::shooting::STEP_KMS, "commands differ by {diff} km/s");
    assert_eq!(multiple.stages, 1, "one flyby ahead converges directly");
    let ex = c.executive(k, &dx, Some(&multiple));
    assert_eq!(ex.0.map(f64::to_bits), multiple.command.0.map(f64::to_bits), "the executive's command is the ground's");
}

/// TG at TCM 1 (after 5G5, with 6E1, 7E2 and 8C1 ahead) from 300 km and
/// 3 m/s off the nominal: multiple shooting converges, the executive
/// computes its command bit for bit, and the whole planned sequence flown
/// from the same state in the full model (perfect knowledge, every impulse
/// executed) meets each flyby ahead. Measured: 6E1 to 2·10⁻⁷ km, 7E2 to
/// 0.1 m, 8C1 to 0.2 km. Tolerances: 6E1 to 10 m and 1 s (the solve's
/// 10⁻² of a tolerance); 7E2 and 8C1 lie behind one and two more flybys,
/// each multiplying the stopping rule's residual and the integrator's by
/// 10³–10⁴ (one propagation of the nominal itself misses 8C1 by 20 km):
/// 7E2 to 50 m, 8C1 to 5 km.
#[test]
fn multiple_shooting_converges_through_three_flybys_and_the_sequence_meets_them() {
    let c = case(Law::Tg);
    let k = 0;
    let dx = [240.0, -150.0, 120.0, 2.4e-3, -1.5e-3, 1.0e-3];
    let multiple = c.solve(k, &dx, 8, TgSolve::Multiple);
    println!("TCM 1: {} iterations, {} stages, misses {:?}", multiple.misses.len(), multiple.stages, multiple.misses);
    assert!(multiple.misses.last().is_some_and(|m| *m < 1.0), "{:?}", multiple.misses);
    let ex = c.executive(k, &dx, Some(&multiple));
    assert_eq!(ex.0.map(f64::to_bits), multiple.command.0.map(f64::to_bits), "the executive's command is the ground's");
    let errors = c.flown_flybys(k, &dx, &multiple.sequence);
    println!("flown sequence, altitude error km and C/A epoch error s per flyby: {errors:?}");
    let (label, alt, dt) = &errors[0];
    assert!(alt.abs() < 1e-2 && dt.abs() < 1.0, "{label}: {alt} km, {dt} s");
    assert_eq!(errors.len(), 3, "6E1, 7E2 and 8C1 found");
    assert!(errors[1].1.abs() < 5e-2, "7E2: {} km", errors[1].1);
    assert!(errors[2].1.abs() < 5.0, "8C1: {} km", errors[2].1);
}

/// Sample 51 of the reference campaign falls back to the plan's rows at
/// TCM 2 with the single-shooting passes (pass 5 diverges); multiple
/// shooting re-centres every TCM of it.
#[test]
fn reference_sample_51_falls_back_with_single_shooting_and_converges_with_multiple() {
    use guidance_core::exec::Executive;
    use sim_host::campaign::store::GuidanceColumns;
    use sim_host::campaign::Campaign;
    const SAMPLE: u64 = 51;
    let fly = |solve: TgSolve| {
        let mut sc = Scenario::reference();
        sc.laws = vec![Law::Tg];
        sc.samples = SAMPLE + 1;
        sc.guidance.tg_solve = solve;
        let c = Campaign::new(sc).unwrap();
        let mut links: Vec<Box<dyn FlightLink>> = vec![Box::new(InProcess(Executive::new(c.plan(Law::Tg).unwrap().clone()).unwrap()))];
        c.fly(&mut links, SAMPLE).unwrap().remove(0)
    };
    let single = fly(TgSolve::Single);
    let multiple = fly(TgSolve::Multiple);
    println!("sample {SAMPLE} modes: single {:?} ({}), multiple {:?}", single.guidance.mode, single.guidance.notes, multiple.guidance.mode);
    assert_eq!(single.guidance.mode[1], GuidanceColumns::FELL_BACK, "{}", single.guidance.notes);
    assert!(
        multiple.guidance.mode.iter().all(|&m| m == GuidanceColumns::RECENTRED),
        "{:?}: {}",
        multiple.guidance.mode,
        multiple.guidance.notes
    );
    println!("sample {SAMPLE} total Δv: single {:.3} m/s, multiple {:.3} m/s", single.total_dv_mps, multiple.total_dv_mps);
}

/// With a target horizon of two events and with the end state targeted,
/// multiple shooting converges at TCM 1 from 300 km and 3 m/s off, its
/// update holds exactly the rows the plan's horizon leaves (6E1 and 7E2:
/// 5; with the end state: the 7 flyby rows and 6 state rows), and the
/// executive computes the ground's command bit for bit.
#[test]
fn horizon_and_end_state_plans_converge_and_the_executive_agrees() {
    let dx = [240.0, -150.0, 120.0, 2.4e-3, -1.5e-3, 1.0e-3];
    for (horizon, end_state, rows) in [(2u8, false, 5usize), (0, true, 13)] {
        let mut sc = Scenario::reference();
        sc.guidance.horizon = horizon;
        sc.guidance.end_state = end_state;
        let c = case_with(Law::Tg, &sc);
        assert_eq!(c.plan.horizon, horizon);
        assert_eq!(c.plan.rows_ahead(0).count(), rows);
        let it = c.solve(0, &dx, 8, TgSolve::Multiple);
        println!("horizon {horizon}, end state {end_state}: {} iterations, {} stages, misses {:?}", it.misses.len(), it.stages, it.misses);
        let guidance_core::guidance_update::LawUpdate::Target { rows: update_rows } = &it.update.law else { panic!("a TG update") };
        assert_eq!(update_rows.len(), rows);
        let ex = c.executive(0, &dx, Some(&it));
        assert_eq!(ex.0.map(f64::to_bits), it.command.0.map(f64::to_bits), "the executive's command is the ground's");
    }
}

/// Samples 15, 22 and 83 of the reference campaign stalled by multiple
/// shooting as it was (the plain minimum-norm iteration, rows to 10⁻² of
/// their tolerance): 83 and 22 at TCM 1 on the linear tail (the step
/// falling by 0.79 per iteration until the stage's iterations ran out),
/// 15 at TCM 3. With the split step, Anderson's acceleration and the
/// command's flight as the test, every TCM of them is re-centred.
#[test]
fn samples_that_stalled_on_the_minimum_norm_tail_are_re_centred() {
    use guidance_core::exec::Executive;
    use sim_host::campaign::store::GuidanceColumns;
    use sim_host::campaign::Campaign;
    let mut sc = Scenario::reference();
    sc.laws = vec![Law::Tg];
    sc.samples = 84;
    sc.guidance.tg_solve = TgSolve::Multiple;
    let c = Campaign::new(sc).unwrap();
    for sample in [15, 22, 83] {
        let mut links: Vec<Box<dyn FlightLink>> = vec![Box::new(InProcess(Executive::new(c.plan(Law::Tg).unwrap().clone()).unwrap()))];
        let r = c.fly(&mut links, sample).unwrap().remove(0);
        println!("sample {sample}: {:?}, {:.3} m/s", r.guidance.mode, r.total_dv_mps);
        assert!(
            r.guidance.mode.iter().all(|&m| m == GuidanceColumns::RECENTRED),
            "sample {sample}: {:?}: {}",
            r.guidance.mode,
            r.guidance.notes
        );
    }
}

/// With a horizon of two events, TCM 3's rows bring 8C1 in, which TCM 2's
/// plan never targeted: as an anchor that plan does not converge, and
/// sample 62 fell back to the nominal rows there; anchored on the nominal
/// next, every TCM of it is re-centred.
#[test]
fn a_horizon_s_new_rows_are_anchored_on_the_nominal_where_the_last_plan_fails() {
    use guidance_core::exec::Executive;
    use sim_host::campaign::store::GuidanceColumns;
    use sim_host::campaign::Campaign;
    let mut sc = Scenario::reference();
    sc.laws = vec![Law::Tg];
    sc.samples = 63;
    sc.guidance.tg_solve = TgSolve::Multiple;
    sc.guidance.horizon = 2;
    let c = Campaign::new(sc).unwrap();
    let mut links: Vec<Box<dyn FlightLink>> = vec![Box::new(InProcess(Executive::new(c.plan(Law::Tg).unwrap().clone()).unwrap()))];
    let r = c.fly(&mut links, 62).unwrap().remove(0);
    println!("sample 62, horizon 2: {:?}, {:.3} m/s", r.guidance.mode, r.total_dv_mps);
    assert!(r.guidance.mode.iter().all(|&m| m == GuidanceColumns::RECENTRED), "{:?}: {}", r.guidance.mode, r.guidance.notes);
}

/// With every flyby's C/A free within ±30 min, and within ±1 min (where
/// the free shifts, 66–406 s, cross it), multiple shooting converges at
/// TCM 1 from 300 km and 3 m/s off and the executive computes the ground's
/// command bit for bit. The sequence costs no more than with the
/// C/As fixed: a fixed-time sequence meets the free problem's rows too, so
/// the free minimum of `‖Δv‖` is no larger (within the solve's stopping
/// rule, 1 cm/s per impulse), and for the same reason the narrow window
/// costs no less than the wide one. Flown from the same state in the full model
/// it meets each flyby's altitude (6E1 to 10 m, 7E2 to 50 m, 8C1 to 5 km,
/// as with fixed times) with each C/A inside its window.
#[test]
fn free_target_times_converge_cost_no_more_and_keep_each_ca_in_its_window() {
    let dx = [240.0, -150.0, 120.0, 2.4e-3, -1.5e-3, 1.0e-3];
    let fixed = case(Law::Tg).solve(0, &dx, 8, TgSolve::Multiple);
    let wide = free_times_at_tcm_1(&dx, &fixed, 1800.0);
    let narrow = free_times_at_tcm_1(&dx, &fixed, 60.0);
    // The narrow window's sequences meet the wide one's rows too.
    assert!(wide <= narrow + 1e-5 * (fixed.sequence.len() as f64).sqrt(), "{wide} km/s against {narrow}");
}

/// The free-time solve at TCM 1 with every window `window_s`, checked;
/// its sequence's `‖Δv‖`, km/s.
fn free_times_at_tcm_1(dx: &[f64; 6], fixed: &Iterated, window_s: f64) -> f64 {
    use sim_host::tour::uplink::FreeTimes;
    let mut sc = Scenario::reference();
    sc.guidance.free_time_min = FreeTimes::Every(window_s / 60.0);
    let c = case_with(Law::Tg, &sc);
    assert!(c.plan.events.iter().all(|e| e.kind != guidance_core::plan::EventKind::Flyby || e.free_time_s == window_s));
    let free = c.solve(0, dx, 8, TgSolve::Multiple);
    println!("free times ±{window_s} s: {} iterations, {} stages, misses {:?}", free.misses.len(), free.stages, free.misses);
    assert!(free.stalled.is_none() && free.misses.last().is_some_and(|m| *m < 1.0), "{:?}", free.misses);
    let ex = c.executive(0, dx, Some(&free));
    assert_eq!(ex.0.map(f64::to_bits), free.command.0.map(f64::to_bits), "the executive's command is the ground's");
    let norm = |s: &[DeltaV]| s.iter().flat_map(|d| d.0).map(|v| v * v).sum::<f64>().sqrt();
    println!("‖Δv‖: fixed times {:.4} m/s, free {:.4} m/s", 1e3 * norm(&fixed.sequence), 1e3 * norm(&free.sequence));
    assert!(norm(&free.sequence) <= norm(&fixed.sequence) + 1e-5 * (fixed.sequence.len() as f64).sqrt());
    for ((label, alt, shift), tol_km) in c.flown_flybys(0, dx, &free.sequence).iter().zip([1e-2, 5e-2, 5.0]) {
        println!("{label}: altitude error {alt:.4} km, C/A {shift:+.1} s from the nominal epoch");
        assert!(alt.abs() < tol_km, "{label}: {alt} km");
        assert!(shift.abs() <= window_s + 1.0, "{label}: C/A {shift} s off");
    }
    norm(&free.sequence)
}
