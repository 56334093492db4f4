//! Test helpers. Each test gets its own directory; the binary is the one cargo built.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The fleet binary under test.
pub fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_fleet"))
}

/// The repository root (scenarios/ lives there).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh directory for one test. When the test passes, every MCAP file left in it is read by
/// Foxglove's own reader ([`mcap_core_validate`]; a test that cuts a log on purpose names it
/// with [`TempDir::unreadable`]), then the directory is removed; a failed test leaves it.
pub struct TempDir(pub PathBuf, std::cell::RefCell<Vec<PathBuf>>);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("fleet-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p, Default::default())
    }
    pub fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
    /// `file` is damaged on purpose: not a log for readers.
    pub fn unreadable(&self, file: &str) {
        self.1.borrow_mut().push(self.path(file));
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            return;
        }
        let mut logs = Vec::new();
        mcap_files(&self.0, &mut logs);
        logs.retain(|p| !self.1.borrow().contains(p));
        if !logs.is_empty() {
            let refs: Vec<&Path> = logs.iter().map(PathBuf::as_path).collect();
            mcap_core_validate(&refs);
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn mcap_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            mcap_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "mcap") {
            out.push(p);
        }
    }
}

/// The Python with the official MCAP reader that `tests/run.sh` installs (`FLEET_TEST_PYTHON`,
/// else its default place).
pub fn test_python() -> PathBuf {
    let p = std::env::var_os("FLEET_TEST_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/test-env/venv/bin/python"));
    assert!(
        p.exists(),
        "{} is missing: run the tests with `bash tests/run.sh`, which installs the MCAP readers",
        p.display()
    );
    p
}

/// `tests/foxglove` with its npm packages installed by `tests/run.sh` (`FLEET_TEST_NODE`).
pub fn foxglove_dir() -> PathBuf {
    let d = std::env::var_os("FLEET_TEST_NODE")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("tests/foxglove"));
    assert!(
        d.join("node_modules/@mcap/core").exists(),
        "{}/node_modules is missing: run the tests with `bash tests/run.sh`, which installs \
         @mcap/core and Foxglove Studio",
        d.display()
    );
    d
}

