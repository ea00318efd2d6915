//! The uplink builder: its timeline obeys the rules, its sensitivity rows
//! are the derivatives of the nonlinear targets (finite differences of
//! full-model propagations), its STMs are consistent, and the plan it
//! writes is one the flight code accepts.

use guidance_core::plan::{Plan, RowKind};
use guidance_core::Epoch;
use sim_host::physics::dynamics::Dynamics;
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris, DAY_S};
use sim_host::physics::propagate::{ApproachSpec, Maneuver, Propagator};
use sim_host::tour::nominal::Nominal;
use sim_host::tour::uplink::{build_plan, timeline, BeforeCa, Law, NominalFlow, Target, UplinkSettings};

fn nominal() -> Nominal {
    sim_host::tour::nominal::builtin().unwrap()
}

#[test]
fn timeline_obeys_the_rules() {
    let n = nominal();
    let s = UplinkSettings::default();
    let t = timeline(&n, &s);
    // 5G5 is two days after the start: nothing before it; one TCM before
    // each later flyby; nothing after 8C1 (its OD would start after the end).
    assert_eq!(t.iter().map(|o| o.before.as_str()).collect::<Vec<_>>(), ["6E1", "7E2", "8C1"]);
    for o in &t {
        let ca = n.events.iter().find(|e| e.label == o.before).unwrap().epoch.0;
        let prev_ca = n.events.iter().rev().find(|e| e.epoch.0 < o.tcm.0).unwrap().epoch.0;
        assert!((ca - o.tcm.0 - 3.0 * DAY_S).abs() < 1e-6, "last TCM 3 d before C/A");
        assert!((o.tcm.0 - o.od_end.0 - 2.0 * DAY_S).abs() < 1e-6, "2-d cut-off");
        assert!(o.od_start.0 >= prev_ca + 5.0 * DAY_S - 1e-6, "OD starts 5 d after the previous C/A");
        assert!(o.od_end.0 - o.od_start.0 >= 1.0 * DAY_S, "arc of at least a day");
    }
    // A shorter duty cycle gives more opportunities, still by the rules.
    let dense = timeline(&n, &UplinkSettings { cycle_days: 2.0, ..UplinkSettings::default() });
    assert!(dense.len() > t.len());
}

#[test]
fn early_tcms_and_the_od_end_variant_follow_their_rules() {
    let n = nominal();
    let ca = |l: &str| n.events.iter().find(|e| e.label == l).unwrap().epoch.0;
    let early = UplinkSettings { early_tcm: true, min_arc_days: 0.5, ..UplinkSettings::default() };
    let t = timeline(&n, &early);
    // A TCM as soon as a half-day arc opened 5 d after 5G5 and 6E1 closes
    // (C/A + 5 + 0.5 + 2 d); none after 7E2, where it would come within
    // 2.5 d of the one 3 d before 8C1.
    assert_eq!(t.iter().map(|o| o.before.as_str()).collect::<Vec<_>>(), ["6E1", "6E1", "7E2", "7E2", "8C1"]);
    for (o, prev) in [(&t[0], "5G5"), (&t[2], "6E1")] {
        assert!((o.tcm.0 - ca(prev) - 7.5 * DAY_S).abs() < 1e-6);
        assert!((o.od_start.0 - ca(prev) - 5.0 * DAY_S).abs() < 1e-6);
    }
    for w in t.windows(2) {
        assert!(w[1].tcm.0 - w[0].tcm.0 >= 2.5 * DAY_S - 1e-6);
    }
    // The text's variant: the last cut-off 3 d before C/A, its TCM 1 d before.
    let od_end = UplinkSettings { before_ca: BeforeCa::OdEnd, ..UplinkSettings::default() };
    for o in timeline(&n, &od_end) {
        assert!((ca(&o.before) - o.od_end.0 - 3.0 * DAY_S).abs() < 1e-6);
        assert!((ca(&o.before) - o.tcm.0 - DAY_S).abs() < 1e-6);
    }
}

