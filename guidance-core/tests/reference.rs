//! The re-centred reference: the executive's time update along uplinked
//! legs, recomputed here with nalgebra; refused updates; reset.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::SplitMix64;
use guidance_core::exec::{Executive, Input, MemoryError};
use guidance_core::fixtures::{compose, reference_plan};
use guidance_core::frame::{FrameError, MessageError};
use guidance_core::od::{process_noise, Measurement, Observable, Observer};
use guidance_core::plan::{GuidanceLaw, NavSource, Plan};
use guidance_core::reference::{Leg, ReferenceError, ReferenceUpdate};
use guidance_core::tg::TgSettings;
use guidance_core::{Epoch, Stm};
use nalgebra::{Matrix6, Vector6};

fn plan() -> Plan {
    reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::OnboardFilter)
}

/// Legs to nodes `1..=n`: the plan's STM composed with a random
/// perturbation of 1e-3 (a different linearisation), random jumps of
/// 10 km and 1 m/s, and a random covariance at node 2.
fn update(plan: &Plan, n: usize, rng: &mut SplitMix64) -> ReferenceUpdate<256> {
    let mut legs = heapless::Vec::new();
    for node in &plan.nodes[1..=n] {
        let mut e = Stm::IDENTITY;
        for row in e.0.iter_mut() {
            for v in row.iter_mut() {
                *v += 1e-3 * (rng.uniform() - 0.5);
            }
        }
        let jump = core::array::from_fn(|i| (rng.uniform() - 0.5) * if i < 3 { 20.0 } else { 2e-3 });
        legs.push(Leg { stm: compose(&e, &node.stm), jump }).unwrap();
    }
    let g = Matrix6::from_fn(|i, _| (rng.uniform() - 0.5) * if i < 3 { 3.0 } else { 3e-4 });
    let q = g * g.transpose();
    let noise = core::array::from_fn(|i| core::array::from_fn(|j| 0.5 * (q[(i, j)] + q[(j, i)])));
    ReferenceUpdate { plan_id: plan.id(), first: 1, legs, noise_node: 2, noise }
}

/// The plan, an update of its first three legs from `seed`, and an
/// executive on the plan.
fn setup(seed: u64) -> (Plan, ReferenceUpdate<256>, Executive) {
    let plan = plan();
    let u = update(&plan, 3, &mut SplitMix64(seed));
    let exec = Executive::new(plan.clone()).unwrap();
    (plan, u, exec)
}

/// A range whose σ is so large that the update leaves the prediction as
/// it is (gain ~1e-30): the executive's state after it is its time update.
fn blind_range(epoch: Epoch) -> Input {
    let observer = Observer { r: [-7.4e8, 1.2e8, 4.0e7], v: [0.0; 3] };
    Input::Measurement(Measurement { epoch, kind: Observable::Range, value: 7.5e8, sigma: 1e15, observer })
}

#[test]
fn along_recentred_legs_the_estimate_is_phi_dx_plus_jump_and_the_noise_is_added_once() {
    let plan = plan();
    let mut rng = SplitMix64(7);
    let n = 3; // a node inside the first arc
    assert!(plan.nodes[n].epoch > plan.tcms[0].od_start && plan.nodes[n].epoch < plan.tcms[0].od_end);
    let u = update(&plan, n, &mut rng);
    let mut exec = Executive::new(plan.clone()).unwrap();
    exec.update_reference(&u).unwrap();
    let est = exec.step(plan.nodes[n].epoch, &blind_range(plan.nodes[n].epoch)).unwrap().estimate;

    let mut dx = Vector6::zeros();
    let mut p = Matrix6::from_diagonal(&Vector6::from_column_slice(&plan.prior_var));
    for (k, leg) in u.legs.iter().enumerate() {
        let node = k + 1;
        let phi = Matrix6::from_fn(|i, j| leg.stm.0[i][j]);
        let dt = plan.nodes[node].epoch.0 - plan.nodes[node - 1].epoch.0;
        dx = phi * dx + Vector6::from_column_slice(&leg.jump);
        p = phi * p * phi.transpose() + process_noise(plan.process_noise_psd, dt);
        if node == usize::from(u.noise_node) {
            p += Matrix6::from_fn(|i, j| u.noise[i][j]);
        }
    }
    for i in 0..6 {
        let tol = 1e-12 * dx.amax().max(1.0);
        assert!((est.dx[i] - dx[i]).abs() < tol, "δx[{i}]: {} against {}", est.dx[i], dx[i]);
        for j in 0..6 {
            let tol = 1e-10 * (p[(i, i)] * p[(j, j)]).sqrt();
            assert!((est.p[i][j] - p[(i, j)]).abs() < tol, "P[{i}][{j}]: {} against {}", est.p[i][j], p[(i, j)]);
        }
    }
}

