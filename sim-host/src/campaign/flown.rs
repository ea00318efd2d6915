//! A campaign's nominal as it is flown: a stored nominal re-converged on
//! the campaign's ephemeris, or a tour designed.

use super::error::CampaignError;
use crate::campaign::scenario::Scenario;
use crate::physics::chebyshev::ChebyshevEphemeris;
use crate::physics::choice::ChosenEphemeris;
use crate::physics::dynamics::Dynamics;
use crate::physics::ephemeris::Ephemeris;
use crate::physics::propagate::Propagator;
use crate::tour::nominal::{Nominal, Shooting, TourSpec};
use std::path::Path;

/// Where a campaign's nominal comes from: a stored nominal, or a tour to
/// design.
pub(super) enum NominalSource {
    Stored(Box<Nominal>),
    Tour(String, TourSpec),
}

impl NominalSource {
    pub(super) fn of(s: &Scenario) -> Result<NominalSource, CampaignError> {
        s.check_source()?;
        let bad = |path: &str, message: String| CampaignError::Nominal { path: path.into(), message };
        match (&s.tour, &s.nominal) {
            (Some(t), _) => {
                TourSpec::load(Path::new(t)).map(|spec| NominalSource::Tour(t.clone(), spec)).map_err(|e| bad(t, e.to_string()))
            }
            (None, None) => {
                crate::tour::nominal::builtin().map(|n| NominalSource::Stored(Box::new(n))).map_err(|e| bad("built-in", e.to_string()))
            }
            (None, Some(p)) => {
                let text = std::fs::read_to_string(p).map_err(|e| bad(p, e.to_string()))?;
                serde_json::from_str(&text).map(|n| NominalSource::Stored(Box::new(n))).map_err(|e| bad(p, e.to_string()))
            }
        }
    }

    pub(super) fn spec(&self) -> &TourSpec {
        match self {
            NominalSource::Stored(n) => &n.spec,
            NominalSource::Tour(_, spec) => spec,
        }
    }

    /// The nominal: the stored one with the tour `spec` (its maneuvers
    /// moved, for [`flown_on`] to design again), or the tour `spec`
    /// designed on `eph` as `nominal --design` designs it, and checked
    /// against its limits.
    pub(super) fn nominal(self, spec: TourSpec, eph: &dyn Ephemeris) -> Result<Nominal, CampaignError> {
        match self {
            NominalSource::Stored(n) => Ok(Nominal { spec, ..*n }),
            NominalSource::Tour(path, _) => {
                let bad = |e: crate::tour::nominal::DesignError| CampaignError::Nominal { path: path.clone(), message: e.to_string() };
                let s = Shooting::new(spec, eph, crate::tour::nominal::design_tolerances());
                let n = s.solve(|_, _| {}).and_then(|d| s.nominal(&d)).map_err(bad)?;
                s.check(&n).map_err(bad)?;
                Ok(n)
            }
        }
    }
}

/// The nominal as the campaign flies it: re-converged on `eph` from its
/// stored design, since its legs meet only on the ephemeris they were
/// shot on ([`Shooting::reconverge`]). With `moved` maneuvers (their new
/// epochs in `stored.spec`) that is a new design from the stored one,
/// checked against the tour's limits.
pub(super) fn flown_on(stored: Nominal, eph: &dyn Ephemeris, moved: &[&str]) -> Result<Nominal, CampaignError> {
    let path = if moved.is_empty() {
        "re-converged on the tabulated ephemeris".to_string()
    } else {
        format!("designed again with {} moved", moved.join(", "))
    };
    let bad = |e: crate::tour::nominal::DesignError| CampaignError::Nominal { path: path.clone(), message: e.to_string() };
    let shooting =
        Shooting { spec: stored.spec.clone(), prop: Propagator { dynamics: Dynamics::new(eph, stored.forces), tol: stored.tolerances } };
    let design = shooting.reconverge(&stored.design()).map_err(bad)?;
    let n = shooting.nominal(&design).map_err(bad)?;
    if !moved.is_empty() {
        shooting.check(&n).map_err(bad)?;
    }
    Ok(n)
}

/// A campaign's nominal as it is flown: loaded or designed, with the
/// scenario's moved maneuvers ([`Scenario::moved_maneuvers`]), converged on
/// the ephemeris tabulated over the phase ([`crate::campaign::Campaign::flown_nominal`]).
pub struct FlownNominal {
    pub(super) nominal: Nominal,
    pub(super) eph: ChebyshevEphemeris<ChosenEphemeris>,
    /// The scenario it was made for, less what does not make a nominal.
    pub(super) made_for: serde_json::Value,
}

impl FlownNominal {
    /// The nominal.
    pub fn nominal(&self) -> &Nominal {
        &self.nominal
    }

    /// The tabulated ephemeris it was converged on.
    pub fn ephemeris(&self) -> &dyn Ephemeris {
        &self.eph
    }

    /// What of `s` makes the nominal: its source, ephemeris and maneuver epochs.
    pub(super) fn key(s: &Scenario) -> serde_json::Value {
        serde_json::json!([s.nominal, s.tour, s.timeline.maneuver_epochs, s.ephemeris])
    }
}
