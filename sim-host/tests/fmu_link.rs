//! A campaign flown through the FMI 3.0 FMU (`cargo fmu`, run by the test
//! command first) writes the same bytes as one flown with the in-process
//! executive: on the plan's rows and with the ground's guidance updates
//! through the FMU's `uplink`, with the surrogate and with the filter in
//! the loop re-centred (the FMU's `plan-filter.gcpl`, its estimate and
//! covariance outputs, reference updates through `uplink`).

use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::Campaign;
use sim_host::links::fmu::FmuImport;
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
    assert!(s["tg"]["knowledge"][0]["nees_mean"].as_f64().is_some_and(|v| v > 0.0), "{}", s["tg"]["knowledge"][0]);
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
fn with_the_filter_in_the_loop_the_fmu_gives_the_in_process_knowledge() {
    // The reference filter campaign as it flies by default: the ground
    // re-centres the filter arc by arc (the link replays the FMU back to
    // each arc's start) and the laws at every TCM.
    through_the_fmu_and_in_process("filter", "50", &["--nav", "filter"]);
}

#[test]
fn an_fmu_with_another_plan_is_refused_by_name() {
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    let mut other = Scenario::reference();
    other.timeline.cycle_days = 3.0;
    let c = Campaign::new(Scenario { samples: 1, ..other }).unwrap();
    let err = FmuImport::load(Path::new(fmu), c.plan(sim_host::tour::uplink::Law::Tg).unwrap()).err().unwrap();
    assert!(err.contains("is this campaign's") && err.contains("plan-filter.gcpl"), "{err}");
    let fmi2 = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi2.fmu");
    let err = FmuImport::load(Path::new(fmi2), c.plan(sim_host::tour::uplink::Law::Tg).unwrap()).err().unwrap();
    assert!(err.contains("FMI 2.0"), "{err}");
}
