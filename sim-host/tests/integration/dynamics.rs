//! The force model and the propagator against independent derivations:
//! finite differences of the acceleration, the J2 formula in the pole
//! frame, the closed-form Kepler solution, and finite differences of
//! whole propagations for the STM.
#![allow(clippy::needless_range_loop)]

use guidance_core::Epoch;
use sim_host::physics::body::{Body, J2_JUPITER, R_JUPITER_KM};
use sim_host::physics::dop853::{integrate, integrate_steps, Control, Tolerances};
use sim_host::physics::dynamics::{jupiter_pole, Dynamics, ForceSettings};
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris, DAY_S};
use sim_host::physics::propagate::{ApproachSpec, Maneuver, Propagator};

const START: f64 = 967_723_200.0;
const MU: f64 = 126_686_534.921_800_8;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn tight() -> Tolerances {
    Tolerances { rtol: 1e-13, atol: 1e-13, ..Tolerances::default() }
}

#[test]
fn jacobian_matches_central_differences_of_the_acceleration() {
    let eph = AnalyticEphemeris;
    let dynamics = Dynamics::new(&eph, ForceSettings::FULL);
    let t = START + 16.0 * DAY_S;
    let europa = eph.state(Body::Europa, Epoch(t)).unwrap();
    // Far from every moon, and 2 000 km from Europa's centre.
    for r in [[9.0e5, -3.0e5, 2.0e4], [europa[0] + 1200.0, europa[1] - 1500.0, europa[2] + 600.0]] {
        let mut g = [[0.0; 3]; 3];
        dynamics.acceleration(t, &r, Some(&mut g)).unwrap();
        // Step 1e-3 of the distance to the nearest attractor keeps the
        // truncation (δ/d)² ≈ 1e-6·… below rounding of the difference.
        let d = if r[0] == 9.0e5 { norm(&r) } else { 2000.0 };
        let h = 1e-4 * d;
        for j in 0..3 {
            let (mut p, mut m) = (r, r);
            p[j] += h;
            m[j] -= h;
            let ap = dynamics.acceleration(t, &p, None).unwrap();
            let am = dynamics.acceleration(t, &m, None).unwrap();
            let scale = (0..3).map(|i| g[i][j].abs()).fold(0.0, f64::max).max(g.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs())));
            for i in 0..3 {
                let fd = (ap[i] - am[i]) / (2.0 * h);
                assert!((fd - g[i][j]).abs() <= 1e-6 * scale, "G[{i}][{j}] at {r:?}: {fd} vs {}", g[i][j]);
            }
        }
        // A gradient of a potential: symmetric.
        for i in 0..3 {
            for j in 0..3 {
                assert!((g[i][j] - g[j][i]).abs() <= 1e-12 * g[i][i].abs().max(g[j][j].abs()));
            }
        }
    }
}

#[test]
fn j2_matches_the_textbook_components_in_the_pole_frame() {
    let eph = AnalyticEphemeris;
    let only_j2 = Dynamics::new(&eph, ForceSettings { j2: true, moons: false, sun: false });
    let point = Dynamics::new(&eph, ForceSettings::TWO_BODY);
    let t = START;
    let p = jupiter_pole(t);
    // Pole frame: z = p, x = p × ẑ normalised, y = z × x.
    let xe = {
        let c = [p[1], -p[0], 0.0];
        let n = norm(&c);
        [c[0] / n, c[1] / n, 0.0]
    };
    let ye = [p[1] * xe[2] - p[2] * xe[1], p[2] * xe[0] - p[0] * xe[2], p[0] * xe[1] - p[1] * xe[0]];
    for r in [[7.0e5, 1.0e5, 3.0e5], [-2.0e5, 4.0e5, -6.0e5]] {
        let a = only_j2.acceleration(t, &r, None).unwrap();
        let a0 = point.acceleration(t, &r, None).unwrap();
        let aj: Vec<f64> = (0..3).map(|k| a[k] - a0[k]).collect();
        let (x, y, z) = (
            (0..3).map(|k| r[k] * xe[k]).sum::<f64>(),
            (0..3).map(|k| r[k] * ye[k]).sum::<f64>(),
            (0..3).map(|k| r[k] * p[k]).sum::<f64>(),
        );
        let rn = norm(&r);
        // Vallado (8-30): a = −(3 J2 μ R²)/(2 r⁵) [x(1 − 5z²/r²), y(1 − 5z²/r²), z(3 − 5z²/r²)].
        let c = -1.5 * J2_JUPITER * MU * R_JUPITER_KM * R_JUPITER_KM / rn.powi(5);
        let w = 5.0 * z * z / (rn * rn);
        let local = [c * x * (1.0 - w), c * y * (1.0 - w), c * z * (3.0 - w)];
        let ours = [
            (0..3).map(|k| aj[k] * xe[k]).sum::<f64>(),
            (0..3).map(|k| aj[k] * ye[k]).sum::<f64>(),
            (0..3).map(|k| aj[k] * p[k]).sum::<f64>(),
        ];
        for k in 0..3 {
            assert!((ours[k] - local[k]).abs() <= 1e-9 * norm(&local), "{k}: {} vs {}", ours[k], local[k]);
        }
    }
}

