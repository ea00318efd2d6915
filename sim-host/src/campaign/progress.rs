//! Progress of a long run on stderr: indicatif's bar on a terminal; in a
//! file or a pipe (a Slurm log, a CI job) a plain line at a steady
//! interval, so that a log is never silent for minutes:
//!
//! ```text
//! progress: 412/2000 samples (20.6 %), 8.1 samples/s, 3 min 16 s left, 0 failed, 51 s elapsed
//! ```

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A count of work items done out of a total, shown as it grows.
pub struct Progress {
    /// What is counted ("samples").
    what: &'static str,
    total: u64,
    done: AtomicU64,
    failed: AtomicU64,
    start: Instant,
    /// The bar, on a terminal.
    bar: Option<ProgressBar>,
    /// The interval of the plain lines.
    every: Duration,
    /// Elapsed time at which the next plain line is due.
    next_line: Mutex<Duration>,
}

impl Progress {
    /// Progress of `total` items: a bar if stderr is a terminal, else a
    /// line every `every`.
    pub fn new(what: &'static str, total: u64, every: Duration) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} {msg}, {per_sec}, eta {eta}") {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_message(what);
            bar
        });
        Progress {
            what,
            total,
            done: AtomicU64::new(0),
            failed: AtomicU64::new(0),
            start: Instant::now(),
            bar,
            every,
            next_line: Mutex::new(every),
        }
    }

    /// One item done, with `failed` failures in it (a sample's laws that
    /// ended in an error).
    pub fn add(&self, failed: u64) {
        self.done.fetch_add(1, Ordering::Relaxed);
        self.failed.fetch_add(failed, Ordering::Relaxed);
        if let Some(bar) = &self.bar {
            bar.inc(1);
            return;
        }
        let now = self.start.elapsed();
        let Ok(mut next) = self.next_line.lock() else { return };
        if now >= *next {
            // The next line is due an interval after this one, however
            // late this one came.
            *next = now + self.every;
            eprintln!("{}", self.line(now));
        }
    }

    /// The last line (without a bar), or the bar cleared.
    pub fn finish(&self) {
        match &self.bar {
            Some(bar) => bar.finish_and_clear(),
            None => eprintln!("{}", self.line(self.start.elapsed())),
        }
    }

    /// The plain line after `elapsed`.
    pub fn line(&self, elapsed: Duration) -> String {
        line(self.what, self.done.load(Ordering::Relaxed), self.total, self.failed.load(Ordering::Relaxed), elapsed)
    }
}

/// `done` of `total` after `elapsed`: the percentage, the rate, the time
/// left at that rate, the failures.
pub fn line(what: &str, done: u64, total: u64, failed: u64, elapsed: Duration) -> String {
    let secs = elapsed.as_secs_f64();
    let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
    let percent = if total > 0 { 100.0 * done as f64 / total as f64 } else { 100.0 };
    let left = if rate > 0.0 { duration(total.saturating_sub(done) as f64 / rate) } else { "unknown time".to_string() };
    format!(
        "progress: {done}/{total} {what} ({percent:.1} %), {rate:.1} {what}/s, {left} left, {failed} failed, {} elapsed",
        duration(secs)
    )
}

/// Seconds as "2 h 5 min", "3 min 16 s" or "42 s".
pub fn duration(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, s) => format!("{s} s"),
        (0, m, s) => format!("{m} min {s} s"),
        (h, m, _) => format!("{h} h {m} min"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_gives_rate_and_time_left_at_that_rate() {
        // 50 of 200 in 10 s: 5 per second, 150 left, 30 s.
        let l = line("samples", 50, 200, 2, Duration::from_secs(10));
        assert_eq!(l, "progress: 50/200 samples (25.0 %), 5.0 samples/s, 30 s left, 2 failed, 10 s elapsed");
        // 1 of 7201 in 1 s: two hours left.
        assert!(line("samples", 1, 7201, 0, Duration::from_secs(1)).contains("2 h 0 min left"));
        assert!(line("samples", 0, 10, 0, Duration::ZERO).contains("unknown time left"));
    }

    #[test]
    fn durations_read_in_their_largest_units() {
        assert_eq!(duration(42.4), "42 s");
        assert_eq!(duration(196.0), "3 min 16 s");
        assert_eq!(duration(7500.0), "2 h 5 min");
    }
}
