//! `cargo fmu`: build the executive's shared library and pack it, with the
//! reference plans (`resources/plan.gcpl`, ground fixes; `plan-filter.gcpl`,
//! the on-board filter fed by tracking, chosen with the `plan_file`
//! parameter) and the interface's documentation, as FMI 2.0 and FMI 3.0
//! co-simulation FMUs under `target/fmu/`. `cargo fmu --scenario FILE`
//! packs that scenario's TG plans instead (e.g. a tour of its own).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use guidance_executive::model_description::{self, Experiment};
use sim_host::campaign::scenario::{NavMode, Scenario};
use sim_host::campaign::Campaign;
use sim_host::tour::uplink::Law;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The TG plan of `scenario` flown with `nav`, as its binary frame.
fn reference_plan(scenario: &Scenario, nav: NavMode) -> Result<(Vec<u8>, Experiment), String> {
    let campaign = Campaign::new(Scenario { nav, laws: vec![Law::Tg], ..scenario.clone() }).map_err(|e| e.to_string())?;
    let plan = campaign.plan(Law::Tg).ok_or("no TG plan in the scenario")?;
    let mut buf = vec![0u8; 1 << 17];
    let bytes = plan.encode(&mut buf).map_err(|_| "plan frame exceeds 128 KiB".to_string())?.to_vec();
    Ok((bytes, Experiment { start: plan.start.0, stop: plan.end.0, step: 3600.0 }))
}

/// The interface as an HTML page, from the variable table.
fn documentation(version: &str) -> String {
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>guidance_executive</title></head><body>\n\
<h1>guidance_executive (FMI {version} co-simulation)</h1>\n\
<p>The on-board guidance executive: it runs the navigation timeline of the uplinked plan (resources/plan.gcpl, fed by \
navigation fixes; resources/plan-filter.gcpl, its own filter fed by tracking measurements: set plan_file), \
takes navigation fixes or measurements, and commands the trajectory-correction maneuvers of target or differential guidance.</p>\n\
<p>Time is TDB seconds past J2000. A step from t to t + h takes a new measurement (meas.valid with a new meas.epoch \
or meas.type), then a new fix (fix.valid with a new fix.epoch), each at its own epoch (at most t + h), then advances the \
executive to t + h. A fix must be for the open OD arc (its epoch is next_cutoff). No step of the master loses a TCM: each is \
computed at its arc's cut-off. With the on-board filter (plan-filter.gcpl) a step that reaches or passes a cut-off closes \
that arc at the cut-off on the filter's estimate (a measurement taken at the step's end, on the cut-off, leaves it open for \
the next one). With ground fixes (plan.gcpl) the arc stays open until its fix arrives, however late; a TCM whose epoch \
passes before its fix, or whose command the master sees only after its epoch, is logged as a warning. cmd.valid is true \
from the step that commanded a maneuver until the master starts a step at or after cmd.epoch, so a master on any fixed \
grid sees every command; cmd.* keep the last command. The estimate and its covariance (est.P11 … est.P66, upper triangle) \
are outputs. A refused input is logged, counted in count.refused_inputs and answered with a warning.</p>\n\
<p>The ground's updates arrive through uplink: reference updates (frames starting GCRU) and guidance updates (GCGU), \
each magic, version, length, postcard payload and CRC-32, back to back. FMI 3.0 carries them as a Binary input; FMI 2.0, \
which has no binary type, as a String input of the same bytes in hexadecimal digits. When uplink holds new content, the \
next step applies its frames in order before any other input, so a guidance update set with a fix is used for that \
fix's TCM. Each frame accepted counts in count.updates; one that does not decode, is for another plan, TCM or cut-off, \
or is malformed is refused by name in the log, counted in count.refused_inputs, and changes nothing.</p>\n\
<p>The FMU state (get/set, serialize) holds the executive's whole memory: its timeline state, the chain's legs as last \
re-centred, the last updates and the last uplink delivered; a state of another plan is refused.</p>\n\
<table border=\"1\"><tr><th>vr</th><th>name</th><th>causality</th><th>type</th><th>unit</th><th>description</th></tr>\n"
    );
    for (k, v) in guidance_executive::variables::VARIABLES.iter().enumerate() {
        h.push_str(&format!(
            "<tr><td>{k}</td><td>{}</td><td>{:?}</td><td>{:?}</td><td>{}</td><td>{}</td></tr>\n",
            v.name,
            v.causality,
            v.start.ty(),
            v.unit,
            v.description
        ));
    }
    h.push_str("</table></body></html>\n");
    h
}

