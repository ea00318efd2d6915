//! A tour as a TOML file: the phase, the ordered flybys (moon, planned
//! C/A epoch, altitude, optional latitude and longitude, default
//! targets) and the deterministic maneuvers (leg, epoch, Δv designed or
//! fixed), read strictly (unknown keys refused) and checked entry by entry
//! against what the design and the flight code can hold, each refusal
//! naming the entry.
//!
//! Units in the file are the analyst's: km, m/s, degrees, days, ISO TDB
//! epochs. The start state is not given: the design derives it, the first
//! flyby's periapsis propagated back to `start_tdb`.

use super::MANEUVERS;
use crate::input::InputError;
use crate::physics::body::MOONS;
use crate::physics::time::{iso_tdb, parse_epoch};
use crate::tour::nominal::{DesignLimits, FlybySpec, ManeuverSpec, TargetQuantity, TourSpec};
use guidance_core::plan::MAX_ROWS;
use guidance_core::Epoch;
use serde::Deserialize;
use std::path::Path;

/// The shipped Europa phase (docs/scenarios/juice-europa.md).
pub const EUROPA_TOML: &str = include_str!("../../data/tour-europa.toml");

/// The Europa phase from its shipped file.
pub fn europa_phase() -> TourSpec {
    // The shipped file is read by a test; it cannot fail here short of a
    // broken build, and then an empty tour fails every design loudly.
    TourSpec::parse(EUROPA_TOML, "tour-europa.toml").unwrap_or_else(|_| TourSpec {
        name: String::new(),
        spacecraft: String::new(),
        start: Epoch(0.0),
        end: Epoch(0.0),
        flybys: Vec::new(),
        maneuvers: Vec::new(),
        limits: DesignLimits::default(),
    })
}

/// Closest approaches are located within this distance of the moon's
/// centre, km (the design's approach search).
pub const CA_SEARCH_KM: f64 = 2e4;

