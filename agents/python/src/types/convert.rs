//! The conversions the classes share: a pair to Python, and one Python value read as a number, a
//! bool or an int, an error naming the field (and the item) when it is not one.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

pub(super) fn pair(a: [f64; 2]) -> (f64, f64) {
    (a[0], a[1])
}

pub(super) fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

pub(super) fn short_repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    if r.chars().count() > 40 {
        format!("{}…", r.chars().take(40).collect::<String>())
    } else {
        r
    }
}

/// One number (anything `float()` takes that is not a str).
pub fn number(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    number_at(obj, field, None)
}

/// One number, item `at` of `field` if given (the name is only written for an error).
pub(super) fn number_at(obj: &Bound<'_, PyAny>, field: &str, at: Option<usize>) -> PyResult<f64> {
    if let Ok(f) = obj.cast::<pyo3::types::PyFloat>() {
        return Ok(f.value());
    }
    let name = || match at {
        Some(i) => format!("{field}[{i}]"),
        None => field.to_string(),
    };
    if obj.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{}: expected a number, got str {}",
            name(),
            short_repr(obj)
        )));
    }
    obj.extract::<f64>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{}: expected a number, got {} {}",
            name(),
            type_name(obj),
            short_repr(obj)
        ))
    })
}

/// Exactly `N` numbers from any sequence (a tuple, a list, a numpy array, …).
pub fn numbers<const N: usize>(
    obj: &Bound<'_, PyAny>,
    field: &str,
    what: &str,
) -> PyResult<[f64; N]> {
    let mut out = [0.0; N];
    // The common case, a tuple or a list: by index, no iterator.
    if let Ok(t) = obj.cast::<PyTuple>()
        && t.len() == N
    {
        for (i, x) in out.iter_mut().enumerate() {
            *x = number_at(&t.get_item(i)?, field, Some(i))?;
        }
        return Ok(out);
    }
    if let Ok(l) = obj.cast::<PyList>()
        && l.len() == N
    {
        for (i, x) in out.iter_mut().enumerate() {
            *x = number_at(&l.get_item(i)?, field, Some(i))?;
        }
        return Ok(out);
    }
    let expected = || format!("{field}: expected {N} numbers ({what})");
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyDict>() {
        return Err(PyTypeError::new_err(format!(
            "{}, got {} {}",
            expected(),
            type_name(obj),
            short_repr(obj)
        )));
    }
    let iter = obj.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "{}, got {} {}",
            expected(),
            type_name(obj),
            short_repr(obj)
        ))
    })?;
    let mut n = 0;
    for item in iter {
        let item = item?;
        if n < N {
            out[n] = number_at(&item, field, Some(n))?;
        }
        n += 1;
    }
    if n != N {
        return Err(PyValueError::new_err(format!("{}, got {n}", expected())));
    }
    Ok(out)
}

pub(super) fn boolean(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<bool> {
    obj.extract::<bool>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{field}: expected a bool, got {} {}",
            type_name(obj),
            short_repr(obj)
        ))
    })
}

pub(super) fn integer(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<i64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyTypeError::new_err(format!(
            "{field}: expected an int, got bool"
        )));
    }
    obj.extract::<i64>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{field}: expected an int, got {} {}",
            type_name(obj),
            short_repr(obj)
        ))
    })
}