/// A model-description generator.
type Describe = fn(&Experiment) -> String;

fn pack(out: &Path, files: &[(String, Vec<u8>)]) -> Result<(), String> {
    let f = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in files {
        z.start_file(name.as_str(), opts).map_err(|e| e.to_string())?;
        z.write_all(bytes).map_err(|e| e.to_string())?;
    }
    z.finish().map_err(|e| e.to_string())?;
    Ok(())
}

fn fmu(scenario: &Scenario) -> Result<(), String> {
    let root = workspace();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(&root)
        .args(["build", "--profile", "fmu-release", "-q", "-p", "fmu", "--lib"])
        .status()
        .map_err(|e| e.to_string())?;
    if !status.success() {
        return Err("building the fmu library failed".into());
    }
    let lib_name = format!("lib{}.so", guidance_executive::MODEL_IDENTIFIER);
    let lib = root.join("target/fmu-release").join(&lib_name);
    let so = std::fs::read(&lib).map_err(|e| format!("{}: {e}", lib.display()))?;
    let (plan, exp) = reference_plan(scenario, NavMode::Surrogate)?;
    // A tour of its own may not fit the filter's chain in the flight
    // plan's capacity: its FMU then flies ground fixes only.
    let filter_plan = match reference_plan(scenario, NavMode::Filter) {
        Ok((p, _)) => Some(p),
        Err(e) if *scenario != Scenario::reference() => {
            eprintln!("xtask fmu: no plan-filter.gcpl in the FMU: {e}");
            None
        }
        Err(e) => return Err(e),
    };
    let dir = root.join("target/fmu");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let id = guidance_executive::MODEL_IDENTIFIER;
    // One library exports both ABIs; each archive names its platform
    // directory the way its standard does.
    let versions: [(&str, &str, Describe); 2] =
        [("2.0", "linux64", model_description::fmi2), ("3.0", "x86_64-linux", model_description::fmi3)];
    for (version, platform, describe) in versions {
        let mut files = vec![
            ("modelDescription.xml".to_string(), describe(&exp).into_bytes()),
            (format!("binaries/{platform}/{id}.so"), so.clone()),
            ("resources/plan.gcpl".to_string(), plan.clone()),
            ("documentation/index.html".to_string(), documentation(version).into_bytes()),
        ];
        if let Some(p) = &filter_plan {
            files.insert(3, ("resources/plan-filter.gcpl".to_string(), p.clone()));
        }
        let out = dir.join(format!("{id}-fmi{}.fmu", &version[..1]));
        pack(&out, &files)?;
        println!("{} ({} bytes)", out.display(), std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0));
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let scenario = match args.get(2..).unwrap_or(&[]) {
        [] => Ok(Scenario::reference()),
        [flag, file] if flag == "--scenario" => Scenario::load(Path::new(file)).map_err(|e| e.to_string()),
        other => Err(format!("unexpected arguments {other:?}")),
    };
    match (args.get(1).map(String::as_str), scenario) {
        (Some("fmu"), Err(e)) => {
            eprintln!("xtask fmu: {e}");
            ExitCode::FAILURE
        }
        (Some("fmu"), Ok(scenario)) => match fmu(&scenario) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("xtask fmu: {e}");
                ExitCode::FAILURE
            }
        },
        _ => {
            eprintln!("usage: cargo xtask fmu [--scenario FILE]   (or: cargo fmu)");
            ExitCode::FAILURE
        }
    }
}