/// Closed-form two-body propagation by Lagrange's f and g in the
/// eccentric-anomaly difference (Battin §4.4): solve
/// `n Δt = ΔE + σ₀/√a (1 − cos ΔE) − (1 − r₀/a) sin ΔE` by Newton.
fn kepler(x0: &[f64; 6], dt: f64) -> [f64; 6] {
    let (r0v, v0v) = ([x0[0], x0[1], x0[2]], [x0[3], x0[4], x0[5]]);
    let r0 = norm(&r0v);
    let v2 = v0v.iter().map(|v| v * v).sum::<f64>();
    let a = 1.0 / (2.0 / r0 - v2 / MU);
    let sigma0 = (0..3).map(|k| r0v[k] * v0v[k]).sum::<f64>() / MU.sqrt();
    let n = (MU / (a * a * a)).sqrt();
    let m = n * dt;
    let mut de = m;
    for _ in 0..50 {
        let f = de + sigma0 / a.sqrt() * (1.0 - de.cos()) - (1.0 - r0 / a) * de.sin() - m;
        let fp = 1.0 + sigma0 / a.sqrt() * de.sin() - (1.0 - r0 / a) * de.cos();
        de -= f / fp;
    }
    let r = a + (r0 - a) * de.cos() + sigma0 * a.sqrt() * de.sin();
    let f = 1.0 - a / r0 * (1.0 - de.cos());
    let g = dt + (a * a * a / MU).sqrt() * (de.sin() - de);
    let fdot = -(MU * a).sqrt() / (r * r0) * de.sin();
    let gdot = 1.0 - a / r * (1.0 - de.cos());
    core::array::from_fn(|k| if k < 3 { f * r0v[k] + g * v0v[k] } else { fdot * r0v[k - 3] + gdot * v0v[k - 3] })
}

/// Periapsis state of a 14-day orbit with perijove 9.5 R_J, inclined 1°.
fn fourteen_day_orbit() -> [f64; 6] {
    let rp = 9.5 * R_JUPITER_KM;
    let a = (MU * (14.0 * DAY_S / (2.0 * std::f64::consts::PI)).powi(2)).cbrt();
    let vp = (MU * (2.0 / rp - 1.0 / a)).sqrt();
    let i = 1f64.to_radians();
    [rp, 0.0, 0.0, 0.0, vp * i.cos(), vp * i.sin()]
}

#[test]
fn two_body_propagation_matches_kepler_over_45_days() {
    let eph = AnalyticEphemeris;
    let prop = Propagator { dynamics: Dynamics::new(&eph, ForceSettings::TWO_BODY), tol: tight() };
    let x0 = fourteen_day_orbit();
    let stops: Vec<Epoch> = (1..=45).map(|d| Epoch(START + d as f64 * DAY_S)).collect();
    let traj = prop.propagate(Epoch(START), &x0, &stops, &[], &[], false).unwrap();
    let mut worst: f64 = 0.0;
    for s in &traj.samples {
        let k = kepler(&x0, s.epoch.0 - START);
        worst = worst.max(norm(&(0..3).map(|i| s.state[i] - k[i]).collect::<Vec<_>>()));
    }
    assert!(worst < 1e-3, "worst position error {worst} km");
}

