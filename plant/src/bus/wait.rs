//! Waiting for the next sample: spin while spinning pays, block when it does not, and ask the
//! scheduler for slices short enough that a blocked process is woken at once.
//!
//! The plant, the channel and every agent wait through [`wait_ready`]: a spin that yields the
//! CPU at every turn, then a sleep on the process's doorbell. Three findings shape it, all on
//! this project's machine (2 vCPU, Linux 6.18, EEVDF, HZ = 250; BENCHMARKS.md, "A busy machine"):
//!
//! - *On an idle machine, spinning pays.* A blocked process takes tens of microseconds to wake
//!   here, and a fleet whose every process blocks runs at a third to a half of the rate of one
//!   that spins ([`spin_budget`]).
//! - *On a saturated machine, spinning is pure loss.* When something else keeps both CPUs busy
//!   (two `yes > /dev/null`), a yielding spinner hands its CPU to the busy loop, which keeps it
//!   for a whole slice (1.4 ms here); the spinner sees its sample only then, and the lock-step
//!   waits for it: 285 ticks/s instead of ~24 000. [`SpinPolicy`] watches for exactly that, a
//!   spin that overran its budget, and blocks instead; it tries spinning again ever more rarely
//!   while it keeps losing.
//! - *A blocked process must be allowed to preempt.* EEVDF lets a waking task preempt the
//!   running one only if it is eligible and, against a task still inside its slice, only if its
//!   own slice is shorter. With the kernel's default slice a woken fleet process waits behind the
//!   busy loop until the next scheduling event on its CPU: the 4 ms scheduler tick or, most
//!   often, the launcher's 2 ms supervision poll. That was the "1 ms floor" (993 ticks/s with
//!   spinning off). [`ask_for_short_slices`] asks for 100 µs, the kernel's minimum: no privilege
//!   is needed, and a process gets no more CPU for it, only sooner.

use std::cell::RefCell;
use std::time::{Duration, Instant};

use super::{Bell, BusError, Doorbells};

/// The environment variable that overrides [`spin_budget`], in microseconds (0: never spin).
pub const SPIN_ENV: &str = "FLEET_SPIN_US";

/// The environment variable that overrides the slice [`ask_for_short_slices`] asks for, in
/// microseconds (0: keep the kernel's default).
pub const SLICE_ENV: &str = "FLEET_SLICE_US";

