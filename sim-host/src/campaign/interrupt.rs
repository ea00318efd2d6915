//! SIGINT and SIGTERM as a request to stop. A campaign asks
//! [`requested`] between samples: it drops the part in flight (which was
//! not stored), stores nothing half-written, and says what is stored and
//! that the same command resumes, then exits with the shell's status for
//! the signal ([`exit_status`]: 130 for SIGINT, 143 for SIGTERM). A second
//! signal ends the process at once, with the same status. A closed pipe on
//! the standard output ends the process as it ends any filter
//! ([`end_on_closed_pipe`]).

use std::sync::atomic::{AtomicI32, Ordering};

/// The first signal received, 0 before any.
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// The handler: only an atomic swap and `_exit`, both async-signal-safe.
extern "C" fn on_signal(signal: libc::c_int) {
    let first = SIGNAL.swap(signal, Ordering::SeqCst);
    if first != 0 {
        // SAFETY: `_exit` is async-signal-safe.
        unsafe { libc::_exit(128 + first) }
    }
}

/// Catch SIGINT and SIGTERM from now on.
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler is async-signal-safe (see `on_signal`).
        unsafe { libc::signal(signal, handler) };
    }
}

/// Writing to a closed pipe (`sim-host cut --order 6 | head -1`) ends the
/// process, as it does any Unix filter. Rust starts with SIGPIPE ignored,
/// so the write fails with EPIPE and `println!` panics with a backtrace
/// (exit status 101); with the default disposition the process ends at
/// the write, by the signal, silently.
pub fn end_on_closed_pipe() {
    // SAFETY: restores the default disposition; no handler runs.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    SIGNAL.load(Ordering::Relaxed) != 0
}

/// The exit status after a stop: 128 + the signal's number, as a shell
/// reports a process the signal ended (130 SIGINT, 143 SIGTERM).
pub fn exit_status() -> u8 {
    u8::try_from(128 + SIGNAL.load(Ordering::Relaxed)).unwrap_or(130)
}