/// Finite-difference STM of a propagation: column j from the
/// fourth-order central stencil `[8(x(δ) − x(−δ)) − (x(2δ) − x(−2δ))]/12δ`
/// on initial component j. Its truncation is (δ/L)⁴ with L the scale of
/// the nonlinearity; its noise is the integrator's run-to-run error
/// (≈1e-6 km at rtol 1e-13 on ~1e6 km, the perturbed runs take other
/// steps) divided by δ. Each test picks δ between the two.
fn fd_stm(prop: &Propagator<'_>, t0: f64, x0: &[f64; 6], t1: f64, dr: f64, dv: f64) -> [[f64; 6]; 6] {
    let mut phi = [[0.0; 6]; 6];
    for j in 0..6 {
        let d = if j < 3 { dr } else { dv };
        let run = |s: f64| {
            let mut x = *x0;
            x[j] += s * d;
            prop.propagate(Epoch(t0), &x, &[Epoch(t1)], &[], &[], false).unwrap().samples[0].state
        };
        let (p1, m1, p2, m2) = (run(1.0), run(-1.0), run(2.0), run(-2.0));
        for i in 0..6 {
            phi[i][j] = (8.0 * (p1[i] - m1[i]) - (p2[i] - m2[i])) / (12.0 * d);
        }
    }
    phi
}

/// det Φ by LU with partial pivoting, after the similarity
/// `S Φ S⁻¹`, `S = diag(1, 1, 1, τ, τ, τ)`, τ = 1 day, which leaves the
/// determinant unchanged and brings the km/s and km blocks to one scale
/// (unscaled, the elimination itself loses ~1e-8 to the 1e10 spread).
fn det6(m: &[[f64; 6]; 6]) -> f64 {
    let tau = DAY_S;
    let scale = |i: usize| if i < 3 { 1.0 } else { tau };
    let mut a: [[f64; 6]; 6] = core::array::from_fn(|i| core::array::from_fn(|j| m[i][j] * scale(i) / scale(j)));
    let mut det = 1.0;
    for k in 0..6 {
        let p = (k..6).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs())).unwrap();
        if p != k {
            a.swap(p, k);
            det = -det;
        }
        det *= a[k][k];
        for i in k + 1..6 {
            let f = a[i][k] / a[k][k];
            for j in k..6 {
                a[i][j] -= f * a[k][j];
            }
        }
    }
    det
}

/// Φ of a Hamiltonian flow is symplectic, `Φᵀ J Φ = J`, hence det Φ = 1
/// (Liouville). Checked both ways, each to the accuracy f64 allows:
/// the symplectic residual relative to ‖Φ‖² (≤ 1e-10: entries are good to
/// ~1e-12 relative), and det Φ − 1 within 10 κ ε, κ = ‖SΦS⁻¹‖_F ‖SΦ⁻¹S⁻¹‖_F
/// with Φ⁻¹ = −J Φᵀ J: through a close flyby κ reaches 1e9, and merely
/// rounding Φ's entries to f64 moves the determinant by κ ε ≈ 1e-7, so a
/// fixed 1e-9 would test the arithmetic, not the dynamics.
fn check_symplectic(phi: &[[f64; 6]; 6]) {
    let j = |i: usize, k: usize| -> f64 {
        match (i < 3, k < 3) {
            (true, false) if k == i + 3 => 1.0,
            (false, true) if i == k + 3 => -1.0,
            _ => 0.0,
        }
    };
    let n2: f64 = phi.iter().flatten().map(|v| v * v).sum();
    let mut worst: f64 = 0.0;
    for a in 0..6 {
        for b in 0..6 {
            let mut s = 0.0;
            for i in 0..6 {
                for k in 0..6 {
                    s += phi[i][a] * j(i, k) * phi[k][b];
                }
            }
            worst = worst.max((s - j(a, b)).abs());
        }
    }
    assert!(worst <= 1e-10 * n2, "symplectic residual {worst} of ‖Φ‖² {n2}");
    let inv: [[f64; 6]; 6] = core::array::from_fn(|a| {
        core::array::from_fn(|b| -(0..6).map(|i| (0..6).map(|k| j(a, i) * phi[k][i] * j(k, b)).sum::<f64>()).sum::<f64>())
    });
    let s = |i: usize| if i < 3 { 1.0 } else { DAY_S };
    let fro = |m: &[[f64; 6]; 6]| {
        (0..6).flat_map(|i| (0..6).map(move |k| (i, k))).map(|(i, k)| (m[i][k] * s(i) / s(k)).powi(2)).sum::<f64>().sqrt()
    };
    let kappa = fro(phi) * fro(&inv);
    let det = det6(phi);
    assert!((det - 1.0).abs() <= 10.0 * kappa * f64::EPSILON, "det {det}, κ {kappa:e}");
}