fn env_us(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// How long a process spins at most (yielding the CPU at each turn) for the next sample before
/// it sleeps on its doorbell: 200 µs unless [`SPIN_ENV`] says otherwise. Whether it spins at all
/// is [`SpinPolicy`]'s call.
///
/// The spin must outlast a whole tick of the lock-step, since an agent waits from its answer to
/// the next tick: a spin shorter than the tick ends in a block, the block lengthens the tick, and
/// the fleet locks into its slow pace. 50 µs was about one tick and left the 4-follower fleet
/// alternating between ~16 k and ~33 k ticks/s; 200 µs is about four ticks (BENCHMARKS.md).
///
/// At wall-clock pace (`fleet run --realtime`) the launcher sets 0: a tick then lasts a control
/// period, every spin would end in a block, and waking costs nothing worth saving.
pub fn spin_budget() -> Duration {
    static SPIN: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();
    *SPIN.get_or_init(|| Duration::from_micros(env_us(SPIN_ENV, 200)))
}

/// Ask the kernel for a 100 µs time slice (EEVDF's custom slice, Linux 6.12 and later; unless
/// [`SLICE_ENV`] says otherwise) for the calling thread and every process it starts from now on.
/// Returns whether the kernel took it. The launcher asks before it spawns a run's processes, so
/// the recorder and the launcher's own supervision poll have it too; [`wait_ready`] asks once
/// more, for a process started some other way.
///
/// Why: see the module's doc. The slice is a latency request, not a share: a process with a
/// short slice is picked sooner and preempted sooner, and gets the same CPU time. The nice value
/// and the policy are kept; a process under another policy (real-time, `SCHED_IDLE`) is left as
/// it is. Older kernels accept the call and ignore the slice.
pub fn ask_for_short_slices() -> bool {
    let us = env_us(SLICE_ENV, 100);
    if us == 0 {
        return false;
    }
    set_slice(Duration::from_micros(us))
}

#[cfg(target_os = "linux")]
fn set_slice(slice: Duration) -> bool {
    /// `struct sched_attr` of sched_setattr(2), its first version (48 bytes).
    #[repr(C)]
    #[derive(Default)]
    struct SchedAttr {
        size: u32,
        policy: u32,
        flags: u64,
        nice: i32,
        priority: u32,
        runtime: u64,
        deadline: u64,
        period: u64,
    }
    const SCHED_OTHER: u32 = 0;
    const SCHED_BATCH: u32 = 3;
    let size = std::mem::size_of::<SchedAttr>() as u32;
    let mut attr = SchedAttr::default();
    // SAFETY: sched_getattr writes at most `size` bytes into `attr`, which is that large.
    let r = unsafe {
        libc::syscall(
            libc::SYS_sched_getattr,
            0,
            &mut attr as *mut SchedAttr,
            size,
            0,
        )
    };
    if r != 0 || !matches!(attr.policy, SCHED_OTHER | SCHED_BATCH) {
        return false;
    }
    // The nice value read back is passed back: setting 0 would be a raise, refused without
    // privilege (or, as root, silently undoing the user's `nice`).
    attr.size = size;
    attr.flags = 0;
    attr.runtime = slice.as_nanos() as u64;
    // SAFETY: sched_setattr reads `attr.size` bytes of `attr`.
    let r = unsafe { libc::syscall(libc::SYS_sched_setattr, 0, &attr as *const SchedAttr, 0) };
    r == 0
}

#[cfg(not(target_os = "linux"))]
fn set_slice(_: Duration) -> bool {
    false
}

/// Whether the next wait spins: spin while spinning pays, rest (block at once) when it does not.
///
/// A spin that catches its sample within the budget saved a wake-up ([`WAKE_US`] of credit). A
/// spin that ran out its budget cost a little CPU ([`EXPIRED_US`]). A spin that *overran* its
/// budget lost the CPU for that long during a yield — something else held it for a scheduler
/// slice, which is what a saturated machine does — and costs every microsecond of the overrun.
/// Spinning goes on while the credit stays positive, so one lost slice (≥ 1 ms) ends it at once,
/// while a quiet machine's occasional late tick does not. Then the policy rests: it blocks for
/// [`REST_MIN`] waits, spins once to probe, and rests [`REST_GROWTH`] times longer after every
/// probe that fails, up to [`REST_MAX`] waits (about a second under load, half a second once the
/// machine is quiet again); credit back at its cap means the machine is quiet, and rests start
/// short again. Probes are rare because each one on a busy machine costs a slice for the whole
/// lock-step; and a spinner that keeps catching its samples on a busy machine still burns CPU
/// time the scheduler charges it, which it later pays for in waits.
///
/// Pure and deterministic: [`wait_ready`] measures, this decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpinPolicy {
    /// µs the recent spins saved, net, at most [`BALANCE_MAX`].
    balance: i64,
    /// Waits left to block before the next probe.
    resting: u32,
    /// How long the next rest lasts, in waits.
    rest: u32,
}

/// What a spin that caught its sample saved: a wake-up of a blocked process, µs (tens here).
const WAKE_US: i64 = 25;
/// What a spin that ran its budget out without a sample cost, µs: yielding, it gave its CPU
/// to whoever needed it, so little; spinning stops when fewer than one spin in five catches.
const EXPIRED_US: i64 = 6;
/// The most credit spinning keeps: a quiet machine absorbs an overrun of this many µs.
const BALANCE_MAX: i64 = 64 * WAKE_US;
/// The credit a probe starts with: two catches' worth.
const PROBE: i64 = 2 * WAKE_US;
/// The first rest, in waits.
const REST_MIN: u32 = 16;
/// How much longer each rest lasts than the last, while probes fail.
const REST_GROWTH: u32 = 8;
/// The longest rest, in waits.
const REST_MAX: u32 = 8192;

