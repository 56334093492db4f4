//! The classes of the Python API, each declared once ([`record!`]), and their conversions from
//! and to the Rust structs they mirror. Every conversion destructures the Rust struct without
//! `..`, so a field added on the Rust side breaks this build until it is given to Python too.

use plant::bus::{self, EventKind, Level, MAX_DIAG};
use plant::scenario::path::{self, PathState};
use plant::scenario::{LeaderKind, Path2};
use plant::{Coriolis, VehicleParams};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::record::{Class, Init, Method, record};

record! {
    /// A car's measured state at t_k, as the plant measures it (noise added). Mirrors
    /// `plant::bus::Measured`.
    Measured {
        /// The car's id (1…N).
        vehicle: u32 => "int",
        /// The plant simulates the car with its motors on (False once they are off).
        motors_on: bool => "bool",
        /// x of the rear-axle midpoint, m, world frame.
        x: f64 => "float",
        /// y of the rear-axle midpoint, m, world frame.
        y: f64 => "float",
        /// φ, heading, rad, counter-clockwise from the world x axis.
        phi: f64 => "float",
        /// ψ, steering angle, rad, left positive.
        psi: f64 => "float",
        /// v, speed of the rear-axle midpoint, m/s.
        v: f64 => "float",
        /// w = ψ̇, steering rate, rad/s.
        w: f64 => "float",
    }
    new = Measured::default_py;
}

record! {
    /// What a car tells its neighbours (as received: faded on follower links, eq. 4.11).
    /// Mirrors `plant::bus::Broadcast`.
    Broadcast {
        /// x, m, world frame.
        x: f64 => "float",
        /// y, m, world frame.
        y: f64 => "float",
        /// φ, heading, rad.
        phi: f64 => "float",
        /// ψ, steering angle, rad.
        psi: f64 => "float",
        /// v, speed, m/s.
        v: f64 => "float",
        /// w, steering rate, rad/s.
        w: f64 => "float",
        /// (ẋ, ẏ), velocity, m/s, world frame (the leader's: its reference velocity).
        vel: (f64, f64) => "tuple[float, float]",
        /// (ẍ, ÿ), acceleration, m/s², world frame.
        acc: (f64, f64) => "tuple[float, float]",
        /// 1 healthy, 0 < h < 1 accommodating a partial fault, 0 excluded (severe fault or dead).
        health: f64 => "float",
        /// The sender's estimate of its additive actuator fault (drive, steering), N·m.
        fault_estimate: (f64, f64) => "tuple[float, float]",
        /// Slot of the formation pattern the sender holds (−1: none).
        slot: i32 => "int",
        /// Size of the team the sender believes in (healthy cars).
        team: u32 => "int",
    }
    new = Broadcast::default_py;
    methods {
        /// The receiver's compensation of eq. 4.11 (`Broadcast::unfaded`).
        fn unfaded(&self, delta_mean: f64) -> Self {
            Self::from_rust(&self.to_rust().unfaded(delta_mean))
        }
    }
}

record! {
    /// One vehicle this car hears: the leader, or a follower neighbour. Mirrors
    /// `agents::control::Neighbour`.
    Neighbour {
        /// Who sent it (0: the leader).
        id: u32 => "int",
        /// a_ij for a follower neighbour, b_i for the leader (eq. 4.1).
        weight: f64 => "float",
        /// Its broadcast as received, sent one control period before this tick.
        state: Py<Broadcast> => "Broadcast",
        /// δ*, the mean fading gain known for this link (1 on clean links).
        delta_mean: f64 => "float",
        /// A new broadcast arrived for this tick (False: `state` is the last one heard).
        fresh: bool => "bool",
        /// (l_x, l_y), that vehicle's formation offset, m, leader frame (the leader: (0, 0)).
        offset: (f64, f64) => "tuple[float, float]",
    }
    new = Neighbour::default_py;
}

record! {
    /// What a law sees at tick k. Mirrors `agents::control::Input`.
    Input {
        /// t_k, simulation time, s.
        t: f64 => "float",
        /// T_c, the control period, s: `tau` is held over [t_k, t_k + T_c).
        dt: f64 => "float",
        /// This car's id.
        me: u32 => "int",
        /// (l_x, l_y), this car's formation offset, m, leader frame (x ahead, y left).
        offset: (f64, f64) => "tuple[float, float]",
        /// This car's measured state at t_k.
        meas: Py<Measured> => "Measured",
        /// The leader's broadcast, if this car hears the leader (b_i = 1).
        leader: Option<Py<Neighbour>> => "Neighbour | None",
        /// The followers this car hears (a_ij = 1).
        neighbours: Py<PyList> => "list[Neighbour]",
    }
    new = Input::default_py;
}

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

