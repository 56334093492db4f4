//! The scenario: everything a run is made of, read from TOML and validated before any process or
//! shared memory exists.
//!
//! Every process of a run reads the same resolved scenario (the launcher writes it, overrides
//! applied, as JSON beside the run), so the plant, the channel, the agents and the recorder can
//! never disagree about the fleet.
//!
//! Frames and units: the world frame has its origin at the arena's centre, x east, y north,
//! angles counter-clockwise from x. Lengths in metres, angles in radians unless a key says `_deg`,
//! times in seconds, torques in N·m. The origin matters: the thesis fades absolute coordinates
//! (eq. 4.11), so a fleet far from the origin sees larger faded errors.
//!
//! Faults come in two tables: `[[faults]]` break a car's actuator (the plant applies them to the
//! torque), `[[crashes]]` kill a process of the run (`process = "agent"` with a `vehicle`,
//! `"channel"`, `"recorder"` or `"plant"`, and `start_s`; see [`Crash`]). A crash is the process
//! SIGKILLing itself at the first tick with t_k ≥ `start_s`, so it is an external kill on a
//! reproducible tick; README.md ("When a process dies") says what the rest of the fleet does.
//!
//! The schema is in `schema` (the scenario and its sections), `faults` (actuator faults, their
//! signals, disturbances, crashes), `campaign` (pass criteria and draws) and [`path`] (the
//! leader's path and its evaluation); `load` reads a file, `draws` resolves the draws and
//! `validate` checks the result. Every type is re-exported here, as `plant::scenario::…`.

mod campaign;
mod draws;
mod faults;
mod formation;
mod load;
pub mod path;
mod schema;
mod validate;

pub use campaign::{Draw, Excluded, Expect, FaultyTag, SignalRanges};
pub use faults::{
    ActuatorChannel, Crash, CrashProcess, Disturbance, Fault, FaultKind, SIGNAL_TERMS, Signal,
};
pub use formation::{Formation, Generated, Pattern, Shape};
pub use load::ScenarioError;
pub use path::Path2;
pub use schema::{
    Control, Fading, Follower, Graph, Initial, Leader, LeaderKind, Mismatch, Noise, Record,
    Scenario, Timing,
};
