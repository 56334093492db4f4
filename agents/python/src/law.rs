//! A Python class as a [`Law`]: loading it from `python:PATH:CLASS` (what `agent` and `probe`
//! share, so that a probe shows every error an agent would meet), and [`PyLaw`], whose `step`
//! calls the class's `step` with the GIL held only for that call.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use agents::LawError;
use agents::control::{self, Law};
use plant::Scenario;
use plant::bus::{MAX_DIAG, VehicleId, vehicle_name};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyString, PyTuple};

use crate::gains::gains_of;
use crate::types::{self, Context, Input, Output};
use crate::watch::Watch;

/// A law loaded and instantiated, ready to step.
pub struct Loaded {
    /// The law string (`python:PATH:CLASS`).
    pub law: String,
    /// The class's name.
    pub class: String,
    /// The file, absolute.
    pub file: PathBuf,
    /// The class's `diagnostics`.
    pub diagnostics: Vec<String>,
    /// The gains the instance was given (the class's defaults overridden by the scenario's).
    pub gains: Py<PyDict>,
    /// Its bound `step`.
    pub step: Py<PyAny>,
    /// Its bound `reset`.
    pub reset: Py<PyAny>,
    /// `file:line` where the class's `step` is defined.
    pub step_at: String,
}

/// `path` as a message shows it: relative to the working directory when under it.
pub fn shown(path: &Path) -> String {
    if let Ok(cwd) = std::env::current_dir()
        && let Ok(rel) = path.strip_prefix(&cwd)
    {
        return rel.display().to_string();
    }
    path.display().to_string()
}

fn shown_str(file: &str) -> String {
    if file.starts_with('<') {
        return file.into();
    }
    shown(Path::new(file))
}

/// `Type: message` of a Python exception.
fn exc_text(py: Python<'_>, err: &PyErr) -> String {
    let ty = err
        .get_type(py)
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "Exception".into());
    let msg = err
        .value(py)
        .str()
        .map(|s| s.to_string())
        .unwrap_or_default();
    if msg.is_empty() {
        ty
    } else {
        format!("{ty}: {msg}")
    }
}

/// The traceback's last frame outside the import machinery: (file, line, function).
fn last_frame(py: Python<'_>, err: &PyErr) -> Option<(String, i64, String)> {
    let mut tb: Bound<'_, PyAny> = err.traceback(py)?.into_any();
    let mut found = None;
    loop {
        let frame = tb.getattr("tb_frame").ok()?;
        let code = frame.getattr("f_code").ok()?;
        let file: String = code.getattr("co_filename").ok()?.extract().ok()?;
        let line: i64 = tb
            .getattr("tb_lineno")
            .ok()
            .and_then(|l| l.extract().ok())
            .unwrap_or(0);
        let func: String = code
            .getattr("co_name")
            .ok()
            .and_then(|n| n.extract().ok())
            .unwrap_or_default();
        if !file.starts_with("<frozen") {
            found = Some((file, line, func));
        }
        let next = tb.getattr("tb_next").ok()?;
        if next.is_none() {
            break;
        }
        tb = next;
    }
    found
}

/// `file:line in function: Type: message`, from the traceback's last frame.
pub fn describe(py: Python<'_>, err: &PyErr) -> String {
    match last_frame(py, err) {
        Some((file, line, func)) => {
            format!(
                "{}:{line} in {func}: {}",
                shown_str(&file),
                exc_text(py, err)
            )
        }
        None => exc_text(py, err),
    }
}

/// An error of loading a module: a SyntaxError at its file and line, a missing module with what
/// to install, anything else at the traceback's last frame.
fn describe_import(py: Python<'_>, err: &PyErr, file: &Path) -> String {
    let value = err.value(py);
    if err.is_instance_of::<pyo3::exceptions::PySyntaxError>(py) {
        let f: Option<String> = value
            .getattr("filename")
            .ok()
            .and_then(|f| f.extract().ok());
        let line: Option<i64> = value.getattr("lineno").ok().and_then(|l| l.extract().ok());
        let msg: String = value
            .getattr("msg")
            .ok()
            .and_then(|m| m.extract().ok())
            .unwrap_or_default();
        let ty = err
            .get_type(py)
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default();
        let f = f.map_or_else(|| shown(file), |f| shown_str(&f));
        return format!("{f}:{}: {ty}: {msg}", line.unwrap_or(0));
    }
    let mut text = describe(py, err);
    if err.is_instance_of::<pyo3::exceptions::PyModuleNotFoundError>(py)
        && let Ok(Some(name)) = value
            .getattr("name")
            .and_then(|n| n.extract::<Option<String>>())
    {
        let top = name.split('.').next().unwrap_or(&name);
        text.push_str(&format!(
            " (the law imports `{name}`: install it in this interpreter, `{} -m pip install {top}`, or put {top}.py beside the law)",
            python_exe(py)
        ));
    }
    text
}

