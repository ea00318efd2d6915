//! A campaign flown through the FMI 3.0 FMU (`cargo fmu`, run by the test
//! command first) writes the same bytes as one flown with the in-process
//! executive.

use sim_host::campaign::Campaign;
use sim_host::fmu_link::FmuImport;
use sim_host::scenario::Scenario;
use std::path::Path;
use std::process::Command;

#[test]
fn a_campaign_through_the_fmu_equals_the_in_process_one() {
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    assert!(Path::new(fmu).exists(), "{fmu} missing: run `cargo fmu` first (./scripts/test-all.sh does)");
    let tmp = std::env::temp_dir();
    let (a, b) = (tmp.join(format!("fmu-link-{}", std::process::id())), tmp.join(format!("in-process-{}", std::process::id())));
    // The CLI, as an analyst runs it: 100 samples per law on each link.
    for (dir, link) in [(&a, format!("fmu={fmu}")), (&b, "inprocess".to_string())] {
        let _ = std::fs::remove_dir_all(dir);
        let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
            .args(["campaign", "--samples", "100", "--threads", "2", "--link", &link, "--out"])
            .arg(dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{link}: {}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(
        std::fs::read(a.join("summary.json")).unwrap(),
        std::fs::read(b.join("summary.json")).unwrap(),
        "summary.json differs between the links"
    );
    for p in 0..2 {
        let name = format!("samples/part-{p:05}.parquet");
        assert_eq!(std::fs::read(a.join(&name)).unwrap(), std::fs::read(b.join(&name)).unwrap(), "{name}");
    }
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn an_fmu_with_another_plan_is_refused_by_name() {
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    let mut other = Scenario::reference();
    other.timeline.cycle_days = 3.0;
    let c = Campaign::new(Scenario { samples: 1, ..other }).unwrap();
    let err = FmuImport::load(Path::new(fmu), c.plan(sim_host::uplink::Law::Tg).unwrap()).err().unwrap();
    assert!(err.contains("not this campaign's"), "{err}");
    let fmi2 = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi2.fmu");
    let err = FmuImport::load(Path::new(fmi2), c.plan(sim_host::uplink::Law::Tg).unwrap()).err().unwrap();
    assert!(err.contains("FMI 2.0"), "{err}");
}