#[test]
fn a_bad_update_is_refused_by_name_and_changes_nothing() {
    let (plan, good, mut exec) = setup(11);
    let before: Vec<Leg> = exec.legs().to_vec();
    let mut cases: Vec<(ReferenceError, ReferenceUpdate<256>)> = Vec::new();
    let mut u = good.clone();
    u.plan_id ^= 1;
    cases.push((ReferenceError::WrongPlan { found: plan.id() ^ 1, expected: plan.id() }, u));
    let mut u = good.clone();
    u.legs[1].jump[4] = f64::NAN;
    cases.push((ReferenceError::NonFiniteLeg { node: 2 }, u));
    let mut u = good.clone();
    u.legs[2].stm.0[0][5] = f64::INFINITY;
    cases.push((ReferenceError::NonFiniteLeg { node: 3 }, u));
    let mut u = good.clone();
    u.first = 0;
    cases.push((ReferenceError::Empty, u));
    let mut u = good.clone();
    u.legs.clear();
    cases.push((ReferenceError::Empty, u));
    let mut u = good.clone();
    u.first = u16::try_from(plan.nodes.len() - 2).unwrap();
    let last = u16::try_from(plan.nodes.len()).unwrap();
    cases.push((ReferenceError::PastChain { last, nodes: last }, u));
    let mut u = good.clone();
    u.noise[0][1] += 1.0;
    cases.push((ReferenceError::BadNoise, u));
    let mut u = good.clone();
    u.noise[4][4] = -1e-9;
    cases.push((ReferenceError::BadNoise, u));
    let mut u = good.clone();
    u.noise_node = 9;
    cases.push((ReferenceError::BadNoise, u));
    for (want, u) in cases {
        assert_eq!(exec.update_reference(&u), Err(want));
        assert_eq!(exec.legs(), &before[..], "a refused update ({want}) changed the chain");
    }
    exec.update_reference(&good).unwrap();
    assert_eq!(&exec.legs()[1..4], &good.legs[..]);
    assert_eq!(exec.legs()[4], before[4], "legs past the update stay");
}

#[test]
fn reset_brings_back_the_plan_chain() {
    let (plan, u, mut exec) = setup(13);
    let nominal: Vec<Leg> = plan.nodes.iter().map(|n| Leg::nominal(n.stm)).collect();
    assert_eq!(exec.legs(), &nominal[..]);
    exec.update_reference(&u).unwrap();
    let epoch = plan.nodes[3].epoch;
    let recentred = exec.step(epoch, &blind_range(epoch)).unwrap().estimate;
    exec.reset();
    assert_eq!(exec.legs(), &nominal[..]);
    let plain = exec.step(epoch, &blind_range(epoch)).unwrap().estimate;
    // On the nominal chain the zero prior mean stays zero (up to the
    // blind range's 1e-24 km pull); along the update's jumps it does not.
    assert!(plain.dx.iter().all(|v| v.abs() < 1e-20), "{:?}", plain.dx);
    assert!(recentred.dx.iter().take(3).all(|v| v.abs() > 1e-3), "{:?}", recentred.dx);
}

