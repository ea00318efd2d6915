//! `sim-host optimise` end to end on the Europa phase, small: a schedule
//! the rules refuse is refused before any flight, naming the TCM; every
//! evaluated point is a timeline the rules accept on its own nominal; a
//! run stopped by SIGINT resumes from its log to the answer of a run never
//! stopped; an evaluation does not depend on the thread count. The
//! optimiser itself (a known optimum, the log) is tested in
//! `optimise::driver`.

use sim_host::campaign::scenario::{Scenario, ScenarioError};
use sim_host::campaign::Campaign;
use sim_host::optimise::driver::Problem;
use sim_host::optimise::run::Run;
use sim_host::physics::time::parse_epoch;
use sim_host::tour::uplink::{check_timeline, Law};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sim-host-optimise-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small DG optimisation: 20 samples per evaluation, 8 evaluations.
fn optimise(out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sim-host"));
    c.args([
        "optimise",
        "--law",
        "dg",
        "--samples",
        "20",
        "--max-evaluations",
        "8",
        "--verify-samples",
        "0",
        "--final-position-km",
        "2000",
    ])
    .args(["--threads", "2", "--out"])
    .arg(out);
    c
}

fn entries(out: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(out.join("evaluations.jsonl")).unwrap();
    text.lines().skip(1).map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// Three TCMs before 6E1, the second 1.4 days after the first: its OD arc
/// would end before the first TCM. Refused with TCM 2 named, no log written.
#[test]
fn a_schedule_the_rules_refuse_is_refused_before_any_flight() {
    let d = dir("refused");
    let file = d.join("bad.toml");
    std::fs::write(
        &file,
        "[timeline]\ntcm_epochs = [\"2030-09-11T03:00:00 TDB\", \"2030-09-12T12:00:00 TDB\", \"2030-09-14T10:00:00 TDB\", \
         \"2030-09-24T23:00:00 TDB\", \"2030-09-28T16:00:00 TDB\", \"2030-10-09T20:00:00 TDB\"]\n",
    )
    .unwrap();
    let out = d.join("out");
    let r = optimise(&out).arg("--scenario").arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(err.contains("timeline.tcm_epochs: TCM 2 at 2030-09-12T12:00:00.000000 TDB: its OD arc"), "{err}");
    assert!(!out.join("evaluations.jsonl").exists());
}

/// A maneuver the tour does not have, or moved off its leg, is refused by name.
#[test]
fn bad_maneuver_epochs_are_refused_by_name() {
    let spec = sim_host::tour::nominal::builtin().unwrap().spec;
    for (text, want) in [
        (
            "EU2 = \"2030-09-20T00:00:00 TDB\"",
            "timeline.maneuver_epochs.EU2 = \"2030-09-20T00:00:00 TDB\": the tour has no maneuver \"EU2\" (maneuvers: EU1)",
        ),
        (
            "EU1 = \"2030-09-16T00:00:00 TDB\"",
            "timeline.maneuver_epochs.EU1 = \"2030-09-16T00:00:00 TDB\": off its leg: it must lie between the C/As of 6E1",
        ),
        ("EU1 = \"2030-13-01\"", "timeline.maneuver_epochs.EU1 = \"2030-13-01\": "),
    ] {
        let s = Scenario::parse(&format!("[timeline]\nmaneuver_epochs = {{ {text} }}\n"), "t.toml").unwrap();
        let e = s.moved_maneuvers(&spec).unwrap_err();
        assert!(matches!(e, ScenarioError::Maneuver { .. }) && e.to_string().starts_with(want), "{e}");
    }
}

/// Every point of a run is flown with TCM epochs the rules accept on the
/// nominal its own EU1 epoch makes, each TCM in the interval it started
/// in; the EU1 epochs stay in their window.
#[test]
fn every_evaluated_point_meets_the_timeline_rules() {
    let out = dir("points");
    let r = optimise(&out).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let all = entries(&out);
    assert_eq!(all.len(), 8);
    let base = Scenario::reference();
    let eu1 = parse_epoch("2030-09-19T12:00:00").unwrap().0;
    let moved: Vec<f64> = all.iter().map(|e| parse_epoch(e["detail"]["maneuver_epochs"]["EU1"].as_str().unwrap()).unwrap().0).collect();
    assert!(moved.iter().any(|&t| t != eu1), "EU1 never moved");
    for (e, t) in all.iter().zip(&moved) {
        assert!(e["detail"]["refused"].is_null(), "{e}");
        assert!((t - eu1).abs() <= 3.0 * 86_400.0, "{e}");
        let mut s = base.clone();
        s.timeline.maneuver_epochs = [("EU1".to_string(), e["detail"]["maneuver_epochs"]["EU1"].as_str().unwrap().to_string())].into();
        let flown = Campaign::flown_nominal(&s).unwrap();
        s.timeline.tcm_epochs = e["detail"]["tcm_epochs"].as_array().unwrap().iter().map(|x| x.as_str().unwrap().to_string()).collect();
        let opps = check_timeline(flown.nominal(), &s.uplink().unwrap()).unwrap_or_else(|err| panic!("evaluation {}: {err}", e["index"]));
        let before: Vec<&str> = opps.iter().map(|o| o.before.as_str()).collect();
        assert_eq!(before, ["6E1", "6E1", "7E2", "7E2", "8C1"]);
    }
}

/// SIGINT during the fourth evaluation: exit 130, three evaluations
/// logged; the same command then replays them and ends where a run never
/// stopped ends, bit for bit.
#[test]
fn a_run_stopped_by_sigint_resumes_to_the_same_answer() {
    let whole = dir("whole");
    assert!(optimise(&whole).output().unwrap().status.success());
    let stopped = dir("stopped");
    let mut child = optimise(&stopped).stderr(Stdio::piped()).spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut told = String::new();
    // Read to the end: a closed pipe would fail the child's next line.
    for line in BufReader::new(stderr).lines() {
        let line = line.unwrap();
        if line.starts_with("evaluation 3 ") {
            // SAFETY: a signal to our own child.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        }
        told.push_str(&line);
        told.push('\n');
    }
    let status = child.wait().unwrap();
    assert!(told.contains("interrupted: the evaluations so far are in"), "{told}");
    assert_eq!(status.code(), Some(130));
    let logged = entries(&stopped).len();
    assert!((3..8).contains(&logged), "{logged}");
    let r = optimise(&stopped).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success() && err.contains(&format!("resuming: {logged} evaluations")), "{err}");
    assert_eq!(entries(&stopped), entries(&whole));
    let best = |d: &Path| -> serde_json::Value {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("result.json")).unwrap()).unwrap();
        v["best"].clone()
    };
    assert_eq!(best(&stopped), best(&whole));
    assert_eq!(
        std::fs::read_to_string(stopped.join("scenario.toml")).unwrap(),
        std::fs::read_to_string(whole.join("scenario.toml")).unwrap()
    );
}

/// J and the constraint at a point are the same bits on 1 and 2 threads.
#[test]
fn an_evaluation_does_not_depend_on_the_thread_count() {
    let mut s = Scenario::reference();
    s.optimise.samples = 20;
    let run = Run::prepare(s, Law::Dg).unwrap();
    let u: Vec<f64> = run.start.iter().map(|x| 0.5 * x + 0.25).collect();
    let at = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run.evaluate(&u)).unwrap()
    };
    let (a, b) = (at(1), at(2));
    assert_eq!(a.objective.to_bits(), b.objective.to_bits());
    assert_eq!(a.constraint.to_bits(), b.constraint.to_bits());
    assert_eq!(a.detail, b.detail);
}
