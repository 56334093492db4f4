//! The watchdog of a Python agent: a law whose `step` does not return is said once on stderr
//! (the launcher reads a child's last `fleet: error:` line), and nothing is killed: the plant
//! already drives a car whose agent is late motors-off, and the launcher ends a stuck agent at
//! the end of the run.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The step under way, if one is.
pub struct Watch {
    current: Mutex<Option<(Instant, f64)>>,
    said: AtomicBool,
}

impl Watch {
    /// A watch with its thread: a step that has not returned after `limit` is reported, once,
    /// as vehicle `vehicle`'s law `law`.
    pub fn start(vehicle: String, law: String, limit: Duration) -> Arc<Self> {
        let w = Arc::new(Self {
            current: Mutex::new(None),
            said: AtomicBool::new(false),
        });
        let watched = Arc::clone(&w);
        let poll = (limit / 10).clamp(Duration::from_millis(10), Duration::from_millis(200));
        let spawned = std::thread::Builder::new()
            .name("fleet-watchdog".into())
            .spawn(move || {
                loop {
                    std::thread::sleep(poll);
                    if watched.said.load(Ordering::Relaxed) {
                        return;
                    }
                    let now = *watched.current.lock().unwrap_or_else(|e| e.into_inner());
                    if let Some((since, t)) = now
                        && since.elapsed() >= limit
                        && !watched.said.swap(true, Ordering::Relaxed)
                    {
                        eprintln!(
                            "fleet: error: vehicle {vehicle}'s law `{law}` has not returned from step for {:.1} s (since t = {t:.3} s): stuck",
                            since.elapsed().as_secs_f64()
                        );
                        return;
                    }
                }
            });
        if let Err(e) = spawned {
            eprintln!("fleet: warning: no watchdog for the law's steps: {e}");
        }
        w
    }

    /// A step of tick time `t` starts.
    pub fn begin(&self, t: f64) {
        *self.current.lock().unwrap_or_else(|e| e.into_inner()) = Some((Instant::now(), t));
    }

    /// It returned.
    pub fn end(&self) {
        *self.current.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
}

/// How long a step may take before it is said to be stuck: 10 deadlines, at least 1 s.
pub fn limit(deadline_ms: f64) -> Duration {
    Duration::from_secs_f64((10.0 * deadline_ms / 1000.0).max(1.0))
}
