//! The log is the whole run, or the run says it is not: a recorder stopped (SIGSTOP), asked to
//! stop alone (SIGTERM, SIGINT) or dead before it wrote; targets that cannot take a log
//! (devices, directories, read-only places) and readers that must not read without end; the
//! modes of what a run writes. Real processes and real signals throughout.

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::util::{
    TempDir, alive, bin, crash_scenario, describe, fleet_ok, hidden, messages, partial_with,
    python_validate, report, run_pids, shm_entries, wait_for_role,
};

/// `fleet ARGS` in `dir`, spawned with its output piped.
fn spawn(dir: &Path, args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fleet")
}

/// Wait for a run; then no process of it may be left, nor its shared memory.
fn finish(child: Child) -> Output {
    let pid = child.id();
    let seen = run_pids(pid);
    let out = child.wait_with_output().expect("wait for fleet");
    let left: Vec<u32> = seen.into_iter().filter(|&p| alive(p)).collect();
    assert!(left.is_empty(), "processes left: {left:?}");
    let shm = shm_entries(&format!("fleet{pid}x"));
    assert!(shm.is_empty(), "shared memory left behind: {shm:?}");
    out
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

fn kill(pid: u32, sig: &str) {
    let st = Command::new("kill")
        .args([&format!("-{sig}"), &pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success(), "kill -{sig} {pid}");
}

/// The run directory a launcher kept (`--keep-run-dir`), `/tmp/fleet<pid>x…run`.
fn run_dir(launcher: u32) -> Option<PathBuf> {
    let prefix = format!("fleet{launcher}x");
    fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            let n = p.file_name().unwrap().to_string_lossy().to_string();
            n.starts_with(&prefix) && n.ends_with("run")
        })
}

fn mode(p: &Path) -> u32 {
    fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o777
}

/// "the log holds N of M ticks: K missing" in `err`, as (N, M, K).
fn gap_in(err: &str) -> Option<(u64, u64, u64)> {
    let at = err.find("the log holds ")?;
    let words: Vec<&str> = err[at..].split_whitespace().collect();
    let num = |i: usize| words.get(i)?.trim_end_matches(':').parse().ok();
    Some((num(3)?, num(5)?, num(7)?))
}

