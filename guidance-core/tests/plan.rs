//! The plan: both encodings round-trip bit-exactly, every kind of corrupt
//! plan gives its typed error, and the decoder never panics on any input.
#![allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::SplitMix64;
use guidance_core::crc::crc32;
use guidance_core::fixtures::reference_plan;
use guidance_core::plan::{DecodeError, EventKind, Field, GuidanceLaw, NavSource, Plan, PlanError, RowKind, MAGIC, PLAN_VERSION};
use guidance_core::tg::TgSettings;
use guidance_core::Epoch;

fn tg_plan() -> Plan {
    reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::OnboardFilter)
}

fn frame(plan: &Plan) -> Vec<u8> {
    let mut buf = vec![0u8; 1 << 16];
    plan.encode(&mut buf).unwrap().to_vec()
}

/// Every f64 of a plan, as bits, through its JSON form (a format that
/// holds every number as text, so it sees every field).
fn bits(plan: &Plan) -> Vec<u64> {
    fn walk(v: &serde_json::Value, out: &mut Vec<u64>) {
        match v {
            serde_json::Value::Number(n) => out.push(n.as_f64().unwrap().to_bits()),
            serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            serde_json::Value::Object(o) => o.values().for_each(|x| walk(x, out)),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(&serde_json::to_value(plan).unwrap(), &mut out);
    out
}

#[test]
fn binary_frame_round_trips_bit_exactly() {
    for plan in [tg_plan(), reference_plan(GuidanceLaw::Differential { q_s2: 1e10 }, NavSource::GroundFix)] {
        let bytes = frame(&plan);
        let back = Plan::decode(&bytes).unwrap();
        assert_eq!(back, plan);
        assert_eq!(frame(&back), bytes);
        assert_eq!(bits(&back), bits(&plan));
        assert_eq!(&bytes[..4], &MAGIC);
    }
}

#[test]
fn json_round_trips_bit_exactly() {
    let plan = tg_plan();
    let text = serde_json::to_string(&plan).unwrap();
    let back: Plan = serde_json::from_str(&text).unwrap();
    back.validate().unwrap();
    assert_eq!(frame(&back), frame(&plan));
    assert!(bits(&plan).len() > 3_000, "the plan's numbers are all visited");
}

#[test]
fn frame_errors_are_typed() {
    let bytes = frame(&tg_plan());
    assert_eq!(Plan::<12, 24, 64>::decode(&bytes[..5]), Err(DecodeError::Truncated));
    assert_eq!(Plan::<12, 24, 64>::decode(&bytes[..bytes.len() - 1]), Err(DecodeError::Truncated));
    let mut long = bytes.clone();
    long.push(0);
    assert_eq!(Plan::<12, 24, 64>::decode(&long), Err(DecodeError::TrailingBytes));
    let mut magic = bytes.clone();
    magic[0] = b'X';
    assert_eq!(Plan::<12, 24, 64>::decode(&magic), Err(DecodeError::BadMagic));
    let mut version = bytes.clone();
    version[4] = 1;
    assert_eq!(Plan::<12, 24, 64>::decode(&version), Err(DecodeError::UnsupportedVersion { found: 1 }));
    let mut flipped = bytes.clone();
    flipped[100] ^= 0x10;
    assert!(matches!(Plan::<12, 24, 64>::decode(&flipped), Err(DecodeError::CrcMismatch { .. })));
    // A plan larger than the receiver's capacities is a payload error.
    assert_eq!(Plan::<4, 24, 64>::decode(&bytes), Err(DecodeError::Payload));
    // A valid frame holding an invalid plan.
    let mut plan = tg_plan();
    plan.gate_nis = -1.0;
    assert_eq!(
        Plan::<12, 24, 64>::decode(&frame(&plan)),
        Err(DecodeError::Invalid(PlanError::BadValue { field: Field::GateNis, index: 0 }))
    );
    assert!(plan.encode(&mut [0u8; 100]).is_err());
}

/// `payload` in a frame with a correct length and CRC.
fn sealed(payload: &[u8]) -> Vec<u8> {
    let mut out = b"GCPL".to_vec();
    out.extend(guidance_core::plan::PLAN_VERSION.to_le_bytes());
    out.extend(u32::try_from(payload.len()).unwrap().to_le_bytes());
    out.extend(payload);
    out.extend(guidance_core::crc::crc32(&out).to_le_bytes());
    out
}

#[test]
fn a_sealed_frame_with_an_over_long_varint_is_refused() {
    let bytes = frame(&tg_plan());
    let payload = &bytes[10..bytes.len() - 4];
    // The payload starts with the plan's version, a one-byte varint.
    assert_eq!(u16::from(payload[0]), guidance_core::plan::PLAN_VERSION);
    assert_eq!(Plan::<12, 24, 256>::decode(&sealed(payload)).unwrap(), tg_plan(), "resealing alone changes nothing");
    // The same number as two bytes: postcard reads it, the decoder refuses it.
    let mut long = vec![payload[0] | 0x80, 0x00];
    long.extend(&payload[1..]);
    assert_eq!(postcard::take_from_bytes::<u16>(&long).unwrap().0, guidance_core::plan::PLAN_VERSION);
    assert_eq!(Plan::<12, 24, 256>::decode(&sealed(&long)), Err(DecodeError::NonCanonical));
}

#[test]
fn decoding_into_a_slot_leaves_it_unchanged_when_the_frame_is_damaged() {
    let dg = reference_plan(GuidanceLaw::Differential { q_s2: 1e10 }, NavSource::GroundFix);
    let mut slot = dg.clone();
    let mut bytes = frame(&tg_plan());
    let last = bytes.len() - 1;
    for damage in [&bytes[..20], &bytes[..last]] {
        assert!(slot.decode_into(damage).is_err());
        assert_eq!(slot, dg);
    }
    bytes[500] ^= 1;
    assert!(matches!(slot.decode_into(&bytes), Err(DecodeError::CrcMismatch { .. })));
    assert_eq!(slot, dg);
    bytes[500] ^= 1;
    slot.decode_into(&bytes).unwrap();
    assert_eq!(slot, tg_plan());
}

/// Apply `edit` to the reference plan and expect `err` from validation.
fn expect(err: PlanError, edit: impl FnOnce(&mut Plan)) {
    let mut plan = tg_plan();
    edit(&mut plan);
    assert_eq!(plan.validate(), Err(err));
    // The message names what is wrong, by field and index.
    let names = match err {
        PlanError::BadValue { field, index }
        | PlanError::NotOrdered { field, index }
        | PlanError::Count { field, index, .. }
        | PlanError::MissingNode { field, index } => format!("{field:?}[{index}]"),
        PlanError::DuplicateTrigger { event } => format!("event {event}:"),
        PlanError::DuplicateRow { row } | PlanError::TriggerOnFixedEpoch { row } => format!("rows[{row}]"),
        PlanError::UnsupportedVersion { found } => format!("version {found},"),
    };
    let message = err.to_string();
    assert!(message.contains(&names), "{message:?} does not name {names}");
}

#[test]
fn each_kind_of_corrupt_plan_names_its_field() {
    use PlanError::*;
    tg_plan().validate().unwrap();
    expect(UnsupportedVersion { found: 9 }, |p| p.version = 9);
    expect(BadValue { field: Field::Law, index: 0 }, |p| p.law = GuidanceLaw::Differential { q_s2: f64::NAN });
    expect(BadValue { field: Field::Law, index: 0 }, |p| p.law = GuidanceLaw::Target(TgSettings { pivot_tol: 0.0, rank_tol: 1e-10 }));
    expect(BadValue { field: Field::ProcessNoisePsd, index: 0 }, |p| p.process_noise_psd = -1.0);
    expect(BadValue { field: Field::PriorVar, index: 4 }, |p| p.prior_var[4] = 0.0);
    expect(BadValue { field: Field::ArcPriorVar, index: 2 }, |p| p.arc_prior_var[2] = -1.0);
    expect(BadValue { field: Field::ArcPriorVar, index: 5 }, |p| p.arc_prior_var[5] = f64::NAN);
    expect(BadValue { field: Field::Start, index: 0 }, |p| p.start = Epoch(f64::NAN));
    expect(NotOrdered { field: Field::End, index: 0 }, |p| p.end = p.start);
    expect(Count { field: Field::Tcms, index: 0, found: 0, expected: 1 }, |p| p.tcms.clear());
    expect(BadValue { field: Field::TcmEpoch, index: 3 }, |p| p.tcms[3].epoch = Epoch(f64::INFINITY));
    expect(BadValue { field: Field::DgStm, index: 2 }, |p| p.tcms[2].dg_stm.0[1][4] = f64::NAN);
    expect(NotOrdered { field: Field::OdStart, index: 2 }, |p| p.tcms[2].od_start = p.tcms[1].od_start);
    expect(NotOrdered { field: Field::OdEnd, index: 1 }, |p| p.tcms[1].od_end = p.tcms[1].od_start);
    expect(NotOrdered { field: Field::TcmEpoch, index: 0 }, |p| p.tcms[0].epoch = p.tcms[0].od_end);
    expect(BadValue { field: Field::EventEpoch, index: 1 }, |p| p.events[1].epoch = Epoch(f64::NAN));
    expect(NotOrdered { field: Field::EventEpoch, index: 2 }, |p| p.events[2].epoch = p.events[1].epoch);
    expect(BadValue { field: Field::EventLabel, index: 0 }, |p| p.events[0].label.clear());
    expect(BadValue { field: Field::RowEvent, index: 5 }, |p| p.rows[5].event = 40);
    expect(BadValue { field: Field::RowKind, index: 9 }, |p| p.rows[9].kind = RowKind::State(6));
    expect(TriggerOnFixedEpoch { row: 0 }, |p| p.events[0].kind = EventKind::FixedEpoch);
    expect(BadValue { field: Field::RowWeight, index: 1 }, |p| p.rows[1].weight = f64::NAN);
    expect(Count { field: Field::RowSens, index: 2, found: 7, expected: 8 }, |p| {
        p.rows[2].sens.pop();
    });
    expect(BadValue { field: Field::RowSens, index: 3 }, |p| p.rows[3].sens[5][2] = f64::NEG_INFINITY);
    expect(DuplicateTrigger { event: 1 }, |p| p.rows[4].kind = RowKind::Trigger);
    expect(DuplicateRow { row: 2 }, |p| p.rows[2].kind = RowKind::Altitude);
    expect(Count { field: Field::Nodes, index: 0, found: 0, expected: 1 }, |p| p.nodes.clear());
    expect(NotOrdered { field: Field::NodeEpoch, index: 0 }, |p| p.nodes[0].epoch = Epoch(p.start.0 + 1.0));
    expect(NotOrdered { field: Field::NodeEpoch, index: 7 }, |p| p.nodes[7].epoch = p.nodes[6].epoch);
    expect(BadValue { field: Field::NodeNominal, index: 4 }, |p| p.nodes[4].nominal[0] = f64::NAN);
    expect(BadValue { field: Field::NodeStm, index: 4 }, |p| p.nodes[4].stm.0[5][5] = f64::NAN);
    expect(MissingNode { field: Field::TcmEpoch, index: 0 }, |p| {
        let i = p.node_at(p.tcms[0].epoch).unwrap();
        p.nodes.remove(i);
    });
}

#[test]
fn well_posedness_is_reported_per_tcm() {
    let plan = tg_plan();
    // Rows ahead of each TCM and 3 × TCMs that can still act on them.
    let expected = [(15, 24), (15, 21), (12, 18), (12, 15), (9, 12), (9, 9), (9, 6), (6, 3)];
    for (k, (rows, unknowns)) in expected.into_iter().enumerate() {
        let p = plan.posedness(k).unwrap();
        assert_eq!((p.rows, p.unknowns), (rows, unknowns), "TCM {k}");
        assert_eq!(p.over_determined(), rows > unknowns);
    }
    assert!(plan.posedness(8).is_none());
}

#[test]
fn decoder_never_panics_on_random_or_mutated_frames() {
    let mut rng = SplitMix64(31);
    let good = frame(&tg_plan());
    let mut outcomes = [0usize; 3];
    for i in 0..20_000 {
        let bytes: Vec<u8> = if i % 2 == 0 {
            // Random bytes behind a valid header, so the length and CRC
            // checks are reached.
            let n = (rng.next_u64() % 2048) as usize;
            let mut b: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            if n >= 10 {
                b[..4].copy_from_slice(&MAGIC);
                b[4..6].copy_from_slice(&PLAN_VERSION.to_le_bytes());
            }
            b
        } else {
            // A valid frame with a few payload bytes changed and the CRC
            // recomputed, so postcard and the validator see the damage.
            let mut b = good.clone();
            for _ in 0..1 + rng.next_u64() % 4 {
                let at = 10 + (rng.next_u64() as usize) % (b.len() - 14);
                b[at] = rng.next_u64() as u8;
            }
            let end = b.len() - 4;
            let crc = crc32(&b[..end]);
            b[end..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        match Plan::<12, 24, 64>::decode(&bytes) {
            Ok(p) => {
                p.validate().unwrap();
                outcomes[0] += 1;
            }
            Err(DecodeError::Payload) | Err(DecodeError::Invalid(_)) => outcomes[1] += 1,
            Err(_) => outcomes[2] += 1,
        }
    }
    // Mutations reach the payload decoder and the validator.
    assert!(outcomes[1] > 200, "{outcomes:?}");
}

/// A target horizon `H` limits TCM `k`'s rows to those of the first `H`
/// events after it (counted here from the event list directly), the
/// unknowns to the TCMs before the last of them, and the TG problem to
/// those rows; the horizon round-trips through the frame, and a frame of
/// the previous format version is refused by its version.
#[test]
fn a_target_horizon_limits_each_tcms_rows_and_round_trips() {
    let mut plan = tg_plan();
    for horizon in [1u8, 2, 3] {
        plan.horizon = horizon;
        plan.validate().unwrap();
        for (k, slot) in plan.tcms.iter().enumerate() {
            let first: Vec<usize> =
                (0..plan.events.len()).filter(|&e| plan.events[e].epoch > slot.epoch).take(usize::from(horizon)).collect();
            let expected: Vec<usize> = (0..plan.rows.len()).filter(|&i| first.contains(&usize::from(plan.rows[i].event))).collect();
            assert_eq!(plan.rows_ahead(k).collect::<Vec<_>>(), expected, "horizon {horizon}, TCM {k}");
            let last = first.iter().map(|&e| plan.events[e].epoch.0).fold(slot.epoch.0, f64::max);
            let unknowns = 3 * plan.tcms.iter().skip(k).filter(|s| s.epoch.0 < last).count();
            let p = plan.posedness(k).unwrap();
            assert_eq!((usize::from(p.rows), usize::from(p.unknowns)), (expected.len(), unknowns), "horizon {horizon}, TCM {k}");
            let mut problem = guidance_core::tg::TgProblem::<24, 12>::new();
            plan.tg_problem(k, &[1.0, -2.0, 0.5, 1e-3, 0.0, -1e-3], &mut problem);
            assert_eq!(problem.rows.len(), expected.len());
        }
        let bytes = frame(&plan);
        assert_eq!(Plan::decode(&bytes).unwrap(), plan);
    }
    // Horizon 0 is every event ahead (the posedness table above).
    plan.horizon = 0;
    assert_eq!(plan.rows_ahead(0).count(), 15);
    let mut old = frame(&plan);
    old[4..6].copy_from_slice(&2u16.to_le_bytes());
    let err = Plan::<12, 24, 256>::decode(&old).unwrap_err();
    assert_eq!(err, DecodeError::UnsupportedVersion { found: 2 });
    assert_eq!(err.to_string(), format!("plan format version 2, this software reads {PLAN_VERSION}"));
}