fn compare_columns(phi: &[[f64; 6]; 6], fd: &[[f64; 6]; 6], tol: f64) {
    for j in 0..6 {
        let col: Vec<f64> = (0..6).map(|i| fd[i][j]).collect();
        let diff: Vec<f64> = (0..6).map(|i| phi[i][j] - fd[i][j]).collect();
        // Position and velocity rows scale differently; compare each block.
        for rows in [0..3, 3..6] {
            let n = norm(&col[rows.clone()]);
            let e = norm(&diff[rows.clone()]);
            assert!(e <= tol * n, "column {j} rows {rows:?}: {e} of {n}");
        }
    }
}

#[test]
fn two_body_stm_matches_finite_differences() {
    let eph = AnalyticEphemeris;
    let prop = Propagator { dynamics: Dynamics::new(&eph, ForceSettings::TWO_BODY), tol: tight() };
    let x0 = fourteen_day_orbit();
    let t1 = START + 10.0 * DAY_S;
    let phi = prop.propagate(Epoch(START), &x0, &[Epoch(t1)], &[], &[], true).unwrap().samples[0].stm.unwrap().0;
    // L ≈ 1e6 km (the orbit): δ = 10 km, 1e-4 km/s (≈ 90 km after 10 d)
    // give truncation ≤ 1e-16 and noise ≈ 1e-7 of the columns.
    compare_columns(&phi, &fd_stm(&prop, START, &x0, t1, 10.0, 1e-4), 1e-6);
    assert!((det6(&phi) - 1.0).abs() < 1e-9);
    check_symplectic(&phi);
}

/// A state 7 days before a 500-km Europa flyby at 3.7 km/s, found by
/// propagating the periapsis state backward in the full model.
fn flyby_leg(prop: &Propagator<'_>, eph: &AnalyticEphemeris, body: Body, alt_km: f64, vinf: f64) -> (f64, [f64; 6], f64) {
    let t_ca = START + 16.0 * DAY_S;
    let e = eph.state(body, Epoch(t_ca)).unwrap();
    let (rb, vb) = ([e[0], e[1], e[2]], [e[3], e[4], e[5]]);
    let rn = norm(&rb);
    let u: Vec<f64> = rb.iter().map(|x| x / rn).collect();
    let rp = body.radius_km() + alt_km;
    // Periapsis on the Jupiter-facing side, relative speed from v∞.
    let vp = (vinf * vinf + 2.0 * body.mu_km3_s2() / rp).sqrt();
    let vdir: Vec<f64> = vb.iter().map(|x| x / norm(&vb)).collect();
    let x: [f64; 6] = core::array::from_fn(|k| if k < 3 { rb[k] - rp * u[k] } else { vb[k - 3] - vp * vdir[k - 3] });
    let t0 = t_ca - 7.0 * DAY_S;
    let back = prop.propagate(Epoch(t_ca), &x, &[Epoch(t0)], &[], &[], false).unwrap();
    (t0, back.samples[0].state, t_ca)
}