record! {
    /// The nominal car every law assumes (`scenario.vehicle`, `plant::VehicleParams`); the
    /// plant simulates a mismatched one.
    Vehicle {
        /// m_c, body mass, kg.
        m_c: f64 => "float",
        /// m_w, mass of one wheel, kg.
        m_w: f64 => "float",
        /// L, wheelbase, m.
        l: f64 => "float",
        /// W, half the track width, m.
        w: f64 => "float",
        /// b, centre of mass to rear axle, m.
        b: f64 => "float",
        /// I_bzz, body yaw inertia, kg·m².
        i_bzz: f64 => "float",
        /// I_wzz, wheel yaw inertia, kg·m².
        i_wzz: f64 => "float",
        /// I_w, wheel-with-motor inertia on the steering coordinate, kg·m².
        i_w: f64 => "float",
        /// Actuator saturation (drive, steering), N·m: |τ₁| ≤ tau_max[0], |τ₂| ≤ tau_max[1].
        tau_max: (f64, f64) => "tuple[float, float]",
        /// Steering-angle limit |ψ| ≤ psi_max, rad.
        psi_max: f64 => "float",
        /// Viscous rolling resistance on v, N per m/s.
        rolling: f64 => "float",
        /// Brake force when the motors are off, N.
        brake: f64 => "float",
        /// Damping of the steering rate when the motors are off, N·m per rad/s.
        steer_damping: f64 => "float",
        /// Which Coriolis matrix V̄ uses: "passive" (energy-conserving) or "printed" (eq. 3.1 as printed).
        coriolis: String => "str",
    }
    hidden { params: VehicleParams }
    methods {
        /// m = m_c + 4 m_w, kg.
        #[getter]
        fn m(&self) -> f64 {
            self.params.m()
        }

        /// M̄(ψ) = SᵀMS (eq. 3.5), row-major.
        fn m_bar(&self, psi: f64) -> Rows {
            rows(&self.params.m_bar(psi))
        }

        /// V̄(ψ, v, w) = Sᵀ(MṠ + VS) (eq. 3.5), row-major.
        fn v_bar(&self, psi: f64, v: f64, w: f64) -> Rows {
            rows(&self.params.v_bar(psi, v, w))
        }

        /// B̄(ψ) = SᵀB (eq. 3.5), row-major.
        fn b_bar(&self, psi: f64) -> Rows {
            rows(&self.params.b_bar(psi))
        }
    }
}

record! {
    /// The leader's (virtual vehicle's) path at one instant: `plant::scenario::path::evaluate`.
    PathPoint {
        /// x, m, world frame.
        x: f64 => "float",
        /// y, m, world frame.
        y: f64 => "float",
        /// ẋ, m/s, world frame.
        vx: f64 => "float",
        /// ẏ, m/s, world frame.
        vy: f64 => "float",
        /// ẍ, m/s², world frame.
        ax: f64 => "float",
        /// ÿ, m/s², world frame.
        ay: f64 => "float",
        /// θ = atan2(ẏ, ẋ), direction of travel, rad, CCW from x, in [−π, π].
        heading: f64 => "float",
        /// θ̇, rad/s, CCW positive (0 where the path stands still).
        heading_rate: f64 => "float",
    }
    new = PathPoint::default_py;
}

