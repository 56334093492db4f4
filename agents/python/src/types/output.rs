//! What a law returns at tick k: `Output`, with its `Event`s; both read from what Python gives
//! (the fields of `Output(...)` or the dict `step` returns, `Event(...)`) and converted to Rust.

use plant::bus::{EventKind, Level, MAX_DIAG};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use super::convert::{boolean, integer, number, number_at, numbers, pair, short_repr, type_name};
use crate::record::record;

record! {
    /// What a law returns at tick k (`step` may return a dict of the same fields instead).
    /// Mirrors `agents::control::Output`, without `assignment`: a Python law does not report
    /// re-assignments.
    Output {
        /// τ = (τ₁ drive, τ₂ steering), N·m, within the car's `tau_max`.
        tau: (f64, f64) => "tuple[float, float]",
        /// (x, y, heading) this car should have now, m and rad, world frame.
        reference: (f64, f64, f64) => "tuple[float, float, float]",
        /// False: switch this car's motors off (a severe fault).
        motors_on: bool => "bool",
        /// 1 healthy, 0 < h < 1 accommodating a partial fault, 0 excluded.
        health: f64 => "float",
        /// Δϑ̂, this car's estimate of its additive actuator fault (drive, steering), N·m.
        fault_estimate: (f64, f64) => "tuple[float, float]",
        /// The formation slot this car holds (None: me − 1).
        slot: Option<i32> => "int | None",
        /// The law's internals: values in the order of the class's `diagnostics`, or a dict name → value.
        diag: Py<PyAny> => "tuple[float, ...] | dict[str, float]",
        /// Events of this tick.
        events: Py<PyTuple> => "tuple[Event, ...]",
    }
    methods {
        #[new]
        #[pyo3(
            signature = (*args, **fields),
            text_signature = "(tau, reference, *, motors_on=True, health=1.0, fault_estimate=(0.0, 0.0), slot=None, diag=(), events=())"
        )]
        fn new(
            py: Python<'_>,
            args: &Bound<'_, PyTuple>,
            fields: Option<&Bound<'_, PyDict>>,
        ) -> PyResult<Self> {
            // Parsed here rather than by PyO3, so that a wrong field is named as a law's author
            // knows it (not as an argument of `__new__`).
            if args.len() > 2 {
                return Err(PyTypeError::new_err(format!(
                    "Output: tau and reference may be given by position, the others by keyword only ({} given by position)",
                    args.len()
                )));
            }
            let mut f: [Option<Bound<'_, PyAny>>; 8] = Default::default();
            for (i, a) in args.iter().enumerate() {
                f[i] = Some(a);
            }
            if let Some(fields) = fields {
                for (k, v) in fields.iter() {
                    let key: String = k.extract()?;
                    let Some(i) = OUTPUT_PARAMS.iter().position(|p| *p == key) else {
                        return Err(PyTypeError::new_err(format!(
                            "Output: unknown field {key:?}; an Output's fields are: {}",
                            OUTPUT_PARAMS.join(", ")
                        )));
                    };
                    if f[i].is_some() {
                        return Err(PyTypeError::new_err(format!(
                            "Output: {key} is given twice"
                        )));
                    }
                    f[i] = Some(v);
                }
            }
            let refs: [Option<&Bound<'_, PyAny>>; 8] = std::array::from_fn(|i| f[i].as_ref());
            Self::parse(py, refs)
        }
    }
}

record! {
    /// Something a law wants logged (a detection, an exclusion, a warning). Mirrors
    /// `agents::control::LawEvent`.
    Event {
        /// One line for humans.
        message: String => "str",
        /// What happened: a snake_case name of `plant::bus::EventKind` ("warning", "detected", "excluded", …).
        kind: String => "str",
        /// How much it matters: "debug", "info", "warning" or "error".
        level: String => "str",
        /// A number that goes with it (a fault estimate, a distance), in its own unit.
        value: f64 => "float",
        /// The actuator input it concerns (0 drive, 1 steering), if any.
        channel: Option<u32> => "int | None",
    }
    hidden { kind_: EventKind, level_: Level }
    methods {
        #[new]
        #[pyo3(
            signature = (message, kind = None, level = None, value = None, channel = None),
            text_signature = "(message, kind=\"warning\", level=\"info\", value=0.0, channel=None)"
        )]
        fn new(
            message: &Bound<'_, PyAny>,
            kind: Option<&Bound<'_, PyAny>>,
            level: Option<&Bound<'_, PyAny>>,
            value: Option<&Bound<'_, PyAny>>,
            channel: Option<&Bound<'_, PyAny>>,
        ) -> PyResult<Self> {
            let text = |o: &Bound<'_, PyAny>, field: &str| -> PyResult<String> {
                o.extract::<String>().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "{field}: expected a str, got {} {}",
                        type_name(o),
                        short_repr(o)
                    ))
                })
            };
            let message = text(message, "Event.message")?;
            let kind = kind.map(|k| text(k, "Event.kind")).transpose()?;
            let level = level.map(|l| text(l, "Event.level")).transpose()?;
            let value = value.map(|v| number(v, "Event.value")).transpose()?;
            let channel = match channel {
                Some(c) if !c.is_none() => Some(integer(c, "Event.channel")?),
                _ => None,
            };
            Self::build(
                message,
                kind.as_deref(),
                level.as_deref(),
                value.unwrap_or(0.0),
                channel,
            )
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Python → Rust: Output and Event