fn python_exe(py: Python<'_>) -> String {
    py.import("sys")
        .and_then(|s| s.getattr("executable"))
        .and_then(|e| e.extract::<String>())
        .unwrap_or_else(|_| "python".into())
}

/// A Python value (of a gains dict) as JSON, for `probe`.
pub fn py_to_json(v: &Bound<'_, PyAny>) -> serde_json::Value {
    use serde_json::Value;
    if v.is_none() {
        return Value::Null;
    }
    if let Ok(b) = v.cast::<PyBool>() {
        return Value::Bool(b.is_true());
    }
    if v.is_instance_of::<PyInt>()
        && let Ok(i) = v.extract::<i64>()
    {
        return Value::from(i);
    }
    if let Ok(f) = v.extract::<f64>()
        && !v.is_instance_of::<PyString>()
    {
        return serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number);
    }
    if let Ok(s) = v.extract::<String>() {
        return Value::String(s);
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut m = serde_json::Map::new();
        for (k, x) in d.iter() {
            m.insert(k.to_string(), py_to_json(&x));
        }
        return Value::Object(m);
    }
    if let Ok(it) = v.try_iter() {
        return Value::Array(it.flatten().map(|x| py_to_json(&x)).collect());
    }
    Value::String(v.to_string())
}

static MODULES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Import `file` as a module of its own (its directory first on `sys.path`, so that it imports
/// its neighbours).
fn import<'py>(py: Python<'py>, file: &Path) -> Result<Bound<'py, PyModule>, String> {
    let fail = |e: PyErr| describe_import(py, &e, file);
    let sys = py.import("sys").map_err(fail)?;
    let dir = file
        .parent()
        .map(|d| d.to_string_lossy().to_string())
        .unwrap_or_default();
    let path = sys.getattr("path").map_err(fail)?;
    if !path.contains(&dir).map_err(fail)? {
        path.call_method1("insert", (0, &dir)).map_err(fail)?;
    }
    let stem: String = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let n = MODULES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = format!("_fleet_law_{n}_{stem}");
    let util = py.import("importlib.util").map_err(fail)?;
    let spec = util
        .call_method1(
            "spec_from_file_location",
            (&name, file.to_string_lossy().as_ref()),
        )
        .map_err(fail)?;
    if spec.is_none() {
        return Err(format!(
            "{}: cannot be imported as a Python module (is it a .py file?)",
            shown(file)
        ));
    }
    let module = util
        .call_method1("module_from_spec", (&spec,))
        .map_err(fail)?;
    sys.getattr("modules")
        .and_then(|m| m.set_item(&name, &module))
        .map_err(fail)?;
    let loaded = spec
        .getattr("loader")
        .and_then(|l| l.call_method1("exec_module", (&module,)));
    if let Err(e) = loaded {
        let _ = sys.getattr("modules").and_then(|m| m.del_item(&name));
        return Err(fail(e));
    }
    module.cast_into::<PyModule>().map_err(|e| {
        format!(
            "{}: not a module: {}",
            shown(file),
            PyErr::from(e).value(py)
        )
    })
}

/// `file:line` of the class's definition, or the file alone.
fn class_at(py: Python<'_>, class: &Bound<'_, PyAny>, file: &Path) -> String {
    let line = py
        .import("inspect")
        .and_then(|i| i.call_method1("getsourcelines", (class,)))
        .and_then(|r| r.get_item(1))
        .and_then(|l| l.extract::<i64>());
    match line {
        Ok(l) => format!("{}:{l}", shown(file)),
        Err(_) => shown(file),
    }
}

/// `file:line` where a function is defined (its code's first line).
fn def_at(f: &Bound<'_, PyAny>, fallback: &str) -> String {
    let code = f
        .getattr("__func__")
        .unwrap_or_else(|_| f.clone())
        .getattr("__code__");
    let at = code.and_then(|c| {
        let file: String = c.getattr("co_filename")?.extract()?;
        let line: i64 = c.getattr("co_firstlineno")?.extract()?;
        Ok((file, line))
    });
    match at {
        Ok((file, line)) => format!("{}:{line}", shown_str(&file)),
        Err(_) => fallback.into(),
    }
}

