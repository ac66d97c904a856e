//! SIGINT and SIGTERM in the coordinator: the first one is noted and the run stops at the
//! next step boundary — the nodes are ended and the recording is closed with the reason —
//! the second one (the default action restored) ends the process at once.

use std::sync::atomic::{AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);

#[cfg(unix)]
extern "C" fn note(sig: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    SIGNAL.store(sig, Ordering::SeqCst);
}

/// Install the handlers (once, early in `main`). A no-op where signals do not exist.
pub fn install() {
    #[cfg(unix)]
    // SAFETY: `sigaction` with a zeroed struct, an empty mask and a handler that only stores to
    // an atomic; SA_RESETHAND restores the default action after the first delivery.
    unsafe {
        for sig in [libc::SIGINT, libc::SIGTERM] {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = note as extern "C" fn(libc::c_int) as libc::sighandler_t;
            sa.sa_flags = libc::SA_RESETHAND | libc::SA_RESTART;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// The signal received, if any: `Some("SIGINT")` or `Some("SIGTERM")`.
pub fn received() -> Option<&'static str> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        #[cfg(unix)]
        s if s == libc::SIGINT => Some("SIGINT"),
        #[cfg(unix)]
        s if s == libc::SIGTERM => Some("SIGTERM"),
        _ => Some("a signal"),
    }
}

/// For commands that only print (no sockets): a closed stdout (`slipstream info F | head`) ends
/// the process quietly, as `ls | head` does, instead of `println!` panicking on the broken pipe.
/// Not for anything that talks over Zenoh: there a peer's closed socket must be an error, not
/// the end of the process (why Rust ignores SIGPIPE by default).
pub fn quiet_broken_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