impl Default for SpinPolicy {
    fn default() -> Self {
        Self::new()
    }
}

impl SpinPolicy {
    /// A policy that starts out spinning, with half the credit it can hold.
    pub const fn new() -> Self {
        Self {
            balance: BALANCE_MAX / 2,
            resting: 0,
            rest: REST_MIN,
        }
    }

    /// Whether the next wait spins; a wait that does not counts down the rest.
    pub fn spins(&mut self) -> bool {
        if self.resting == 0 {
            return true;
        }
        self.resting -= 1;
        if self.resting == 0 {
            self.balance = PROBE;
        }
        false
    }

    /// What the last spin came to: whether it `found` its sample, after `spent` (the time when
    /// it found it, or when it gave up), against the `budget` it had.
    pub fn record(&mut self, found: bool, spent: Duration, budget: Duration) {
        let over = spent.saturating_sub(budget).as_micros().min(1 << 40) as i64;
        if found && over == 0 {
            self.balance = (self.balance + WAKE_US).min(BALANCE_MAX);
            if self.balance == BALANCE_MAX {
                self.rest = REST_MIN;
            }
            return;
        }
        self.balance -= EXPIRED_US + over;
        if self.balance <= 0 {
            self.balance = 0;
            self.resting = self.rest;
            self.rest = (self.rest * REST_GROWTH).min(REST_MAX);
        }
    }
}

thread_local! {
    /// This thread's policy; `None` until its first wait (which asks for the short slice).
    static POLICY: RefCell<Option<SpinPolicy>> = const { RefCell::new(None) };
}

/// Wait until `ready()` holds: spin for at most [`spin_budget`] if [`SpinPolicy`] says spinning
/// pays, then sleep on `bell` for at most `timeout`. Returns whether `ready()` held.
///
/// The bell's counter is read before the last look at the data, so a ring between that look and
/// the sleep ends the sleep at once ([`Doorbells::wait`]): no wake-up is ever missed, and none is
/// left pending to cost a stale one later.
pub fn wait_ready(
    bells: &Doorbells,
    bell: Bell,
    timeout: Duration,
    mut ready: impl FnMut() -> bool,
) -> Result<bool, BusError> {
    let spin = spin_budget();
    let spins = POLICY.with_borrow_mut(|p| {
        let p = p.get_or_insert_with(|| {
            ask_for_short_slices();
            SpinPolicy::new()
        });
        !spin.is_zero() && p.spins()
    });
    if spins {
        let t0 = Instant::now();
        let (found, spent) = loop {
            // The time is taken after the look: a sample found after a yield that lost the CPU
            // for a slice is found late, and must count as such.
            let found = ready();
            let spent = t0.elapsed();
            if found || spent >= spin {
                break (found, spent);
            }
            std::thread::yield_now();
        };
        POLICY.with_borrow_mut(|p| {
            if let Some(p) = p {
                p.record(found, spent, spin);
            }
        });
        if found {
            return Ok(true);
        }
    }
    let heard = bells.heard(bell);
    if ready() {
        return Ok(true);
    }
    // IMPORTANT: a sleep ends early when the process is stopped and continued
    // (SIGSTOP/SIGCONT, signal(7)), though no handler ran; that is a paused process resuming,
    // not a termination.
    if !bells.wait(bell, heard, timeout) && super::open::termination_requested() {
        return Err(BusError::Terminated);
    }
    Ok(ready())
}

#[cfg(test)]
mod tests {
    use super::*;

    const BUDGET: Duration = Duration::from_micros(200);
    const QUICK: Duration = Duration::from_micros(30);

