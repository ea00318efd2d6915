//! The fault drivers at small counts, so that a regression fails here: the
//! decoders under mutation break no property and count the same on one
//! thread as on two; the driver itself sees a panic and a broken property;
//! a campaign survives killed flight processes and its own kills.
//!
//! The kill tests need `sim-host` (feature ipc-link) and `hil-sim` beside
//! the `faults` binary, as the workspace test build makes them.

use faults::fuzz::{self, Target, Verdict};
use faults::mutate::{self, Shape, OPS};
use std::path::{Path, PathBuf};
use std::process::Command;

fn faults(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_faults")).args(args).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{text}");
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}

/// The count lines of a fuzz run (not its timings).
fn counts(text: &str) -> Vec<String> {
    text.lines().filter(|l| l.starts_with("  ")).map(str::to_string).collect()
}

#[test]
fn every_decoder_under_mutation_breaks_nothing_and_counts_alike_on_any_thread_count() {
    let (ok, two) = faults(&["fuzz", "--inputs", "3000", "--seed", "7", "--threads", "2"]);
    assert!(ok, "a property broke");
    for name in faults::targets::NAMES {
        assert!(two.contains(&format!("\n{name}: 3000 inputs")), "{name} ran");
    }
    assert_eq!(two.matches("         0  panics").count(), 6);
    assert_eq!(two.matches("         0  properties broken").count(), 6);
    // Each decoder met both kinds of input: refused and accepted anew.
    for name in faults::targets::NAMES {
        let block = two.split(&format!("\n{name}: ")).nth(1).unwrap().split("\n\n").next().unwrap();
        assert!(block.contains("refused") || block.contains("malformed"), "{name}: nothing refused");
        assert!(block.contains("accepted: a new"), "{name}: no new valid input accepted");
    }
    let (ok, one) = faults(&["fuzz", "--inputs", "3000", "--seed", "7", "--threads", "1"]);
    assert!(ok);
    assert_eq!(counts(&one), counts(&two), "the counts depend on the thread count");
}

/// A decoder that takes every input and re-encodes it wrongly, and
/// panics on inputs that start with 0xFF.
struct Broken(Vec<Vec<u8>>);

impl Target for Broken {
    fn corpus(&self) -> &[Vec<u8>] {
        &self.0
    }
    fn shape(&self) -> Shape {
        Shape { length_at: None, fixed_size: false }
    }
    fn reseal(&self, _: &mut Vec<u8>, _: bool) -> bool {
        false
    }
    fn check(&mut self, input: &[u8], _: bool) -> Verdict {
        assert_ne!(input.first(), Some(&0xFF), "a planted panic");
        Verdict::unless("accepted", input == self.0[0].as_slice(), || "re-encodes to other bytes".into())
    }
}

#[test]
fn the_driver_counts_panics_and_broken_properties() {
    let make = || -> Box<dyn Target> { Box::new(Broken(vec![vec![0xFF; 16], vec![1; 16]])) };
    let r = fuzz::run("broken", &make, 400, 3, 2, &|_, _| {});
    assert_eq!(r.inputs, 400);
    assert!(r.panics > 0, "planted panics seen");
    let accepted = r.outcomes.values().sum::<u64>();
    assert_eq!(accepted + r.panics, 400);
    assert!(r.violation_count > r.panics, "mutated inputs that do not re-encode are violations");
    assert!(!r.violations.is_empty());
}

#[test]
fn the_mutator_is_seeded_and_keeps_a_fixed_size() {
    let base: Vec<u8> = (0..200u8).collect();
    for (k, &op) in OPS.iter().enumerate() {
        let mut changed = 0;
        for i in 0..50 {
            let (mut a, mut b) = (base.clone(), base.clone());
            let (mut r1, mut r2) = (mutate::rng(5, "x", i), mutate::rng(5, "x", i));
            mutate::apply(&mut r1, op, &mut a, &[9; 64], Shape { length_at: Some(6), fixed_size: false });
            mutate::apply(&mut r2, op, &mut b, &[9; 64], Shape { length_at: Some(6), fixed_size: false });
            assert_eq!(a, b, "{op:?}: same seed, same input");
            changed += usize::from(a != base);
            let mut f = base.clone();
            mutate::apply(&mut mutate::rng(5, "x", i), op, &mut f, &[9; 64], Shape { length_at: Some(6), fixed_size: true });
            assert_eq!(f.len(), base.len(), "{op:?} kept the size");
        }
        assert!(changed >= 25, "{op:?} (kind {k}) changed only {changed} of 50 inputs");
    }
}

fn beside_faults(name: &str) -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_faults")).with_file_name(name)
}

fn needs_binaries() {
    for b in ["sim-host", "hil-sim"] {
        assert!(
            beside_faults(b).exists(),
            "{} missing: cargo test --workspace --features sim-host/ipc-link builds it",
            beside_faults(b).display()
        );
    }
}

#[test]
fn a_campaign_survives_flight_processes_killed_and_stopped_at_random_instants() {
    needs_binaries();
    let (ok, text) = faults(&["kill-flight", "--kills", "8", "--stops", "1", "--samples", "24", "--gap-ms", "300", "--seed", "3"]);
    assert!(ok, "{text}");
    assert!(text.contains("1 SIGSTOPs delivered"), "{text}");
}

#[test]
fn a_campaign_killed_at_random_instants_resumes_to_the_uninterrupted_result() {
    needs_binaries();
    let (ok, text) = faults(&["kill-campaign", "--kills", "6", "--samples", "24", "--seed", "3"]);
    assert!(ok, "{text}");
}
