//! The flight process: it answers like the in-process executive, takes the
//! ground's updates in uplink chunks as the executive does, refuses
//! foreign and malformed messages with a reason and lives on, and exits
//! cleanly when told, when terminated and when the simulator falls silent.

mod common;

use common::Flight;
use guidance_core::exec::{Executive, Guidance, Input};
use guidance_core::fixtures::{reference_fix, reference_plan};
use guidance_core::guidance_update::LawUpdate;
use guidance_core::plan::{GuidanceLaw, NavSource};
use guidance_core::tg::TgSettings;
use guidance_core::Epoch;
use hil_sim::{kind, outcome, TickRequest, SCHEMA_VERSION};
use std::time::{Duration, Instant};

#[test]
fn the_flight_process_commands_what_the_executive_commands() {
    let f = Flight::start("same", 10_000);
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let fix = reference_fix(&plan);
    let mut exec = Executive::new(plan).unwrap();
    let want = exec.step(fix.epoch, &Input::Fix(fix)).unwrap();
    let got = f.call(TickRequest { tick: 1, ..TickRequest::step(f.session, 1, fix.epoch, &Input::Fix(fix)) });
    assert_eq!(got.outcome, outcome::OK, "{}", got.message());
    assert_eq!((got.tick, got.session, got.schema), (1, f.session, SCHEMA_VERSION));
    let cmd = want.command.unwrap();
    assert_eq!((got.cmd_valid, got.cmd_tcm, got.cmd_epoch, got.cmd_dv_kms), (1, u32::from(cmd.tcm), cmd.epoch.0, cmd.dv.0));
    assert_eq!(got.status, want.status);
    assert_eq!((got.est_epoch, got.est_dx, got.est_p), (want.estimate.epoch.0, want.estimate.dx, want.estimate.p));
    // A refused input is a refusal with the executive's reason.
    let late = f.call(TickRequest::step(f.session, 2, Epoch(fix.epoch.0 - 10.0), &Input::Tick));
    assert_eq!(late.outcome, outcome::REFUSED);
    assert!(late.message().contains("before the last step"), "{}", late.message());
}

/// A guidance update in chunks changes the command as in process; a
/// corrupt one, one for another plan and one for another session are
/// refused by their reasons, and the plan's own command follows.
#[test]
fn uplinked_updates_are_applied_as_in_process_and_bad_ones_refused_by_reason() {
    let f = Flight::start("uplink", 10_000);
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let fix = reference_fix(&plan);
    let mut update = Guidance::<12, 24>::nominal(&plan, 0).unwrap();
    if let LawUpdate::Target { rows } = &mut update.law {
        rows[0].constant += 0.7;
    }
    let mut buf = vec![0u8; 1 << 16];
    let frame = update.encode(&mut buf).unwrap().to_vec();
    assert!(frame.len() > hil_sim::UPLINK_CHUNK, "the frame spans chunks ({} bytes)", frame.len());
    let send = |bytes: &[u8], session: u64| -> Vec<hil_sim::TickResponse> {
        TickRequest::uplink(session, bytes).enumerate().map(|(k, r)| f.call(TickRequest { tick: 10 + k as u64, ..r })).collect()
    };
    let command = |with: Option<&Guidance<12, 24>>| {
        let mut exec = Executive::new(plan.clone()).unwrap();
        if let Some(u) = with {
            exec.update_guidance(u).unwrap();
        }
        exec.step(fix.epoch, &Input::Fix(fix)).unwrap().command.unwrap().dv.0
    };
    let fly = || f.call(TickRequest { tick: 1, ..TickRequest::step(f.session, 1, fix.epoch, &Input::Fix(fix)) });
    let reset = || assert_eq!(f.call(TickRequest::new(f.session, 2, kind::RESET, Epoch(0.0))).outcome, outcome::OK);
    assert!(send(&frame, f.session).iter().all(|r| r.outcome == outcome::OK));
    assert_eq!(fly().cmd_dv_kms, command(Some(&update)), "the uplinked update flies as in process");
    let mut corrupt = frame.clone();
    let at = corrupt.len() / 2;
    corrupt[at] ^= 4;
    let mut foreign = update.clone();
    foreign.plan_id ^= 1;
    let foreign = foreign.encode(&mut buf).unwrap().to_vec();
    for (bytes, why) in [(&corrupt, "CRC"), (&foreign, "plan")] {
        reset();
        let replies = send(bytes, f.session);
        let last = replies.last().unwrap();
        assert_eq!(last.outcome, outcome::REFUSED, "{why}");
        assert!(last.message().contains(why), "{:?} does not say {why:?}", last.message());
        assert_eq!(fly().cmd_dv_kms, command(None), "{why}: the refused update changed nothing");
    }
    reset();
    let other = send(&frame, f.session + 1);
    assert!(other.iter().all(|r| r.outcome == outcome::MALFORMED && r.message().contains("session")), "another session's uplink");
    assert_eq!(fly().cmd_dv_kms, command(None), "another session's update changed nothing");
}

