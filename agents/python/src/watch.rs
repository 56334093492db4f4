//! The watchdog of a Python agent, a thread beside the agent's loop.
//!
//! - A law whose `step` does not return is said once on stderr (the launcher reads a child's
//!   last `fleet: error:` line), and nothing is killed: the plant already drives a car whose
//!   agent is late motors-off, and the launcher ends a stuck agent at the end of the run.
//! - A termination signal that the loop has not acted on is sent to the loop's thread again
//!   ([`crate::signals`]): once for every step the loop began since (it went round again without
//!   noticing), and every [`KICK_IDLE`] while it steps no more, until the loop ends. Only so
//!   often: a signal that lands while the agent is closing its ports could cut a call short.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::signals;

/// How often the watchdog looks.
const POLL: Duration = Duration::from_millis(10);
/// With no step under way since the last signal (a plant that is paused, or the loop gone),
/// the signal is sent again this often.
const KICK_IDLE: Duration = Duration::from_millis(100);

/// The step under way, if one is.
pub struct Watch {
    current: Mutex<Option<(Instant, f64)>>,
    said: AtomicBool,
    done: AtomicBool,
    steps: AtomicU64,
}

impl Watch {
    /// A watch with its thread: a step that has not returned after `limit` is reported, once,
    /// as vehicle `vehicle`'s law `law`; a termination is passed on to `lp`, the loop's thread,
    /// when given.
    pub fn start(
        vehicle: String,
        law: String,
        limit: Duration,
        lp: Option<libc::pthread_t>,
    ) -> Arc<Self> {
        let w = Arc::new(Self {
            current: Mutex::new(None),
            said: AtomicBool::new(false),
            done: AtomicBool::new(false),
            steps: AtomicU64::new(0),
        });
        let watched = Arc::clone(&w);
        // IMPORTANT: the run's signals (SIGINT, SIGTERM) must reach the loop's thread, which
        // learns of a termination only from a wait that a signal interrupted; one the kernel
        // handed to this thread instead would be lost. The thread starts with every signal
        // blocked, the mask it inherits from here.
        let unblocked = block_signals();
        let spawned = std::thread::Builder::new()
            .name("fleet-watchdog".into())
            .spawn(move || {
                // (steps begun, when) at the last signal sent or seen.
                let mut kicked: Option<(u64, Instant)> = None;
                loop {
                    std::thread::sleep(POLL);
                    if watched.done.load(Ordering::SeqCst) {
                        return;
                    }
                    if let (Some(lp), Some(sig)) = (lp, signals::seen()) {
                        let steps = watched.steps.load(Ordering::SeqCst);
                        let (at, when) = *kicked.get_or_insert((steps, Instant::now()));
                        if steps > at || when.elapsed() >= KICK_IDLE {
                            signals::kick(lp, sig);
                            kicked = Some((steps, Instant::now()));
                        }
                    }
                    let now = *watched.current.lock().unwrap_or_else(|e| e.into_inner());
                    if let Some((since, t)) = now
                        && since.elapsed() >= limit
                        && !watched.said.swap(true, Ordering::SeqCst)
                    {
                        eprintln!(
                            "fleet: error: vehicle {vehicle}'s law `{law}` has not returned from step for {:.1} s (since t = {t:.3} s): stuck",
                            since.elapsed().as_secs_f64()
                        );
                    }
                }
            });
        restore_signals(unblocked);
        if let Err(e) = spawned {
            eprintln!("fleet: warning: no watchdog for the law's steps: {e}");
        }
        w
    }

    /// A step of tick time `t` starts.
    pub fn begin(&self, t: f64) {
        self.steps.fetch_add(1, Ordering::SeqCst);
        *self.current.lock().unwrap_or_else(|e| e.into_inner()) = Some((Instant::now(), t));
    }

    /// It returned.
    pub fn end(&self) {
        *self.current.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    /// The loop has ended: nothing more to watch or pass on.
    pub fn finish(&self) {
        self.done.store(true, Ordering::SeqCst);
    }
}

/// How long a step may take before it is said to be stuck: 10 deadlines, at least 1 s.
pub fn limit(deadline_ms: f64) -> Duration {
    Duration::from_secs_f64((10.0 * deadline_ms / 1000.0).max(1.0))
}

/// Blocks every signal in the calling thread; returns the mask it had.
fn block_signals() -> libc::sigset_t {
    // SAFETY: sigfillset and pthread_sigmask on sets of our own, valid for the calls.
    unsafe {
        let mut all: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigfillset(&mut all);
        libc::pthread_sigmask(libc::SIG_BLOCK, &all, &mut old);
        old
    }
}

/// Gives the calling thread back the mask `old`.
fn restore_signals(old: libc::sigset_t) {
    // SAFETY: as in `block_signals`.
    unsafe {
        libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
    }
}
