//! The fuzz driver: `n` mutated inputs per decoder over threads, each
//! checked for a panic, its time, and the decoder's verdict; the counts
//! per outcome, the violations and the slowest input come back.
//!
//! A watchdog ends the run (exit status 3) naming the input when one takes
//! longer than the hang limit: a decoder that loops never finishes a run.

use crate::mutate::{self, Op, Shape, OPS};
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// What one input came to.
pub struct Verdict {
    /// The outcome's name in the counts (`refused: CRC`, `accepted: …`).
    pub outcome: &'static str,
    /// A property broken, if any: the run fails.
    pub violation: Option<String>,
}

impl Verdict {
    /// An outcome with no property broken.
    pub fn ok(outcome: &'static str) -> Verdict {
        Verdict { outcome, violation: None }
    }

    /// `outcome`, and `why` unless `holds`.
    pub fn unless(outcome: &'static str, holds: bool, why: impl FnOnce() -> String) -> Verdict {
        Verdict { outcome, violation: (!holds).then(why) }
    }
}

/// A decoder with its valid inputs and the checks of its verdicts.
pub trait Target {
    /// Valid inputs to mutate.
    fn corpus(&self) -> &[Vec<u8>];
    /// Where the length field lies; whether inputs keep their size (by
    /// default, an uplink frame's).
    fn shape(&self) -> Shape {
        crate::targets::FRAME
    }
    /// Give a mutated input a correct checksum (and, with `length`, a
    /// correct length field), so that its payload reaches the decoder
    /// (by default, an uplink frame's envelope). `false` when the input has
    /// no envelope to seal.
    fn reseal(&self, v: &mut Vec<u8>, length: bool) -> bool {
        crate::targets::seal_frame(v, length)
    }
    /// Decode `input` and check what the decoder did with it; `sealed`
    /// says the envelope was resealed after the mutation.
    fn check(&mut self, input: &[u8], sealed: bool) -> Verdict;
}

/// The counts of one decoder's run.
#[derive(Debug, Default)]
pub struct Report {
    /// Inputs tried.
    pub inputs: u64,
    /// Inputs resealed after mutation.
    pub sealed: u64,
    /// Inputs per outcome.
    pub outcomes: BTreeMap<&'static str, u64>,
    /// Inputs that panicked.
    pub panics: u64,
    /// Properties broken: (input index, why); the first 20 kept.
    pub violations: Vec<(u64, String)>,
    /// Violations in all.
    pub violation_count: u64,
    /// Slowest input: (index, time).
    pub slowest: (u64, Duration),
    /// Wall time of the run.
    pub wall: Duration,
}

/// Stack of a worker thread.
const STACK: usize = 64 << 20;

/// Longest an input may take before the run is called hung.
pub const HANG: Duration = Duration::from_secs(10);

/// Input `i`: a corpus entry with 1 to 3 mutations, sealed half of the
/// time (when the target can seal).
pub fn input(target: &dyn Target, seed: u64, name: &str, i: u64) -> (Vec<u8>, bool) {
    let corpus = target.corpus();
    let mut r = mutate::rng(seed, name, i);
    let mut v = corpus[mutate::below(&mut r, corpus.len())].clone();
    let other = &corpus[mutate::below(&mut r, corpus.len())];
    let mut lied = false;
    for _ in 0..1 + mutate::below(&mut r, 3) {
        let op = OPS[mutate::below(&mut r, OPS.len())];
        lied |= op == Op::LengthLie;
        mutate::apply(&mut r, op, &mut v, other, target.shape());
    }
    let sealed = r.next_u64() & 1 == 1 && target.reseal(&mut v, !lied);
    (v, sealed)
}

