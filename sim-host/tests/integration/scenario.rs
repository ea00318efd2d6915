//! Scenario files: the shipped reference is the default, every shipped
//! file builds its campaign; bad ones fail with a message naming the key,
//! before any sample runs.

use sim_host::campaign::scenario::{Scenario, REFERENCE_TOML};
use sim_host::campaign::Campaign;
use sim_host::input::MissionKind;
use sim_host::libration::design::EarthMoonScenario;
use std::process::Command;

#[test]
fn the_shipped_file_is_the_default_scenario() {
    assert_eq!(Scenario::parse(REFERENCE_TOML, "europa-reference.toml").unwrap(), Scenario::default());
    // Every key optional.
    assert_eq!(Scenario::parse("", "empty.toml").unwrap(), Scenario::default());
    let c = Campaign::new(Scenario::reference()).unwrap();
    assert_eq!(c.manifest.tcms, 5);
    assert_eq!(c.manifest.flybys.iter().map(|f| f.label.as_str()).collect::<Vec<_>>(), ["5G5", "6E1", "7E2", "8C1"]);
}

#[test]
fn every_shipped_scenario_file_loads_and_builds_its_campaign() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&data).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        // Tour files are read by tests/tour.rs, other kinds below.
        let jovian = || sim_host::input::kind_of(&std::fs::read_to_string(&path).unwrap(), &name).unwrap() == MissionKind::JovianTour;
        if path.extension().is_some_and(|e| e == "toml") && !name.starts_with("tour-") && jovian() {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let c = Campaign::new(s).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let tcms = if name.starts_with("europa-") { 5 } else { 7 };
            assert_eq!(c.manifest.tcms, tcms, "{}", path.display());
            names.push(name);
        }
    }
    names.sort();
    assert_eq!(
        names,
        [
            "callisto-ganymede-errors-over-10.toml",
            "callisto-ganymede-errors-over-100.toml",
            "callisto-ganymede-reference.toml",
            "europa-explicit-tcms.toml",
            "europa-filter-camera.toml",
            "europa-latitude-targets.toml",
            "europa-perfect-knowledge.toml",
            "europa-reference.toml",
            "europa-small-dispersion-perfect-knowledge.toml",
            "europa-small-dispersion.toml"
        ]
    );
}