/// Load vehicle `id`'s law of `s` and instantiate it, as `python -m fleet agent` does. The
/// error is one line naming the file and line and what to do.
pub fn load(py: Python<'_>, s: &Scenario, id: VehicleId) -> Result<Loaded, String> {
    let law = agents::catalog::law_of(s, id).into_owned();
    let who = format!("vehicle {}", vehicle_name(id));
    let Some((path, class_name)) = control::registry::python_law(&law) else {
        return Err(format!(
            "{who}'s law `{law}` is not a Python law (`python:PATH:CLASS`): it runs as `fleet agent`"
        ));
    };
    if class_name.is_empty() || path.is_empty() {
        return Err(format!(
            "{who}'s law `{law}`: a Python law is `python:PATH:CLASS` (a file and a class in it)"
        ));
    }
    let file = {
        let p = Path::new(path);
        let abs = if p.is_absolute() {
            p.to_path_buf()
        } else {
            std::env::current_dir()
                .map_err(|e| format!("{who}'s law `{law}`: the working directory: {e}"))?
                .join(p)
        };
        std::fs::canonicalize(&abs).map_err(|e| {
            let hint = if p.is_absolute() {
                String::new()
            } else {
                format!(
                    " (a relative path is taken from the working directory, {})",
                    std::env::current_dir()
                        .map(|d| d.display().to_string())
                        .unwrap_or_default()
                )
            };
            format!("{who}'s law `{law}`: {}: {e}{hint}", abs.display())
        })?
    };
    let module = import(py, &file)?;
    let fail = |e: PyErr| describe(py, &e);
    let class = match module.getattr(class_name) {
        Ok(c) => c,
        Err(_) => {
            let classes: Vec<String> = module
                .dict()
                .iter()
                .filter(|(_, v)| v.is_instance_of::<pyo3::types::PyType>())
                .filter(|(_, v)| {
                    v.getattr("__module__").is_ok_and(|m| {
                        m.to_string() == module.name().map(|n| n.to_string()).unwrap_or_default()
                    })
                })
                .map(|(k, _)| k.to_string())
                .collect();
            return Err(format!(
                "{}: no class `{class_name}` in it (law `{law}`); it defines: {}",
                shown(&file),
                if classes.is_empty() {
                    "no class".into()
                } else {
                    classes.join(", ")
                }
            ));
        }
    };
    let at = class_at(py, &class, &file);
    if !class.is_instance_of::<pyo3::types::PyType>() {
        return Err(format!(
            "{}: `{class_name}` is a {}, not a class (law `{law}`)",
            shown(&file),
            class
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ));
    }
    for method in ["step", "reset"] {
        let ok = class.getattr(method).is_ok_and(|m| m.is_callable());
        if !ok {
            return Err(format!(
                "{at}: class `{class_name}` has no method `{method}` (a law defines `__init__(self, ctx)`, `step(self, inp)` and `reset(self)`)"
            ));
        }
    }
    let diagnostics = diagnostics_of(&class, &at, class_name)?;
    let gains = gains_of(py, s, id, Some(&class), &at, class_name)?;
    let ctx = Context::of(py, s, id, &law, &gains).map_err(fail)?;
    let instance = class.call1((ctx,)).map_err(|e| {
        let text = describe(py, &e);
        format!("{text} (creating `{class_name}` of {at})")
    })?;
    let step = instance.getattr("step").map_err(fail)?;
    let reset = instance.getattr("reset").map_err(fail)?;
    let step_at = def_at(&class.getattr("step").map_err(fail)?, &at);
    Ok(Loaded {
        class: class_name.into(),
        law,
        file,
        diagnostics,
        gains: gains.unbind(),
        step: step.unbind(),
        reset: reset.unbind(),
        step_at,
    })
}

fn diagnostics_of(class: &Bound<'_, PyAny>, at: &str, name: &str) -> Result<Vec<String>, String> {
    let Ok(d) = class.getattr("diagnostics") else {
        return Ok(Vec::new());
    };
    if d.is_none() {
        return Ok(Vec::new());
    }
    let bad = |why: String| {
        Err(format!(
            "{at}: `{name}.diagnostics` {why} (a tuple of at most {MAX_DIAG} unique identifiers, e.g. (\"e_along\", \"e_cross\"))"
        ))
    };
    if d.is_instance_of::<PyString>() || d.is_instance_of::<PyDict>() {
        return bad(format!(
            "is a {}",
            d.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ));
    }
    let Ok(items) = d.try_iter() else {
        return bad("is not a sequence".into());
    };
    let mut out: Vec<String> = Vec::new();
    for item in items {
        let item = item.map_err(|e| e.to_string())?;
        let Ok(s) = item.extract::<String>() else {
            return bad(format!(
                "holds {}, not a str",
                item.repr().map(|r| r.to_string()).unwrap_or_default()
            ));
        };
        let ident = item
            .call_method0("isidentifier")
            .and_then(|b| b.extract::<bool>())
            .unwrap_or(false);
        if !ident {
            return bad(format!("holds {s:?}, not an identifier"));
        }
        if out.contains(&s) {
            return bad(format!("names {s:?} twice"));
        }
        out.push(s);
    }
    if out.len() > MAX_DIAG {
        return bad(format!("names {} diagnostics", out.len()));
    }
    Ok(out)
}

