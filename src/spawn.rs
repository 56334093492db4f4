//! The processes of a run as the launcher starts and watches them: [`Spawner`] starts each role
//! alike (this binary's hidden subcommands, or `python -m fleet agent` for a Python law), with
//! the run's prefix, scenario and environment, its stderr in the run directory; [`Proc`] is one
//! of them, reaped with its peak memory and CPU time.

use std::fs;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};

use anyhow::{Context, Result};

use plant::bus::LAUNCHER_ENV;

/// One process of a run.
pub(crate) struct Proc {
    pub(crate) name: String,
    pub(crate) child: Child,
    pub(crate) stderr: PathBuf,
    pub(crate) status: Option<ExitStatus>,
    /// Peak resident set, KiB (from wait4's rusage once it has ended).
    pub(crate) max_rss_kib: u64,
    /// User + system CPU time, s (from the same rusage).
    pub(crate) cpu_s: f64,
}

impl Proc {
    /// Reap the child if it ended, recording its status and peak memory. Returns true the
    /// moment it is seen ending.
    pub(crate) fn poll(&mut self) -> bool {
        use std::os::unix::process::ExitStatusExt;
        if self.status.is_some() {
            return false;
        }
        let mut status = 0;
        // SAFETY: an all-zero rusage is a valid value for wait4 to fill in.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: wait4 on our own child's pid, non-blocking; the pointers are valid locals.
        let r = unsafe {
            libc::wait4(
                self.child.id() as i32,
                &mut status,
                libc::WNOHANG,
                &mut usage,
            )
        };
        if r <= 0 {
            return false;
        }
        self.status = Some(ExitStatus::from_raw(status));
        self.max_rss_kib = usage.ru_maxrss as u64;
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        self.cpu_s = secs(usage.ru_utime) + secs(usage.ru_stime);
        true
    }

    pub(crate) fn signal(&self, sig: i32) {
        if self.status.is_none() {
            // SAFETY: kill(2) on our own child, which has not been reaped yet.
            unsafe { libc::kill(self.child.id() as i32, sig) };
        }
    }

    pub(crate) fn stderr_tail(&self) -> String {
        let Ok(mut f) = fs::File::open(&self.stderr) else {
            return String::new();
        };
        let len = f.metadata().map(|m| m.len()).unwrap_or(0);
        let _ = f.seek(SeekFrom::Start(len.saturating_sub(2000)));
        let mut s = String::new();
        let _ = f.read_to_string(&mut s);
        s
    }
}

/// The files the launcher writes for a run's processes.
pub(crate) struct RunFiles<'a> {
    /// The resolved scenario.
    pub(crate) scenario: &'a Path,
    /// The run's laws, for the recorder and the live view.
    pub(crate) laws: &'a Path,
}

/// The processes of a run, started alike.
pub(crate) struct Spawner<'a> {
    pub(crate) exe: PathBuf,
    pub(crate) prefix: &'a str,
    pub(crate) scenario_file: &'a Path,
    pub(crate) run_dir: &'a Path,
    /// Environment given to every process.
    pub(crate) env: Vec<(&'static str, String)>,
}

impl Spawner<'_> {
    pub(crate) fn spawn(&self, role: &str, extra: &[String], label: &str) -> Result<Proc> {
        self.spawn_program(&self.exe, &[], role, extra, label)
    }

    /// A vehicle whose law is a Python class: `PYTHON -m fleet agent …`, the `fleet` module's
    /// agent, which runs the same loop as `fleet agent` around the class.
    pub(crate) fn spawn_python(
        &self,
        python: &Path,
        extra: &[String],
        label: &str,
    ) -> Result<Proc> {
        self.spawn_program(python, &["-m", "fleet"], "agent", extra, label)
    }

    fn spawn_program(
        &self,
        program: &Path,
        before: &[&str],
        role: &str,
        extra: &[String],
        label: &str,
    ) -> Result<Proc> {
        let stderr = self
            .run_dir
            .join(format!("{}.stderr", label.replace(' ', "-")));
        let err_file = fs::File::create(&stderr)?;
        let mut cmd = Command::new(program);
        cmd.args(before);
        let launcher = std::process::id();
        // The run ends with its launcher, even with a `kill -9` of it: each process gets SIGTERM,
        // which every role takes as a termination, and the last one out cleans up
        // ([`plant::bus::LastOut`]).
        // They stay in the launcher's session, which is one of its own ([`crate::session`]): the
        // scheduler takes the whole fleet as one group.
        crate::session::dies_with_us(&mut cmd, libc::SIGTERM, false);
        cmd.envs(self.env.iter().map(|(k, v)| (k, v)))
            .env(LAUNCHER_ENV, launcher.to_string())
            .arg(role)
            .args(extra)
            .arg("--prefix")
            .arg(self.prefix)
            .arg("--scenario")
            .arg(self.scenario_file)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err_file);
        let child = cmd
            .spawn()
            .with_context(|| format!("spawning {label} ({})", program.display()))?;
        Ok(Proc {
            name: label.into(),
            child,
            stderr,
            status: None,
            max_rss_kib: 0,
            cpu_s: 0.0,
        })
    }
}

/// Make the run directory, the owner's alone: it holds the scenario and every process's stderr.
/// IMPORTANT: never an existing directory, which someone else could have made (and could read).
pub(crate) fn private_dir(dir: &Path) -> Result<()> {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    fs::DirBuilder::new()
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("creating {}", dir.display()))?;
    // The umask can only take bits away; set them exactly, whatever it is.
    fs::set_permissions(dir, fs::Permissions::from_mode(0o700))
        .with_context(|| format!("setting the mode of {}", dir.display()))
}

/// How a process ended, for messages: "exited with status 3", "was killed by signal 9".
pub(crate) fn describe(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(0), _) => "exited normally".into(),
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => "ended".into(),
    }
}
