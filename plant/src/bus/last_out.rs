//! A run whose launcher died cleans up after itself.
//!
//! The launcher removes a run's shared memory and run directory however the run ends
//! (`fleet`'s launcher), unless it is killed outright (`kill -9`). Its processes then get
//! SIGTERM (`PR_SET_PDEATHSIG`, set by the launcher) and end as on any SIGTERM — the
//! recorder finishing the log — and the last of them out does the launcher's cleanup: when a
//! role ends with its launcher gone (its parent is no longer the pid in
//! [`LAUNCHER_ENV`]) and no node of the run is alive any more, it removes the run's iceoryx2
//! files ([`super::remove_leftovers`]) and its run directory ([`run_dir`]). Every process of a
//! run holds one, whatever runs it (`fleet`'s roles, a Python agent). The last node
//! to leave belongs to a process that then looks and finds none; the others find it alive and
//! leave the work to it.

use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The environment variable that gives each process of a run its launcher's pid.
pub const LAUNCHER_ENV: &str = "FLEET_LAUNCHER_PID";

/// The run's directory (the resolved scenario, each process's stderr), named by its prefix so
/// that a run whose launcher died can find and remove it.
pub fn run_dir(prefix: &str) -> PathBuf {
    std::env::temp_dir().join(format!("{prefix}run"))
}

/// How long a role whose launcher died waits for the others' nodes to go before it leaves the
/// cleanup to them: a node that is being removed may still be listed for a moment.
const LAST_OUT_WAIT: Duration = Duration::from_secs(1);

/// Held by a role for its whole life; on drop, cleans the run up if its launcher is gone and
/// it is the last process out.
pub struct LastOut {
    prefix: String,
    launcher: Option<u32>,
}

impl LastOut {
    /// For the role of run `prefix`. Installs the run's signal handling first, so that the
    /// SIGTERM of a launcher's death is a termination from now on, never a silent kill.
    pub fn new(prefix: &str) -> Self {
        super::handle_signals();
        Self {
            prefix: prefix.into(),
            launcher: std::env::var(LAUNCHER_ENV)
                .ok()
                .and_then(|v| v.parse().ok()),
        }
    }

    fn orphaned(&self) -> bool {
        // SAFETY: getppid(2) cannot fail.
        self.launcher
            .is_some_and(|l| unsafe { libc::getppid() } as u32 != l)
    }
}

impl Drop for LastOut {
    fn drop(&mut self) {
        if !self.orphaned() {
            return;
        }
        let t0 = Instant::now();
        while super::live_nodes(&self.prefix) > 0 {
            if t0.elapsed() > LAST_OUT_WAIT {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        super::remove_leftovers(&self.prefix);
        let _ = std::fs::remove_dir_all(run_dir(&self.prefix));
    }
}
