//! The packed FMUs, FMI 2.0 and 3.0 (`cargo fmu`, run by the test command
//! first), under fmpy: it validates, and in co-simulation it commands the same
//! maneuvers as the in-process executive on the same fixes, bit for bit;
//! two instances at once, reset, saved and serialised states, a guidance
//! update through `uplink` (and one for another plan, refused), another
//! scenario's plan set as the `plan` parameter, an illegal call order and
//! a corrupt plan are checked by `fmpy_check.py`.

use guidance_core::exec::{Executive, Guidance, Input, NavFix};
use guidance_core::guidance_update::LawUpdate;
use guidance_core::Epoch;
use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::Campaign;
use sim_host::rng::Stream;
use sim_host::tour::uplink::Law;
use std::process::Command;

/// The variances of every fix, km² and km²/s².
const FIX_VAR: [f64; 6] = [16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11];

/// A fix at every cut-off of `plan` (deviations of a few hundred km and
/// tens of cm/s, drawn from a fixed stream) and the in-process executive's
/// command for each, as JSON for `fmpy_check.py`.
fn flown_in_process(plan: &guidance_core::plan::Plan) -> (Vec<serde_json::Value>, Vec<serde_json::Value>) {
    let mut exec = Executive::new(plan.clone()).unwrap();
    let mut s = Stream::new(2030, 0);
    let (mut fixes, mut expected) = (Vec::new(), Vec::new());
    for slot in &plan.tcms {
        let dx: [f64; 6] = core::array::from_fn(|k| if k < 3 { 300.0 * s.normal() } else { 3e-4 * s.normal() });
        let fix = NavFix { epoch: slot.od_end, dx, var: FIX_VAR };
        let out = exec.step(slot.od_end, &Input::Fix(fix)).unwrap();
        let cmd = out.command.expect("a TCM at each cut-off");
        fixes.push(serde_json::json!({ "epoch": fix.epoch.0, "dx": fix.dx, "var": fix.var }));
        expected.push(serde_json::json!({ "tcm": cmd.tcm, "epoch": cmd.epoch.0, "dv_mps": cmd.dv.mps() }));
    }
    let _ = exec.step(Epoch(plan.end.0), &Input::Tick).unwrap();
    (fixes, expected)
}

#[test]
fn fmpy_validates_and_flies_the_fmu_like_the_in_process_executive() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let fmus: Vec<String> = ["2", "3"].iter().map(|v| format!("{root}/target/fmu/guidance_executive-fmi{v}.fmu")).collect();
    for fmu in &fmus {
        assert!(std::path::Path::new(fmu).exists(), "{fmu} missing: run `cargo fmu` first (./scripts/test-all.sh does)");
    }
    let campaign = Campaign::new(Scenario::reference()).unwrap();
    let plan = campaign.plan(Law::Tg).unwrap().clone();
    let (fixes, expected) = flown_in_process(&plan);
    // Another scenario's plan (a 3-day cycle), which the FMU does not
    // carry: uplinked through the `plan` parameter (Binary in FMI 3.0, hex
    // in 2.0), it flies as in process.
    let mut three_day = Scenario::reference();
    three_day.timeline.cycle_days = 3.0;
    let other = Campaign::new(Scenario { samples: 1, ..three_day }).unwrap().plan(Law::Tg).unwrap().clone();
    assert_ne!(other, plan);
    let (other_fixes, other_expected) = flown_in_process(&other);
    let mut buf = vec![0u8; 1 << 17];
    let other_hex: String = other.encode(&mut buf).unwrap().iter().map(|b| format!("{b:02x}")).collect();
    // A guidance update for TCM 1 (the plan's rows, one constant moved),
    // its command in process, and the same update for another plan.
    let mut update = Guidance::<12, 24>::nominal(&plan, 0).unwrap();
    if let LawUpdate::Target { rows } = &mut update.law {
        rows[0].constant += 0.7;
    }
    let mut exec = Executive::new(plan.clone()).unwrap();
    exec.update_guidance(&update).unwrap();
    let f0 = NavFix { epoch: plan.tcms[0].od_end, dx: serde_json::from_value(fixes[0]["dx"].clone()).unwrap(), var: FIX_VAR };
    let cmd = exec.step(f0.epoch, &Input::Fix(f0)).unwrap().command.unwrap();
    let uplinked = serde_json::json!({ "tcm": cmd.tcm, "epoch": cmd.epoch.0, "dv_mps": cmd.dv.mps() });
    let hex = |u: &Guidance<12, 24>| {
        let mut buf = vec![0u8; 1 << 16];
        u.encode(&mut buf).unwrap().iter().map(|b| format!("{b:02x}")).collect::<String>()
    };
    let mut foreign = update.clone();
    foreign.plan_id ^= 1;
    let case = serde_json::json!({
        "fmus": fmus, "start": plan.start.0, "stop": plan.end.0, "fixes": fixes, "expected": expected,
        "nodes": plan.nodes.len(), "uplink": hex(&update), "uplinked": uplinked, "foreign": hex(&foreign),
        "other": { "plan": other_hex, "start": other.start.0, "stop": other.end.0, "fixes": other_fixes, "expected": other_expected },
    });
    let path = std::env::temp_dir().join(format!("fmu-case-{}.json", std::process::id()));
    std::fs::write(&path, case.to_string()).unwrap();
    let out =
        Command::new("python3").arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fmpy_check.py")).arg(&path).output().expect("python3 runs");
    let _ = std::fs::remove_file(&path);
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(out.status.success(), "fmpy_check.py failed (./scripts/test-all.sh installs fmpy):\n{}", String::from_utf8_lossy(&out.stderr));
}

/// Every FMI function in every state where the standard forbids it, null
/// and out-of-range arguments, and seeded random call sequences, through
/// fmpy's low-level API (`fmpy_sequences.py`): an error with a logged
/// reason, the instance usable or cleanly reset, never a crash.
#[test]
fn fmpy_drives_both_fmus_through_illegal_call_sequences() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let fmus: Vec<String> = ["2", "3"].iter().map(|v| format!("{root}/target/fmu/guidance_executive-fmi{v}.fmu")).collect();
    for fmu in &fmus {
        assert!(std::path::Path::new(fmu).exists(), "{fmu} missing: run `cargo fmu` first (./scripts/test-all.sh does)");
    }
    let out = Command::new("python3")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fmpy_sequences.py"))
        .args(&fmus)
        .args(["--walks", "3000", "--seed", "1"])
        .output()
        .expect("python3 runs");
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(out.status.success(), "fmpy_sequences.py failed (status {:?}):\n{}", out.status, String::from_utf8_lossy(&out.stderr));
}
