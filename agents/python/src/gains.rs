//! The gains a law is given: the defaults its class declares (`gains`), overridden by the
//! scenario's `[control.gains]`, each checked to be a gain (a finite number, a bool, a list of
//! them). What loading a law and `Context.load` share.

use plant::Scenario;
use plant::bus::{VehicleId, vehicle_name};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A TOML value as Python has it.
pub fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(toml_to_py(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Whether `v` is a gain value the fleet accepts: a finite number, a bool, or a list of finite
/// numbers. None: it is; Some: what it is instead.
fn bad_gain(v: &Bound<'_, PyAny>) -> Option<String> {
    let finite = |x: &Bound<'_, PyAny>| {
        !x.is_instance_of::<PyString>()
            && (x.is_instance_of::<PyInt>() || x.is_instance_of::<PyFloat>())
            && x.extract::<f64>().is_ok_and(f64::is_finite)
    };
    if v.is_instance_of::<PyBool>() || finite(v) {
        return None;
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<_> = v.try_iter().ok()?.flatten().collect();
        return items
            .iter()
            .position(|x| x.is_instance_of::<PyBool>() || !finite(x))
            .map(|i| format!("a list whose item {i} is {}", items[i]));
    }
    Some(format!(
        "{} {}",
        v.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default(),
        v.repr().map(|r| r.to_string()).unwrap_or_default()
    ))
}

/// The gains vehicle `id`'s law is given: the class's `gains` (if it declares them, `at` is
/// where, `name` its name) overridden by the scenario's.
pub fn gains_of<'py>(
    py: Python<'py>,
    s: &Scenario,
    id: VehicleId,
    class: Option<&Bound<'py, PyAny>>,
    at: &str,
    name: &str,
) -> Result<Bound<'py, PyDict>, String> {
    let pyerr = |e: PyErr| e.to_string();
    let merged = PyDict::new(py);
    let declared = match class.map(|c| c.getattr("gains")) {
        Some(Ok(g)) if !g.is_none() => {
            let Ok(d) = g.cast::<PyDict>() else {
                return Err(format!(
                    "{at}: `{name}.gains` is a {}, not a dict of the gains' defaults",
                    g.get_type()
                        .name()
                        .map(|n| n.to_string())
                        .unwrap_or_default()
                ));
            };
            for (k, v) in d.iter() {
                let Ok(key) = k.extract::<String>() else {
                    return Err(format!(
                        "{at}: `{name}.gains` has a key {k} that is not a str"
                    ));
                };
                if let Some(what) = bad_gain(&v) {
                    return Err(format!(
                        "{at}: `{name}.gains[{key:?}]` is {what}; a gain is a finite number, a bool or a list of finite numbers"
                    ));
                }
                // A copy: the instance may change its dict, never the class's.
                let v = match v.cast::<PyList>() {
                    Ok(l) => PyList::new(py, l.iter()).map_err(pyerr)?.into_any(),
                    Err(_) => v,
                };
                merged.set_item(key, v).map_err(pyerr)?;
            }
            Some(d.keys().iter().map(|k| k.to_string()).collect::<Vec<_>>())
        }
        _ => None,
    };
    let control = s.control_of(id);
    let own = s
        .vehicle_law
        .iter()
        .any(|v| v.vehicle == id && v.gains.is_some());
    let key_of = |key: &str| {
        if own {
            format!("vehicle_law.gains.{key} (vehicle {})", vehicle_name(id))
        } else {
            format!("control.gains.{key}")
        }
    };
    for (key, value) in &control.gains {
        if let Some(known) = &declared
            && !known.contains(key)
        {
            return Err(format!(
                "{}: unknown gain of `{name}` ({at}); its gains are: {}",
                key_of(key),
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            ));
        }
        let v = toml_to_py(py, value).map_err(pyerr)?;
        if let Some(what) = bad_gain(&v) {
            return Err(format!(
                "{}: {what}; a gain is a finite number, a bool or a list of finite numbers",
                key_of(key)
            ));
        }
        merged.set_item(key, v).map_err(pyerr)?;
    }
    Ok(merged)
}
