//! The classes of the Python API, each declared once ([`record!`]), and their conversions from
//! and to the Rust structs they mirror. Every conversion destructures the Rust struct without
//! `..`, so a field added on the Rust side breaks this build until it is given to Python too.
//!
//! - [`input`]: what a law sees (`Input`, `Measured`, `Broadcast`, `Neighbour`), Rust → Python;
//! - [`output`]: what a law returns (`Output`, `Event`), Python → Rust;
//! - [`context`]: what a law is given once (`Context`, `Vehicle`, `PathPoint`);
//! - [`convert`]: the small conversions they share;
//! - here: the table of the classes ([`CLASSES`]) and their registration.

mod context;
mod convert;
mod input;
mod output;

pub use context::{Context, PathPoint, Vehicle};
pub use input::{Broadcast, Input, Measured, Neighbour};
pub use output::{Event, Output};

use pyo3::prelude::*;

use crate::record::{Class, Init, Method};

/// The API's classes, in the order the stubs and the docs show them.
pub const CLASSES: &[Class] = &[
    Class {
        name: "Input",
        doc: Input::DOC,
        fields: Input::FIELDS,
        methods: &[],
        init: Init::Fields,
    },
    Class {
        name: "Measured",
        doc: Measured::DOC,
        fields: Measured::FIELDS,
        methods: &[],
        init: Init::Fields,
    },
    Class {
        name: "Neighbour",
        doc: Neighbour::DOC,
        fields: Neighbour::FIELDS,
        methods: &[],
        init: Init::Fields,
    },
    Class {
        name: "Broadcast",
        doc: Broadcast::DOC,
        fields: Broadcast::FIELDS,
        methods: BROADCAST_METHODS,
        init: Init::Fields,
    },
    Class {
        name: "Output",
        doc: Output::DOC,
        fields: Output::FIELDS,
        methods: &[],
        init: Init::Params(OUTPUT_INIT),
    },
    Class {
        name: "Event",
        doc: Event::DOC,
        fields: Event::FIELDS,
        methods: &[],
        init: Init::Params(EVENT_INIT),
    },
    Class {
        name: "Context",
        doc: Context::DOC,
        fields: Context::FIELDS,
        methods: CONTEXT_METHODS,
        init: Init::None,
    },
    Class {
        name: "Vehicle",
        doc: Vehicle::DOC,
        fields: Vehicle::FIELDS,
        methods: VEHICLE_METHODS,
        init: Init::None,
    },
    Class {
        name: "PathPoint",
        doc: PathPoint::DOC,
        fields: PathPoint::FIELDS,
        methods: &[],
        init: Init::Fields,
    },
];

const OUTPUT_INIT: &str = "tau: Sequence[float], reference: Sequence[float], *, motors_on: bool = True, health: float = 1.0, fault_estimate: Sequence[float] = (0.0, 0.0), slot: int | None = None, diag: Sequence[float] | Mapping[str, float] = (), events: Sequence[Event | str] = ()";
const EVENT_INIT: &str = "message: str, kind: str = \"warning\", level: str = \"info\", value: float = 0.0, channel: int | None = None";

const BROADCAST_METHODS: &[Method] = &[Method {
    name: "unfaded",
    params: "delta_mean: float",
    returns: "Broadcast",
    doc: "The receiver's compensation of eq. 4.11, p_j* = (δ_ji/δ*) p_j: x, y, φ, v, w, vel and acc divided by δ* (`Broadcast::unfaded`; unchanged for δ* = 1 or a δ* that is not a finite number > 0).",
    property: false,
}];

const VEHICLE_METHODS: &[Method] = &[
    Method {
        name: "m",
        params: "",
        returns: "float",
        doc: "m = m_c + 4 m_w, kg.",
        property: true,
    },
    Method {
        name: "m_bar",
        params: "psi: float",
        returns: "tuple[tuple[float, float], tuple[float, float]]",
        doc: "M̄(ψ) = SᵀMS (eq. 3.5), row-major.",
        property: false,
    },
    Method {
        name: "v_bar",
        params: "psi: float, v: float, w: float",
        returns: "tuple[tuple[float, float], tuple[float, float]]",
        doc: "V̄(ψ, v, w) = Sᵀ(MṠ + VS) (eq. 3.5), row-major.",
        property: false,
    },
    Method {
        name: "b_bar",
        params: "psi: float",
        returns: "tuple[tuple[float, float], tuple[float, float]]",
        doc: "B̄(ψ) = SᵀB = diag(1 + sin²ψ, 1) (eq. 3.5), row-major.",
        property: false,
    },
];

const CONTEXT_METHODS: &[Method] = &[
    Method {
        name: "path",
        params: "t: float",
        returns: "PathPoint",
        doc: "The leader's (virtual vehicle's) path `scenario.leader.path` at time t, s.",
        property: false,
    },
    Method {
        name: "load",
        params: "scenario: str | os.PathLike[str], vehicle: int = 1, law: type | None = None",
        returns: "Context",
        doc: "Static: the context follower `vehicle` of a scenario file (TOML, or the launcher's resolved JSON) gives its law, with `law`'s `gains` defaults merged in (and its unknown keys refused) when a class is given; to test a law alone, `MyLaw(fleet.Context.load(\"scenarios/ch3-formation.toml\", 1, MyLaw))`.",
        property: false,
    },
];

/// Registers the classes on the module.
pub fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Input>()?;
    m.add_class::<Measured>()?;
    m.add_class::<Neighbour>()?;
    m.add_class::<Broadcast>()?;
    m.add_class::<Output>()?;
    m.add_class::<Event>()?;
    m.add_class::<Context>()?;
    m.add_class::<Vehicle>()?;
    m.add_class::<PathPoint>()?;
    Ok(())
}
