//! A campaign flown through the FMI 3.0 FMU (`cargo fmu`, run by the test
//! command first) writes the same bytes as one flown with the in-process
//! executive: on the plan's rows and with the ground's guidance updates
//! through the FMU's `uplink`, with the surrogate and with the filter in
//! the loop re-centred (the FMU's `plan-filter.gcpl`, its estimate and
//! covariance outputs, reference updates through `uplink`).

mod common;

use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::Campaign;
use sim_host::links::fmu::{FmuImport, ImportError};
use sim_host::links::{FlightLink, InProcess, LinkError, Mark};
use std::path::Path;
use std::process::Command;

/// Fly `samples` per law with `extra` options through the FMU and in
/// process; the two directories' summary.json and first part must match.
fn through_the_fmu_and_in_process(tag: &str, samples: &str, extra: &[&str]) {
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    assert!(Path::new(fmu).exists(), "{fmu} missing: run `cargo fmu` first (./scripts/test-all.sh does)");
    let tmp = std::env::temp_dir();
    let id = std::process::id();
    let (a, b) = (tmp.join(format!("fmu-link-{tag}-{id}")), tmp.join(format!("in-process-{tag}-{id}")));
    for (dir, link) in [(&a, format!("fmu={fmu}")), (&b, "inprocess".to_string())] {
        let _ = std::fs::remove_dir_all(dir);
        let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
            .args(["campaign", "--samples", samples, "--threads", "2", "--link", &link, "--out"])
            .arg(dir)
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{link}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let summary = std::fs::read(a.join("summary.json")).unwrap();
    assert!(
        summary == std::fs::read(b.join("summary.json")).unwrap(),
        "summary.json differs between the links: {} {}",
        a.display(),
        b.display()
    );
    let name = "samples/part-00000.parquet";
    assert!(std::fs::read(a.join(name)).unwrap() == std::fs::read(b.join(name)).unwrap(), "{name} differs between the links");
    // The knowledge came through (NaN, stored as null, when it does not).
    let s: serde_json::Value = serde_json::from_slice(&summary).unwrap();
    let law = if s.get("tg").is_some() { "tg" } else { "dg" };
    assert!(s[law]["knowledge"][0]["nees_mean"].as_f64().is_some_and(|v| v > 0.0), "{}", s[law]["knowledge"][0]);
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_campaign_through_the_fmu_equals_the_in_process_one() {
    // The CLI, as an analyst runs it: 100 samples per law on each link.
    through_the_fmu_and_in_process("surrogate", "100", &["--guidance", "nominal"]);
}

#[test]
fn re_centred_guidance_through_the_fmu_uplink_equals_the_in_process_one() {
    // The reference campaign's default: both laws re-centred, every
    // guidance update through `uplink`, fall-backs included.
    through_the_fmu_and_in_process("recentred", "50", &[]);
}

#[test]
fn tg_by_multiple_shooting_through_the_fmu_equals_the_in_process_one() {
    // Multiple shooting's updates (continuation stages included) reach the
    // FMU as any guidance update.
    through_the_fmu_and_in_process("multiple", "12", &["--laws", "tg", "--tg-solve", "multiple"]);
}

#[test]
fn a_plan_the_fmu_does_not_carry_is_uplinked_through_its_plan_parameter() {
    // Free target times change the plan: none of the FMU's resources is
    // it, so the link sets its frame as the FMU's `plan` parameter.
    through_the_fmu_and_in_process("free-times", "12", &["--laws", "tg", "--tg-solve", "multiple", "--free-time-min", "30"]);
}

/// An Earth–Moon campaign (another mission kind's plan, uplinked) through
/// the FMU: a transfer designed over six hours of arrivals on DE440, its
/// filter campaign on Sardinia tracking flown through both links.
#[cfg(feature = "spice")]
#[test]
fn an_earth_moon_campaign_through_the_fmu_equals_the_in_process_one() {
    let dir = std::env::temp_dir().join(format!("lumio-design-for-fmu-{}", std::process::id()));
    let args = common::lumio_campaign_args(&common::short_lumio_design(&dir));
    through_the_fmu_and_in_process("lumio", "16", &args.iter().map(String::as_str).collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(dir);
}

/// A low-thrust campaign (a plan per TCM, each its own FMU instance)
/// through the FMU: the M-ARGO baseline on a coarse mesh with a TCM every
/// 90 days, its filter campaign on New Norcia's passes under the process
/// noise flown through both links.
#[cfg(all(feature = "spice", feature = "ipopt"))]
#[test]
fn a_low_thrust_campaign_through_the_fmu_equals_the_in_process_one() {
    let dir = std::env::temp_dir().join(format!("margo-design-for-fmu-{}", std::process::id()));
    let args = common::margo_campaign_args(&common::short_margo_design(&dir));
    through_the_fmu_and_in_process("margo", "4", &args.iter().map(String::as_str).collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn an_fmi2_fmu_is_refused_by_its_version() {
    let mut other = Scenario::reference();
    other.timeline.cycle_days = 3.0;
    let c = Campaign::new(Scenario { samples: 1, ..other }).unwrap();
    let fmi2 = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi2.fmu");
    let err = FmuImport::load(Path::new(fmi2), c.plan(sim_host::tour::uplink::Law::Tg).unwrap()).err().unwrap();
    assert!(matches!(&err, ImportError::Version { version, .. } if version.starts_with("2.0")), "{err:?}");
    assert!(err.to_string().contains("FMI 2.0"), "{err}");
}

/// The link saves the FMU's own state and restores it: the steps after a
/// restore answer as those after the save, and as the in-process
/// executive; a corrupt state is refused with the FMU's reason and
/// changes nothing.
#[test]
fn the_link_restores_the_fmus_own_state() {
    use guidance_core::exec::{Executive, Input, NavFix};
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    let c = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap();
    let plan = c.plan(sim_host::tour::uplink::Law::Tg).unwrap().clone();
    let mut link = FmuImport::load(Path::new(fmu), &plan).unwrap().link(sim_host::tour::uplink::Law::Tg, &plan).unwrap();
    let mut exec = InProcess(Executive::new(plan.clone()).unwrap());
    let fix = |k: usize| {
        let s = (k + 1) as f64;
        let dx = [120.0 * s, -40.0 * s, 15.0, 2e-4, -1e-4 * s, 5e-5];
        Input::Fix(NavFix { epoch: plan.tcms[k].od_end, dx, var: [16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11] })
    };
    let epoch = |k: usize| plan.tcms[k].od_end;
    assert_eq!(link.step(epoch(0), &fix(0)).unwrap(), exec.step(epoch(0), &fix(0)).unwrap());
    let saved = link.save().unwrap();
    let in_process = exec.save().unwrap();
    let after: Vec<_> = (1..3).map(|k| link.step(epoch(k), &fix(k)).unwrap()).collect();
    assert!(after.iter().all(|r| r.command.is_some()));
    link.load(&saved).unwrap();
    exec.load(&in_process).unwrap();
    for (k, want) in (1..3).zip(&after) {
        assert_eq!(&link.step(epoch(k), &fix(k)).unwrap(), want, "TCM {k} after the restore");
        assert_eq!(&exec.step(epoch(k), &fix(k)).unwrap(), want, "TCM {k} in process");
    }
    let mut corrupt = saved.clone();
    if let Mark::State { bytes, .. } = &mut corrupt.mark {
        bytes.truncate(bytes.len() / 2);
    }
    match link.load(&corrupt) {
        Err(LinkError::Link(why)) => assert!(why.contains("corrupt serialised FMU state"), "{why}"),
        other => panic!("a corrupt state restored: {other:?}"),
    }
    // Nothing changed: the next TCM as in process.
    assert_eq!(link.step(epoch(3), &fix(3)).unwrap(), exec.step(epoch(3), &fix(3)).unwrap());
    link.load(&saved).unwrap();
    assert_eq!(&link.step(epoch(1), &fix(1)).unwrap(), &after[0]);
}