    /// Spins, each found after `spent`, until the policy rests.
    fn spin_until_rest(p: &mut SpinPolicy, spent: Duration) {
        for _ in 0..10_000 {
            assert!(p.spins());
            p.record(true, spent, BUDGET);
            if p.resting > 0 {
                return;
            }
        }
        panic!("never stopped spinning");
    }

    /// The waits the policy blocks before it spins again (that spin included).
    fn rest_length(p: &mut SpinPolicy) -> u32 {
        let mut n = 0;
        while !p.spins() {
            n += 1;
        }
        n
    }

    #[test]
    fn spins_that_catch_keep_spinning() {
        let mut p = SpinPolicy::new();
        for _ in 0..10_000 {
            assert!(p.spins());
            p.record(true, QUICK, BUDGET);
        }
    }

    #[test]
    fn one_spin_that_lost_a_time_slice_stops_spinning_at_once() {
        let mut p = SpinPolicy::new();
        for _ in 0..100 {
            assert!(p.spins());
            p.record(true, QUICK, BUDGET);
        }
        // A busy loop held the CPU for a scheduler slice during the spin's last yield.
        assert!(p.spins());
        p.record(true, Duration::from_millis(3), BUDGET);
        assert!(!p.spins());
    }

    #[test]
    fn a_saturated_machine_is_probed_ever_more_rarely() {
        let mut p = SpinPolicy::new();
        spin_until_rest(&mut p, Duration::from_millis(2));
        let mut rests = Vec::new();
        for _ in 0..12 {
            rests.push(rest_length(&mut p));
            // The probe: one spin, and it loses a slice again.
            p.record(false, Duration::from_millis(2), BUDGET);
        }
        assert_eq!(rests[0], REST_MIN);
        assert!(
            rests
                .windows(2)
                .all(|w| w[1] == (REST_GROWTH * w[0]).min(REST_MAX))
        );
        assert_eq!(*rests.last().unwrap(), REST_MAX);
    }

    #[test]
    fn spinning_comes_back_when_the_load_goes() {
        let mut p = SpinPolicy::new();
        spin_until_rest(&mut p, Duration::from_millis(2));
        for _ in 0..12 {
            rest_length(&mut p);
            p.record(false, Duration::from_millis(2), BUDGET);
        }
        rest_length(&mut p);
        // The machine is quiet again: the probe catches, and so does every spin after it.
        for _ in 0..10_000 {
            p.record(true, QUICK, BUDGET);
            assert!(p.spins());
        }
        // Back to short rests: a new burst of load is probed soon after it ends.
        spin_until_rest(&mut p, Duration::from_millis(2));
        assert_eq!(rest_length(&mut p), REST_MIN);
    }

    #[test]
    fn spins_that_mostly_expire_stop_and_a_fair_share_of_catches_keeps_them() {
        // Nothing holds the CPU, but the sample comes after the budget nine times in ten.
        let mut p = SpinPolicy::new();
        let mut stopped = false;
        for i in 0..1000 {
            if !p.spins() {
                stopped = true;
                break;
            }
            p.record(
                i % 10 == 0,
                if i % 10 == 0 { QUICK } else { BUDGET },
                BUDGET,
            );
        }
        assert!(stopped);
        // One in three caught: spinning goes on.
        let mut p = SpinPolicy::new();
        for i in 0..10_000 {
            assert!(p.spins());
            p.record(i % 3 == 0, if i % 3 == 0 { QUICK } else { BUDGET }, BUDGET);
        }
    }

    #[test]
    fn a_waiter_returns_when_data_is_there_and_times_out_when_not() {
        let p = format!("fleettest{}wait_", std::process::id());
        {
            let bells = Doorbells::open(&p).unwrap();
            let t0 = Instant::now();
            assert!(!wait_ready(&bells, Bell::Tick, Duration::from_millis(20), || false).unwrap());
            assert!(t0.elapsed() >= Duration::from_millis(20));
            assert!(wait_ready(&bells, Bell::Tick, Duration::from_secs(5), || true).unwrap());
        }
        crate::bus::remove_leftovers(&p);
    }
}