#[test]
fn full_model_stm_through_a_flyby_matches_finite_differences() {
    let eph = AnalyticEphemeris;
    let dynamics = Dynamics::new(&eph, ForceSettings::FULL);
    let prop = Propagator { dynamics, tol: tight() };
    let (t0, x0, t_ca) = flyby_leg(&prop, &eph, Body::Europa, 500.0, 3.7);
    // rtol 1e-12: at 1e-13 the error estimate is at its rounding floor and
    // the steps it picks no longer improve the STM (det Φ − 1 ≈ 1e-9
    // instead of ≈ 1e-11).
    let tol = Tolerances { rtol: 1e-12, atol: 1e-12, ..Tolerances::default() };
    let prop = Propagator { dynamics, tol };
    let t1 = t0 + 14.0 * DAY_S;
    let spec = [ApproachSpec { body: Body::Europa, max_distance_km: 5e4 }];
    let traj = prop.propagate(Epoch(t0), &x0, &[Epoch(t1)], &[], &spec, true).unwrap();
    // The leg really passes Europa near 500 km near the planned epoch.
    let ca = traj.approaches.first().expect("the flyby is found");
    let rel = ca.relative();
    let alt = norm(&rel[..3]) - Body::Europa.radius_km();
    assert!((alt - 500.0).abs() < 1.0 && (ca.epoch.0 - t_ca).abs() < 60.0, "{alt} km at {}", ca.epoch.0 - t_ca);
    // Located where (r − r_b)·(v − v_b) vanishes: within 1 ms of the root,
    // |g| ≤ 1e-3 s × |v_rel|².
    let g = (0..3).map(|k| rel[k] * rel[3 + k]).sum::<f64>();
    assert!(g.abs() <= 1e-3 * norm(&rel[3..]).powi(2), "g = {g}");
    let phi = traj.samples[0].stm.unwrap().0;
    check_symplectic(&phi);
    // The STM run's own steps, replayed without step control for the
    // perturbed runs: the finite differences then see the same discrete
    // map as the variational equations, and the controller's run-to-run
    // noise (≈1e-3 km after the flyby's amplification) drops out. What
    // remains is rounding (≈1e-6 km) over δ and the stencil's truncation
    // (δ Φ/L)⁴ with L ≈ 2e3 km: δ = 1 km, 1e-6 km/s move the flyby by
    // ≈10 km, (10/2000)⁴ ≈ 6e-10.
    let mut y0 = [0.0; 42];
    y0[..6].copy_from_slice(&x0);
    for i in 0..6 {
        y0[6 + 7 * i] = 1.0;
    }
    let mut steps = Vec::new();
    let (_, y1, _) = integrate::<42, _>(&dynamics, t0, &y0, t1, &tol, |d| {
        steps.push(d.h);
        Control::Continue
    })
    .unwrap();
    let phi_run = sim_host::physics::dynamics::stm_of(&y1).0;
    compare_columns(&phi, &phi_run, 1e-12);
    let mut fd = [[0.0; 6]; 6];
    for j in 0..6 {
        let d = if j < 3 { 1.0 } else { 1e-6 };
        let run = |s: f64| {
            let mut x = x0;
            x[j] += s * d;
            integrate_steps::<6, _>(&dynamics, t0, &x, &steps).unwrap()
        };
        let (p1, m1, p2, m2) = (run(1.0), run(-1.0), run(2.0), run(-2.0));
        for i in 0..6 {
            fd[i][j] = (8.0 * (p1[i] - m1[i]) - (p2[i] - m2[i])) / (12.0 * d);
        }
    }
    compare_columns(&phi, &fd, 1e-6);
}

#[test]
fn maneuvers_apply_forward_and_undo_backward() {
    let eph = AnalyticEphemeris;
    let prop = Propagator { dynamics: Dynamics::new(&eph, ForceSettings::FULL), tol: tight() };
    let x0 = fourteen_day_orbit();
    let burn = Maneuver { epoch: Epoch(START + 3.0 * DAY_S), dv_kms: [1e-3, -2e-3, 5e-4] };
    let t1 = START + 6.0 * DAY_S;
    let fwd = prop.propagate(Epoch(START), &x0, &[Epoch(t1)], &[burn], &[], false).unwrap();
    let back = prop.propagate(Epoch(t1), &fwd.samples[0].state, &[Epoch(START)], &[burn], &[], false).unwrap();
    let err = norm(&(0..3).map(|k| back.samples[0].state[k] - x0[k]).collect::<Vec<_>>());
    assert!(err < 1e-3, "returned {err} km off");
    // The burn changed the trajectory by about Δv × 3 days.
    let plain = prop.propagate(Epoch(START), &x0, &[Epoch(t1)], &[], &[], false).unwrap();
    let moved = norm(&(0..3).map(|k| fwd.samples[0].state[k] - plain.samples[0].state[k]).collect::<Vec<_>>());
    assert!(moved > 100.0 && moved < 5000.0, "{moved}");
}

