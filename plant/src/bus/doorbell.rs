//! The lock-step's wake-ups: three futexes in one shared-memory page of the run, and the count
//! that lets only the agents that matter wake the channel.
//!
//! Data travels in iceoryx2's services; a doorbell only says "look again". Each bell is a
//! counter that its ringer bumps before it wakes whoever sleeps on it, so a waiter that read the
//! counter before its last look at the data can never miss a ring (it sleeps only while the
//! counter still holds what it read).
//!
//! Why not iceoryx2's event service: on Linux its
//! notification is a Unix datagram per listener (a socket buffer allocated, charged to the
//! memory cgroup, queued and freed, and on the waiting side four `fcntl`s and a `setsockopt`
//! around each `recvfrom`). At 32 cars that was about a sixth of the machine's CPU
//! (BENCHMARKS.md, "Fewer, cheaper wake-ups"). A futex wakes every agent of a tick in one system
//! call and costs nothing but the wake-up itself. iceoryx2's own futex-backed alternative (its
//! semaphore event) polls with sleeps for a wait with a timeout, which every wait here has.
//!
//! The bells:
//!
//! - **tick**: the plant rings it once Measurements(k) is out; every agent waits on it.
//! - **channel**: an agent rings it after its output of tick k only when the channel needs
//!   to look ([`Doorbells::arrived`]): the first output of a tick (it starts the deadline
//!   clock) and the one that completes it. Before this the channel was woken by agent after
//!   agent, up to ten times a tick at 32 cars, to find the tick still incomplete.
//! - **plant**: the channel rings it once tick k's links are out; so do the cars that send on
//!   no link, and every agent once the channel has died (`agents::process`).
//!
//! The page lives in the platform's shared-memory directory as `<prefix>doorbells`, mode 0600,
//! and goes with the run's other files ([`super::remove_leftovers`] finds it by the prefix).

use std::sync::atomic::{AtomicU64, Ordering::SeqCst};
use std::time::Duration;

use iceoryx2::prelude::{FileName, SemanticString};
use iceoryx2_bb_posix::permission::Permission;
use iceoryx2_bb_posix::shared_memory::{
    CreationMode, SharedMemory, SharedMemoryBuilder, SharedMemoryCreationError,
};
use linux_futex::{Futex, Shared, TimedWaitError};

use super::BusError;

/// The file name of a run's page, after its prefix.
const DOORBELLS: &str = "doorbells";

/// Bits of a packed (tick, count) word that hold the count: teams stay far below 2^20 cars.
const COUNT_BITS: u32 = 20;
const COUNT_MASK: u64 = (1 << COUNT_BITS) - 1;

fn pack(tick: u64, count: u64) -> u64 {
    (tick << COUNT_BITS) | (count & COUNT_MASK)
}

fn unpack(word: u64) -> (u64, u64) {
    (word >> COUNT_BITS, word & COUNT_MASK)
}

/// The page's layout, the same in every process (`repr(C)`), zero when created.
#[repr(C)]
struct Page {
    tick: Futex<Shared>,
    channel: Futex<Shared>,
    plant: Futex<Shared>,
    _pad: u32,
    /// (tick, outputs of that tick so far), of the agents that ring the channel.
    outputs: AtomicU64,
    /// (tick, outputs the channel waits for at that tick), written by the channel.
    expect: AtomicU64,
    /// Non-zero once the recorder is connected to every publisher it records
    /// ([`Doorbells::recorder_listening`]).
    recorder: AtomicU64,
}

/// Which bell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bell {
    /// Measurements(k) are out: the agents' bell.
    Tick,
    /// The channel should look at the agents' outputs.
    Channel,
    /// The plant should look at the links and outputs.
    Plant,
}

/// A run's doorbells, mapped.
#[derive(Debug)]
pub struct Doorbells {
    shm: SharedMemory,
}

// SAFETY: the page holds atomics only; the mapping lives as long as `shm`.
unsafe impl Send for Doorbells {}
unsafe impl Sync for Doorbells {}

/// How long a process waits for another that is creating the page (it exists, not yet sized).
const SIZING: Duration = Duration::from_secs(5);

