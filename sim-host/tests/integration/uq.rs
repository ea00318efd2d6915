//! `sim-host uq`: a PCE-CUT run end to end on a scenario of three inputs,
//! resumed, beside a Monte Carlo campaign of it; and every input it cannot
//! take refused before any flight.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sim-host-uq-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sim_host(args: &[&str], extra: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sim-host")).args(args).args(extra).output().unwrap()
}

/// Only the initial position is uncertain: d = 3, CUT4 has 15 points.
const THREE_INPUTS: &str = "samples = 40\npart_size = 10\nbootstrap = 200\nlaws = [\"dg\"]\n\
[errors]\ninitial_position_km = 2.0\ninitial_velocity_mps = 0.0\neu1_magnitude_pct = 0.0\neu1_pointing_deg = 0.0\n\
od_radial_km = 0.0\nod_radial_mps = 0.0\nod_transverse_km = 0.0\nod_transverse_mps = 0.0\n\
[guidance]\ndg = \"nominal\"\n";

#[test]
fn a_cut4_run_flies_its_points_resumes_and_stands_beside_monte_carlo() {
    let dir = tmp("run");
    let scenario = dir.join("three.toml");
    std::fs::write(&scenario, THREE_INPUTS).unwrap();
    let mc = sim_host(&["campaign", "--threads", "2", "--scenario"], &[&scenario, Path::new("--out"), &dir.join("mc")]);
    assert!(mc.status.success(), "{}", String::from_utf8_lossy(&mc.stderr));
    let run = |out: &Path| {
        let o = sim_host(
            &["uq", "--method", "pce-cut4", "--draws", "20000", "--threads", "2", "--scenario"],
            &[&scenario, Path::new("--against"), &dir.join("mc"), Path::new("--out"), out],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (String::from_utf8_lossy(&o.stderr).into_owned(), std::fs::read(out.join("uq.json")).unwrap())
    };
    let (first, json) = run(&dir.join("uq"));
    assert!(first.contains("samples: CUT4, PCE order 2: 15 points in 3 inputs"), "{first}");
    assert!(first.contains("2 parts flown, 0 found done"), "{first}");
    // A rerun flies nothing and gives the same bytes.
    let (again, json2) = run(&dir.join("uq"));
    assert!(again.contains("0 parts flown, 2 found done"), "{again}");
    assert_eq!(json, json2);
    let v: serde_json::Value = serde_json::from_slice(&json).unwrap();
    assert_eq!(v["flights"], 15);
    assert_eq!(v["terms"], 10); // (2 + 3)!/(2! 3!)
    assert_eq!(v["inputs"], serde_json::json!(["initial.0", "initial.1", "initial.2"]));
    assert!(v["rule"]["moment_residual"].as_f64().unwrap() < 1e-13);
    let total = v["laws"]["dg"].as_array().unwrap().iter().find(|o| o["name"] == "dv_total_mps").unwrap();
    // Against 40 Monte Carlo samples: two blocks of 15.
    assert_eq!(total["against"]["truth_samples"], 40);
    assert_eq!(total["against"]["blocks"], 2);
    // The expansion's σ and the Monte Carlo one of the same small,
    // near-linear problem agree to the Monte Carlo's own error (σ/√(2n) ≈ 11 %).
    let (pce, truth) = (total["pce"]["std"].as_f64().unwrap(), total["against"]["truth"]["std"].as_f64().unwrap());
    assert!((pce / truth - 1.0).abs() < 0.35, "PCE σ {pce} against Monte Carlo σ {truth}");
    let html = std::fs::read_to_string(dir.join("uq/uq.html")).unwrap();
    assert!(html.contains("CDF of dv_total_mps") && html.contains("DG Monte Carlo (40)"));
    assert!(html.contains("<th>MC mean</th>") && !html.contains("<td></td>"));
    // Without a Monte Carlo truth its columns are left out, not left empty.
    let alone = sim_host(
        &["uq", "--method", "pce-cut4", "--draws", "2000", "--threads", "2", "--scenario"],
        &[&scenario, Path::new("--out"), &dir.join("alone")],
    );
    assert!(alone.status.success(), "{}", String::from_utf8_lossy(&alone.stderr));
    let html = std::fs::read_to_string(dir.join("alone/uq.html")).unwrap();
    assert!(!html.contains("MC mean") && !html.contains("<td></td>"), "{html}");
}

/// `uq` with `args` on `toml` fails, names `what`, and makes no directory.
fn refused(name: &str, toml: &str, args: &[&str], what: &str) {
    let dir = tmp(name);
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, toml).unwrap();
    let out = dir.join("out");
    let o = sim_host(&[&["uq", "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()], args].concat(), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{name}: ran");
    assert!(err.contains(what), "{name}: {err}");
    assert!(!out.exists(), "{name}: a refused run wrote its directory");
}

#[test]
fn runs_that_cannot_be_made_are_refused_before_any_flight() {
    // OD errors at five cut-offs: 39 inputs, beyond CUT6's 6..=9.
    refused(
        "dimension",
        "seed = 20300901\n",
        &["--method", "pce-cut6"],
        "CUT6 has no solution with every weight positive in 39 dimensions (of d = 1..=16 it has one for 6..=9)",
    );
    refused("order", THREE_INPUTS, &["--method", "pce-cut4", "--order", "3"], "PCE order 3 is too high for CUT4");
    refused("few", THREE_INPUTS, &["--method", "pce-ls", "--samples", "5"], "5 samples for 10 terms");
    refused("unknown", THREE_INPUTS, &["--method", "pce-cut5"], "invalid value 'pce-cut5'");
    refused("filter", &format!("nav = \"filter\"\n{THREE_INPUTS}"), &[], "uq needs nav = \"surrogate\"");
    let none = "[errors]\ninitial_position_km = 0.0\ninitial_velocity_mps = 0.0\neu1_magnitude_pct = 0.0\neu1_pointing_deg = 0.0\nod_radial_km = 0.0\nod_radial_mps = 0.0\nod_transverse_km = 0.0\nod_transverse_mps = 0.0\n";
    refused("none", none, &[], "no uncertain input");
    // A Monte Carlo campaign of another scenario.
    let dir = tmp("other");
    let mc = dir.join("mc");
    std::fs::create_dir_all(&mc).unwrap();
    let o = sim_host(&["campaign", "--samples", "2", "--laws", "dg", "--guidance", "nominal", "--out"], &[&mc]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    refused("against", THREE_INPUTS, &["--method", "pce-cut4", "--against", mc.to_str().unwrap()], "is of another scenario: errors.");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A reader that has gone (`sim-host cut --order 6 | head -1`) ends the
/// command by SIGPIPE at its first write, as it ends any filter: no panic,
/// no backtrace (it used to exit 101 with "failed printing to stdout:
/// Broken pipe"). The pipe's reading end is closed before the command
/// starts, so the first write meets it whatever the timing.
#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["cut", "--order", "6"]).stdout(writer).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    const SIGPIPE: i32 = 13; // Linux and the BSDs
    assert_eq!(out.status.signal(), Some(SIGPIPE), "{:?}: {stderr}", out.status);
    assert!(stderr.is_empty(), "{stderr}");
}
