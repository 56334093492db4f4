//! Laws written in Python (`python:PATH:CLASS`): which interpreter runs them, where their files
//! are, and what the interpreter says of them before anything starts.
//!
//! A Python vehicle is an agent process started as `PYTHON -m fleet agent --vehicle ID …`: the
//! `fleet` module (agents/python, built with PyO3) runs the agents crate's own loop and calls
//! the class's `step` once per tick, so the lock-step protocol stays the one written in Rust,
//! and this binary never links libpython. Before a run (and for `fleet check`) the launcher asks
//! that interpreter to load every Python law of the scenario exactly as its agent will
//! (`python -m fleet probe`): a missing file, a syntax error, a missing class or method, a
//! missing module, an `__init__` that raises, a gain the class does not declare, or a `fleet`
//! module built from another version are bad input (exit 2), named, before any process or
//! shared memory exists. The probe also gives each law's diagnostics names, for the log.
//!
//! The interpreter is `--python PATH`, else the active venv's (`$VIRTUAL_ENV/bin/python`), else
//! `python3` on the `PATH`.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use agents::control::registry::{PYTHON, python_law};
use anyhow::{Context, Result};
use plant::Scenario;

use crate::cmd::InputError;
use crate::spawn::{describe, private_dir};

/// The interpreter that runs a run's Python laws, and why that one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Interpreter {
    /// The program.
    pub program: PathBuf,
    /// How it was chosen, for messages: `--python`, the active venv, `python3` on the PATH.
    pub chosen_by: &'static str,
}

impl std::fmt::Display for Interpreter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.program.display(), self.chosen_by)
    }
}

static FLAG: OnceLock<Option<PathBuf>> = OnceLock::new();

/// Remember `--python PATH` for the life of the process (the first call wins).
pub fn choose(flag: Option<&Path>) {
    let _ = FLAG.set(flag.map(Path::to_path_buf));
}

/// The interpreter for Python laws: `--python`, else the active venv's, else `python3`.
pub fn interpreter() -> Interpreter {
    if let Some(Some(p)) = FLAG.get() {
        return Interpreter {
            program: p.clone(),
            chosen_by: "--python",
        };
    }
    if let Some(venv) = std::env::var_os("VIRTUAL_ENV") {
        let p = Path::new(&venv).join("bin/python");
        if p.exists() {
            return Interpreter {
                program: p,
                chosen_by: "the active venv, $VIRTUAL_ENV",
            };
        }
    }
    Interpreter {
        program: PathBuf::from("python3"),
        chosen_by: "python3 on the PATH; name another with --python PATH",
    }
}

/// Whether any follower of `s` runs a Python law.
pub fn has_python(s: &Scenario) -> bool {
    laws(s).next().is_some()
}

/// The distinct Python law strings of `s`, team law and `[[vehicle_law]]` alike, as used.
fn laws(s: &Scenario) -> impl Iterator<Item = String> + '_ {
    let mut seen = Vec::new();
    s.followers.iter().filter_map(move |f| {
        let law = agents::catalog::law_of(s, f.id).into_owned();
        (python_law(&law).is_some() && !seen.contains(&law)).then(|| {
            seen.push(law.clone());
            law
        })
    })
}

/// Make every `python:PATH:CLASS` of `s` name its file by an absolute path: PATH as written if
/// absolute, else beside the scenario file (`scenario`, when it is a file on disk), else from
/// the current directory. A law that names no class, or a file found in neither place, is bad
/// input naming the key.
pub fn resolve_paths(s: &mut Scenario, scenario: &Path) -> Result<()> {
    let beside = scenario
        .is_file()
        .then(|| scenario.parent().map(Path::to_path_buf))
        .flatten();
    let fix = |key: String, law: &mut String| -> Result<()> {
        let Some((path, class)) = python_law(law) else {
            return Ok(());
        };
        if class.is_empty() || path.is_empty() {
            return Err(InputError(format!(
                "{}: {key} = \"{law}\": a Python law is python:PATH:CLASS, e.g. python:laws/my_law.py:MyLaw",
                scenario.display()
            ))
            .into());
        }
        let p = Path::new(path);
        let mut tried = Vec::new();
        let found = if p.is_absolute() {
            tried.push(p.to_path_buf());
            p.is_file().then(|| p.to_path_buf())
        } else {
            let mut places = Vec::new();
            if let Some(dir) = &beside {
                places.push(dir.join(p));
            }
            if let Ok(cwd) = std::env::current_dir() {
                places.push(cwd.join(p));
            }
            tried.extend(places.iter().cloned());
            places.into_iter().find(|c| c.is_file())
        };
        let Some(file) = found else {
            let tried: Vec<String> = tried.iter().map(|t| t.display().to_string()).collect();
            return Err(InputError(format!(
                "{}: {key} = \"{law}\": no such file {path} (looked for {})",
                scenario.display(),
                tried.join(" and ")
            ))
            .into());
        };
        let file = file.canonicalize().unwrap_or(file);
        *law = format!("{PYTHON}{}:{class}", file.display());
        Ok(())
    };
    fix("control.law".into(), &mut s.control.law)?;
    for (k, v) in s.vehicle_law.iter_mut().enumerate() {
        fix(format!("vehicle_law[{k}].law"), &mut v.law)?;
    }
    Ok(())
}

