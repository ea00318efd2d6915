//! Deterministic reference problems (feature `fixtures`), shared by the host
//! tests, the benchmarks and the firmware image so that host and target
//! solve exactly the same inputs.
//!
//! The dynamics of the reference plan is the isotropic harmonic oscillator
//! `r̈ = −ω² r` with `ω = 2π / 12.4 d` (a 12.4-day orbit's in-plane
//! frequency; no TCM gap of the plan is near a half period, where `Φrv`
//! vanishes),
//! whose STM is closed-form and composes exactly:
//! `Φ(Δt) = [[cos ωΔt I, sin ωΔt/ω I], [−ω sin ωΔt I, cos ωΔt I]]`.
//! The target gradients `c` are drawn from a seeded generator, so every
//! row `c Φ(tⱼ, tₑ)` is consistent with the chain STMs, as an uplink built
//! from a real nominal would be.

// Test-support code: it builds fixed inputs and is never part of a flight
// image, so plain indexing of its own fixed-size arrays is allowed here.
#![allow(clippy::indexing_slicing)]

use crate::exec::NavFix;
use crate::od::{Measurement, NavState, Observable, Observer};
use crate::plan::{Event, EventKind, GuidanceLaw, NavSource, Node, Plan, RowKind, TargetRowSpec, TcmSlot, PLAN_VERSION};
use crate::tg::{TgProblem, TgSettings};
use crate::types::{Epoch, StateDev, Stm};

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, portable generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform on [−1, 1), 53-bit resolution.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64) * (2.0 / (1u64 << 53) as f64) - 1.0
    }
}

/// One day in seconds.
pub const DAY: f64 = 86_400.0;
/// Angular frequency of the reference dynamics, rad/s.
pub const OMEGA: f64 = 2.0 * core::f64::consts::PI / (12.4 * DAY);
/// Epoch of the reference phase start (2030-09-01T00:00 TDB, s past J2000).
pub const START: f64 = 967_723_200.0;

/// Closed-form STM of the reference dynamics over `dt` seconds.
pub fn oscillator_stm(dt: f64) -> Stm {
    let (s, c) = (libm::sin(OMEGA * dt), libm::cos(OMEGA * dt));
    let mut m = [[0.0; 6]; 6];
    for i in 0..3 {
        m[i][i] = c;
        m[i][i + 3] = s / OMEGA;
        m[i + 3][i] = -OMEGA * s;
        m[i + 3][i + 3] = c;
    }
    Stm(m)
}

/// `a · b` of two STMs (`a` after `b`).
pub fn compose(a: &Stm, b: &Stm) -> Stm {
    let mut m = [[0.0; 6]; 6];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..6).fold(0.0, |acc, k| acc + a.0[i][k] * b.0[k][j]);
        }
    }
    Stm(m)
}

/// The reference plan of the fixtures: 8 TCMs and 15 rows over a 44-day
/// phase with three flybys (trigger, altitude, latitude each) and a final
/// state, like the Europa phase after 5G5.
pub fn reference_plan(law: GuidanceLaw, nav: NavSource) -> Plan {
    let mut rng = SplitMix64(0x5EED_0001);
    let t0 = START;
    // (label, day, kind) of the events.
    let events = [
        ("E1", 16.0, EventKind::Flyby),
        ("E2", 30.0, EventKind::Flyby),
        ("E3", 42.0, EventKind::Flyby),
        ("end", 44.0, EventKind::FixedEpoch),
    ];
    // (arc start, arc end, TCM) in days.
    let tcm_days = [
        (1.0, 4.0, 6.0),
        (7.0, 11.0, 13.0),
        (17.0, 20.0, 22.0),
        (23.0, 25.0, 27.0),
        (31.0, 34.0, 36.0),
        (36.5, 37.0, 39.0),
        (39.5, 40.0, 40.5),
        (42.5, 43.0, 43.5),
    ];
    let end = t0 + 44.0 * DAY;
    let mut plan = Plan {
        version: PLAN_VERSION,
        law,
        horizon: 0,
        nav,
        gate_nis: 25.0,
        process_noise_psd: 1e-18,
        prior_var: [25.0, 25.0, 25.0, 1e-10, 1e-10, 1e-10],
        arc_prior_var: [0.0; 6],
        start: Epoch(t0),
        end: Epoch(end),
        tcms: heapless::Vec::new(),
        events: heapless::Vec::new(),
        rows: heapless::Vec::new(),
        nodes: heapless::Vec::new(),
    };
    let mut node_days: heapless::Vec<f64, 64> = heapless::Vec::new();
    let _ = node_days.push(0.0);
    for (k, &(a, b, t)) in tcm_days.iter().enumerate() {
        let next = tcm_days.get(k + 1).map_or(44.0, |n| n.2);
        let _ = plan.tcms.push(TcmSlot {
            od_start: Epoch(t0 + a * DAY),
            od_end: Epoch(t0 + b * DAY),
            epoch: Epoch(t0 + t * DAY),
            dg_stm: oscillator_stm((next - t) * DAY),
        });
        // Measurement nodes every 12 h inside the arc, then its end and the TCM.
        let mut d = a;
        while d < b {
            let _ = node_days.push(d);
            d += 0.5;
        }
        let _ = node_days.push(b);
        let _ = node_days.push(t);
    }
    let mut prev = 0.0;
    for d in node_days {
        let nominal = [
            7.0e5 * libm::cos(OMEGA * d * DAY),
            7.0e5 * libm::sin(OMEGA * d * DAY),
            1.0e3,
            -7.0e5 * OMEGA * libm::sin(OMEGA * d * DAY),
            7.0e5 * OMEGA * libm::cos(OMEGA * d * DAY),
            0.0,
        ];
        let _ = plan.nodes.push(Node { epoch: Epoch(t0 + d * DAY), nominal, stm: oscillator_stm((d - prev) * DAY) });
        prev = d;
    }
    for (e, &(label, day, kind)) in events.iter().enumerate() {
        let _ = plan.events.push(Event {
            label: heapless::String::try_from(label).unwrap_or_default(),
            epoch: Epoch(t0 + day * DAY),
            kind,
            free_time_s: 0.0,
        });
        let kinds: &[(RowKind, f64)] = if kind == EventKind::Flyby {
            &[(RowKind::Trigger, 1.0 / 50.0), (RowKind::Altitude, 1.0), (RowKind::Latitude, 1.0 / 1.0e-4)]
        } else {
            &[
                (RowKind::State(0), 1.0),
                (RowKind::State(1), 1.0),
                (RowKind::State(2), 1.0),
                (RowKind::State(3), 1e4),
                (RowKind::State(4), 1e4),
                (RowKind::State(5), 1e4),
            ]
        };
        for &(kind, weight) in kinds {
            // A gradient of the row's units per km and per km/s.
            let scale = 1.0 / weight;
            let c: [f64; 6] = match kind {
                RowKind::State(i) => core::array::from_fn(|j| if j == usize::from(i) { 1.0 } else { 0.0 }),
                _ => core::array::from_fn(|j| scale * rng.uniform() * if j < 3 { 1.0 } else { 1.0e4 }),
            };
            let mut sens = heapless::Vec::new();
            for slot in &plan.tcms {
                let phi = oscillator_stm(day * DAY - (slot.epoch.0 - t0));
                let _ = sens.push(core::array::from_fn(|j| (0..6).fold(0.0, |acc, i| acc + c[i] * phi.0[i][j])));
            }
            // Rates of a flyby at 5 km/s relative (ġ = v² − μ/r, the
            // latitude swept at 5 km/s over 2000 km).
            let rate = match kind {
                RowKind::Trigger => 20.0,
                RowKind::Latitude => 2.5e-3,
                _ => 0.0,
            };
            let _ = plan.rows.push(TargetRowSpec { event: e as u8, kind, weight, rate, sens });
        }
    }
    plan
}