/// The parameters of `Output(...)`, in order.
pub const OUTPUT_PARAMS: &[&str] = &[
    "tau",
    "reference",
    "motors_on",
    "health",
    "fault_estimate",
    "slot",
    "diag",
    "events",
];

/// `diag` as given: a sequence of numbers becomes a tuple of floats, a mapping a dict of
/// str → float (checked against the class's `diagnostics` when the law converts it).
fn diag(obj: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
    let py = obj.py();
    // A tuple or a list first: asking whether it is a Mapping is an isinstance against
    // collections.abc.Mapping under the stable ABI, costly once per tick.
    let seq = obj.is_instance_of::<PyTuple>() || obj.is_instance_of::<PyList>();
    let map = if seq {
        None
    } else if let Ok(d) = obj.cast::<PyDict>() {
        Some(d.as_mapping().clone())
    } else {
        obj.cast::<pyo3::types::PyMapping>().ok().cloned()
    };
    if let Some(map) = map {
        let out = PyDict::new(py);
        for item in map.items()?.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let name: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "Output.diag: a dict's keys are diagnostic names (str), got {} {}",
                    type_name(&k),
                    short_repr(&k)
                ))
            })?;
            let x = number(&v, &format!("Output.diag[{name:?}]"))?;
            out.set_item(name, x)?;
        }
        return Ok(out.into_any().unbind());
    }
    // A tuple of floats is kept as it is (immutable: nothing to copy).
    if let Ok(t) = obj.cast::<PyTuple>()
        && t.len() <= MAX_DIAG
        && t.iter()
            .all(|x| x.is_exact_instance_of::<pyo3::types::PyFloat>())
    {
        return Ok(t.clone().into_any().unbind());
    }
    if obj.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "Output.diag: expected a sequence of numbers or a dict name → number, got str {}",
            short_repr(obj)
        )));
    }
    let iter = obj.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "Output.diag: expected a sequence of numbers or a dict name → number, got {} {}",
            type_name(obj),
            short_repr(obj)
        ))
    })?;
    let mut values = Vec::new();
    for (i, item) in iter.enumerate() {
        values.push(number_at(&item?, "Output.diag", Some(i))?);
    }
    if values.len() > MAX_DIAG {
        return Err(PyValueError::new_err(format!(
            "Output.diag: {} values, at most {MAX_DIAG} fit",
            values.len()
        )));
    }
    Ok(PyTuple::new(py, values)?.into_any().unbind())
}

fn events(obj: &Bound<'_, PyAny>) -> PyResult<Py<PyTuple>> {
    let py = obj.py();
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<Event>() {
        return Err(PyTypeError::new_err(format!(
            "Output.events: expected a sequence of Event or str, got {} {}",
            type_name(obj),
            short_repr(obj)
        )));
    }
    let iter = obj.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "Output.events: expected a sequence of Event or str, got {} {}",
            type_name(obj),
            short_repr(obj)
        ))
    })?;
    let mut out: Vec<Bound<'_, PyAny>> = Vec::new();
    for (i, item) in iter.enumerate() {
        let item = item?;
        if item.is_instance_of::<Event>() {
            out.push(item);
        } else if let Ok(s) = item.cast::<PyString>() {
            let e = Event::build(s.to_cow()?.into_owned(), None, None, 0.0, None)?;
            out.push(Bound::new(py, e)?.into_any());
        } else {
            return Err(PyTypeError::new_err(format!(
                "Output.events[{i}]: expected an Event or a str, got {} {}",
                type_name(&item),
                short_repr(&item)
            )));
        }
    }
    PyTuple::new(py, out).map(Bound::unbind)
}

