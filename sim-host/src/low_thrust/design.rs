//! The low-thrust kind's nominal design, end to end: the target's
//! ephemeris from its elements, the first guess, the collocation solved
//! and its mesh refined until every segment's re-propagation meets its
//! next node, the whole arc re-propagated from departure, the thrust arcs
//! and the guidance plan (docs/METHODS.md §10.3–10.4).

use crate::low_thrust::asteroid::{Asteroid, AsteroidError};
use crate::low_thrust::collocation::OptimalControl;
use crate::low_thrust::collocation::{
    carry_multipliers, refine, repropagate, segment_errors, solve_from, CollocationError, Solved, Trajectory,
};
use crate::low_thrust::elements::{icrf_to_ecliptic, Elements};
use crate::low_thrust::scenario::{LowThrustScenario, ValueError};
use crate::low_thrust::transfer::{first_guess, moved_guess, phase, Rendezvous};
use crate::physics::dop853::Tolerances;
use crate::physics::earth_moon::MU_SUN_KM3_S2;
use crate::physics::ephemeris::{AU_KM, DAY_S};
use crate::physics::heliocentric::{HeliocentricDynamics, SolarEphemeris};
use crate::physics::time::iso_tdb;
use guidance_core::Epoch;
use nlp_ipopt::{OptionValue, Options};
use serde::{Deserialize, Serialize};

/// Why there is no design.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A scenario value.
    #[error(transparent)]
    Value(#[from] ValueError),
    /// The target's ephemeris.
    #[error(transparent)]
    Target(#[from] AsteroidError),
    /// No first guess (an epoch outside the ephemeris).
    #[error("no first guess: the departure or the target's state at {0} is not available")]
    Guess(String),
    /// The transcription.
    #[error(transparent)]
    Collocation(#[from] CollocationError),
    /// The solution could not be re-flown (an epoch outside the ephemeris).
    #[error("the solution re-flown from day {from_d} stopped before arrival")]
    Reflight {
        /// The day it was re-flown from.
        from_d: f64,
    },
    /// IPOPT ended without a solution; the worst constraint named.
    #[error("IPOPT ended with {status} after {iterations} iterations on {nodes} nodes: it could not meet {worst}")]
    NotSolved {
        /// IPOPT's status.
        status: String,
        /// Iterations.
        iterations: usize,
        /// Nodes of the mesh.
        nodes: usize,
        /// The worst constraint and its violation.
        worst: String,
    },
}

/// One solve on one mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Round {
    /// Nodes.
    pub nodes: usize,
    /// IPOPT's iterations.
    pub iterations: usize,
    /// IPOPT's status.
    pub status: String,
    /// The largest defect, NLP units.
    pub max_defect: f64,
    /// The largest boundary violation, NLP units.
    pub max_boundary: f64,
    /// The largest segment re-propagation miss, NLP units.
    pub max_segment_error: f64,
    /// Propellant, kg.
    pub propellant_kg: f64,
}

pub use crate::low_thrust::profile::DesignNode;

/// The days after departure from which the arc is re-propagated to
/// arrival (the first node at or after each).
pub const REFLIGHT_DAYS: [f64; 6] = [0.0, 30.0, 60.0, 100.0, 200.0, 400.0];

/// The arc re-propagated from one node to arrival.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reflight {
    /// The node's day after departure.
    pub from_d: f64,
    /// Miss of the target's position at arrival, km.
    pub miss_km: f64,
    /// Miss of its velocity, m/s.
    pub miss_m_s: f64,
    /// Final mass re-flown less the collocated, kg.
    pub mass_kg: f64,
}

/// A thrust arc: days from departure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThrustArc {
    /// Start, days after departure.
    pub from_d: f64,
    /// End.
    pub to_d: f64,
}

/// Osculating elements at an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ElementsAt {
    /// The epoch, s TDB past J2000.
    pub epoch_s: f64,
    /// The elements.
    pub elements: Elements,
}