/// The TG problem of the first TCM of [`reference_plan`] for the deviation
/// [`reference_deviation`]: 8 TCMs and 15 rows ahead.
pub fn reference_tg_problem() -> TgProblem<24, 12> {
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let mut p = TgProblem::new();
    plan.tg_problem(0, &reference_deviation(), &mut p);
    p
}

/// [`reference_tg_problem`] with the C/As of the second and third flybys
/// free, the second's window (1 µs) narrower than its shift: the worst
/// case of [`crate::tg::solve_with_times`], two eliminations and a window
/// that binds (two factorisations).
pub fn reference_tg_problem_free() -> TgProblem<24, 12> {
    let mut plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    for (e, window_s) in [(1, 1.0e-6), (2, 3600.0)] {
        if let Some(ev) = plan.events.get_mut(e) {
            ev.free_time_s = window_s;
        }
    }
    let mut p = TgProblem::new();
    plan.tg_problem(0, &reference_deviation(), &mut p);
    p
}

/// A deviation of the size of the scenario's dispersion: 5 km, 1 cm/s.
pub fn reference_deviation() -> StateDev {
    [4.0, -5.0, 3.0, 1.0e-5, -0.7e-5, 0.4e-5]
}

/// The DG reference case: deviation, STM over 7 days, q = 1e10 s².
pub fn reference_dg() -> (StateDev, Stm, f64) {
    (reference_deviation(), oscillator_stm(7.0 * DAY), 1.0e10)
}

/// The filter reference case: a state, the STM and process noise of a 6-h
/// step, and a range measurement from an Earth-like observer.
pub fn reference_filter() -> (NavState, Stm, StateDev, Measurement) {
    let mut nav = NavState::with_variances(Epoch(START), [1.0, -2.0, 0.5, 1e-6, 2e-6, -1e-6], [25.0, 25.0, 25.0, 1e-10, 1e-10, 1e-10]);
    nav.p[0][1] = 3.0;
    nav.p[1][0] = 3.0;
    let stm = oscillator_stm(0.25 * DAY);
    let nominal = [7.0e5, 1.0e4, 1.0e3, 0.0, 13.0, 0.01];
    let observer = Observer { r: [-7.4e8, 1.2e8, 4.0e7], v: [1.0, -20.0, 3.0] };
    // The range of a spacecraft 2 km off the nominal, plus 0.05 km of noise.
    let truth = [nominal[0] + 2.0, nominal[1] - 1.0, nominal[2], nominal[3], nominal[4], nominal[5]];
    let value = Observable::Range.model(&truth, &observer).map_or(f64::NAN, |(h, _)| h) + 0.05;
    let m = Measurement { epoch: Epoch(START + 0.25 * DAY), kind: Observable::Range, value, sigma: 0.13, observer };
    (nav, stm, nominal, m)
}

/// The fix the ground would uplink at the end of the first arc.
pub fn reference_fix(plan: &Plan) -> NavFix {
    NavFix { epoch: plan.tcms[0].od_end, dx: reference_deviation(), var: [1.0, 16.0, 16.0, 1e-12, 16e-12, 16e-12] }
}
