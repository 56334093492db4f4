//! What a run's bus takes of the machine, from the same limits [`super::Bus::ports`] sets, so
//! that the launcher can refuse a team the machine cannot hold before anything starts.
//!
//! iceoryx2 gives each publisher a pool sized for the worst case: every subscriber the service
//! allows holding a full queue and its borrowed samples, plus the publisher's own loans. The
//! pools are files in /dev/shm, mapped by every process that connects; tmpfs allocates only the
//! pages a run touches (a few per cent of this), so this is the most a run can come to use.

use std::mem::size_of;

use super::open::{ASSIGNMENT_BUFFER, DELIVERED_BUFFER, RECORDER_BUFFER};
use super::{AgentOutput, Assignment, Event, LinkSample, Measured, TickHeader, TruthState};

/// Samples a subscriber may borrow and a publisher may loan at once (iceoryx2's defaults).
const BORROWED: usize = 2;
/// The file descriptors of a process before any car (measured: an agent holds 52).
const FDS_BASE: usize = 60;
/// The recorder's file descriptors per car: it subscribes to every car's publishers (measured
/// 73 at 5 agents, 145 at 17, 221 at 65 cars with 288 links: about 6 a car, 12 at most).
const FDS_PER_CAR: usize = 12;

/// A run's footprint on the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Footprint {
    /// The run's shared-memory pools, bytes (the files' size; see the module documentation).
    pub shm_bytes: u64,
    /// File descriptors the busiest process (the recorder) may hold.
    pub fds: u64,
    /// Processes: one per agent, the plant, the channel, the recorder.
    pub processes: u64,
}

/// The directory the pools live in (`/dev/shm` on Linux).
pub fn shm_directory() -> String {
    String::from_utf8_lossy(iceoryx2_pal_configuration::SHARED_MEMORY_DIRECTORY).into_owned()
}

/// One publisher's pool: `subscribers` queues of `buffer` samples of `bytes` each.
fn pool(subscribers: usize, buffer: usize, bytes: usize) -> usize {
    (subscribers * (buffer + BORROWED) + BORROWED) * bytes
}

/// The footprint of a run of `n_agents` agents (leader included) and `n_links` links.
pub fn footprint(n_agents: usize, n_links: usize) -> Footprint {
    let n = n_agents;
    let slice = |items: usize, item: usize| size_of::<TickHeader>() + items.max(1) * item;
    let shm = pool(n + 1, 8, slice(n, size_of::<Measured>()))
        + pool(2, RECORDER_BUFFER, slice(n, size_of::<TruthState>()))
        + n * pool(4, 2 * RECORDER_BUFFER, size_of::<AgentOutput>())
        + pool(
            2,
            2 * RECORDER_BUFFER,
            slice(n_links, size_of::<LinkSample>()),
        )
        + pool(
            n + 1,
            DELIVERED_BUFFER,
            slice(n_links, size_of::<LinkSample>()),
        )
        + (n + 4) * pool(2, RECORDER_BUFFER, size_of::<Event>())
        + n * pool(2, ASSIGNMENT_BUFFER, size_of::<Assignment>());
    Footprint {
        // Beside the pools: each connection's queue, the services' management, alignment
        // (measured 8 % over the pools at 9 agents, `the_estimate_bounds_the_files_a_run_makes`).
        shm_bytes: (shm + shm / 4) as u64,
        fds: (FDS_BASE + FDS_PER_CAR * n) as u64,
        processes: (n + 3) as u64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimate stays above what the services' files measure (their size in /dev/shm,
    /// with every publisher a run has), and not far above: it must refuse only what would not
    /// fit. 9 agents, 24 links.
    #[test]
    fn the_estimate_bounds_the_files_a_run_makes() {
        use crate::bus::{Bus, Ports, leftovers, publisher, remove_leftovers};
        let p = format!("fleettest{}budget_", std::process::id());
        let (n, links) = (9, 24);
        {
            let bus = Bus::open(&p, "test", n).unwrap();
            let ports = bus.ports().unwrap();
            let _m = Ports::slice_publisher(&ports.measurements, n, "m").unwrap();
            let _t = Ports::slice_publisher(&ports.truth, n, "t").unwrap();
            let _l = Ports::slice_publisher(&ports.links, links, "l").unwrap();
            let _d = Ports::slice_publisher(&ports.delivered, links, "d").unwrap();
            let _o: Vec<_> = (0..n)
                .map(|_| publisher(&ports.agent_output, "o").unwrap())
                .collect();
            let _e: Vec<_> = (0..n + 4)
                .map(|_| publisher(&ports.events, "e").unwrap())
                .collect();
            let _a: Vec<_> = (0..n)
                .map(|_| publisher(&ports.assignment, "a").unwrap())
                .collect();
            let files: u64 = leftovers(&p)
                .iter()
                .filter(|f| f.starts_with("/dev/shm"))
                .filter_map(|f| std::fs::metadata(f).ok())
                .map(|m| m.len())
                .sum();
            let est = footprint(n, links).shm_bytes;
            assert!(
                est >= files && est < 2 * files,
                "estimate {est} B against {files} B of files"
            );
        }
        remove_leftovers(&p);
    }
}