/// The design as `design.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LowThrustDesign {
    /// The scenario's name.
    pub name: String,
    /// The ephemeris used.
    pub ephemeris: String,
    /// Departure, ISO TDB.
    pub departure: String,
    /// Arrival, ISO TDB.
    pub arrival: String,
    /// Time of flight, days.
    pub time_of_flight_d: f64,
    /// Propellant used, kg.
    pub propellant_kg: f64,
    /// The deterministic Δv, `∫ T/m dt` (Simpson on the nodes), m/s.
    pub delta_v_m_s: f64,
    /// Thrust arcs (throttle above one half).
    pub thrust_arcs: Vec<ThrustArc>,
    /// The solves, mesh by mesh.
    pub rounds: Vec<Round>,
    /// The arc re-propagated with the controls interpolated from the
    /// node at each of [`REFLIGHT_DAYS`] to arrival: its miss of the target.
    pub reflown: Vec<Reflight>,
    /// The target's osculating elements (heliocentric ecliptic J2000) at
    /// the first guess's departure and arrival (the thesis's baseline in
    /// the shipped scenario: what its published elements are compared with).
    pub target_elements: [ElementsAt; 2],
    /// The TCM epochs of the plan, ISO TDB.
    pub tcms: Vec<String>,
    /// The rule they follow.
    pub tcm_rule: String,
    /// The nodes.
    pub nodes: Vec<DesignNode>,
}

/// The re-propagation's tolerances (segment checks and the whole arc).
pub fn reflight_tolerances() -> Tolerances {
    Tolerances { rtol: 1e-12, atol: 1e-9, error_components: 7, h_max: 5.0 * DAY_S, max_steps: 1_000_000 }
}

/// The TCM epochs along `[t0, tf]` by the plan's rule.
pub fn tcm_epochs(s: &LowThrustScenario, t0: f64, tf: f64) -> Vec<Epoch> {
    let p = s.plan;
    let mut out = Vec::new();
    let mut t = t0 + p.first_after_d * DAY_S;
    while t <= tf - p.last_before_d * DAY_S {
        out.push(Epoch(t));
        t += p.interval_d * DAY_S;
    }
    out
}

/// Design the scenario's transfer over `ephemeris` from the first guess
/// of [`first_guess`]; `progress` hears each stage.
pub fn design(s: &LowThrustScenario, ephemeris: &dyn SolarEphemeris, progress: impl FnMut(&str)) -> Result<LowThrustDesign, DesignError> {
    design_from(s, ephemeris, None, progress)
}

