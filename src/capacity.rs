//! Whether this machine can hold a run of the scenario's size, asked before anything starts:
//! the bus's shared memory against the free space of /dev/shm, the recorder's file descriptors
//! against `RLIMIT_NOFILE`, and the run's processes against `RLIMIT_NPROC`. The bus itself has
//! no team cap beyond [`plant::bus::MAX_FOLLOWERS`]; what a run needs is
//! [`plant::bus::footprint`].

use anyhow::Result;
use plant::Scenario;

use crate::cmd::InputError;

/// Refuse `s` with a message saying which resource is short, by how much; raise the soft
/// descriptor limit to the hard one first when that is what it takes (the children inherit it).
pub fn check(s: &Scenario) -> Result<()> {
    let need = plant::bus::footprint(s.n_followers() + 1, s.links().len());
    let cars = s.n_followers();
    let shm = plant::bus::shm_directory();
    if let Some(free) = free_bytes(&shm)
        && need.shm_bytes > free
    {
        return Err(InputError(format!(
            "{cars} followers: the run's shared memory would take up to {} MB, but {shm} has {} MB \
             free (its pools are sized for every queue full; free space, or a smaller team)",
            need.shm_bytes >> 20,
            free >> 20
        ))
        .into());
    }
    if !raise_fds(need.fds) {
        return Err(InputError(format!(
            "{cars} followers: the recorder may hold {} file descriptors, more than this \
             process may open (`ulimit -n` {}, hard limit {})",
            need.fds,
            limit(libc::RLIMIT_NOFILE).0,
            limit(libc::RLIMIT_NOFILE).1
        ))
        .into());
    }
    let (nproc, _) = limit(libc::RLIMIT_NPROC);
    if nproc != libc::RLIM_INFINITY {
        let running = user_tasks();
        if running + need.processes > nproc {
            return Err(InputError(format!(
                "{cars} followers: the run needs {} processes (one per car, the leader, the plant, \
                 the channel, the recorder), but this user runs {running} of its {nproc} \
                 (`ulimit -u`)",
                need.processes
            ))
            .into());
        }
    }
    Ok(())
}

/// Free bytes of the file system at `dir` (for an unprivileged user), if it can be asked.
fn free_bytes(dir: &str) -> Option<u64> {
    let c = std::ffi::CString::new(dir).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a valid C string and a zeroed statvfs to fill.
    (unsafe { libc::statvfs(c.as_ptr(), &mut st) } == 0)
        .then(|| st.f_bavail as u64 * st.f_frsize as u64)
}

/// (soft, hard) of a resource limit.
fn limit(resource: libc::__rlimit_resource_t) -> (u64, u64) {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit fills the struct it is given.
    unsafe { libc::getrlimit(resource, &mut r) };
    (r.rlim_cur, r.rlim_max)
}

/// Whether `need` descriptors may be open, after raising the soft limit towards the hard one.
fn raise_fds(need: u64) -> bool {
    let (soft, hard) = limit(libc::RLIMIT_NOFILE);
    if soft >= need {
        return true;
    }
    if hard < need {
        return false;
    }
    let r = libc::rlimit {
        rlim_cur: need as libc::rlim_t,
        rlim_max: hard as libc::rlim_t,
    };
    // SAFETY: setrlimit reads the struct it is given; lowering nothing.
    unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &r) == 0 }
}

/// Tasks (threads count against `RLIMIT_NPROC`) of this user now, from /proc.
fn user_tasks() -> u64 {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: getuid cannot fail.
    let uid = unsafe { libc::getuid() };
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return 0;
    };
    rd.flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .bytes()
                .all(|b| b.is_ascii_digit())
        })
        .filter(|e| e.metadata().is_ok_and(|m| m.uid() == uid))
        .map(|e| std::fs::read_dir(e.path().join("task")).map_or(1, |t| t.count() as u64))
        .sum()
}