record! {
    /// What a law's `__init__` is given: its car, its gains, the nominal model and the path.
    Context {
        /// This car's id (1…N).
        vehicle: u32 => "int",
        /// (l_x, l_y), this car's formation offset, m, leader frame (x ahead, y left).
        offset: (f64, f64) => "tuple[float, float]",
        /// T_c, the control period, s.
        control_period: f64 => "float",
        /// The class's `gains` defaults overridden by this car's `[control.gains]` (TOML values as float, int, bool, str, list, dict).
        gains: Py<PyDict> => "dict[str, Any]",
        /// The nominal car (`scenario.vehicle`).
        model: Py<Vehicle> => "Vehicle",
        /// "virtual" (a reference only) or "car" (a simulated leader car).
        leader_kind: String => "str",
        /// Every follower's formation offset (l_x, l_y), m, leader frame, by id.
        followers: Py<PyDict> => "dict[int, tuple[float, float]]",
        /// The run's seed.
        seed: u64 => "int",
        /// The scenario's name.
        scenario: String => "str",
        /// This law, as the scenario names it (`python:PATH:CLASS`).
        law: String => "str",
    }
    hidden { path: Path2 }
    methods {
        /// The leader's path at time t (s).
        fn path(&self, t: f64) -> PathPoint {
            PathPoint::from_rust(&path::evaluate(&self.path, t))
        }

        /// The context vehicle `vehicle` of a scenario file (TOML, or the launcher's JSON) gives
        /// its law, `law`'s `gains` defaults merged in when a class is given: to test a law alone.
        #[staticmethod]
        #[pyo3(signature = (scenario, vehicle = 1, law = None))]
        fn load<'py>(
            py: Python<'py>,
            scenario: std::path::PathBuf,
            vehicle: u32,
            law: Option<&Bound<'py, PyAny>>,
        ) -> PyResult<Bound<'py, Context>> {
            let s = crate::agent::load_any(&scenario).map_err(PyValueError::new_err)?;
            let id = crate::agent::follower(&s, &vehicle.to_string()).map_err(PyValueError::new_err)?;
            let name = law
                .and_then(|l| l.getattr("__name__").ok())
                .map(|n| n.to_string())
                .unwrap_or_default();
            let gains = crate::law::gains_of(py, &s, id, law, &name, &name)
                .map_err(PyValueError::new_err)?;
            let law_name = agents::catalog::law_of(&s, id).into_owned();
            crate::law::context(py, &s, id, &law_name, &gains)
        }
    }
}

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

fn pair(a: [f64; 2]) -> (f64, f64) {
    (a[0], a[1])
}

// ---------------------------------------------------------------------------------------------
// Rust → Python

impl Measured {
    /// The Python form of `m`.
    pub fn from_rust(m: &bus::Measured) -> Self {
        let bus::Measured {
            vehicle,
            motors_on,
            x,
            y,
            phi,
            psi,
            v,
            w,
        } = *m;
        Self {
            vehicle,
            motors_on: motors_on != 0,
            x,
            y,
            phi,
            psi,
            v,
            w,
        }
    }
}

impl Broadcast {
    /// The Python form of `b`.
    pub fn from_rust(b: &bus::Broadcast) -> Self {
        let bus::Broadcast {
            x,
            y,
            phi,
            psi,
            v,
            w,
            vel,
            acc,
            health,
            fault_estimate,
            slot,
            team,
        } = *b;
        Self {
            x,
            y,
            phi,
            psi,
            v,
            w,
            vel: pair(vel),
            acc: pair(acc),
            health,
            fault_estimate: pair(fault_estimate),
            slot,
            team,
        }
    }

    /// Back to the Rust struct.
    pub fn to_rust(&self) -> bus::Broadcast {
        let Self {
            x,
            y,
            phi,
            psi,
            v,
            w,
            vel,
            acc,
            health,
            fault_estimate,
            slot,
            team,
        } = *self;
        bus::Broadcast {
            x,
            y,
            phi,
            psi,
            v,
            w,
            vel: [vel.0, vel.1],
            acc: [acc.0, acc.1],
            health,
            fault_estimate: [fault_estimate.0, fault_estimate.1],
            slot,
            team,
        }
    }
}

impl Neighbour {
    /// The Python form of `n`.
    pub fn from_rust(py: Python<'_>, n: &agents::control::Neighbour) -> PyResult<Self> {
        let agents::control::Neighbour {
            id,
            weight,
            state,
            delta_mean,
            fresh,
            offset,
        } = *n;
        Ok(Self {
            id,
            weight,
            state: Py::new(py, Broadcast::from_rust(&state))?,
            delta_mean,
            fresh,
            offset: pair(offset),
        })
    }
}