impl Doorbells {
    /// Open the page of the run `prefix`, creating it if it is not there yet. No process owns
    /// it: it stays until the run's files are removed, whoever leaves first.
    pub fn open(prefix: &str) -> Result<Self, BusError> {
        let name = format!("{prefix}{DOORBELLS}");
        let err = |message: String| BusError::Iceoryx {
            what: "doorbells",
            service: name.clone(),
            message,
        };
        let file = FileName::new(name.as_bytes()).map_err(|e| err(format!("{e:?}")))?;
        let size = std::mem::size_of::<Page>();
        let t0 = std::time::Instant::now();
        let shm = loop {
            // IMPORTANT: never zeroed by the creator (a fresh object is zero already): another
            // process may have mapped it and rung a bell before the creator's memset would run.
            match SharedMemoryBuilder::new(&file)
                .creation_mode(CreationMode::OpenOrCreate)
                .size(size)
                .permission(Permission::OWNER_READ | Permission::OWNER_WRITE)
                .zero_memory(false)
                .has_ownership(false)
                .create()
            {
                Ok(shm) => break shm,
                // Opened between another process's creation and its sizing: look again.
                Err(SharedMemoryCreationError::SizeDoesNotFit) if t0.elapsed() < SIZING => {
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) => return Err(err(format!("{e:?}"))),
            }
        };
        if shm.size() < size {
            return Err(err(format!("{} bytes, expected {size}", shm.size())));
        }
        Ok(Self { shm })
    }

    fn page(&self) -> &Page {
        // SAFETY: the mapping is at least `size_of::<Page>()` bytes (checked in `open`),
        // page-aligned, and every field is an atomic that any process may change at any time.
        unsafe { &*self.shm.base_address().as_ptr().cast::<Page>() }
    }

    fn futex(&self, bell: Bell) -> &Futex<Shared> {
        let p = self.page();
        match bell {
            Bell::Tick => &p.tick,
            Bell::Channel => &p.channel,
            Bell::Plant => &p.plant,
        }
    }

    /// Ring `bell`: bump its counter and wake everyone asleep on it.
    pub fn ring(&self, bell: Bell) {
        let f = self.futex(bell);
        f.value.fetch_add(1, SeqCst);
        f.wake(i32::MAX);
    }

    /// The counter of `bell`, to be read before the last look at the data that [`Self::wait`]
    /// then waits for.
    pub fn heard(&self, bell: Bell) -> u32 {
        self.futex(bell).value.load(SeqCst)
    }

    /// Sleep on `bell` until it rings after `heard` was read, or `timeout` passes; at once if it
    /// has rung since. Returns false when a signal ended the sleep (SIGINT or SIGTERM, or a
    /// stopped process continued): the caller tells those apart.
    pub fn wait(&self, bell: Bell, heard: u32, timeout: Duration) -> bool {
        !matches!(
            self.futex(bell).wait_for(heard, timeout),
            Err(TimedWaitError::Interrupted)
        )
    }

    /// The channel: at tick `k` it waits for `senders` outputs.
    pub fn expect(&self, k: u64, senders: usize) {
        self.page().expect.store(pack(k, senders as u64), SeqCst);
    }

    /// An agent that ring the channel has sent its output of tick `k`: whether the channel needs
    /// to hear of it now. Yes for the first output of a tick (the channel's deadline clock starts
    /// there), for the one that completes it, for every one beyond, for a late output of an
    /// earlier tick (a silent sender is back), and whenever the channel has not said what tick
    /// `k` needs: a doubt costs a wake-up, never a missed tick.
    pub fn arrived(&self, k: u64) -> bool {
        let p = self.page();
        let mut cur = p.outputs.load(SeqCst);
        let count = loop {
            let (t, c) = unpack(cur);
            if t > k {
                return true;
            }
            let c = if t == k { c + 1 } else { 1 };
            match p
                .outputs
                .compare_exchange_weak(cur, pack(k, c), SeqCst, SeqCst)
            {
                Ok(_) => break c,
                Err(now) => cur = now,
            }
        };
        let (t, n) = unpack(p.expect.load(SeqCst));
        count == 1 || t != k || count >= n
    }

