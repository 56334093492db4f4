//! `python -m fleet agent --vehicle ID --prefix P --scenario S`: a real agent of the run, the
//! Rust agent loop (`agents::process::run_with_law`) around the user's class.

use std::path::Path;
use std::sync::Arc;

use agents::process::{AgentError, EXIT_LAW_FAILED};
use plant::Scenario;
use plant::bus::{LEADER, LastOut, VehicleId, vehicle_name};
use pyo3::prelude::*;

use crate::law::{self, PyLaw};
use crate::signals;
use crate::watch::{self, Watch};

/// A law that cannot be loaded, a bad flag: bad input.
pub const EXIT_INPUT: i32 = 2;
/// Any other failure.
pub const EXIT_FAILED: i32 = 1;

/// The resolved scenario the launcher wrote (JSON).
pub fn read(path: &Path) -> Result<Scenario, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    serde_json::from_slice(&bytes).map_err(|e| format!("parsing {}: {e}", path.display()))
}

/// A scenario file: the launcher's resolved JSON (`.json`), or a scenario as written (TOML),
/// checked as `fleet check` checks it.
pub fn load_any(path: &Path) -> Result<Scenario, String> {
    if path.extension().is_some_and(|e| e == "json") {
        return read(path);
    }
    let s = Scenario::load(path).map_err(|e| e.to_string())?;
    s.validate(path).map_err(|e| e.to_string())?;
    Ok(s)
}

/// `--vehicle`'s follower in `s`.
pub fn follower(s: &Scenario, vehicle: &str) -> Result<VehicleId, String> {
    plant::bus::parse_vehicle(vehicle)
        .filter(|&id| id != LEADER && s.follower(id).is_some())
        .ok_or_else(|| {
            format!(
                "vehicle {vehicle}: no such follower in {} (a Python law runs a follower, 1…{})",
                s.name,
                s.n_followers()
            )
        })
}

/// The agent; returns its exit status (0, 1, 2 or 3, as `fleet agent`'s, 2 for a law that
/// cannot be loaded).
#[pyfunction]
pub fn agent(py: Python<'_>, vehicle: &str, prefix: &str, scenario: &str) -> i32 {
    // First, for the process's life: it also installs the run's signal handling, in place of
    // Python's SIGINT handler, so that Ctrl-C and SIGTERM end the run's loop as they end a Rust
    // agent's, never as a KeyboardInterrupt in the middle of a step.
    let last = LastOut::new(prefix);
    signals::chain();
    let code = run(py, vehicle, prefix, Path::new(scenario));
    drop(last);
    code
}

fn run(py: Python<'_>, vehicle: &str, prefix: &str, scenario: &Path) -> i32 {
    let s = match read(scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("fleet: error: {e}");
            return EXIT_FAILED;
        }
    };
    let id = match follower(&s, vehicle) {
        Ok(id) => id,
        Err(e) => {
            eprintln!("fleet: error: {e}");
            return EXIT_INPUT;
        }
    };
    let loaded = match law::load(py, &s, id) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("fleet: error: {e}");
            return EXIT_INPUT;
        }
    };
    let watch = Watch::start(
        vehicle_name(id),
        loaded.law.clone(),
        watch::limit(s.timing.deadline_ms),
        Some(signals::this_thread()),
    );
    let law: Box<dyn agents::control::Law> = Box::new(PyLaw::new(loaded, id, Arc::clone(&watch)));
    let result = py.detach(|| agents::process::run_with_law(prefix, &s, id, law));
    watch.finish();
    match result {
        Ok(_) => 0,
        Err(AgentError::LawFailed(f)) => {
            eprintln!("fleet: error: {}", f.message);
            EXIT_LAW_FAILED
        }
        Err(e) => {
            eprintln!("fleet: error: {e}");
            e.exit_code()
        }
    }
}