/// What the interpreter says of one Python law (`python -m fleet probe`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct PythonLaw {
    /// The class's name.
    pub class: String,
    /// Its file.
    pub file: PathBuf,
    /// The names of its `Output.diag` entries, in order.
    pub diagnostics: Vec<String>,
    /// Its gains: the class's defaults overridden by the scenario's.
    #[serde(default)]
    pub gains: serde_json::Value,
}

#[derive(Debug, serde::Deserialize)]
struct ProbeAnswer {
    wire: String,
    laws: BTreeMap<String, PythonLaw>,
}

/// The longest a probe may take (it imports the user's module and builds the class once per
/// car): a law whose import or `__init__` hangs is bad input, not a hung command.
const PROBE_TIMEOUT: Duration = Duration::from_secs(60);

/// What the interpreter said of `s`'s Python laws, by law string; empty without any. Asked once
/// per scenario and interpreter in a process (a campaign asks once for all its runs of the same
/// laws and gains).
pub fn probe(s: &Scenario) -> Result<BTreeMap<String, PythonLaw>> {
    if !has_python(s) {
        return Ok(BTreeMap::new());
    }
    let interp = interpreter();
    // The answer depends on the laws, their gains, the team and the vehicle: the key is all of
    // what the probe reads, the scenario's seed and faults aside.
    let key = {
        let mut k = s.clone();
        k.seed = 0;
        k.faults.clear();
        k.draws.clear();
        k.crashes.clear();
        format!(
            "{}\n{}",
            interp.program.display(),
            serde_json::to_string(&k)?
        )
    };
    static CACHE: OnceLock<Mutex<BTreeMap<String, BTreeMap<String, PythonLaw>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Some(hit) = cache.lock().expect("probe cache").get(&key) {
        return Ok(hit.clone());
    }
    let answer = ask(s, &interp)?;
    cache
        .lock()
        .expect("probe cache")
        .insert(key, answer.clone());
    Ok(answer)
}

fn ask(s: &Scenario, interp: &Interpreter) -> Result<BTreeMap<String, PythonLaw>> {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let dir = std::env::temp_dir().join(format!(
        "fleet-probe-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    private_dir(&dir)?;
    let file = dir.join("scenario.json");
    let result = std::fs::write(&file, serde_json::to_vec(s)?)
        .context("writing the scenario for the Python probe")
        .and_then(|()| run_probe(&file, interp));
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn run_probe(file: &Path, interp: &Interpreter) -> Result<BTreeMap<String, PythonLaw>> {
    let mut child = Command::new(&interp.program)
        .args(["-m", "fleet", "probe", "--scenario"])
        .arg(file)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            InputError(format!(
                "the scenario has Python laws, and the interpreter {interp} cannot be started: {e}; \
                 name one with --python PATH"
            ))
        })?;
    // Read both pipes to the end on threads, bounded: a law's import that prints without end
    // must not fill memory.
    let limit = 1 << 20;
    let out = child.stdout.take().map(|p| reader(p, limit));
    let err = child.stderr.take().map(|p| reader(p, limit));
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait()? {
            break st;
        }
        if start.elapsed() > PROBE_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(InputError(format!(
                "{interp} did not load the scenario's Python laws within {PROBE_TIMEOUT:?} \
                 (`python -m fleet probe`): does a law's import or __init__ hang?"
            ))
            .into());
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stdout = out.and_then(|h| h.join().ok()).unwrap_or_default();
    let stderr = err.and_then(|h| h.join().ok()).unwrap_or_default();
    let stderr = String::from_utf8_lossy(&stderr);
    if !status.success() {
        if stderr.contains("No module named fleet") {
            return Err(InputError(format!(
                "the scenario has Python laws, and {interp} has no `fleet` module: install it into \
                 that interpreter's environment (in a venv: pip install ./agents/python, from the \
                 fleet source), or name an interpreter that has it with --python PATH"
            ))
            .into());
        }
        let why = stderr
            .lines()
            .rev()
            .find_map(|l| l.strip_prefix("fleet: error: "))
            .map(str::to_string)
            .unwrap_or_else(|| {
                let tail: Vec<&str> = stderr.lines().rev().take(6).collect();
                let tail: Vec<&str> = tail.into_iter().rev().collect();
                format!("{} (it {})", tail.join(" | "), describe(status))
            });
        return Err(InputError(why).into());
    }
    let answer: ProbeAnswer = serde_json::from_slice(&stdout).map_err(|e| {
        InputError(format!(
            "{interp}: `python -m fleet probe` gave no answer this fleet reads ({e}); is its \
             `fleet` module from another version? Reinstall it: pip install ./agents/python"
        ))
    })?;
    let ours = plant::bus::wire();
    if answer.wire != ours {
        return Err(InputError(format!(
            "{interp} has the `fleet` module of another build: it is {}, this fleet is {ours}. \
             Reinstall it from this source (pip install ./agents/python), or name another \
             interpreter with --python PATH",
            answer.wire
        ))
        .into());
    }
    for (law, l) in &answer.laws {
        if l.diagnostics.len() > plant::bus::MAX_DIAG {
            return Err(InputError(format!(
                "{law}: {} diagnostics, at most {} fit",
                l.diagnostics.len(),
                plant::bus::MAX_DIAG
            ))
            .into());
        }
    }
    Ok(answer.laws)
}

fn reader<R: Read + Send + 'static>(pipe: R, limit: u64) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        let mut pipe = pipe;
        let _ = (&mut pipe).take(limit).read_to_end(&mut buf);
        // Drain the rest, so that the child never blocks on a full pipe.
        let _ = std::io::copy(&mut pipe, &mut std::io::sink());
        buf
    })
}