/// Run inputs `0..n` of `seed` through targets made by `make`, on
/// `threads` threads; `progress` gets (done, n) every few seconds.
pub fn run(
    name: &str,
    make: &(dyn Fn() -> Box<dyn Target> + Sync),
    n: u64,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Report {
    let t0 = Instant::now();
    let threads = threads.max(1);
    let done = AtomicU64::new(0);
    let left = AtomicU64::new(threads as u64);
    // Per worker: the input it is on and when it began (ms since t0, +1; 0 idle).
    let busy: Vec<(AtomicU64, AtomicU64)> = (0..threads).map(|_| (AtomicU64::new(0), AtomicU64::new(0))).collect();
    let total = Mutex::new(Report::default());
    std::thread::scope(|s| {
        for (w, slot) in busy.iter().enumerate() {
            let (done, total, left) = (&done, &total, &left);
            // Plans and executives are large values: room for them.
            let worker = std::thread::Builder::new().stack_size(STACK);
            let spawned = worker.spawn_scoped(s, move || {
                // Counted off even if the worker itself fails.
                let _leaving = Leaving(left);
                let mut target = make();
                let mut mine = Report::default();
                let (lo, hi) = (n * w as u64 / threads as u64, n * (w as u64 + 1) / threads as u64);
                for i in lo..hi {
                    let (v, sealed) = input(target.as_ref(), seed, name, i);
                    slot.0.store(i, Ordering::Relaxed);
                    slot.1.store(t0.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
                    let t = Instant::now();
                    let verdict = catch_unwind(AssertUnwindSafe(|| target.check(&v, sealed)));
                    let dt = t.elapsed();
                    slot.1.store(0, Ordering::Relaxed);
                    if dt > mine.slowest.1 {
                        mine.slowest = (i, dt);
                    }
                    mine.inputs += 1;
                    mine.sealed += u64::from(sealed);
                    match verdict {
                        Ok(v) => {
                            *mine.outcomes.entry(v.outcome).or_default() += 1;
                            if let Some(why) = v.violation {
                                mine.violation_count += 1;
                                if mine.violations.len() < 20 {
                                    mine.violations.push((i, why));
                                }
                            }
                        }
                        Err(_) => {
                            mine.panics += 1;
                            mine.violation_count += 1;
                            if mine.violations.len() < 20 {
                                mine.violations.push((i, "panicked".into()));
                            }
                            target = make();
                        }
                    }
                    done.fetch_add(1, Ordering::Relaxed);
                }
                let mut t = total.lock().unwrap_or_else(|e| e.into_inner());
                t.inputs += mine.inputs;
                t.sealed += mine.sealed;
                t.panics += mine.panics;
                t.violation_count += mine.violation_count;
                t.violations.extend(mine.violations);
                for (k, c) in mine.outcomes {
                    *t.outcomes.entry(k).or_default() += c;
                }
                if mine.slowest.1 > t.slowest.1 {
                    t.slowest = mine.slowest;
                }
            });
            if let Err(e) = spawned {
                eprintln!("{name}: worker {w}: {e}");
                left.fetch_sub(1, Ordering::Relaxed);
            }
        }
        s.spawn(|| {
            let mut last = Instant::now();
            while left.load(Ordering::Relaxed) > 0 {
                std::thread::sleep(Duration::from_millis(100));
                let now = t0.elapsed().as_millis() as u64;
                for (i, began) in &busy {
                    let b = began.load(Ordering::Relaxed);
                    if b > 0 && now + 1 > b + HANG.as_millis() as u64 {
                        eprintln!(
                            "{name}: input {} of seed {seed} has run {} s: the decoder hangs",
                            i.load(Ordering::Relaxed),
                            (now + 1 - b) / 1000
                        );
                        std::process::exit(3);
                    }
                }
                if last.elapsed() > Duration::from_secs(5) {
                    progress(done.load(Ordering::Relaxed), n);
                    last = Instant::now();
                }
            }
        });
    });
    let mut report = total.into_inner().unwrap_or_else(|e| e.into_inner());
    report.violations.sort();
    report.violations.truncate(20);
    report.wall = t0.elapsed();
    report
}

/// Counts a worker off when it ends.
struct Leaving<'a>(&'a AtomicU64);

impl Drop for Leaving<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}
