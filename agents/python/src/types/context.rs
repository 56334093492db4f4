//! What a law's `__init__` is given: the `Context` of its car, with the nominal `Vehicle` and
//! the leader's path (`PathPoint`); their conversions from the Rust structs and the scenario.

use plant::bus::VehicleId;
use plant::scenario::path::{self, PathState};
use plant::scenario::{LeaderKind, Path2};
use plant::{Coriolis, Scenario, VehicleParams};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::pair;
use crate::record::record;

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
            let gains = crate::gains::gains_of(py, &s, id, law, &name, &name)
                .map_err(PyValueError::new_err)?;
            let law_name = agents::catalog::law_of(&s, id).into_owned();
            Context::of(py, &s, id, &law_name, &gains)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Rust → Python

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

impl Context {
    /// The context of vehicle `id`'s law in `s`, with `gains`.
    pub fn of<'py>(
        py: Python<'py>,
        s: &Scenario,
        id: VehicleId,
        law: &str,
        gains: &Bound<'py, PyDict>,
    ) -> PyResult<Bound<'py, Context>> {
        let followers = PyDict::new(py);
        for f in &s.followers {
            followers.set_item(f.id, (f.offset[0], f.offset[1]))?;
        }
        let offset = s.follower(id).map_or([0.0; 2], |f| f.offset);
        Bound::new(
            py,
            Context {
                vehicle: id,
                offset: (offset[0], offset[1]),
                control_period: s.timing.control_period_s,
                gains: gains.clone().unbind(),
                model: Py::new(py, Vehicle::from_rust(&s.vehicle))?,
                leader_kind: leader_kind(s.leader.kind).into(),
                followers: followers.unbind(),
                seed: s.seed,
                scenario: s.name.clone(),
                law: law.into(),
                path: s.leader.path.clone(),
            },
        )
    }
}

// The default instance a test of a law starts from (`fleet.PathPoint(x=1.0)`).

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
