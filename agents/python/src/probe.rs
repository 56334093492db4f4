//! `python -m fleet probe --scenario S.json [--vehicle ID]…`: load and instantiate every
//! Python law of a scenario exactly as its agent would, and say what the launcher needs of them.

use std::path::Path;

use plant::bus::{VehicleId, vehicle_name};
use pyo3::prelude::*;
use serde_json::{Map, Value, json};

use crate::agent::{EXIT_INPUT, follower, read};
use crate::law::{self, py_to_json};

/// The probe; prints one JSON object on success, returns its exit status (0, or 2).
#[pyfunction]
#[pyo3(signature = (scenario, vehicles = Vec::new()))]
pub fn probe(py: Python<'_>, scenario: &str, vehicles: Vec<String>) -> i32 {
    // stdout is the answer, one JSON object: what a law prints while it loads (a debugging
    // print in `__init__`) goes to stderr instead.
    let sys = py.import("sys").ok();
    let stdout = sys.as_ref().and_then(|s| s.getattr("stdout").ok());
    if let (Some(sys), Some(err)) = (&sys, sys.as_ref().and_then(|s| s.getattr("stderr").ok())) {
        let _ = sys.setattr("stdout", err);
    }
    let answer = run(py, Path::new(scenario), &vehicles);
    if let (Some(sys), Some(out)) = (&sys, stdout) {
        let _ = sys.getattr("stdout").and_then(|o| o.call_method0("flush"));
        let _ = sys.setattr("stdout", out);
    }
    match answer {
        Ok(v) => {
            println!("{v}");
            0
        }
        Err(e) => {
            eprintln!("fleet: error: {e}");
            EXIT_INPUT
        }
    }
}

fn run(py: Python<'_>, scenario: &Path, vehicles: &[String]) -> Result<Value, String> {
    let s = read(scenario)?;
    let ids: Vec<VehicleId> = if vehicles.is_empty() {
        s.followers
            .iter()
            .map(|f| f.id)
            .filter(|&id| {
                agents::control::registry::python_law(&agents::catalog::law_of(&s, id)).is_some()
            })
            .collect()
    } else {
        vehicles
            .iter()
            .map(|v| follower(&s, v))
            .collect::<Result<_, _>>()?
    };
    let mut laws = Map::new();
    for id in ids {
        let l = law::load(py, &s, id).map_err(|e| {
            if e.starts_with("vehicle ") {
                e
            } else {
                format!("vehicle {}: {e}", vehicle_name(id))
            }
        })?;
        if laws.contains_key(&l.law) {
            continue;
        }
        let gains = py_to_json(l.gains.bind(py).as_any());
        laws.insert(
            l.law.clone(),
            json!({
                "class": l.class,
                "file": l.file.display().to_string(),
                "diagnostics": l.diagnostics,
                "gains": gains,
            }),
        );
    }
    Ok(json!({ "wire": plant::bus::wire(), "laws": laws }))
}
