//! What a law sees at tick k: `Input`, with the car's `Measured` state and the `Neighbour`s it
//! hears, each with its `Broadcast`; their conversions from the Rust structs, and the default
//! instances a test of a law starts from.

use plant::bus;
use pyo3::prelude::*;
use pyo3::types::PyList;

use super::convert::pair;
use crate::record::record;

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
