//! The agents: one controller per vehicle, each run as its own OS process.
//!
//! An agent process owns one vehicle's control law and nothing else: every tick it takes its
//! car's measurement from the plant and the broadcasts it heard from the leader and its
//! neighbours (one control period old, faded on follower links), steps its law, and publishes
//! the torque command for the plant, its own broadcast for the channel, and its diagnostics and
//! events for the recorder. The physics, the noise, the faults and the fading live elsewhere
//! (`plant`, `channel`); the laws here are pure: no I/O, no clock, no iceoryx2 — time comes in
//! with the input, so a law can be replayed in-process against recorded inputs.
//!
//! - [`control`]: the [`control::Law`] trait every law implements, [`control::build`] to pick
//!   one from a scenario, [`control::validate`] to check `[control.gains]` before a run, and one
//!   file per law:
//!   - [`control::formation`] (`formation`): chapter 3, Stage 1 — consensus around the virtual
//!     vehicle with collision avoidance (eq. 3.6–3.12) over a computed-torque velocity loop on the
//!     reduced dynamics (eq. 3.5); the nominal law with fault tolerance off;
//!   - [`control::dftfc`] (`dftfc`): chapter 3, Stages 1 + 2 — the HOSM observer's fault
//!     estimate and residual, super-twisting accommodation, severity, exclusion and re-assignment
//!     (eq. 3.13–3.50, Algorithm 3.1), over `formation` as Stage 1;
//!   - [`control::ftcc_smc`] (`ftcc_smc`) and [`control::ftcc_itsm`] (`ftcc_itsm`): chapter 4's
//!     FTCC under multiplicative fading — sliding mode and integral terminal sliding mode
//!     (eq. 4.15–4.33);
//!   - [`control::aftcc`] (`aftcc`): chapter 5's adaptive non-singular fast terminal sliding
//!     mode with disturbances (eq. 5.13–5.18);
//!   - [`control::consensus`]: the faded-consensus terms chapters 4 and 5 share;
//!   - [`control::leader`]: the virtual vehicle / virtual leader (id 0) of chapters 3–5.
//! - [`catalog`]: which law each agent runs and which of a law's internals a layout plots, for
//!   the recorder's description of a run's laws.
//! - [`observer`]: chapter 3's HOSM observer ([`observer::hosm`]).
//! - [`assignment`]: the formation pattern for a team size and the optimal, deterministic
//!   re-assignment of eq. 3.49–3.50.
//! - [`error`]: [`GainsError`], why a law cannot be built.
//! - [`runtime`]: one agent's per-tick logic without I/O (what it heard, its law, its events),
//!   shared by the process and the in-process twin.
//! - `process`: the loop around one agent — bus ports, waiting for the tick — and the only
//!   module that touches iceoryx2.
//!
//! Every law assumes the nominal car `scenario.vehicle`; the plant simulates a mismatched one.
//! How each equation maps to code, and every interpretation of the thesis' text, is in
//! `docs/thesis-map.md`.
//!
//! ```
//! use agents::control::{self, Input};
//! use plant::bus::Measured;
//!
//! let text = r#"
//!     name = "doc"
//!     duration_s = 1.0
//!     leader.path = { kind = "circle", speed = 1.35, omega = 0.5, start = [0.0, -2.7] }
//!     [[followers]]
//!     id = 1
//!     offset = [0.0, 0.5]
//! "#;
//! let scenario = plant::Scenario::parse(text, "doc.toml".as_ref()).unwrap();
//! assert!(control::validate(&scenario).unwrap().is_empty());
//! let mut law = control::build(&scenario, 1).unwrap();
//! let meas = Measured { vehicle: 1, motors_on: 1, x: 0.0, y: -2.2, v: 1.1, ..Default::default() };
//! let out = law.step(&Input { t: 0.0, dt: 0.001, me: 1, offset: [0.0, 0.5], meas, leader: None, neighbours: &[] }).unwrap();
//! assert!((out.reference[1] - (-2.2)).abs() < 1e-12); // the slot: 0.5 m left of the virtual vehicle
//! ```

#![deny(missing_docs)]

pub mod assignment;
pub mod catalog;
pub mod control;
pub mod error;
pub mod observer;
pub mod process;
pub mod runtime;

pub use error::{GainsError, LawError};
