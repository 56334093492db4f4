//! Scheduled crashes (`[[crashes]]` of the scenario): a process of the run dies on a tick.
//!
//! The process SIGKILLs itself — no cleanup, no goodbye, nothing flushed — so a scheduled crash
//! and an external `kill -9` are one and the same case for everyone else on the bus, and the
//! tests of the one are tests of the other. Keyed on the tick, it happens at the same point of
//! the run every time the same scenario runs.

use crate::Scenario;
use crate::scenario::CrashProcess;

use super::VehicleId;

// The C library std already links; declared here rather than adding the `libc` crate to every
// process's build for two calls.
unsafe extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
    fn getpid() -> i32;
}

/// SIGKILL on Linux (and every Unix the fleet runs on).
const SIGKILL: i32 = 9;

/// When `process` (an agent: the controller of `vehicle`) is scheduled to die in `s`.
#[derive(Debug, Clone, Copy)]
pub struct CrashSchedule {
    tick: Option<u64>,
}

impl CrashSchedule {
    /// The schedule of `process` in `s`.
    pub fn new(s: &Scenario, process: CrashProcess, vehicle: Option<VehicleId>) -> Self {
        Self {
            tick: s.crash_tick(process, vehicle),
        }
    }

    /// The tick of the crash, if one is scheduled.
    pub fn tick(&self) -> Option<u64> {
        self.tick
    }

    /// Die now if tick `k` is the crash's tick or later.
    pub fn check(&self, k: u64) {
        if self.tick.is_some_and(|c| k >= c) {
            die();
        }
    }
}

/// SIGKILL this process, as `kill -9` from outside would.
pub fn die() -> ! {
    // SAFETY: getpid and kill have no memory effects; SIGKILL cannot be caught, so kill does not
    // return once it has succeeded.
    unsafe {
        kill(getpid(), SIGKILL);
    }
    // Unreachable unless kill failed (it cannot for one's own pid); abort is the nearest thing.
    std::process::abort()
}