/// The frame round-trips bit for bit; every corruption of it is refused by
/// its reason, and a refused frame leaves the standby slot as it was.
#[test]
fn an_update_frame_round_trips_and_a_corrupt_one_is_refused_by_reason() {
    let (_, u, _) = setup(17);
    let mut buf = vec![0u8; 1 << 16];
    let bytes = u.encode(&mut buf).unwrap().to_vec();
    let mut back = ReferenceUpdate::<256>::empty();
    back.decode_into(&bytes).unwrap();
    assert_eq!(back, u);
    assert_eq!(guidance_core::frame::frame_len(&bytes), Ok(bytes.len()));
    let mut slot = ReferenceUpdate::<256>::empty();
    for len in [0, 5, 10, bytes.len() / 2, bytes.len() - 1] {
        assert_eq!(slot.decode_into(&bytes[..len]), Err(MessageError::Frame(FrameError::Truncated)), "length {len}");
    }
    let mut long = bytes.clone();
    long.push(0);
    assert_eq!(slot.decode_into(&long), Err(MessageError::Frame(FrameError::TrailingBytes)));
    let mut magic = bytes.clone();
    magic[2] = b'G';
    assert_eq!(slot.decode_into(&magic), Err(MessageError::Frame(FrameError::BadMagic)), "a guidance update's magic");
    let mut version = bytes.clone();
    version[4] = 9;
    assert!(matches!(slot.decode_into(&version), Err(MessageError::Frame(FrameError::UnsupportedVersion { found: 9, supported: 1 }))));
    for at in [10, bytes.len() / 3, bytes.len() - 5] {
        let mut flipped = bytes.clone();
        flipped[at] ^= 0x20;
        assert!(matches!(slot.decode_into(&flipped), Err(MessageError::Frame(FrameError::CrcMismatch { .. }))), "byte {at}");
    }
    assert_eq!(slot, ReferenceUpdate::<256>::empty(), "a refused envelope wrote into the slot");
}

/// An executive's memory carries everything: restored into a fresh
/// executive of the same plan it continues bit for bit, along re-centred
/// legs; a memory of another plan or of the wrong shape is refused and
/// changes nothing.
#[test]
fn a_restored_memory_continues_bit_for_bit_and_a_foreign_one_is_refused() {
    // Three executives and five memories of a 256-node chain: more than a
    // test thread's stack in an unoptimised build.
    std::thread::Builder::new().stack_size(64 << 20).spawn(restored_memory).unwrap().join().unwrap();
}

fn restored_memory() {
    let (plan, u, mut exec) = setup(19);
    exec.update_reference(&u).unwrap();
    let e1 = plan.nodes[1].epoch;
    exec.step(e1, &blind_range(e1)).unwrap();
    let saved = exec.memory();
    let mut fresh = Executive::new(plan.clone()).unwrap();
    let before = fresh.memory();
    let mut other = plan.clone();
    other.gate_nis += 1.0;
    let foreign = Executive::new(other).unwrap().memory();
    assert_eq!(fresh.restore_memory(&foreign), Err(MemoryError::WrongPlan { found: foreign.plan_id, expected: plan.id() }));
    let mut short = saved.clone();
    short.legs.pop();
    assert_eq!(fresh.restore_memory(&short), Err(MemoryError::Shape));
    let mut nan = saved.clone();
    nan.legs[2].jump[0] = f64::NAN;
    assert_eq!(fresh.restore_memory(&nan), Err(MemoryError::Shape));
    assert_eq!(fresh.memory(), before, "a refused memory changed the executive");
    fresh.restore_memory(&saved).unwrap();
    for n in 2..=4 {
        let e = plan.nodes[n].epoch;
        let (a, b) = (exec.step(e, &blind_range(e)).unwrap(), fresh.step(e, &blind_range(e)).unwrap());
        assert_eq!(a.estimate.dx.map(f64::to_bits), b.estimate.dx.map(f64::to_bits), "node {n}");
        assert_eq!(a.estimate.p, b.estimate.p, "node {n}");
    }
    assert_eq!(exec.memory(), fresh.memory());
}