/// A loaded Python class as the agent's law.
pub struct PyLaw {
    loaded: Loaded,
    me: VehicleId,
    watch: Arc<Watch>,
}

impl PyLaw {
    /// `loaded` as vehicle `me`'s law, its steps watched by `watch`.
    pub fn new(loaded: Loaded, me: VehicleId, watch: Arc<Watch>) -> Self {
        Self { loaded, me, watch }
    }

    fn call(
        &self,
        py: Python<'_>,
        input: &control::Input<'_>,
    ) -> Result<control::Output, LawError> {
        let inp = Input::from_rust(py, input)
            .and_then(|i| Bound::new(py, i))
            .map_err(|e| LawError::new(format!("converting the input: {}", exc_text(py, &e))))?;
        let ret = self
            .loaded
            .step
            .bind(py)
            .call1((inp,))
            .map_err(|e| LawError::new(describe(py, &e)))?;
        let bad = |msg: String| {
            LawError::new(format!(
                "{}: step returned a bad output: {msg}",
                self.loaded.step_at
            ))
        };
        let parsed;
        let out: &Output = if let Ok(o) = ret.cast::<Output>() {
            parsed = o.clone();
            parsed.get()
        } else if let Ok(d) = ret.cast::<pyo3::types::PyDict>() {
            let o = Output::from_dict(d).map_err(|e| bad(e.value(py).to_string()))?;
            parsed = Bound::new(py, o).map_err(|e| bad(exc_text(py, &e)))?;
            parsed.get()
        } else {
            return Err(bad(format!(
                "a {} ({}); expected a fleet.Output or a dict of its fields",
                ret.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default(),
                ret.repr().map(|r| r.to_string()).unwrap_or_default()
            )));
        };
        self.to_rust(py, out).map_err(bad)
    }

    fn to_rust(&self, py: Python<'_>, out: &Output) -> Result<control::Output, String> {
        let Output {
            tau,
            reference,
            motors_on,
            health,
            fault_estimate,
            slot,
            diag,
            events,
        } = out;
        let names = &self.loaded.diagnostics;
        let mut values = [0.0; MAX_DIAG];
        let diag = diag.bind(py);
        if let Ok(t) = diag.cast::<PyTuple>() {
            if t.len() > names.len() {
                return Err(format!(
                    "Output.diag: {} values, but the class names {} diagnostics ({})",
                    t.len(),
                    names.len(),
                    if names.is_empty() {
                        "none: declare `diagnostics = (\"name\", …)` on the class".to_string()
                    } else {
                        names.join(", ")
                    }
                ));
            }
            for (i, v) in t.iter().enumerate() {
                values[i] = v.extract::<f64>().map_err(|e| e.to_string())?;
            }
        } else if let Ok(d) = diag.cast::<PyDict>() {
            for (k, v) in d.iter() {
                let k = k.to_string();
                let Some(i) = names.iter().position(|n| *n == k) else {
                    return Err(format!(
                        "Output.diag: unknown diagnostic {k:?}; the class's diagnostics are: {}",
                        if names.is_empty() {
                            "none".to_string()
                        } else {
                            names.join(", ")
                        }
                    ));
                };
                values[i] = v.extract::<f64>().map_err(|e| e.to_string())?;
            }
        }
        let mut evs = Vec::with_capacity(events.bind(py).len());
        for e in events.bind(py).iter() {
            let e = e
                .cast::<types::Event>()
                .map_err(|_| "Output.events: not an Event".to_string())?;
            evs.push(e.get().to_rust());
        }
        Ok(control::Output {
            tau: [tau.0, tau.1],
            motors_on: *motors_on,
            health: *health,
            fault_estimate: [fault_estimate.0, fault_estimate.1],
            slot: slot.unwrap_or(self.me as i32 - 1),
            reference: [reference.0, reference.1, reference.2],
            diag: values,
            events: evs,
            assignment: None,
        })
    }
}

impl Law for PyLaw {
    fn step(&mut self, input: &control::Input) -> Result<control::Output, LawError> {
        self.watch.begin(input.t);
        let out = Python::attach(|py| self.call(py, input));
        self.watch.end();
        out
    }

    fn reset(&mut self) {
        Python::attach(|py| {
            if let Err(e) = self.loaded.reset.bind(py).call0() {
                eprintln!(
                    "fleet: warning: vehicle {}'s law `{}`: reset raised: {}",
                    vehicle_name(self.me),
                    self.loaded.law,
                    describe(py, &e)
                );
            }
        });
    }

    fn name(&self) -> &str {
        &self.loaded.law
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.loaded.diagnostics.clone()
    }
}