/// Design the scenario's transfer over `ephemeris`, from the
/// `solved` transfer moved to the scenario's first-guess epochs
/// ([`moved_guess`], on its mesh) or, without, from [`first_guess`] on
/// a uniform mesh of `collocation.segments`; `progress` hears each stage.
pub fn design_from(
    s: &LowThrustScenario,
    ephemeris: &dyn SolarEphemeris,
    solved: Option<&[DesignNode]>,
    mut progress: impl FnMut(&str),
) -> Result<LowThrustDesign, DesignError> {
    let w = s.window()?;
    let (from, to) = w.span();
    let bodies = &s.dynamics.bodies;
    let target = Asteroid::propagate(&s.target.elements, w.elements_epoch, ephemeris, bodies, from, to)?;
    progress(&format!("{} propagated from its elements ({} to {})", s.target.name, iso_tdb(from), iso_tdb(to)));
    let srp = if s.dynamics.srp { s.spacecraft().srp_km3_s2() } else { 0.0 };
    let problem = Rendezvous {
        dynamics: HeliocentricDynamics { ephemeris, bodies, srp_km3_s2: srp },
        target: &target,
        wet_mass_kg: s.spacecraft.wet_mass_kg,
    };
    let c = s.collocation;
    let mut guess = match solved {
        Some(nodes) => moved_guess(ephemeris, &target, nodes, w.departure_guess, w.time_of_flight_guess_s),
        None => {
            let mesh: Vec<f64> = (0..=c.segments).map(|k| k as f64 / c.segments as f64).collect();
            let (m0, extra) = (s.spacecraft.wet_mass_kg, s.transfer.extra_revolutions);
            first_guess(ephemeris, &target, m0, w.departure_guess, w.time_of_flight_guess_s, extra, &mesh)
        }
    }
    .ok_or_else(|| DesignError::Guess(iso_tdb(w.departure_guess)))?;
    let mut ph = phase(
        s.spacecraft.wet_mass_kg,
        s.spacecraft.propellant_max_kg,
        w.departure,
        w.time_of_flight_s,
        w.departure_guess,
        guess.mesh.clone(),
    );
    let options = Options::quiet(c.tolerance, c.constraint_tolerance, c.max_iterations)
        .with("mu_strategy", OptionValue::Word("adaptive".into()))
        .with("limited_memory_max_history", OptionValue::Integer(c.hessian_memory));
    let tol = reflight_tolerances();
    let mut rounds = Vec::new();
    // A refined mesh starts from the last solution with its multipliers
    // carried over (IPOPT's warm start, its pushes off the bounds small).
    let warm = options
        .clone()
        .with("warm_start_init_point", OptionValue::Word("yes".into()))
        .with("warm_start_bound_push", OptionValue::Number(1e-9))
        .with("warm_start_bound_frac", OptionValue::Number(1e-9))
        .with("warm_start_slack_bound_push", OptionValue::Number(1e-9))
        .with("warm_start_slack_bound_frac", OptionValue::Number(1e-9))
        .with("warm_start_mult_bound_push", OptionValue::Number(1e-9))
        .with("mu_init", OptionValue::Number(1e-6));
    let mut start = None;
    let solved: Solved<7, 4> = loop {
        let solved = solve_from(&problem, &ph, &guess, start.as_ref(), if start.is_some() { &warm } else { &options })?;
        let errors = segment_errors(&problem, &ph, &solved.trajectory, &tol);
        let worst = errors.iter().cloned().fold(0.0, f64::max);
        let m = &solved.trajectory.states;
        let round = Round {
            nodes: ph.mesh.len(),
            iterations: solved.iterations,
            status: format!("{:?}", solved.status),
            max_defect: solved.max_defect,
            max_boundary: solved.max_boundary,
            max_segment_error: worst,
            propellant_kg: m[0][6] - m[m.len() - 1][6],
        };
        let at = errors.iter().position(|&e| e == worst).unwrap_or(0);
        let tr = &solved.trajectory;
        progress(&format!(
            "{} nodes: {} after {} iterations; departure {}, {:.2} d, propellant {:.4} kg; \
             largest defect {:.1e}, segment re-flight {:.1e} (day {:.0})",
            round.nodes,
            round.status,
            round.iterations,
            iso_tdb(Epoch(tr.start_s)),
            tr.duration_s / DAY_S,
            round.propellant_kg,
            round.max_defect,
            worst,
            tr.mesh[at] * tr.duration_s / DAY_S,
        ));
        rounds.push(round);
        if !solved.status.converged() {
            return Err(DesignError::NotSolved {
                status: format!("{:?}", solved.status),
                iterations: solved.iterations,
                nodes: ph.mesh.len(),
                worst: solved.worst,
            });
        }
        match refine(&problem, &solved.trajectory, &errors, c.mesh_tolerance) {
            Some(finer) if rounds.len() <= c.max_refinements => {
                start = Some(carry_multipliers::<7, 4>(
                    &solved.multipliers,
                    ph.mesh.len(),
                    &errors,
                    c.mesh_tolerance,
                    problem.boundary_count(),
                ));
                ph.mesh = finer.mesh.clone();
                guess = finer;
            }
            _ => break solved,
        }
    };
    let tr = &solved.trajectory;
    let (t0, tf) = (tr.start_s, tr.start_s + tr.duration_s);
    let goal = target.state(Epoch(tf))?;
    let mut reflown = Vec::new();
    for day in REFLIGHT_DAYS {
        let Some(k) = (0..tr.mesh.len()).find(|&k| tr.mesh[k] * tr.duration_s >= day * DAY_S) else { continue };
        let flown = repropagate(&problem, tr, k, &tol).ok_or(DesignError::Reflight { from_d: day })?;
        let end = flown[flown.len() - 1];
        let miss = |a: usize| ((end[a] - goal[a]).powi(2) + (end[a + 1] - goal[a + 1]).powi(2) + (end[a + 2] - goal[a + 2]).powi(2)).sqrt();
        reflown.push(Reflight {
            from_d: tr.mesh[k] * tr.duration_s / DAY_S,
            miss_km: miss(0),
            miss_m_s: 1e3 * miss(3),
            mass_kg: end[6] - tr.states[tr.states.len() - 1][6],
        });
    }
    let elements_at = |t: f64| -> Result<ElementsAt, DesignError> {
        let elements = Elements::of_state(&icrf_to_ecliptic(&target.state(Epoch(t))?), MU_SUN_KM3_S2, AU_KM)
            .map_err(|e| DesignError::Target(e.into()))?;
        Ok(ElementsAt { epoch_s: t, elements })
    };
    let nodes = design_nodes(tr);
    Ok(LowThrustDesign {
        name: s.name.clone(),
        ephemeris: ephemeris.describe(),
        departure: iso_tdb(Epoch(t0)),
        arrival: iso_tdb(Epoch(tf)),
        time_of_flight_d: tr.duration_s / DAY_S,
        propellant_kg: tr.states[0][6] - tr.states[tr.states.len() - 1][6],
        delta_v_m_s: delta_v_m_s(&nodes),
        thrust_arcs: thrust_arcs(&nodes, t0),
        rounds,
        reflown,
        target_elements: [elements_at(w.departure_guess.0)?, elements_at(w.departure_guess.0 + w.time_of_flight_guess_s)?],
        tcms: tcm_epochs(s, t0, tf).into_iter().map(iso_tdb).collect(),
        tcm_rule: format!(
            "every {} d from {} d after departure to {} d before arrival",
            s.plan.interval_d, s.plan.first_after_d, s.plan.last_before_d
        ),
        nodes,
    })
}

