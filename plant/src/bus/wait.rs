//! Waiting for the next sample: spin while spinning pays, block when it does not.
//!
//! EXPERIMENT BUILD: knobs FLEET_POLL_US, FLEET_ADAPT, FLEET_WAIT_STATS.

use std::cell::RefCell;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;

use super::{BusError, Ipc};

/// The environment variable that overrides [`spin_budget`], in microseconds (0: never spin).
pub const SPIN_ENV: &str = "FLEET_SPIN_US";

/// The environment variable that overrides the scheduler slice [`ask_for_short_slices`] asks
/// for, in microseconds (0: leave the kernel's default).
pub const SLICE_ENV: &str = "FLEET_SLICE_US";

fn env_us(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// How long a process spins at most (yielding the CPU at each turn) for the next sample before
/// it blocks on its listener: 200 µs unless [`SPIN_ENV`] says otherwise.
pub fn spin_budget() -> Duration {
    static SPIN: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();
    *SPIN.get_or_init(|| Duration::from_micros(env_us(SPIN_ENV, 200)))
}

fn poll_budget() -> Duration {
    static POLL: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();
    *POLL.get_or_init(|| Duration::from_micros(env_us("FLEET_POLL_US", 0)))
}

fn adapt() -> bool {
    static A: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *A.get_or_init(|| env_us("FLEET_ADAPT", 1) != 0)
}

fn stats_on() -> bool {
    static A: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *A.get_or_init(|| env_us("FLEET_WAIT_STATS", 0) != 0)
}

/// Ask the kernel for a short time slice for this thread and the processes it starts.
pub fn ask_for_short_slices() -> bool {
    let us = env_us(SLICE_ENV, 100);
    if us == 0 {
        return false;
    }
    set_slice(Duration::from_micros(us))
}

#[cfg(target_os = "linux")]
fn set_slice(slice: Duration) -> bool {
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
    // SAFETY: sched_getattr writes at most `size` bytes into `attr`, a SchedAttr of that size.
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
    attr.size = size;
    attr.flags = 0;
    attr.runtime = slice.as_nanos() as u64;
    // SAFETY: sched_setattr reads `size` bytes of `attr`.
    let r = unsafe { libc::syscall(libc::SYS_sched_setattr, 0, &attr as *const SchedAttr, 0) };
    r == 0
}

#[cfg(not(target_os = "linux"))]
fn set_slice(_: Duration) -> bool {
    false
}

/// The adaptive decision whether to spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpinPolicy {
    balance: i64,
    resting: u32,
    rest: u32,
}

const WAKE_US: i64 = 25;
const EXPIRED_US: i64 = 6;
const BALANCE_MAX: i64 = 64 * WAKE_US;
const PROBE: i64 = 2 * WAKE_US;
const REST_MIN: u32 = 16;
const REST_MAX: u32 = 4096;

impl Default for SpinPolicy {
    fn default() -> Self {
        Self::new()
    }
}

impl SpinPolicy {
    /// A policy that starts out spinning.
    pub const fn new() -> Self {
        Self {
            balance: BALANCE_MAX / 2,
            resting: 0,
            rest: REST_MIN,
        }
    }

    /// Whether the next wait spins.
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

    /// What the last spin came to.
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
            self.rest = (self.rest * 2).min(REST_MAX);
        }
    }
}

#[derive(Default)]
struct State {
    policy: SpinPolicy,
    init: bool,
    waits: u64,
    spun: u64,
    caught: u64,
    late: u64,
    polled: u64,
    blocked: u64,
    spin_time: Duration,
}

thread_local! {
    static STATE: RefCell<State> = RefCell::new(State::default());
}

/// Wait until `ready()` holds: spin for [`spin_budget`], then block on `listener` for at most
/// `timeout`. Returns whether `ready()` held.
pub fn wait_ready(
    listener: &Listener<Ipc>,
    timeout: Duration,
    mut ready: impl FnMut() -> bool,
) -> Result<bool, BusError> {
    let spin = spin_budget();
    let spins = STATE.with_borrow_mut(|s| {
        if !s.init {
            s.init = true;
            ask_for_short_slices();
        }
        s.waits += 1;
        if stats_on() && s.waits.is_multiple_of(4096) {
            eprintln!(
                "wait stats: waits {} spun {} caught {} late {} polled {} blocked {} spin_time {:?} policy {:?}",
                s.waits, s.spun, s.caught, s.late, s.polled, s.blocked, s.spin_time, s.policy
            );
        }
        !spin.is_zero() && (!adapt() || s.policy.spins())
    });
    if spins {
        let t0 = Instant::now();
        let (got, e) = loop {
            let r = ready();
            let e = t0.elapsed();
            if r || e >= spin {
                break (r, e);
            }
            std::thread::yield_now();
        };
        STATE.with_borrow_mut(|s| {
            s.spun += 1;
            s.spin_time += e;
            if got && e <= spin {
                s.caught += 1;
            } else if got {
                s.late += 1;
            }
            s.policy.record(got, e, spin);
        });
        if got {
            return Ok(true);
        }
    }
    let poll = poll_budget();
    if !poll.is_zero() {
        let t0 = Instant::now();
        while t0.elapsed() < poll {
            if ready() {
                STATE.with_borrow_mut(|s| s.polled += 1);
                return Ok(true);
            }
            std::hint::spin_loop();
        }
    }
    if ready() {
        return Ok(true);
    }
    STATE.with_borrow_mut(|s| s.blocked += 1);
    listener.timed_wait(|_| {}, timeout).map_err(|e| match e {
        iceoryx2::port::listener::ListenerWaitError::InterruptSignal => BusError::Terminated,
        e => BusError::Iceoryx {
            what: "wait",
            service: "listener".into(),
            message: format!("{e:?}"),
        },
    })?;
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
        assert!(rests.windows(2).all(|w| w[1] == (2 * w[0]).min(REST_MAX)));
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
}
