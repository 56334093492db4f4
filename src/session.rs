//! A command that starts fleets runs in a session of its own, so the scheduler treats the whole
//! fleet as one group beside whatever else the user's shell runs.
//!
//! Linux's autogroup (on by default) gives each session one group, and shares the CPUs between
//! groups before it shares them between the tasks of a group. Left in the user's shell, the
//! fleet's twenty-odd processes compete one to one with every busy process of that shell (two
//! `yes > /dev/null` took ch3-formation to 0.19 of its unloaded rate); each process in a session
//! of its own did better (0.26–0.34), and the whole fleet in one session of its own best
//! (0.42–0.70): inside one group a process that wakes its neighbour hands over the CPU at
//! once, while across groups it waits for the scheduler's fairness between them (BENCHMARKS.md,
//! "A busy machine").
//!
//! A process cannot leave for a new session while it leads a process group, which a command
//! typed in a shell always does. So the command re-executes itself: the process the user
//! started stays in the foreground, waits for its copy, forwards SIGINT, SIGTERM, SIGHUP and
//! SIGQUIT to it, and exits with its status; the copy calls `setsid` and does the work. The copy
//! dies with its parent (`PR_SET_PDEATHSIG`): a `kill -9` of the process the user sees ends the
//! run as a SIGTERM does, log finished and shared memory removed. Ctrl-Z stops the foreground
//! process only; the fleet runs on and is reaped when it is continued.
//!
//! `FLEET_OWN_SESSIONS=0` keeps everything in the user's session, for comparison.

use std::ffi::OsString;
use std::process::Command;
use std::sync::atomic::{AtomicI32, Ordering};

/// The environment variable that keeps a command in the caller's session (`0`).
pub const SESSIONS_ENV: &str = "FLEET_OWN_SESSIONS";
/// Given to the copy: the pid of the process the user started, which names the run
/// ([`crate::launch::new_prefix`]).
const FRONT_ENV: &str = "FLEET_FRONT_PID";

/// The copy's pid, for the forwarding signal handler.
static COPY: AtomicI32 = AtomicI32::new(0);
/// A signal that came before the copy existed, forwarded once it does.
static PENDING: AtomicI32 = AtomicI32::new(0);

extern "C" fn forward(sig: libc::c_int) {
    let pid = COPY.load(Ordering::SeqCst);
    if pid > 0 {
        // SAFETY: kill(2) is async-signal-safe; the pid is our own child's.
        unsafe { libc::kill(pid, sig) };
    } else {
        PENDING.store(sig, Ordering::SeqCst);
    }
}

/// The pid that names this command's runs: the foreground process the user started, whose pid
/// they see (and `kill`), whether or not this is its copy in a session of its own.
pub fn front_pid() -> u32 {
    front().unwrap_or_else(std::process::id)
}

/// Our parent's pid when we are the copy in a session of our own.
fn front() -> Option<u32> {
    let pid: u32 = std::env::var(FRONT_ENV).ok()?.parse().ok()?;
    // SAFETY: getppid, getsid and getpid cannot fail for the calling process.
    let (ppid, sid, me) = unsafe { (libc::getppid() as u32, libc::getsid(0), libc::getpid()) };
    // Inherited by a process the copy started (`fleet stress` starts `fleet run`): not ours.
    (ppid == pid && sid == me).then_some(pid)
}

/// Run the rest of this command in a session of its own. Returns `None` in the process that
/// should do the work (the copy, or a process that is in a session of its own already, or with
/// `FLEET_OWN_SESSIONS=0`), and `Some(exit status)` in the foreground process once the copy has
/// ended.
pub fn enter() -> Option<i32> {
    if std::env::var(SESSIONS_ENV).is_ok_and(|v| v == "0") || front().is_some() {
        return None;
    }
    // SAFETY: getsid and getpid cannot fail for the calling process.
    if unsafe { libc::getsid(0) == libc::getpid() } {
        return None;
    }
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        // Without our own path the work is done here, in the caller's session: slower under
        // load, otherwise the same.
        Err(_) => return None,
    };
    let front = std::process::id();
    let mut cmd = Command::new(exe);
    let args: Vec<OsString> = std::env::args_os().collect();
    // The same command line as ours, argv[0] included: `ps` shows the two alike, and a tool that
    // looks for a run's processes knows the copy by it (src/cmd/procs.rs).
    {
        use std::os::unix::process::CommandExt;
        if let Some(arg0) = args.first() {
            cmd.arg0(arg0);
        }
    }
    cmd.args(args.iter().skip(1))
        .env(FRONT_ENV, front.to_string());
    dies_with_us(&mut cmd, libc::SIGTERM, true);
    // The handlers before the spawn, so that no signal between the two is lost to the default
    // action (which would kill the foreground and leave the copy to its death signal).
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT] {
        // SAFETY: the handler only reads an atomic and calls kill(2), async-signal-safe both.
        unsafe { libc::signal(sig, forward as *const () as libc::sighandler_t) };
    }
    let mut child = match cmd.spawn() {
        Ok(child) => child,
        Err(e) => {
            eprintln!(
                "fleet: starting the command in a session of its own failed ({e}); running it here"
            );
            for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT] {
                // SAFETY: restoring the default action.
                unsafe { libc::signal(sig, libc::SIG_DFL) };
            }
            return None;
        }
    };
    COPY.store(child.id() as i32, Ordering::SeqCst);
    match PENDING.swap(0, Ordering::SeqCst) {
        0 => {}
        // SAFETY: kill(2) on our own child.
        sig => unsafe {
            libc::kill(child.id() as i32, sig);
        },
    }
    let status = loop {
        match child.wait() {
            Ok(status) => break status,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                eprintln!("fleet: waiting for the command's process failed: {e}");
                return Some(crate::cmd::EXIT_FAILED);
            }
        }
    };
    use std::os::unix::process::ExitStatusExt;
    Some(match (status.code(), status.signal()) {
        (Some(code), _) => code,
        (None, Some(sig)) => {
            eprintln!(
                "fleet: the command's process was killed by signal {sig} ({})",
                signal_name(sig)
            );
            128 + sig
        }
        (None, None) => crate::cmd::EXIT_FAILED,
    })
}

/// Make the child that `cmd` starts get `signal` when this process dies (`PR_SET_PDEATHSIG`),
/// even if that happened between fork and exec; and, with `new_session`, lead a session of its
/// own (`setsid`).
pub fn dies_with_us(cmd: &mut Command, signal: libc::c_int, new_session: bool) {
    let parent = std::process::id();
    // SAFETY: between fork and exec only async-signal-safe calls (setsid, prctl, getppid, _exit).
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(move || {
            if new_session && libc::setsid() < 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::prctl(libc::PR_SET_PDEATHSIG, signal) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died before the prctl: nobody would ever tell this process.
            if libc::getppid() as u32 != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGKILL => "SIGKILL: the kernel's out-of-memory killer, or someone's kill -9",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        _ => "a signal",
    }
}
