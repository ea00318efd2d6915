//! Tours from a file: bad files are refused before any design with the
//! entry named, an infeasible tour says which leg or flyby fails and by how
//! much, and the shipped second tour designs and meets every target on
//! its legs.

use guidance_core::Epoch;
use sim_host::physics::ephemeris::{AnalyticEphemeris, DAY_S};
use sim_host::physics::propagate::{ApproachSpec, Maneuver};
use sim_host::tour::file::EUROPA_TOML;
use sim_host::tour::nominal::{design_tolerances, Shooting, TourSpec};

/// The Europa tour file with `from` replaced by `to` (once, checked).
fn edited(from: &str, to: &str) -> String {
    assert_eq!(EUROPA_TOML.matches(from).count(), 1, "{from:?} must appear once in the Europa tour");
    EUROPA_TOML.replacen(from, to, 1)
}

fn refused(text: &str) -> String {
    TourSpec::parse(text, "bad.toml").expect_err("the tour must be refused").to_string()
}

#[test]
fn an_unknown_moon_is_named() {
    let e = refused(&edited("moon = \"callisto\"", "moon = \"amalthea\""));
    assert!(e.contains("bad.toml") && e.contains("flyby[3] (8C1).moon") && e.contains("amalthea"), "{e}");
}

#[test]
fn flybys_out_of_order_are_named() {
    let e = refused(&edited("ca_tdb = \"2030-10-01T18:00:00\"", "ca_tdb = \"2030-09-10T00:00:00\""));
    assert!(e.contains("flyby[2] (7E2).ca_tdb") && e.contains("is not after flyby[1] (6E1).ca_tdb"), "{e}");
    let e = refused(&edited("end_tdb = \"2030-10-15T00:00:00\"", "end_tdb = \"2030-10-10T00:00:00\""));
    assert!(e.contains("end_tdb") && e.contains("8C1"), "{e}");
    let e = refused(&edited("epoch_tdb = \"2030-09-19T12:00:00\"", "epoch_tdb = \"2030-10-05T12:00:00\""));
    assert!(e.contains("maneuver[0] (EU1).epoch_tdb") && e.contains("not between 6E1 and 7E2"), "{e}");
}

#[test]
fn an_altitude_at_or_below_the_surface_is_named() {
    for alt in ["-20.0", "0.0"] {
        let e = refused(&edited("altitude_km = 1282.0", &format!("altitude_km = {alt}")));
        assert!(e.contains("flyby[0] (5G5).altitude_km") && e.contains("below the surface of ganymede"), "{e}");
    }
    // Beyond the C/A search radius (20 000 km from Ganymede's centre).
    let e = refused(&edited("altitude_km = 1282.0", "altitude_km = 18000.0"));
    assert!(e.contains("flyby[0] (5G5).altitude_km") && e.contains("at most 17368.8 km"), "{e}");
}

#[test]
fn a_latitude_or_longitude_out_of_range_is_named() {
    let e = refused(&edited("latitude_deg = -47.0", "latitude_deg = -97.0"));
    assert!(e.contains("flyby[1] (6E1).latitude_deg") && e.contains("-97"), "{e}");
    let e = refused(&edited("latitude_deg = -47.0", "latitude_deg = -47.0\nlongitude_deg = 400.0"));
    assert!(e.contains("flyby[1] (6E1).longitude_deg") && e.contains("400"), "{e}");
}

#[test]
fn unknown_keys_and_bad_maneuvers_are_named() {
    let e = refused(&edited("altitude_km = 403.0\nlatitude_deg", "altitude_m = 403.0\nlatitude_deg"));
    assert!(e.contains("altitude_m"), "{e}");
    let e = refused(&edited("after = \"6E1\"", "after = \"6E2\""));
    assert!(e.contains("maneuver[0] (EU1).after") && e.contains("\"6E2\" names no flyby"), "{e}");
    let e = refused(&edited("after = \"6E1\"", "after = \"8C1\""));
    assert!(e.contains("maneuver[0] (EU1).after") && e.contains("last flyby"), "{e}");
}