#[test]
fn a_recorder_stopped_for_10_s_holds_the_fleet_back_and_loses_nothing() {
    let dir = TempDir::new("rec-stop");
    let run = ["run", "ch3-formation", "--duration", "30"];
    fleet_ok(&dir.0, &[&run[..], &["--out", "calm.mcap"]].concat());

    let child = spawn(
        &dir.0,
        &[&run[..], &["--out", "stop.mcap", "--keep-run-dir"]].concat(),
    );
    let pid = child.id();
    let recorder = wait_for_role(pid, &["recorder"]);
    partial_with(&dir.0, 1 << 20);
    kill(recorder, "STOP");
    std::thread::sleep(Duration::from_secs(10));
    kill(recorder, "CONT");
    // Signals that ask nothing of it (iceoryx2 catches them all, and each cuts a sleep short)
    // while it catches up: none may end the recording.
    for _ in 0..20 {
        // (Unchecked: on a fast machine the run may be over before the last.)
        let _ = Command::new("kill")
            .args(["-WINCH", &recorder.to_string()])
            .status();
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = finish(child);
    let kept = run_dir(pid).expect("the run directory was kept");
    let timing = fs::read(kept.join("plant-timing.json"));
    fs::remove_dir_all(&kept).unwrap();
    assert!(
        o.status.success(),
        "{}",
        describe(&["run (recorder stopped)"], &o)
    );
    assert!(
        text(&o.stdout).contains("log: stop.mcap  (30000 ticks"),
        "{}",
        text(&o.stdout)
    );
    let r = report(&dir.0, &dir.path("stop.mcap"));
    assert_eq!(
        (r["ticks"].as_u64(), r["dropped_messages"].as_u64()),
        (Some(30000), Some(0))
    );
    // Message for message the run it would have been: nothing lost, no deadline missed while
    // the recorder was away, no car's motors switched off.
    assert!(
        messages(&dir.path("calm.mcap")) == messages(&dir.path("stop.mcap")),
        "the stopped recorder's log differs from the undisturbed run's"
    );
    // And the fleet waited for it rather than running on: one window of 1000 ticks lasted the
    // stop (the plant's queue of truth holds about a thousand ticks).
    let timing: serde_json::Value = serde_json::from_slice(&timing.unwrap()).unwrap();
    let slowest = timing["window_rates"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r.as_f64())
        .fold(f64::INFINITY, f64::min);
    assert!(
        slowest < 1000.0 / 9.0,
        "no window of the plant took the 10 s stop (slowest {slowest:.0} ticks/s): the fleet ran on"
    );
}

#[test]
fn sigterm_or_sigint_to_the_recorder_alone_fails_the_run_and_names_the_gap() {
    let dir = TempDir::new("rec-term");
    for sig in ["TERM", "INT"] {
        let out = format!("{sig}.mcap");
        let child = spawn(
            &dir.0,
            &["run", "ch3-formation", "--duration", "30", "--out", &out],
        );
        let recorder = wait_for_role(child.id(), &["recorder"]);
        partial_with(&dir.0, 1 << 20);
        kill(recorder, sig);
        let o = finish(child);
        let (stdout, err) = (text(&o.stdout), text(&o.stderr));
        assert_eq!(o.status.code(), Some(1), "{}", describe(&[sig], &o));
        assert!(
            err.contains("the recorder ended the log early (SIGINT or SIGTERM reached it)"),
            "{err}"
        );
        let (held, of, missing) = gap_in(&err).unwrap_or_else(|| panic!("no gap named: {err}"));
        assert!(
            of == 30000 && held + missing == of && held > 0 && missing > 0,
            "{err}"
        );
        // Nothing that a whole run would print.
        assert!(
            !stdout.contains("expect: pass") && !stdout.contains("ticks in"),
            "{stdout}"
        );
        // The log is finished, valid, this run's, and says the same.
        let path = dir.path(&out);
        let states = python_validate(&path)["topics"]["/plant/vehicles/1/state"]
            .as_u64()
            .unwrap();
        assert!(
            states <= held && states + 64 >= held,
            "{states} states, {held} ticks"
        );
        let r = report(&dir.0, &path);
        assert_eq!(
            (r["ticks"].as_u64(), r["ticks_expected"].as_u64()),
            (Some(held), Some(30000))
        );
        let log = crate::util::load_log(&path);
        let last = &log.events.last().unwrap().data;
        assert!(
            last.role == "recorder"
                && last.message.starts_with(&format!(
                    "recording terminated: {held} of 30000 ticks written"
                )),
            "{}",
            last.message
        );
        let table = text(&fleet_ok(&dir.0, &["report", &out]).stdout);
        assert!(
            table.contains(&format!("{held} of 30000 ticks ({missing} missing)")),
            "{table}"
        );
    }
    assert!(hidden(&dir.0).is_empty(), "{:?}", hidden(&dir.0));
}

#[test]
fn a_recorder_that_dies_before_writing_leaves_an_existing_file_byte_identical() {
    let dir = TempDir::new("rec-foreign");
    // An earlier run's file at the target; not one a reader could take for this run's.
    let old = b"an earlier run's log\n".repeat(4096);
    fs::write(dir.path("old.mcap"), &old).unwrap();
    dir.unreadable("old.mcap");
    let crash = |name: &str, start_s: f64| {
        let extra = format!("\n[[crashes]]\nprocess = \"recorder\"\nstart_s = {start_s:?}\n");
        crash_scenario(&dir.0, name, 6.0, &extra)
    };
    let early = crash("early.toml", 0.0);
    let o = finish(spawn(
        &dir.0,
        &["run", &early.to_string_lossy(), "--out", "old.mcap"],
    ));
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{}", describe(&["early"], &o));
    assert!(
        err.contains("the recorder was killed by signal 9")
            && err.contains("so there is no log: old.mcap is left as it was")
            && err.contains("(no log)"),
        "{err}"
    );
    assert!(
        fs::read(dir.path("old.mcap")).unwrap() == old,
        "old.mcap was changed"
    );
    assert!(hidden(&dir.0).is_empty(), "{:?}", hidden(&dir.0));

    // A recorder that dies having written: the log recovered is this run's, and replaces it.
    let late = crash("late.toml", 3.0);
    let o = finish(spawn(
        &dir.0,
        &["run", &late.to_string_lossy(), "--out", "old.mcap"],
    ));
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{}", describe(&["late"], &o));
    let (held, of, _) = gap_in(&err).unwrap_or_else(|| panic!("no gap named: {err}"));
    assert!(of == 6000 && held > 0 && held <= 3000, "{err}");
    python_validate(&dir.path("old.mcap"));
    let log = crate::util::load_log(&dir.path("old.mcap"));
    assert_eq!(
        (log.run.duration_s, log.ticks_held()),
        (6.0, held),
        "this run's log"
    );
    assert!(hidden(&dir.0).is_empty(), "{:?}", hidden(&dir.0));
}

/// Run `fleet ARGS` in `dir` to its end (killed after 20 s): exit code, wall time, peak memory
/// (KiB) and stderr.
///
/// IMPORTANT: the peak is the child's own `VmHWM`, sampled while it runs. `wait4`'s `ru_maxrss`
/// would not do: Linux carries the high-water mark across `execve`, so a child forked from this
/// test process (which holds whole logs in memory) would report the test's size.
fn measured(dir: &Path, args: &[&str]) -> (Option<i32>, Duration, u64, String) {
    let err_path = dir.join("measured.stderr");
    let t0 = Instant::now();
    let mut child = Command::new(bin())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap();
    let hwm = |pid: u32| -> Option<u64> {
        let status = fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    let mut peak = 0;
    let status = loop {
        peak = peak.max(hwm(child.id()).unwrap_or(0));
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if t0.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let took = t0.elapsed();
    let err = fs::read_to_string(&err_path).unwrap();
    (status.code(), took, peak, err)
}

#[test]
fn devices_directories_and_read_only_places_are_refused_at_once_with_their_cause() {
    let dir = TempDir::new("rec-targets");
    let device = |d: &str| format!("{d}: a character device, not a regular file");
    for (args, says) in [
        (
            &["run", "--duration", "1", "--out", "/dev/full"][..],
            device("/dev/full"),
        ),
        (&["report", "/dev/full"], device("/dev/full")),
        (&["recover", "/dev/full"], device("/dev/full")),
        (
            &["recover", "/dev/zero", "--out", "z.mcap"],
            device("/dev/zero"),
        ),
        (&["layout", "/dev/zero"], device("/dev/zero")),
        // Not a log, but read the same way: a scenario.
        (
            &["check", "/dev/zero"],
            "/dev/zero: cannot read: not a regular file".into(),
        ),
    ] {
        let (code, took, rss_kib, err) = measured(&dir.0, args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(took < Duration::from_secs(5), "{args:?} took {took:?}");
        assert!(rss_kib < 100 * 1024, "{args:?} grew to {rss_kib} KiB");
        assert!(err.contains(&says), "{args:?}: {err}");
    }
    assert!(!dir.path("z.mcap").exists());

    // An existing directory at the target.
    fs::create_dir(dir.path("d.mcap")).unwrap();
    let (code, _, _, err) = measured(&dir.0, &["run", "--duration", "1", "--out", "d.mcap"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--out d.mcap: a directory, not a regular file"),
        "{err}"
    );
    assert_eq!(fs::read_dir(dir.path("d.mcap")).unwrap().count(), 0);

    // A place this process may not write: a read-only mount where it may mount one (root),
    // else a directory without write permission (root would write there anyway).
    let ro = dir.path("ro");
    fs::create_dir(&ro).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "ro,size=64k", "tmpfs"])
        .arg(&ro)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        fs::set_permissions(&ro, fs::Permissions::from_mode(0o555)).unwrap();
    }
    let (code, _, _, err) = measured(&dir.0, &["run", "--duration", "1", "--out", "ro/x.mcap"]);
    if mounted {
        let _ = Command::new("umount").arg(&ro).status();
    } else {
        fs::set_permissions(&ro, fs::Permissions::from_mode(0o755)).unwrap();
    }
    let cause = if mounted {
        "Read-only file system (EROFS, os error 30)"
    } else {
        "Permission denied (EACCES, os error 13)"
    };
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--out ro/x.mcap: cannot create the log's file beside it (ro/.fleet")
            && err.contains(cause),
        "{err}"
    );
    assert!(!err.contains("recover"), "{err}");
}

#[test]
fn the_log_and_the_run_directory_are_private_under_umask_022() {
    let dir = TempDir::new("rec-modes");
    let run = |out: &str, extra: &str| {
        let cmd = format!(
            "umask 022 && exec '{}' run --duration 10 --out {out} --keep-run-dir {extra}",
            bin().display()
        );
        Command::new("sh")
            .args(["-c", &cmd])
            .current_dir(&dir.0)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let child = run("m.mcap", "");
    let pid = child.id();
    // While the run lasts: the partial file and the run directory.
    let part = partial_with(&dir.0, 0);
    assert_eq!(mode(&part), 0o600, "{}", part.display());
    let o = finish(child);
    assert!(o.status.success(), "{}", describe(&["run (umask 022)"], &o));
    let kept = run_dir(pid).expect("the run directory was kept");
    let dir_mode = mode(&kept);
    fs::remove_dir_all(&kept).unwrap();
    assert_eq!(dir_mode, 0o700, "{}", kept.display());
    assert_eq!(mode(&dir.path("m.mcap")), 0o600);
    assert_eq!(mode(&dir.path("m.layout.json")), 0o600);

    // Asked otherwise.
    let child = run("g.mcap", "--log-mode 640");
    let pid = child.id();
    let o = finish(child);
    assert!(
        o.status.success(),
        "{}",
        describe(&["run --log-mode 640"], &o)
    );
    fs::remove_dir_all(run_dir(pid).unwrap()).unwrap();
    assert_eq!(mode(&dir.path("g.mcap")), 0o640);
    assert_eq!(mode(&dir.path("g.layout.json")), 0o640);
    let o = crate::util::fleet(&dir.0, &["run", "--log-mode", "0999"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("an octal mode"),
        "{}",
        text(&o.stderr)
    );
}