#[test]
fn bad_inputs_are_named_errors() {
    use sim_host::physics::propagate::PropagationError;
    let eph = AnalyticEphemeris;
    let prop = Propagator { dynamics: Dynamics::new(&eph, ForceSettings::FULL), tol: Tolerances::default() };
    let x0 = fourteen_day_orbit();
    let t1 = Epoch(START + DAY_S);
    let mut bad = x0;
    bad[4] = f64::NAN;
    assert!(matches!(prop.propagate(Epoch(START), &bad, &[t1], &[], &[], false), Err(PropagationError::NonFiniteState)));
    let burn = Maneuver { epoch: Epoch(START + 100.0), dv_kms: [f64::INFINITY, 0.0, 0.0] };
    assert!(matches!(prop.propagate(Epoch(START), &x0, &[t1], &[burn], &[], false), Err(PropagationError::BadManeuver(_))));
    // Stops out of order for the direction of travel.
    assert!(matches!(
        prop.propagate(Epoch(START), &x0, &[t1, Epoch(START + 10.0)], &[], &[], false),
        Err(PropagationError::EpochBehind(_))
    ));
    // Beyond the ephemeris: the message names the epoch and the validity.
    let far = prop.propagate(Epoch(START), &x0, &[Epoch(2.0e9)], &[], &[], false).unwrap_err().to_string();
    assert!(far.contains("outside the ephemeris validity"), "{far}");
    let zero = Propagator { dynamics: prop.dynamics, tol: Tolerances { rtol: -1.0, ..Tolerances::default() } };
    assert!(zero.propagate(Epoch(START), &x0, &[t1], &[], &[], false).unwrap_err().to_string().contains("rtol"));
}

/// A fall from rest at 10⁵ km onto a point-mass Jupiter is refused by
/// name at the first step end inside its radius: after the closed-form
/// free-fall time to r = R_J, `t(r) = √(r₀³/2μ) (√(x(1 − x)) + arccos √x)`,
/// `x = r/r₀`, and at a state on that fall (`t` of the distance reported
/// equal to its epoch within 1 ms); a start inside is refused before any
/// step.
#[test]
fn a_trajectory_into_jupiter_is_refused_at_the_crossing() {
    use sim_host::physics::propagate::PropagationError;
    let eph = AnalyticEphemeris;
    let prop = Propagator { dynamics: Dynamics::new(&eph, ForceSettings::TWO_BODY), tol: tight() };
    let (r0, mu) = (1e5, Body::Jupiter.mu_km3_s2());
    let fall = |r: f64| {
        let x = r / r0;
        (r0.powi(3) / (2.0 * mu)).sqrt() * ((x * (1.0 - x)).sqrt() + x.sqrt().acos())
    };
    let t_fall = fall(R_JUPITER_KM);
    let t0 = Epoch(9.6e8);
    let end = Epoch(t0.0 + 2.0 * DAY_S);
    match prop.propagate(t0, &[r0, 0.0, 0.0, 0.0, 0.0, 0.0], &[end], &[], &[], false) {
        Err(PropagationError::InsideJupiter { epoch_s, distance_km, .. }) => {
            let late = epoch_s - t0.0 - t_fall;
            let on_fall = fall(distance_km) - (epoch_s - t0.0);
            println!("crossing {t_fall:.1} s after the start; refused {late:.2} s after it, at {distance_km:.1} km ({on_fall:.2e} s off the fall)");
            assert!(late > 0.0 && distance_km < R_JUPITER_KM, "refused {late} s after the crossing at {distance_km} km");
            assert!(on_fall.abs() < 1e-3, "the state reported is {on_fall} s off the closed-form fall");
        }
        other => panic!("expected the fall to be refused, got {:?}", other.map(|t| t.samples.len())),
    }
    let e = prop.propagate(t0, &[5e4, 0.0, 0.0, 0.0, 1.0, 0.0], &[end], &[], &[], false).map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("is inside Jupiter: 50000.0 km from its centre, its radius 71492 km"), "{e}");
}