/// Run the CLI on `toml`; its stderr, and whether it made the output dir.
fn cli(name: &str, toml: &str) -> (String, bool) {
    let dir = std::env::temp_dir().join(format!("sim-host-scenario-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let file = dir.with_extension("toml");
    std::fs::write(&file, toml).unwrap();
    let out =
        Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["campaign", "--scenario"]).arg(&file).arg("--out").arg(&dir).output().unwrap();
    assert!(!out.status.success(), "{name}: the campaign ran");
    let _ = std::fs::remove_file(&file);
    let made = dir.exists();
    let _ = std::fs::remove_dir_all(&dir);
    (String::from_utf8_lossy(&out.stderr).into_owned(), made)
}

#[test]
fn bad_scenario_files_fail_before_any_sample_with_the_key_named() {
    for (name, toml, wants) in [
        ("negative-sigma", "[errors]\nod_radial_km = -1.0\n", &["errors.od_radial_km", "-1", "≥ 0"][..]),
        ("nan-sigma", "[errors]\neu1_pointing_deg = nan\n", &["errors.eu1_pointing_deg", "NaN"][..]),
        ("unknown-key", "[errors]\nod_radial = 1.0\n", &["unknown field", "od_radial", "line 2"][..]),
        ("unknown-top-key", "sample = 10\n", &["unknown field", "sample"][..]),
        ("missing-event", "targets = [\"6E1.altitude\", \"9G9.altitude\"]\n", &["9G9", "5G5, 6E1, 7E2, 8C1"][..]),
        ("bad-quantity", "targets = [\"6E1.longitude\"]\n", &["6E1.longitude", "unknown quantity"][..]),
        ("zero-samples", "samples = 0\n", &["samples", "≥ 1"][..]),
        ("nominal-and-tour", "nominal = \"n.json\"\ntour = \"t.toml\"\n", &["tour", "t.toml", "not both"][..]),
        ("missing-tour", "tour = \"no-such-tour.toml\"\n", &["no-such-tour.toml", "No such file"][..]),
        ("bad-law", "laws = [\"pid\"]\n", &["pid", "tg"][..]),
        ("empty", "# only a comment\n", &["sets no key", "--scenario reference"][..]),
        ("law-twice", "laws = [\"tg\", \"dg\", \"tg\"]\n", &["laws = tg", "given twice"][..]),
        ("not-toml", "seed = = 3\n", &["line 1"][..]),
        ("negative-cycle", "[timeline]\ncycle_days = -7\n", &["timeline.cycle_days"][..]),
        ("cycle-inside-cutoff", "[timeline]\ncycle_days = 2\n", &["timeline.cycle_days", "cutoff_days + min_arc_days"][..]),
        ("negative-range-sigma", "[tracking]\nrange_sigma_m = -130\n", &["tracking.range_sigma_m", "> 0"][..]),
        (
            "bad-station",
            "[tracking.station]\nname = \"x\"\nlatitude_deg = 95\nlongitude_deg = 0\nheight_m = 0\n",
            &["tracking.station.latitude_deg", "95"][..],
        ),
        ("no-measurement", "[tracking]\nground = false\n", &["tracking.ground", "no measurement"][..]),
        ("zero-gate", "[filter]\ngate_nis = 0\n", &["filter.gate_nis", "> 0"][..]),
        ("bad-nav", "nav = \"kalman\"\n", &["kalman", "surrogate"][..]),
        ("bad-linearisation", "[guidance]\ntg = \"osculating\"\n", &["osculating", "nominal", "recentred"][..]),
        ("too-many-passes", "[guidance]\npasses = 12\n", &["guidance.passes = 12", "from 1 to 8"][..]),
        ("unknown-guidance-key", "[guidance]\npass = 2\n", &["unknown field", "pass"][..]),
        // Explicit TCM epochs: each rule broken names the TCM.
        ("tcm-unreadable", "[timeline]\ntcm_epochs = [\"2030-13-45\"]\n", &["timeline.tcm_epochs: TCM 1", "2030-13-45"][..]),
        ("tcm-outside", "[timeline]\ntcm_epochs = [\"2031-01-01\"]\n", &["TCM 1", "outside the phase"][..]),
        (
            "tcm-order",
            "[timeline]\ntcm_epochs = [\"2030-09-14T10:00:00\", \"2030-09-11T02:00:00\"]\n",
            &["TCM 2 at 2030-09-11T02:00:00", "not after TCM 1"][..],
        ),
        (
            "tcm-near-ca",
            "[timeline]\ntcm_epochs = [\"2030-09-11T06:00:00\", \"2030-09-15T12:00:00\"]\n",
            &["TCM 2 at 2030-09-15T12:00:00", "3 days before the C/A of 6E1"][..],
        ),
        (
            "tcm-after-ca",
            "[timeline]\ntcm_epochs = [\"2030-09-09T00:00:00\"]\n",
            &["TCM 1", "5 days after the C/A of 5G5 (od_after_ca_days)", "min_arc_days"][..],
        ),
        (
            "tcm-arc",
            "[timeline]\ntcm_epochs = [\"2030-09-11T06:00:00\", \"2030-09-13T12:00:00\"]\n",
            &["TCM 2", "from TCM 1", "days short of min_arc_days = 0.5"][..],
        ),
    ] {
        let (err, made) = cli(name, toml);
        for w in wants {
            assert!(err.contains(w), "{name}: {w:?} not in {err:?}");
        }
        assert!(!made, "{name}: the output directory was created");
    }
}

/// The rule-based TCM epochs, given explicitly, make the same timeline
/// (arcs, cut-offs, the events prepared) as the rules themselves, and the
/// shipped file with them to the second flies the same TCM count.
#[test]
fn explicit_tcm_epochs_equal_to_the_rules_give_the_rules_timeline() {
    use sim_host::tour::uplink::{check_timeline, timeline};
    let sc = Scenario::reference();
    let n = sim_host::tour::nominal::builtin().unwrap();
    let rules = sc.uplink().unwrap();
    let by_rules = timeline(&n, &rules);
    assert_eq!(by_rules.len(), 5);
    let explicit = sim_host::tour::uplink::UplinkSettings { tcm_epochs: Some(by_rules.iter().map(|o| o.tcm).collect()), ..rules.clone() };
    assert_eq!(check_timeline(&n, &explicit).unwrap(), by_rules);
    assert_eq!(timeline(&n, &explicit), by_rules);
    // Moved by a day, TCM 3 keeps its event and its arc ends a day later.
    let mut epochs: Vec<_> = by_rules.iter().map(|o| o.tcm).collect();
    epochs[2].0 += 86_400.0;
    let moved = check_timeline(&n, &sim_host::tour::uplink::UplinkSettings { tcm_epochs: Some(epochs), ..rules }).unwrap();
    assert_eq!(moved[2].before, by_rules[2].before);
    assert_eq!(moved[2].od_end.0 - by_rules[2].od_end.0, 86_400.0);
    assert_eq!(moved[3].od_start.0 - by_rules[3].od_start.0, 86_400.0, "TCM 4's arc starts at the moved TCM 3");
    // Rounded to the second, as a scenario file writes them, the rules'
    // epochs still meet the rules (one second of tolerance); two seconds
    // past TCM 2's bound (3 days before 6E1) are refused in seconds.
    let rounded: Vec<_> = by_rules.iter().map(|o| guidance_core::Epoch(o.tcm.0.round())).collect();
    let at = |epochs: Vec<guidance_core::Epoch>| {
        check_timeline(&n, &sim_host::tour::uplink::UplinkSettings { tcm_epochs: Some(epochs), ..sc.uplink().unwrap() })
    };
    assert_eq!(at(rounded).unwrap().len(), 5);
    let mut late: Vec<_> = by_rules.iter().map(|o| o.tcm).collect();
    late[1].0 += 2.0;
    let err = at(late).unwrap_err().to_string();
    assert!(err.contains("TCM 2") && err.contains("2.0 s after the latest TCM the rules allow, 3 days before the C/A of 6E1"), "{err}");
}

/// A scenario naming the shipped Europa tour file flies the campaign of
/// the built-in nominal: designed from the file, the same timeline, the
/// same flybys to the microsecond, the same default targets.
#[test]
fn a_scenario_with_the_europa_tour_file_flies_the_built_in_campaign() {
    let tour = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tour-europa.toml");
    let built_in = Campaign::new(Scenario::reference()).unwrap();
    let from_file = Campaign::new(Scenario { tour: Some(tour.display().to_string()), ..Scenario::reference() }).unwrap();
    let (a, b) = (&built_in.manifest, &from_file.manifest);
    assert_eq!(a.timeline, b.timeline);
    assert_eq!(a.flybys, b.flybys);
    assert_eq!(built_in.nominal(), from_file.nominal());
    assert_ne!(a.fingerprint, b.fingerprint, "the scenario names its tour: another campaign");
}

#[test]
fn the_earth_moon_scenario_loads_and_other_kinds_are_refused_by_name_before_any_flight() {
    // The shipped LUMIO file is of its kind and every value checks.
    let lumio = EarthMoonScenario::lumio().unwrap();
    assert_eq!(lumio.kind, MissionKind::EarthMoon);
    let w = lumio.window().unwrap();
    assert!(w.ephemeris.0 .0 < w.arrivals.0 .0 && w.arrivals.1 .0 < w.halo.1 .0);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/lumio.toml");
    // A campaign on it is refused by its kind, naming what designs it.
    let (err, made) = cli("earth-moon", &std::fs::read_to_string(path).unwrap());
    assert!(err.contains("kind = \"earth-moon\"") && err.contains("nominal --design --scenario"), "{err}");
    assert!(!made);
    // An unknown kind is refused naming the kinds there are.
    let (err, _) = cli("mars", "kind = \"mars-sample-return\"\nseed = 3\n");
    assert!(err.contains("kind = \"mars-sample-return\"") && err.contains("\"jovian-tour\", \"earth-moon\""), "{err}");
    // The design without a kernel, or with a bad value, is refused by key
    // before anything is flown.
    let design = |toml: &str| {
        let file = std::env::temp_dir().join(format!("sim-host-em-{}-{}.toml", toml.len(), std::process::id()));
        std::fs::write(&file, toml).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
            .args(["nominal", "--design", "--scenario"])
            .arg(&file)
            .args(["--out-dir", "/nonexistent/never"])
            .output()
            .unwrap();
        let _ = std::fs::remove_file(&file);
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let text = std::fs::read_to_string(path).unwrap();
    let err = design(&text);
    assert!(err.contains("dynamics.kernel") && err.contains("--spk"), "{err}");
    let err = design(&text.replace("e = 0.65848", "e = 1.2"));
    assert!(err.contains("llo.e = 1.2") && err.contains("ellipse"), "{err}");
    let err = design(&text.replace("arrival_to = \"2024-03-17T00:00:00\"", "arrival_to = \"2025-03-20T00:00:00\""));
    assert!(err.contains("manifold.arrival_from") && err.contains("stretch_horizon_d"), "{err}");
    let err = design(&text.replace("[llo]", "[llo]\nperiod_d = 3"));
    assert!(err.contains("period_d"), "{err}");
    // A Jovian scenario is not designed through --scenario.
    let reference = concat!(env!("CARGO_MANIFEST_DIR"), "/data/europa-reference.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["nominal", "--design", "--scenario", reference]).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--tour"));
}