/// Read each file with `@mcap/core`'s `McapIndexedReader`, the reader Foxglove is built on
/// (`tests/foxglove/check-mcap.mjs --strict-schemas`): every message, counted per topic against
/// the summary's statistics, every JSON schema one Foxglove accepts. Returns its report per
/// file (`{"file", "ok", "messages", "topics": {topic: count}}`); panics on any failure.
pub fn mcap_core_validate(paths: &[&Path]) -> Vec<serde_json::Value> {
    let script = foxglove_dir().join("check-mcap.mjs");
    let out = Command::new("node")
        .arg(&script)
        .arg("--strict-schemas")
        .args(paths)
        .output()
        .expect("node");
    let reports: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert!(
        out.status.success() && reports.len() == paths.len(),
        "@mcap/core's indexed reader failed on {paths:?}:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    reports
}

/// Run `fleet ARGS` in `dir` and wait for it.
pub fn fleet(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .current_dir(dir)
        .output()
        .expect("spawn fleet")
}

/// Describe an output for a failure message: the command, status, stdout, stderr.
pub fn describe(args: &[&str], out: &Output) -> String {
    format!(
        "fleet {}\nstatus: {:?}\n--- stdout:\n{}\n--- stderr:\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Run and assert success.
pub fn fleet_ok(dir: &Path, args: &[&str]) -> Output {
    let out = fleet(dir, args);
    assert!(out.status.success(), "{}", describe(args, &out));
    out
}

/// iceoryx2's files (shared memory and bookkeeping) whose name starts with `prefix`.
pub fn shm_entries(prefix: &str) -> Vec<String> {
    plant::bus::leftovers(prefix)
        .iter()
        .map(|p| p.display().to_string())
        .collect()
}

/// Every message of an MCAP file as (topic, log_time, bytes), in file order.
pub fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    mcap::MessageStream::new(&bytes)
        .expect("mcap stream")
        .map(|m| {
            let m = m.expect("valid message");
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect()
}

/// Read the whole file with the official Python reader (the `mcap` package), through its
/// index and linearly, CRCs checked, decoding the first 500 messages of every channel; returns
/// its JSON summary `{topic: count}` plus `"_summary": bool`. Every message of a channel comes
/// from one encoder, and decoding them all is pure Python (~100 s for a 30 s run):
/// [`python_validate_every_message`] decodes all, on a short run.
pub fn python_validate(path: &Path) -> serde_json::Value {
    python_validate_with(path, &["--sample", "500"])
}

/// [`python_validate`], decoding every message.
pub fn python_validate_every_message(path: &Path) -> serde_json::Value {
    python_validate_with(path, &[])
}

fn python_validate_with(path: &Path, flags: &[&str]) -> serde_json::Value {
    let script = root().join("recorder/tests/validate_mcap.py");
    let out = Command::new(test_python())
        .arg(&script)
        .args(flags)
        .arg(path)
        .output()
        .expect("python3");
    assert!(
        out.status.success(),
        "python mcap reader failed on {}:\n{}\n{}",
        path.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("validator prints JSON")
}

/// `fleet report --json FILE`.
pub fn report(dir: &Path, log: &Path) -> serde_json::Value {
    let l = log.to_string_lossy().to_string();
    let out = fleet_ok(dir, &["report", "--json", &l]);
    serde_json::from_slice(&out.stdout).expect("report is JSON")
}

/// `fleet run scenarios/<scenario> --out <out> [extra…]` in `dir`, spawned (not waited for), so
/// that a test can run a scenario and its `--baseline` side by side.
pub fn spawn_scenario(
    dir: &Path,
    scenario: &str,
    out: &str,
    extra: &[&str],
) -> (Vec<String>, std::process::Child) {
    let file = root()
        .join("scenarios")
        .join(scenario)
        .to_string_lossy()
        .to_string();
    let mut args = vec!["run".to_string(), file, "--out".into(), out.into()];
    args.extend(extra.iter().map(|s| s.to_string()));
    let child = Command::new(bin())
        .args(&args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn fleet");
    (args, child)
}

/// A bundled scenario's run, made once and shared: `fleet run scenarios/<scenario> --out
/// <stem>.mcap [extra…]`, kept under `target/test-logs/` by the binary's identity (size and
/// mtime), the scenario file's text and the arguments. The chapter tests, the golden outcomes
/// and the Foxglove end-to-end test (a later `cargo test` of the same binary) all read the same
/// runs instead of making each its own: lock-step runs of one seed are the same run. Each log is
/// read by @mcap/core once, when made. Tests only read what is there.
pub struct Bundled {
    /// The directory holding the log, its layout and the run's stdout (`stdout.txt`).
    pub dir: PathBuf,
    pub log: PathBuf,
    pub stdout: String,
}

impl Bundled {
    pub fn load(&self) -> recorder::Log {
        load_log(&self.log)
    }
}

/// The log at `path`, loaded whole; and, for every log a test reads, the check that what the
/// report streams from the file (`recorder::Digest::load`, what `fleet run` and `fleet report`
/// use) is what the loaded log gives (`Digest::of`): the same error series, separation, events
/// and counts.
pub fn load_log(path: &Path) -> recorder::Log {
    let log = recorder::Log::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let streamed =
        recorder::Digest::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        streamed == recorder::Digest::of(&log),
        "{}: the report's streamed digest differs from the loaded log's",
        path.display()
    );
    log
}

pub fn bundled(scenario: &str, extra: &[&str]) -> Bundled {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    static MADE: OnceLock<Mutex<HashMap<PathBuf, Arc<Mutex<()>>>>> = OnceLock::new();
    let file = root().join("scenarios").join(scenario);
    let stem = file.file_stem().unwrap().to_string_lossy().to_string();
    let text = std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let meta = std::fs::metadata(bin()).expect("the fleet binary");
    let mtime = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos());
    let fnv = |h: u64, b: &[u8]| {
        b.iter()
            .fold(h, |h, &x| (h ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3))
    };
    let mut key = fnv(
        0xcbf2_9ce4_8422_2325,
        format!("{}:{mtime}", meta.len()).as_bytes(),
    );
    key = fnv(key, &text);
    for a in extra {
        key = fnv(fnv(key, a.as_bytes()), b"\0");
    }
    let dir = root()
        .join("target/test-logs")
        .join(format!("{stem}-{key:016x}"));
    let log = dir.join(format!("{stem}.mcap"));
    let lock = MADE
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(dir.clone())
        .or_default()
        .clone();
    let _made = lock.lock().unwrap_or_else(|p| p.into_inner());
    if !dir.join("stdout.txt").exists() {
        let tmp = dir.with_extension(format!("part-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).unwrap();
        let out_name = format!("{stem}.mcap");
        let mut args = vec![file.to_str().unwrap(), "--out", &out_name];
        args.extend_from_slice(extra);
        let o = fleet_ok(&tmp, &[&["run"][..], &args].concat());
        mcap_core_validate(&[&tmp.join(&out_name)]);
        std::fs::write(tmp.join("stdout.txt"), &o.stdout).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::rename(&tmp, &dir).unwrap();
    }
    Bundled {
        stdout: std::fs::read_to_string(dir.join("stdout.txt")).unwrap(),
        dir,
        log,
    }
}

/// Wait for a run from [`spawn_scenario`], assert it succeeded, load its log.
pub fn finish_run(
    dir: &Path,
    (args, child): (Vec<String>, std::process::Child),
    out: &str,
) -> recorder::Log {
    let o = child.wait_with_output().expect("wait for fleet");
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert!(o.status.success(), "{}", describe(&a, &o));
    let path = dir.join(out);
    load_log(&path)
}

/// `scenarios/ch3-reassignment.toml` (four cars under DFTFC) made into a crash scenario in `dir`:
/// its actuator fault and its `[expect]` removed, `duration_s` set, `extra` (e.g. a `[[crashes]]`
/// table) appended. Returns the file's path.
pub fn crash_scenario(dir: &Path, name: &str, duration_s: f64, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("scenarios/ch3-reassignment.toml")).unwrap();
    let fault = text.find("[[faults]]").expect("the scenario has a fault");
    let expect = text.find("[expect]").expect("the scenario has an [expect]");
    assert!(fault < expect, "[[faults]] before [expect]");
    let mut s = text[..fault].to_string();
    s = s.replace("duration_s = 50.0", &format!("duration_s = {duration_s:?}"));
    assert!(
        s.contains(&format!("duration_s = {duration_s:?}")),
        "duration replaced"
    );
    s.push_str(extra);
    let path = dir.join(name);
    std::fs::write(&path, s).unwrap();
    path
}

/// Pids of the live processes of the run started by launcher `pid` (its children carry the
/// run's prefix `fleet<pid>x…` on their command line).
pub fn run_pids(pid: u32) -> Vec<u32> {
    let prefix = format!("fleet{pid}x");
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(n) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        if cmd
            .split(|&b| b == 0)
            .any(|a| String::from_utf8_lossy(a).starts_with(&prefix))
        {
            pids.push(n);
        }
    }
    pids
}

/// Pids of the live children of process `pid` (from each process's `stat`: its parent).
pub fn children_of(pid: u32) -> Vec<u32> {
    let mut kids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(n) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // After the command's `(name)`: state, then the parent's pid.
        let parent = stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if parent == Some(pid) {
            kids.push(n);
        }
    }
    kids
}

/// Whether process `pid` still exists (a zombie counts as gone: it holds nothing).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// The pid of the run's process whose command line holds `args` in a row (e.g.
/// `["--vehicle", "3"]`), waiting up to 20 s for it to appear.
pub fn wait_for_role(launcher: u32, args: &[&str]) -> u32 {
    let t0 = std::time::Instant::now();
    loop {
        for p in run_pids(launcher) {
            let Ok(cmd) = std::fs::read(format!("/proc/{p}/cmdline")) else {
                continue;
            };
            let a: Vec<String> = cmd
                .split(|&b| b == 0)
                .map(|a| String::from_utf8_lossy(a).to_string())
                .collect();
            if a.windows(args.len()).any(|w| w == args) {
                return p;
            }
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(20),
            "no process {args:?} in run {launcher}"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Files in `dir` whose name starts with a dot: a recorder's partial file, a recovery's.
pub fn hidden(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect()
}

/// The recorder's partial file in `dir` (the log while the run lasts, hidden beside `--out`,
/// `recorder::logfile::partial`) once it holds `bytes`, waiting up to 60 s. The recorder writes
/// no faster than the fleet runs, so a log of 1 MB is a fleet a few thousand ticks into its run.
pub fn partial_with(dir: &Path, bytes: u64) -> PathBuf {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(p) = hidden(dir).into_iter().find(|p| {
            p.to_string_lossy().ends_with(".part")
                && std::fs::metadata(p).is_ok_and(|m| m.len() >= bytes)
        }) {
            return p;
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(60),
            "no partial log of {bytes} bytes in {}: {:?}",
            dir.display(),
            hidden(dir)
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}