/// A tour file that cannot be designed, with the entry at fault.
#[derive(Debug, thiserror::Error)]
pub enum TourError {
    /// The file could not be read, or is not a tour's TOML.
    #[error(transparent)]
    Input(#[from] InputError),
    /// An entry out of its domain.
    #[error("{path}: {entry}: {why}")]
    Entry {
        /// The file.
        path: String,
        /// The entry, e.g. `flyby[2] (7E2).altitude_km`.
        entry: String,
        /// What is wrong, with the value and the limit.
        why: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    spacecraft: String,
    central_body: String,
    start_tdb: String,
    end_tdb: String,
    #[serde(default)]
    design: Limits,
    flyby: Vec<Flyby>,
    #[serde(default)]
    maneuver: Vec<Burn>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, default)]
struct Limits {
    max_ca_shift_days: f64,
    max_maneuver_mps: f64,
}

impl Default for Limits {
    fn default() -> Self {
        let d = DesignLimits::default();
        Limits { max_ca_shift_days: d.max_ca_shift_days, max_maneuver_mps: d.max_maneuver_mps }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Flyby {
    label: String,
    moon: String,
    ca_tdb: String,
    altitude_km: f64,
    latitude_deg: Option<f64>,
    longitude_deg: Option<f64>,
    targets: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Burn {
    label: String,
    after: String,
    epoch_tdb: String,
    dv_mps: Option<[f64; 3]>,
}

impl TourSpec {
    /// Read and check a tour file.
    pub fn load(path: &Path) -> Result<TourSpec, TourError> {
        TourSpec::parse(&crate::input::read(path)?, &path.display().to_string())
    }

    /// Parse and check `text` (named `path` in messages).
    pub fn parse(text: &str, path: &str) -> Result<TourSpec, TourError> {
        let f: File = crate::input::parse(text, path)?;
        let bad = |entry: String, why: String| TourError::Entry { path: path.into(), entry, why };
        let epoch = |entry: String, text: &str| parse_epoch(text).map_err(|e| bad(entry, e.to_string()));
        if f.central_body != "jupiter" {
            return Err(bad("central_body".into(), format!("{:?}: the dynamics are Jovian, only \"jupiter\"", f.central_body)));
        }
        let start = epoch("start_tdb".into(), &f.start_tdb)?;
        let end = epoch("end_tdb".into(), &f.end_tdb)?;
        let lim = &f.design;
        if !(lim.max_ca_shift_days.is_finite() && lim.max_ca_shift_days > 0.0) {
            return Err(bad("design.max_ca_shift_days".into(), format!("{} must be finite and > 0", lim.max_ca_shift_days)));
        }
        if !(lim.max_maneuver_mps.is_finite() && lim.max_maneuver_mps > 0.0) {
            return Err(bad("design.max_maneuver_mps".into(), format!("{} must be finite and > 0", lim.max_maneuver_mps)));
        }
        if f.flyby.len() < 2 {
            return Err(bad("flyby".into(), format!("{} given: a tour needs at least two flybys (one leg)", f.flyby.len())));
        }
        let mut flybys: Vec<FlybySpec> = Vec::new();
        let mut previous = (start, "start_tdb".to_string());
        for (i, fb) in f.flyby.iter().enumerate() {
            let entry = |key: &str| format!("flyby[{i}] ({}).{key}", fb.label);
            check_label(&fb.label).map_err(|why| bad(format!("flyby[{i}].label"), why))?;
            if flybys.iter().any(|g| g.label == fb.label) {
                return Err(bad(entry("label"), "a second flyby with this label".into()));
            }
            let body = MOONS
                .into_iter()
                .find(|b| b.name() == fb.moon)
                .ok_or_else(|| bad(entry("moon"), format!("{:?} is not a Galilean moon (io, europa, ganymede, callisto)", fb.moon)))?;
            let ca = epoch(entry("ca_tdb"), &fb.ca_tdb)?;
            if ca.0 <= previous.0 .0 {
                return Err(bad(entry("ca_tdb"), format!("{} is not after {} ({})", fb.ca_tdb, previous.1, iso_tdb(previous.0))));
            }
            previous = (ca, entry("ca_tdb"));
            let top = CA_SEARCH_KM - body.radius_km();
            if !(fb.altitude_km.is_finite() && fb.altitude_km > 0.0) {
                return Err(bad(
                    entry("altitude_km"),
                    format!("{} km is at or below the surface of {} (mean radius {} km)", fb.altitude_km, fb.moon, body.radius_km()),
                ));
            }
            if fb.altitude_km > top {
                return Err(bad(
                    entry("altitude_km"),
                    format!(
                        "{} km: a closest approach is located within {CA_SEARCH_KM} km of the centre, at most {top} km up",
                        fb.altitude_km
                    ),
                ));
            }
            if let Some(lat) = fb.latitude_deg.filter(|l| !(l.is_finite() && (-90.0..=90.0).contains(l))) {
                return Err(bad(entry("latitude_deg"), format!("{lat}° is outside [−90°, 90°]")));
            }
            if let Some(lon) = fb.longitude_deg.filter(|l| !(l.is_finite() && (-180.0..=360.0).contains(l))) {
                return Err(bad(entry("longitude_deg"), format!("{lon}° is outside [−180°, 360°]")));
            }
            let targets = match &fb.targets {
                None => {
                    let mut t = vec![TargetQuantity::Altitude];
                    t.extend(fb.latitude_deg.map(|_| TargetQuantity::Latitude));
                    t
                }
                Some(list) => list
                    .iter()
                    .map(|q| match q.as_str() {
                        "altitude" => Ok(TargetQuantity::Altitude),
                        "latitude" => Ok(TargetQuantity::Latitude),
                        other => Err(bad(entry("targets"), format!("{other:?} is not a target quantity (altitude, latitude)"))),
                    })
                    .collect::<Result<Vec<_>, _>>()?,
            };
            flybys.push(FlybySpec {
                label: fb.label.clone(),
                body,
                epoch_guess: ca,
                altitude_km: fb.altitude_km,
                latitude_deg: fb.latitude_deg,
                longitude_deg: fb.longitude_deg,
                targets,
            });
        }
        if end.0 <= previous.0 .0 {
            return Err(bad("end_tdb".into(), format!("{} is not after {} ({})", f.end_tdb, previous.1, iso_tdb(previous.0))));
        }
        let maneuvers = maneuvers(&f.maneuver, &flybys).map_err(|(entry, why)| bad(entry, why))?;
        capacity(&flybys, maneuvers.len()).map_err(|(entry, why)| bad(entry, why))?;
        let limits = DesignLimits { max_ca_shift_days: lim.max_ca_shift_days, max_maneuver_mps: lim.max_maneuver_mps };
        Ok(TourSpec { name: f.name, spacecraft: f.spacecraft, start, end, flybys, maneuvers, limits })
    }
}

/// A label is one word that a target `"<label>.altitude"` can name.
fn check_label(label: &str) -> Result<(), String> {
    if label.is_empty() || label.contains('.') || label.chars().any(char::is_whitespace) {
        return Err(format!("{label:?}: a label is one word without '.' (targets are written \"<label>.altitude\")"));
    }
    Ok(())
}

/// The maneuvers, each on the leg after the flyby it names, strictly
/// between that flyby's planned C/A and the next one's, at most one a leg.
fn maneuvers(burns: &[Burn], flybys: &[FlybySpec]) -> Result<Vec<ManeuverSpec>, (String, String)> {
    let mut out: Vec<ManeuverSpec> = Vec::new();
    for (k, b) in burns.iter().enumerate() {
        let entry = |key: &str| format!("maneuver[{k}] ({}).{key}", b.label);
        check_label(&b.label).map_err(|why| (format!("maneuver[{k}].label"), why))?;
        if out.iter().any(|m| m.label == b.label) || flybys.iter().any(|f| f.label == b.label) {
            return Err((entry("label"), "a second event with this label".into()));
        }
        let leg = flybys
            .iter()
            .position(|f| f.label == b.after)
            .ok_or_else(|| (entry("after"), format!("{:?} names no flyby of the tour", b.after)))?;
        let Some(next) = flybys.get(leg + 1) else {
            return Err((entry("after"), format!("{:?} is the last flyby: a maneuver needs a flyby after it to be designed for", b.after)));
        };
        let epoch = parse_epoch(&b.epoch_tdb).map_err(|e| (entry("epoch_tdb"), e.to_string()))?;
        let here = &flybys[leg];
        if !(epoch.0 > here.epoch_guess.0 && epoch.0 < next.epoch_guess.0) {
            return Err((entry("epoch_tdb"), format!("{} is not between {} and {} (its leg)", b.epoch_tdb, here.label, next.label)));
        }
        if let Some(m) = out.iter().find(|m| m.leg == leg) {
            return Err((entry("after"), format!("leg {} → {} already has {}: one maneuver a leg", here.label, next.label, m.label)));
        }
        if out.last().is_some_and(|m| m.epoch.0 >= epoch.0) {
            return Err((entry("epoch_tdb"), "maneuvers must be listed in time order".into()));
        }
        let fixed_dv_kms = match b.dv_mps {
            None => None,
            Some(v) if v.iter().all(|x| x.is_finite()) => Some(v.map(|x| x * 1e-3)),
            Some(v) => return Err((entry("dv_mps"), format!("{v:?} is not finite"))),
        };
        out.push(ManeuverSpec { label: b.label.clone(), leg, epoch, fixed_dv_kms });
    }
    Ok(out)
}

/// What the flight code and the campaign hold: every targeted flyby an
/// event and a trigger row plus a row per target quantity within
/// [`MAX_ROWS`] (with room for the optional end-state rows), and the
/// maneuvers within [`MANEUVERS`], whose execution errors a campaign draws.
fn capacity(flybys: &[FlybySpec], maneuvers: usize) -> Result<(), (String, String)> {
    let rows: usize = flybys.iter().filter(|f| !f.targets.is_empty()).map(|f| 1 + f.targets.len()).sum();
    if flybys.len() > MAX_ROWS || rows > MAX_ROWS {
        return Err((
            "flyby".into(),
            format!(
                "{} flybys need {rows} target and trigger rows by default: the flight plan holds {MAX_ROWS} rows and events \
                 (guidance_core::plan::MAX_ROWS)",
                flybys.len()
            ),
        ));
    }
    if maneuvers > MANEUVERS {
        return Err(("maneuver".into(), format!("{maneuvers} maneuvers: a campaign draws the execution errors of {MANEUVERS} at most")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_europa_phase_has_the_spec_epochs() {
        let t = TourSpec::parse(EUROPA_TOML, "tour-europa.toml").unwrap();
        let labels: Vec<&str> = t.flybys.iter().map(|f| f.label.as_str()).collect();
        assert_eq!(labels, ["5G5", "6E1", "7E2", "8C1"]);
        // 2030-09-01T00:00 TDB is 967 723 200 s past J2000 (time.rs checks it).
        let day = |d: f64| 967_723_200.0 + (d - 1.0) * 86_400.0;
        assert_eq!(t.start.0, day(1.0));
        assert_eq!(t.end.0, day(45.0));
        let guesses: Vec<f64> = t.flybys.iter().map(|f| f.epoch_guess.0).collect();
        assert_eq!(guesses, [day(3.75), day(17.5), day(31.75), day(43.25)]);
        assert_eq!(t.maneuvers.len(), 1);
        assert_eq!((t.maneuvers[0].leg, t.maneuvers[0].epoch.0), (1, day(19.5)));
        assert_eq!(t.flybys[1].targets, [TargetQuantity::Altitude, TargetQuantity::Latitude]);
        assert_eq!(crate::physics::body::Body::Europa, t.flybys[2].body);
    }
}
