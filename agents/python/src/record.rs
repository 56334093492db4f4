//! The one definition of every class the Python API has: [`record!`] declares a class's fields,
//! each with its Python type and its meaning, and makes of it the `#[pyclass]`, a read-only
//! getter per field and the table ([`Field`]) that `python -m fleet stubs` and `table` print.
//! A getter, a stub and a row of the docs cannot disagree: they are the same line.

/// One field of a class, as the stubs and the docs show it.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// Its Python name.
    pub name: &'static str,
    /// Its Python type, as a stub writes it.
    pub pytype: &'static str,
    /// What it is: symbol, unit, frame.
    pub doc: &'static str,
}

/// One method of a class (hand-written beside the class; listed for the stubs and the docs).
#[derive(Debug, Clone, Copy)]
pub struct Method {
    /// Its name.
    pub name: &'static str,
    /// Its parameters after `self`, as a stub writes them (`t: float`).
    pub params: &'static str,
    /// Its return type.
    pub returns: &'static str,
    /// What it gives.
    pub doc: &'static str,
    /// A `@property` rather than a method.
    pub property: bool,
}

impl Method {
    /// A static method: its doc says so first.
    pub fn is_static(&self) -> bool {
        self.doc.starts_with("Static: ")
    }
}

/// A class of the API: its name, its doc, its fields, its methods and, for a class a user
/// constructs, the constructor's parameters.
#[derive(Debug, Clone, Copy)]
pub struct Class {
    /// The Python name.
    pub name: &'static str,
    /// One paragraph on it.
    pub doc: &'static str,
    /// Its fields, in order.
    pub fields: &'static [Field],
    /// Its methods.
    pub methods: &'static [Method],
    /// How a user constructs it.
    pub init: Init,
}

/// How a class is constructed from Python.
#[derive(Debug, Clone, Copy)]
pub enum Init {
    /// It is not: the fleet gives it.
    None,
    /// `__init__` with these parameters after `self`.
    Params(&'static str),
    /// By keyword, any of its fields; the others as its default instance has them.
    Fields,
}

/// Declares a frozen pyclass whose fields are all read-only attributes, with `FIELDS`, the
/// table of them:
///
/// ```ignore
/// record! {
///     /// The class's doc.
///     Name {
///         /// The field's doc (symbol, unit, frame).
///         field: RustType => "python type",
///     }
///     // optional: fields Python does not see
///     hidden { params: VehicleParams }
/// }
/// ```
macro_rules! record {
    (
        $(#[doc = $cdoc:literal])*
        $name:ident {
            $( $(#[doc = $fdoc:literal])* $field:ident : $ty:ty => $pyty:literal ),* $(,)?
        }
        $( hidden { $( $hfield:ident : $hty:ty ),* $(,)? } )?
        $( new = $default:expr ; )?
        $( methods { $($methods:tt)* } )?
    ) => {
        $(#[doc = $cdoc])*
        #[pyo3::pyclass(frozen, module = "fleet")]
        pub struct $name {
            $( $(#[doc = $fdoc])* #[pyo3(get)] pub $field: $ty, )*
            $( $( pub(crate) $hfield: $hty, )* )?
        }

        impl $name {
            /// The fields Python sees, in order.
            pub const FIELDS: &'static [$crate::record::Field] = &[
                $( $crate::record::Field {
                    name: stringify!($field),
                    pytype: $pyty,
                    doc: concat!($($fdoc),*),
                }, )*
            ];
            /// The class's doc.
            pub const DOC: &'static str = concat!($($cdoc),*);

            /// Sets field `k` (a constructor's keyword) from `v`.
            #[allow(dead_code)]
            fn set_field(
                &mut self,
                k: &str,
                v: &pyo3::Bound<'_, pyo3::PyAny>,
            ) -> pyo3::PyResult<()> {
                match k {
                    $( stringify!($field) => {
                        self.$field = pyo3::types::PyAnyMethods::extract(v).map_err(|_| {
                            pyo3::exceptions::PyTypeError::new_err(format!(
                                "{}.{}: expected {}, got {}",
                                stringify!($name),
                                stringify!($field),
                                $pyty,
                                $crate::record::describe(v)
                            ))
                        })?;
                    } )*
                    _ => {
                        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                            "{}: unknown field {k:?}; its fields are: {}",
                            stringify!($name),
                            Self::FIELDS.iter().map(|f| f.name).collect::<Vec<_>>().join(", ")
                        )));
                    }
                }
                Ok(())
            }
        }

        #[pyo3::pymethods]
        impl $name {
            $(
                /// Any of its fields by keyword, the others as the default instance has them.
                #[new]
                #[pyo3(signature = (**fields))]
                fn __new__(
                    py: pyo3::Python<'_>,
                    fields: Option<&pyo3::Bound<'_, pyo3::types::PyDict>>,
                ) -> pyo3::PyResult<Self> {
                    #[allow(unused_mut)]
                    let mut this: Self = ($default)(py)?;
                    if let Some(fields) = fields {
                        for (k, v) in pyo3::types::PyDictMethods::iter(fields) {
                            let k: String = pyo3::types::PyAnyMethods::extract(&k)?;
                            this.set_field(&k, &v)?;
                        }
                    }
                    Ok(this)
                }
            )?

            fn __repr__(slf: &pyo3::Bound<'_, Self>) -> pyo3::PyResult<String> {
                $crate::record::repr(slf.as_any(), stringify!($name), Self::FIELDS)
            }

            $( $($methods)* )?
        }
    };
}

pub(crate) use record;

use pyo3::prelude::*;
use pyo3::types::PyString;

/// `Name(field=value, …)`, each value by its own `repr`.
pub fn repr(obj: &Bound<'_, PyAny>, name: &str, fields: &[Field]) -> PyResult<String> {
    let mut out = String::with_capacity(64);
    out.push_str(name);
    out.push('(');
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str(f.name);
        out.push('=');
        let v = obj.getattr(PyString::intern(obj.py(), f.name))?;
        out.push_str(&v.repr()?.to_cow()?);
    }
    out.push(')');
    Ok(out)
}

/// `type repr` of a value, for a message (the repr cut at 40 characters).
pub fn describe(v: &Bound<'_, PyAny>) -> String {
    let ty = v
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    let r = v
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    if r.chars().count() > 40 {
        format!("{ty} {}…", r.chars().take(40).collect::<String>())
    } else {
        format!("{ty} {r}")
    }
}
