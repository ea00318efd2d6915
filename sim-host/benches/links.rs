//! What the FMU link costs against the in-process executive: a reset, and
//! a reset followed by the five cut-off steps of the reference timeline
//! (fix + guidance solve each). Needs the FMI 3.0 FMU (`cargo fmu`).
use criterion::{criterion_group, criterion_main, Criterion};
use guidance_core::exec::{Input, NavFix};
use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::{in_process, Campaign};
use sim_host::links::fmu::FmuImport;
use sim_host::links::FlightLink;
use sim_host::tour::uplink::Law;
use std::hint::black_box;

fn links(c: &mut Criterion) {
    let fmu = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/fmu/guidance_executive-fmi3.fmu");
    let Ok(campaign) = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }) else { return };
    let Some(plan) = campaign.plan(Law::Tg) else { return };
    let import = match FmuImport::load(std::path::Path::new(fmu), plan) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("links bench skipped: {e} (run `cargo fmu` first)");
            return;
        }
    };
    let fixes: Vec<NavFix> = plan
        .tcms
        .iter()
        .map(|s| NavFix {
            epoch: s.od_end,
            dx: [120.0, -80.0, 40.0, 2e-4, -1e-4, 5e-5],
            var: [16.0, 16.0, 16.0, 1.6e-11, 1.6e-11, 1.6e-11],
        })
        .collect();
    let mut made: Vec<(&str, Box<dyn FlightLink>)> = Vec::new();
    if let Ok(l) = in_process(Law::Tg, plan) {
        made.push(("in_process", l));
    }
    if let Ok(l) = import.link(Law::Tg, plan) {
        made.push(("fmu_fmi3", Box::new(l)));
    }
    for (name, link) in &mut made {
        c.bench_function(&format!("link_{name}_reset"), |b| b.iter(|| link.reset()));
        c.bench_function(&format!("link_{name}_reset_and_five_cutoffs"), |b| {
            b.iter(|| {
                let _ = link.reset();
                for f in &fixes {
                    let _ = black_box(link.step(f.epoch, &Input::Fix(*f)));
                }
            })
        });
    }
}

criterion_group!(benches, links);
criterion_main!(benches);
