//! `sim-host uplink`: the navigation timeline and the guidance-core plan
//! along the nominal, printed, and written as JSON and as the binary
//! uplink frame.

use crate::cli::args::{load_scenario, read_nominal, ScenarioFile};
use crate::cli::error::{json, write};
use crate::cli::Error;
use guidance_core::plan::NavSource;
use sim_host::campaign::scenario::Scenario;
use sim_host::campaign::Campaign;
use sim_host::physics::ephemeris::AnalyticEphemeris;
use sim_host::physics::time::iso_tdb;
use sim_host::tour::uplink::{build_plan, Law, UplinkSettings};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Guidance law of the plan.
    #[arg(long, value_enum)]
    law: Law,
    /// The plan a campaign of this scenario flies for --law (its
    /// nominal, timeline, navigation and targets): a scenario TOML, or
    /// "reference" for the built-in one. Without it: the default
    /// timeline on --nominal.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["nominal", "onboard", "end_state"])]
    scenario: Option<ScenarioFile>,
    /// Nominal file (default: the built-in one).
    #[arg(long)]
    nominal: Option<PathBuf>,
    /// Navigation on board from measurements instead of ground fixes.
    #[arg(long)]
    onboard: bool,
    /// Target the end-of-phase state too.
    #[arg(long)]
    end_state: bool,
    /// Plan JSON output.
    #[arg(long, default_value = "plan.json")]
    out: PathBuf,
    /// Binary frame output (the uplink).
    #[arg(long, default_value = "plan.gcpl")]
    frame: PathBuf,
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { law, scenario, nominal, onboard, end_state, out, frame } = args;
    let (plan, rows) = match &scenario {
        Some(file) => {
            let sc = load_scenario(Some(file))?;
            let c = Campaign::new(Scenario { laws: vec![law], ..sc })?;
            let plan = c.plan(law).ok_or_else(|| Error::Refused("the scenario builds no plan for this law".into()))?.clone();
            let rows = c
                .manifest
                .timeline
                .iter()
                .map(|t| [t.od_start_tdb.clone(), t.od_end_tdb.clone(), t.tcm_tdb.clone(), t.before.clone()])
                .collect();
            (plan, rows)
        }
        None => {
            let n = read_nominal(nominal.as_deref())?;
            let settings = UplinkSettings {
                nav: if onboard { NavSource::OnboardFilter } else { NavSource::GroundFix },
                target_end_state: end_state,
                ..UplinkSettings::default()
            };
            let (plan, opps) = build_plan(&n, &AnalyticEphemeris, law, &settings)?;
            let rows = opps.iter().map(|o| [iso_tdb(o.od_start), iso_tdb(o.od_end), iso_tdb(o.tcm), o.before.clone()]).collect::<Vec<_>>();
            (plan, rows)
        }
    };
    println!("{:<4} {:<31} {:<31} {:<31} before", "TCM", "OD arc start", "cut-off", "TCM epoch");
    for (k, [start, end, tcm, before]) in rows.iter().enumerate() {
        println!("{:<4} {start:<31} {end:<31} {tcm:<31} {before}", k + 1);
    }
    for k in 0..plan.tcms.len() {
        if let Some(p) = plan.posedness(k) {
            println!(
                "TCM {}: {} rows ahead, {} unknowns{}",
                k + 1,
                p.rows,
                p.unknowns,
                if p.over_determined() { " (least squares)" } else { "" }
            );
        }
    }
    write(&out, json("the plan", &plan)?)?;
    let mut buf = vec![0u8; 1 << 17];
    let bytes = plan.encode(&mut buf).map_err(|_| Error::Refused("plan frame exceeds 128 KiB".into()))?;
    write(&frame, bytes)?;
    eprintln!("wrote {} and {} ({} bytes)", out.display(), frame.display(), bytes.len());
    Ok(())
}