#[test]
fn foreign_and_malformed_messages_are_refused_and_the_process_lives_on() {
    let mut f = Flight::start("bad", 10_000);
    let good = TickRequest::new(f.session, 1, kind::RESET, Epoch(0.0));
    let foreign = format!("schema {}", SCHEMA_VERSION + 1);
    for (req, why) in [
        (TickRequest { schema: SCHEMA_VERSION + 1, ..good }, foreign.as_str()),
        (TickRequest { session: f.session + 1, ..good }, "session 8"),
        (TickRequest { kind: 77, ..good }, "request kind 77"),
        (TickRequest { kind: kind::MEASUREMENT, meas_type: 9, ..good }, "measurement type 9"),
        (TickRequest { kind: kind::UPLINK, uplink_len: 4096, ..good }, "uplink chunk of 4096 bytes"),
    ] {
        let r = f.call(req);
        assert_eq!(r.outcome, outcome::MALFORMED, "{why}");
        assert!(r.message().contains(why), "{:?} does not say {why:?}", r.message());
    }
    assert_eq!(f.call(good).outcome, outcome::OK);
    assert_eq!(f.call(TickRequest::new(f.session, 2, kind::SHUTDOWN, Epoch(0.0))).outcome, outcome::OK);
    assert_eq!(f.exit_code(Duration::from_secs(5)), Some(0));
}

#[test]
fn a_silent_simulator_ends_the_flight_process_within_its_timeout() {
    let mut f = Flight::start("silent", 600);
    assert_eq!(f.call(TickRequest::new(f.session, 1, kind::RESET, Epoch(0.0))).outcome, outcome::OK);
    let t0 = Instant::now();
    // Measured: exits 0.6–0.8 s after the last tick (its timeout plus one
    // 200 ms wait slice).
    assert_eq!(f.exit_code(Duration::from_secs(5)), Some(3));
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    // A new simulator and flight process on the same names start at once.
    drop(f);
    let g = Flight::start("silent", 10_000);
    assert_eq!(g.call(TickRequest::new(g.session, 1, kind::RESET, Epoch(0.0))).outcome, outcome::OK);
}

#[test]
fn sigterm_ends_the_flight_process_cleanly() {
    let mut f = Flight::start("term", 10_000);
    let pid = f.child.id().to_string();
    assert!(std::process::Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    assert_eq!(f.exit_code(Duration::from_secs(5)), Some(0));
}

/// `--help` says what the process takes; a start with flags missing names
/// every one of them in one message and exits with status 2.
#[test]
fn the_command_line_is_explained_and_every_missing_flag_named_at_once() {
    let hil = env!("CARGO_BIN_EXE_hil-sim");
    let help = std::process::Command::new(hil).arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(help.status.success() && text.contains("--plan <FILE>") && text.contains("Exit status"), "{text}");
    let bare = std::process::Command::new(hil).args(["--plan", "p.gcpl"]).output().unwrap();
    let err = String::from_utf8_lossy(&bare.stderr);
    assert_eq!(bare.status.code(), Some(2), "{err}");
    for flag in ["--prefix", "--root", "--session"] {
        assert!(err.contains(flag), "{flag}: {err}");
    }
}