impl Input {
    /// The Python form of `inp`.
    pub fn from_rust(py: Python<'_>, inp: &agents::control::Input<'_>) -> PyResult<Self> {
        let agents::control::Input {
            t,
            dt,
            me,
            offset,
            meas,
            leader,
            neighbours,
        } = *inp;
        let leader = match leader {
            Some(l) => Some(Py::new(py, Neighbour::from_rust(py, l)?)?),
            None => None,
        };
        let list = PyList::empty(py);
        for n in neighbours {
            list.append(Py::new(py, Neighbour::from_rust(py, n)?)?)?;
        }
        Ok(Self {
            t,
            dt,
            me,
            offset: pair(offset),
            meas: Py::new(py, Measured::from_rust(&meas))?,
            leader,
            neighbours: list.unbind(),
        })
    }
}

impl Vehicle {
    /// The Python form of `p`.
    pub fn from_rust(p: &VehicleParams) -> Self {
        let VehicleParams {
            m_c,
            m_w,
            l,
            w,
            b,
            i_bzz,
            i_wzz,
            i_w,
            tau_max,
            psi_max,
            rolling,
            brake,
            steer_damping,
            coriolis,
        } = *p;
        Self {
            m_c,
            m_w,
            l,
            w,
            b,
            i_bzz,
            i_wzz,
            i_w,
            tau_max: pair(tau_max),
            psi_max,
            rolling,
            brake,
            steer_damping,
            coriolis: match coriolis {
                Coriolis::Passive => "passive",
                Coriolis::Printed => "printed",
            }
            .into(),
            params: p.clone(),
        }
    }
}

impl PathPoint {
    /// The Python form of `p`.
    pub fn from_rust(p: &PathState) -> Self {
        let PathState {
            pos,
            vel,
            acc,
            heading,
            heading_rate,
        } = *p;
        Self {
            x: pos.x,
            y: pos.y,
            vx: vel.x,
            vy: vel.y,
            ax: acc.x,
            ay: acc.y,
            heading,
            heading_rate,
        }
    }
}

// The default instances a test of a law starts from (`fleet.Measured(x=1.0)`): the Rust
// defaults, but motors on, healthy, on a clean link.

impl Measured {
    fn default_py(_: Python<'_>) -> PyResult<Self> {
        Ok(Self::from_rust(&bus::Measured {
            vehicle: 1,
            motors_on: 1,
            ..Default::default()
        }))
    }
}

impl Broadcast {
    fn default_py(_: Python<'_>) -> PyResult<Self> {
        Ok(Self::from_rust(&bus::Broadcast {
            health: 1.0,
            ..Default::default()
        }))
    }
}

impl Neighbour {
    fn default_py(py: Python<'_>) -> PyResult<Self> {
        Ok(Self {
            id: bus::LEADER,
            weight: 1.0,
            state: Py::new(py, Broadcast::default_py(py)?)?,
            delta_mean: 1.0,
            fresh: true,
            offset: (0.0, 0.0),
        })
    }
}

impl Input {
    fn default_py(py: Python<'_>) -> PyResult<Self> {
        Ok(Self {
            t: 0.0,
            dt: plant::scenario::Timing::default().control_period_s,
            me: 1,
            offset: (0.0, 0.0),
            meas: Py::new(py, Measured::default_py(py)?)?,
            leader: None,
            neighbours: PyList::empty(py).unbind(),
        })
    }
}

impl PathPoint {
    fn default_py(_: Python<'_>) -> PyResult<Self> {
        Ok(Self {
            x: 0.0,
            y: 0.0,
            vx: 0.0,
            vy: 0.0,
            ax: 0.0,
            ay: 0.0,
            heading: 0.0,
            heading_rate: 0.0,
        })
    }
}

/// The leader kind's name, as the scenario writes it.
pub fn leader_kind(k: LeaderKind) -> &'static str {
    match k {
        LeaderKind::Virtual => "virtual",
        LeaderKind::Car => "car",
    }
}

type Rows = ((f64, f64), (f64, f64));

fn rows<M: std::ops::Index<(usize, usize), Output = f64>>(m: &M) -> Rows {
    ((m[(0, 0)], m[(0, 1)]), (m[(1, 0)], m[(1, 1)]))
}

// ---------------------------------------------------------------------------------------------
// Methods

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

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

fn short_repr(obj: &Bound<'_, PyAny>) -> String {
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
fn number_at(obj: &Bound<'_, PyAny>, field: &str, at: Option<usize>) -> PyResult<f64> {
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

fn boolean(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<bool> {
    obj.extract::<bool>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{field}: expected a bool, got {} {}",
            type_name(obj),
            short_repr(obj)
        ))
    })
}

fn integer(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<i64> {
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
