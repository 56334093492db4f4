//! The plant: the one clock and the one truth of a fleet run.
//!
//! It integrates every car's dynamics (thesis eq. 2.2, 3.1–3.5) with a fixed step, applies the
//! actuators as they really are — saturation, steering limits, scheduled faults, disturbances —
//! and hands each agent its measurement, noise added. It also owns what every other process of
//! a run shares: the [`scenario`] (with the leader's path and its evaluation), the message
//! vocabulary of the [`bus`], and the [`keyed`] random streams of noise, draws and fading.

#![deny(missing_docs)]

pub mod actuator;
pub mod bus;
pub mod integrate;
pub mod keyed;
pub mod measure;
pub mod model;
pub mod process;
pub mod scenario;
pub mod sim;

pub use model::{Coriolis, VehicleParams};
pub use scenario::{Scenario, ScenarioError};
pub use sim::Sim;