#[test]
fn the_targets_choose_the_rows_and_an_unknown_event_is_refused() {
    let n = nominal();
    let eph = AnalyticEphemeris;
    let only = |t: &[&str]| UplinkSettings { targets: Some(t.iter().map(|s| s.parse().unwrap()).collect()), ..UplinkSettings::default() };
    let (plan, _) = build_plan(&n, &eph, Law::Tg, &only(&["7E2.altitude", "7E2.latitude"])).unwrap();
    // A trigger, the altitude and the latitude, all of 7E2 (event 2).
    assert_eq!(
        plan.rows.iter().map(|r| (r.event, r.kind)).collect::<Vec<_>>(),
        [(2, RowKind::Trigger), (2, RowKind::Altitude), (2, RowKind::Latitude)]
    );
    let err = build_plan(&n, &eph, Law::Tg, &only(&["9G9.altitude"])).unwrap_err().to_string();
    assert!(err.contains("9G9") && err.contains("5G5, 6E1, 7E2, 8C1"), "{err}");
    assert!("6E1.longitude".parse::<Target>().is_err());
}

#[test]
fn plans_validate_and_round_trip_through_the_uplink_frame() {
    let n = nominal();
    let eph = AnalyticEphemeris;
    for law in [Law::Tg, Law::Dg] {
        let (plan, _) = build_plan(&n, &eph, law, &UplinkSettings { target_end_state: true, ..UplinkSettings::default() }).unwrap();
        plan.validate().unwrap();
        let mut buf = vec![0u8; 1 << 17];
        let frame = plan.encode(&mut buf).unwrap();
        assert_eq!(Plan::decode(frame).unwrap(), plan);
        assert_eq!(plan.rows.len(), 4 * 2 + 1 + 6);
    }
}

/// Every TG row against finite differences of the nonlinear target at the
/// next flyby after each TCM: the C/A altitude (at the located C/A; its
/// derivative equals the fixed-epoch one since d alt/dt = 0 there) and the
/// trigger g at the nominal C/A epoch, for ±1 mm/s at the TCM. The
/// perturbation moves the flyby ≈ 0.3 km: truncation (0.3/2000)² ≈ 2e-8,
/// integrator noise ~1e-6 km over 0.3 km ≈ 3e-6; 1e-4 relative bounds both.
#[test]
fn sensitivity_rows_are_derivatives_of_the_targets() {
    let n = nominal();
    let eph = AnalyticEphemeris;
    let (plan, _) = build_plan(&n, &eph, Law::Tg, &UplinkSettings::default()).unwrap();
    let flow = NominalFlow::new(&n, &eph).unwrap();
    let prop = Propagator { dynamics: Dynamics::new(&eph, n.forces), tol: n.tolerances };
    for (j, slot) in plan.tcms.iter().enumerate() {
        let (x_j, _) = flow.flow(n.spec.start, slot.epoch).unwrap();
        let e = plan.events.iter().position(|e| e.epoch.0 > slot.epoch.0).unwrap();
        let ev = &plan.events[e];
        let body = n.events[e].body;
        let mans: Vec<Maneuver> = n.maneuvers.iter().copied().filter(|m| m.epoch.0 > slot.epoch.0 && m.epoch.0 < ev.epoch.0).collect();
        let fly = |k: usize, dv: f64| {
            let mut x = x_j;
            x[3 + k] += dv;
            let tr = prop
                .propagate(
                    slot.epoch,
                    &x,
                    &[ev.epoch, Epoch(ev.epoch.0 + 3600.0)],
                    &mans,
                    &[ApproachSpec { body, max_distance_km: 2e4 }],
                    false,
                )
                .unwrap();
            let ca = tr.approaches.last().unwrap().relative();
            let alt = (ca[0] * ca[0] + ca[1] * ca[1] + ca[2] * ca[2]).sqrt();
            let b = eph.state(body, ev.epoch).unwrap();
            let s = tr.samples[0].state;
            let g: f64 = (0..3).map(|i| (s[i] - b[i]) * (s[3 + i] - b[3 + i])).sum();
            (alt, g)
        };
        let h = 1e-6;
        for k in 0..3 {
            let ((ap, gp), (am, gm)) = (fly(k, h), fly(k, -h));
            let (d_alt, d_g) = ((ap - am) / (2.0 * h), (gp - gm) / (2.0 * h));
            for row in plan.rows.iter().filter(|r| usize::from(r.event) == e) {
                let (fd, name) = match row.kind {
                    RowKind::Altitude => (d_alt, "altitude"),
                    RowKind::Trigger => (d_g, "trigger"),
                    _ => continue,
                };
                let ours = row.sens[j][3 + k];
                assert!((ours - fd).abs() <= 1e-4 * fd.abs().max(ours.abs()), "TCM {j} → {} {name} ∂/∂v{k}: {ours} vs {fd}", ev.label);
            }
        }
    }
}

