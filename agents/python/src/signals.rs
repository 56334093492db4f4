//! The run's signals in a Python agent.
//!
//! The agents crate's loop learns of a termination (SIGINT, SIGTERM; iceoryx2's handler, which
//! [`plant::bus::LastOut`] installs, keeps the last one) from a wait that a signal interrupted.
//! A Rust agent spends nearly all of a tick in that wait; a Python agent spends a good part of
//! it in the law's `step`, and a signal that arrives then sets the flag but interrupts no wait:
//! the run would go on to its end. So [`chain`] puts a handler of ours in front of iceoryx2's
//! (which it then calls, so the flag is set as before), and once a termination has been seen
//! the watchdog thread signals the loop's thread again while the loop goes on
//! ([`crate::watch::Watch`]): a wait is interrupted and the agent ends as a Rust one does.

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

static SEEN: AtomicI32 = AtomicI32::new(0);
/// The handler in place before ours, per signal (SIGINT, SIGTERM), and whether it takes a
/// `siginfo_t`.
static PREVIOUS: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];
static PREVIOUS_INFO: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];

const SIGNALS: [libc::c_int; 2] = [libc::SIGINT, libc::SIGTERM];

extern "C" fn on_signal(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
    SEEN.store(sig, Ordering::SeqCst);
    let Some(i) = SIGNALS.iter().position(|s| *s == sig) else {
        return;
    };
    let h = PREVIOUS[i].load(Ordering::SeqCst);
    if h == libc::SIG_DFL || h == libc::SIG_IGN || h == libc::SIG_ERR {
        return;
    }
    // SAFETY: `h` is the handler sigaction(2) gave for this signal, of the kind its flags say.
    unsafe {
        if PREVIOUS_INFO[i].load(Ordering::SeqCst) != 0 {
            let f: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) =
                std::mem::transmute(h);
            f(sig, info, ctx);
        } else {
            let f: extern "C" fn(libc::c_int) = std::mem::transmute(h);
            f(sig);
        }
    }
}

/// Puts our handler in front of the one in place for SIGINT and SIGTERM (iceoryx2's, installed
/// by `LastOut::new`, which must come first), keeping its flags and mask.
pub fn chain() {
    for (i, &sig) in SIGNALS.iter().enumerate() {
        // SAFETY: sigaction(2) with structures of our own; the handler only stores an atomic
        // and calls the previous handler, as that one would have been called.
        unsafe {
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(sig, std::ptr::null(), &mut old) != 0 {
                continue;
            }
            if old.sa_sigaction == on_signal as *const () as usize {
                continue;
            }
            PREVIOUS[i].store(old.sa_sigaction, Ordering::SeqCst);
            PREVIOUS_INFO[i].store(
                usize::from(old.sa_flags & libc::SA_SIGINFO != 0),
                Ordering::SeqCst,
            );
            let mut new = old;
            new.sa_sigaction = on_signal as *const () as usize;
            new.sa_flags = old.sa_flags | libc::SA_SIGINFO;
            libc::sigaction(sig, &new, std::ptr::null_mut());
        }
    }
}

/// The termination signal seen, if one was.
pub fn seen() -> Option<libc::c_int> {
    match SEEN.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The calling thread, to signal later.
pub fn this_thread() -> libc::pthread_t {
    // SAFETY: pthread_self(3) cannot fail.
    unsafe { libc::pthread_self() }
}

/// Signal `thread` with `sig` (its handler runs there, interrupting the call it is in).
pub fn kick(thread: libc::pthread_t, sig: libc::c_int) {
    // SAFETY: `thread` is the loop's thread, alive as long as the watchdog is asked to kick it.
    unsafe {
        libc::pthread_kill(thread, sig);
    }
}