/// 13 flybys need 26 rows (a trigger and an altitude each): the flight
/// plan holds 24.
#[test]
fn more_flybys_than_the_flight_plan_holds_are_refused() {
    let mut text = String::from(
        "name = \"long\"\nspacecraft = \"X\"\ncentral_body = \"jupiter\"\nstart_tdb = \"2030-01-01\"\nend_tdb = \"2030-12-31\"\n",
    );
    for k in 0..13 {
        text += &format!("[[flyby]]\nlabel = \"G{k}\"\nmoon = \"ganymede\"\nca_tdb = \"2030-{:02}-10\"\naltitude_km = 500.0\n", k % 12 + 1);
    }
    // Order first: the 13th comes back to January; put it in late December.
    let text = text.replacen(
        "ca_tdb = \"2030-01-10\"\naltitude_km = 500.0\n[[flyby]]\nlabel = \"G1\"",
        "ca_tdb = \"2030-01-05\"\naltitude_km = 500.0\n[[flyby]]\nlabel = \"G1\"",
        1,
    );
    let text = text.replace(
        "label = \"G12\"\nmoon = \"ganymede\"\nca_tdb = \"2030-01-10\"",
        "label = \"G12\"\nmoon = \"ganymede\"\nca_tdb = \"2030-12-20\"",
    );
    let e = refused(&text);
    assert!(e.contains("13 flybys need 26") && e.contains("24") && e.contains("MAX_ROWS"), "{e}");
    // Twelve fit.
    let twelve: String = text.split("[[flyby]]\nlabel = \"G12\"").next().unwrap().to_string();
    TourSpec::parse(&twelve, "twelve.toml").unwrap();
}

/// A Callisto flyby one day after Ganymede's cannot be met: the design
/// names the leg that does not close and its mismatch, or the flyby and
/// the limit, and never returns a poor solution.
#[test]
fn an_infeasible_leg_is_named_with_its_miss() {
    let text = edited("ca_tdb = \"2030-09-17T12:00:00\"", "ca_tdb = \"2030-09-04T18:00:00\"");
    let spec = TourSpec::parse(&text, "infeasible.toml").unwrap();
    let eph = AnalyticEphemeris;
    let s = Shooting::new(spec, &eph, design_tolerances());
    let e = match s.solve(|_, _| {}) {
        Err(e) => e.to_string(),
        Ok(d) => match s.nominal(&d) {
            Err(e) => e.to_string(),
            Ok(n) => s.check(&n).expect_err("an infeasible tour must not pass its check").to_string(),
        },
    };
    let names_leg = e.contains("worst leg ") && e.contains(" km and ") && e.contains(" m/s at the match point");
    let names_flyby = e.contains("flyby 6E1") || e.contains("maneuver EU1");
    assert!(names_leg || names_flyby, "{e}");
}

/// The shipped second tour: designed from its file, every flyby's
/// altitude on its leg within 10 m, each C/A within the file's limit of
/// its planned epoch, and each leg re-propagated from its periapsis
/// reaching the next flyby's C/A at its altitude within 10 m.
#[test]
fn the_second_tour_designs_and_meets_every_target_on_its_legs() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/tour-callisto-ganymede.toml");
    let spec = TourSpec::load(std::path::Path::new(path)).unwrap();
    assert!(spec.flybys.len() >= 4 && !spec.maneuvers.is_empty());
    let eph = AnalyticEphemeris;
    let s = Shooting::new(spec.clone(), &eph, design_tolerances());
    let d = s.solve(|_, _| {}).unwrap();
    let n = s.nominal(&d).unwrap();
    s.check(&n).unwrap();
    for (e, f) in n.events.iter().zip(&spec.flybys) {
        assert!((e.altitude_km - f.altitude_km).abs() < 0.010, "{}: {} km", e.label, e.altitude_km);
        if let Some(lat) = f.latitude_deg {
            assert!((e.latitude_deg - lat).abs() < 1e-3, "{}: {}°", e.label, e.latitude_deg);
        }
        assert!((e.epoch.0 - f.epoch_guess.0).abs() <= spec.limits.max_ca_shift_days * DAY_S);
    }
    // Leg by leg, independently of the design's own report: periapsis i
    // flown with the maneuvers of its leg to an hour past periapsis i + 1.
    for i in 0..n.periapses.len() - 1 {
        let (f, next) = (&spec.flybys[i], &spec.flybys[i + 1]);
        let x = n.periapses[i].state(&eph, f.body, f.altitude_km).unwrap();
        let mans: Vec<Maneuver> =
            n.maneuvers.iter().copied().filter(|m| m.epoch.0 > n.periapses[i].epoch.0 && m.epoch.0 < n.periapses[i + 1].epoch.0).collect();
        let to = Epoch(n.periapses[i + 1].epoch.0 + 3600.0);
        let tr = s
            .prop
            .propagate(n.periapses[i].epoch, &x, &[to], &mans, &[ApproachSpec { body: next.body, max_distance_km: 2e4 }], false)
            .unwrap();
        let ca = tr.approaches.last().expect("a C/A on the leg");
        let r = ca.relative();
        let alt = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt() - next.body.radius_km();
        assert!((alt - next.altitude_km).abs() < 0.010, "leg {} → {}: C/A at {alt} km", f.label, next.label);
        assert!(
            (ca.epoch.0 - n.periapses[i + 1].epoch.0).abs() < 1.0,
            "leg {}: C/A {} s off",
            f.label,
            ca.epoch.0 - n.periapses[i + 1].epoch.0
        );
    }
}