/// The DG STM of each TCM equals the chain nodes' STMs composed over the
/// same span (two routes through the leg-wise nominal), and the chain
/// states follow the nominal's flybys.
#[test]
fn dg_stms_equal_the_composed_chain() {
    let n = nominal();
    let eph = AnalyticEphemeris;
    let (plan, _) = build_plan(&n, &eph, Law::Dg, &UplinkSettings::default()).unwrap();
    for (k, slot) in plan.tcms.iter().enumerate() {
        let Some(next) = plan.tcms.get(k + 1) else { continue };
        let a = plan.node_at(slot.epoch).unwrap();
        let b = plan.node_at(next.epoch).unwrap();
        let mut phi = guidance_core::Stm::IDENTITY;
        for node in &plan.nodes[a + 1..=b] {
            phi = guidance_core::Stm(core::array::from_fn(|i| {
                core::array::from_fn(|j| (0..6).map(|m| node.stm.0[i][m] * phi.0[m][j]).sum())
            }));
        }
        for i in 0..6 {
            for j in 0..6 {
                let scale = (0..6).map(|m| slot.dg_stm.0[i][m].abs()).fold(0.0, f64::max);
                assert!(
                    (phi.0[i][j] - slot.dg_stm.0[i][j]).abs() <= 1e-6 * scale,
                    "TCM {k}: Φ[{i}][{j}] {} vs {}",
                    phi.0[i][j],
                    slot.dg_stm.0[i][j]
                );
            }
        }
    }
}

/// `uplink --scenario` writes the plan the scenario's campaign flies: the
/// reference campaign's five TCMs, its plan frame byte for byte (the plain
/// `uplink` builds the default three-TCM timeline on the stored nominal).
#[test]
fn uplink_with_a_scenario_writes_the_campaigns_plan() {
    use sim_host::campaign::scenario::Scenario;
    use sim_host::campaign::Campaign;
    let dir = std::env::temp_dir().join(format!("sim-host-uplink-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (json, frame) = (dir.join("plan.json"), dir.join("plan.gcpl"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args(["uplink", "--law", "tg", "--scenario", "reference", "--out"])
        .arg(&json)
        .arg("--frame")
        .arg(&frame)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let c = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap();
    let plan = c.plan(Law::Tg).unwrap();
    let mut buf = vec![0u8; 1 << 17];
    assert_eq!(std::fs::read(&frame).unwrap(), plan.encode(&mut buf).unwrap());
    assert_eq!(plan.tcms.len(), c.manifest.timeline.len());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().filter(|l| l.starts_with(char::is_numeric)).count(), plan.tcms.len(), "{text}");
    // It takes the nominal and navigation from the scenario alone.
    let clash = std::process::Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args(["uplink", "--law", "tg", "--scenario", "reference", "--onboard"])
        .output()
        .unwrap();
    assert!(!clash.status.success() && String::from_utf8_lossy(&clash.stderr).contains("cannot be used with"));
    let _ = std::fs::remove_dir_all(dir);
}