impl Output {
    /// An output from its fields as Python objects, in the order of [`OUTPUT_PARAMS`] (None:
    /// not given, the default).
    pub fn parse(py: Python<'_>, f: [Option<&Bound<'_, PyAny>>; 8]) -> PyResult<Self> {
        let [
            tau,
            reference,
            motors_on,
            health,
            fault_estimate,
            slot,
            diag_,
            events_,
        ] = f;
        let tau = tau.ok_or_else(|| {
            PyTypeError::new_err("Output.tau is missing: 2 numbers (drive, steering), N·m")
        })?;
        let reference = reference.ok_or_else(|| {
            PyTypeError::new_err(
                "Output.reference is missing: 3 numbers (x, y, heading), m and rad, world frame",
            )
        })?;
        let tau = numbers::<2>(tau, "Output.tau", "drive, steering")?;
        let reference = numbers::<3>(reference, "Output.reference", "x, y, heading")?;
        let motors_on = match motors_on {
            Some(o) => boolean(o, "Output.motors_on")?,
            None => true,
        };
        let health = match health {
            Some(o) => number(o, "Output.health")?,
            None => 1.0,
        };
        let fault_estimate = match fault_estimate {
            Some(o) => numbers::<2>(o, "Output.fault_estimate", "drive, steering")?,
            None => [0.0; 2],
        };
        let slot = match slot {
            Some(o) if !o.is_none() => {
                let s = integer(o, "Output.slot")?;
                Some(i32::try_from(s).map_err(|_| {
                    PyValueError::new_err(format!("Output.slot: {s} is out of range"))
                })?)
            }
            _ => None,
        };
        let diag = match diag_ {
            Some(o) => diag(o)?,
            None => PyTuple::empty(py).into_any().unbind(),
        };
        let events = match events_ {
            Some(o) => events(o)?,
            None => PyTuple::empty(py).unbind(),
        };
        Ok(Self {
            tau: pair(tau),
            reference: (reference[0], reference[1], reference[2]),
            motors_on,
            health,
            fault_estimate: pair(fault_estimate),
            slot,
            diag,
            events,
        })
    }

    /// An output from a dict of its fields (what `step` may return); an unknown key is an error
    /// naming it.
    pub fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut f: [Option<Bound<'_, PyAny>>; 8] = Default::default();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "the dict returned has a key that is no str: {}",
                    short_repr(&k)
                ))
            })?;
            match OUTPUT_PARAMS.iter().position(|p| *p == key) {
                Some(i) => f[i] = Some(v),
                None => {
                    return Err(PyValueError::new_err(format!(
                        "the dict returned has an unknown key {key:?}; an Output's fields are: {}",
                        OUTPUT_PARAMS.join(", ")
                    )));
                }
            }
        }
        let refs: [Option<&Bound<'_, PyAny>>; 8] = std::array::from_fn(|i| f[i].as_ref());
        Self::parse(d.py(), refs)
    }
}

/// Every event kind a law may name (`EventKind::name`), in the wire's order.
pub fn event_kinds() -> Vec<EventKind> {
    (0..=u8::MAX as u32)
        .map(EventKind::from_u32)
        .filter(|k| *k != EventKind::Unknown)
        .collect()
}

const LEVELS: &[(&str, Level)] = &[
    ("debug", Level::Debug),
    ("info", Level::Info),
    ("warning", Level::Warning),
    ("error", Level::Error),
];

impl Event {
    fn build(
        message: String,
        kind: Option<&str>,
        level: Option<&str>,
        value: f64,
        channel: Option<i64>,
    ) -> PyResult<Self> {
        let kind = kind.unwrap_or("warning");
        let kinds = event_kinds();
        let kind_ = kinds
            .iter()
            .copied()
            .find(|k| k.name() == kind)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "Event.kind: unknown kind {kind:?}; the kinds are: {}",
                    kinds
                        .iter()
                        .map(|k| k.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
        let level = level.unwrap_or("info");
        let level_ = LEVELS
            .iter()
            .find(|(n, _)| *n == level)
            .map(|(_, l)| *l)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "Event.level: unknown level {level:?}; the levels are: debug, info, warning, error"
                ))
            })?;
        let channel = match channel {
            None => None,
            Some(c @ (0 | 1)) => Some(c as u32),
            Some(c) => {
                return Err(PyValueError::new_err(format!(
                    "Event.channel: {c}; the actuator inputs are 0 (drive) and 1 (steering), or None"
                )));
            }
        };
        Ok(Self {
            message,
            kind: kind.into(),
            level: level.into(),
            value,
            channel,
            kind_,
            level_,
        })
    }

    /// The Rust form.
    pub fn to_rust(&self) -> agents::control::LawEvent {
        agents::control::LawEvent {
            kind: self.kind_,
            level: self.level_,
            channel: self.channel.map(|c| c as usize),
            value: self.value,
            message: self.message.clone(),
        }
    }
}
