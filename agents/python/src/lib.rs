//! `fleet._fleet`: the Python extension module of the fleet. A user writes a vehicle's control
//! law as a Python class; `python -m fleet agent` runs it inside the same Rust agent loop as
//! every other agent of a run (`agents::process::run_with_law`), its `step` called through a
//! [`law::PyLaw`]. No protocol is written in Python: the bus, the run's signals, the law's
//! failure and the exit codes are the Rust agent's.
//!
//! - [`types`]: the API's classes (`Input`, `Measured`, `Neighbour`, `Broadcast`, `Output`,
//!   `Event`, `Context`, `Vehicle`, `PathPoint`), each declared once ([`record`]), with their
//!   conversions from and to the Rust structs;
//! - [`law`]: loading `python:PATH:CLASS` and the [`agents::control::Law`] around it; [`gains`]:
//!   the gains it is given (also what `Context.load` gives);
//! - [`agent`], [`probe`]: the entry points; [`watch`]: the agent's watchdog of stuck steps,
//!   which also passes the run's signals on to the loop ([`signals`]);
//! - [`docs`]: the stubs and the docs' table.

mod agent;
mod bench;
mod docs;
mod gains;
mod law;
mod probe;
mod record;
mod signals;
mod types;
mod watch;

use pyo3::prelude::*;

/// What the processes of a run must agree on (`plant::bus::wire()`).
#[pyfunction]
fn wire() -> String {
    plant::bus::wire()
}

#[pymodule]
fn _fleet(m: &Bound<'_, PyModule>) -> PyResult<()> {
    types::add_classes(m)?;
    m.add_function(wrap_pyfunction!(agent::agent, m)?)?;
    m.add_function(wrap_pyfunction!(probe::probe, m)?)?;
    m.add_function(wrap_pyfunction!(docs::stubs, m)?)?;
    m.add_function(wrap_pyfunction!(docs::table, m)?)?;
    m.add_function(wrap_pyfunction!(wire, m)?)?;
    m.add_function(wrap_pyfunction!(bench::bench, m)?)?;
    m.add("__version__", plant::bus::wire())?;
    m.add("TABLE_MARKER", docs::MARKER)?;
    Ok(())
}
