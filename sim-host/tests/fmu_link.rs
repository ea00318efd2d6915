//! A campaign flown through the FMI 3.0 FMU (`cargo fmu`, run by the test
//! command first) writes the same bytes as one flown with the in-process
//! executive.

use sim_host::campaign::{in_process, Campaign, Manifest, Shard};
use sim_host::fmu_link::FmuImport;
use sim_host::link::FlightLink;
use sim_host::scenario::Scenario;
use sim_host::summary::Summary;
use std::path::Path;

fn fly(c: &Campaign, dir: &Path, make: &sim_host::campaign::LinkFactory) -> Vec<u8> {
    let _ = std::fs::remove_dir_all(dir);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    pool.install(|| c.run(dir, Shard::ALL, make, &|| {})).unwrap();
    let m = Manifest::load(dir).unwrap();
    let records = m.read_all(dir).unwrap();
    sim_host::report::write(dir, &Summary::of(&m, &records), &records, true).unwrap();
    std::fs::read(dir.join("summary.json")).unwrap()
}

#[test]
fn a_campaign_through_the_fmu_equals_the_in_process_one() {
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    assert!(Path::new(fmu).exists(), "{fmu} missing: run `cargo fmu` first (./scripts/test-all.sh does)");
    let c = Campaign::new(Scenario { samples: 100, bootstrap: 500, ..Scenario::reference() }).unwrap();
    let import = FmuImport::load(Path::new(fmu), c.plan(sim_host::uplink::Law::Tg).unwrap()).unwrap();
    let via_fmu = move |law, plan: &guidance_core::plan::Plan| import.link(law, plan).map(|l| Box::new(l) as Box<dyn FlightLink>);
    let tmp = std::env::temp_dir();
    let (a, b) = (tmp.join(format!("fmu-link-{}", std::process::id())), tmp.join(format!("in-process-{}", std::process::id())));
    let (sa, sb) = (fly(&c, &a, &via_fmu), fly(&c, &b, &in_process));
    assert_eq!(sa, sb, "summary.json differs between the FMU and the in-process link");
    for p in 0..c.manifest.parts {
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
