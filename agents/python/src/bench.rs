//! `python -m fleet bench`: what one `step` of a Python law costs, the whole round trip the
//! agent makes each tick (attach, the input to Python objects, the call, the output back).

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use agents::control::{Input, Law, Neighbour};
use plant::bus::{Broadcast, LEADER, Measured};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use crate::agent::{follower, read};
use crate::law::{self, PyLaw};
use crate::watch::Watch;

/// Steps vehicle `vehicle`'s law of `scenario` `n` times on an input with the leader and
/// `neighbours` followers; returns the mean wall time of one step, s.
#[pyfunction]
#[pyo3(signature = (scenario, vehicle, n = 100_000, neighbours = 2))]
pub fn bench(
    py: Python<'_>,
    scenario: &str,
    vehicle: &str,
    n: u32,
    neighbours: u32,
) -> PyResult<f64> {
    let s = read(Path::new(scenario)).map_err(PyRuntimeError::new_err)?;
    let id = follower(&s, vehicle).map_err(PyRuntimeError::new_err)?;
    let loaded = law::load(py, &s, id).map_err(PyRuntimeError::new_err)?;
    let watch = Watch::start(
        "bench".into(),
        loaded.law.clone(),
        Duration::from_secs(3600),
        None,
    );
    let mut law = PyLaw::new(loaded, id, Arc::clone(&watch));
    let state = Broadcast {
        x: 1.0,
        y: 2.0,
        v: 1.0,
        health: 1.0,
        ..Default::default()
    };
    let leader = Neighbour {
        id: LEADER,
        weight: 1.0,
        state,
        delta_mean: 1.0,
        fresh: true,
        offset: [0.0; 2],
    };
    let others: Vec<Neighbour> = (0..neighbours)
        .map(|j| Neighbour {
            id: j + 2,
            offset: [0.0, j as f64],
            ..leader
        })
        .collect();
    let meas = Measured {
        vehicle: id,
        motors_on: 1,
        v: 1.0,
        ..Default::default()
    };
    let dt = s.timing.control_period_s;
    py.detach(|| {
        let mut run = |k: u32| {
            let input = Input {
                t: k as f64 * dt,
                dt,
                me: id,
                offset: [0.0, 0.5],
                meas,
                leader: Some(&leader),
                neighbours: &others,
            };
            law.step(&input)
                .map(|_| ())
                .map_err(|e| PyRuntimeError::new_err(e.message))
        };
        for k in 0..n.min(1000) {
            run(k)?;
        }
        let t0 = Instant::now();
        for k in 0..n {
            run(k)?;
        }
        Ok(t0.elapsed().as_secs_f64() / n.max(1) as f64)
    })
}