fn design_nodes(tr: &Trajectory<7, 4>) -> Vec<DesignNode> {
    (0..tr.mesh.len()).map(|k| DesignNode::new(tr.node_epoch(k), tr.states[k], tr.controls[k])).collect()
}

/// `∫ T/m dt` by the trapezoid on the nodes, m/s (the rocket equation's
/// `c ln(m₀/m_f)` for a constant Isp, which the report sets beside it).
fn delta_v_m_s(nodes: &[DesignNode]) -> f64 {
    nodes.windows(2).map(|p| 0.5 * (p[0].thrust_n / p[0].state[6] + p[1].thrust_n / p[1].state[6]) * (p[1].epoch_s - p[0].epoch_s)).sum()
}

/// The intervals where the throttle exceeds one half.
fn thrust_arcs(nodes: &[DesignNode], t0: f64) -> Vec<ThrustArc> {
    let on = |n: &DesignNode| (n.throttle[0].powi(2) + n.throttle[1].powi(2) + n.throttle[2].powi(2)).sqrt() > 0.5;
    let mut arcs: Vec<ThrustArc> = Vec::new();
    let mut open: Option<f64> = None;
    for n in nodes {
        match (on(n), open) {
            (true, None) => open = Some(n.epoch_s),
            (false, Some(a)) => {
                arcs.push(ThrustArc { from_d: (a - t0) / DAY_S, to_d: (n.epoch_s - t0) / DAY_S });
                open = None;
            }
            _ => {}
        }
    }
    if let (Some(a), Some(last)) = (open, nodes.last()) {
        arcs.push(ThrustArc { from_d: (a - t0) / DAY_S, to_d: (last.epoch_s - t0) / DAY_S });
    }
    arcs
}