    /// The recorder: it is connected to every publisher of the run.
    pub fn set_recorder_listening(&self) {
        self.page().recorder.store(1, SeqCst);
        self.ring(Bell::Plant);
    }

    /// Whether the recorder is connected to every publisher of the run: the plant's last
    /// condition before tick 0.
    ///
    /// IMPORTANT: a subscriber that exists is not yet listening. iceoryx2 connects its side of a
    /// publisher's queue on the subscriber's first receive, and a blocking send into a full
    /// queue whose receiving side is not connected yet drops the sample instead of waiting. A
    /// recorder stopped (SIGSTOP) between creating its subscribers and its first receive
    /// therefore lost everything past its first queue while the fleet ran on
    /// (`fleet stress --targets recorder --signals stop --delay-max 0.05`, docs/robustness.md).
    pub fn recorder_listening(&self) -> bool {
        self.page().recorder.load(SeqCst) != 0
    }

    /// Whether the outputs of tick `k` that the channel said it waits for are all out: what the
    /// channel spins on, so that a spin ends with the tick, not with each output.
    pub fn all_in(&self, k: u64) -> bool {
        let p = self.page();
        let (t, c) = unpack(p.outputs.load(SeqCst));
        let (e, n) = unpack(p.expect.load(SeqCst));
        t == k && e == k && c >= n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page(tag: &str) -> (String, Doorbells) {
        let prefix = format!("fleettest{}{tag}_", std::process::id());
        let d = Doorbells::open(&prefix).unwrap();
        (prefix, d)
    }

    fn remove(prefix: &str) {
        let f = FileName::new(format!("{prefix}{DOORBELLS}").as_bytes()).unwrap();
        SharedMemory::remove(&f).unwrap();
    }

    #[test]
    fn only_the_first_and_the_completing_output_ring_the_channel() {
        let (prefix, d) = page("gate");
        d.expect(0, 4);
        let rings: Vec<bool> = (0..3).map(|_| d.arrived(0)).collect();
        assert!(!d.all_in(0));
        let rings: Vec<bool> = rings
            .into_iter()
            .chain((0..2).map(|_| d.arrived(0)))
            .collect();
        assert_eq!(rings, [true, false, false, true, true]);
        assert!(d.all_in(0) && !d.all_in(1));
        d.expect(1, 3);
        let rings: Vec<bool> = (0..3).map(|_| d.arrived(1)).collect();
        assert_eq!(rings, [true, false, true]);
        // A late output of tick 0 (a silent sender back) always rings, and counts for nothing.
        assert!(d.arrived(0));
        // Tick 2 before the channel said what it needs: every output rings.
        assert!(d.arrived(2) && d.arrived(2) && d.arrived(2));
        remove(&prefix);
    }

    #[test]
    fn a_second_process_sees_the_same_page_and_a_ring_wakes_a_sleeper() {
        let (prefix, d) = page("ring");
        let other = Doorbells::open(&prefix).unwrap();
        let heard = d.heard(Bell::Plant);
        let t0 = std::time::Instant::now();
        std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(Duration::from_millis(50));
                other.ring(Bell::Plant);
            });
            assert!(d.wait(Bell::Plant, heard, Duration::from_secs(10)));
        });
        let waited = t0.elapsed();
        assert!(waited >= Duration::from_millis(50), "{waited:?}");
        assert!(waited < Duration::from_secs(5), "{waited:?}");
        assert_eq!(d.heard(Bell::Plant), heard + 1);
        // Rung since it was read: no sleep at all.
        let t0 = std::time::Instant::now();
        assert!(d.wait(Bell::Plant, heard, Duration::from_secs(10)));
        assert!(t0.elapsed() < Duration::from_secs(1));
        // Nobody rings: the timeout ends it.
        let t0 = std::time::Instant::now();
        assert!(d.wait(Bell::Tick, d.heard(Bell::Tick), Duration::from_millis(20)));
        assert!(t0.elapsed() >= Duration::from_millis(20));
        let mode = std::fs::metadata(format!("/dev/shm/{prefix}{DOORBELLS}"))
            .map(|m| std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o777)
            .unwrap();
        assert_eq!(mode, 0o600);
        remove(&prefix);
    }
}
