//! The version-independent instance: the call sequence, typed access that
//! changes nothing when refused, resource URIs, and with the filter plan
//! the same command and covariance as the executive itself.

use guidance_executive::abi::path_of_uri;
use guidance_executive::instance::{CallError, Instance, Mode, Snapshot, SnapshotError, Value};
use guidance_executive::variables::{guid, vr, Ty, VARIABLES};
use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::Campaign;
use sim_host::tour::uplink::Law;

/// A resources folder with the reference TG plan, one per test (`tag`).
fn resources(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fmu-resources-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
    let mut buf = vec![0u8; 1 << 17];
    std::fs::write(dir.join("plan.gcpl"), plan.encode(&mut buf).unwrap()).unwrap();
    dir
}

#[test]
fn value_references_are_table_indices_and_names_are_unique() {
    for (k, v) in VARIABLES.iter().enumerate() {
        assert_eq!(vr(v.name) as usize, k);
        assert_eq!(VARIABLES.iter().filter(|w| w.name == v.name).count(), 1, "{}", v.name);
    }
    assert_eq!(guid(), guid());
    assert_eq!(guid().len(), 38);
}

#[test]
fn refused_calls_change_nothing() {
    let dir = resources("refused");
    let mut me = Instance::new("t", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap();
    // Each refusal is of its kind and names what it refused.
    let refused = |r: Result<(), CallError>, sequence: bool, names: &str| match r {
        Err(CallError::Sequence(m)) if sequence && m.contains(names) => {}
        Err(CallError::Argument(m)) if !sequence && m.contains(names) => {}
        other => panic!("expected a {} error naming {names:?}, got {other:?}", if sequence { "sequence" } else { "argument" }),
    };
    // Reading before initialisation, stepping before it: sequence errors.
    refused(me.get(&[vr("status")], Ty::Integer).map(drop), true, "status cannot be read before initialization");
    refused(me.do_step(me.time(), 60.0).map(drop), true, "doStep is not allowed in mode Instantiated");
    me.enter_initialization().unwrap();
    // A wrong type, an output, an unknown reference: refused, and the
    // valid entries of the same call are not applied either.
    let fix = vr("fix.dx");
    let not_real = format!("fix.valid (vr {}) is Boolean, not Real", vr("fix.valid"));
    refused(me.set(&[fix, vr("fix.valid")], vec![Value::Real(5.0), Value::Real(1.0)]), false, &not_real);
    refused(me.set(&[fix, vr("status")], vec![Value::Real(5.0), Value::Integer(3)]), true, "status (Output) cannot be set");
    refused(me.set(&[fix, 999], vec![Value::Real(5.0), Value::Real(1.0)]), false, "value reference 999");
    assert_eq!(me.get(&[fix], Ty::Real).unwrap(), vec![Value::Real(0.0)]);
    me.set(&[vr("law")], vec![Value::Integer(7)]).unwrap();
    assert!(me.exit_initialization().unwrap_err().to_string().contains("law = 7"));
    assert_eq!(me.mode(), Mode::Initialization);
    me.set(&[vr("law")], vec![Value::Integer(2)]).unwrap();
    me.exit_initialization().unwrap();
    // Parameters are fixed now; inputs may still be set.
    refused(me.set(&[vr("gate_nis")], vec![Value::Real(9.0)]), true, "gate_nis (Parameter) cannot be set in mode StepComplete");
    me.set(&[fix], vec![Value::Real(1.0)]).unwrap();
    // A communication point that is not the FMU's time.
    let t = me.time();
    refused(me.do_step(t + 1.0, 60.0).map(drop), false, "is not the FMU's time");
    let _ = std::fs::remove_dir_all(dir);
}

/// A plan uplinked through the `plan` parameter (here the filter
/// campaign's, which the resources do not carry) is the one the instance
/// flies, from setup on (its start epoch is the experiment's); a frame
/// that does not decode is refused with the decoder's reason, and the
/// resource's plan is flown again once the parameter is cleared.
#[test]
fn a_plan_set_as_the_plan_parameter_replaces_plan_files() {
    use sim_host::campaign::scenario::NavMode;
    let dir = resources("plan-parameter");
    let carried = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
    let other =
        Campaign::new(Scenario { samples: 1, nav: NavMode::Filter, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
    assert_ne!(carried, other);
    let mut buf = vec![0u8; 1 << 17];
    let frame = other.encode(&mut buf).unwrap().to_vec();
    let mut me = Instance::new("t", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap();
    assert_eq!(me.plan_start(), carried.start.0);
    me.set(&[vr("plan")], vec![Value::Binary(frame.clone())]).unwrap();
    me.setup(other.start.0).unwrap();
    assert_eq!((me.plan_start(), me.plan_end()), (other.start.0, other.end.0));
    me.enter_initialization().unwrap();
    me.exit_initialization().unwrap();
    // Corrupt: refused by name, as a plan error, in a fresh instance.
    let mut bad = Instance::new("t", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap();
    let mut broken = frame.clone();
    broken[frame.len() / 2] ^= 0xff;
    bad.set(&[vr("plan")], vec![Value::Binary(broken)]).unwrap();
    match bad.setup(carried.start.0) {
        Err(CallError::Plan(m)) => assert!(m.starts_with("plan: "), "{m}"),
        other => panic!("a corrupt plan frame was taken: {other:?}"),
    }
    // Cleared: plan_file's plan again.
    bad.set(&[vr("plan")], vec![Value::Binary(Vec::new())]).unwrap();
    bad.setup(carried.start.0).unwrap();
    assert_eq!(bad.plan_start(), carried.start.0);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn resource_uris_decode_to_paths() {
    assert_eq!(path_of_uri("file:///tmp/a%20b/resources").unwrap(), std::path::PathBuf::from("/tmp/a b/resources"));
    assert_eq!(path_of_uri("file:/tmp/x").unwrap(), std::path::PathBuf::from("/tmp/x"));
    assert_eq!(path_of_uri("file://localhost/tmp/x").unwrap(), std::path::PathBuf::from("/tmp/x"));
    assert!(path_of_uri("http://example.org/x").is_none());
}

#[test]
fn with_the_filter_plan_every_measurement_counts_and_the_cutoff_step_closes_the_arc() {
    use guidance_core::exec::{Executive, Input};
    use guidance_core::od::{Measurement, Observable, Observer};
    use sim_host::campaign::scenario::NavMode;
    // The plan `cargo fmu` packs as plan-filter.gcpl.
    let c = Campaign::new(Scenario { samples: 1, nav: NavMode::Filter, ..Scenario::reference() }).unwrap();
    let plan = c.plan(Law::Tg).unwrap().clone();
    let dir = std::env::temp_dir().join(format!("fmu-resources-filter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut buf = vec![0u8; 1 << 17];
    std::fs::write(dir.join("plan-filter.gcpl"), plan.encode(&mut buf).unwrap()).unwrap();
    let ground = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
    std::fs::write(dir.join("plan.gcpl"), ground.encode(&mut buf).unwrap()).unwrap();
    let mut me = Instance::new("t", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap();
    me.enter_initialization().unwrap();
    me.set(&[vr("plan_file")], vec![Value::String("plan-filter.gcpl".into())]).unwrap();
    me.exit_initialization().unwrap();
    // A range and a range rate at the arc's first node, 0.1 σ off the
    // nominal's values, from an observer 6e8 km away.
    let arc = plan.tcms[0];
    let node = plan.nodes.iter().find(|n| n.epoch.0 >= arc.od_start.0).unwrap();
    let obs = Observer { r: [5e8, 3e8, 1e8], v: [10.0, 25.0, 11.0] };
    let made: Vec<Measurement> = [(Observable::Range, 0.13), (Observable::RangeRate, 2e-7)]
        .map(|(kind, sigma)| {
            let (h, _) = kind.model(&node.nominal, &obs).unwrap();
            Measurement { epoch: node.epoch, kind, value: h + 0.1 * sigma, sigma, observer: obs }
        })
        .to_vec();
    let mut exec = Executive::new(plan.clone()).unwrap();
    let deliver = |me: &mut Instance| {
        for m in &made {
            let kind = if m.kind == Observable::Range { 1 } else { 2 };
            let o = m.observer;
            let reals = [m.epoch.0, m.value, m.sigma, o.r[0], o.r[1], o.r[2], o.v[0], o.v[1], o.v[2]];
            let names = [
                "meas.epoch",
                "meas.value",
                "meas.sigma",
                "meas.obs_x",
                "meas.obs_y",
                "meas.obs_z",
                "meas.obs_vx",
                "meas.obs_vy",
                "meas.obs_vz",
            ];
            me.set(&names.map(vr), reals.iter().map(|v| Value::Real(*v)).collect()).unwrap();
            me.set(&[vr("meas.type"), vr("meas.valid")], vec![Value::Integer(kind), Value::Boolean(true)]).unwrap();
            me.do_step(me.time(), m.epoch.0 - me.time()).unwrap();
        }
        me.set(&[vr("meas.valid")], vec![Value::Boolean(false)]).unwrap();
    };
    deliver(&mut me);
    for m in &made {
        exec.step(m.epoch, &Input::Measurement(*m)).unwrap();
    }
    // Both measurements were used (they share their epoch).
    assert_eq!(me.get(&[vr("count.measurements_used")], Ty::Integer).unwrap(), vec![Value::Integer(2)]);
    // The step that ends on the cut-off closes the arc and commands TCM 1.
    me.do_step(me.time(), arc.od_end.0 - me.time()).unwrap();
    let want = exec.step(arc.od_end, &Input::Tick).unwrap();
    let cmd = want.command.unwrap();
    assert_eq!(me.get(&[vr("cmd.valid")], Ty::Boolean).unwrap(), vec![Value::Boolean(true)]);
    let dv = me.get(&["cmd.dv_x_kms", "cmd.dv_y_kms", "cmd.dv_z_kms"].map(vr), Ty::Real).unwrap();
    assert_eq!(dv, cmd.dv.0.map(Value::Real).to_vec());
    // The covariance outputs are the executive's, upper triangle by rows.
    let names: Vec<String> = (0..6).flat_map(|i| (i..6).map(move |j| format!("est.P{}{}", i + 1, j + 1))).collect();
    let p = me.get(&names.iter().map(|n| vr(n)).collect::<Vec<_>>(), Ty::Real).unwrap();
    let want_p: Vec<Value> = (0..6).flat_map(|i| (i..6).map(move |j| (i, j))).map(|(i, j)| Value::Real(want.estimate.p[i][j])).collect();
    assert_eq!(p, want_p);
    // One step from the last measurement to a day past the TCM's epoch
    // closes the arc at its cut-off all the same: the same command.
    let mut late = Instance::new("u", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap();
    late.enter_initialization().unwrap();
    late.set(&[vr("plan_file")], vec![Value::String("plan-filter.gcpl".into())]).unwrap();
    late.exit_initialization().unwrap();
    deliver(&mut late);
    late.do_step(late.time(), arc.epoch.0 + 86400.0 - late.time()).unwrap();
    assert_eq!(late.get(&[vr("cmd.valid")], Ty::Boolean).unwrap(), vec![Value::Boolean(true)]);
    assert_eq!(late.get(&["cmd.dv_x_kms", "cmd.dv_y_kms", "cmd.dv_z_kms"].map(vr), Ty::Real).unwrap(), dv);
    let _ = std::fs::remove_dir_all(dir);
}

/// With ground fixes no step of the master loses a TCM: a fix delivered
/// with a step that ends on the TCM's epoch or after it, a fix that comes
/// after the epoch, and an arc whose fix never comes, each against the
/// in-process executive; a command stays out until the master reaches its
/// epoch; what is late is logged as a warning.
#[test]
fn no_step_of_the_master_loses_a_tcm() {
    use guidance_core::exec::{status, Executive, Input, NavFix};
    let dir = resources("burns");
    let plan = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
    let (s0, s1) = (plan.tcms[0], plan.tcms[1]);
    let fix = |epoch| NavFix { epoch, dx: [150.0, -60.0, 25.0, 2e-4, -1e-4, 5e-5], var: [16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11] };
    let in_process = |fixes: &[NavFix]| {
        let mut exec = Executive::new(plan.clone()).unwrap();
        let mut last = None;
        for f in fixes {
            if exec.next_cutoff() != Some(f.epoch) {
                exec.step(exec.next_cutoff().unwrap(), &Input::Tick).unwrap();
            }
            last = exec.step(f.epoch, &Input::Fix(*f)).unwrap().command;
        }
        last.unwrap()
    };
    let log = std::rc::Rc::new(std::cell::RefCell::new(Vec::<String>::new()));
    let fresh = || {
        log.borrow_mut().clear();
        let sink = log.clone();
        let mut me = Instance::new("t", &dir, std::rc::Rc::new(move |_, _, m: &str| sink.borrow_mut().push(m.to_string()))).unwrap();
        me.enter_initialization().unwrap();
        me.exit_initialization().unwrap();
        me
    };
    let set_fix = |me: &mut Instance, f: &NavFix| {
        let names: Vec<u32> = (0..13).map(|k| vr("fix.epoch") + k).collect();
        me.set(&names, [f.epoch.0].into_iter().chain(f.dx).chain(f.var).map(Value::Real).collect()).unwrap();
        me.set(&[vr("fix.valid")], vec![Value::Boolean(true)]).unwrap();
    };
    let command = |me: &Instance| {
        let valid = me.get(&[vr("cmd.valid")], Ty::Boolean).unwrap() == vec![Value::Boolean(true)];
        let v = me.get(&["cmd.epoch", "cmd.dv_x_kms", "cmd.dv_y_kms", "cmd.dv_z_kms"].map(vr), Ty::Real).unwrap();
        let v: Vec<f64> = v.iter().map(|x| if let Value::Real(x) = x { *x } else { f64::NAN }).collect();
        valid.then(|| (v[0], [v[1], v[2], v[3]]))
    };
    let status = |me: &Instance| match me.get(&[vr("status")], Ty::Integer).unwrap()[0] {
        Value::Integer(s) => s as u32,
        _ => 0,
    };
    let warned = |what: &str| log.borrow().iter().any(|m| m.contains(what));
    let want = in_process(&[fix(s0.od_end)]);
    // The fix with the step from the cut-off that ends on the TCM's epoch,
    // one second after it, a day after it: commanded, as in process; the
    // last two are seen past their epoch, which is logged.
    for past in [0.0, 1.0, 86400.0] {
        let mut me = fresh();
        me.do_step(me.time(), s0.od_end.0 - me.time()).unwrap();
        set_fix(&mut me, &fix(s0.od_end));
        me.do_step(me.time(), s0.epoch.0 + past - me.time()).unwrap();
        assert_eq!(command(&me), Some((s0.epoch.0, want.dv.0)), "a step ending {past} s past the TCM");
        assert_eq!(status(&me) & (status::COMMANDED | status::MISSED), status::COMMANDED);
        assert_eq!(warned("which the master has passed"), past > 0.0, "{:?}", log.borrow());
    }
    // A command stays out until a step starts at its epoch.
    let mut me = fresh();
    me.do_step(me.time(), s0.od_end.0 - me.time()).unwrap();
    set_fix(&mut me, &fix(s0.od_end));
    for h in [600.0, 3600.0] {
        me.do_step(me.time(), h).unwrap();
        assert_eq!(command(&me), Some((s0.epoch.0, want.dv.0)));
    }
    me.do_step(me.time(), s0.epoch.0 - me.time()).unwrap();
    assert!(command(&me).is_some(), "seen at its epoch");
    me.do_step(me.time(), 60.0).unwrap();
    assert_eq!(command(&me), None, "withdrawn once the master has reached it");
    // A fix that comes a day after the TCM's epoch: the arc waited (logged
    // once, next_cutoff still the cut-off), and the TCM is commanded.
    let mut me = fresh();
    for _ in 0..2 {
        me.do_step(me.time(), s0.epoch.0 + 43200.0 - me.time()).unwrap();
    }
    assert_eq!(log.borrow().iter().filter(|m| m.contains("no fix has come")).count(), 1, "{:?}", log.borrow());
    assert_eq!(me.get(&[vr("next_cutoff")], Ty::Real).unwrap(), vec![Value::Real(s0.od_end.0)]);
    set_fix(&mut me, &fix(s0.od_end));
    me.do_step(me.time(), 600.0).unwrap();
    assert_eq!(command(&me), Some((s0.epoch.0, want.dv.0)), "commanded late");
    assert!(warned("which the master has passed"));
    // No fix for TCM 1; the fix for TCM 2 closes TCM 1's arc without a
    // command (logged) and TCM 2 is the executive's after the same.
    let want = in_process(&[fix(s1.od_end)]);
    let mut me = fresh();
    me.do_step(me.time(), s1.od_end.0 - me.time()).unwrap();
    set_fix(&mut me, &fix(s1.od_end));
    me.do_step(me.time(), 600.0).unwrap();
    assert_eq!(command(&me), Some((s1.epoch.0, want.dv.0)));
    assert!(warned("TCM 0: no fix came"), "{:?}", log.borrow());
    assert_eq!(status(&me) & status::NO_FIX, status::NO_FIX);
    assert_eq!(me.get(&[vr("count.refused_inputs")], Ty::Integer).unwrap(), vec![Value::Integer(0)]);
    let _ = std::fs::remove_dir_all(dir);
}

/// The `uplink` input: a reference and a guidance update delivered as one
/// Binary (FMI 3.0) or as its hexadecimal string (FMI 2.0) give the
/// in-process executive's command bit for bit; a saved state carries
/// them; a corrupt, foreign or malformed uplink is refused, logged and
/// counted, and changes nothing.
#[test]
fn uplinked_updates_fly_as_in_process_and_a_bad_uplink_changes_nothing() {
    use guidance_core::exec::{Executive, Guidance, Input, NavFix};
    use guidance_core::guidance_update::LawUpdate;
    use guidance_core::reference::{Leg, ReferenceUpdate};
    use guidance_executive::instance::hex;
    // Executives and updates of a 256-node chain, several at once.
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| {
            let dir = resources("uplink");
            let plan = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
            let mut reference = ReferenceUpdate::<256> { plan_id: plan.id(), ..ReferenceUpdate::empty() };
            reference.first = 1;
            for (k, node) in plan.nodes[1..=3].iter().enumerate() {
                reference.legs.push(Leg { stm: node.stm, jump: [0.5 * k as f64, -0.2, 0.1, 1e-6, 0.0, -2e-6] }).unwrap();
            }
            reference.noise_node = 2;
            let mut guidance = Guidance::<12, 24>::nominal(&plan, 0).unwrap();
            if let LawUpdate::Target { rows } = &mut guidance.law {
                rows[0].constant += 0.7;
            }
            let mut buf = vec![0u8; 1 << 17];
            let mut uplink = reference.encode(&mut buf).unwrap().to_vec();
            uplink.extend(guidance.encode(&mut buf).unwrap());
            let slot = plan.tcms[0];
            let fix = NavFix {
                epoch: slot.od_end,
                dx: [120.0, -40.0, 15.0, 2e-4, -1e-4, 5e-5],
                var: [16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11],
            };
            let command = |updates: bool| {
                let mut exec = Executive::new(plan.clone()).unwrap();
                if updates {
                    exec.update_reference(&reference).unwrap();
                    exec.update_guidance(&guidance).unwrap();
                }
                exec.step(slot.od_end, &Input::Fix(fix)).unwrap().command.unwrap().dv.0
            };
            let (with, without) = (command(true), command(false));
            assert_ne!(with, without, "the updates change the command");
            let log = std::rc::Rc::new(std::cell::RefCell::new(Vec::<String>::new()));
            let sink = log.clone();
            let fly = |carrier: Value| {
                let sink = sink.clone();
                let mut me =
                    Instance::new("t", &dir, std::rc::Rc::new(move |_, _, m: &str| sink.borrow_mut().push(m.to_string()))).unwrap();
                me.enter_initialization().unwrap();
                me.exit_initialization().unwrap();
                me.do_step(me.time(), slot.od_end.0 - me.time()).unwrap();
                // fix.epoch, fix.dx … fix.dvz, fix.var_x … fix.var_vz: consecutive in the table.
                let names: Vec<u32> = (0..13).map(|k| vr("fix.epoch") + k).collect();
                let reals = [fix.epoch.0].into_iter().chain(fix.dx).chain(fix.var).map(Value::Real).collect();
                me.set(&names, reals).unwrap();
                me.set(&[vr("fix.valid"), vr("uplink")], vec![Value::Boolean(true), carrier]).unwrap();
                me.do_step(me.time(), 600.0).unwrap();
                let dv = me.get(&["cmd.dv_x_kms", "cmd.dv_y_kms", "cmd.dv_z_kms"].map(vr), Ty::Real).unwrap();
                let counts = me.get(&[vr("count.updates"), vr("count.refused_inputs")], Ty::Integer).unwrap();
                (dv, counts, me)
            };
            let reals = |v: [f64; 3]| v.map(Value::Real).to_vec();
            let ints = |a: i32, b: i32| vec![Value::Integer(a), Value::Integer(b)];
            let (dv3, n3, me3) = fly(Value::Binary(uplink.clone()));
            assert_eq!((dv3, n3), (reals(with), ints(2, 0)), "FMI 3.0 Binary");
            let (dv2, n2, _) = fly(Value::String(hex(&uplink)));
            assert_eq!((dv2, n2), (reals(with), ints(2, 0)), "FMI 2.0 hexadecimal string");
            assert_eq!(me3.get(&[vr("uplink")], Ty::String).unwrap(), vec![Value::String(hex(&uplink))], "read back as FMI 2.0 does");
            // The saved state carries the updates: restored into a fresh
            // instance, TCM 2 comes out as on the original.
            let saved = me3.snapshot();
            let (mut a, mut b) = (me3, Instance::new("u", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap());
            b.restore(&saved).unwrap();
            for me in [&mut a, &mut b] {
                let second = plan.tcms[1].od_end.0;
                me.do_step(me.time(), second - me.time()).unwrap();
                me.set(&[vr("fix.epoch")], vec![Value::Real(second)]).unwrap();
                me.do_step(me.time(), 600.0).unwrap();
            }
            let cmd = |me: &Instance| {
                (
                    me.get(&[vr("cmd.valid")], Ty::Boolean).unwrap(),
                    me.get(&["cmd.dv_x_kms", "cmd.dv_y_kms", "cmd.dv_z_kms"].map(vr), Ty::Real).unwrap(),
                )
            };
            assert_eq!(cmd(&a).0, vec![Value::Boolean(true)], "TCM 2 commanded");
            assert_eq!(cmd(&a), cmd(&b), "restored state continues identically");
            // A serialised state of another build (its interface differs in
            // one digit) or a corrupt one is refused, and changes nothing.
            let bytes = saved.to_bytes();
            let guid = guidance_executive::variables::guid();
            let at = bytes.windows(guid.len()).position(|w| w == guid.as_bytes()).unwrap() + 1;
            let mut other = bytes.clone();
            other[at] = if other[at] == b'0' { b'1' } else { b'0' };
            let sealed = other.len() - 4;
            let crc = guidance_core::crc::crc32(&other[..sealed]);
            other[sealed..].copy_from_slice(&crc.to_le_bytes());
            let before = b.snapshot();
            let err = b.restore(&Snapshot::from_bytes(&other).unwrap()).unwrap_err();
            assert!(err.to_string().contains("another FMU build"), "{err}");
            let mut corrupt = bytes.clone();
            corrupt.truncate(bytes.len() / 2);
            assert!(Snapshot::from_bytes(&corrupt).unwrap_err().to_string().contains("corrupt serialised FMU state"));
            assert_eq!(Snapshot::from_bytes(b"GCFMUST2old").unwrap_err(), SnapshotError::Magic, "an older state format");
            let mut flipped = bytes.clone();
            flipped[bytes.len() / 2] ^= 4;
            assert!(matches!(Snapshot::from_bytes(&flipped), Err(SnapshotError::Crc { .. })), "one bit flipped");
            assert_eq!(b.snapshot(), before, "a refused state changed the instance");
            // Refused uplinks: each logged and counted, the command the
            // plan's own.
            let mut flipped = uplink.clone();
            let at = flipped.len() - 20;
            flipped[at] ^= 1;
            let mut foreign = guidance.clone();
            foreign.plan_id ^= 1;
            let mut plan_frame = vec![0u8; 1 << 17];
            let plan_bytes = plan.encode(&mut plan_frame).unwrap().to_vec();
            let bad: [(Value, &str); 4] = [
                (Value::Binary(flipped[reference.encode(&mut buf).unwrap().len()..].to_vec()), "CRC"),
                (Value::Binary(foreign.encode(&mut buf).unwrap().to_vec()), "plan"),
                (Value::Binary(plan_bytes), "neither"),
                (Value::String("0g".into()), "not a hexadecimal digit"),
            ];
            for (carrier, why) in bad {
                log.borrow_mut().clear();
                let (dv, n, _) = fly(carrier);
                assert_eq!((dv, n), (reals(without), ints(0, 1)), "{why}");
                assert!(log.borrow().iter().any(|m| m.contains("uplink") && m.contains(why)), "{why}: {:?}", log.borrow());
            }
            let _ = std::fs::remove_dir_all(dir);
        })
        .unwrap()
        .join()
        .unwrap();
}
