//! The request's image in shared memory and its canonical form: the byte
//! image is the `repr(C)` memory itself, every request the simulator
//! writes is canonical, and the flight software refuses any other image
//! of a message without changing its executive.

use guidance_core::exec::Input;
use guidance_core::fixtures::{reference_fix, reference_plan};
use guidance_core::plan::{GuidanceLaw, NavSource};
use guidance_core::tg::TgSettings;
use guidance_core::Epoch;
use hil_sim::flight::Flight;
use hil_sim::{kind, outcome, TickRequest, REQUEST_BYTES};

/// A request whose every byte differs from its neighbours'.
fn patterned() -> TickRequest {
    let mut b = [0u8; REQUEST_BYTES];
    for (k, v) in b.iter_mut().enumerate() {
        *v = (k * 131 % 251) as u8;
    }
    TickRequest::from_bytes(&b)
}

#[test]
fn the_byte_image_is_the_memory_layout() {
    assert_eq!(core::mem::size_of::<TickRequest>(), REQUEST_BYTES, "no padding");
    let r = patterned();
    // SAFETY: TickRequest is repr(C) of integers, floats and bytes with no
    // padding (size checked above): every byte is initialised.
    let raw = unsafe { core::slice::from_raw_parts((&r as *const TickRequest).cast::<u8>(), REQUEST_BYTES) };
    assert_eq!(&r.to_bytes()[..], raw);
    assert_eq!(TickRequest::from_bytes(&r.to_bytes()).to_bytes(), r.to_bytes());
    assert_eq!(r.fix_dx[2].to_bits().to_le_bytes(), raw[24 + 16 + 16..24 + 16 + 24], "fields in declaration order");
}

#[test]
fn what_the_simulator_writes_is_canonical() {
    let fix = reference_fix(&reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix));
    let mut reqs = vec![
        TickRequest::step(9, 1, Epoch(1.0e9), &Input::Tick),
        TickRequest::step(9, 2, Epoch(1.0e9), &Input::Fix(fix)),
        TickRequest::new(9, 3, kind::RESET, Epoch(0.0)),
        TickRequest::new(9, 4, kind::SHUTDOWN, Epoch(0.0)),
    ];
    reqs.extend(TickRequest::uplink(9, &[7u8; 2500]));
    for r in &reqs {
        assert_eq!(r.canonical().unwrap().to_bytes(), r.to_bytes(), "kind {}", r.kind);
    }
}

#[test]
fn a_non_canonical_image_is_malformed_and_changes_nothing() {
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let mut flight = Flight::new(plan.clone(), 9).unwrap();
    let before = flight.exec.memory();
    let tick = TickRequest::step(9, 1, plan.start, &Input::Tick);
    let mut cases = Vec::new();
    // A tick carrying a fix's number; a reset with an epoch; a reserved
    // word set; an uplink chunk with a byte past its length.
    cases.push(TickRequest { fix_dx: [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], ..tick });
    cases.push(TickRequest { epoch: 5.0, ..TickRequest::new(9, 1, kind::RESET, Epoch(0.0)) });
    cases.push(TickRequest { reserved: 1, ..tick });
    let mut chunk = TickRequest::uplink(9, &[1u8; 10]).next().unwrap();
    chunk.uplink[10] = 1;
    cases.push(chunk);
    cases.push(TickRequest { uplink_last: 2, ..TickRequest::uplink(9, &[1u8; 10]).next().unwrap() });
    for r in &cases {
        let reply = flight.answer(r);
        assert_eq!(reply.outcome, outcome::MALFORMED, "{}", reply.message());
        assert_eq!(flight.exec.memory(), before);
    }
    // The canonical tick itself is taken.
    assert_eq!(flight.answer(&tick).outcome, outcome::OK);
}
